"""``flixpy dispersions``: Monte Carlo and vertex cases of a DISPERSION ANALYSIS file.

The command of :mod:`flixpy.dispersion` (``docs/dispersions.md``): the run on
local worker processes or a Dask cluster, the results file, the statistics
on stdout, the plots; progress on stderr.
"""

from __future__ import annotations

import math
import sys
import time
from collections import deque
from pathlib import Path

import click

from .cli_common import OutputFile, check_output, log, require_option
from .errors import FlixpyError
from .limits import MAX_CASES, MAX_FREQUENCIES

__all__ = ["dispersions", "Progress", "RecentRate"]


class RecentRate:
    """The rate of the last cases, for the time left: the cases finished over the time
    between the oldest and the newest of the last ``window`` results.

    The time before the first result (the workers starting, a slow first case) and the
    rate of long ago (a machine that was busier, a cluster that has grown) do not count:
    an average since the start said "ETA 835m30s" after the first case.

    Parameters
    ----------
    window : int
        How many of the last results are kept.
    """

    def __init__(self, window: int = 50):
        self.samples: deque = deque(maxlen=max(2, int(window)))

    def add(self, done: int, t: float) -> None:
        """``done`` cases finished at time ``t`` (seconds, any origin)."""
        self.samples.append((done, t))

    @property
    def rate(self) -> float:
        """Cases per second (0: not known yet)."""
        if len(self.samples) < 2:
            return 0.0
        (d0, t0), (d1, t1) = self.samples[0], self.samples[-1]
        return (d1 - d0) / (t1 - t0) if t1 > t0 and d1 > d0 else 0.0

    def left(self, done: int, total: int) -> float:
        """Seconds until ``total`` (inf: not known yet)."""
        r = self.rate
        return max(total - done, 0) / r if r > 0 else math.inf


class Progress:
    """Cases done, rate and time left (:class:`RecentRate`), on stderr: one line
    redrawn on a terminal, a line every tenth of the run (or 30 s) otherwise.

    Parameters
    ----------
    total : int
    stream : file, optional
        Default stderr.
    quiet : bool
        Count, show nothing.
    clock : callable, optional
        Seconds now (default ``time.perf_counter``).
    """

    def __init__(self, total: int, stream=None, quiet: bool = False, clock=None):
        self.total, self.quiet = total, quiet
        self.clock = clock or (lambda: time.perf_counter())
        self.stream = stream or sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.recent = RecentRate()
        self.last_shown, self.last_step = 0.0, -1

    def line(self, done: int) -> str:
        rate = self.recent.rate
        left = self.recent.left(done, self.total)
        eta = "-" if not math.isfinite(left) else f"{int(left // 60)}m{int(left % 60):02d}s"
        return (f"dispersions: {done}/{self.total} cases ({100.0 * done / max(self.total, 1):.0f} %), "
                f"{rate:.2f} cases/s, ETA {eta}")

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        self.recent.add(done, now)
        if self.quiet:
            return
        if self.tty:
            if now - self.last_shown >= 0.25 or done == total:
                self.stream.write("\r" + self.line(done) + ("\n" if done == total else ""))
                self.stream.flush()
                self.last_shown = now
            return
        step = (10 * done) // max(total, 1)
        if step != self.last_step or now - self.last_shown >= 30 or done == total:
            print(self.line(done), file=self.stream, flush=True)
            self.last_step, self.last_shown = step, now


def _default(path: Path, suffix: str) -> Path:
    return path.with_name(path.stem + suffix)


def _interrupted(out: Path):
    """(cases done, cases) of an interrupted run's results file at ``out``; None otherwise."""
    from .analysis.dispersion_results import is_results_file

    if not out.is_file() or not is_results_file(out):
        return None
    import h5py

    try:
        with h5py.File(out, "r") as f:
            if bool(f.attrs.get("complete", True)):
                return None
            return int(f.attrs.get("cases_run", 0)), int(f.attrs.get("n_cases", 0))
    except OSError:
        return None


def _executor(workers, scheduler):
    from .dispersion.executors import DaskExecutor, LocalExecutor

    if scheduler:
        return DaskExecutor(scheduler)
    return LocalExecutor(workers)


def _one_case(job, k, systems, quiet):
    from .dispersion.engine import case_margins, case_systems, evaluate, pin_threads
    from .systems_file import save

    pin_threads()
    res = evaluate(job, k)
    j, c = job.plan.split(k)
    click.echo(f"Case {k} of '{job.title}' (draw {j}, corner {c}), {job.system}:")
    for d, v in zip(job.plan.lines, res.values):
        click.echo(f"  {d.name} = {v:.8g} (nominal {d.nominal:.8g})")
    if res.error:
        raise FlixpyError(f"case {k} failed: {res.error}", file=job.source)
    sf = case_systems(job, k)
    ms = case_margins(sf.system(job.system), job.closure, job.omega)
    for m in ms:
        click.echo("")
        click.echo(m.table())
    if job.requirements is not None:
        click.echo("")
        for m in ms:
            for ch in job.requirements.check(m, job.condition):
                click.echo(f"  {ch.status}  loop {m.loop} {ch.requirement}: {ch.detail}")
    save(sf, systems)
    click.echo(f"{systems}: the systems of case {k}")
    if not quiet:
        log(f"dispersions: case {k} rebuilt and analysed ({res.seconds[0] + res.seconds[1]:.2f} s)")


@click.command(name="dispersions")
@click.argument("file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--dataset", "-d", metavar="TITLE", help="The dispersion dataset (when the file has several).")
@click.option("--cases", "n_cases", type=click.IntRange(min=1, max=MAX_CASES), metavar="N",
              help="Number of Monte Carlo draws, in place of the file's 'Number of Cases'.")
@click.option("--seed", type=click.IntRange(min=0), metavar="S", help="Base seed, in place of the file's.")
@click.option("--workers", "-w", type=click.IntRange(min=1), metavar="N",
              help="Local worker processes (default: all cores).")
@click.option("--scheduler", metavar="ADDRESS",
              help="Run on a Dask distributed cluster (e.g. tcp://host:8786) instead of local workers.")
@require_option("Requirements file (TOML), in place of the file's 'Requirements File'.")
@click.option("--grid", "n_grid", type=click.IntRange(min=100, max=MAX_FREQUENCIES), metavar="N",
              help="Frequency points of the margins' grid (log-spaced 1e-3..1e3 rad/s), in place "
                   "of the file's 'Frequency Points' (default: the margins' default grid).")
@click.option("--out", "-o", type=OutputFile((".h5", ".hdf5"), "results file"), metavar="FILE",
              help="Results file (HDF5, .h5); default FILE_results.h5 beside FILE.")
@click.option("--plots", type=click.Path(file_okay=False, path_type=Path), metavar="FOLDER",
              help="Folder for the PNG charts; default beside FILE.")
@click.option("--no-plots", is_flag=True, help="No charts.")
@click.option("--case", "case", type=click.IntRange(min=0), metavar="K",
              help="Rebuild and analyse case K only, and write its systems file.")
@click.option("--systems", "-s", type=OutputFile((".h5", ".qdr"), "systems file"), metavar="FILE",
              help="With --case: the systems file to write (.h5 or .Qdr); default FILE_caseK.h5.")
@click.option("--resume", is_flag=True,
              help="Keep the finished cases of the results file (an interrupted run of the same "
                   "file, cases and seed) and run only the others.")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
def dispersions(file, dataset, n_cases, seed, workers, scheduler, require, n_grid, out, plots,
                no_plots, case, systems, resume, quiet):
    """Monte Carlo and vertex cases of a DISPERSION ANALYSIS dataset.

    Rebuilds the system the dataset names for every case with the dispersed
    values (in memory, through the datasets), computes every loop's margins,
    checks the requirements, and writes one results file (HDF5: one row per
    case and loop) and the charts of the margins.  Prints, per loop and
    requirement, the pass fraction and the order-statistics statement it
    supports, the worst cases and the parameter that drives each margin most (its
    Spearman rho and p-value; named only when significant over the parameters).  A
    parameter line that changes nothing in the analysed system is refused.
    Case k draws from its own random stream, so the results do not depend on
    the workers.  Ctrl-C keeps the finished cases in the results file (exit
    status 130); --resume runs the others.  Exit status 1 when some case
    fails a requirement.  See docs/dispersions.md.
    """
    from .analysis.dispersion_results import read_results
    from .analysis.dispersion_stats import summarize, summary_text
    from .dispersion.engine import load_job
    from .dispersion.executors import WorkersLost
    from .dispersion.run import check_resumable, run

    if systems is not None and case is None:
        raise click.UsageError("--systems needs --case")
    if resume and case is not None:
        raise click.UsageError("--resume and --case exclude each other (--case writes no results file)")
    if workers and scheduler:
        raise click.UsageError("--workers and --scheduler exclude each other (the cluster has its "
                               "own workers)")
    job = load_job(file, title=dataset, requirements=require, n_cases=n_cases, seed=seed,
                   n_frequencies=n_grid, hint=" with --dataset")
    if case is not None:
        target = systems or _default(file, f"_case{case}.h5")
        check_output(target, "")
        _one_case(job, case, target, quiet)
        return
    out = out or _default(file, "_results.h5")
    check_output(out, " (give --out a path in a writable folder)")
    if plots is not None and not no_plots and not plots.is_dir() and not plots.parent.is_dir():
        raise FlixpyError(f"--plots {plots}: cannot create this folder: {plots.parent} "
                          "does not exist")
    hint = (" (give the same file, --cases, --seed, --grid and --require, or run without "
            "--resume to start again)")
    if resume:
        check_resumable(job, out, hint)
    before = _interrupted(out)
    if before and not resume:
        log(f"dispersions: {out} holds an interrupted run ({before[0]} of {before[1]} cases); "
            "running every case again (--resume runs only the missing ones)")
    executor = _executor(workers, scheduler)
    if not quiet:
        log(f"dispersions: {job.n_cases} cases of {job.system} ({len(job.plan.lines)} parameters, "
            f"{len(job.loops)} loops) on " + (f"the Dask cluster at {scheduler} ({executor.capacity()} "
                                               "worker threads now; more as they join)"
                                               if scheduler else f"{executor.workers} local workers"))
    try:
        stats = run(job, out, executor, progress=Progress(job.n_cases, quiet=quiet),
                    resume=resume, notice=lambda message: log(f"dispersions: {message}"),
                    hint=hint)
    except (KeyboardInterrupt, WorkersLost):
        if _interrupted(out):
            log(f"dispersions: 'flixpy dispersions {file} --resume' with the same options runs "
                "the other cases")
        raise
    finally:
        executor.close()
    if stats.kept and not stats.cases and not quiet:
        log(f"dispersions: {out} already holds every case; nothing to run")
    if stats.grid_check:
        log(f"dispersions: warning: on the {len(job.omega)}-point grid the nominal case's margins "
            "differ from the default grid's: " + "; ".join(stats.grid_check) + " (use a finer --grid)")
    res = read_results(out)
    loop_stats = summarize(res)
    click.echo(summary_text(res, loop_stats))
    click.echo("")
    click.echo("Every case's values and margins are in the results file; --case K rebuilds case K."
               + ("" if res.check_keys else " No requirements were checked: give a file with --require."))
    click.echo(f"{out}: {res.n_cases} cases x {len(res.loops)} loops")
    if not no_plots:
        from .analysis.dispersion_plots import write_plots

        if plots is not None and not plots.is_dir():
            plots.mkdir()                 # named on the command line

        for p in write_plots(res, plots or file.parent, prefix=file.stem):
            click.echo(str(p))
    if not quiet and stats.cases:
        log("dispersions: " + stats.text())
    if any(r.failures for ls in loop_stats for r in ls.requirements):
        sys.exit(1)
