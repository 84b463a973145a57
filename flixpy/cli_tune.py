"""``flixpy tune``: search the free gains and filters for the design that meets
every requirement with the most margin to spare (docs/tuning.md).

Results (the before/after table per condition) go to stdout, progress to
stderr.  Exit status 0 when the tuned design meets every requirement at
every condition, 1 when it does not (or on an error), 2 on a usage error.
"""

from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path

import click

__all__ = ["tune", "result_table", "result_json"]


def _log(msg: str) -> None:
    click.echo(msg, err=True)


def _quiet(msg: str) -> None:
    pass


def _fmt(v, spec=".4g") -> str:
    width = "".join(ch for ch in spec.split(".")[0] if ch.isdigit())
    if v is None:
        return "-".rjust(int(width or 0))
    if isinstance(v, float) and not math.isfinite(v):
        return ("inf" if v > 0 else "-inf").rjust(int(width or 0))
    return format(v, spec)


def _checks(reqs, ev, names):
    """(loop, Check) of every requirement of every file of every loop of an evaluation."""
    out = []
    for req in reqs:
        for m, name in zip(ev.margins, names):
            out += [(name, c) for c in req.check(m)]
    return out


_UNIT = {"gain_margin": "dB", "phase_margin": "deg", "peaks": "dB", "disk_margin_alpha": "",
         "closed_loop_max_real": "1/s", "delay_margin_s": "s", "gain_stabilized": "dB"}


def _short(c) -> str:
    key = c.key.split("[")[0]
    text = c.requirement
    for a, b in ((" at every phase crossover", ""), (" at every gain crossover", ""),
                 ("gain margin >= ", "GM "), ("|phase margin| >= ", "|PM| >= "),
                 (" (increase) and <= ", "/"), (" (reduction)", ""),
                 ("closed loop stable, largest real part < ", "max Re < "),
                 (" 1/s (origin excepted)", ""), (" rad/s", ""), ("disk margin alpha", "disk alpha"),
                 (" below 0 dB", " down"), (" from -180", ""),
                 (" (gain-stabilized, no gain crossover)", "")):
        text = text.replace(a, b)
    return text if key in _UNIT else c.key


def result_table(results, req) -> str:
    """The before/after table of every condition (for people)."""
    out = []
    for r in results:
        c_names = [m.axis or m.loop_name for m in r.before.margins]
        out.append(f"{r.condition} ({r.path.name}): {len(r.names)} free parameters, "
                   f"{r.evaluations} evaluations, {r.seconds:.1f} s")
        w = max([len(n) for n in r.names] + [9])
        out.append(f"  {'parameter':<{w}}  {'before':>11}  {'after':>11}  bounds")
        for n, a, b, (lo, hi) in zip(r.names, r.x_before, r.x_after, r.bounds):
            out.append(f"  {n:<{w}}  {_fmt(a, '11.5g')}  {_fmt(b, '11.5g')}  [{lo:.4g}, {hi:.4g}]")
        if req:
            before = _checks(req, r.before, c_names)
            after = _checks(req, r.after, c_names)
            rows = [(loop, _short(cb), cb, ca) for (loop, cb), (_l, ca) in zip(before, after)]
            wr = max([len(x[1]) for x in rows] + [11])
            wl = max([len(x[0]) for x in rows] + [5])
            out.append(f"  {'loop':<{wl}} {'requirement':<{wr}}  {'before':>10}        {'after':>10}")
            for loop, text, cb, ca in rows:
                unit = _UNIT.get(cb.key.split("[")[0], "")
                out.append(f"  {loop:<{wl}} {text:<{wr}}  {_fmt(cb.value, '10.4g')} {cb.status:<4}   "
                           f"{_fmt(ca.value, '10.4g')} {ca.status:<4} {unit}".rstrip())
        for g in [s for s in r.after.slacks if s.key == "goal"]:
            b = next((s for s in r.before.slacks if s.key == "goal" and s.what == g.what), None)
            out.append(f"  goal   {g.what}: before {_fmt(b.value if b else None)} "
                       f"{'PASS' if b and b.slack >= 0 else 'FAIL'}, after {_fmt(g.value)} "
                       f"{'PASS' if g.slack >= 0 else 'FAIL'}")
        out.append(f"  smallest slack: before {_worst(r.before)}; after {_worst(r.after)}")
        out.append("")
    return "\n".join(out).rstrip()


def _worst(ev) -> str:
    if not ev.stable:
        return f"closed loop UNSTABLE (max Re {_fmt(ev.max_real)})"
    w = ev.worst
    if w is None:
        return "none"
    return f"{w.slack:+.3f} ({w.loop} {w.what}: {_fmt(w.value)} vs {_fmt(w.limit)})"


def meets(r, req) -> bool:
    """Whether a result's tuned design meets every requirement and goal."""
    if not r.after.stable:
        return False
    if req:
        names = [m.axis or m.loop_name for m in r.after.margins]
        if not all(c.passed for _l, c in _checks(req, r.after, names)):
            return False
    return all(s.slack >= 0 for s in r.after.slacks if s.key == "goal")


def result_json(results, req) -> list:
    out = []
    for r in results:
        names = [m.axis or m.loop_name for m in r.before.margins]
        item = {"condition": r.condition, "input": str(r.path), "seconds": r.seconds,
                "evaluations": r.evaluations,
                "parameters": [{"name": n, "before": a, "after": b, "bounds": list(bd)}
                               for n, a, b, bd in zip(r.names, r.x_before, r.x_after, r.bounds)],
                "changed_lines": r.changed_lines, "meets_requirements": meets(r, req)}
        for which, ev in (("before", r.before), ("after", r.after)):
            item[which] = {"stable": ev.stable, "max_real": ev.max_real,
                           "checks": ([{"loop": loop, **c.to_dict()} for loop, c in _checks(req, ev, names)]
                                      if req else []),
                           "goals": [{"goal": s.what, "value": s.value, "slack": s.slack}
                                     for s in ev.slacks if s.key == "goal"]}
        out.append(item)
    return out


@click.command()
@click.argument("tune_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("inputs", nargs=-1, type=click.Path(exists=True, path_type=Path))
@click.option("--require", "-r", "require", multiple=True,
              type=click.Path(exists=True, dir_okay=False, path_type=Path),
              help="Requirements file (TOML; repeatable, every one applies); default: the tune "
                   "file's 'requirements'.")
@click.option("--write", is_flag=True,
              help="Write the tuned numbers into the input files (comments and layout kept).")
@click.option("--shared", is_flag=True,
              help="Tune one set of values for all the conditions given, against the worst of them.")
@click.option("--jobs", "-j", type=click.IntRange(1, 64), default=None,
              help="Worker processes (default: the number of CPUs, at most 2 per condition).")
@click.option("--starts", type=click.IntRange(1, 100), help="Starts per condition (default: the tune file's).")
@click.option("--seed", type=click.IntRange(0), help="Seed of the random starts.")
@click.option("--max-evaluations", type=click.IntRange(1), help="Evaluations per start.")
@click.option("--method", type=click.Choice(["cobyqa", "nelder-mead", "powell", "cobyla"]),
              help="The minimizer (default: the tune file's, else cobyqa).")
@click.option("--json", "as_json", is_flag=True, help="Results as JSON on stdout.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
def tune(tune_file, inputs, require, write, shared, jobs, starts, seed, max_evaluations, method,
         as_json, quiet):
    """Tune free gains and filter parameters to meet requirements.

    TUNE_FILE (TOML) declares the free parameters with their bounds, the
    requirements file, the input files (one per flight condition; INPUTS on
    the command line replace them) and the search options (docs/tuning.md).
    Each condition is tuned on its own, its starts in parallel processes;
    with --shared, one set of values is tuned for all of them against the
    worst condition.  Prints the free parameters and every requirement of
    every loop before and after; with --write, the tuned numbers are written
    into the input files.  Exit status 1 when the tuned design misses a
    requirement.
    """
    from .runner import input_files
    from .tuning.spec import load_tune
    from .tuning.tune import _requirements, tune_each, tune_shared, write_designs

    spec = load_tune(tune_file)
    for key, value in (("starts", starts), ("seed", seed), ("max_evaluations", max_evaluations),
                       ("method", method)):
        if value is not None:
            setattr(spec.options, key, value)
    paths = input_files(inputs) if inputs else spec.inputs
    if not paths:
        raise click.UsageError("no input files: give INPUTS or 'inputs' in the tune file")
    req_path = list(require) or spec.requirements
    req = _requirements(req_path)
    log = _quiet if quiet else _log
    if jobs is None:
        jobs = os.cpu_count() or 1
    if shared:
        results = tune_shared(paths, spec, req_path, jobs=jobs, quiet=quiet, log=log)
    else:
        results = tune_each(paths, spec, req_path, jobs=jobs, quiet=quiet, log=log)
    if as_json:
        click.echo(json.dumps(result_json(results, req), indent=2))
    else:
        click.echo(result_table(results, req))
    if write:
        better = [r for r in results if r.after.cost <= r.before.cost]
        for r in results:
            if r not in better:
                log(f"{r.path}: not written: the tuned design is no better than the file's")
        write_designs(better, log=log)
    if not all(meets(r, req) for r in results):
        sys.exit(1)
