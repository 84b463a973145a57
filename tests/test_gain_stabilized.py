"""The ``gain_stabilized`` requirement: |L| at most -below_db dB over a band.

Checked on loops whose |L| is known in closed form (a pure resonance, a
broad hump of real poles, an integrator with a lag) and on a loop with two
flex modes against python-control's response on a dense grid: the verdict
flips where the closed form says, the value is the band's largest |L|, and
the tuner's slack is negative exactly when the check fails.
"""

import json
import math

import numpy as np
import pytest

from flixpy import FlixpyError, System
from flixpy.analysis.margins import margins
from flixpy.analysis.requirements import parse_requirements
from flixpy.tuning.goals import CLEARANCE_SCALE_DB, margin_slacks

control = pytest.importorskip("control")


def tf_system(num, den, title="Open-Loop System at T=1 sec"):
    s = control.ss(control.tf(num, den))
    return System(title, s.A, s.B, s.C, s.D)


def db(x):
    return 20.0 * math.log10(x)


def check(m, band):
    text = f"[default]\ngain_stabilized = [{{ {band} }}]"
    (c,) = parse_requirements(text, "r.toml").check(m)
    assert c.key == "gain_stabilized[0]"
    return c


# c wf^2 / (s^2 + 2 z wf s + wf^2): |L(0)| = c, peak c / (2 z sqrt(1 - z^2)) at
# wf sqrt(1 - 2 z^2); |L| = 1 where w^2 = wf^2 ((1 - 2z^2) -+ sqrt((1 - 2z^2)^2 - (1 - c^2)))
WF, Z = 20.0, 0.02


def resonance(c):
    return tf_system([c * WF * WF], [1.0, 2 * Z * WF, WF * WF])


def resonance_gain(c, w):
    return c * WF * WF / abs(complex(WF * WF - w * w, 2 * Z * WF * w))


def resonance_crossovers(c):
    a = 1 - 2 * Z * Z
    r = math.sqrt(a * a - (1 - c * c))
    return WF * math.sqrt(a - r), WF * math.sqrt(a + r)


def test_resonance_above_0_db_fails_inside_the_band_passes_outside():
    c = 0.1
    m = margins(resonance(c))
    w1, w2 = resonance_crossovers(c)
    assert sorted(g.frequency for g in m.gain_crossovers) == pytest.approx([w1, w2], rel=1e-9)
    peak = db(c / (2 * Z * math.sqrt(1 - Z * Z)))
    c_in = check(m, "from = 10.0, to = 30.0")
    assert not c_in.passed and c_in.value == pytest.approx(peak, abs=1e-6)
    assert "gain crossovers at" in c_in.detail and "violated" in c_in.detail
    # the band's ends next to the crossovers, 1e-6 relative either side
    for lo, ok in ((w2 * (1 + 1e-6), True), (w2 * (1 - 1e-6), False)):
        got = check(m, f"from = {lo!r}, to = inf")
        assert got.passed == ok, (lo, got.detail)
        assert got.value == pytest.approx(db(resonance_gain(c, lo)), abs=1e-9)
    for hi, ok in ((w1 * (1 - 1e-6), True), (w1 * (1 + 1e-6), False)):
        got = check(m, f"from = 0.0, to = {hi!r}")
        assert got.passed == ok, (hi, got.detail)
        assert got.value == pytest.approx(db(resonance_gain(c, hi)), abs=1e-9)
    # a crossover exactly on 'from' is in the band
    assert not check(m, f"from = {w2!r}").passed


def test_gain_stabilized_resonance_value_and_clearance():
    c = 0.02
    m = margins(resonance(c))
    assert not m.gain_crossovers
    peak = db(c / (2 * Z * math.sqrt(1 - Z * Z)))                 # -6.02 dB
    got = check(m, "from = 5.0, to = inf")
    assert got.passed and got.value == pytest.approx(peak, abs=1e-6)
    assert got.detail.startswith("largest |L|")
    assert check(m, f"from = 5.0, below_db = {-peak - 0.01}").passed
    tight = check(m, f"from = 5.0, below_db = {-peak + 0.01}")
    assert not tight.passed and tight.limit == pytest.approx(peak - 0.01)
    # from 0: |L(0)| = c is no maximum; the peak still is the largest
    assert check(m, "from = 0.0").value == pytest.approx(peak, abs=1e-6)
    # a band above the peak: its lower end is the largest, closed form
    assert check(m, "from = 30.0").value == pytest.approx(db(resonance_gain(c, 30.0)), abs=1e-9)


def test_a_broad_hump_is_judged_though_it_is_no_resonance_peak():
    # K s / ((s + 1)(s + 10)): |L| largest at sqrt(10), K / 11 there
    K = 5.5
    m = margins(tf_system([K, 0.0], [1.0, 11.0, 10.0]))
    assert not m.peaks                                            # real poles: no resonance
    got = check(m, "from = 1.0, to = 10.0")
    assert got.passed and got.value == pytest.approx(db(K / 11), abs=1e-6)
    assert f"{math.sqrt(10):.4g} rad/s" in got.detail
    assert not check(m, f"from = 1.0, to = 10.0, below_db = {-db(K / 11) + 0.01}").passed
    hot = margins(tf_system([4 * K, 0.0], [1.0, 11.0, 10.0]))     # hump at +6 dB
    assert not check(hot, "from = 1.0, to = 10.0").passed


def test_integrator_band_edges_closed_form():
    # K / (s (s + 1)): |L| falls through 1 at wc^2 = (sqrt(1 + 4K^2) - 1)/2
    K = 1.0
    wc = math.sqrt((math.sqrt(1 + 4 * K * K) - 1) / 2)
    m = margins(tf_system([K], [1.0, 1.0, 0.0]))
    lo = wc * (1 + 1e-6)
    below = check(m, f"from = {lo!r}")
    above = check(m, f"from = {wc * (1 - 1e-6)!r}")
    assert below.passed and not above.passed
    assert below.value == pytest.approx(db(K / (lo * math.sqrt(1 + lo * lo))), abs=1e-9)
    assert check(m, "from = 0.0").value == math.inf               # the pole at the origin
    assert check(m, "from = 0.0").detail.startswith("violated")


def two_flex_loop():
    """A rigid PD loop with an actuator lag and two lightly damped flex pairs."""
    rigid = control.tf(np.polymul([2.0, 1.0], [60.0]), np.polymul([1.0, 0.0, 0.0], [1.0, 60.0]))
    flex = (control.tf([0.3, 0.0, 0.0], [1.0, 2 * 0.005 * 15.0, 225.0])
            + control.tf([0.5, 0.0, 0.0], [1.0, 2 * 0.01 * 41.0, 41.0 ** 2]))
    g = rigid * (1 + flex)
    s = control.ss(g)
    return g, System("flex", s.A, s.B, s.C, s.D)


@pytest.mark.parametrize("lo, hi", [(0.5, 5.0), (5.0, math.inf), (10.0, 20.0), (20.0, math.inf),
                                    (14.9, 15.1), (30.0, 100.0)])
def test_largest_gain_against_a_dense_python_control_sweep(lo, hi):
    g, L = two_flex_loop()
    m = margins(L)
    top = m.largest_gain(lo, hi)
    end = min(hi, 1e4)
    w = np.unique(np.concatenate([np.geomspace(lo, end, 200001)]
                                 + [wd + s * np.linspace(-30.0, 30.0, 6001)
                                    for wd, s in ((15.0, 0.075), (41.0, 0.41))]))
    w = w[(w >= lo) & (w <= end)]
    dense = 20 * np.log10(np.abs(g(1j * w)))
    assert top.magnitude_db >= dense.max() - 1e-9
    assert top.magnitude_db <= dense.max() + 1e-4
    k = int(np.argmax(dense))
    assert top.frequency == pytest.approx(w[k], rel=1e-4)


def test_slack_agrees_with_the_check():
    c = 0.02
    m = margins(resonance(c))
    peak = db(c / (2 * Z * math.sqrt(1 - Z * Z)))
    for below in (0.0, 3.0, -peak - 0.01, -peak + 0.01, 12.0):
        req = parse_requirements("[default]\ngain_stabilized = "
                                 f"[{{ from = 5.0, below_db = {below} }}]", "r.toml")
        (s,) = margin_slacks(m, req.default)
        (chk,) = req.check(m)
        assert (s.slack >= 0) == chk.passed
        assert s.value == pytest.approx(chk.value, abs=1e-12) == pytest.approx(peak, abs=1e-6)
        scale = below if below > 0 else CLEARANCE_SCALE_DB
        assert s.slack == pytest.approx((-peak - below) / scale, abs=1e-6)
    hot = margins(resonance(0.1))
    (s,) = margin_slacks(hot, {"gain_stabilized": [{"from": 10.0, "to": 30.0}]})
    assert s.slack < 0


def test_to_dict_carries_the_maxima_not_the_loop():
    m = margins(resonance(0.02))
    d = m.to_dict()
    assert "transfer" not in d and len(d["gain_maxima"]) == 1
    wp = WF * math.sqrt(1 - 2 * Z * Z)
    assert d["gain_maxima"][0]["frequency"] == pytest.approx(wp, rel=1e-6)
    json.dumps(d)


@pytest.mark.parametrize("item, match", [
    ("{ from = 8.0, below_db = -1 }", "non-negative"),
    ("{ from = 8.0, below_db = inf }", "expected a finite number"),
    ("{ from = 8.0, below_db = 'six' }", "expected a number"),
    ("{ from = 8.0, min_db = 3 }", "unknown key 'min_db'"),
    ("{ from = 8.0, to = 8.0 }", "from < to"),
    ("8.0", "expected list of {from, to, below_db}"),
])
def test_bad_tables_give_one_located_line(item, match):
    with pytest.raises(FlixpyError, match=match) as info:
        parse_requirements(f"[default]\ngain_stabilized = [{item}]", "bad.toml")
    msg = str(info.value)
    assert msg.startswith("bad.toml") and "gain_stabilized" in msg and "\n" not in msg
