"""Where the cases run: local worker processes or a Dask cluster, one interface.

A :class:`CaseExecutor` runs ``fn(job, k)`` for case numbers ``k`` on
workers that received ``job`` once (:meth:`CaseExecutor.start`).  It is
shaped like :class:`concurrent.futures.Executor`: :meth:`submit` returns a
future with ``result()``; :meth:`wait` returns the futures that are done.
Two implementations:

* :class:`LocalExecutor` -- a :class:`concurrent.futures.ProcessPoolExecutor`
  of ``workers`` processes (``spawn``: the same fresh interpreter on every
  platform), the job installed by the pool's initializer.  A worker that
  dies breaks such a pool wholesale (every pending future raises
  ``BrokenProcessPool``): :meth:`lost` recognizes that, :meth:`restart`
  makes a new pool, and :func:`run_cases` resubmits every case that has no
  result yet -- so only the cases in flight are run again.
* :class:`DaskExecutor` -- a ``dask.distributed.Client`` (a scheduler
  address, or a client made by the caller, e.g. on a ``LocalCluster``); the
  job is scattered to every worker once.  Dask itself reruns the tasks of a
  worker that dies; a task that killed ``distributed.scheduler.allowed-failures``
  workers comes back as ``KilledWorker`` and is recorded as a failed case.

Every worker pins BLAS/LAPACK to one thread (:func:`~flixpy.dispersion.engine.pin_threads`),
and a run with one worker runs in one worker process too, so a case gives
the same bits wherever it runs.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import time
from collections import deque
from typing import Callable, Iterator

from ..errors import FlixpyError

__all__ = ["CaseExecutor", "LocalExecutor", "DaskExecutor", "run_cases", "default_workers",
           "LOST_ATTEMPTS"]

#: A case whose worker was lost this many times is recorded as failed.
LOST_ATTEMPTS = 3


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                       # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class CaseExecutor:
    """The interface (see the module docstring)."""

    workers: int = 1

    def start(self, fn: Callable, job) -> None:
        """Send ``fn`` and ``job`` to the workers, once."""
        raise NotImplementedError

    def submit(self, k: int):
        """Run ``fn(job, k)`` on a worker; a future."""
        raise NotImplementedError

    def wait(self, futures, timeout: float | None = None) -> set:
        """The futures of ``futures`` that are done (at least one, unless the
        timeout passed)."""
        raise NotImplementedError

    def lost(self, exc: BaseException) -> bool:
        """Whether ``exc`` (from ``future.result()``) means the case's worker
        was lost, so that the case has to run again."""
        return False

    def restart(self) -> None:
        """Make :meth:`submit` work again after a lost worker."""

    def worker_pids(self) -> list[int]:
        """Process ids of the local workers (empty for a remote cluster)."""
        return []

    def close(self) -> None:
        """Stop the workers this executor started."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


# ----------------------------------------------------------------------- local
_FN = None
_JOB = None


def _install(fn, job):
    """A local worker's initializer.  Its process is ours: numpy's
    floating-point notes (an overflow in an intermediate product of an extreme
    draw) stay out of the user's terminal, as the CLI keeps them out of its own
    process (``FLIXPY_DEBUG=1`` shows them); what reaches a result is checked
    finite, and a case that cannot be analysed fails with its message."""
    global _FN, _JOB
    import warnings

    from .engine import pin_threads, warm_up

    if not os.environ.get("FLIXPY_DEBUG"):
        warnings.simplefilter("ignore", RuntimeWarning)
    pin_threads()
    warm_up()
    _FN, _JOB = fn, job


def _run_installed(k):
    return _FN(_JOB, k)


class LocalExecutor(CaseExecutor):
    """Worker processes on this machine (``workers``: default all cores)."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers) if workers else default_workers()
        if self.workers < 1:
            raise FlixpyError(f"the number of workers must be 1 or more, got {self.workers}")
        self._pool = None
        self._init = None
        self.restarts = 0

    def start(self, fn, job):
        self._init = (fn, job)
        self._pool = self._new_pool()

    def _new_pool(self):
        return cf.ProcessPoolExecutor(max_workers=self.workers,
                                      mp_context=multiprocessing.get_context("spawn"),
                                      initializer=_install, initargs=self._init)

    def submit(self, k):
        return self._pool.submit(_run_installed, k)

    def wait(self, futures, timeout=None):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

    def lost(self, exc):
        return isinstance(exc, cf.process.BrokenProcessPool)

    def restart(self):
        old, self._pool = self._pool, self._new_pool()
        self.restarts += 1
        old.shutdown(wait=False, cancel_futures=True)

    def worker_pids(self):
        procs = getattr(self._pool, "_processes", None) or {}
        return [p.pid for p in procs.values() if p.is_alive()]

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


# ------------------------------------------------------------------------ dask
def _dask():
    try:
        import distributed
    except ImportError:
        raise FlixpyError("a Dask cluster needs dask.distributed: pip install 'flixpy[dask]'") from None
    return distributed


def _run_on_dask(fn, job, k):
    """A case on a Dask worker: the worker's process is not ours, so the
    floating-point notes are silenced for this case only (``np.errstate`` is
    per thread)."""
    import numpy as np

    from .engine import pin_threads, warm_up

    pin_threads()
    warm_up()
    if os.environ.get("FLIXPY_DEBUG"):
        return fn(job, k)
    with np.errstate(all="ignore"):
        return fn(job, k)


class DaskExecutor(CaseExecutor):
    """The workers of a Dask distributed cluster.

    Parameters
    ----------
    address : str, optional
        A scheduler address (``tcp://host:8786``); the client is made and
        closed here.
    client : distributed.Client, optional
        A client made by the caller (left open by :meth:`close`).
    """

    def __init__(self, address: str | None = None, client=None):
        distributed = _dask()
        self._own = client is None
        if client is None:
            try:
                client = distributed.Client(address, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise FlixpyError(f"{address}: cannot connect to the Dask scheduler ({exc})") from None
        self.client = client
        self._distributed = distributed
        self._job = None
        self._fn = None
        self._run = 0

    @property
    def workers(self) -> int:
        return max(1, sum(w.get("nthreads", 1)
                          for w in self.client.scheduler_info()["workers"].values()))

    def start(self, fn, job):
        self._fn = fn
        self._job = self.client.scatter(job, broadcast=True, hash=False)
        self._run += 1

    def submit(self, k):
        return self.client.submit(_run_on_dask, self._fn, self._job, k, pure=False,
                                  key=f"flixpy-case-{k}-{id(self)}-{self._run}-{time.monotonic_ns()}")

    def wait(self, futures, timeout=None):
        try:
            res = self._distributed.wait(list(futures), timeout=timeout, return_when="FIRST_COMPLETED")
        except self._distributed.TimeoutError:
            return set()
        except TimeoutError:
            return set()
        return set(res.done)

    def close(self):
        if self._own:
            self.client.close()


# ------------------------------------------------------------------ the loop
def run_cases(executor: CaseExecutor, fn: Callable, job, cases, *, window: int | None = None,
              failed: Callable[[int, str], object]) -> Iterator:
    """Run ``fn(job, k)`` for every case ``k`` of ``cases`` and yield the results
    as they come (in completion order).

    At most ``window`` cases are submitted at a time (default four per
    worker).  A case whose worker is lost is submitted again (after
    :meth:`CaseExecutor.restart`); a case lost :data:`LOST_ATTEMPTS` times,
    or failing in a way that is not its own result, gives ``failed(k,
    message)`` instead.
    """
    executor.start(fn, job)
    todo = deque(cases)
    window = window or 4 * max(1, executor.workers)
    pending: dict = {}
    attempts: dict[int, int] = {}
    while todo or pending:
        broken = False
        while todo and len(pending) < window:
            try:
                fut = executor.submit(todo[0])
            except BaseException as exc:              # noqa: BLE001 - sorted out below
                if isinstance(exc, (KeyboardInterrupt, SystemExit)) or not executor.lost(exc):
                    raise
                # a worker died since the last results: the pool refuses new cases;
                # its pending futures fail too and are taken back below
                broken = True
                break
            pending[fut] = todo.popleft()
        done = executor.wait(set(pending), timeout=5.0) if pending else set()
        for fut in done:
            k = pending.pop(fut)
            try:
                res = fut.result()
            except BaseException as exc:              # noqa: BLE001 - sorted out below
                if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                    raise
                if executor.lost(exc):
                    broken = True
                    attempts[k] = attempts.get(k, 0) + 1
                    if attempts[k] >= LOST_ATTEMPTS:
                        yield failed(k, f"its worker was lost {attempts[k]} times running it")
                    else:
                        todo.appendleft(k)
                    continue
                yield failed(k, f"{type(exc).__name__}: {exc}")
                continue
            yield res
        if broken:
            # every other future of the broken pool fails too: take them back
            for fut, k in list(pending.items()):
                if fut.done() and not fut.cancelled() and fut.exception() is None:
                    continue                       # finished before the break: keep it
                pending.pop(fut)
                todo.appendleft(k)
            executor.restart()
