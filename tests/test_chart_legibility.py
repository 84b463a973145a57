"""Charts that read at a glance (issue 21, "Plots and pages"): labels that do
not sit on each other, keys for the crossing marks, a wrapped phase broken
where the grid cannot follow it, small multiples whose tick labels do not
meet at the joins, step charts sized to the transient with the steady state
against the command and a tracking error flagged."""

from pathlib import Path

import numpy as np
import pytest

from flixpy.analysis.margins import Margins, PhaseCrossover, GainCrossover
from flixpy.analysis.plots import (_break_wraps, bode_plot, nichols_plot,
                                   nichols_small_multiples)
from flixpy.model import System
from test_plots import curves


def _margins_at_zero(gm_db):
    """Margins with a gain-reduction phase crossover at w = 0 (drawn at the left edge)."""
    return Margins(title="x", omega_min=1e-2, omega_max=1e2, n_points=400,
                   gain_crossovers=[GainCrossover(1.0, -140.0, 40.0, 0.7)],
                   phase_crossovers=[PhaseCrossover(0.0, 10 ** (-gm_db / 20), 10 ** (gm_db / 20),
                                                    gm_db, "gain reduction")],
                   gm_low_db=gm_db, gm_low_frequency=0.0, pm_deg=40.0, pm_frequency=1.0)


def _extents(fig, texts):
    r = fig.canvas.get_renderer()
    return [t.get_window_extent(r) for t in texts]


def _overlap(a, b):
    return a.x0 < b.x1 and b.x0 < a.x1 and a.y0 < b.y1 and b.y0 < a.y1


def test_two_gain_margins_at_zero_are_not_drawn_on_each_other():
    c = curves(2)
    fig = bode_plot(c, margins={c[0][0]: _margins_at_zero(-13.6), c[1][0]: _margins_at_zero(-7.4)})
    labels = [t for t in fig.axes[1].texts if t.get_gid() == "margin label"]
    assert [t.get_text().strip() for t in labels] == ["GM -13.6 dB (at 0)", "GM -7.4 dB (at 0)"]
    a, b = _extents(fig, labels)
    assert not _overlap(a, b)


def test_crossing_marks_have_a_key():
    c = curves(1)
    ms = {c[0][0]: _margins_at_zero(-6.0)}
    fig = bode_plot(c, margins=ms)
    keys = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "gain crossover (PM)" in keys and "phase crossover (GM)" in keys
    fig = nichols_plot(c, margins=ms)
    keys = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "gain crossover (PM)" in keys and "phase crossover (GM)" in keys
    assert any(k.startswith("decade of frequency") for k in keys)
    fig = nichols_small_multiples(curves(3), margins={k: ms[c[0][0]] for k, _, _ in curves(3)})
    keys = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
    assert "gain crossover (PM)" in keys and "phase crossover (GM)" in keys


def test_the_phase_is_broken_where_the_grid_does_not_follow_it():
    ph = np.array([-100.0, -120.0, -260.0, -280.0, -350.0, -10.0, -20.0])
    x = np.arange(7.0)
    got, gx = _break_wraps(ph, x, 90.0)
    # NaN before -260 (a 140 deg step) and before -10 (the wrap); none elsewhere
    assert np.flatnonzero(np.isnan(got)).tolist() == [2, 6]
    assert np.isnan(gx).sum() == 2


def test_small_multiple_tick_labels_do_not_meet_at_the_joins():
    fig = nichols_small_multiples(curves(8), ncols=4)
    fig.canvas.draw()
    r = fig.canvas.get_renderer()
    # labels closer than a character's width read as one ("0-360"): 4 px each side
    boxes = [t.get_window_extent(r).expanded(1.0, 1.0).padded(4) for ax in fig.axes
             for t in ax.get_xticklabels() if t.get_visible() and t.get_text()]
    assert boxes
    assert not any(_overlap(a, b) for i, a in enumerate(boxes) for b in boxes[i + 1:])


def test_nichols_frequency_marks_are_legible_over_the_grid():
    fig = nichols_plot(curves(1), ngrid=True, freq_marks=True)
    marks = [t for t in fig.axes[0].texts if t.get_gid() == "freqmark label"]
    assert marks and all(t.get_fontsize() >= 8 and t.get_bbox_patch() is not None
                         and t.get_zorder() > 3 for t in marks)


# -------------------------------------------------------------- report step charts
def _closed_loop(gain):
    """Pitch attitude follows its command through gain / (s + 1): the steady
    state is ``gain`` times the command (closed form)."""
    return System("Closed-Loop Simulation System at T=1 sec", [[-1.0]], [[gain]], [[1.0]],
                  [[0.0]], inputs=["Pitch Attitude Command (rad)"],
                  outputs=["Pitch Attitude (theta) (radians)"])


@pytest.mark.parametrize("gain,flag", [(0.8, True), (1.0, False)])
def test_report_flags_a_tracking_error_and_shows_the_transient(gain, flag):
    from flixpy.analysis import report as rep

    cond = rep.Condition("T=1 sec", Path("x.h5"), None, _closed_loop(gain))
    opt = rep.ReportOptions(jobs=1, t_end=200.0)
    res = rep.analyze_closed_loop(cond, opt)
    (tr,) = res.step["tracking"]
    assert tr["final"] == pytest.approx(gain * 1.0, rel=1e-9)       # deg: 1 deg command
    assert tr["flag"] is flag
    # the transient: the half-command time ln(1/(1 - 0.5/gain)) after the step, times 4,
    # at least 20 s; not the 200 s of the simulation
    assert res.step["shown_to"] == pytest.approx(20.0)
    page = rep._condition_html(res, opt)
    assert ("TRACKING ERROR" in page) is flag
    assert "the final values marked are those at 200 s" in page
