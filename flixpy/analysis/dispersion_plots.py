"""Charts of a dispersion run, as PNG files and as a section of the HTML report.

Per loop one figure of three panels -- gain-increase margin, gain-reduction
margin, phase margin -- each a histogram of the cases (left axis) with
their empirical CDF (right axis), the nominal value (dashed) and the
requirement's thresholds (red, ``gid="requirement"``) read from the
requirements file the run used.  Histogram bars carry ``gid="cases"`` and
the ECDF line ``gid="ecdf"``, so tests can count what is drawn.
"""

from __future__ import annotations

import base64
import html
import io
import math
from pathlib import Path

import numpy as np

from .dispersion_results import Results, is_results_file, read_results

__all__ = ["loop_figure", "write_plots", "requirement_lines", "report_section", "PANELS"]

#: The panels of a loop's figure: (margin column, axis label).
PANELS = (("gm_increase_db", "gain-increase margin (dB)"),
          ("gm_reduction_db", "gain-reduction margin (dB)"),
          ("pm_deg", "phase margin (deg)"))
_AXES = ("roll", "pitch", "yaw")


def _figure(width, height):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), dpi=100)
    FigureCanvasAgg(fig)
    return fig


def _loop_keys(res: Results, i: int) -> list:
    axis = _AXES[i] if len(res.loops) == 3 else None
    return [axis, res.loops[i], str(i + 1)]


def requirement_lines(res: Results, i: int) -> dict:
    """Thresholds of loop ``i`` (0-based) per panel column: a list of
    (value, label), from the requirements text stored with the results."""
    text = str(res.meta.get("requirements_text", "") or "")
    if not text.strip():
        return {}
    try:
        from .requirements import parse_requirements
    except ImportError:                       # the requirements module is not there
        return {}
    req = parse_requirements(text, str(res.meta.get("requirements", "")))
    table = req.for_loop(str(res.meta.get("condition", "")), _loop_keys(res, i))
    out: dict = {"gm_increase_db": [], "gm_reduction_db": [], "pm_deg": []}
    for b in table.get("gain_margin", []):
        band = _band(b)
        out["gm_increase_db"].append((float(b["increase_db"]), f"+{b['increase_db']:g} dB{band}"))
        out["gm_reduction_db"].append((-float(b["reduction_db"]), f"-{b['reduction_db']:g} dB{band}"))
    for b in table.get("phase_margin", []):
        out["pm_deg"].append((float(b["min_deg"]), f"{b['min_deg']:g} deg{_band(b)}"))
    return out


def _band(b) -> str:
    lo, hi = float(b.get("from", 0.0)), float(b.get("to", math.inf))
    if lo == 0.0 and hi == math.inf:
        return ""
    return f" ({lo:g}..{'inf' if hi == math.inf else f'{hi:g}'} rad/s)"


def loop_figure(res: Results, i: int):
    """The figure of loop ``i`` (0-based): see the module docstring."""
    fig = _figure(13.0, 4.2)
    rows = res.rows(i)
    lines = requirement_lines(res, i)
    nominal_rows = np.flatnonzero(res.nominal["loop"] == i)
    axes = fig.subplots(1, len(PANELS))
    for ax, (col, label) in zip(axes, PANELS):
        j = res.margin_names.index(col)
        v = res.margins[rows, j]
        v = v[np.isfinite(v)]
        ax.set_xlabel(label)
        if v.size == 0:
            ax.text(0.5, 0.5, "no such crossing\nin any case", ha="center", va="center",
                    transform=ax.transAxes)
            ax.set_yticks([])
            continue
        bins = min(60, max(8, int(math.sqrt(v.size))))
        ax.hist(v, bins=bins, color="#9bb7d4", edgecolor="#4a6f96", gid="cases")
        ax.set_ylabel("cases")
        ax2 = ax.twinx()
        x = np.sort(v)
        ax2.step(x, np.arange(1, x.size + 1) / x.size, where="post", color="k", lw=1.2, gid="ecdf")
        ax2.set_ylim(0.0, 1.02)
        ax2.set_ylabel("fraction of cases <= x")
        nom = res.nominal["margins"][nominal_rows, j]
        if nom.size and np.isfinite(nom[0]):
            ax.axvline(nom[0], color="k", ls="--", lw=1.0, gid="nominal", label="nominal")
        for value, text in lines.get(col, []):
            ax.axvline(value, color="crimson", lw=1.6, gid="requirement", label=f"required {text}")
        if col == "pm_deg" and (x < 0).any():
            for value, _ in lines.get(col, []):
                ax.axvline(-value, color="crimson", lw=1.6, ls=":", gid="requirement")
        if ax.get_legend_handles_labels()[0]:
            ax.legend(loc="upper left", fontsize=7, framealpha=0.8)
    done = int(np.unique(res.draw[rows]).size) if rows.size else 0
    name = _AXES[i] if len(res.loops) == 3 else f"loop {i + 1}"
    fig.suptitle(f"{res.meta.get('condition', '')}, {name} loop ({res.loops[i]}): margins of "
                 f"{rows.size} cases ({done} draws)", fontsize=11)
    fig.tight_layout()
    return fig


def write_plots(res: Results, folder, prefix: str) -> list[Path]:
    """One PNG per loop, ``FOLDER/PREFIX_<axis>.png``; the paths written."""
    from .plots import save_figure

    folder = Path(folder)
    out = []
    for i in range(len(res.loops)):
        name = _AXES[i] if len(res.loops) == 3 else f"loop{i + 1}"
        out.append(save_figure(loop_figure(res, i), folder / f"{prefix}_{name}.png"))
    return out


def _svg64(fig) -> str:
    """The figure as base64 SVG for the page, as the report draws its charts (text as
    text, fixed ids, no date)."""
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "flixpy"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


def report_section(folder) -> str:
    """HTML of every dispersion results file below ``folder`` (``""``: none):
    the statistics and each loop's figure, for ``flixpy report``."""
    from .dispersion_stats import summary_text

    files = sorted(p for p in Path(folder).rglob("*") if p.suffix.lower() in (".h5", ".hdf5")
                   and p.is_file() and is_results_file(p))
    if not files:
        return ""
    out = ["<h2 id='dispersions'>Dispersion analyses</h2>"]
    for p in files:
        res = read_results(p)
        out.append(f"<h3>{html.escape(str(res.meta.get('title', p.stem)))}</h3>")
        out.append(f"<p><code>{html.escape(str(p))}</code></p>")
        if not res.meta.get("complete", True):
            done = int(res.done.sum()) // max(len(res.loops), 1)
            out.append(f"<p><b>Incomplete</b>: an interrupted run, {done} of {res.n_cases} "
                       "cases.</p>")
        out.append(f"<pre>{html.escape(summary_text(res))}</pre>")
        for i in range(len(res.loops)):
            out.append(f"<img alt='{html.escape(res.loops[i])}' "
                       f"src='data:image/svg+xml;base64,{_svg64(loop_figure(res, i))}'>")
    return "\n".join(out)
