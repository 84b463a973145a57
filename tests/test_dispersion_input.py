"""The DISPERSION ANALYSIS dataset: what it accepts, and one located line for what it does
not (bad lines at parse time; a parameter or system the input file does not have when the
run is prepared)."""

from pathlib import Path

import pytest

from flixpy import datasets as ds
from flixpy.cli import main
from flixpy.dispersion.engine import load_job
from flixpy.errors import FlixpyError
from flixpy.inp import parse_text

ROOT = Path(__file__).resolve().parents[1]
T82 = ROOT / "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp"

HEAD = """DISPERSION ANALYSIS ........ (Monte Carlo and Vertex Cases)
Dispersions at T=82 sec
! a comment
Input File          : {inp}
System to Analyse   : Open-Loop System at T=82 sec
Loop Closure        : +1
Number of Cases     : 40
Base Seed           : 82
"""
PARAMS = """flight vehicle  Xcg                    : uniform -0.5 +0.5
flight vehicle 'Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex' Cm_alfa : normal 3sigma 20% truncated at 3 sigma
flight vehicle  slosh LOX damping      : uniform -95% +100%
flight vehicle  engine 3 thrust        : normal sigma 1%
modal data      mode 2 frequency       : vertex -5% +5%
actuator        bandwidth              : uniform +-10%
transfer functions 'Flight Control System at T=82 sec' gain Km_q : vertex +-0.1
modal data      mode 1 shape TVC Engine No: 1 sigma_y : uniform 0 .. 2e-3
"""


def parse(text):
    return parse_text(text, "d.Inp").datasets[0]


def test_a_good_dataset():
    d = parse(HEAD.format(inp=T82) + PARAMS)
    assert isinstance(d, ds.Dispersion)
    assert (d.system.text, d.closure, d.n_cases, d.seed) == ("Open-Loop System at T=82 sec", 1, 40, 82)
    assert d.target == (0.99865, 0.90) and d.requirements is None
    p = d.parameters
    assert [x.distribution for x in p] == ["uniform", "normal", "uniform", "normal", "vertex",
                                           "uniform", "vertex", "uniform"]
    assert (p[0].kind, p[0].title, p[0].field, p[0].relative, p[0].low, p[0].high) == \
        ("flight vehicle", None, "Xcg", False, -0.5, 0.5)
    assert p[1].title == "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex"
    assert p[1].relative and p[1].sigma == pytest.approx(0.2 / 3) and p[1].truncation == 3.0
    assert (p[2].low, p[2].high) == (-0.95, 1.0)
    assert p[3].sigma == 0.01 and p[3].truncation is None
    assert (p[5].low, p[5].high, p[5].relative) == (-0.1, 0.1, True)
    assert (p[6].field, p[6].low, p[6].high, p[6].relative) == ("gain Km_q", -0.1, 0.1, False)
    assert p[7].field == "mode 1 shape TVC Engine No: 1 sigma_y" and (p[7].low, p[7].high) == (0, 2e-3)
    assert [x.line for x in p] == list(range(9, 17))


def test_only_vertex_lines_need_no_cases_or_seed():
    text = HEAD.replace("Number of Cases     : 40\n", "").replace("Base Seed           : 82\n", "")
    d = parse(text.format(inp=T82) + "actuator Kact : vertex +-5%\nflight vehicle Xcg : vertex -1 1\n")
    assert d.n_cases == 1 and d.seed is None


BAD = [
    # (line to change or add, replacement, line number reported, message)
    ("Loop Closure        : +1\n", "Loop Closure        : 2\n", 6, "Loop Closure: expected +1 or -1"),
    ("Number of Cases     : 40\n", "Number of Cases     : 0\n", 7, "expected 1 or more"),
    ("Number of Cases     : 40\n", "Number of Cases     : many\n", 7, "expected a whole number"),
    ("Base Seed           : 82\n", "Base Seed           : -3\n", 8, "Base Seed: expected a whole number >= 0"),
    ("Base Seed           : 82\n", "Base Seed           : 82\nNumber of Cases : 3\n", 9, "given twice (first on line 7)"),
    ("Base Seed           : 82\n", "", 8, "'Base Seed : S' is needed"),
    ("Number of Cases     : 40\n", "", 8, "'Number of Cases : N' is needed"),
    ("Base Seed           : 82\n", "Base Seed : 82\nTarget Probability, Confidence : 0.99 1.2\n", 9,
     "both must lie strictly between 0 and 1"),
    ("Base Seed           : 82\n", "Base Seed : 82\nFrequency Points : 10\n", 9, "expected 100 to 1000000, found 10"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : uniform 0.5 -0.5\n", 9, "the low end must be below the high end"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : uniform -5% 0.5\n", 9, "give both ends in %"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : gaussian 3\n", 9, "expected a distribution"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : normal sigma 0\n", 9, "sigma must be positive"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : normal sigma 1 truncated at 0 sigma\n", 9, "a positive number of sigmas"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle  Xcg : uniform +-0\n", 9, "half-width must not be zero"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "interconnection 'Open-Loop System at T=82 sec' gain : uniform -1 1\n", 9,
     "expected a parameter line"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle 'Space-Plane Xcg : uniform -1 1\n", 9, "no closing quote"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle : uniform -1 1\n", 9, "expected a field name"),
    ("flight vehicle  Xcg                    : uniform -0.5 +0.5\n",
     "flight vehicle Xcg uniform -1 1\n", 9, "expected"),
    ("Input File          : {inp}\n", "", 4, "expected the 'Input File : PATH' line"),
]


@pytest.mark.parametrize("old,new,line,message", BAD)
def test_a_bad_line_is_one_located_error(old, new, line, message):
    text = (HEAD + PARAMS).replace(old, new)
    with pytest.raises(FlixpyError) as e:
        parse(text.format(inp=T82))
    assert str(e.value).startswith(f"d.Inp:{line}: dispersion 'Dispersions at T=82 sec': "), str(e.value)
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def write(tmp_path, params, head=HEAD, inp=T82):
    p = tmp_path / "d.Inp"
    p.write_text(head.format(inp=inp) + params)
    return p


@pytest.mark.parametrize("param,message", [
    ("flight vehicle Xgc : uniform -1 1", "has no field 'Xgc' (did you mean 'Xcg'"),
    ("flight vehicle slosh RP1 damping : uniform -1% 1%", "no slosh mode 'RP1'"),
    ("modal data mode 7 frequency : uniform -1% 1%", "no mode 7"),
    ("actuator 'Some Other Actuator' Kact : uniform -1% 1%", "no actuator dataset titled"),
    ("transfer functions gain Km_q : uniform -1% 1%", "give the title in quotes"),
    ("flight vehicle Ycg : uniform -10% 10%", "a relative (%) dispersion of a value that is 0"),
    ("flight vehicle Xcg : uniform -1 1\nflight vehicle xcg : uniform -2 2", "dispersed twice (first on line 9)"),
])
def test_a_parameter_the_input_file_does_not_have(tmp_path, param, message):
    path = write(tmp_path, param + "\n")
    with pytest.raises(FlixpyError) as e:
        load_job(path)
    msg = str(e.value)
    assert msg.startswith("d.Inp:9: ") or msg.startswith("d.Inp:10: "), msg
    assert message in msg


def test_the_input_file_and_system_must_exist(tmp_path):
    with pytest.raises(FlixpyError, match=r"^d.Inp:4: .*Input File: no file 'nowhere.Inp'"):
        load_job(write(tmp_path, "actuator Kact : uniform +-1%\n", inp="nowhere.Inp"))
    head = HEAD.replace("Open-Loop System at T=82 sec", "Open-Loop System at T=83 sec")
    with pytest.raises(FlixpyError, match=r"^d.Inp:5: .*System to Analyse: no step of this file makes"):
        load_job(write(tmp_path, "actuator Kact : uniform +-1%\n", head=head))
    head = HEAD.replace("Open-Loop System at T=82 sec", "Plant Model at T=82 sec, Vehicle/ Actuators/ TVC")
    with pytest.raises(FlixpyError, match=r"^d.Inp:5: .*4 inputs and 30 outputs"):
        load_job(write(tmp_path, "actuator Kact : uniform +-1%\n", head=head))



def test_an_input_file_name_the_system_refuses(tmp_path):
    # tools/fuzz_specs.py (seed 6, #528): a 400-digit number in the Input File's name gave
    # "internal error: OSError: [Errno 36] File name too long" (Path.is_file raises it)
    long = "Space_Plane_T" + "9" * 400 + ".Inp"
    with pytest.raises(FlixpyError) as e:
        load_job(write(tmp_path, "actuator Kact : uniform +-1%\n", inp=long))
    assert str(e.value) == (
        f"d.Inp:4: dispersion 'Dispersions at T=82 sec': Input File: cannot use "
        f"'{long[:57]}...': File name too long")
    folder = tmp_path / "a_folder.Inp"
    folder.mkdir()
    with pytest.raises(FlixpyError, match=r"^d.Inp:4: .*Input File: 'a_folder.Inp' is a folder, not a file$"):
        load_job(write(tmp_path, "actuator Kact : uniform +-1%\n", inp="a_folder.Inp"))

def test_flixpy_run_does_not_run_it(tmp_path, capsys):
    """A file holding only a dispersion analysis makes nothing: 'flixpy run' writes no
    systems file for it; asked for the dataset by title, it says how the dataset is run."""
    path = write(tmp_path, "actuator Kact : uniform +-1%\n")
    with pytest.raises(SystemExit) as e:
        main(["run", str(path)])
    assert e.value.code == 0
    assert capsys.readouterr().out.strip() == f"{path}: nothing to run"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.Inp"]
    with pytest.raises(SystemExit) as e:
        main(["run", str(path), "--dataset", "Dispersions at T=82 sec"])
    assert e.value.code == 1
    assert "is run by 'flixpy dispersions FILE'" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.Inp"]


# tools/fuzz_specs.py: 'Number of Cases : 999999999999999999' reached "internal error:
# MemoryError" (the run lists its case numbers), and 'Frequency Points' of 18 digits or
# '--grid 999999999999' too (the grid allocated); both have a limit where they enter.
def test_more_cases_than_a_run_may_have(tmp_path):
    text = (HEAD + PARAMS).replace("Number of Cases     : 40\n", "Number of Cases     : 999999999999999999\n")
    with pytest.raises(FlixpyError) as e:
        parse(text.format(inp=T82))
    assert str(e.value) == ("d.Inp:7: dispersion 'Dispersions at T=82 sec': Number of Cases: "
                            "999999999999999999 is beyond the limit of 10000000 cases of one run "
                            "(docs/dispersions.md)")
    # the draws times the 2**m corners of m vertex lines: located at the line that passes it
    vertex = "".join(f"flight vehicle engine {k} thrust : vertex -1% +1%\n" for k in range(1, 7))
    vertex += "".join(f"modal data mode {k} frequency : vertex -1% +1%\n" for k in (1, 2))
    path = write(tmp_path, "flight vehicle Xcg : uniform -0.5 0.5\n" + vertex)
    with pytest.raises(FlixpyError) as e:
        load_job(path, n_cases=50000)
    assert str(e.value) == ("d.Inp:17: dispersion 'Dispersions at T=82 sec': mode 2 frequency: 50000 "
                            "draws at the 256 corners of the vertex lines up to this one are 12800000 "
                            "cases, beyond the limit of 10000000 cases of one run (docs/dispersions.md)")


def test_a_grid_larger_than_the_limit(capsys):
    text = (HEAD + PARAMS).replace("Base Seed           : 82\n",
                                   "Base Seed : 82\nFrequency Points : 999999999999999999\n")
    with pytest.raises(FlixpyError) as e:
        parse(text.format(inp=T82))
    assert str(e.value) == ("d.Inp:9: dispersion 'Dispersions at T=82 sec': Frequency Points: expected "
                            "100 to 1000000, found 999999999999999999")
    for argv in (["dispersions", str(T82), "--grid", "999999999999"],
                 ["dispersions", str(T82), "--cases", "10000001"],
                 ["margins", str(T82.with_suffix(".h5")), "x", "--grid", "999999999999"]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 2, argv                    # a usage error
        assert "Traceback" not in capsys.readouterr().err


# ---- a parameter line whose range leaves the analysed system unchanged (issue 23, item 4)

def test_a_mode_slope_the_gyro_does_not_sense_is_refused_at_its_line(tmp_path, capsys):
    """The modes are pitch-plane modes: the pitch gyro reads the mode-1 slope sigma_y in its
    row of C, the yaw gyro reads no flex state at all (it senses sigma_z, 0 in every mode), so
    dispersing 'Gyro No 3 sigma_y' changes nothing; the run refuses it at its line, one line,
    exit 1, and writes nothing.  The pitch gyro's line is accepted."""
    from flixpy.runner import Rebuilder

    rb = Rebuilder(T82, until="Open-Loop System at T=82 sec")
    vehicle = rb.nominal.system("Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex")
    flex = [j for j, s in enumerate(vehicle.states) if s.startswith("Flex Mode")]
    pitch, yaw = (vehicle.outputs.index(f"Rate-Gyro # {k}, {a} Rate (Body) (rad/sec)")
                  for k, a in ((2, "Pitch"), (3, "Yaw")))
    assert vehicle.C[pitch, vehicle.states.index("Flex Mode 1 Rate (eta_dot-1)")] == -0.025744
    assert not vehicle.C[yaw, flex].any()

    good = "modal data mode 1 shape Gyro No 2 sigma_y : normal 3sigma 20% truncated at 3 sigma\n"
    idle = "modal data mode 1 shape Gyro No 3 sigma_y : normal 3sigma 20% truncated at 3 sigma\n"
    assert load_job(write(tmp_path, good)).plan.lines[0].name.endswith("Gyro No 2 sigma_y")
    path = write(tmp_path, good + idle)
    out = tmp_path / "r.h5"
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(path), "--out", str(out), "--no-plots", "-q", "-w", "1"])
    assert e.value.code == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "Traceback" not in err
    assert err.startswith("flixpy: error: d.Inp:10: dispersion 'Dispersions at T=82 sec': modal data "
                          "'Space-Plane Launch Vehicle Pitch Flex Modes' mode 1 shape Gyro No 3 sigma_y: "
                          "'Open-Loop System at T=82 sec' is the same at both ends of this line's range"), err
    assert err.endswith("expected a parameter the analysed system depends on; remove the line")
    assert not out.exists()


LAGS = """SYSTEM OF TRANSFER FUNCTIONS ...
Two Lags
! block 2 reads block 1 through a gain that is 0 at nominal
Continuous
TF. Block # 1 1/(s+1)                      Order of Numer, Denom=  0  1
Numer  0.0  1.0
Denom  1.0  1.0
TF. Block # 2 1/(s+2)                      Order of Numer, Denom=  0  1
Numer  0.0  1.0
Denom  1.0  2.0
Block #, from Input #, Gain
  1  1  1.0   Kin
  2  1  -3.0  Kdirect
Block #, from Block #, Gain
  2  1  0.0   Kcross
Outpt #, from Block #, Gain
  1  2  1.0
"""
LAGS_DISPERSION = """DISPERSION ANALYSIS ........
Interaction
Input File          : lags.Inp
System to Analyse   : Two Lags
Number of Cases     : 4
Base Seed           : 1
{lines}"""


@pytest.mark.parametrize("lines,refused", [
    # block 1 reaches the output only through Kcross = 0: alone, its gain changes nothing
    ("transfer functions block 1 numer 2 : uniform -10% +10%\n", 7),
    ("transfer functions block 1 numer 2 : normal sigma 5%\n", 7),
    ("transfer functions gain Kdirect : normal sigma 1%\n"
     "transfer functions block 1 numer 2 : vertex -10% +10%\n", 8),
    ("transfer functions gain Kdirect : uniform -10% +10%\n"
     "transfer functions block 1 numer 2 : uniform -10% +10%\n", 8),
    # ... but with Kcross dispersed too it does: both lines are kept
    ("transfer functions block 1 numer 2 : uniform -10% +10%\n"
     "transfer functions gain Kcross : uniform 0 0.5\n", None),
    ("transfer functions gain Kcross : normal sigma 0.1\n"
     "transfer functions block 1 numer 2 : normal sigma 5% truncated at 2 sigma\n", None),
])
def test_a_line_is_refused_only_when_no_value_of_the_others_lets_it_act(tmp_path, lines, refused):
    """The closed form: y = x2, x2' = -2 x2 - 3 u + Kcross * (n x1), x1' = -x1 + u, so the
    numerator n of block 1 enters A as Kcross * n: no effect while Kcross = 0, an effect once
    Kcross is dispersed."""
    (tmp_path / "lags.Inp").write_text(LAGS)
    path = tmp_path / "d.Inp"
    path.write_text(LAGS_DISPERSION.format(lines=lines))
    if refused is None:
        job = load_job(path)
        assert len(job.plan.lines) == 2
        return
    with pytest.raises(FlixpyError) as e:
        load_job(path)
    assert str(e.value).startswith(f"d.Inp:{refused}: dispersion 'Interaction': transfer functions "
                                   "'Two Lags' block 1 numer 2: 'Two Lags' is the same at both ends")


def test_the_example_files_disperse_only_parameters_that_act():
    for t in (56, 82, 108):
        job = load_job(ROOT / f"examples/Space_Plane/Dispersions/Dispersions_T{t}.Inp")
        names = job.parameter_names
        assert len(names) == 24 and not any("Gyro No 3" in n for n in names)
