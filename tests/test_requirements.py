"""Requirements as data: the TOML format, the checks, --require on margins and report.

The verdicts are checked against margins known in closed form or from
python-control: a threshold just below the true value passes, just above it
fails."""

import json
import math

import numpy as np
import pytest

from cli_helper import run_cli
from conftest import EXAMPLES
from flixpy import FlixpyError, System
from flixpy.analysis.margins import margins
from flixpy.analysis.requirements import (checks_text, condition_of, load_requirements,
                                          parse_requirements)
from test_report import write_models

control = pytest.importorskip("control")

OL = "Open-Loop System at T=20 sec"


def tf_system(num, den, title="Open-Loop System at T=1 sec"):
    s = control.ss(control.tf(num, den))
    return System(title, s.A, s.B, s.C, s.D)


def third_order(K=2.0):
    """K / (s (s + 1) (s + 2)): GM 20 log10(6/K) at sqrt(2) rad/s."""
    return tf_system([K], [1, 3, 2, 0])


def check(text, m, condition=None):
    return {c.key: c for c in parse_requirements(text, "r.toml").check(m, condition)}


def test_shipped_requirements_file():
    req = load_requirements(EXAMPLES / "requirements.toml")
    d = req.default
    assert d["gain_margin"] == [{"from": 0.0, "to": math.inf, "increase_db": 6.0,
                                 "reduction_db": 6.0}]
    assert d["phase_margin"] == [{"from": 0.0, "to": 10.0, "min_deg": 30.0},
                                 {"from": 10.0, "to": math.inf, "min_deg": 45.0}]
    assert d["closed_loop_max_real"] == 0.0 and d["disk_margin_alpha"] == 0.4
    assert [p["modes"] for p in d["peaks"]] == [["slosh"], ["flex"]]


@pytest.mark.parametrize("K", [1.0, 2.0, 4.0])
def test_gain_margin_threshold_flips_at_the_true_margin(K):
    m = margins(third_order(K))
    gm_db = 20 * math.log10(6 / K)
    gm, _, _, _, _, _ = control.stability_margins(control.tf([K], [1, 3, 2, 0]))
    assert gm_db == pytest.approx(20 * math.log10(gm), abs=1e-6)
    for need, ok in ((gm_db - 0.01, True), (gm_db + 0.01, False)):
        c = check(f"[default]\ngain_margin = [{{ from = 0.0, to = inf, increase_db = {need}, "
                  "reduction_db = 6.0 }]", m)["gain_margin[0]"]
        assert c.passed == ok and c.value == pytest.approx(gm_db, abs=1e-9)


def test_reduction_margin_and_band():
    # conditionally stable: a gain-reduction crossover at low frequency
    wa, za = 30.0, 0.5
    num = np.polymul(np.polymul([2.0, 1.0], [1.0, 0.4]), [4.0 * wa * wa])
    den = np.polymul(np.polymul([1.0, 0.0], [1.0, 0.0, -1.5]), [1.0, 2 * za * wa, wa * wa])
    m = margins(tf_system(num, den))
    red = [p for p in m.phase_crossovers if p.kind == "gain reduction"][0]
    inc = [p for p in m.phase_crossovers if p.kind == "gain increase"][0]
    r = -red.gain_margin_db
    text = ("[default]\ngain_margin = [{ from = 0.0, to = 1.0, increase_db = 100.0, "
            f"reduction_db = {r - 0.01} }}]")
    assert check(text, m)["gain_margin[0]"].passed        # the increase one is out of band
    text = text.replace(f"{r - 0.01}", f"{r + 0.01}")
    c = check(text, m)["gain_margin[0]"]
    assert not c.passed and c.value == pytest.approx(red.gain_margin_db)
    c = check("[default]\ngain_margin = [{ from = 1.0, to = inf, increase_db = "
              f"{inc.gain_margin_db + 0.01}, reduction_db = 0.0 }}]", m)["gain_margin[0]"]
    assert not c.passed and "violated" in c.detail


def test_phase_margin_bands_closed_form():
    # K / (s (s + 1)): PM = 90 - atan(wc) at wc^2 = (sqrt(1 + 4K^2) - 1)/2
    K = 1.0
    wc = math.sqrt((math.sqrt(1 + 4 * K * K) - 1) / 2)
    pm = 90 - math.degrees(math.atan(wc))
    m = margins(tf_system([K], [1, 1, 0]))
    assert check(f"[default]\nphase_margin = [{{ min_deg = {pm - 0.01} }}]", m)[
        "phase_margin[0]"].passed
    c = check(f"[default]\nphase_margin = [{{ min_deg = {pm + 0.01} }}]", m)["phase_margin[0]"]
    assert not c.passed and c.value == pytest.approx(pm, abs=1e-9)
    c = check(f"[default]\nphase_margin = [{{ from = {wc + 0.1}, min_deg = 89 }}]", m)[
        "phase_margin[0]"]
    assert c.passed and c.value is None            # no crossover in the band


def test_closed_loop_disk_delay_and_peaks():
    m = margins(third_order(2.0))
    c = check("[default]\nclosed_loop_max_real = 0.0\ndisk_margin_alpha = 0.1\n"
              "delay_margin_s = 0.01", m)
    assert all(x.passed for x in c.values())
    top = max(e.real for e in np.linalg.eigvals(third_order(2.0).A
                                               - third_order(2.0).B @ third_order(2.0).C))
    assert c["closed_loop_max_real"].value == pytest.approx(top, rel=1e-9)
    assert not check(f"[default]\nclosed_loop_max_real = {top - 1e-6}", m)[
        "closed_loop_max_real"].passed
    assert not check(f"[default]\ndisk_margin_alpha = {m.disk.alpha + 1e-6}", m)[
        "disk_margin_alpha"].passed
    unstable = margins(third_order(10.0))                       # K > 6
    assert not check("[default]\nclosed_loop_max_real = 10.0", unstable)[
        "closed_loop_max_real"].passed
    # a rigid PD loop in parallel with a flex pair (zeta 0.002, labelled states),
    # the flex peak gain-stabilized at about -12 dB
    wf, zf = 20.0, 0.002
    rigid = tf_system(np.polymul([2.0, 1.0], [60.0]), np.polymul([1.0, 0.0, 0.0], [1.0, 60.0]))
    Af = np.array([[0.0, 1.0], [-wf * wf, -2 * zf * wf]])
    A = np.block([[rigid.A, np.zeros((3, 2))], [np.zeros((2, 3)), Af]])
    L = System("flex", A, np.vstack([rigid.B, [[0.0], [1.0]]]),
               np.hstack([rigid.C, [[0.0, 0.016]]]), rigid.D,
               states=["Pitch Attitude (rad)", "Pitch Rate (rad/sec)", "Actuator state",
                       "Flex Mode 1 Displacement", "Flex Mode 1 Rate"])
    mf = margins(L)
    (pk,) = [p for p in mf.peaks if p.mode_class == "flex"]
    assert pk.magnitude_db < -6
    ok = check(f"[default]\npeaks = [{{ modes = ['flex'], gain_db = {-pk.magnitude_db - 0.01} }}]",
               mf)["peaks[0]"]
    bad = check(f"[default]\npeaks = [{{ modes = ['flex'], gain_db = {-pk.magnitude_db + 0.01} }}]",
                mf)["peaks[0]"]
    assert ok.passed and not bad.passed
    # ... or phase-stabilized when far enough from -180
    assert check(f"[default]\npeaks = [{{ modes = ['flex'], gain_db = 30, "
                 f"phase_deg = {pk.phase_distance_deg - 0.01} }}]", mf)["peaks[0]"].passed
    assert check("[default]\npeaks = [{ modes = ['slosh'], gain_db = 30 }]", mf)["peaks[0]"].passed


def test_overrides_by_condition_and_loop():
    text = """
title = "t"
[default]
disk_margin_alpha = 0.1
closed_loop_max_real = 0.0

[[override]]
condition = "T=1 sec"
disk_margin_alpha = 100.0

[[override]]
condition = ["T=1 sec", "T=2 sec"]
loop = "pitch"
disk_margin_alpha = false
"""
    m = margins(third_order(2.0))
    assert condition_of(m.title) == "T=1 sec"
    c = check(text, m)
    assert not c["disk_margin_alpha"].passed                 # the T=1 override applies
    m.axis = "pitch"
    c = check(text, m)
    assert "disk_margin_alpha" not in c and "closed_loop_max_real" in c   # removed for pitch
    c = check(text, m, condition="T=3 sec")
    assert c["disk_margin_alpha"].passed                     # default only


@pytest.mark.parametrize("text, match", [
    ("[default]\ngain_margn = 6", "unknown requirement 'gain_margn'"),
    ("[default]\ndisk_margin_alpha = 'big'", "expected a number"),
    ("[default]\ndisk_margin_alpha = -1", "non-negative"),
    ("[default]\nphase_margin = [{ min_deg = 30, below = 10 }]", "unknown key 'below'"),
    ("[default]\nphase_margin = [{ from = 10, to = 1, min_deg = 30 }]", "from < to"),
    ("[default]\ngain_margin = [{ increase_db = 6 }]", "missing reduction_db"),
    ("[default]\npeaks = [{ modes = ['wobble'], gain_db = 6 }]", "modes must be"),
    ("[defaults]\ndisk_margin_alpha = 0.4", "unknown top-level key 'defaults'"),
    ("title = 'nothing'", "no requirements"),
    ("[[override]]\nloop = 1.5\ndisk_margin_alpha = 0.4", "expected a name"),
])
def test_bad_files_give_one_line(text, match):
    with pytest.raises(FlixpyError, match=match) as info:
        parse_requirements(text, "bad.toml")
    assert str(info.value).startswith("bad.toml") and "\n" not in str(info.value)


def test_toml_syntax_error_names_the_line():
    with pytest.raises(FlixpyError) as info:
        parse_requirements("[default]\n\ndisk_margin_alpha = = 0.4\n", "bad.toml")
    assert str(info.value).startswith("bad.toml:3:") and "not valid TOML" in str(info.value)


# ---------------------------------------------------------------------------
# the command line

@pytest.fixture
def models(tmp_path):
    return write_models(tmp_path / "T20" / "Model_T20.h5", 20)


def test_margins_require_pass_and_fail(capsys, models, tmp_path):
    easy = tmp_path / "easy.toml"
    easy.write_text("[default]\nclosed_loop_max_real = 0.0\n")
    code, out, _ = run_cli(capsys, "margins", models, OL, "--grid", 500, "--require", easy)
    assert code == 0 and "all 3 loops PASS" in out and out.count("PASS  closed loop") == 3
    hard = tmp_path / "hard.toml"
    hard.write_text("[default]\nclosed_loop_max_real = 0.0\n[[override]]\nloop = 'yaw'\n"
                    "disk_margin_alpha = 1.99\n")
    code, out, err = run_cli(capsys, "margins", models, OL, "--grid", 500, "--require", hard)
    assert code == 1
    assert "T=20 sec yaw: FAIL" in out and "T=20 sec roll: PASS" in out
    assert "1 of 3 loops FAIL: T=20 sec yaw" in out and "FAIL the requirements" in err
    code, out, _ = run_cli(capsys, "margins", models, OL, "--grid", 500, "--require", hard,
                           "--json")
    assert code == 1
    loops = json.loads(out)["loops"]
    status = {d["axis"]: [r["status"] for r in d["requirements"]] for d in loops}
    assert status["yaw"] == ["PASS", "FAIL"] and status["roll"] == ["PASS"]


def test_margins_require_bad_file_is_one_line(capsys, models, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[default]\ndisk_margin_alpha = [\n")
    code, out, err = run_cli(capsys, "margins", models, OL, "--require", bad)
    assert code == 1 and out == "" and err.count("\n") == 1
    assert err.startswith(f"flixpy: error: {bad}:") and "not valid TOML" in err


def test_report_require_marks_failures(capsys, models, tmp_path):
    hard = tmp_path / "hard.toml"
    hard.write_text("[default]\nclosed_loop_max_real = 0.0\n[[override]]\nloop = 'pitch'\n"
                    "phase_margin = [{ min_deg = 179.0 }]\n")
    out = tmp_path / "r.html"
    code, so, err = run_cli(capsys, "report", models.parent.parent, "--out", out, "--grid", 500,
                            "--t-end", 1, "--require", hard)
    assert code == 1 and str(out) in so
    assert "T=20 sec pitch: FAIL" in so and "1 of 3 loops FAIL" in so
    page = out.read_text()
    assert "<table class='requirements'>" in page
    assert page.count("<tr class='bad'>") == 1 and "FAIL: pitch" in page
    assert "1 of 3 loops FAIL" in page


def test_checks_text_counts():
    req = parse_requirements("[default]\nclosed_loop_max_real = 0.0\n", "r.toml")
    m = margins(third_order(2.0))
    text = checks_text(req, [("a", req.check(m)), ("b", req.check(margins(third_order(10.0))))])
    assert "a: PASS" in text and "b: FAIL" in text and text.endswith("1 of 2 loops FAIL: b")


@pytest.mark.parametrize("text, message", [
    # tools/fuzz_specs.py: a 401-digit whole number reached "internal error: OverflowError: int
    # too large to convert to float", and one of 5000 digits a ValueError inside tomllib
    ("[default]\ndisk_margin_alpha = 1" + "0" * 400,
     "bad.toml: [default] disk_margin_alpha: expected a number, got a whole number of 401 digits"),
    ("[default]\ngain_margin = [ { increase_db = 6.0, reduction_db = -" + "9" * 400 + " } ]",
     "bad.toml: [default] gain_margin[0] reduction_db: expected a number, got a whole number of "
     "400 digits"),
    ("title = 'x'\n[default]\ndisk_margin_alpha = " + "9" * 5000,
     "bad.toml:3: not valid TOML: a whole number of more than 4300 digits"),
])
def test_whole_numbers_beyond_a_double(text, message):
    with pytest.raises(FlixpyError) as info:
        parse_requirements(text, "bad.toml")
    assert str(info.value) == message


def test_a_file_that_is_not_utf8_names_the_line(tmp_path):
    from flixpy.analysis.requirements import load_requirements

    p = tmp_path / "r.toml"
    p.write_bytes(b"title = 'x'\n[default]\ndisk_margin_alpha = 0.4 # caf\xe9\n")
    with pytest.raises(FlixpyError) as info:
        load_requirements(p)
    assert str(info.value) == (f"{p}:3: cannot read the requirements file: byte 0xe9 is not UTF-8 "
                               "text (TOML files are UTF-8)")


# ------------------------------------------------ nesting beyond the reader's stack (issue 23 item 9)
DEEP = [
    ("x = " + "[" * 1000 + "]" * 1000 + "\n", 3, "arrays and inline tables nested more than 100"),
    ("x = " + "{a = " * 20000 + "1" + "}" * 20000 + "\n", 3, "arrays and inline tables nested more than 100"),
    ("x" + ".a" * 20000 + " = 1\n", 3, "dotted keys nested more than 100"),
    ("[x" + ".a" * 5000 + "]\ny = 1\n", 3, "dotted keys nested more than 100"),
]


@pytest.mark.parametrize("body,line,message", DEEP, ids=["arrays", "inline tables", "dotted keys",
                                                         "table header"])
def test_nesting_deeper_than_the_limit_is_one_located_line(capsys, tmp_path, body, line, message):
    p = tmp_path / "deep.toml"
    p.write_text("title = 'deep'\n\n" + body)
    with pytest.raises(FlixpyError) as info:
        load_requirements(p)
    assert str(info.value).startswith(f"{p}:{line}: {message} levels deep"), str(info.value)
    from flixpy.systems_file import SystemsFile, save

    save(SystemsFile([System(OL, [[-1.0]], [[1.0]], [[1.0]], [[0.0]])]), tmp_path / "L.Qdr")
    code, out, err = run_cli(capsys, "margins", tmp_path / "L.Qdr", OL, "--require", p)
    assert code == 1
    assert err.strip().splitlines() == [f"flixpy: error: {info.value}"], err


def test_nesting_at_the_limit_is_read():
    from flixpy.limits import MAX_TOML_DEPTH

    deep = "[" * MAX_TOML_DEPTH + "1.5" + "]" * MAX_TOML_DEPTH
    text = (f"title = 'x'\nnote = {deep}\n"
            f"s = \"{'[' * 500}\"  # {'{' * 500}\nt = '''{'.' * 500}'''\n"
            "[default]\nclosed_loop_max_real = 0.0\n")
    from flixpy.tomlfile import parse_toml
    data = parse_toml(text, "ok.toml", "requirements file")
    assert data["s"] == "[" * 500 and data["t"] == "." * 500
    v = data["note"]
    for _ in range(MAX_TOML_DEPTH):
        (v,) = v
    assert v == 1.5
