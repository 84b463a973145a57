"""The flixpy package of an earlier commit, exported from git history, for the
tests and benchmarks that run today's code beside the code it replaced
(tests/test_margins_agreement.py, benchmarks/bench_margins.py, benchmarks/bench_report.py)."""

import shutil
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def export_package(rev: str, dest: Path) -> Path:
    """The package of commit ``rev``, importable from ``dest`` (``sys.path``
    entry or ``PYTHONPATH``); the grammars are copied into ``flixpy/grammar`` as
    pyproject's package-dir mapping installs them."""
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "flixpy", "grammar"],
                             check=True, capture_output=True).stdout
    dest.mkdir(parents=True, exist_ok=True)
    subprocess.run(["tar", "-x", "-C", str(dest)], input=archive, check=True)
    shutil.copytree(dest / "grammar", dest / "flixpy" / "grammar")
    return dest
