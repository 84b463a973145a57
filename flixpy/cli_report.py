"""``flixpy report``: one self-contained HTML report of every flight condition."""

from __future__ import annotations

import sys
import time
from pathlib import Path

import click

from .cli_common import Positive, frequency_grid, grid, log, require_option
from .errors import FlixpyError

__all__ = ["report"]

#: How to write the page elsewhere.
REPORT_HINT = " (use --out FILE to write elsewhere)"
#: What to do when the folder holds no analysis models.
NO_MODELS_HINT = " (run the input files first: flixpy run FOLDER)"


@click.command()
@click.argument("folder", type=click.Path(exists=True, file_okay=False, path_type=Path))
@click.option("--out", "-o", type=click.Path(dir_okay=False, path_type=Path), default=None,
              help="HTML file to write  [default: FOLDER/report.html, beside the inputs]")
@frequency_grid
@click.option("--t-end", type=Positive(), default=None,
              help="Simulation length (s); default: per condition, until the attitude "
                   "responses to the command steps settle within 2 % (30 to 600 s).")
@click.option("--dt", type=Positive(), default=0.01, show_default=True, help="Simulation step (s).")
@click.option("--jobs", "-j", type=click.IntRange(min=1), default=None,
              help="Processes to analyse the conditions in (default: one per CPU).")
@require_option("Requirements file (TOML): failures marked, exit 1 on a FAIL.")
def report(folder, out, n_grid, wmin, wmax, closure, t_end, dt, jobs, require):
    """One self-contained HTML report of every flight condition in FOLDER.

    FOLDER is searched for systems files (*.h5, e.g. written by 'flixpy run')
    holding "Open-Loop System at ..." and "Closed-Loop Simulation System at
    ..." systems.  Per condition: margins of every loop (roll, pitch, yaw),
    the least-damped closed-loop modes, Nichols and Bode charts, the response
    to 1 deg attitude commands and to a 30 ft/s, 5 s wind-gust pulse; then a
    table across the trajectory and, per loop, small Nichols charts of every
    condition.  Images are embedded (base64 SVG), so the page needs no
    network.  Writes FOLDER/report.html (or --out FILE) and prints the path.

    Each condition is simulated until its attitude responses to the command
    steps settle within 2 % of their final values (a bound from the
    closed-loop modes, plus 10 %; 30 to 600 s), or for --t-end seconds.  The
    conditions are analysed in --jobs processes; the page is the same for
    any number.  The charts draw each curve through a few of its
    points per half pixel; every number comes from the full grids.

    --require FILE judges every loop against a requirements file (TOML, see
    docs/analysis.md): the report marks each failure, stdout gets PASS/FAIL
    per loop and per requirement, and the exit status is 1 if any fails
    (the page is written either way).
    """
    from .analysis.report import ReportOptions, analyze_trajectory, render_report, save_report
    from .analysis.sim import time_grid

    from .transaction import check_folder

    if out is None:
        out = folder / "report.html"
    omega = grid(n_grid, wmin, wmax)
    if out.parent.is_dir():
        check_folder(out.parent, REPORT_HINT)          # say it before the work
    req = None
    if require is not None:
        from .analysis.requirements import load_requirements
        req = load_requirements(require)
    opt = ReportOptions(omega=omega, closure_sign=closure, t_end=t_end, dt=dt, requirements=req,
                        jobs=jobs)
    try:                                        # the options alone decide it
        time_grid(opt.t_end if t_end is not None else opt.t_end_max, dt)
    except FlixpyError as exc:
        raise click.UsageError(f"--t-end with --dt {dt:g}: {exc}") from None
    t0 = time.perf_counter()
    results = analyze_trajectory(folder, opt, log=log, hint=NO_MODELS_HINT)
    page = render_report(folder, results, opt)
    path = save_report(page, out, REPORT_HINT)
    log(f"report: wrote {path} ({len(page) // 1024} kB, {time.perf_counter() - t0:.1f} s)")
    click.echo(str(path))
    if req is not None:
        from .analysis.requirements import checks_text
        loops = [(f"{r.cond.name} {name}", cs) for r in results for name, cs in r.checks]
        click.echo(checks_text(req, loops))
        failed = sum(any(not c.passed for c in cs) for _, cs in loops)
        if failed:
            log(f"report: {failed} of {len(loops)} loops FAIL the requirements of {require}")
            sys.exit(1)
