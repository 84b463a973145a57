"""The command line on inputs that are not what it expects: a value the
physics refuses, files that are not regular files, non-UTF-8 file names,
``run -q`` (issue 12 item 7, issue 13 items 10-12)."""

import os
import shutil
import sys
from pathlib import Path

import pytest

import flixpy
from cli_helper import run_cli
from conftest import T20_SEED
from flixpy.errors import FlixpyError

TEXT = T20_SEED.read_text()


def _line_of(text, fragment):
    return next(i for i, line in enumerate(text.split("\n"), start=1) if fragment in line)


def _design(tmp_path, text=TEXT, name="Design_T20.Inp"):
    p = tmp_path / name
    p.write_text(text)
    shutil.copy(T20_SEED.with_suffix(".Qdr"), p.with_suffix(".Qdr"))
    return p


def test_flixpy_error_is_a_value_error():
    assert issubclass(FlixpyError, ValueError)
    with pytest.raises(ValueError):
        flixpy.open_systems("/nonexistent/x.h5")


def test_euler_attitude_at_90_deg_is_located(capsys, tmp_path):
    # Euler kinematics are singular at theta0 = 90 deg: physics/rigid.py raises
    # ValueError; the runner locates it at the flight-vehicle dataset
    text = TEXT.replace("Attitude=Rate Integral", "Attitude=Euler Angles").replace(
        ":  0.0, 89.8, 0.0,", ":  0.0, 90.0, 0.0,")
    p = _design(tmp_path, text)
    code, out, err = run_cli(capsys, "run", p)
    assert code == 1
    assert "internal error" not in err and "Traceback" not in err
    head = _line_of(text, "FLIGHT VEHICLE INPUT DATA")
    title = text.split("\n")[head].strip()
    at = _line_of(text, "Vehicle Attitude Euler Angles")     # the line holding theta0
    assert (f"flixpy: error: Design_T20.Inp:{at}: flight vehicle '{title}': "
            "Euler-angle kinematics are singular at theta0 = ±90 deg") in err, err
    # and the library raises it as a ValueError too
    from flixpy.runner import run_file
    with pytest.raises(ValueError) as info:
        run_file(p, log=lambda m: None)
    assert isinstance(info.value, FlixpyError)


def test_run_quiet_still_prints_the_error(capsys, tmp_path):
    p = _design(tmp_path, TEXT.replace("Extract States : 3 4 7", "Extract States : 3 4 70"))
    code, out, err = run_cli(capsys, "run", "-q", p)
    assert code == 1
    lines = err.strip().splitlines()
    assert len(lines) == 2, err
    assert lines[0].startswith("flixpy: error: Design_T20.Inp:")
    assert "state 70" in lines[0] or "70" in lines[0]
    assert lines[1] == "flixpy: 1 of 1 input files failed"


@pytest.mark.parametrize("command", [["run"], ["list"], ["show"], ["convert", "{out}"],
                                     ["sweep", "--slosh", "LOX", "--damping", "0.001:0.05"]])
def test_dev_zero_is_refused(capsys, tmp_path, command):
    args = [c.format(out=tmp_path / "x.Qdr") for c in command]
    cmd = [args[0], "/dev/zero", *args[1:]]
    code, out, err = run_cli(capsys, *cmd)
    assert code == 1, err
    assert "/dev/zero: not a regular file (a character device)" in err, err


@pytest.mark.parametrize("command", ["run", "list", "show"])
def test_fifo_is_refused_without_blocking(capsys, tmp_path, command):
    fifo = tmp_path / ("pipe.Inp" if command != "show" else "pipe.Qdr")
    os.mkfifo(fifo)
    code, out, err = run_cli(capsys, command, fifo)     # would block forever if opened
    assert code == 1, err
    assert f"{fifo}: not a regular file (a FIFO)" in err, err


def test_folder_with_a_fifo_named_inp(capsys, tmp_path):
    os.mkfifo(tmp_path / "pipe.Inp")
    code, out, err = run_cli(capsys, "run", tmp_path)
    assert code == 1
    assert "no .Inp files in this folder" in err


@pytest.mark.skipif(sys.platform != "linux", reason="Linux file names are bytes")
def test_non_utf8_file_name(capfdbinary, tmp_path):
    # caf\xe9.Inp: a Latin-1 name on a UTF-8 system
    name = os.fsdecode(b"caf\xe9.Inp")
    p = tmp_path / name
    p.write_text(TEXT)
    shutil.copy(T20_SEED.with_suffix(".Qdr"), p.with_suffix(".Qdr"))
    import subprocess
    r = subprocess.run([sys.executable, "-m", "flixpy", "run", os.fsencode(p)],
                       capture_output=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert b"internal error" not in r.stderr and b".tmp" not in r.stderr
    assert os.fsencode(p.with_suffix(".h5")) in r.stdout
    sf = flixpy.open_systems(p.with_suffix(".h5"))
    assert sf.generation == flixpy.open_systems(p.with_suffix(".Qdr")).generation
    # the systems record where they came from, readably
    assert any(s.source.startswith("caf\\xe9.Inp: ") for s in sf.systems.values())
    # errors name the file (its undecodable bytes escaped, as in the sources
    # above: a message is always one printable line), never a temp file
    bad = tmp_path / os.fsdecode(b"f\xf6\xf6.Inp")
    bad.write_text(TEXT.replace("Extract States : 3 4 7", "Extract States : 3 4 70"))
    shutil.copy(T20_SEED.with_suffix(".Qdr"), bad.with_suffix(".Qdr"))
    r = subprocess.run([sys.executable, "-m", "flixpy", "run", os.fsencode(bad)],
                       capture_output=True, timeout=120)
    assert r.returncode == 1
    assert b"flixpy: error: f\\xf6\\xf6.Inp:" in r.stderr, r.stderr
    assert b"internal error" not in r.stderr


# ----------------------------------------- files that are not regular files (issue 23 item 8)
ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "Space_Plane"
HANG = 60       # seconds: far more than any of these runs takes; a regression fails, not hangs


def _flixpy(args, cwd):
    """``python -m flixpy ARGS`` in a child process, killed after HANG seconds:
    (exit status, stderr)."""
    import subprocess

    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(ROOT)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]))
    try:
        r = subprocess.run([sys.executable, "-m", "flixpy", *map(str, args)], cwd=cwd, env=env,
                           capture_output=True, text=True, timeout=HANG)
    except subprocess.TimeoutExpired:
        pytest.fail(f"flixpy {' '.join(map(str, args))} did not end in {HANG} s (it reads a "
                    "FIFO or a device)")
    return r.returncode, r.stderr


def _small_system(folder):
    from flixpy.model import System
    from flixpy.systems_file import SystemsFile, save

    sf = SystemsFile([System("L", [[-1.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["u"],
                             states=["x"], outputs=["y"])])
    save(sf, folder / "L.Qdr")
    return folder / "L.Qdr"


def _special(tmp_path, kind):
    if kind == "fifo":
        p = tmp_path / "req.toml"
        os.mkfifo(p)
        return p, f"{p}: not a regular file (a FIFO)"
    return Path("/dev/urandom"), "/dev/urandom: not a regular file (a character device)"


def _command(tmp_path, command, f):
    if command == "margins":
        return ["margins", _small_system(tmp_path), "L", "--require", f]
    if command == "report":
        (tmp_path / "models").mkdir()
        return ["report", tmp_path / "models", "--out", tmp_path / "page", "--require", f]
    if command == "tune":
        return ["tune", f]
    if command == "dispersions --require":
        inp = tmp_path / "d.Inp"
        inp.write_text((EXAMPLE / "Dispersions" / "Dispersions_T82.Inp").read_text().replace(
            "../", f"{EXAMPLE}/"))
        return ["dispersions", inp, "--require", f]
    raise AssertionError(command)


@pytest.mark.parametrize("kind", ["fifo", "urandom"])
@pytest.mark.parametrize("command", ["margins", "report", "tune", "dispersions --require"])
def test_a_toml_file_that_is_a_fifo_or_a_device_is_refused_without_reading(tmp_path, command,
                                                                           kind):
    if kind == "urandom" and not os.path.exists("/dev/urandom"):
        pytest.skip("no /dev/urandom")
    f, expected = _special(tmp_path, kind)
    code, err = _flixpy(_command(tmp_path, command, f), tmp_path)
    assert code == 1, err
    assert expected in err, err
    assert "internal error" not in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("kind", ["fifo", "urandom"])
def test_a_dispersion_requirements_file_that_is_a_fifo_or_a_device_is_refused(tmp_path, kind):
    if kind == "urandom" and not os.path.exists("/dev/urandom"):
        pytest.skip("no /dev/urandom")
    f, _ = _special(tmp_path, kind)
    text = (EXAMPLE / "Dispersions" / "Dispersions_T82.Inp").read_text().replace(
        "../Analysis_Models", f"{EXAMPLE}/Analysis_Models")
    line = _line_of(text, "Requirements File")
    given = "req.toml" if kind == "fifo" else str(f)      # relative to the dispersion file
    inp = tmp_path / "d.Inp"
    inp.write_text(text.replace("../requirements.toml", given))
    code, err = _flixpy(["dispersions", inp], tmp_path)
    assert code == 1, err
    kind_text = "a FIFO" if kind == "fifo" else "a device"
    assert f"d.Inp:{line}: dispersion '" in err, err
    assert f"Requirements File: '{given}' is not a regular file ({kind_text})" in err, err


def test_a_tune_files_requirements_that_are_a_fifo_are_refused(tmp_path):
    os.mkfifo(tmp_path / "req.toml")
    (tmp_path / "t.toml").write_text('requirements = "req.toml"\n')
    code, err = _flixpy(["tune", tmp_path / "t.toml"], tmp_path)
    assert code == 1, err
    assert "requirements: 'req.toml' is not a regular file (a FIFO)" in err, err


def test_an_input_file_that_is_a_fifo_is_refused_by_the_library_reader(tmp_path):
    # inputs reached without the command line's check: a tune file's glob, a dispersion's
    # Input File, the Rebuilder; parse_file must not open a FIFO for a blocking read
    import signal

    from flixpy.inp import parse_file

    fifo = tmp_path / "x.Inp"
    os.mkfifo(fifo)

    def hang(*a):
        raise AssertionError("parse_file blocked on a FIFO")

    old = signal.signal(signal.SIGALRM, hang)
    signal.alarm(HANG)
    try:
        with pytest.raises(FlixpyError) as info:
            parse_file(fifo)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert str(info.value) == "x.Inp: not a regular file (a FIFO); expected an input file"


def test_a_toml_file_beyond_the_size_limit_is_refused(tmp_path):
    from flixpy.analysis.requirements import load_requirements
    from flixpy.limits import MAX_TOML_BYTES

    big = tmp_path / "big.toml"
    with open(big, "wb") as fh:
        fh.truncate(MAX_TOML_BYTES + 1)            # sparse: nothing is written
    with pytest.raises(FlixpyError) as info:
        load_requirements(big)
    assert str(info.value) == (f"{big}: {MAX_TOML_BYTES + 1} bytes: too large for a requirements "
                               f"file (at most {MAX_TOML_BYTES} bytes)")
    ok = tmp_path / "ok.toml"
    ok.write_text("[default]\nclosed_loop_max_real = 0.0\n#" + " " * (MAX_TOML_BYTES - 100) + "\n")
    assert load_requirements(ok) is not None
