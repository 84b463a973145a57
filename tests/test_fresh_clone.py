"""The README's main job changes no tracked file, and the test that compares
the committed example inputs with their generator still passes after it
(issue 12 item 2).  This is the fast, in-process form of .ci/fresh_clone,
which runs the README's two commands on a real clone in a new venv."""

import shutil
import subprocess
import sys

import pytest

from conftest import ROOT


def _git(*args, cwd):
    return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout


@pytest.fixture
def checkout(tmp_path):
    """The tracked files of this working tree in a new git repository."""
    if shutil.which("git") is None:
        pytest.fail("git is needed to check what a run changes")
    files = _git("ls-files", "-z", cwd=ROOT).split("\0")
    dest = tmp_path / "clone"
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)
    _git("init", "-q", cwd=dest)
    _git("add", "-A", cwd=dest)
    _git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "snapshot", cwd=dest)
    assert _git("status", "--porcelain", cwd=dest) == ""
    return dest


def test_main_job_leaves_git_status_clean(checkout):
    from flixpy.runner import run_paths

    results, failures = run_paths([checkout / "examples" / "Space_Plane"], log=lambda m: None)
    made = [r for r in results if r.written]
    assert not failures and len(made) == 14
    # the dispersion files run nothing here (flixpy dispersions runs them) and write nothing
    assert sorted(r.input.name for r in results if not r.written) == [
        "Dispersions_T108.Inp", "Dispersions_T56.Inp", "Dispersions_T82.Inp"]
    assert _git("status", "--porcelain", "--untracked-files=all", cwd=checkout) == ""
    # the outputs are there, and ignored
    design = checkout / "examples/Space_Plane/System_Design/T20"
    assert (design / "Design_T20.h5").exists() and (design / "Design_T20.Qdr").exists()
    # the check the README's test command runs
    r = subprocess.run([sys.executable, str(checkout / "examples/Space_Plane/trajectory.py"), "--check"],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
