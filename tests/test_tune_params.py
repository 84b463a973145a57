"""Free parameters of the tuner: filter shapes read from and written to a
block's coefficients, and the places in a transfer-function dataset (wiring
gains by label or place, filter parameters) -- checked against the
transfer functions written out in closed form."""

import math
from pathlib import Path

import numpy as np
import pytest

from flixpy import datasets as ds
from flixpy.errors import FlixpyError
from flixpy.inp import parse_file
from flixpy.runner import Rebuilder
from flixpy.tuning import filters
from flixpy.tuning.params import format_number, replacements, resolve

# the T82 input as it was before the example was tuned (its numbers are the ones checked here)
T82 = Path(__file__).resolve().parent / "data" / "tune" / "Space_Plane_T82_untuned.Inp"
FCS = "Flight Control System at T=82 sec"


def _tf(num, den, s):
    return np.polyval(num, s) / np.polyval(den, s)


CLOSED_FORM = {
    "lowpass2": lambda p, s: p["k"] * p["wn"] ** 2 / (s * s + 2 * p["zeta"] * p["wn"] * s + p["wn"] ** 2),
    "notch": lambda p, s: p["k"] * (s * s + 2 * p["zeta_num"] * p["wn"] * s + p["wn"] ** 2)
    / (s * s + 2 * p["zeta_den"] * p["wn"] * s + p["wn"] ** 2),
    "leadlag": lambda p, s: p["k"] * (s / p["zero"] + 1) / (s / p["pole"] + 1),
    "lowpass1": lambda p, s: p["k"] * p["w"] / (s + p["w"]),
}


@pytest.mark.parametrize("name", sorted(filters.SHAPES))
def test_shapes_write_the_closed_form_and_read_it_back(name):
    shape = filters.SHAPES[name]
    rng = np.random.default_rng(7)
    # a block of this shape with gain 1.7 at s = 0, leading coefficient 2, the numerator
    # padded to the denominator's length as Flixan writes it
    num, den = {"lowpass2": ([0.0, 0.0, 2 * 1.7 * 25.0], [2.0, 2 * 5.0, 2 * 25.0]),
                "notch": ([2 * 1.7, 2 * 1.7 * 0.1, 2 * 1.7 * 25.0], [2.0, 2 * 4.0, 2 * 25.0]),
                "leadlag": ([2 * 1.7 / 1.0, 2 * 1.7], [2.0 / 9.0, 2.0]),
                "lowpass1": ([0.0, 2 * 1.7 * 3.0], [2.0, 2 * 3.0])}[name]
    for _ in range(5):
        p = {k: float(rng.uniform(0.2, 1.0) if "zeta" in k else rng.uniform(0.5, 40.0))
             for k in shape.params}
        n2, d2 = filters.coefficients(num, den, shape, **p)
        assert len(n2) == len(num) and n2[: len(num) - shape.num_order - 1] == [0.0] * (len(num) - shape.num_order - 1)
        assert d2[0] == pytest.approx(den[0])                    # the leading coefficient kept
        back = filters.parameters(n2, d2, shape)
        for k in shape.params:
            assert back[k] == pytest.approx(p[k], rel=1e-12)
        assert back["k"] == pytest.approx(1.7, rel=1e-12)        # the gain at s = 0 kept
        for s in (0.3j, 2.0j, 17.0j):
            assert _tf(n2, d2, s) == pytest.approx(CLOSED_FORM[name]({**p, "k": 1.7}, s), rel=1e-12)


def test_the_example_filters_are_recognized_with_their_labelled_values():
    fcs = parse_file(T82).find(ds.TransferFunctions, FCS)
    blocks = {b.number: b for b in fcs.blocks}
    lp = filters.parameters(blocks[2].numerator, blocks[2].denominator, filters.SHAPES["lowpass2"])
    assert (lp["wn"], lp["zeta"]) == pytest.approx((5.9, 0.616), rel=1e-5)          # "wn=5.9 z=0.616"
    assert filters.identify(blocks[3].numerator, blocks[3].denominator).name == "notch"
    n = filters.parameters(blocks[3].numerator, blocks[3].denominator, filters.SHAPES["notch"])
    assert (n["wn"], n["zeta_num"], n["zeta_den"]) == pytest.approx((22.1, 0.005, 0.201), rel=1e-4)
    ll = filters.parameters(blocks[6].numerator, blocks[6].denominator, filters.SHAPES["leadlag"])
    assert (ll["zero"], ll["pole"]) == pytest.approx((1.07, 19.1), rel=1e-4)        # (s/1.07+1)/(s/19.1+1)
    with pytest.raises(FlixpyError, match="not a lowpass2"):
        filters.identify(blocks[6].numerator, blocks[6].denominator, "zeta")


def _pitch_tf(sf, s):
    """theta -> DQ of the rebuilt flight control system at s."""
    fcs = sf.system(FCS)
    return complex(fcs.C[1] @ np.linalg.solve(s * np.eye(fcs.n_states) - fcs.A, fcs.B[:, 1]) + fcs.D[1, 1])


def test_free_parameters_replace_the_numbers_the_fcs_is_built_from():
    inp = parse_file(T82)
    km = resolve({"dataset": "Flight Control System", "gain": "Km_the", "factor": [0.5, 2.0]}, inp)
    assert (km.mode, km.nominal, km.log) == ("value", -0.0942, True)
    assert (km.lo, km.hi) == pytest.approx((-0.1884, -0.0471))
    wn = resolve({"dataset": FCS, "block": "Pitch Low-Pass", "field": "wn", "bounds": [2, 30]}, inp)
    z = resolve({"dataset": FCS, "block": 3, "field": "zeta_den", "bounds": [0.1, 0.9]}, inp)
    roll = resolve({"dataset": FCS, "gains": ["Kl_phi", {"block": 4, "input": 4}], "factor": [0.5, 2]}, inp)
    assert roll.mode == "factor" and roll.nominals == [-0.226, -0.716]
    rb = Rebuilder(inp, until=FCS)
    x = [-0.12, 7.5, 0.35, 1.5]
    sf = rb.build(*replacements(inp, [km, wn, z, roll], x))
    # theta -> DQ = -Km_the * LP(s) * Notch(s), written out in closed form with the new values
    for s in (0.2j, 3.0j, 21.0j):
        lp = 7.5 ** 2 / (s * s + 2 * 0.616 * 7.5 * s + 7.5 ** 2)
        notch = (s * s + 2 * 0.005 * 22.1 * s + 22.1 ** 2) / (s * s + 2 * 0.35 * 22.1 * s + 22.1 ** 2)
        assert _pitch_tf(sf, s) == pytest.approx(-0.12 * lp * notch, rel=1e-4)
    fcs = sf.system(FCS)
    # the roll row: phi -> DP = Kl_phi * 1.5 * LPr(s)
    s = 1.0j
    g = complex(fcs.C[0] @ np.linalg.solve(s * np.eye(fcs.n_states) - fcs.A, fcs.B[:, 0]))
    lpr = 29.9 ** 2 / (s * s + 2 * 0.616 * 29.9 * s + 29.9 ** 2)
    assert g == pytest.approx(-0.226 * 1.5 * lpr, rel=1e-4)
    # the file's own datasets are untouched
    assert inp.find(ds.TransferFunctions, FCS).from_inputs[1].gain == -0.0942


def test_unit_coordinates_are_logarithmic_for_bounds_of_one_sign():
    inp = parse_file(T82)
    km = resolve({"dataset": FCS, "gain": "Km_the", "bounds": [-0.4, -0.01]}, inp)
    assert km.from_unit(0.5) == pytest.approx(-0.2 / 3.1623, rel=1e-4)     # geometric mean
    assert km.to_unit(-math.sqrt(0.4 * 0.01)) == pytest.approx(0.5, rel=1e-9)
    assert km.from_unit(km.to_unit(-0.0942)) == pytest.approx(-0.0942, rel=1e-12)
    lin = resolve({"dataset": FCS, "gain": "Kl_bet", "bounds": [-1.0, 2.0]}, inp)
    assert not lin.log and lin.from_unit(0.5) == pytest.approx(0.5)


@pytest.mark.parametrize("decl,message", [
    ({"dataset": "Flight", "gain": "Km_thet", "factor": [0.5, 2]}, "did you mean 'Km_the'"),
    ({"dataset": "Nope", "gain": "Km_the", "factor": [0.5, 2]}, "no transfer-function dataset titled 'Nope'"),
    ({"dataset": FCS, "gain": "Km_the", "bounds": [0.1, 0.2]}, "outside the bounds"),
    ({"dataset": FCS, "gain": "Km_the_int", "factor": [0.5, 2]}, "value in the file is 0"),
    ({"dataset": FCS, "gain": "Km_the", "factor": [2, 3]}, "must contain 1"),
    ({"dataset": FCS, "gain": "Km_the"}, "either 'bounds'"),
    ({"dataset": FCS, "block": "Yaw Lead", "field": "wn", "bounds": [1, 2]}, "not a lowpass2 .* or notch"),
    ({"dataset": FCS, "block": "Pitch", "field": "wn", "bounds": [1, 30]}, "starts the labels of blocks"),
    ({"dataset": FCS, "block": 12, "field": "wn", "bounds": [1, 30]}, "has no block 12"),
    ({"dataset": FCS, "gain": {"block": 2, "input": 9}, "factor": [0.5, 2]}, "no wiring line 2 9"),
    ({"dataset": FCS, "gains": ["Kl_phi", "Kl_phi"], "factor": [0.5, 2]}, "names a wiring line twice"),
])
def test_bad_declarations_say_what_was_expected(decl, message):
    with pytest.raises(FlixpyError, match=message):
        resolve(decl, parse_file(T82))


def test_numbers_are_written_with_the_significant_digits_asked_for():
    assert format_number(-0.094234, 4) == "-0.09423"
    assert format_number(34.81, 6) == "34.81"
    assert format_number(2.0, 4) == "2.0"
    assert format_number(1.5e-5, 3) == "1.5E-05"
    assert float(format_number(math.pi, 8)) == pytest.approx(math.pi, rel=1e-7)


def test_a_value_written_on_its_bound_reads_back_inside_it(tmp_path):
    inp = parse_file(T82)
    z = resolve({"dataset": FCS, "block": "Pitch Low-Pass", "field": "zeta", "bounds": [0.3, 0.9]}, inp)
    (new,) = replacements(inp, [z], [0.9])
    b = new.blocks[1]
    lines = T82.read_text().split("\n")
    for n, text in z.targets[0].text_edit(new, lines, 3).items():
        lines[n - 1] = text
    p = tmp_path / T82.name
    p.write_text("\n".join(lines))
    again = resolve({"dataset": FCS, "block": "Pitch Low-Pass", "field": "zeta", "bounds": [0.3, 0.9]},
                    parse_file(p))
    assert again.nominal == pytest.approx(0.9, rel=1e-12) and again.hi >= 0.9
    assert lines[b.line - 1].startswith("TF. Block # 2 Pitch Low-Pass, wn=5.9 z=0.9 ")


LOOP = Path(__file__).resolve().parent / "data" / "tune" / "lead_double_integrator.Inp"
K_LINE = "  1  1  -1.0  K        loop gain"


def _loop_with(tmp_path, new_lines: str) -> Path:
    text = LOOP.read_text()
    assert K_LINE in text
    p = tmp_path / LOOP.name
    p.write_text(text.replace(K_LINE, new_lines))
    return p


def test_a_label_is_the_word_after_the_gain_also_between_commas(tmp_path):
    """The label rule is the dispersions' ``gain NAME`` (flixpy.parameters): the first
    word after the gain, also on a line whose numbers commas separate, as the parser
    reads it; the value is the one written there."""
    inp = parse_file(_loop_with(tmp_path, "  1,1,-1.0,K        loop gain"))
    k = resolve({"dataset": "Lead-Lag Loop", "gain": "K", "bounds": [-100.0, -0.1]}, inp)
    assert (k.name, k.nominal) == ("K", -1.0)


def test_two_wiring_lines_at_one_place_are_not_one_gain(tmp_path):
    """Two lines from input 1 to block 1: their gains add, so the place names neither
    (as for a dispersion's 'block 1 from input 1'); each is still found by its label."""
    inp = parse_file(_loop_with(tmp_path, K_LINE + "\n  1  1  -0.5  K2"))
    with pytest.raises(FlixpyError, match=r"2 wiring lines .* \(lines 15, 16\): their gains add"):
        resolve({"dataset": "Lead-Lag Loop", "gain": {"block": 1, "input": 1}, "bounds": [-100.0, -0.1]},
                inp)
    k2 = resolve({"dataset": "Lead-Lag Loop", "gain": "K2", "bounds": [-100.0, -0.1]}, inp)
    assert (k2.nominal, k2.targets[0].line) == (-0.5, 16)
