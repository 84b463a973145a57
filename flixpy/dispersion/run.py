"""A whole dispersion run: every case on the workers, streamed to the results file.

:func:`run` evaluates the nominal case here, then every case on an
executor (:mod:`flixpy.dispersion.executors`), writing each result into its
rows of the results file as it arrives
(:class:`~flixpy.analysis.dispersion_results.ResultsWriter`); nothing else of
a case is kept, so memory does not grow with the number of cases.  The
file is written as a temporary file beside its target (named as
:mod:`flixpy.transaction` names its temporary files, so that the leftovers
of a killed run are removed by the next) and renamed over it at the end: a
run that fails or is interrupted leaves the previous results as they were.
"""

from __future__ import annotations

import os
import secrets
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from .. import __version__
from ..errors import FlixpyError
from ..transaction import check_target, os_error, remove_stale_temps
from .engine import (MARGIN_COLUMNS, CaseResult, Job, case_checks, case_margins, evaluate,
                     grid_differences, pin_threads)
from .executors import CaseExecutor, run_cases

__all__ = ["run", "RunStats", "nominal_result"]


@dataclass
class RunStats:
    """How the run went: counts and where the time went (seconds)."""

    cases: int = 0
    failed: int = 0
    wall: float = 0.0
    rebuild: float = 0.0           # summed over the cases, in the workers
    margins: float = 0.0
    checks: float = 0.0
    writing: float = 0.0           # here: the results file
    workers: int = 1
    restarts: int = 0
    failures: dict = field(default_factory=dict)   # message -> count
    grid_check: list | None = None    # a coarse grid's differences at the nominal case

    @property
    def rate(self) -> float:
        return self.cases / self.wall if self.wall > 0 else 0.0

    def text(self) -> str:
        busy = self.rebuild + self.margins + self.checks
        per = 1000.0 / max(self.cases, 1)
        return (f"{self.cases} cases in {self.wall:.1f} s on {self.workers} workers "
                f"({self.rate:.2f} cases/s); per case: rebuild {self.rebuild * per:.1f} ms, "
                f"margins {self.margins * per:.1f} ms, requirements {self.checks * per:.2f} ms "
                f"(in the workers, {busy / max(self.wall * self.workers, 1e-9):.0%} busy), "
                f"results file {self.writing * per:.2f} ms")


def nominal_result(job: Job) -> tuple[CaseResult, list]:
    """The input file's own values: the nominal case's result and its margins."""
    pin_threads()
    ol = job.rebuilder.nominal.system(job.system)
    ms = case_margins(ol, job.closure, job.omega)
    table = np.array([[np.nan if get(m) is None else float(get(m)) for _, _, get in MARGIN_COLUMNS]
                      for m in ms])
    return CaseResult(-1, np.array([d.nominal for d in job.plan.lines]), table,
                      case_checks(job, ms), "", (0.0, 0.0, 0.0)), ms


def _meta(job: Job) -> dict:
    req_text = ""
    if job.requirements_path:
        from ..tomlfile import read_toml_text

        try:          # read as when it was loaded: a regular file, bounded in size
            req_text = read_toml_text(job.requirements_path, "requirements file")
        except FlixpyError:
            req_text = ""
    return dict(source=job.source, title=job.title, input=job.input_path, system=job.system,
                closure=job.closure, condition=job.condition, seed=job.plan.seed,
                n_draws=job.plan.n_draws, n_corners=job.plan.corners, n_cases=job.n_cases,
                target_probability=job.target[0], target_confidence=job.target[1],
                requirements=job.requirements_path or "", requirements_text=req_text,
                dispersion_text=job.text,
                grid="default" if job.omega is None else str(len(job.omega)),
                flixpy_version=__version__)


def _parameters(job: Job) -> list[dict]:
    out = []
    for d in job.plan.lines:
        s = d.spec
        out.append(dict(name=d.name, nominal=d.nominal, distribution=s.distribution,
                        relative=s.relative, low=s.low, high=s.high, sigma=s.sigma,
                        truncation=s.truncation, line=s.line))
    return out


def run(job: Job, out_path, executor: CaseExecutor, *, cases=None,
        progress: Callable[[int, int], None] | None = None) -> RunStats:
    """Run the cases of ``job`` (default all) and write the results file.

    Parameters
    ----------
    job : Job
    out_path : path-like
        The results file (HDF5, :mod:`flixpy.analysis.dispersion_results`).
    executor : CaseExecutor
        Where the cases run; closed by the caller.
    cases : iterable of int, optional
        A subset of the case numbers (the others stay not done).
    progress : callable, optional
        ``progress(done, total)`` after every case.

    Returns
    -------
    RunStats
    """
    from ..analysis.dispersion_results import ResultsWriter
    import h5py

    ks = list(range(job.n_cases)) if cases is None else sorted(set(int(k) for k in cases))
    for k in ks:
        job.plan.split(k)                                   # in range
    t0 = time.perf_counter()
    nominal, nominal_margins = nominal_result(job)
    grid_check = None
    if job.omega is not None:
        ol = job.rebuilder.nominal.system(job.system)
        grid_check = grid_differences(case_margins(ol, job.closure, None), nominal_margins)
    keys: list[str] = []
    for checks in nominal.checks:
        keys += [k for k in checks if k not in keys]
    texts = [[""] * len(keys) for _ in job.loops]
    if job.requirements is not None:
        for i, m in enumerate(nominal_margins):
            for c in job.requirements.check(m, job.condition):
                texts[i][keys.index(c.key)] = c.requirement
    stats = RunStats(workers=executor.workers, grid_check=grid_check)

    def failed(k, message):
        nl = len(job.loops)
        return CaseResult(k, job.plan.values(k), np.full((nl, len(MARGIN_COLUMNS)), np.nan),
                          [{} for _ in range(nl)], message)

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            w = ResultsWriter(f, _meta(job), _parameters(job), job.loops,
                              [c[0] for c in MARGIN_COLUMNS], [c[1] for c in MARGIN_COLUMNS],
                              keys, texts, job.n_cases)
            w.write(nominal, -1, -1, nominal=True)
            for res in run_cases(executor, evaluate, job, ks, failed=failed):
                t = time.perf_counter()
                w.write(res, *job.plan.split(res.case))
                stats.writing += time.perf_counter() - t
                stats.cases += 1
                stats.rebuild += res.seconds[0]
                stats.margins += res.seconds[1]
                stats.checks += res.seconds[2]
                if res.error:
                    stats.failed += 1
                    stats.failures[res.error] = stats.failures.get(res.error, 0) + 1
                if progress is not None:
                    progress(stats.cases, len(ks))
            stats.wall = time.perf_counter() - t0
            stats.restarts = getattr(executor, "restarts", 0)
            w.finish(wall_seconds=stats.wall, workers=stats.workers, cases_run=stats.cases,
                     cases_failed=stats.failed,
                     grid_check="default grid" if grid_check is None else
                     ("every margin of the nominal case as on the default grid" if not grid_check
                      else "; ".join(grid_check)))

    _streamed(Path(out_path), write)
    return stats


def _streamed(out: Path, write) -> None:
    """``write(temporary path)``, then the temporary file renamed over ``out``."""
    check_target(out)
    if not out.parent.is_dir():
        raise FlixpyError(f"{out.parent}: no such folder (for the results file {out.name})")
    remove_stale_temps(out.parent, [out.name])
    tmp = out.with_name(f".{out.name}.flixpy-{os.getpid()}-{secrets.token_hex(4)}.tmp")
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, out)
    except OSError as e:
        raise os_error(e, out) from None
    finally:
        if tmp.exists():
            tmp.unlink()
