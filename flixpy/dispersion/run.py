"""A whole dispersion run: every case on the workers, streamed to the results file.

:func:`run` evaluates the nominal case here, then every case on an
executor (:mod:`flixpy.dispersion.executors`), writing each result into its
rows of the results file as it arrives
(:class:`~flixpy.analysis.dispersion_results.ResultsWriter`); nothing else of
a case is kept, so memory does not grow with the number of cases.  The
file is streamed into a temporary file beside its target (named as
:mod:`flixpy.transaction` names its temporary files, so that the leftovers
of a killed run are removed by the next), written again in its canonical
form (:func:`~flixpy.analysis.dispersion_results.write_canonical`) and
renamed over the target at the end.  A run that fails leaves the previous
results as they were.  A run that is interrupted (Ctrl-C, SIGTERM: a
``KeyboardInterrupt``) or loses its workers
(:class:`~flixpy.dispersion.executors.WorkersLost`) after some cases have
finished keeps them: the results file then holds those cases, marked
incomplete, and ``run(..., resume=True)`` runs only the others, giving the
same file, byte for byte, as an uninterrupted run.
"""

from __future__ import annotations

import hashlib
import os
import secrets
import stat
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
from .executors import CaseExecutor, WorkersLost, run_cases

__all__ = ["run", "RunStats", "nominal_result", "check_resumable"]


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
    restarts: int = 0              # new pools, jobs submitted again (this session)
    lost_workers: int = 0          # (this session)
    kept: int = 0                  # cases a resumed run found in the results file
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
                f"results file {self.writing * per:.2f} ms"
                + (f"; {self.kept} cases kept from the interrupted run" if self.kept else "")
                + (f"; {_count(self.lost_workers, 'worker')} lost, "
                   f"{_count(self.restarts, 'restart')}" if self.lost_workers or self.restarts
                   else ""))


def _count(n: int, what: str) -> str:
    return f"{n} {what}" + ("" if n == 1 else "s")


def nominal_result(job: Job) -> tuple[CaseResult, list]:
    """The input file's own values: the nominal case's result and its margins."""
    pin_threads()
    ol = job.rebuilder.nominal.system(job.system)
    ms = case_margins(ol, job.closure, job.omega)
    table = np.array([[np.nan if get(m) is None else float(get(m)) for _, _, get in MARGIN_COLUMNS]
                      for m in ms])
    return CaseResult(-1, np.array([d.nominal for d in job.plan.lines]), table,
                      case_checks(job, ms), "", (0.0, 0.0, 0.0)), ms


def _sha256(path) -> str:
    """The SHA-256 of a regular file's bytes (the input file, parsed already); "" otherwise."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))   # a FIFO: no wait
        with os.fdopen(fd, "rb") as fh:
            if not stat.S_ISREG(os.fstat(fd).st_mode):
                return ""
            digest = hashlib.sha256()
            for block in iter(lambda: fh.read(1 << 20), b""):
                digest.update(block)
            return digest.hexdigest()
    except OSError:
        return ""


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
                flixpy_version=__version__, input_sha256=_sha256(job.input_path))


#: What a resumed run must share with the results file it continues (root attributes),
#: in the order a difference is told, with the words that tell it.
SAME_RUN = (("input_sha256", "the input file's contents"), ("dispersion_text", "the dispersion dataset"),
            ("seed", "the seed"), ("n_cases", "the number of cases"), ("n_draws", "the number of draws"),
            ("n_corners", "the vertex corners"), ("grid", "the frequency grid"),
            ("requirements_text", "the requirements"), ("system", "the system"),
            ("closure", "the loop closure"), ("condition", "the flight condition"),
            ("target_probability", "the target probability"),
            ("target_confidence", "the target confidence"), ("flixpy_version", "the flixpy version"))


def _other_run(attrs, meta: dict) -> str:
    """What differs between the run of ``meta`` and the one a results file holds ("": none)."""
    from ..analysis.dispersion_results import RESULTS_FORMAT

    if attrs.get("format") != RESULTS_FORMAT:
        return "it is not a flixpy dispersion results file"
    for key, words in SAME_RUN:
        old, new = attrs.get(key), meta[key]
        if old is None:
            return f"it does not record {words}"
        old = old.item() if hasattr(old, "item") else old
        if isinstance(old, bytes):
            old = old.decode(errors="replace")
        if old != new:
            if key in ("seed", "n_cases", "n_draws", "n_corners", "grid", "closure",
                       "target_probability", "target_confidence", "flixpy_version"):
                return f"{words} is {old} in the file, {new} now"
            return f"{words} differs"
    return ""


def _parameters(job: Job) -> list[dict]:
    out = []
    for d in job.plan.lines:
        s = d.spec
        out.append(dict(name=d.name, nominal=d.nominal, distribution=s.distribution,
                        relative=s.relative, low=s.low, high=s.high, sigma=s.sigma,
                        truncation=s.truncation, line=s.line))
    return out


def run(job: Job, out_path, executor: CaseExecutor, *, cases=None,
        progress: Callable[[int, int], None] | None = None, resume: bool = False,
        notice: Callable[[str], None] | None = None, hint: str = "") -> RunStats:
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
        ``progress(done, total)`` after every case (``done`` counts the cases
        a resumed run found finished).
    resume : bool
        Keep the finished cases of ``out_path`` (a results file of this same
        run, interrupted) and run only the others; without such a file, run
        every case.
    notice : callable, optional
        ``notice(message)``: a worker lost, a pool restarted, the cases kept
        by an interrupted run.
    hint : str
        Added to the message refusing to resume another run's file (the
        command line names its options).

    Returns
    -------
    RunStats

    Raises
    ------
    KeyboardInterrupt, WorkersLost
        After the finished cases have been kept (see the module docstring).
    FlixpyError
        ``resume`` with a results file of another run (nothing is changed).
    """
    from ..analysis.dispersion_results import ResultsWriter, done_cases
    import h5py

    tell = notice or (lambda message: None)
    out = Path(out_path)
    ks = list(range(job.n_cases)) if cases is None else sorted(set(int(k) for k in cases))
    for k in ks:
        job.plan.split(k)                                   # in range
    check_target(out)
    if not out.parent.is_dir():
        raise FlixpyError(f"{out.parent}: no such folder (for the results file {out.name})")
    meta = _meta(job)
    kept: list[int] = []
    before = dict(restarts=0, lost_workers=0)
    if resume and out.exists():
        kept, before, complete = _resumable(out, meta, ks, hint)
        if complete and len(kept) == len(ks):
            return RunStats(workers=executor.workers, kept=len(kept))    # nothing to run
    finished = set(kept)
    todo = [k for k in ks if k not in finished]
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
    stats = RunStats(workers=executor.workers, grid_check=grid_check, kept=len(kept))

    def failed(k, message):
        nl = len(job.loops)
        return CaseResult(k, job.plan.values(k), np.full((nl, len(MARGIN_COLUMNS)), np.nan),
                          [{} for _ in range(nl)], message)

    stopped: list[BaseException] = []

    def write(tmp):
        with h5py.File(tmp, "w") as f:
            w = ResultsWriter(f, meta, _parameters(job), job.loops,
                              [c[0] for c in MARGIN_COLUMNS], [c[1] for c in MARGIN_COLUMNS],
                              keys, texts, job.n_cases)
            w.write(nominal, -1, -1, nominal=True)
            if kept:
                with h5py.File(out, "r") as old:
                    w.take(old, kept)
            cases_ = run_cases(executor, evaluate, job, todo, failed=failed, notice=tell)
            try:
                for res in cases_:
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
                        progress(len(kept) + stats.cases, len(ks))
            except (KeyboardInterrupt, WorkersLost) as exc:
                stopped.append(exc)
            finally:
                cases_.close()
                stats.wall = time.perf_counter() - t0
                stats.restarts = executor.restarts
                stats.lost_workers = executor.lost_workers
                try:
                    stats.workers = max(stats.workers, executor.capacity())   # a cluster grows
                except Exception:                   # noqa: BLE001 - a closed client: keep the count
                    pass
            if stopped and not stats.cases:
                raise stopped[0]                     # nothing new: the old file stays
            done = done_cases(f)
            failed_ = int(np.count_nonzero(f["cases/failed"][()].reshape(-1, max(1, len(job.loops)))
                                           [done, 0])) if done.size else 0
            w.finish(complete=done.size == job.n_cases, cases_run=int(done.size),
                     cases_failed=failed_, restarts=before["restarts"] + stats.restarts,
                     lost_workers=before["lost_workers"] + stats.lost_workers,
                     grid_check="default grid" if grid_check is None else
                     ("every margin of the nominal case as on the default grid" if not grid_check
                      else "; ".join(grid_check)))

    _streamed(out, write)
    if stopped:
        tell(f"the {len(kept) + stats.cases} finished cases of {len(ks)} are kept in {out} "
             "(marked incomplete)")
        raise stopped[0]
    return stats


def check_resumable(job: Job, out_path, hint: str = "") -> None:
    """Refuse (:class:`FlixpyError`, one line) to resume the results file ``out_path``
    when it is of another run than ``job``'s (nothing when it does not exist)."""
    out = Path(out_path)
    if out.exists():
        _resumable(out, _meta(job), [], hint)


def _resumable(out: Path, meta: dict, ks, hint: str):
    """The cases of ``ks`` that ``out`` holds, its counts of lost workers and restarts, and
    whether it is complete; refused when it is of another run."""
    import h5py

    from ..analysis.dispersion_results import done_cases

    try:
        with h5py.File(out, "r") as f:
            why = _other_run(f.attrs, meta)
            if not why:
                kept = sorted(set(done_cases(f).tolist()) & set(ks))
                before = {k: int(f.attrs.get(k, 0)) for k in ("restarts", "lost_workers")}
                complete = bool(f.attrs.get("complete", False))
    except OSError as exc:
        raise FlixpyError(f"cannot resume: not a readable results file ({exc.strerror or exc})",
                          file=str(out)) from None
    if why:
        raise FlixpyError(f"cannot resume: {why}, so this results file is of another run{hint}",
                          file=str(out))
    return kept, before, complete


def _streamed(out: Path, write) -> None:
    """``write(temporary path)``, then that file written again in canonical form and
    renamed over ``out``."""
    from ..analysis.dispersion_results import write_canonical

    remove_stale_temps(out.parent, [out.name])
    names = [out.with_name(f".{out.name}.flixpy-{os.getpid()}-{secrets.token_hex(4)}.tmp")
             for _ in range(2)]
    stream, final = names
    try:
        write(stream)
        write_canonical(stream, final)
        fd = os.open(final, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(final, out)
    except OSError as e:
        raise os_error(e, out) from None
    finally:
        for tmp in names:
            if tmp.exists():
                tmp.unlink()
