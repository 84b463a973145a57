"""The README's main job changes no tracked file, and the test that compares
the committed example inputs with their generator still passes after it
(issue 12 item 2).  This is the fast, in-process form of .ci/fresh_clone,
which runs the README's two commands on a real clone in a new venv.

.ci/run runs .ci/fresh_clone twice, on the newest versions and (``--lowest``)
on the lowest ones pyproject.toml allows, pinned by .ci/lowest_constraints
(issue 23): its pins and its check are tested here too."""

import re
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


# --- .ci/run: the README's commands on the newest and on the lowest versions (issue 23) ---

CI = ROOT / ".ci"


def _lowest(*args, cwd=ROOT):
    return subprocess.run([sys.executable, str(CI / "lowest_constraints"), *map(str, args)],
                          capture_output=True, text=True, cwd=cwd, timeout=60)


def test_ci_runs_the_readme_commands_on_the_newest_and_the_lowest_versions():
    run = (CI / "run").read_text()
    assert ".ci/fresh_clone" in run and "--lowest" in run
    assert "for how in newest lowest" in run            # both, and both must pass
    fresh = (CI / "fresh_clone").read_text()
    assert 'export PIP_CONSTRAINT=' in fresh and "lowest_constraints --check" in fresh


def test_lowest_constraints_pin_every_direct_dependency_to_its_lower_bound():
    """Read against pyproject.toml by a regex of its own: each ``name>=X`` of
    ``dependencies`` and of the ``test`` extra is ``name==X``, extras dropped
    (pip refuses a constraint with extras)."""
    r = _lowest()
    assert r.returncode == 0, r.stderr
    pins = r.stdout.split()
    text = (ROOT / "pyproject.toml").read_text()
    deps = re.search(r"^dependencies = \[(.*?)\]", text, re.MULTILINE | re.DOTALL).group(1)
    test = re.search(r"^test = \[(.*?)\]$", text, re.MULTILINE).group(1)
    wanted = {f"{n}=={v}" for n, v in re.findall(r'"([A-Za-z0-9_.-]+)(?:\[[^\]]*\])?>=([^",]+)"',
                                                 deps + test)}
    assert set(pins) == wanted and len(pins) == len(wanted)
    assert {"numpy", "scipy", "h5py", "pytest", "dask"} <= {p.split("==")[0] for p in pins}
    assert not any("[" in p for p in pins)


@pytest.mark.parametrize("dep, words", [
    ('"numpy"', "needs exactly one '>=' lower bound"),
    ('"numpy<3"', "needs exactly one '>=' lower bound"),
    ('"numpy>=1.24; python_version < \'3.12\'"', "cannot read requirement"),
])
def test_lowest_constraints_refuse_a_dependency_without_a_lower_bound(tmp_path, dep, words):
    py = tmp_path / "pyproject.toml"
    py.write_text(f'[project]\ndependencies = [{dep}]\n[project.optional-dependencies]\ntest = []\n')
    r = _lowest(py)
    assert r.returncode == 1 and r.stdout == ""
    assert str(py) in r.stderr and words in r.stderr


def test_lowest_constraints_check_compares_with_what_is_installed(tmp_path):
    """--check passes where the versions installed are the pins, and names
    each that differs otherwise (here: against this interpreter's own)."""
    from importlib.metadata import version

    have = version("numpy")
    py = tmp_path / "pyproject.toml"
    py.write_text(f'[project]\ndependencies = ["numpy>={have}"]\n'
                  f'[project.optional-dependencies]\ntest = ["pytest>={version("pytest")}"]\n')
    assert _lowest("--check", py).returncode == 0
    py.write_text('[project]\ndependencies = ["numpy>=1.0"]\n[project.optional-dependencies]\n'
                  'test = ["no-such-package-here>=1"]\n')
    r = _lowest("--check", py)
    assert r.returncode == 1
    assert f"numpy: {have} installed, pinned 1.0" in r.stderr
    assert "no-such-package-here: not installed, pinned 1" in r.stderr
