"""Bode, Nichols and time-history charts written to files (no window).

Every function builds a :class:`matplotlib.figure.Figure` directly (no
``pyplot``, no global state, no display needed), saves it when ``path`` is
given -- PNG, PDF or SVG chosen by the file extension -- and returns the
Figure so callers and tests can inspect it.

A *curve* is ``(label, omega, response)``: frequencies in rad/s and the
complex SISO response at those frequencies (e.g. the loop transfer
``L = -G`` of one opened loop from :func:`flixpy.analysis.loops.loop_transfer`
evaluated with :func:`flixpy.analysis.freq.system_freq_response`), so the
plots never recompute a response.  Several curves on one chart compare
flight conditions (the seed puts T56, T82 and T108 on one Nichols chart).

Lines that draw data carry ``gid="curve"`` (frequency curves) or
``gid="series"`` (time histories); reference lines and markers carry other
gids (``"margin"``, ``"reference"``, ``"critical"``, ``"freqmark"``,
``"ngrid"``, ``"unit circle"``), so the number of data lines can be counted
on the Figure.  Titles are wrapped to fit the figure's width; frequencies are
drawn in rad/s, or in Hz with ``hz=True`` (flex and slosh modes are quoted
in Hz).

Curves and time histories are drawn through fewer points than they have
(:func:`decimate`): a line of 44 000 frequencies on a chart 800 pixels wide
is drawn through the lowest, highest, first and last sample of every
half-pixel column (a Nichols curve: where it moves to another half-pixel
cell), so every sample lies within about half a pixel of the drawn line and
every drawn point is a sample.  What is computed from the data (margins,
marks, peaks, tables) always uses all of it; only the drawing is thinned.
"""

from __future__ import annotations

import math
import re
import textwrap
from pathlib import Path

import numpy as np

from ..errors import FlixpyError

__all__ = ["bode_plot", "nichols_plot", "nichols_small_multiples", "nyquist_plot", "time_plot", "save_figure", "FORMATS",
           "nichols_phase", "bode_phase", "magnitude_db", "wrap_phase", "label_unit",
           "unit_panels", "decimate", "CELLS_PER_PIXEL"]

#: File extensions accepted by :func:`save_figure` and the matplotlib format.
FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}


def _figure(width=8.0, height=6.0):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


#: Cells per pixel (at the figure's dpi, along each axis) of :func:`decimate`'s grid.
CELLS_PER_PIXEL = 2


def decimate(x, y, x_range, y_range, width_px: float, height_px: float,
             xlog: bool = False, ylog: bool = False) -> np.ndarray:
    """Indices of the samples of the line ``(x, y)`` to draw.

    ``x_range`` is cut into ``width_px * CELLS_PER_PIXEL`` columns and
    ``y_range`` into ``height_px * CELLS_PER_PIXEL`` rows (in ``log10`` where
    ``xlog`` / ``ylog``); with the figure's size in pixels and ranges no wider
    than the axes' limits (the data's range is), a cell is at most half a
    pixel.  Points outside a range are clamped to its edge for the grid
    (they are drawn where they are: off the axes).  Every NaN, which breaks a
    line, is kept with its neighbours; so are the first and last samples.

    * ``x`` increasing (a Bode diagram, a time history): in every column the
      first, last, lowest and highest sample (the M4 rule).  The drawn line
      spans the same heights in every column as the full line, so every
      dropped sample lies within half a pixel of it; at most four samples
      per column.
    * otherwise (a Nichols chart): the first and last sample of every run of
      consecutive samples in one cell.  A dropped sample lies in the cell of
      the two kept samples around it, so within one cell of the drawn line.

    Returns
    -------
    ndarray of int
        Increasing indices into ``x`` and ``y``.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    n = x.size
    if n <= 2:
        return np.arange(n)

    def cells(v, rng, log, count):
        lo, hi = (float(rng[0]), float(rng[1]))
        with np.errstate(divide="ignore", invalid="ignore"):
            if log:
                v, lo, hi = np.log10(v), math.log10(lo), math.log10(hi)
            span = hi - lo
            if not (math.isfinite(span) and span > 0):
                return np.where(np.isnan(v), np.nan, 0.0)
            return np.floor((np.clip(v, lo, hi) - lo) / span * (count * CELLS_PER_PIXEL))

    cx = cells(x, x_range, xlog, width_px)
    cy = cells(y, y_range, ylog, height_px)
    keep = np.zeros(n, dtype=bool)
    keep[0] = keep[-1] = True
    broken = np.isnan(cx) | np.isnan(cy)
    keep |= broken
    keep[1:] |= broken[:-1]
    keep[:-1] |= broken[1:]
    finite_x = x[~np.isnan(x)]
    if np.all(np.diff(finite_x) >= 0):
        # M4: runs of one column (a NaN ends a run), their first, last, min, max
        col = np.where(broken, -1.0, cx)
        start = np.ones(n, dtype=bool)
        start[1:] = (col[1:] != col[:-1]) | broken[1:] | broken[:-1]
        seg = np.cumsum(start) - 1
        first = np.flatnonzero(start)
        last = np.append(first[1:] - 1, n - 1)
        keep[first] = keep[last] = True
        yy = np.where(broken, 0.0, y)
        order = np.lexsort((yy, seg))                  # by segment, then by height
        seg_sorted = seg[order]
        lo_end = np.flatnonzero(np.r_[True, seg_sorted[1:] != seg_sorted[:-1]])
        hi_end = np.append(lo_end[1:] - 1, n - 1)
        keep[order[lo_end]] = keep[order[hi_end]] = True
    else:
        moved = (cx[1:] != cx[:-1]) | (cy[1:] != cy[:-1])
        keep[1:] |= moved            # first of a run
        keep[:-1] |= moved           # last of a run
    return np.flatnonzero(keep)


def _finite_range(*arrays):
    v = np.concatenate([np.asarray(a, dtype=float).ravel() for a in arrays])
    v = v[np.isfinite(v)]
    return (float(v.min()), float(v.max())) if v.size else (0.0, 1.0)


def _fig_px(fig):
    """Width and height of the figure in pixels (an upper bound of any axes')."""
    w, h = fig.get_size_inches()
    return w * fig.dpi, h * fig.dpi


def _fit_width(text_artist, fraction=0.88):
    """Wrap a title onto as many lines as it needs to fit within ``fraction``
    of the figure's width (a long system title is otherwise cut off at both
    edges of the image).  Measures the text only: no figure draw."""
    fig = text_artist.figure
    text = text_artist.get_text()
    renderer = fig.canvas.get_renderer()
    avail = fraction * fig.bbox.width
    width = text_artist.get_window_extent(renderer).width
    chars = max(10, int(len(text) * avail / width)) if width > avail else 0
    while chars:
        text_artist.set_text("\n".join(textwrap.wrap(text, chars)))
        if text_artist.get_window_extent(renderer).width <= avail or chars <= 10:
            break
        chars -= max(1, chars // 10)
    return text_artist


def _set_title(ax, text):
    return _fit_width(ax.set_title(text))


def _layout(fig, title, left=0.85, right=0.2, bottom=0.55, hspace=0.1, wspace=0.25,
            top_extra=0.0):
    """Fixed margins in inches (room for tick labels and axis labels, and at
    the top for the wrapped ``title`` artist and ``top_extra`` inches more,
    e.g. for panel titles under a figure title); a constant-cost replacement
    of ``tight_layout``, which measures every artist and costs as much as
    the drawing itself."""
    w, h = fig.get_size_inches()
    lines = title.get_text().count("\n") + 1 if title is not None and title.get_text() else 0
    size = title.get_fontsize() if title is not None else 0.0
    top_in = lines * size * 1.3 / 72.0 + 0.2 + top_extra
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h,
                        top=1.0 - top_in / h, hspace=hspace, wspace=wspace)


def _place_legends(fig):
    """Put every legend of the figure where it covers the fewest drawn
    points: matplotlib's ``loc="best"`` rule (the ten standard places, in
    its order), counted over the lines' vertices and the texts' anchors in
    one vectorized pass per axes instead of artist by artist (which costs a
    quarter of drawing a chart).  Call after the layout is final."""
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is None:
            continue
        ax.get_xlim(), ax.get_ylim()          # the autoscaled limits: transData final
        pts = []
        for ln in ax.get_lines():
            xy = np.asarray(ln.get_xydata(), dtype=float)
            if xy.size:
                pts.append(ln.get_transform().transform(xy))
        for t in ax.texts:
            pts.append(t.get_transform().transform(np.atleast_2d(t.get_position())))
        pts = np.concatenate(pts) if pts else np.zeros((0, 2))
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        box = leg.get_window_extent(renderer)
        w, h = box.width, box.height
        a = ax.bbox
        pad = leg.borderaxespad * leg.prop.get_size_in_points() * fig.dpi / 72.0
        x0, x1, xc = a.x0 + pad, a.x1 - pad - w, a.x0 + (a.width - w) / 2
        y0, y1, yc = a.y0 + pad, a.y1 - pad - h, a.y0 + (a.height - h) / 2
        # matplotlib's location codes 1..10 and their lower-left corners
        corners = {1: (x1, y1), 2: (x0, y1), 3: (x0, y0), 4: (x1, y0), 5: (x1, yc),
                   6: (x0, yc), 7: (x1, yc), 8: (xc, y0), 9: (xc, y1), 10: (xc, yc)}
        best, fewest = 1, None
        for code, (cx, cy) in corners.items():
            inside = int(np.count_nonzero((pts[:, 0] >= cx) & (pts[:, 0] <= cx + w)
                                          & (pts[:, 1] >= cy) & (pts[:, 1] <= cy + h)))
            if fewest is None or inside < fewest:
                best, fewest = code, inside
                if inside == 0:
                    break
        leg.set_loc(best)


def _finish(fig, title, path, **layout):
    """Lay the figure out (:func:`_layout`), place its legends, save it when
    a path is given; return it."""
    _layout(fig, title, **layout)
    _place_legends(fig)
    if path is not None:
        save_figure(fig, path)
    return fig


def _user_axes(ax, count: int, what: str) -> list:
    """The axes given as ``ax=``: one Axes, or a sequence of ``count``."""
    axes = list(np.ravel(np.asarray(ax, dtype=object))) if isinstance(
        ax, (list, tuple, np.ndarray)) else [ax]
    if len(axes) != count:
        raise FlixpyError(f"{what} draws into {count} axes; ax= gave {len(axes)}")
    if not all(hasattr(a, "plot") and getattr(a, "figure", None) is not None for a in axes):
        raise FlixpyError(f"{what}: ax= must be matplotlib Axes")
    return axes


def _user_finish(axes, title, path) -> list:
    """Finish a chart drawn into the caller's axes: the title on the first,
    legends where they cover least (matplotlib's "best"), the file written
    when asked; the caller's figure layout is left alone.  Returns the data
    lines (gid "curve" or "series"), as matplotlib's own plot functions do."""
    if title:
        axes[0].set_title(title)
    for a in axes:
        leg = a.get_legend()
        if leg is not None:
            leg.set_loc("best")
    if path is not None:
        save_figure(axes[0].figure, path)
    return [ln for a in axes for ln in a.get_lines() if ln.get_gid() in ("curve", "series")]


def _log_axis(ax, which="x"):
    """A log frequency axis drawn cheaply: labelled ticks at the decades
    (plain numbers: 0.001 ... 1000), minor grid lines at 2..9 x 10^k as one
    collection instead of a tick artist each."""
    from matplotlib.collections import LineCollection
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    axis = ax.xaxis if which == "x" else ax.yaxis
    axis.set_major_locator(LogLocator(base=10.0, numticks=30))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:g}"))
    axis.set_minor_locator(NullLocator())
    lo, hi = ax.get_xlim() if which == "x" else ax.get_ylim()
    if not (lo > 0 and hi > lo):
        return
    ks = range(int(math.floor(math.log10(lo))), int(math.ceil(math.log10(hi))) + 1)
    pos = [m * 10.0 ** k for k in ks for m in range(2, 10) if lo <= m * 10.0 ** k <= hi]
    segs = [[(v, 0.0), (v, 1.0)] if which == "x" else [(0.0, v), (1.0, v)] for v in pos]
    tr = ax.get_xaxis_transform() if which == "x" else ax.get_yaxis_transform()
    lc = LineCollection(segs, transform=tr, colors="0.85", linewidths=0.3, zorder=0.5)
    lc.set_gid("minor grid")
    ax.add_collection(lc, autolim=False)


def _freq_axis(w, hz):
    """(x values, axis label, unit text) of a frequency axis."""
    if hz:
        return np.asarray(w) / (2.0 * math.pi), "Frequency (Hz)", "Hz"
    return np.asarray(w), "Frequency (rad/s)", "rad/s"


def _fmt_freq(w, hz):
    return f"{w / (2 * math.pi):.3g} Hz" if hz else f"{w:.3g} rad/s"


def save_figure(fig, path) -> Path:
    """Save a Figure as PNG, PDF or SVG by the extension of ``path``.

    Raises
    ------
    FlixpyError
        For another extension, or when the file cannot be written (a missing
        or read-only folder: the message says which).
    """
    path = Path(path)
    fmt = FORMATS.get(path.suffix.lower())
    if fmt is None:
        raise FlixpyError(f"{path}: unknown plot format '{path.suffix}'; "
                          "use .png, .pdf or .svg")
    import io

    from ..transaction import write_file

    # no time stamps: the same chart gives the same file
    kw = {"svg": {"metadata": {"Date": None}}, "pdf": {"metadata": {"CreationDate": None}}}
    buf = io.BytesIO()
    fig.savefig(buf, format=fmt, **kw.get(fmt, {}))
    # replaced atomically; no folder is created (flixpy creates only what is named)
    write_file(path, buf.getvalue(), hint=" (give the plot a path in a writable folder)")
    return path


def _check_curve(curve):
    try:
        label, omega, resp = curve
    except (TypeError, ValueError):
        raise FlixpyError("a curve is (label, omega, complex response)") from None
    w = np.asarray(omega, dtype=float).ravel()
    h = np.asarray(resp, dtype=complex).ravel()
    if w.size != h.size or w.size < 2:
        raise FlixpyError(f"curve '{label}': {w.size} frequencies but {h.size} "
                          "response values (need the same number, at least 2)")
    if np.any(w <= 0):
        raise FlixpyError(f"curve '{label}': frequencies must be positive (rad/s)")
    return str(label), w, h


def _check_curves(curves):
    out = [_check_curve(c) for c in curves]
    if not out:
        raise FlixpyError("no curves to plot")
    return out


def magnitude_db(h) -> np.ndarray:
    """``20 log10 |h|`` (``-inf`` where ``h`` is 0)."""
    with np.errstate(divide="ignore"):
        return 20.0 * np.log10(np.abs(np.asarray(h)))


def nichols_phase(h) -> np.ndarray:
    """Continuous (unwrapped) phase in degrees, shifted by a multiple of
    360 deg so that its median lies in (-360, 0]: the branch on which the
    critical point of a negative-feedback loop is -180 deg."""
    ph = np.degrees(np.unwrap(np.angle(np.asarray(h, dtype=complex))))
    if ph.size:
        med = float(np.median(ph))
        ph = ph - 360.0 * math.ceil(med / 360.0)
    return ph


#: Largest span (deg) of an unwrapped phase that :func:`bode_phase` draws
#: as one continuous curve; beyond it the phase is wrapped into [-360, 0).
UNWRAPPED_SPAN_MAX = 720.0


def bode_phase(h, mode: str = "auto"):
    """Phase (deg) of a response for a Bode chart, and whether it is wrapped.

    Parameters
    ----------
    h : array_like
        Complex response along an increasing frequency grid.
    mode : {"auto", "unwrap", "wrap"}
        ``"unwrap"``: continuous along the grid (:func:`nichols_phase`, the
        branch on which the critical point is -180 deg); ``"wrap"``: wrapped
        into [-360, 0); ``"auto"`` (default): continuous unless it spans more
        than :data:`UNWRAPPED_SPAN_MAX` degrees (high-order lags, delays, many
        flex modes), where one continuous curve would squeeze the region
        around -180 deg into a sliver.

    Returns
    -------
    (ndarray, bool)
        Phases and True when they are wrapped (break the line at the jumps).
    """
    if mode not in ("auto", "unwrap", "wrap"):
        raise FlixpyError(f"phase mode must be 'auto', 'unwrap' or 'wrap', got {mode!r}")
    ph = nichols_phase(h)
    span = float(np.ptp(ph)) if ph.size else 0.0
    if mode == "wrap" or (mode == "auto" and span > UNWRAPPED_SPAN_MAX):
        return wrap_phase(ph), True
    return ph, False


def _margin_points(m, w, ph_curve):
    """(phase, dB, text, kind, summary) of the crossings of a Margins object.

    ``summary`` is True for the crossings of the summary margins (smallest
    phase margin, gain-increase and gain-reduction margins): only those are
    annotated, the others just marked.
    """
    pts = []
    logw = np.log(w)
    keys = {getattr(m, "pm_frequency", None), getattr(m, "gm_high_frequency", None),
            getattr(m, "gm_low_frequency", None)} - {None}

    def branch(freq, wrapped):
        # a crossing at 0 rad/s (static gain of L real and negative) is drawn
        # at the lowest frequency of the curve
        x = math.log(freq) if freq > 0 else logw[0]
        p = float(np.interp(x, logw, ph_curve))
        return wrapped + 360.0 * round((p - wrapped) / 360.0)

    for g in getattr(m, "gain_crossovers", []) or []:
        if w[0] <= g.frequency <= w[-1]:
            pts.append((branch(g.frequency, g.phase_deg), 0.0,
                        f"PM {g.phase_margin_deg:.1f}° at {g.frequency:.3g} r/s", "pm",
                        g.frequency in keys))
    for p in getattr(m, "phase_crossovers", []) or []:
        if w[0] <= p.frequency <= w[-1] or p.frequency == 0.0:
            pts.append((branch(p.frequency, -180.0), 20.0 * math.log10(p.magnitude),
                        f"GM {p.gain_margin_db:+.1f} dB at {p.frequency:.3g} r/s", "gm",
                        p.frequency in keys))
    return pts


#: Two crossing labels closer than this fraction of the frequency axis's
#: width (in log frequency) are set side by side, not on top of each other.
LABEL_SPACING = 0.018


def _crossing_lines(ax, m, w, x_of, which, color, taken=None, span=None):
    """Dotted vertical lines at the crossings of a Margins object; the ones
    of the summary margins are labelled (PM at the gain crossover, GM at the
    phase crossovers), the others only drawn.

    ``taken`` (a list shared by the curves of one axes) holds the log10
    positions of the labels already placed and ``span`` the log10 width of
    the frequency axis: a label within :data:`LABEL_SPACING` of the axis
    width of another is moved right by one label height per neighbour (two
    loops with a gain margin "at 0" are both drawn at the left edge)."""
    from matplotlib.transforms import offset_copy

    taken = [] if taken is None else taken
    items = getattr(m, "gain_crossovers" if which == "gain" else "phase_crossovers", []) or []
    keys = ({getattr(m, "pm_frequency", None)} if which == "gain" else
            {getattr(m, "gm_high_frequency", None), getattr(m, "gm_low_frequency", None)})
    for c in items:
        at_zero = c.frequency == 0.0      # L(0) real and negative: drawn at the left edge
        if not (w[0] <= c.frequency <= w[-1] or at_zero):
            continue
        x = float(x_of(w[0] if at_zero else c.frequency))
        if not at_zero:
            ax.axvline(x, color=color, linestyle=":", linewidth=0.8, gid="margin")
        if c.frequency in keys:
            text = (f"PM {c.phase_margin_deg:.1f}°" if which == "gain"
                    else f"GM {c.gain_margin_db:+.1f} dB") + (" (at 0)" if at_zero else "")
            lx = math.log10(x) if x > 0 else 0.0
            near = sum(1 for t in taken if span and abs(t - lx) < LABEL_SPACING * span)
            taken.append(lx)
            tr = offset_copy(ax.get_xaxis_transform(), fig=ax.figure, x=9.0 * near,
                             units="points")
            ax.text(x, 0.97, " " + text, transform=tr, rotation=90,
                    va="top", ha="right", fontsize=7, color=color, gid="margin label")


def bode_plot(curves, path=None, title: str | None = None, margins=None, hz: bool = False,
              phase: str = "auto", decimate_lines: bool = True, ax=None):
    """Bode chart (magnitude in dB and phase in degrees against frequency).

    Parameters
    ----------
    curves : sequence of (label, omega, response)
        One line per curve on each of the two axes (omega in rad/s).
    path : path-like, optional
        File to write (.png, .pdf, .svg).
    title : str, optional
        Wrapped to fit the figure's width.
    margins : dict, optional
        ``{label: Margins}``: dotted lines at the gain crossovers (magnitude
        axes) and phase crossovers (phase axes); the crossings of the summary
        margins are labelled with their PM and GM.
    hz : bool, optional
        Frequency axis in Hz instead of rad/s.
    phase : {"auto", "unwrap", "wrap"}, optional
        See :func:`bode_phase`; with ``"auto"`` every curve of the chart is
        wrapped when one of them needs it.  Wrapped curves are broken where
        they wrap.
    decimate_lines : bool, optional
        Draw each curve through the samples :func:`decimate` keeps (default);
        False draws every sample.
    ax : (Axes, Axes), optional
        Draw into these magnitude and phase axes (e.g. of
        ``plt.subplots(2, 1, sharex=True)``) instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure or list of Line2D
        A new figure: ``fig.axes[0]`` magnitude, ``fig.axes[1]`` phase.  With
        ``ax``: the curves' lines (magnitude then phase).  The 0 dB line and
        the -180 deg (mod 360) lines are labelled.
    """
    curves = _check_curves(curves)
    if ax is None:
        fig = _figure(8.0, 7.0)
        axm, axp = fig.subplots(2, 1, sharex=True)
    else:
        axm, axp = _user_axes(ax, 2, "bode_plot")
        fig = axm.figure
    xlabel = _freq_axis(curves[0][1], hz)[1]
    x_of = (lambda f: f / (2.0 * math.pi)) if hz else (lambda f: f)
    # one branch for every curve of the chart: wrapped if any one needs it
    if phase == "auto":
        phase = "wrap" if any(bode_phase(h)[1] for _, _, h in curves) else "unwrap"
    wrapped_any = False
    drawn = []
    for label, w, h in curves:
        x = x_of(w)
        ph, wrapped = bode_phase(h, phase)
        wrapped_any |= wrapped
        # broken at the wraps and where the grid does not resolve the phase
        # (a lightly damped mode flips it by up to 180 deg between two samples)
        php, xp = _break_wraps(ph, x, BODE_PHASE_STEP_MAX)
        drawn.append((label, w, x, magnitude_db(h), xp, php))
    # one grid of cells for the chart: the ranges of all its curves
    W, H = _fig_px(fig)
    xr = _finite_range(*[d[2] for d in drawn])
    mr = _finite_range(*[d[3] for d in drawn])
    pr = (-360.0, 0.0) if wrapped_any else _finite_range(*[d[5] for d in drawn])
    taken_m, taken_p = [], []
    for label, w, x, db, xp, php in drawn:
        k = decimate(x, db, xr, mr, W, H, xlog=True) if decimate_lines else slice(None)
        (ln,) = axm.semilogx(x[k], db[k], label=label, linewidth=1.0, gid="curve")
        k = decimate(xp, php, xr, pr, W, H, xlog=True) if decimate_lines else slice(None)
        axp.semilogx(xp[k], php[k], label=label, linewidth=1.0, color=ln.get_color(),
                     gid="curve")
        m = (margins or {}).get(label)
        if m is not None:
            span = math.log10(xr[1] / xr[0]) if xr[0] > 0 and xr[1] > xr[0] else None
            _crossing_lines(axm, m, w, x_of, "gain", ln.get_color(), taken_m, span)
            _crossing_lines(axp, m, w, x_of, "phase", ln.get_color(), taken_p, span)
    axm.axhline(0.0, color="k", linewidth=0.6, gid="reference")
    axm.text(1.0, 0.0, " 0 dB", transform=axm.get_yaxis_transform(), va="center", ha="left",
             fontsize=7, gid="reference label")
    if wrapped_any:
        axp.set_ylim(-360.0, 0.0)
        axp.set_yticks(np.arange(-360.0, 1.0, 90.0))
    _phase_ticks(axp)
    axm.set_ylabel("Magnitude (dB)")
    axp.set_ylabel("Phase (deg)" + (", wrapped" if wrapped_any else ""))
    axp.set_xlabel(xlabel)
    for a in (axm, axp):
        a.grid(True, linewidth=0.3)
        _log_axis(a)
    handles = axm.get_legend_handles_labels()[0]
    if margins:
        handles += _crossing_keys(("gain crossover (PM)", ":", None),
                                  ("phase crossover (GM)", ":", None))
    axm.legend(handles=handles, loc="upper right", fontsize=8)
    if ax is not None:
        return _user_finish([axm, axp], title or "Bode diagram", path)
    return _finish(fig, _set_title(axm, title or "Bode diagram"), path, right=0.55, hspace=0.06)


def _phase_ticks(ax):
    """Red dashed lines at -180 deg + k 360 deg inside the phase axis, labelled."""
    lo, hi = ax.get_ylim()
    for k in range(int(math.floor((lo + 180) / 360)), int(math.ceil((hi + 180) / 360)) + 1):
        y = -180.0 + 360.0 * k
        if lo <= y <= hi:
            ax.axhline(y, color="r", linewidth=0.6, linestyle="--", gid="reference")
            ax.text(1.0, y, f" {y:.0f}°", transform=ax.get_yaxis_transform(), va="center",
                    ha="left", fontsize=7, color="r", gid="reference label")
    ax.set_ylim(lo, hi)


def wrap_phase(deg, low: float = -360.0):
    """Phases in degrees wrapped into ``[low, low + 360)``."""
    return (np.asarray(deg, dtype=float) - low) % 360.0 + low


#: A Bode phase line is broken where two samples differ by more than this
#: (deg): a wrap (about 360) or a phase flip the grid does not resolve.
BODE_PHASE_STEP_MAX = 90.0


def _crossing_keys(*items):
    """Legend entries (proxy lines) for the crossing marks: (label,
    linestyle, marker) each, in grey (each curve draws them in its colour)."""
    from matplotlib.lines import Line2D

    return [Line2D([], [], color="0.35", linestyle=ls or "none", linewidth=0.8, marker=mk,
                   markerfacecolor="0.35" if filled else "none", markersize=4 if filled else 5,
                   label=lab) for lab, ls, mk, *filled in items]


def _break_wraps(ph, other, max_step: float = 180.0):
    """Insert NaN where the wrapped phase jumps by more than ``max_step``
    degrees, so a line is not drawn across (``other``: the matching gains or
    frequencies, NaN inserted alike)."""
    jump = np.flatnonzero(np.abs(np.diff(ph)) > max_step)
    if jump.size == 0:
        return ph, other
    return np.insert(ph, jump + 1, np.nan), np.insert(np.asarray(other, dtype=float), jump + 1,
                                                      np.nan)


def _summary(m) -> str:
    parts = []
    if getattr(m, "gm_high_db", None) is not None:
        parts.append(f"GM {m.gm_high_db:+.1f} dB")
    if getattr(m, "gm_low_db", None) is not None:
        parts.append(f"GM {m.gm_low_db:+.1f} dB")
    if getattr(m, "pm_deg", None) is not None:
        parts.append(f"PM {m.pm_deg:.0f}°")
    return f" ({', '.join(parts)})" if parts else ""


def _decade_marks(w, hz):
    """Frequencies (rad/s) of the decades 10^k (in rad/s or Hz) inside the grid."""
    f = _freq_axis(w, hz)[0]
    ks = range(int(math.ceil(math.log10(f[0]) - 1e-9)), int(math.floor(math.log10(f[-1]) + 1e-9)) + 1)
    scale = 2.0 * math.pi if hz else 1.0
    return [10.0 ** k * scale for k in ks]


def _decade_label(w, hz):
    v = w / (2.0 * math.pi) if hz else w
    return f"{v:g} {'Hz' if hz else 'r/s'}"


def nichols_grid(ax, gains_db=(-20.0, -12.0, -6.0, -3.0, -1.0, 0.0, 0.25, 0.5, 1.0, 3.0, 6.0, 12.0),
                 phases_deg=(-5.0, -10.0, -20.0, -30.0, -45.0, -60.0, -90.0, -120.0, -150.0,
                             -210.0, -240.0, -270.0, -300.0, -330.0, -355.0)):
    """Closed-loop contours on a Nichols chart (MATLAB's ``ngrid``).

    For the loop gain ``L`` at each point of the chart, the closed loop of
    unity negative feedback is ``T = L / (1 + L)``; the grey dotted contours
    are constant ``|T|`` in dB (labelled) and constant phase of ``T`` in
    degrees (in (-360, 0]).  Drawn over the current axis limits.
    """
    x0, x1 = ax.get_xlim()
    y0, y1 = ax.get_ylim()
    ph = np.linspace(x0, x1, 361)
    db = np.linspace(y0, y1, 241)
    P, G = np.meshgrid(np.radians(ph), db)
    L = 10.0 ** (G / 20.0) * np.exp(1j * P)
    with np.errstate(divide="ignore", invalid="ignore"):
        T = L / (1.0 + L)
        mag = 20.0 * np.log10(np.abs(T))
    ang = np.degrees(np.angle(T))
    ang = np.where(ang > 0.0, ang - 360.0, ang)
    # the phase of T jumps from 0 to -360 deg across L real < -1 (-180 deg,
    # above 0 dB): mask that column so no contour is drawn along the cut
    step = ph[1] - ph[0]
    cut = (np.abs(((np.degrees(P) + 180.0) + 180.0) % 360.0 - 180.0) < 0.75 * step) & (G > 0.0)
    ang = np.ma.masked_where(cut, ang)
    kw = dict(colors="0.55", linestyles="dotted", linewidths=0.6)
    cm = ax.contour(ph, db, mag, levels=sorted(gains_db), **kw)
    cm.set_gid("ngrid")
    ax.clabel(cm, fmt=lambda v: f"{v:g} dB", fontsize=6, inline=True)
    cp = ax.contour(ph, db, ang, levels=sorted(phases_deg), **kw)
    cp.set_gid("ngrid")
    ax.clabel(cp, fmt=lambda v: f"{v:g}°", fontsize=6, inline=True)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    return cm, cp


def nichols_plot(curves, path=None, title: str | None = None, margins=None, hz: bool = False,
                 freq_marks: bool | None = None, ngrid: bool = False,
                 decimate_lines: bool = True, ax=None):
    """Nichols chart: gain (dB) against phase (deg) of loop transfers.

    Phases are wrapped into [-360, 0) deg, the window around the critical
    point (-180 deg, 0 dB) of a negative-feedback loop, which is marked with a
    red cross; a curve is broken where its phase wraps.  With ``margins`` the
    gain crossovers (phase margins: circles on 0 dB) and phase crossovers
    (gain margins: squares on -180 deg) are marked and the summary margins
    are written in the legend.  The gain axis shows at most +-60 dB.

    Parameters
    ----------
    curves : sequence of (label, omega, response)
        Loop transfers in the negative-feedback convention (critical point
        -1), one line per curve.
    path : path-like, optional
        File to write (.png, .pdf, .svg).
    title : str, optional
    margins : dict, optional
        ``{label: Margins}`` from :func:`flixpy.analysis.margins.margins`.
    hz : bool, optional
        Label the frequency marks in Hz instead of rad/s.
    freq_marks : bool, optional
        Dots with labels where each curve passes the decades 0.01, 0.1, 1,
        10, ... rad/s (or Hz), so frequencies can be read along the curve.
        Default: on for up to three curves (one condition's roll, pitch and
        yaw), off for more (an overlay of many conditions).
    ngrid : bool, optional
        Draw the closed-loop contours of :func:`nichols_grid`.
    decimate_lines : bool, optional
        Draw each curve through the samples :func:`decimate` keeps (default);
        False draws every sample.
    ax : matplotlib Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure or list of Line2D
        A new figure, or with ``ax`` the curves' lines.
    """
    curves = _check_curves(curves)
    if freq_marks is None:
        freq_marks = len(curves) <= 3
    user_ax = ax
    if ax is None:
        fig = _figure(8.0, 6.5)
        ax = fig.subplots()
    else:
        (ax,) = _user_axes(ax, 1, "nichols_plot")
        fig = ax.figure
    ax.set_xlim(-360.0, 0.0)
    # the region that decides stability: +-60 dB around the critical point
    finite = np.concatenate([magnitude_db(h)[np.isfinite(magnitude_db(h))] for _, _, h in curves])
    lo, hi = ((max(-60.0, finite.min() - 5.0), min(60.0, finite.max() + 5.0)) if finite.size
              else (-60.0, 60.0))
    ax.set_ylim(lo, hi)
    W, H = _fig_px(fig)
    for label, w, h in curves:
        db = magnitude_db(h)
        ph, dbb = _break_wraps(wrap_phase(nichols_phase(h)), db)
        m = (margins or {}).get(label)
        k = decimate(ph, dbb, (-360.0, 0.0), (lo, hi), W, H) if decimate_lines else slice(None)
        (ln,) = ax.plot(ph[k], dbb[k], label=label + (_summary(m) if m is not None else ""),
                        linewidth=1.0, gid="curve")
        if m is not None:
            for x, y, _text, kind, _summary_flag in _margin_points(m, w, nichols_phase(h)):
                ax.plot([float(wrap_phase(x))], [y], marker="o" if kind == "pm" else "s",
                        markersize=5, markerfacecolor="none", color=ln.get_color(), gid="margin")
        if freq_marks:
            logw, phu = np.log(w), nichols_phase(h)
            for wk in _decade_marks(w, hz):
                x = float(wrap_phase(np.interp(math.log(wk), logw, phu)))
                y = float(np.interp(math.log(wk), logw, db))
                if not (lo <= y <= hi and -360.0 <= x < 0.0):
                    continue
                ax.plot([x], [y], marker="o", markersize=4, color=ln.get_color(),
                        linestyle="none", gid="freqmark", zorder=4)
                # over the ngrid's contour labels: on a white ground, in front
                ax.annotate(_decade_label(wk, hz), (x, y), xytext=(4, 4),
                            textcoords="offset points", fontsize=8, color=ln.get_color(),
                            gid="freqmark label", zorder=5,
                            bbox=dict(boxstyle="round,pad=0.15", facecolor="white",
                                      edgecolor="none", alpha=0.85))
    ax.plot([-180.0], [0.0], linestyle="none", marker="+", markersize=14,
            markeredgewidth=2, color="r", gid="critical", label="critical point (-180°, 0 dB)")
    ax.axhline(0.0, color="k", linewidth=0.5, gid="reference")
    ax.axvline(-180.0, color="r", linewidth=0.4, linestyle="--", gid="reference")
    ax.set_xticks(np.arange(-360.0, 1.0, 45.0))
    if ngrid:
        nichols_grid(ax)
    ax.set_xlabel("Phase (deg)")
    ax.set_ylabel("Gain (dB)")
    ax.grid(True, linewidth=0.3)
    keys = []
    if margins:
        keys += [("gain crossover (PM)", None, "o"), ("phase crossover (GM)", None, "s")]
    if freq_marks:
        keys.append(("decade of frequency (labelled)", None, "o", True))
    ax.legend(handles=ax.get_legend_handles_labels()[0] + _crossing_keys(*keys),
              loc="upper right", fontsize=8)
    if user_ax is not None:
        return _user_finish([ax], title or "Nichols chart", path)
    return _finish(fig, _set_title(ax, title or "Nichols chart"), path, right=0.25)


def nichols_small_multiples(curves, path=None, title: str | None = None, margins=None,
                            ncols: int = 4, context: bool = False):
    """One small Nichols chart per curve, on shared axes, for comparing many
    (e.g. one loop across seven flight conditions) without a tangle of lines.

    Each panel draws its curve (over the others in light grey with
    ``context``), the critical point, the crossings of its margins (circles:
    gain crossovers, squares: phase crossovers) and, as the panel title, its
    label with the summary margins.  Phases in the [-360, 0) window, gains
    within +-60 dB, the same limits on every panel.

    Parameters
    ----------
    curves : sequence of (label, omega, response)
        Loop transfers, negative-feedback convention.
    path : path-like, optional
        File to write (.png, .pdf, .svg).
    title : str, optional
    margins : dict, optional
        ``{label: Margins}``.
    ncols : int, optional
        Panels per row (default 4).
    context : bool, optional
        Draw the other curves in grey on every panel (default False: with
        flex modes they wrap into a grey tangle).

    Returns
    -------
    matplotlib.figure.Figure
        One axes per curve, in order (empty cells of the grid removed).
    """
    curves = _check_curves(curves)
    n = len(curves)
    cols = max(1, min(int(ncols), n))
    rows = int(math.ceil(n / cols))
    fig = _figure(3.0 * cols + 0.6, 2.7 * rows + 0.9)
    grid = fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)
    axes = [grid[i // cols, i % cols] for i in range(n)]
    empty = grid[n // cols, n % cols].get_subplotspec() if n < rows * cols else None
    for k in range(n, rows * cols):
        fig.delaxes(grid[k // cols, k % cols])
    dbs = [magnitude_db(h) for _, _, h in curves]
    finite = np.concatenate([d[np.isfinite(d)] for d in dbs])
    lo, hi = ((max(-60.0, finite.min() - 5.0), min(60.0, finite.max() + 5.0)) if finite.size
              else (-60.0, 60.0))
    W, H = _fig_px(fig)
    drawn = []
    for (label, w, h), db in zip(curves, dbs):
        ph, dbb = _break_wraps(wrap_phase(nichols_phase(h)), db)
        k = decimate(ph, dbb, (-360.0, 0.0), (lo, hi), W, H)
        drawn.append((ph[k], dbb[k]))
    colors = [f"C{i % 10}" for i in range(n)]
    for i, (ax, (label, w, h)) in enumerate(zip(axes, curves)):
        if context:
            for j, (x, y) in enumerate(drawn):
                if j != i:
                    ax.plot(x, y, color="0.82", linewidth=0.6, gid="context")
        x, y = drawn[i]
        ax.plot(x, y, color=colors[i], linewidth=1.0, label=label, gid="curve")
        m = (margins or {}).get(label)
        if m is not None:
            pts = _margin_points(m, w, nichols_phase(h))
            for kind, marker in (("pm", "o"), ("gm", "s")):
                sel = [(float(wrap_phase(px)), py) for px, py, _t, kd, _s in pts if kd == kind]
                if sel:
                    ax.plot(*zip(*sel), marker=marker, markersize=4, linestyle="none",
                            markerfacecolor="none", color=colors[i], gid="margin")
        ax.plot([-180.0], [0.0], linestyle="none", marker="+", markersize=10,
                markeredgewidth=1.5, color="r", gid="critical")
        ax.axhline(0.0, color="k", linewidth=0.4, gid="reference")
        ax.axvline(-180.0, color="r", linewidth=0.3, linestyle="--", gid="reference")
        ax.set_title(label + (_summary(m) if m is not None else ""), fontsize=8)
        ax.grid(True, linewidth=0.3)
    axes[0].set_xlim(-360.0, 0.0)
    axes[0].set_ylim(lo, hi)
    # labelled ticks inside the panels only: "0" of one panel and "-360" of
    # the next would run together at the join ("0-360")
    axes[0].set_xticks([-270.0, -180.0, -90.0])
    axes[0].set_xticks(np.arange(-360.0, 1.0, 45.0), minor=True)
    for i, ax in enumerate(axes):
        ax.tick_params(labelsize=7)
        if i % cols == 0:
            ax.set_ylabel("Gain (dB)", fontsize=8)
        if i >= n - cols:
            ax.set_xlabel("Phase (deg)", fontsize=8)
            ax.xaxis.set_tick_params(labelbottom=True)
    keys = _crossing_keys(("critical point (-180°, 0 dB)", None, "+"))
    if margins:
        keys += _crossing_keys(("gain crossover (PM)", None, "o"),
                               ("phase crossover (GM)", None, "s"))
    keys[0].set_color("r")
    keys[0].set_markersize(8)
    head = _fit_width(fig.suptitle(title or "Nichols charts"))
    fig = _finish(fig, head, path=None, left=0.6, right=0.15, bottom=0.5, hspace=0.35,
                  wspace=0.08, top_extra=0.25)
    if empty is not None:            # the key in the first empty cell of the grid
        x0, y0, x1, y1 = empty.get_position(fig).extents
        fig.legend(handles=keys, loc="center", bbox_to_anchor=((x0 + x1) / 2, (y0 + y1) / 2),
                   fontsize=8, frameon=False)
    else:
        fig.legend(handles=keys, loc="upper right", ncol=len(keys), fontsize=7, frameon=False)
    if path is not None:
        save_figure(fig, path)
    return fig


def _compress(z, radius=1.0):
    """Points ``z`` with ``|z| > radius`` pulled in to ``radius (1 + ln(|z|/radius))``,
    same angle: the unit circle and the critical point stay where they are."""
    r = np.abs(z)
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(r > radius, radius * (1.0 + np.log(r / radius)) / r, 1.0)
    return z * scale


def nyquist_plot(curves, path=None, title: str | None = None, margins=None,
                 compress: bool = True, mirror: bool = True, ax=None):
    """Nyquist diagram of loop transfers ``L(jw)`` (negative-feedback
    convention: the critical point is -1).

    Parameters
    ----------
    curves : sequence of (label, omega, response)
        One curve each, solid for ``w > 0``; its mirror image (``w < 0``)
        dashed when ``mirror``.  Arrows show the direction of increasing
        frequency.
    path : path-like, optional
        File to write (.png, .pdf, .svg).
    title : str, optional
    margins : dict, optional
        ``{label: Margins}``: the gain crossovers (circles, on the unit
        circle) and phase crossovers (squares, on the negative real axis).
    compress : bool, optional
        Points farther than 1 from the origin are drawn at radius
        ``1 + ln |L|`` (same angle), so a loop with integrators or large
        low-frequency gain still shows the unit circle and the critical
        point (default True; the axes labels say so).
    mirror : bool, optional
    ax : matplotlib Axes, optional
        Draw into these axes instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure or list of Line2D
        A new figure, or with ``ax`` the curves' lines.
    """
    curves = _check_curves(curves)
    user_ax = ax
    if ax is None:
        fig = _figure(7.0, 7.0)
        ax = fig.subplots()
    else:
        (ax,) = _user_axes(ax, 1, "nyquist_plot")
    f = _compress if compress else (lambda z: z)
    for label, w, h in curves:
        z = f(h)
        ok = np.isfinite(z)
        (ln,) = ax.plot(z.real[ok], z.imag[ok], linewidth=1.0, label=label, gid="curve")
        if mirror:
            ax.plot(z.real[ok], -z.imag[ok], linewidth=0.7, linestyle="--",
                    color=ln.get_color(), gid="mirror")
        idx = np.flatnonzero(ok)
        for k in idx[[len(idx) // 4, len(idx) // 2]] if idx.size > 8 else []:
            ax.annotate("", xy=(z[k + 1].real, z[k + 1].imag), xytext=(z[k].real, z[k].imag),
                        arrowprops=dict(arrowstyle="->", color=ln.get_color()), gid="arrow")
        m = (margins or {}).get(label)
        if m is not None:
            for g in getattr(m, "gain_crossovers", []) or []:
                p = f(np.array([np.exp(1j * np.radians(g.phase_deg))]))[0]
                ax.plot([p.real], [p.imag], marker="o", markerfacecolor="none",
                        color=ln.get_color(), gid="margin")
            for c in getattr(m, "phase_crossovers", []) or []:
                p = f(np.array([-c.magnitude + 0j]))[0]
                ax.plot([p.real], [p.imag], marker="s", markerfacecolor="none",
                        color=ln.get_color(), gid="margin")
    t = np.linspace(0.0, 2.0 * math.pi, 361)
    ax.plot(np.cos(t), np.sin(t), color="0.5", linewidth=0.6, linestyle=":", gid="unit circle")
    ax.plot([-1.0], [0.0], linestyle="none", marker="+", markersize=14, markeredgewidth=2,
            color="r", gid="critical", label="critical point -1")
    ax.axhline(0.0, color="k", linewidth=0.4, gid="reference")
    ax.axvline(0.0, color="k", linewidth=0.4, gid="reference")
    ax.set_aspect("equal", adjustable="datalim")
    what = " (|L| > 1 drawn at 1 + ln|L|)" if compress else ""
    ax.set_xlabel("Re L(jω)" + what)
    ax.set_ylabel("Im L(jω)")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="upper right", fontsize=8)
    if user_ax is not None:
        return _user_finish([ax], title or "Nyquist diagram", path)
    return _finish(fig, _set_title(ax, title or "Nyquist diagram"), path, right=0.25)


#: Unit words recognized in a parenthesized part of a label, and how the
#: axis label writes them.
_UNIT_WORDS = {"rad": "rad", "radian": "rad", "radians": "rad", "deg": "deg",
               "degree": "deg", "degrees": "deg", "ft": "ft", "feet": "ft", "in": "in",
               "m": "m", "sec": "s", "s": "s", "lb": "lb", "lbf": "lbf", "lbs": "lb",
               "kg": "kg", "n": "N", "g": "g", "hz": "Hz", "psf": "psf"}
_PAREN = re.compile(r"\(([^()]*)\)")


def _unit_of(group: str) -> str | None:
    text = group.strip()
    words = [w for w in re.split(r"[/^*\-\s·]+", text) if w]
    if not words or not all(w.lower() in _UNIT_WORDS or w.isdigit() for w in words):
        return None
    if not any(w.lower() in _UNIT_WORDS for w in words):
        return None
    out = re.sub(r"[A-Za-z]+", lambda mt: _UNIT_WORDS.get(mt.group(0).lower(), mt.group(0)), text)
    return out.replace("^2", "²").replace("^3", "³")


def label_unit(label: str) -> str | None:
    """The unit a signal label states, normalized for an axis label.

    The last parenthesized part of the label made of unit words only
    (rad, deg, ft, sec, lb, ...) is the unit: ``"Pitch Rate (q-body)
    (rad/sec)"`` -> ``"rad/s"``, ``"Accelerom # 1, (along Y), (ft/sec^2)
    Translat. Accelerat."`` -> ``"ft/s²"``, ``"Yaw Attitude (psi) (radians)"``
    -> ``"rad"``; None when there is none.
    """
    for group in reversed(_PAREN.findall(str(label))):
        u = _unit_of(group)
        if u is not None:
            return u
    return None


def _without_unit(label: str) -> str:
    """The label with its unit part removed (the axis label carries it)."""
    groups = list(_PAREN.finditer(label))
    for mt in reversed(groups):
        if _unit_of(mt.group(1)) is not None:
            return " ".join((label[:mt.start()] + label[mt.end():]).split()).rstrip(" ,")
    return label


def unit_panels(labels, max_per_panel: int = 6):
    """Group signal labels into panels by unit, in order of first appearance.

    Within a unit, labels that differ only in their numbers (``Engine #1
    Pitch Deflection dy-1`` ... ``#6``) stay together in one panel when they
    fit; panels hold at most ``max_per_panel`` labels.

    Parameters
    ----------
    labels : sequence of str
    max_per_panel : int, optional

    Returns
    -------
    list of (unit or None, list of str)
    """
    by_unit: dict = {}
    for lab in labels:
        stems = by_unit.setdefault(label_unit(lab), {})
        stems.setdefault(re.sub(r"\d+", "#", lab), []).append(lab)
    out = []
    for unit, stems in by_unit.items():
        panel: list = []
        for family in stems.values():
            if panel and len(panel) + len(family) > max_per_panel:
                out.append((unit, panel))
                panel = []
            for i in range(0, len(family), max_per_panel):
                chunk = family[i:i + max_per_panel]
                if panel and len(panel) + len(chunk) > max_per_panel:
                    out.append((unit, panel))
                    panel = []
                panel = panel + chunk
        if panel:
            out.append((unit, panel))
    return out


def time_plot(t, series, path=None, title: str | None = None, ylabel: str | None = None,
              panels=None, ylabels=None, ncols: int | None = None,
              decimate_lines: bool = True, ax=None):
    """Time histories of simulation outputs.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time in seconds.
    series : dict or sequence of (label, values)
        Each ``values`` has N samples.
    path : path-like, optional
        File to write (.png, .pdf, .svg).
    title : str, optional
    ylabel : str, optional
        The y-axis label of every panel.  Default: per panel, the unit its
        series share (see :func:`label_unit`), e.g. ``"rad/s"``.
    panels : sequence of sequences of labels, optional
        Group series into axes sharing the time axis (e.g. attitudes in one
        panel, gimbal deflections in another); default one panel with every
        series.  :func:`unit_panels` groups them by unit.
    ylabels : sequence of str, optional
        One y-axis label per panel (overrides ``ylabel``).
    ncols : int, optional
        Columns of panels; default 1 up to 4 panels, else 2 (small
        multiples).  In a panel whose y-axis label is the unit of all its
        series, the legend leaves the unit out of the labels.
    decimate_lines : bool, optional
        Draw each series through the samples :func:`decimate` keeps (the
        grid of a panel spans its series; default); False draws every sample.
    ax : Axes or sequence of Axes, optional
        Draw into these axes, one per panel, instead of a new figure.

    Returns
    -------
    matplotlib.figure.Figure or list of Line2D
        A new figure (one axes per panel, in panel order), or with ``ax``
        the series' lines.
    """
    t = np.asarray(t, dtype=float).ravel()
    items = list(series.items()) if isinstance(series, dict) else list(series)
    if not items:
        raise FlixpyError("no series to plot")
    data = {}
    for item in items:
        try:
            label, values = item
        except (TypeError, ValueError):
            raise FlixpyError("a series is (label, values)") from None
        v = np.asarray(values, dtype=float).ravel()
        if v.size != t.size:
            raise FlixpyError(f"series '{label}' has {v.size} samples for {t.size} times")
        data[str(label)] = v
    groups = [list(data)] if not panels else [[str(s) for s in g] for g in panels]
    for g in groups:
        for s in g:
            if s not in data:
                raise FlixpyError(f"panel names series '{s}' that is not plotted")
    if ylabels is not None and len(ylabels) != len(groups):
        raise FlixpyError(f"{len(ylabels)} y-axis labels for {len(groups)} panels")
    n = len(groups)
    cols = ncols or (1 if n <= 4 else 2)
    rows = int(math.ceil(n / cols))
    if ax is None:
        fig = _figure(8.0 if cols == 1 else 6.0 * cols, max(3.0, 2.4 * rows + 0.9))
        grid = fig.subplots(rows, cols, sharex=True, squeeze=False)
        axes = [grid[i // cols, i % cols] for i in range(n)]
        for k in range(n, rows * cols):
            fig.delaxes(grid[k // cols, k % cols])
    else:
        axes = _user_axes(ax, n, "time_plot")
        fig = axes[0].figure
    for i, (pax, g) in enumerate(zip(axes, groups)):
        units = {label_unit(s) for s in g}
        unit = units.pop() if len(units) == 1 else None
        yl = ylabels[i] if ylabels is not None else (ylabel or unit)
        W, H = _fig_px(fig)
        tr, yr = _finite_range(t), _finite_range(*[data[s] for s in g])
        for s in g:
            shown = _without_unit(s) if (unit and yl == unit) else s
            k = decimate(t, data[s], tr, yr, W, H) if decimate_lines else slice(None)
            pax.plot(t[k], data[s][k], label=shown, linewidth=1.0, gid="series")
        pax.grid(True, linewidth=0.3)
        pax.legend(loc="upper right", fontsize=6 if len(g) > 3 else 7)
        if yl:
            pax.set_ylabel(yl)
    if ax is not None:
        axes[-1].set_xlabel("Time (s)")
        return _user_finish(axes, title, path)
    for a in axes[-cols:]:
        a.set_xlabel("Time (s)")
        a.xaxis.set_tick_params(labelbottom=True)
    if cols == 1:
        head = _set_title(axes[0], title or "Time response")
    else:
        head = _fit_width(fig.suptitle(title or "Time response"))
    return _finish(fig, head, path, hspace=0.12, wspace=0.22)
