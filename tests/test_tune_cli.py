"""``flixpy tune`` on the command line: help, the before/after table, and bad
tune files -- one line naming the file and what was expected, exit 1, never a
traceback; usage errors exit 2."""

import shutil
from pathlib import Path

import pytest

from cli_helper import run_cli

DATA = Path(__file__).resolve().parent / "data" / "tune"


def test_help(capsys):
    code, out, _ = run_cli(capsys, "tune", "--help")
    assert code == 0 and "Usage: flixpy tune" in out and "--write" in out and "--shared" in out
    code, out, _ = run_cli(capsys, "--help")
    assert "tune" in out


def test_the_table_and_the_exit_status(capsys):
    code, out, err = run_cli(capsys, "tune", DATA / "lead_double_integrator.toml", "--jobs", "1",
                             "--starts", "1", "--max-evaluations", "60")
    assert code == 0, err
    assert "Lead-Lag zero" in out and "|PM| >= 30 deg" in out and "PASS" in out
    assert "evaluations" in err                                   # progress on stderr
    # a requirement the loop cannot meet: the table still prints, exit 1
    req = DATA / "phase_margin.toml"
    hard = Path(str(req).replace("phase_margin.toml", "_pm80.toml"))
    hard.write_text(req.read_text().replace("min_deg = 30.0", "min_deg = 80.0"))
    try:
        code, out, err = run_cli(capsys, "tune", DATA / "lead_double_integrator.toml", "--require",
                                 hard, "--jobs", "1", "--starts", "1", "--max-evaluations", "30")
    finally:
        hard.unlink()
    assert code == 1 and "FAIL" in out


BAD = [
    ("inputs = 3\n", "'inputs' must be a list"),
    ("[options]\nmethod = 'simplex'\n", "expected one of cobyqa"),
    ("[options]\nstarts = 0\n", "[options] starts: expected a whole number from 1 to 100, got 0"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\nblock = 'Lead-Lag'\nfield = 'zero'\nbounds = [-1e29, 20.0]\n",
     # tools/fuzz_specs.py: the search reached zero = 0, "internal error: ZeroDivisionError"
     "[[free]] #1: a filter's zero is a frequency (rad/s): the bounds must be positive, got "
     "[-1e+29, 20]"),
    ("[options]\nspread = 1" + "0" * 400 + "\n",           # "internal error: OverflowError"
     "[options] spread: expected a finite number, got a whole number of 401 digits"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-1" + "0" * 400 + ", -0.1]\n",
     "[[free]] #1: 'bounds' must be two finite numbers [low, high]"),
    ("[[goal]]\nsystem = 'Lead'\noutput = 1\nmeasure = 'peak'\nt_end = 40.0\ndt = 1e15\nmax = 1.0\n",
     # tools/fuzz_specs.py: "end time 40 s is shorter than one time step 1e+15 s", no file
     "[[goal]] #1: dt = 1e+15 s is longer than t_end = 40 s"),
    ("[options]\nstall = 0\n", "[options] stall: expected a whole number >= 1, got 0"),
    ("[options]\ngrid_points = 99999999999\n",            # tools/fuzz_specs.py: MemoryError
     "[options] grid_points: expected a whole number from 50 to 1000000, got 99999999999"),
    ("[options]\ndigits = 9223372036854775807\n",         # --write: "precision too big"
     "[options] digits: expected a whole number from 2 to 17, got 9223372036854775807"),
    ("[options]\nspread = 2.0\n", "0 < spread <= 1"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'Kx'\nbounds = [-10.0, -0.1]\n", "did you mean 'K'"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 5\nbounds = [-10.0, -0.1]\n", "'gain' must be a label"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = 'wide'\n", "two finite numbers"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\nblock = true\nfield = 'wn'\nbounds = [1.0, 2.0]\n",
     "block number or the start"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\nblock = 2\nfield = 'wn'\nbounds = [1.0, 2.0]\n", "not a lowpass2"),
    ("[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-10.0, -0.1]\ncolour = 1\n", "unknown key 'colour'"),
    ("free = 'K'\n", "array of tables"),
    ("[[goal]]\nsystem = 'Lead'\noutput = 1\nmeasure = 'peak'\nt_end = 5.0\nmax = 1.0\n", "give 'steps' or 'pulses'"),
    ("[[goal]]\nsystem = 'Lead'\noutput = 1\nmeasure = 'area'\nt_end = 5.0\n", "expected one of peak"),
    ("title = [\n", "not valid TOML"),
    ("[[lqr]]\ndesign = 'nowhere.Inp'\ndataset = 'Lead-Lag Loop'\ngains = {K = 'Kq[1,1]'}\n", "no such input file"),
]


@pytest.mark.parametrize("extra,message", BAD)
def test_bad_tune_files_get_one_line(tmp_path, capsys, extra, message):
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    shutil.copy(DATA / "phase_margin.toml", tmp_path)
    base = ('requirements = "phase_margin.toml"\ninputs = ["lead_double_integrator.Inp"]\n'
            'open_loop = "Lead-Lag Loop"\n')
    if extra.startswith("inputs"):
        base = base.replace('inputs = ["lead_double_integrator.Inp"]\n', "")
    if not extra.startswith(("[[free]]", "free")):
        extra += "[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-10.0, -0.1]\n"
    (tmp_path / "t.toml").write_text(base + extra)
    code, out, err = run_cli(capsys, "tune", tmp_path / "t.toml", "--jobs", "1", "--max-evaluations", "2",
                             "--starts", "1")
    assert code == 1, (out, err)
    lines = [x for x in err.splitlines() if x.startswith("flixpy:")]
    assert len(lines) == 1 and lines[0].startswith(f"flixpy: error: {tmp_path / 't.toml'}:") \
        and message in lines[0], err                          # the tune file named, then the table
    assert "Traceback" not in err and "internal error" not in err


def test_usage_errors_exit_2(capsys):
    toml = DATA / "lead_double_integrator.toml"
    assert run_cli(capsys, "tune")[0] == 2
    assert run_cli(capsys, "tune", toml, "--method", "simplex")[0] == 2
    assert run_cli(capsys, "tune", toml, "--starts", "0")[0] == 2


def test_a_free_parameter_without_field_names_the_tune_file(tmp_path, capsys):
    # tools/fuzz_specs.py: a [[free]] table's field made a number gave the message without
    # the file ("[[free]] #1: a filter parameter needs 'field' ...")
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    tune = tmp_path / "t.toml"
    tune.write_text('inputs = ["lead_double_integrator.Inp"]\nopen_loop = "Lead-Lag Loop"\n'
                    "[[free]]\ndataset = 'Lead-Lag Loop'\nblock = 1\nfield = -9223372036854775808\n"
                    "bounds = [1.0, 2.0]\n")
    code, out, err = run_cli(capsys, "tune", tune, "--jobs", "1", "--max-evaluations", "2",
                             "--starts", "1")
    assert code == 1
    assert err.strip().splitlines()[-1] == (
        f"flixpy: error: {tune}: [[free]] #1: a filter parameter needs 'field' (lowpass2: wn, "
        "zeta; notch: wn, zeta_num, zeta_den; leadlag: zero, pole; lowpass1: w)")


@pytest.mark.parametrize("signals, message", [
    ("steps = [ { input = 9223372036854775807, amplitude = 1.0, start = 0.0 } ]\noutput = 1",
     "[[goal]] #1: input 9223372036854775807 does not exist: system 'Lead-Lag Loop on a Double "
     "Integrator' has inputs 1..1 (input numbers are 1-based)"),
    ("steps = [ { input = 1, amplitude = 1.0, start = 0.0 } ]\noutput = 0",
     "[[goal]] #1: output 0 does not exist: system 'Lead-Lag Loop on a Double Integrator' has "
     "outputs 1..1 (output numbers are 1-based)"),
])
def test_a_goal_signal_that_does_not_exist_names_the_tune_file(tmp_path, capsys, signals, message):
    # tools/fuzz_specs.py: a [[goal]] input of 2**63 - 1 gave "input ... does not exist: ..."
    # without the tune file or the goal, from the first evaluation of the search
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    tune = tmp_path / "t.toml"
    tune.write_text('inputs = ["lead_double_integrator.Inp"]\nopen_loop = "Lead-Lag Loop"\n'
                    "[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-10.0, -0.1]\n"
                    f"[[goal]]\nsystem = 'Lead-Lag Loop'\nt_end = 1.0\n{signals}\nmeasure = 'peak'\n"
                    "max = 1.0\n")
    code, out, err = run_cli(capsys, "tune", tune, "--jobs", "1", "--max-evaluations", "2",
                             "--starts", "1")
    assert code == 1
    assert err.strip().splitlines()[-1] == f"flixpy: error: {tune}: {message}"


def test_a_missing_requirements_file_names_the_tune_file(tmp_path, capsys):
    # tools/fuzz_specs.py: "requirements = 'Numer'" gave "DIR/Numer: cannot read the
    # requirements file: [Errno 2] ...", naming neither the tune file nor its key
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    tune = tmp_path / "t.toml"
    tune.write_text('requirements = "Numer"\ninputs = ["lead_double_integrator.Inp"]\n'
                    "[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-10.0, -0.1]\n")
    code, out, err = run_cli(capsys, "tune", tune, "--jobs", "1", "--starts", "1")
    assert code == 1
    assert err.strip().splitlines()[-1] == (f"flixpy: error: {tune}: requirements: no file 'Numer' "
                                            f"(looked for {tmp_path / 'Numer'})")


@pytest.mark.parametrize("open_loop, goal_system, message", [
    ("Lead-Lag Sy" + "-" * 9000 + "stem", "Lead-Lag Loop",
     "open_loop: no open-loop system titled 'Lead-Lag Sy" + "-" * 45 + "... (or starting so) "
     "in lead_double_integrator.Inp (known: Lead-Lag Loop on a Double Integrator)"),
    ("Lead-Lag Loop", "Lead-Lag Lopp",
     "[[goal]] #1: system: no system titled 'Lead-Lag Lopp' (or starting so) in "
     "lead_double_integrator.Inp (known: Lead-Lag Loop on a Double Integrator)"),
])
def test_a_system_title_that_is_not_there_names_the_tune_file_and_key(tmp_path, capsys, open_loop,
                                                                     goal_system, message):
    # tools/fuzz_specs.py (seed 5, #1496): 9000 '-' inserted into open_loop gave
    # "Space_Plane_T108.Inp: no open-loop system titled '<all 9000>' ... in this file",
    # naming neither the tune file nor its key
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    tune = tmp_path / "t.toml"
    tune.write_text(f'inputs = ["lead_double_integrator.Inp"]\nopen_loop = "{open_loop}"\n'
                    "[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\nbounds = [-10.0, -0.1]\n"
                    f"[[goal]]\nsystem = '{goal_system}'\nt_end = 1.0\n"
                    "steps = [ { input = 1, amplitude = 1.0, start = 0.0 } ]\noutput = 1\n"
                    "measure = 'peak'\nmax = 1.0\n")
    code, out, err = run_cli(capsys, "tune", tune, "--jobs", "1", "--max-evaluations", "2",
                             "--starts", "1")
    assert code == 1
    assert err.strip().splitlines()[-1] == f"flixpy: error: {tune}: {message}"


@pytest.mark.parametrize("bounds, message", [
    ("factor = [-1e308, 2.0]",
     "[[free]] #1: 'factor' [-1e+308, 2] reaches 1e+308, beyond 1e+30, the largest magnitude of "
     "a gain or physical value (docs/input_format.md)"),
    ("bounds = [-10.0, 1.2e201]",
     "[[free]] #1: 'bounds' [-10, 1.2e+201] reaches 1.2e+201, beyond 1e+30, the largest magnitude "
     "of a gain or physical value (docs/input_format.md)"),
])
def test_bounds_beyond_the_largest_magnitude(tmp_path, capsys, bounds, message):
    # tools/fuzz_specs.py (seed 6, #110): a factor bound of -1e308 let the search scale its
    # box to NaN designs: "gain Kn_r = nan: not a finite number", without the tune file
    shutil.copy(DATA / "lead_double_integrator.Inp", tmp_path)
    tune = tmp_path / "t.toml"
    tune.write_text('inputs = ["lead_double_integrator.Inp"]\nopen_loop = "Lead-Lag Loop"\n'
                    f"[[free]]\ndataset = 'Lead-Lag Loop'\ngain = 'K'\n{bounds}\n")
    code, out, err = run_cli(capsys, "tune", tune, "--jobs", "1", "--max-evaluations", "2",
                             "--starts", "1")
    assert code == 1
    assert err.strip().splitlines()[-1] == f"flixpy: error: {tune}: {message}"


@pytest.mark.parametrize("body", ["x = " + "[" * 1000 + "]" * 1000 + "\n",
                                  "x = " + "{a = " * 20000 + "1" + "}" * 20000 + "\n"],
                         ids=["arrays 1000 deep", "20000 inline tables"])
def test_a_tune_file_nested_too_deep_is_one_located_line(tmp_path, capsys, body):
    # issue 23 item 9: was "internal error: RecursionError"
    (tmp_path / "t.toml").write_text("title = 'deep'\n" + body)
    code, out, err = run_cli(capsys, "tune", tmp_path / "t.toml")
    assert code == 1, err
    assert err.strip().splitlines() == [
        f"flixpy: error: {tmp_path / 't.toml'}:2: arrays and inline tables nested more than 100 "
        "levels deep: expected at most 100 (flixpy.limits.MAX_TOML_DEPTH)"], err
