"""``flixpy tune --write``: the tuned design is an ordinary diff of the input --
the rewritten file parses, reruns with ``flixpy run``, differs from the
original only on the lines of the declared free parameters (and there only in
their numbers), and its rerun margins are the ones the tuner reported."""

import json
from pathlib import Path
import shutil

import numpy as np
import pytest

from cli_helper import run_cli
from conftest import EXAMPLES
from flixpy import datasets as ds
from flixpy.analysis.margins import loop_margins
from flixpy.inp import parse_file
from flixpy.runner import run_file
from flixpy.systems_file import load
from flixpy.tuning import rewrite

# the T82 input as it was before the example was tuned (its numbers are the ones checked here)
T82 = Path(__file__).resolve().parent / "data" / "tune" / "Space_Plane_T82_untuned.Inp"
FCS = "Flight Control System at T=82 sec"
OPEN = "Open-Loop System at T=82 sec"

TUNE = """
requirements = "{req}"
inputs = ["Space_Plane_T82.Inp"]
[options]
starts = 1
max_evaluations = 25
digits = 4
[[free]]
dataset = "Flight Control System"
gain = "Km_the"
factor = [0.5, 2.0]
[[free]]
dataset = "Flight Control System"
gain = "Km_q"
factor = [0.5, 2.0]
[[free]]
name = "roll row"
dataset = "Flight Control System"
gains = ["Kl_phi", "Kl_p", "Kl_psi", "Kl_r"]
factor = [0.8, 1.25]
[[free]]
dataset = "Flight Control System"
block = "Pitch Low-Pass"
field = "wn"
bounds = [2.0, 30.0]
[[free]]
dataset = "Flight Control System"
block = 3
field = "zeta_den"
bounds = [0.1, 0.9]
"""
GAINS = {"Km_the", "Km_q", "Kl_phi", "Kl_p", "Kl_psi", "Kl_r"}
BLOCKS = {2, 3}


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    root = tmp_path_factory.mktemp("tune_write")
    inp = root / "Space_Plane_T82.Inp"
    shutil.copy(T82, inp)
    (root / "t.toml").write_text(TUNE.format(req=(EXAMPLES / "requirements.toml").as_posix()))
    original = inp.read_text()
    return root, inp, original


def test_write_changes_only_the_free_numbers_and_reruns(tuned, capsys):
    root, inp, original = tuned
    code, out, err = run_cli(capsys, "tune", root / "t.toml", "--write", "--json", "--jobs", "1")
    assert code in (0, 1), err
    (res,) = json.loads(out)
    new = inp.read_text()
    assert new != original, err                                # the search improved the design
    old_lines, new_lines = original.split("\n"), new.split("\n")
    assert len(old_lines) == len(new_lines)
    differ = [i + 1 for i, (a, b) in enumerate(zip(old_lines, new_lines)) if a != b]
    assert differ == sorted(res["changed_lines"])

    # every changed line is a declared parameter's: a gain line with its label, or a
    # header / Numer / Denom line of blocks 2 and 3
    a = parse_file(T82).find(ds.TransferFunctions, FCS)
    b = parse_file(inp).find(ds.TransferFunctions, FCS)
    allowed = {}
    for sec in ("from_inputs", "from_blocks", "to_outputs"):
        for g in getattr(a, sec):
            label = old_lines[g.line - 1].split()[3:4]
            if label and label[0] in GAINS:
                allowed[g.line] = "gain"
    for blk in a.blocks:
        if blk.number in BLOCKS:
            allowed.update({blk.line: "header", blk.line + 1: "numer", blk.line + 2: "denom"})
    assert set(differ) <= set(allowed), [old_lines[n - 1] for n in differ if n not in allowed]
    for n in differ:                                           # only the numbers differ
        ta, tb = old_lines[n - 1].split(), new_lines[n - 1].split()
        if allowed[n] == "gain":
            assert ta[:2] + ta[3:] == tb[:2] + tb[3:]
        elif allowed[n] in ("numer", "denom"):
            assert ta[0] == tb[0] and len(ta) == len(tb)

    # the other datasets and the undeclared parts of the FCS are untouched
    for da, db in zip(parse_file(T82).datasets, parse_file(inp).datasets):
        assert (da.KIND, da.title) == (db.KIND, db.title)
        if da.title != FCS:
            assert old_lines[da.line - 1:da.end_line] == new_lines[db.line - 1:db.end_line]
    for sec in ("from_inputs", "from_blocks", "to_outputs"):
        for ga, gb in zip(getattr(a, sec), getattr(b, sec)):
            label = old_lines[ga.line - 1].split()[3:4]
            if not (label and label[0] in GAINS):
                assert ga == gb
    for ba, bb in zip(a.blocks, b.blocks):
        if ba.number not in BLOCKS:
            assert ba == bb

    # the values written are those reported, and the file reruns with 'flixpy run'
    after = {p["name"]: p["after"] for p in res["parameters"]}
    gains = {old_lines[g.line - 1].split()[3]: g.gain for sec in ("from_inputs", "from_blocks")
             for g in getattr(b, sec) if len(old_lines[g.line - 1].split()) > 3}
    assert gains["Km_the"] == pytest.approx(after["Km_the"], rel=1e-12)
    assert gains["Km_q"] == pytest.approx(after["Km_q"], rel=1e-12)
    lp = b.blocks[1]
    assert np.sqrt(lp.denominator[2]) == pytest.approx(after["Pitch Low-Pass wn"], rel=1e-7)
    assert gains["Kl_p"] == pytest.approx(-0.716 * after["roll row"], rel=1e-3)
    run_file(inp, log=lambda m: None)
    ol = load(inp.with_suffix(".h5")).system(OPEN)
    for item in res["after"]["checks"]:
        if item["key"] == "phase_margin[0]" and item["value"] is not None:
            m = loop_margins(ol, item["loop"])
            worst = min((g for g in m.gain_crossovers if g.frequency < 10.0),
                        key=lambda g: abs(g.phase_margin_deg))
            assert worst.phase_margin_deg == pytest.approx(item["value"], abs=1e-6)


def test_rewrite_keeps_crlf_line_ends_and_writes_all_or_nothing(tmp_path):
    p = tmp_path / "a.Inp"
    p.write_bytes(b"LINE one\r\nLINE two\r\n")
    assert rewrite.encode("LINE one\nLINE 2\n", p) == b"LINE one\r\nLINE 2\r\n"
    q = tmp_path / "missing" / "b.Inp"                         # its folder does not exist
    with pytest.raises(Exception):
        rewrite.write_files({p: b"new\r\n", q: b"x"})
    assert p.read_bytes() == b"LINE one\r\nLINE two\r\n"          # the first file not written either


LOOP = Path(__file__).resolve().parent / "data" / "tune" / "lead_double_integrator.Inp"


@pytest.mark.parametrize("written,rewritten", [
    ("  1,1,-1.0,K        loop gain", "  1,1,-2.500,K        loop gain"),      # commas, as the parser reads them
    # a Fortran D exponent, kept (the file's own format); the label as near its column as fits
    ("  1  1  -1.0D+00  K        loop gain", "  1  1  -2.500D+00 K        loop gain"),
])
def test_a_wiring_gain_is_rewritten_however_the_file_writes_its_numbers(tmp_path, written, rewritten):
    from flixpy.tuning.params import replacements, resolve, source_lines

    text = LOOP.read_text()
    assert "  1  1  -1.0  K        loop gain" in text
    p = tmp_path / LOOP.name
    p.write_text(text.replace("  1  1  -1.0  K        loop gain", written))
    inp = parse_file(p)
    k = resolve({"dataset": "Lead-Lag Loop", "gain": "K", "bounds": [-100.0, -0.1]}, inp)
    assert k.nominal == -1.0
    (new,) = replacements(inp, [k], [-2.5])
    lines = source_lines(inp)
    edit = k.targets[0].text_edit(new, lines, 4)
    assert edit == {k.targets[0].line: rewritten}
    lines[k.targets[0].line - 1] = edit[k.targets[0].line]
    p.write_text("\n".join(lines))
    assert resolve({"dataset": "Lead-Lag Loop", "gain": "K", "bounds": [-100.0, -0.1]},
                   parse_file(p)).nominal == -2.5


# ------------------------------------------------- each line keeps its own format (issue 21)
def _edit(decl, value):
    from flixpy.tuning.params import replacements, resolve, source_lines

    inp = parse_file(T82)
    k = resolve(decl, inp)
    (new,) = replacements(inp, [k], [value])
    lines = source_lines(inp)
    out = {}
    for t in k.targets:
        out.update(t.text_edit(new, lines, 4))
    return lines, out


def test_a_gain_keeps_its_digits_and_its_label_column():
    """``-2.0800  Kn_r`` tuned to -2.1 was written ``-2.1  Kn_r``: fewer digits
    than the file's, the label moved left."""
    lines, out = _edit({"dataset": "Flight Control System", "gain": "Kn_r",
                        "bounds": [-4.0, -1.0]}, -2.1)
    (n, text), = out.items()
    assert lines[n - 1] == "  6  6  -2.0800  Kn_r"
    assert text == "  6  6  -2.1000  Kn_r"
    lines, out = _edit({"dataset": "Flight Control System", "gain": "Km_the",
                        "bounds": [-0.5, -0.01]}, -0.108)
    (text,) = out.values()
    assert text.split() == ["2", "2", "-0.1080", "Km_the"]
    assert text.index("Km_the") == lines[427].index("Km_the")


def test_a_lead_lag_stays_normalized_as_the_file_writes_it():
    """The file writes ``(s/z + 1)/(s/p + 1)`` as ``Numer 1/z 1.0``, ``Denom 1/p
    1.0``; a tuned pole was written un-normalized (``Numer 1.2232718 1.3089``,
    ``Denom 0.052356 1.3089``)."""
    lines, out = _edit({"dataset": "Flight Control System", "block": "Yaw Lead-Lag",
                        "field": "pole", "bounds": [5.0, 50.0]}, 25.0)
    assert lines[414:416] == ["Numer  0.93458  1.0", "Denom  0.052356  1.0"]
    numer = [float(x) for x in out[415].split()[1:]]
    denom = [float(x) for x in out[416].split()[1:]]
    assert numer == pytest.approx([0.93458, 1.0], rel=1e-12)        # the zero 1/0.93458 kept
    assert denom == pytest.approx([1 / 25.0, 1.0], rel=1e-7)        # closed form
    assert "(s/1.07+1)/(s/25.0+1)" in out[414]
    # at least the digits the file wrote (0.93458 has five)
    assert all(len(t.replace(".", "").lstrip("0")) >= 5 for t in out[415].split()[1:])
