"""``flixpy sim``: the time response of a system to steps and square pulses."""

from __future__ import annotations

import csv
import json
import math
import sys

import click
import numpy as np

from .cli_common import (PLOT_SUFFIXES, SYSTEMS, TITLE, OutputFile, Positive, check_output,
                         csv_text, log, write_output)
from .errors import FlixpyError
from .physics.units import DEG2RAD, RAD2DEG

__all__ = ["sim", "parse_step", "parse_pulse", "Spec", "STEP", "PULSE"]


def _float(text, what, spec):
    try:
        v = float(text)
    except ValueError:
        raise ValueError(f"{spec}: {what} '{text}' is not a number") from None
    if not math.isfinite(v):
        raise ValueError(f"{spec}: {what} must be finite")
    return v


def parse_step(spec: str):
    """``INPUT=AMPLITUDE[@START]`` -> (input, amplitude, start); ValueError
    saying what was expected."""
    inp, eq, rest = spec.rpartition("=")
    if not eq or not inp.strip() or not rest.strip():
        raise ValueError(f"'{spec}': expected INPUT=AMPLITUDE[@START], "
                         "e.g. 2=1@0 or 'Pitch Attitude Command (rad)=0.01745'")
    amp, at, start = rest.partition("@")
    return (inp.strip(), _float(amp, "amplitude", f"'{spec}'"),
            _float(start, "start time", f"'{spec}'") if at else 0.0)


def parse_pulse(spec: str):
    """``INPUT=AMPLITUDE@START:DURATION`` -> (input, amplitude, start,
    duration); ValueError saying what was expected."""
    inp, eq, rest = spec.rpartition("=")
    amp, at, when = rest.partition("@")
    start, colon, dur = when.partition(":")
    if not eq or not inp.strip() or not at or not colon:
        raise ValueError(f"'{spec}': expected INPUT=AMPLITUDE@START:DURATION, "
                         "e.g. 4=30@1:5 (30 ft/s gust from 1 s for 5 s)")
    where = f"'{spec}'"
    d = _float(dur, "duration", where)
    if d <= 0:
        raise ValueError(f"{where}: duration must be positive")
    return (inp.strip(), _float(amp, "amplitude", where), _float(start, "start time", where), d)


class Spec(click.ParamType):
    """An option value parsed by ``parse`` (:func:`parse_step`,
    :func:`parse_pulse`); its ValueError is click's usage error."""

    def __init__(self, parse, name: str):
        self.parse, self.name = parse, name

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        try:
            return self.parse(value)
        except ValueError as exc:
            self.fail(str(exc), param, ctx)


STEP = Spec(parse_step, "INPUT=AMP[@START]")
PULSE = Spec(parse_pulse, "INPUT=AMP@START:DURATION")


def _output_keys(values):
    keys = []
    for v in values:
        parts = [p.strip() for p in v.split(",")]
        if len(parts) > 1 and all(p.isdigit() for p in parts):
            keys.extend(int(p) for p in parts)
        else:
            keys.append(v)
    return keys


_SIM_OUT = OutputFile((".csv", ".h5"), "simulation")


@click.command()
@SYSTEMS
@TITLE
@click.option("--step", "steps", multiple=True, type=STEP, metavar="INPUT=AMP[@START]",
              help="Step input (repeatable).")
@click.option("--pulse", "pulses", multiple=True, type=PULSE,
              metavar="INPUT=AMP@START:DURATION", help="Square pulse (repeatable).")
@click.option("--t-end", type=Positive(), default=100.0, show_default=True, help="End time (s).")
@click.option("--dt", type=Positive(), default=0.01, show_default=True, help="Time step (s).")
@click.option("--outputs", "outputs", multiple=True, metavar="LABEL_OR_INDEX",
              help="Output to keep (repeatable; default all).")
@click.option("--deg", is_flag=True, help="Amplitudes of radian inputs are in degrees.")
@click.option("--deg-out", is_flag=True, help="Report radian outputs in degrees.")
@click.option("--method", type=click.Choice(["zoh", "foh"]), default="zoh", show_default=True,
              help="Input hold of the exact discretization.")
@click.option("--out", "-o", type=_SIM_OUT, help="Write .csv or .h5.")
@click.option("--plot", type=OutputFile(PLOT_SUFFIXES, "plot"),
              help="Time histories (.png/.pdf/.svg).")
@click.option("--json", "as_json", is_flag=True, help="Summary (peaks, stepinfo) as JSON on stdout.")
@click.option("--settling-band", type=click.FloatRange(0.0, 1.0, min_open=True, max_open=True),
              default=0.02, show_default=True,
              help="Settling band, a fraction of the step (MATLAB's SettlingTimeThreshold).")
def sim(systems, title, steps, pulses, t_end, dt, outputs, deg, deg_out, method, out, plot,
        as_json, settling_band):
    """Time response of a system to steps and square pulses.

    SYSTEMS is a systems file and TITLE a system in it, normally a
    "Closed-Loop Simulation System at ...".  Inputs are named by 1-based
    number or label (a unique piece of a label is enough).

    --step INPUT=AMPLITUDE[@START] (repeatable) adds a step at START
    (default 0 s); --pulse INPUT=AMPLITUDE@START:DURATION adds a square
    pulse.  Amplitudes are in the input's units (radians for attitude
    commands); with --deg, amplitudes of inputs whose label states radians
    ("rad", "radians", "rad/sec") are given in degrees (deg/s) instead.
    Example, 1 deg pitch and yaw commands and a 30 ft/s gust of 5 s at 60 s:

    \b
        flixpy sim T108.h5 "Closed-Loop Simulation System at T=108 sec" --deg
        --step 2=1 --step 3=1 --pulse 4=30@60:5 --t-end 100

    --outputs picks outputs (repeatable, or a comma list of numbers; default
    all); --deg-out reports outputs in radians as degrees.  The simulation
    is the exact discretization of the continuous system with zero-order
    hold (--method foh: first-order hold) on the grid 0, DT, ..., T_END.
    CSV columns: time_s, then one column per output; without --out the CSV
    goes to stdout.  With --out a summary is printed per output: peak, its
    time and the final value, and with --step MATLAB stepinfo figures
    measured from the first step (rise time 10-90 %, settling time into a
    band of --settling-band of the step, overshoot %) for the outputs the
    steps command: a step on "Pitch Attitude Command" commands "Pitch
    Attitude ..." (the others get their peak only); steps on inputs that are
    not commands give every output the figures.  --json prints that
    summary as JSON instead (and no CSV on stdout).  --plot draws the
    outputs in panels grouped by unit, the unit on each y axis.
    """
    from .analysis.sim import (input_history, is_angle_label, label_in_degrees, select,
                               simulate, stability, time_grid)
    from .systems_file import load

    try:
        t = time_grid(t_end, dt)
    except FlixpyError as exc:                  # the options alone decide it
        raise click.UsageError(f"--t-end {t_end:g} with --dt {dt:g}: {exc}") from None
    sys_ = load(systems).system(title)
    for p in (out, plot):
        if p is not None:
            check_output(p)
    st, pu = list(steps), list(pulses)
    idx = select(sys_, _output_keys(outputs), "outputs") if outputs else list(range(sys_.n_outputs))

    def resolve(key, amp):
        (j,) = select(sys_, [key], "inputs")
        lab = sys_.inputs[j]
        if deg and is_angle_label(lab):
            amp = amp * DEG2RAD
        elif deg:
            log(f"sim: --deg: input {j + 1} '{lab}' is not in radians; amplitude used as given")
        return j + 1, amp

    for k, *_ in st + pu:
        select(sys_, [k], "inputs")           # every name checked before any work
    st = [(*resolve(k, a), s0) for k, a, s0 in st]
    pu = [(*resolve(k, a), s0, d) for k, a, s0, d in pu]
    if not st and not pu:
        log("sim: no --step or --pulse: the response is zero")
    for j, a, s0 in st:
        log(f"sim: step {a:g} on input {j} '{sys_.inputs[j - 1]}' at {s0:g} s")
    for j, a, s0, d in pu:
        log(f"sim: pulse {a:g} on input {j} '{sys_.inputs[j - 1]}' from {s0:g} s for {d:g} s")
    u = input_history(sys_, t, st, pu)
    stab = stability(sys_)
    if not stab.stable:
        log(f"sim: warning: '{sys_.title}' is unstable (max real part {stab.max_real:.4g}): "
            "the response diverges")
    log(f"sim: '{sys_.title}': {sys_.n_states} states, {t.size} times, dt {dt:g} s ({method})")
    y = simulate(sys_, t, u, method=method)[:, idx]
    labels = []
    for c, i in enumerate(idx):
        lab = sys_.outputs[i]
        if deg_out and is_angle_label(lab):
            y[:, c] *= RAD2DEG
            lab = label_in_degrees(lab)
        labels.append(lab)
    if out is None and not as_json:
        _sim_csv(sys.stdout, t, y, labels)
    elif out is not None:
        if out.suffix.lower() == ".csv":
            write_output(out, csv_text(lambda f: _sim_csv(f, t, y, labels)))
        else:
            from .io_hdf5 import hdf5_image

            def fill(f):
                f.create_dataset("time_s", data=t)
                f.create_dataset("outputs", data=y)
                f.create_dataset("inputs", data=u)
                f.attrs["system"] = sys_.title
                f.attrs["output_labels"] = labels
                f.attrs["input_labels"] = list(sys_.inputs)
                f.attrs["method"] = method
            write_output(out, hdf5_image(fill))
        if not as_json:
            click.echo(f"{out}: {t.size} times x {len(idx)} outputs")
    if out is not None or as_json:
        rows = _sim_summary(t, y, labels, [s0 for _, _, s0 in st], settling_band,
                            _step_targets(sys_, idx, [j - 1 for j, _, _ in st]))
        if as_json:
            doc = {"system": sys_.title, "method": method, "dt": dt, "t_end": float(t[-1]),
                   "steps": [{"input": j, "label": sys_.inputs[j - 1], "amplitude": a,
                              "start": s0} for j, a, s0 in st],
                   "pulses": [{"input": j, "label": sys_.inputs[j - 1], "amplitude": a,
                               "start": s0, "duration": d} for j, a, s0, d in pu],
                   "settling_band": settling_band, "file": str(out) if out else None,
                   "outputs": [dict(index=i + 1, **r) for i, r in zip(idx, rows)]}
            click.echo(json.dumps(doc, indent=1, allow_nan=False))
        else:
            click.echo(_sim_table(labels, rows, bool(st)))
    if plot is not None:
        from .analysis.plots import time_plot, unit_panels
        series = {f"{i + 1}: {lab}": y[:, c] for c, (i, lab) in enumerate(zip(idx, labels))}
        panels = unit_panels(list(series))
        time_plot(t, series, plot, title=sys_.title, panels=[g for _, g in panels],
                  ylabels=[u or "(no unit in label)" for u, _ in panels])
        click.echo(f"{plot}: time histories")


def _step_targets(system, idx, stepped) -> list:
    """Per kept output (``idx``): the 1-based input whose step commands it,
    0 when the steps are not commands (every output gets step metrics, as
    for a plain system), None when they are commands but not of this output."""
    from .analysis.sim import commanded_outputs, is_command_label

    if not any(is_command_label(system.inputs[j]) for j in stepped):
        return [0] * len(idx)
    cmd = commanded_outputs(system, stepped)
    return [cmd[i] + 1 if i in cmd else None for i in idx]


def _sim_summary(t, y, labels, step_starts, settling_band, targets=None):
    """Per output: label, peak (value at max |y|), its time, final value, and
    the stepinfo figures from the first step (None without a step).  The step
    metrics (rise, settling, overshoot) only for the outputs the steps
    command (``targets``, see :func:`_step_targets`); the others keep the
    peak only (a pitch command moves roll only by coupling: its "overshoot"
    relative to a tiny final value means nothing)."""
    from .analysis.stepinfo import step_info

    t0 = min(step_starts) if step_starts else None
    targets = targets if targets is not None else [0] * len(labels)
    rows = []
    for c, lab in enumerate(labels):
        v = y[:, c]
        fin = np.isfinite(v)
        k = int(np.argmax(np.where(fin, np.abs(v), -1.0))) if fin.any() else 0
        row = {"label": lab, "peak": float(v[k]) if fin[k] else None, "peak_time": float(t[k]),
               "final": float(v[-1]) if fin[-1] else None, "stepinfo": None,
               "commanded_by": targets[c] or None}
        if t0 is not None and t0 < t[-1]:
            si = step_info(t, v, step_time=t0, settling_threshold=settling_band).to_dict()
            if targets[c] is None:          # not commanded: the peak only
                si = {key: (val if key in ("peak", "peak_time", "step_time") else
                            False if key == "settled" else None) for key, val in si.items()}
            row["stepinfo"] = si
        rows.append(row)
    return rows


def _sim_table(labels, rows, with_steps):
    def num(v, spec):
        return "-" if v is None else format(v, spec)

    width = max(len(s) for s in labels + ["output"])
    head = f"{'output':<{width}}  {'peak':>12}  {'at (s)':>8}  {'final':>12}"
    if with_steps:
        head += f"  {'rise (s)':>9}  {'settle (s)':>10}  {'overshoot %':>11}"
    out = [head]
    for r in rows:
        line = (f"{r['label']:<{width}}  {num(r['peak'], '12.5g')}  {r['peak_time']:8.3f}  "
                f"{num(r['final'], '12.5g')}")
        if with_steps:
            si = r["stepinfo"] or {}
            settle = num(si.get("settling_time"), "10.4g")
            if si.get("settling_time") is not None and not si.get("settled"):
                settle = "unsettled"
            line += (f"  {num(si.get('rise_time'), '9.4g')}  {settle:>10}"
                     f"  {num(si.get('overshoot'), '11.4g')}")
        out.append(line)
    if with_steps:
        out.append("(stepinfo after the first step, relative to the final value: rise 10-90 %, "
                   "settling into the band, for the outputs the command steps command; "
                   "'-': not commanded (peak only), or the output ends where it started; "
                   "'unsettled': still outside the band in the last 10 % of the run, "
                   "simulate longer with --t-end)")
    return "\n".join(out)


def _sim_csv(f, t, y, labels):
    wr = csv.writer(f, lineterminator="\n")
    wr.writerow(["time_s"] + labels)
    for k in range(t.size):
        wr.writerow([f"{t[k]:.10g}"] + [f"{v:.10g}" for v in y[k]])
