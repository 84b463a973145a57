"""What the charts draw: fewer points, never a different curve.

:func:`flixpy.analysis.plots.decimate` keeps the first and last sample of
every run of samples in one cell of a grid of half-pixel cells; each dropped
sample lies in the cell of the kept samples around it.  The tests check that
property on hostile curves, that spikes, NaN breaks and the ends survive, and
that the charts draw their curves through samples of the data."""

import math

import numpy as np
import pytest

from flixpy.analysis.plots import (CELLS_PER_PIXEL, bode_plot, decimate, magnitude_db,
                                   nichols_plot, time_plot)


def cells(v, rng, count, log=False):
    v = np.log10(v) if log else np.asarray(v, dtype=float)
    lo, hi = (math.log10(rng[0]), math.log10(rng[1])) if log else rng
    return np.floor((np.clip(v, lo, hi) - lo) / (hi - lo) * count * CELLS_PER_PIXEL)


def check_runs(x, y, k, xr, yr, W, H, xlog=False):
    """A line whose x is not monotone: every dropped sample shares its cell
    with the kept samples that enclose it."""
    cx, cy = cells(x, xr, W, xlog), cells(y, yr, H)
    assert k[0] == 0 and k[-1] == x.size - 1 and np.all(np.diff(k) > 0)
    for a, b in zip(k[:-1], k[1:]):
        if b - a > 1:
            seg = slice(a, b + 1)
            assert np.all(cx[seg] == cx[a]) and np.all(cy[seg] == cy[a]), (a, b)


def check_columns(x, y, k, xr, W, xlog=False):
    """A line with increasing x: in every half-pixel column the kept samples
    include the first, last, lowest and highest, so every dropped sample lies
    between the kept heights of its own column."""
    cx = cells(x, xr, W, xlog)
    kept = np.zeros(x.size, dtype=bool)
    kept[k] = True
    assert kept[0] and kept[-1]
    for c in np.unique(cx):
        idx = np.flatnonzero(cx == c)
        assert kept[idx[0]] and kept[idx[-1]]
        assert y[idx].min() == y[idx][kept[idx]].min() and y[idx].max() == y[idx][kept[idx]].max()
    assert k.size <= 4 * np.unique(cx).size


@pytest.mark.parametrize("seed", range(5))
def test_dropped_samples_stay_within_a_cell_of_the_drawn_line(seed):
    rng = np.random.default_rng(seed)
    n = 44000
    x = np.linspace(0.0, 1.0, n)
    y = np.cumsum(rng.standard_normal(n)) * 0.01
    y[rng.integers(0, n, 5)] += 50.0                  # one-sample spikes
    xr, yr = (0.0, 1.0), (float(y.min()), float(y.max()))
    k = decimate(x, y, xr, yr, 800, 600)                # increasing x: per column
    check_columns(x, y, k, xr, 800)
    assert k.size < n / 6                               # far fewer points
    assert y.max() in y[k]                              # the spike is drawn at its height
    # the same samples in a loop (x not monotone): per cell
    theta = np.linspace(0, 6 * np.pi, n)
    xs, ys = np.cos(theta) * (1 + 0.3 * y / y.max()), np.sin(theta)
    k = decimate(xs, ys, (-1.5, 1.5), (-1, 1), 800, 600)
    check_runs(xs, ys, k, (-1.5, 1.5), (-1, 1), 800, 600)
    assert k.size < n


def test_a_resonance_on_a_log_grid_keeps_its_peak():
    w = np.logspace(-3, 3, 44000)
    s = 1j * w
    h = 1.0 / (s * s + 2 * 1e-4 * 20.0 * s + 400.0)     # zeta 1e-4 at 20 rad/s
    db = magnitude_db(h)
    k = decimate(w, db, (w[0], w[-1]), (db.min(), db.max()), 800, 700, xlog=True)
    check_columns(w, db, k, (w[0], w[-1]), 800, xlog=True)
    assert np.argmax(db) in k
    assert k.size < 5000


def test_nan_breaks_and_off_axis_points():
    x = np.linspace(-360, 0, 1000)
    y = np.sin(x / 20.0) * 100.0                        # beyond a +-60 dB window
    y[500] = np.nan
    for xs in (x, x[::-1].copy()):                      # per column, and per cell
        k = decimate(xs, y, (-360.0, 0.0), (-60.0, 60.0), 800, 650)
        assert {499, 500, 501} <= set(k.tolist())       # the break and its neighbours


def test_short_lines_are_kept_whole():
    assert list(decimate([1.0, 2.0], [3.0, 4.0], (1, 2), (3, 4), 10, 10)) == [0, 1]
    x = np.arange(50.0)
    assert decimate(x, x, (0, 49), (0, 49), 800, 600).size == 50     # every sample its own cell


def test_charts_draw_samples_of_the_data():
    w = np.logspace(-3, 3, 44000)
    s = 1j * w
    h = 40.0 * (s + 1) / ((s * s - 1) * (0.05 * s + 1)) * (1 + 0.5 / (s * s + 0.02 * s + 100))
    fig = bode_plot([("L", w, h)])
    (mag,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "curve"]
    x = np.asarray(mag.get_xdata())
    assert x.size < 8000 and x[0] == w[0] and x[-1] == w[-1] and np.all(np.isin(x, w))
    db = magnitude_db(h)
    assert db.max() in np.asarray(mag.get_ydata())
    full = bode_plot([("L", w, h)], decimate_lines=False)
    (ln,) = [ln for ln in full.axes[0].get_lines() if ln.get_gid() == "curve"]
    assert ln.get_xdata().size == w.size
    fig = nichols_plot([("L", w, h)])
    (ln,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "curve"]
    assert len(ln.get_xdata()) < 8000
    t = np.arange(45001) * 0.01
    fig = time_plot(t, {"y (ft)": np.sin(t) * np.exp(-t / 100)})
    (ln,) = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "series"]
    assert len(ln.get_xdata()) < 45001 / 3 and np.all(np.isin(ln.get_xdata(), t))


def test_legend_goes_where_no_curve_is():
    """The cheap 'best' placement: the legend box covers no drawn point when
    some place is free (here only the lower right is)."""
    t = np.linspace(0, 90, 9001)
    y1 = -0.11 * np.exp(-((t - 8) / 4) ** 2) + 0.003 * (t > 20)
    y2 = -0.06 * np.exp(-((t - 7) / 4) ** 2)
    fig = time_plot(t, {"alpha (deg)": y1, "beta (deg)": y2})
    fig.canvas.draw()
    ax = fig.axes[0]
    box = ax.get_legend().get_window_extent(fig.canvas.get_renderer())
    for ln in ax.get_lines():
        xy = ln.get_transform().transform(np.asarray(ln.get_xydata()))
        assert not np.any((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1)
                          & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1))
