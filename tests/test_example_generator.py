"""The committed example inputs are exactly what examples/Space_Plane/trajectory.py
generates from its one trajectory table (so the 14 files stay consistent)."""

import subprocess
import sys

from conftest import EXAMPLES


def test_committed_inputs_match_the_generator():
    r = subprocess.run([sys.executable, str(EXAMPLES / "trajectory.py"), "--check"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
