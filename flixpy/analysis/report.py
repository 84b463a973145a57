"""One self-contained HTML stability and performance report for a trajectory.

:func:`write_report` looks for systems files (``*.h5``) below a folder and,
in each, for the analysis models of a flight condition:

- ``Open-Loop System at <condition>`` (loops broken at the TVC input,
  closed with ``u = +y``) for the margins, Nichols and Bode charts;
- ``Closed-Loop Simulation System at <condition>`` for the closed-loop
  modes and the time responses.

Per condition it shows the margins of every loop (roll, pitch, yaw, one
loop opened at a time with the others closed), the least-damped
closed-loop modes, Nichols and Bode charts, the response to 1 deg attitude
commands and to a 30 ft/s, 5 s square wind-gust pulse (the seed's Sections 7
and 8), and then one table across the trajectory with, per loop, small
multiples of its Nichols charts at every condition.  Charts are embedded as
base64 SVG (vector images, text as text): the page needs no network and no
other file.

Each condition is simulated until its attitude responses to the command
steps settle (:func:`simulation_length`).  The conditions are analysed in
processes (:func:`analyze_trajectory`), the results put back in condition
order, so the page is the same for any number of processes.  Numbers come
from the full frequency and time grids; the charts draw fewer points
(:func:`flixpy.analysis.plots.decimate`).
"""

from __future__ import annotations

import base64
import html
import io
import math
import re
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import FlixpyError, UnreadableFileError
from ..model import System
from ..physics.units import DEG2RAD, RAD2DEG
from ..systems_file import load
from ..transaction import Transaction, check_folder
from . import plots
from .dispersion_plots import report_section as dispersion_section
from .dispersion_results import is_results_file
from .margins import pm_text
from .loops import loop_name, loop_response
from .sim import (is_angle_label, label_in_degrees, modes, pulse, simulate_many, stability, step,
                  time_grid)

__all__ = ["write_report", "find_conditions", "Condition", "loop_response", "loop_name",
           "analyze_condition", "analyze_open_loop", "analyze_closed_loop", "analyze_trajectory",
           "loop_chart", "simulation_length", "render_report", "save_report", "ReportOptions",
           "ConditionResult", "Trajectory"]

OPEN_RE = re.compile(r"^open-loop system at\s+(.+)$", re.IGNORECASE)
CLOSED_RE = re.compile(r"^closed-loop simulation system at\s+(.+)$", re.IGNORECASE)


def _quiet(msg: str) -> None:
    pass


@dataclass
class Condition:
    """The analysis models of one flight condition."""

    name: str                       # e.g. "T=82 sec"
    path: Path                      # the systems file
    open_loop: System | None = None
    closed_loop: System | None = None

    @property
    def sort_key(self):
        m = re.search(r"T\s*=?\s*(-?\d+(?:\.\d*)?)", self.name, re.IGNORECASE)
        if m:
            return (float(m.group(1)), self.name)
        if re.search(r"lift[- ]?off", self.name, re.IGNORECASE):
            return (0.0, self.name)
        return (math.inf, self.name)


def find_conditions(folder, log: Callable[[str], None] = _quiet) -> list[Condition]:
    """Flight conditions found in the ``*.h5`` systems files below ``folder``.

    Open-loop and closed-loop systems of one file are paired by the text
    after "at" in their titles; when a file has exactly one of each they are
    paired whatever that text is (e.g. "T=0 sec" and "Lift-Off").
    Conditions are sorted by flight time when the name carries one.
    A ``.h5`` that is not a systems file (e.g. a ``freq -o x.h5`` output) is
    skipped with a warning to ``log``; a damaged systems file is an error.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise FlixpyError(f"{folder}: not a folder")
    files = sorted(p for p in folder.rglob("*") if p.suffix.lower() in (".h5", ".hdf5")
                   and p.is_file())
    out: list[Condition] = []
    for path in files:
        if is_results_file(path):
            continue                      # a dispersion run's results: dispersion_section
        try:
            sf = load(path)
        except UnreadableFileError as exc:
            if not exc.foreign:
                raise
            log(f"report: warning: skipped {exc}")
            continue
        opens = {m.group(1).strip(): s for s in sf.systems.values()
                 if (m := OPEN_RE.match(s.title.strip()))}
        closes = {m.group(1).strip(): s for s in sf.systems.values()
                  if (m := CLOSED_RE.match(s.title.strip()))}
        if len(opens) == 1 and len(closes) == 1 and set(opens) != set(closes):
            (n, o), (_, c) = next(iter(opens.items())), next(iter(closes.items()))
            out.append(Condition(n, path, o, c))
            continue
        for name in list(opens) + [n for n in closes if n not in opens]:
            out.append(Condition(name, path, opens.get(name), closes.get(name)))
    out.sort(key=lambda c: c.sort_key)
    return out


@dataclass
class ReportOptions:
    """What the report computes.

    ``t_end=None`` (default) simulates each condition for as long as its
    attitude responses to the command steps take to settle
    (:func:`simulation_length`); a number fixes the length.  ``jobs`` is the
    number of processes the conditions are analysed in (default: one per
    CPU; 1: in this process).
    """

    omega: np.ndarray | None = None          # default: logspace(-3, 3, 44000)
    closure_sign: int = +1
    t_end: float | None = None
    dt: float = 0.01
    command_deg: float = 1.0
    command_start: float = 1.0
    gust_ftps: float = 30.0
    gust_start: float = 1.0
    gust_duration: float = 5.0
    n_modes: int = 8
    requirements: object = None              # flixpy.analysis.requirements.Requirements
    settling_band: float = 0.02
    t_end_min: float = 30.0
    t_end_max: float = 600.0
    jobs: int | None = None


@dataclass
class ConditionResult:
    cond: Condition
    margins: list = field(default_factory=list)        # (loop name, Margins)
    curves: list = field(default_factory=list)         # (label, omega, response), full resolution
    modes: list = field(default_factory=list)
    stability: object = None
    step: dict | None = None
    gust: dict | None = None
    images: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    checks: list = field(default_factory=list)          # (loop name, [Check, ...])
    t_end: float | None = None                          # simulation length (s)
    t_end_why: str = ""

    def failed_loops(self) -> list[str]:
        """Loops failing a requirement."""
        return [name for name, cs in self.checks if any(not c.passed for c in cs)]


def _image(fig) -> str:
    """The chart as base64 SVG, text kept as text (a third cheaper to make than
    a PNG of the same chart, and smaller), with fixed ids and no date: the
    same chart gives the same bytes."""
    import matplotlib

    buf = io.BytesIO()
    with matplotlib.rc_context({"svg.fonttype": "none", "svg.hashsalt": "flixpy"}):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _output_panels(system: System):
    """Attitudes, alpha/beta and first-engine deflections (when labelled so)."""
    def find(pattern):
        return [i for i, s in enumerate(system.outputs) if re.search(pattern, s, re.IGNORECASE)
                and not re.search(r"vane|sensed", s, re.IGNORECASE)]
    groups = [find(r"attitude"), find(r"angle of attack|sideslip|\balfa\b|\bbeta\b"),
              find(r"engine\s*#\s*1\b.*deflection")]
    groups = [g[:6] for g in groups if g]
    if not groups:
        groups = [list(range(min(6, system.n_outputs)))]
    return groups


def _series(system: System, y, groups, scale_angles=True):
    """The outputs of the panels, angles in degrees: ({name: values}, panels)."""
    series, panels = {}, []
    for g in groups:
        names = []
        for i in g:
            lab = system.outputs[i]
            v = y[:, i] * (RAD2DEG if scale_angles and is_angle_label(lab) else 1.0)
            name = f"{i + 1}: " + (label_in_degrees(lab) if scale_angles and is_angle_label(lab) else lab)
            series[name] = v
            names.append(name)
        panels.append(names)
    return series, panels


def _cut_divergent(t, series, limit=1e4):
    """Drop the samples after a series leaves +-limit (diverging closed loop)."""
    end = t.size
    for v in series.values():
        bad = np.flatnonzero(~np.isfinite(v) | (np.abs(v) > limit))
        if bad.size:
            end = min(end, int(bad[0]))
    end = max(end, 2)
    return t[:end], {k: v[:end] for k, v in series.items()}, (t[end - 1] if end < t.size else None)


def _summ(t, series, step_time=None, band=0.02):
    """(name, peak, max |y|, final, settling time or None) per series; the
    settling time (stepinfo, from ``step_time``) only for a step response."""
    from .stepinfo import step_info

    rows = []
    for k, v in series.items():
        fin = v[np.isfinite(v)]
        if fin.size == 0:
            rows.append((k, math.nan, math.nan, math.nan, None))
            continue
        i = int(np.argmax(np.abs(fin)))
        settle = None
        if step_time is not None and fin.size == v.size and step_time < t[-1]:
            si = step_info(t, v, step_time=step_time, settling_threshold=band)
            settle = si.settling_time if si.settled else math.inf
        rows.append((k, float(fin[i]), float(np.max(np.abs(fin))), float(fin[-1]), settle))
    return rows


def _commands(cl: System):
    cmd = [j for j, s in enumerate(cl.inputs) if re.search(r"command", s, re.IGNORECASE)]
    return cmd or list(range(min(3, cl.n_inputs)))


def simulation_length(cl: System, opt: ReportOptions) -> tuple[float, str]:
    """How long the report simulates a closed loop, and why.

    With ``opt.t_end`` set, that.  Otherwise the time after the command
    step by which every attitude output (the first panel of the response
    charts) has settled within ``opt.settling_band`` of its final value, the
    bound of :func:`flixpy.analysis.sim.settling_bound` from the closed-loop
    modes, plus 10 %, rounded up to 10 s and kept within ``opt.t_end_min`` ..
    ``opt.t_end_max``; ``opt.t_end_min`` when the loop does not settle
    (unstable, an undamped mode, an integrator the commands drive).
    """
    from .sim import settling_bound

    if opt.t_end is not None:
        return float(opt.t_end), "as asked"
    a = np.zeros(cl.n_inputs)
    a[_commands(cl)] = opt.command_deg * DEG2RAD
    outputs = _output_panels(cl)[0]
    bounds = settling_bound(cl, a, outputs, opt.settling_band)
    if not bounds or any(b is None for b in bounds):
        return opt.t_end_min, ("the attitudes do not settle to a final value (unstable, "
                               "undamped or drifting); the shortest length")
    need = opt.command_start + max(bounds)
    t_end = min(max(10.0 * math.ceil(1.1 * need / 10.0), opt.t_end_min), opt.t_end_max)
    why = (f"the attitudes settle within {100 * opt.settling_band:g} % by "
           f"t = {need:.1f} s (bound from the closed-loop modes)")
    if 1.1 * need > opt.t_end_max:
        why += f"; cut at the longest length {opt.t_end_max:g} s"
    return t_end, why


def analyze_open_loop(cond: Condition, opt: ReportOptions,
                      log: Callable[[str], None] = _quiet) -> ConditionResult:
    """Margins of every loop of a condition's open-loop system, its Nichols
    and Bode charts (part of :func:`analyze_condition`)."""
    from .freq import default_grid
    from .margins import loop_margins

    res = ConditionResult(cond)
    w = default_grid() if opt.omega is None else np.asarray(opt.omega, dtype=float)
    ol = cond.open_loop
    if ol is None:
        res.notes.append("no open-loop system: margins not computed")
        return res
    n = ol.n_inputs if ol.n_inputs == ol.n_outputs else 0
    if n == 0:
        res.notes.append(f"'{ol.title}' is not square: no loop-at-a-time analysis")
    for i in range(n):
        name = loop_name(ol, i)
        log(f"  {cond.name}: {name} loop margins ({w.size} frequencies)")
        m = loop_margins(ol, i + 1, opt.closure_sign, w)
        res.margins.append((name, m))
        res.curves.append((name, *m.response))     # the margins' own response: no second solve
        if opt.requirements is not None:
            res.checks.append((name, opt.requirements.check(m, cond.name)))
    if res.curves:
        ms = {name: m for name, m in res.margins}
        res.images["nichols"] = _image(plots.nichols_plot(
            res.curves, title=f"Nichols chart, {cond.name} (one loop open at a time)",
            margins=ms))
        res.images["bode"] = _image(plots.bode_plot(
            res.curves, title=f"Bode diagram, {cond.name}", margins=ms))
    return res


def analyze_closed_loop(cond: Condition, opt: ReportOptions,
                        log: Callable[[str], None] = _quiet) -> ConditionResult:
    """Modes of a condition's closed-loop system and its responses to the
    command steps and the gust pulse (part of :func:`analyze_condition`)."""
    res = ConditionResult(cond)
    cl = cond.closed_loop
    if cl is None:
        res.notes.append("no closed-loop simulation system: modes and responses not computed")
        return res
    res.stability = stability(cl)
    res.modes = modes(cl)[:opt.n_modes]
    res.t_end, res.t_end_why = simulation_length(cl, opt)
    t = time_grid(res.t_end, opt.dt)
    groups = _output_panels(cl)
    cmd = _commands(cl)
    gust = [j for j, s in enumerate(cl.inputs) if re.search(r"gust", s, re.IGNORECASE)]
    if not gust and cl.n_inputs >= 4:
        gust = [3]
    runs = {}
    if cmd:
        log(f"  {cond.name}: {opt.command_deg:g} deg command steps, {res.t_end:g} s")
        u = np.zeros((t.size, cl.n_inputs))
        for j in cmd:     # attitude commands are in radians (seed: "(rad)")
            u[:, j] = step(t, opt.command_start, opt.command_deg * DEG2RAD)
        runs["step"] = u
    if gust:
        log(f"  {cond.name}: {opt.gust_ftps:g} ft/s gust pulse of {opt.gust_duration:g} s")
        u = np.zeros((t.size, cl.n_inputs))
        u[:, gust[0]] = pulse(t, opt.gust_start, opt.gust_duration, opt.gust_ftps)
        runs["gust"] = u
    ys = dict(zip(runs, simulate_many(cl, t, list(runs.values()))))
    if cmd:
        series, panels = _series(cl, ys["step"], groups)
        tt, ss, cut = _cut_divergent(t, series)
        tracking = tracking_errors(cl, cmd, groups[0], tt, ss, opt) if cut is None else []
        shown = transient_window(tt, [ss[r["series"]] for r in tracking], opt)
        res.step = {"inputs": [cl.inputs[j] for j in cmd], "diverges_at": cut,
                    "summary": _summ(tt, ss, opt.command_start, opt.settling_band),
                    "tracking": tracking, "shown_to": shown}
        fig = plots.time_plot(
            tt, ss, title=f"{opt.command_deg:g} deg attitude commands at "
            f"t={opt.command_start:g} s, {cond.name}", panels=panels)
        _mark_steady_state(fig, tracking, shown, float(tt[-1]), opt)
        res.images["step"] = _image(fig)
    if gust:
        series, panels = _series(cl, ys["gust"], groups)
        tt, ss, cut = _cut_divergent(t, series)
        res.gust = {"inputs": [cl.inputs[gust[0]]], "summary": _summ(tt, ss), "diverges_at": cut}
        res.images["gust"] = _image(plots.time_plot(
            tt, ss, title=f"{opt.gust_ftps:g} ft/s wind-gust pulse of "
            f"{opt.gust_duration:g} s at t={opt.gust_start:g} s, {cond.name}",
            panels=panels))
    return res


def tracking_errors(cl: System, cmd, attitudes, t, series, opt: ReportOptions) -> list[dict]:
    """The steady state of each commanded attitude against its command.

    ``cmd``: the stepped command inputs, ``attitudes``: the output indices of
    the first chart panel, ``series``: the plotted series (degrees) by name.
    One dict per attitude output a command commands
    (:func:`flixpy.analysis.sim.commanded_outputs`): ``series`` (its name),
    ``command`` and ``final`` (deg, the last sample of a simulation run until
    the attitudes settle), ``error`` (final - command), ``settled`` (the
    response has settled within the band of its final value by the end of
    the run: the last sample is its steady state) and ``flag``: True when it
    has and ``|error|`` exceeds the settling band of the command (a tracking
    error: the loop does not hold the commanded attitude)."""
    from .sim import commanded_outputs
    from .stepinfo import step_info

    which = commanded_outputs(cl, cmd)
    out = []
    for i in attitudes:
        if i not in which:
            continue
        name = next((k for k in series if k.startswith(f"{i + 1}: ")), None)
        if name is None:
            continue
        final = float(series[name][-1])
        err = final - opt.command_deg
        settled = bool(opt.command_start < t[-1] and step_info(
            t, series[name], step_time=opt.command_start,
            settling_threshold=opt.settling_band).settled)
        out.append({"series": name, "input": cl.inputs[which[i]], "command": opt.command_deg,
                    "final": final, "error": err, "settled": settled,
                    "flag": settled and bool(abs(err) > opt.settling_band * abs(opt.command_deg))})
    return out


def transient_window(t, attitudes, opt: ReportOptions) -> float:
    """The end of the time axis of the step chart: the transient, not the
    slow approach to the steady state.  Four times the longest time, after the
    command, that a commanded attitude takes to reach half the command (or,
    one that never does, its largest value), at least 20 s, at most the
    simulation."""
    t = np.asarray(t, dtype=float)
    after = t >= opt.command_start
    need = 0.0
    for v in attitudes:
        v = np.asarray(v, dtype=float)
        reach = np.flatnonzero(after & (np.abs(v) >= 0.5 * abs(opt.command_deg)))
        k = int(reach[0]) if reach.size else int(np.argmax(np.where(after, np.abs(v), -1.0)))
        need = max(need, float(t[k]) - opt.command_start)
    if not attitudes:
        return float(t[-1])
    return float(min(t[-1], max(20.0, opt.command_start + 4.0 * need)))


def _mark_steady_state(fig, tracking, shown, t_end, opt: ReportOptions) -> None:
    """On the attitude panel: the command (dashed black), each commanded
    attitude's final value (dotted, its colour) with a label at the right
    edge, a TRACKING ERROR note when one is flagged; the time axis cut to
    the transient (``shown`` s; the steady state is that of ``t_end``)."""
    ax = fig.axes[0]
    colors = {ln.get_label(): ln.get_color() for ln in ax.get_lines()}
    for a in fig.axes:
        a.set_xlim(0.0, shown)
    if not tracking:
        return
    from matplotlib.transforms import offset_copy

    ax.axhline(opt.command_deg, color="k", linestyle="--", linewidth=0.8, gid="reference",
               label=f"command {opt.command_deg:g}°")
    bad = [r for r in tracking if r["flag"]]
    ok = [r for r in tracking if r["settled"] and not r["flag"]]
    if ok:
        ax.text(0.995, opt.command_deg, f"{len(ok)} of {len(tracking)} within "
                f"{100 * opt.settling_band:g} % at {t_end:.0f} s", ha="right", va="bottom",
                transform=ax.get_yaxis_transform(), fontsize=7, gid="reference label")
    lo, hi = ax.get_ylim()
    last = None
    for r in sorted(bad, key=lambda r: r["final"]):     # labels stacked when close
        color = next((c for lab, c in colors.items() if r["series"].endswith(lab)
                      or lab.startswith(r["series"].split(" (")[0])), "0.3")
        ax.axhline(r["final"], color=color, linestyle=":", linewidth=0.9, gid="reference")
        up = 0.0
        if last is not None and (r["final"] - last[0]) < 0.06 * (hi - lo):
            up = last[1] + 8.0
        last = (r["final"], up)
        ax.text(0.995, r["final"], f"{r['final']:.2f}° at {t_end:.0f} s", ha="right",
                va="bottom", transform=offset_copy(ax.get_yaxis_transform(), fig=fig, y=up,
                                                   units="points"),
                fontsize=7, color=color, gid="reference label")
    if bad:
        ax.text(0.01, 0.97, "TRACKING ERROR: " + ", ".join(
                f"{r['series'].split(': ', 1)[-1].split(' (')[0]} {r['final']:.2f}°"
                for r in bad) + f" for {opt.command_deg:g}° commands",
                transform=ax.transAxes, ha="left", va="top", fontsize=7, color="r",
                gid="tracking error", bbox=dict(facecolor="white", edgecolor="r",
                                                 boxstyle="round,pad=0.2"))
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles, loc="lower right", fontsize=7)


def _merge(a: ConditionResult, b: ConditionResult) -> ConditionResult:
    """The open-loop part ``a`` and the closed-loop part ``b`` of one condition."""
    a.modes, a.stability, a.step, a.gust = b.modes, b.stability, b.step, b.gust
    a.t_end, a.t_end_why = b.t_end, b.t_end_why
    a.images.update(b.images)
    a.notes += b.notes
    return a


def analyze_condition(cond: Condition, opt: ReportOptions,
                      log: Callable[[str], None] = _quiet) -> ConditionResult:
    """Margins, modes, charts and time responses of one flight condition."""
    return _merge(analyze_open_loop(cond, opt, log), analyze_closed_loop(cond, opt, log))


def loop_chart(name: str, results: list[ConditionResult]) -> str | None:
    """The Nichols charts of one loop across the conditions as small
    multiples (base64 SVG), or None when fewer than two conditions have it."""
    curves, ms = [], {}
    for r in results:
        for (cn, w, h), (_mn, m) in zip(r.curves, r.margins):
            if cn == name:
                curves.append((r.cond.name, w, h))
                ms[r.cond.name] = m
    if len(curves) < 2:
        return None
    return _image(plots.nichols_small_multiples(
        curves, title=f"{name} loop, every condition (same axes)", margins=ms))


class Trajectory(list):
    """The :class:`ConditionResult` of every condition, in flight-time order,
    and ``loop_charts``: ``{loop name: base64 SVG}`` of :func:`loop_chart`."""

    loop_charts: dict


# ---------------------------------------------------------------- processes
def _worker_init():
    """One BLAS thread per worker process: the processes share the cores, and
    the products are small (91 states: one thread takes a quarter less CPU
    than two, which spin).  And matplotlib imported (0.4 s) while the main
    process still reads the systems files."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    import matplotlib.backends.backend_svg  # noqa: F401
    import matplotlib.figure  # noqa: F401


def _started():
    """A first task: the pool starts its processes (and their initializer) at once."""


def _task(kind, arg, opt):
    """One unit of work in a worker: (result, its log lines, CPU seconds)."""
    lines: list[str] = []
    t0 = time.process_time()
    if kind == "open":
        out = analyze_open_loop(arg, opt, lines.append)
    elif kind == "closed":
        out = analyze_closed_loop(arg, opt, lines.append)
    else:
        out = loop_chart(*arg)
    if kind != "chart":
        out.cond = None          # the caller has it: not sent back with its systems
    return out, lines, time.process_time() - t0


def _only(name, results):
    """What :func:`loop_chart` needs of one loop, light to send to a process."""
    out = []
    for r in results:
        keep = [k for k, (cn, _w, _h) in enumerate(r.curves) if cn == name]
        out.append(ConditionResult(Condition(r.cond.name, r.cond.path),
                                   margins=[r.margins[k] for k in keep],
                                   curves=[r.curves[k] for k in keep]))
    return out


def _jobs(opt: ReportOptions, tasks: int) -> int:
    import os

    n = opt.jobs if opt.jobs is not None else (os.cpu_count() or 1)
    return max(1, min(int(n), tasks))


def analyze_trajectory(folder, options: ReportOptions | None = None,
                       log: Callable[[str], None] = _quiet,
                       hint: str = " (run the input files first)") -> "Trajectory":
    """Analyse every flight condition found in ``folder`` (see
    :func:`write_report`); ``hint`` ends the message when there is none.

    The open-loop part (margins, Nichols and Bode charts) and the
    closed-loop part (modes, responses) of every condition, and then the
    per-loop charts across the conditions, run in ``options.jobs``
    processes (:mod:`concurrent.futures`); the results come back in the order
    of the conditions whatever the order they finish in, so the page does not
    depend on the number of processes.  Every number is computed on the full
    frequency and time grids; the charts draw fewer points
    (:func:`flixpy.analysis.plots.decimate`).
    """
    opt = options or ReportOptions()
    # at most two parts per systems file; the processes start before the files are read
    files = sum(1 for p in Path(folder).rglob("*") if p.suffix.lower() in (".h5", ".hdf5")) \
        if Path(folder).is_dir() else 0
    jobs = _jobs(opt, 2 * max(files, 1))
    if jobs == 1:
        return _analyze(folder, opt, log, hint, None, 1)
    import concurrent.futures as cf
    import multiprocessing as mp

    ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
    with cf.ProcessPoolExecutor(jobs, mp_context=ctx, initializer=_worker_init) as pool:
        for _ in range(jobs):
            pool.submit(_started)
        return _analyze(folder, opt, log, hint, pool, jobs)


def _analyze(folder, opt, log, hint, pool, jobs) -> "Trajectory":
    """:func:`analyze_trajectory` in this process (``pool`` None) or in ``pool``."""
    conds = find_conditions(folder, log)
    if not conds:
        raise FlixpyError(f"{folder}: no systems titled 'Open-Loop System at ...' or "
                          "'Closed-Loop Simulation System at ...' in the *.h5 files below "
                          f"it{hint}")
    log(f"report: {len(conds)} flight conditions: {', '.join(c.name for c in conds)}")
    tasks = [("open", c) for c in conds] + [("closed", c) for c in conds]
    t0 = time.perf_counter()
    done = [0]

    def progress(what, lines, cpu):
        for line in lines:
            log(line)
        done[0] += 1
        el = time.perf_counter() - t0
        left = len(tasks) - done[0]
        log(f"report: {what} done in {cpu:.2f} s CPU ({done[0]}/{len(tasks)}, {el:.1f} s"
            + (f", about {el / done[0] * left:.0f} s left)" if left else ")"))

    if pool is None:
        from threadpoolctl import threadpool_limits

        parts = []
        with threadpool_limits(1):          # as in the workers: small products, one thread
            for kind, c in tasks:
                out, lines, cpu = _task(kind, c, opt)
                out.cond = c
                progress(f"{c.name} {'open' if kind == 'open' else 'closed'} loop", lines, cpu)
                parts.append(out)
            opens, closes = parts[:len(conds)], parts[len(conds):]
            results = [_merge(a, b) for a, b in zip(opens, closes)]
            names = list(dict.fromkeys(n for r in results for n, _w, _h in r.curves))
            charts = {n: loop_chart(n, results) for n in names}
    else:
        log(f"report: {len(tasks)} parts in {jobs} processes")
        futures = [pool.submit(_task, kind, c, opt) for kind, c in tasks]
        parts = []
        for (kind, c), f in zip(tasks, futures):        # in order: deterministic
            out, lines, cpu = f.result()
            out.cond = c
            progress(f"{c.name} {'open' if kind == 'open' else 'closed'} loop", lines, cpu)
            parts.append(out)
            if len(parts) == len(conds):                 # every open loop: the loop charts
                names = list(dict.fromkeys(n for r in parts for n, _w, _h in r.curves))
                chart_futures = {n: pool.submit(_task, "chart", (n, _only(n, parts)), opt)
                                 for n in names}
        results = [_merge(a, b) for a, b in zip(parts[:len(conds)], parts[len(conds):])]
        charts = {n: f.result()[0] for n, f in chart_futures.items()}
    out = Trajectory(results)
    out.loop_charts = charts
    return out


# ---------------------------------------------------------------------------
# HTML

_CSS = """
body{font-family:sans-serif;margin:1.5em;max-width:1100px;color:#222}
h1{font-size:1.5em} h2{font-size:1.25em;border-bottom:1px solid #999;margin-top:2em}
h3{font-size:1.05em}
table{border-collapse:collapse;margin:0.5em 0 1em 0;font-size:0.9em}
th,td{border:1px solid #bbb;padding:2px 8px;text-align:right}
th{background:#eee} td.l,th.l{text-align:left}
.bad{color:#b00;font-weight:bold} .ok{color:#070}
img{max-width:100%;border:1px solid #ddd;margin:0.3em 0}
pre{font-size:0.75em;background:#f7f7f7;padding:0.5em;overflow-x:auto}
.note{color:#a50}
tr.bad td{background:#fee}
"""


def _e(x) -> str:
    return html.escape(str(x))


def _num(v, spec=".3f", unit=""):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "&ndash;"
    return f"{format(v, spec)}{unit}"


def _at(v, w, spec=".2f"):
    if v is None:
        return "&ndash;"
    return f"{format(v, spec)} @ {w:.4g}"


def _pm_at(pm_deg, w):
    """A phase margin cell: its size, its direction (lag/lead, :func:`pm_text`) and frequency."""
    if pm_deg is None:
        return "&ndash;"
    return f"{_e(pm_text(pm_deg, '.1f'))} @ {w:.4g}"


def _img(b64, alt):
    return f'<img alt="{_e(alt)}" src="data:image/svg+xml;base64,{b64}">'


def _verdict_html(verdict: str) -> str:
    if verdict == "stable":
        return "<span class='ok'>stable</span>"
    return f"<span class='bad'>{_e(verdict.upper())}</span>"


def _margins_table(res: ConditionResult) -> str:
    checks = dict(res.checks)
    req = bool(res.checks)
    rows = ["<table class='margins'><tr><th class='l'>loop</th><th class='l'>input</th>"
            "<th>GM increase (dB @ rad/s)</th><th>GM reduction (dB @ rad/s)</th>"
            "<th>PM (deg lag/lead @ rad/s)</th><th>delay margin (s)</th>"
            "<th>disk margin (&plusmn;dB, &plusmn;deg)</th>"
            "<th>gain / phase crossovers</th><th>loop closed</th>"
            + ("<th>requirements</th>" if req else "") + "</tr>"]
    for name, m in res.margins:
        disk = "&ndash;"
        if m.disk is not None and m.disk.alpha > 0:
            disk = f"{_num(m.disk.gain_high_db, '.2f')}, {_num(m.disk.phase_deg, '.1f')}"
        st = _verdict_html(m.closed_loop_verdict)
        if m.nyquist_consistent is False:
            st += " <span class='bad'>(Nyquist INCONSISTENT)</span>"
        cell = ""
        if req:
            bad = [c for c in checks.get(name, []) if not c.passed]
            cell = ("<td><span class='ok'>PASS</span></td>" if not bad else
                    f"<td><span class='bad'>FAIL ({len(bad)})</span></td>")
        rows.append(f"<tr><td class='l'>{_e(name)}</td><td class='l'>{_e(m.loop_name)}</td>"
                    f"<td>{_at(m.gm_high_db, m.gm_high_frequency)}</td>"
                    f"<td>{_at(m.gm_low_db, m.gm_low_frequency)}</td>"
                    f"<td>{_pm_at(m.pm_deg, m.pm_frequency)}</td>"
                    f"<td>{_num(m.delay_margin, '.3g')}</td><td>{disk}</td>"
                    f"<td>{len(m.gain_crossovers)} / {len(m.phase_crossovers)}</td>"
                    f"<td>{st}</td>{cell}</tr>")
    rows.append("</table>")
    details = "".join(f"<details><summary>all crossings and peaks, {_e(name)} loop</summary>"
                      f"<pre>{_e(m.table())}</pre></details>" for name, m in res.margins)
    return "\n".join(rows) + details + (_checks_table(res) if req else "")


def _checks_table(res: ConditionResult) -> str:
    rows = ["<table class='requirements'><tr><th class='l'>loop</th>"
            "<th class='l'>requirement</th><th>status</th><th class='l'>worst / violations</th>"
            "</tr>"]
    for name, cs in res.checks:
        for c in cs:
            cls = "ok" if c.passed else "bad"
            tr = "<tr>" if c.passed else "<tr class='bad'>"
            rows.append(f"{tr}<td class='l'>{_e(name)}</td>"
                        f"<td class='l'>{_e(c.requirement)}</td>"
                        f"<td><span class='{cls}'>{c.status}</span></td>"
                        f"<td class='l'>{_e(c.detail)}</td></tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _modes_table(res: ConditionResult) -> str:
    rows = ["<table class='modes'><tr><th>#</th><th>eigenvalue</th><th>frequency (rad/s)</th>"
            "<th>damping &zeta;</th></tr>"]
    for k, md in enumerate(res.modes, start=1):
        e = md.eigenvalue
        cls = " class='bad'" if md.damping <= 0 else ""
        ev = f"{e.real:.4g}" + (f" &plusmn; {e.imag:.4g}j" if e.imag > 0 else "")
        rows.append(f"<tr{cls}><td>{k}</td><td>{ev}</td><td>{md.frequency_rad_s:.4g}</td>"
                    f"<td>{md.damping:.4f}</td></tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _response_table(summary, band=None) -> str:
    settle = band is not None
    rows = ["<table><tr><th class='l'>output</th><th>peak</th><th>final</th>"
            + (f"<th>settling time (s, {100 * band:g} % band)</th>" if settle else "")
            + "</tr>"]
    for name, peak, _absmax, final, t_settle in summary:
        cell = ""
        if settle:
            cell = ("<td>&ndash;</td>" if t_settle is None else
                    "<td class='bad'>not settled</td>" if math.isinf(t_settle) else
                    f"<td>{t_settle:.3g}</td>")
        rows.append(f"<tr><td class='l'>{_e(name)}</td><td>{_num(peak, '.4g')}</td>"
                    f"<td>{_num(final, '.4g')}</td>{cell}</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _tracking_html(tracking, opt: ReportOptions) -> str:
    rows = ["<table><tr><th class='l'>commanded attitude</th><th>command (deg)</th>"
            "<th>steady state (deg)</th><th>error (deg)</th><th>error (%)</th></tr>"]
    for r in tracking:
        cls = " class='bad'" if r["flag"] else ""        # on the cells: rows 'bad' are requirements
        pct = 100.0 * r["error"] / r["command"] if r["command"] else math.nan
        what = " TRACKING ERROR" if r["flag"] else ("" if r.get("settled", True) else
                                                    " (not settled: not the steady state)")
        rows.append(f"<tr><td class='l'>{_e(r['series'])}</td><td>{r['command']:g}</td>"
                    f"<td{cls}>{r['final']:.4g}</td><td{cls}>{r['error']:+.4g}</td>"
                    f"<td{cls}>{pct:+.1f}{what}</td></tr>")
    rows.append("</table>")
    bad = [r for r in tracking if r["flag"]]
    note = (f"<p class='bad'>Tracking error: {len(bad)} of {len(tracking)} commanded attitudes "
            f"settle more than {100 * opt.settling_band:g} % away from the command.</p>"
            if bad else "")
    return note + "\n".join(rows)


def _anchor(name):
    return "c-" + re.sub(r"[^A-Za-z0-9]+", "-", name).strip("-")


def _condition_html(res: ConditionResult, opt: ReportOptions) -> str:
    c = res.cond
    out = [f"<h2 id='{_anchor(c.name)}'>{_e(c.name)}</h2>",
           f"<p>Systems file <code>{_e(c.path.name)}</code>"
           + (f"; open loop <i>{_e(c.open_loop.title)}</i> ({c.open_loop.n_states} states)"
              if c.open_loop else "")
           + (f"; closed loop <i>{_e(c.closed_loop.title)}</i> ({c.closed_loop.n_states} states)"
              if c.closed_loop else "") + "</p>"]
    for n in res.notes:
        out.append(f"<p class='note'>{_e(n)}</p>")
    if res.margins:
        out.append(f"<h3>Stability margins (one loop open, others closed with u = "
                   f"{'+' if opt.closure_sign > 0 else '-'}y; negative-feedback L = "
                   f"{'-' if opt.closure_sign > 0 else '+'}G)</h3>")
        out.append(_margins_table(res))
    if res.stability is not None:
        st = res.stability
        word = _verdict_html(st.verdict)
        if st.verdict == "unstable":
            word += f" <span class='bad'>({st.unstable} eigenvalues with Re &gt; 0)</span>"
        elif st.verdict == "marginal":
            word += (f" <span class='bad'>({st.marginal} eigenvalues on the imaginary "
                     "axis)</span>")
        out.append(f"<h3>Closed-loop modes: {word}</h3>"
                   f"<p>Largest real part {st.max_real:.4g} (eigenvalues judged each against "
                   f"its own error bound); {st.neutral} at the origin (uncontrolled "
                   "integrators, neutral). Least-damped modes:</p>")
        out.append(_modes_table(res))
    for key, alt in (("nichols", "Nichols chart"), ("bode", "Bode diagram")):
        if key in res.images:
            out.append(_img(res.images[key], f"{alt} {c.name}"))
    if res.t_end is not None:
        out.append(f"<p>Simulations 0&ndash;{res.t_end:g} s with a {opt.dt:g} s step: "
                   f"{_e(res.t_end_why)}.</p>")
    for key, what in (("step", f"Response to {opt.command_deg:g}&deg; attitude commands"),
                      ("gust", f"Response to a {opt.gust_ftps:g} ft/s wind-gust pulse of "
                               f"{opt.gust_duration:g} s")):
        r = getattr(res, key)
        if r is None:
            continue
        out.append(f"<h3>{what}</h3><p>inputs: {_e(', '.join(r['inputs']))}</p>")
        if r["diverges_at"] is not None:
            out.append(f"<p class='bad'>the response diverges (shown up to "
                       f"t = {r['diverges_at']:.3g} s)</p>")
        out.append(_img(res.images[key], html.unescape(what)))     # alt is text, escaped once
        if key == "step" and r.get("shown_to") is not None and res.t_end is not None \
                and r["shown_to"] < res.t_end:
            out.append(f"<p>The chart shows the transient, 0&ndash;{r['shown_to']:g} s; the "
                       f"final values marked are those at {res.t_end:g} s.</p>")
        out.append(_response_table(r["summary"], opt.settling_band if key == "step" else None))
        if key == "step" and r.get("tracking"):
            out.append(_tracking_html(r["tracking"], opt))
    return "\n".join(out)


def _trajectory_table(results) -> str:
    req = any(r.checks for r in results)
    rows = ["<table class='trajectory'><tr><th class='l'>condition</th>"
            "<th>min GM increase (dB, loop)</th><th>worst GM reduction (dB, loop)</th>"
            "<th>min |PM| (deg lag/lead, loop)</th><th>least damping &zeta; (at &omega;, rad/s)</th>"
            "<th>closed loop</th>" + ("<th>requirements</th>" if req else "") + "</tr>"]
    for r in results:
        def pick(attr, key):
            vals = [(getattr(m, attr), name) for name, m in r.margins
                    if getattr(m, attr) is not None]
            if not vals:
                return "&ndash;"
            v, name = min(vals, key=lambda x: key(x[0]))
            return f"{v:.2f} ({_e(name)})"
        gm_hi = pick("gm_high_db", lambda v: v)
        gm_lo = pick("gm_low_db", lambda v: -v)          # the reduction closest to 0 dB
        pms = [(m.pm_deg, name) for name, m in r.margins if m.pm_deg is not None]
        pm = "&ndash;"
        if pms:                                          # the smallest |PM|, with its direction
            v, name = min(pms, key=lambda x: abs(x[0]))
            pm = f"{_e(pm_text(v, '.2f'))} ({_e(name)})"
        md = f"{r.modes[0].damping:.4f} ({r.modes[0].frequency_rad_s:.3g})" if r.modes else "&ndash;"
        st = "&ndash;" if r.stability is None else _verdict_html(r.stability.verdict)
        cell = ""
        if req:
            bad = r.failed_loops()
            cell = ("<td><span class='ok'>PASS</span></td>" if not bad else
                    f"<td><span class='bad'>FAIL: {_e(', '.join(bad))}</span></td>")
        rows.append(f"<tr><td class='l'><a href='#{_anchor(r.cond.name)}'>{_e(r.cond.name)}"
                    f"</a></td><td>{gm_hi}</td><td>{gm_lo}</td><td>{pm}</td><td>{md}</td>"
                    f"<td>{st}</td>{cell}</tr>")
    rows.append("</table>")
    return "\n".join(rows)


def _axis_charts(results) -> str:
    """One chart per loop across the trajectory (seed Figure 7.2): small
    multiples, one Nichols panel per condition."""
    charts = getattr(results, "loop_charts", None)
    if charts is None:
        names = list(dict.fromkeys(n for r in results for n, _w, _h in r.curves))
        charts = {n: loop_chart(n, results) for n in names}
    return "\n".join(_img(svg, f"{n} loop Nichols charts, every condition")
                     for n, svg in charts.items() if svg is not None)


def render_report(folder, results, options: ReportOptions | None = None) -> str:
    """The self-contained HTML page of analysed conditions."""
    opt = options or ReportOptions()
    body = [f"<h1>Flight-control stability and performance: {_e(Path(folder).name)}</h1>",
            f"<p>{len(results)} flight conditions from <code>{_e(str(folder))}</code>. "
            f"Frequency grid {(opt.omega.size if opt.omega is not None else 44000)} points "
            "(margins searched over the whole frequency axis; the charts draw each curve "
            "through a few of its points per half pixel, every number uses all "
            "of them); simulations with a "
            f"{opt.dt:g} s step (exact zero-order-hold discretization), "
            + (f"{opt.t_end:g} s long" if opt.t_end is not None else
               "as long as each condition's attitude responses to the command steps take to "
               f"settle within {100 * opt.settling_band:g} % of their final values (a bound "
               "from the closed-loop modes, plus 10 %, at least "
               f"{opt.t_end_min:g} s, at most {opt.t_end_max:g} s)")
            + ".</p>"]
    if opt.requirements is not None:
        req = opt.requirements
        failed = [(r.cond.name, name) for r in results for name in r.failed_loops()]
        n = sum(len(r.checks) for r in results)
        head = (f"<p class='ok'>Requirements <code>{_e(req.source)}</code>"
                f"{' (' + _e(req.title) + ')' if req.title else ''}: all {n} loops PASS.</p>"
                if not failed else
                f"<p class='bad'>Requirements <code>{_e(req.source)}</code>"
                f"{' (' + _e(req.title) + ')' if req.title else ''}: {len(failed)} of {n} "
                "loops FAIL: " + _e(", ".join(f"{c} {l}" for c, l in failed)) + ".</p>")
        body.append(head)
    body += ["<h2 id='trajectory'>Across the trajectory</h2>", _trajectory_table(results),
             _axis_charts(results)]
    body += [_condition_html(r, opt) for r in results]
    body.append(dispersion_section(folder))       # the dispersion runs' results files, if any
    return ("<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
            f"<title>flixpy report: {_e(Path(folder).name)}</title><style>{_CSS}</style>"
            "</head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def save_report(page: str, out_path, hint: str = "") -> Path:
    """Write the page (staged and committed by :class:`flixpy.transaction.Transaction`:
    replaced at the end, or not at all); missing folders above it are created."""
    out = Path(out_path)
    txn = Transaction(hint)
    if not out.parent.is_dir():
        txn.make_folder(out.parent, parents=True)
    txn.add(out, page.encode("utf-8"))
    txn.commit()
    return out


def write_report(folder, out_path=None, options: ReportOptions | None = None,
                 log: Callable[[str], None] = _quiet, hint: str = "") -> Path:
    """Write the HTML report of every flight condition found in ``folder``.

    Parameters
    ----------
    folder : path-like
        Searched recursively for ``*.h5`` systems files (see
        :func:`find_conditions`).
    out_path : path-like, optional
        The HTML file to write; default ``folder/report.html`` (beside the
        inputs, not the current folder).
    options : ReportOptions, optional
        Frequency grid, simulation length and excitations, requirements.
    log : callable, optional
        Progress messages.
    hint : str, optional
        Appended to the message when the page cannot be written (e.g. how to
        write it elsewhere).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    FlixpyError
        When the folder holds no open-loop or closed-loop analysis systems.
    """
    opt = options or ReportOptions()
    t0 = time.perf_counter()
    if out_path is None:
        out_path = Path(folder) / "report.html"
    if Path(out_path).parent.is_dir():
        check_folder(Path(out_path).parent, hint)          # say it before the work
    results = analyze_trajectory(folder, opt, log)
    page = render_report(folder, results, opt)
    out = save_report(page, out_path, hint)
    log(f"report: wrote {out} ({len(page) // 1024} kB, {time.perf_counter() - t0:.1f} s)")
    return out
