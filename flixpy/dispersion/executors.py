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
  job is one task of the graph (computed on a worker, kept there, fetched by
  the workers that need it, recomputed if the workers holding it are lost), so
  a run can start on a cluster with no workers yet (an adaptive cluster grows
  when it sees the queued cases).  Dask itself reruns the tasks of a worker
  that dies; a task that killed ``distributed.scheduler.allowed-failures``
  workers comes back as ``KilledWorker`` and is recorded as a failed case.  A
  lost connection to the scheduler cancels every future: the job and the cases
  without a result are submitted again (:data:`LOST_ATTEMPTS` times in a row
  at most, then :class:`WorkersLost`).

:func:`run_cases` keeps :data:`PER_WORKER` cases per worker thread in flight,
counting the workers again as the results come back (a cluster's workers join
and leave), and at least :attr:`CaseExecutor.min_in_flight`.  What it lost and
restarted is counted on the executor (``lost_workers``, ``restarts``) and told
to ``notice`` as it happens.

Every worker pins BLAS/LAPACK to one thread (:func:`~flixpy.dispersion.engine.pin_threads`),
and a run with one worker runs in one worker process too, so a case gives
the same bits wherever it runs.
"""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import os
import signal
import time
from collections import deque
from typing import Callable, Iterator

from ..errors import FlixpyError

__all__ = ["CaseExecutor", "LocalExecutor", "DaskExecutor", "run_cases", "default_workers",
           "LOST_ATTEMPTS", "PER_WORKER", "WorkersLost"]

#: A case whose worker was lost this many times is recorded as failed; a connection to
#: the workers lost this many times in a row (no result in between) ends the run.
LOST_ATTEMPTS = 3

#: Cases in flight per worker thread (queued on the worker or the scheduler, or running).
PER_WORKER = 4


class WorkersLost(FlixpyError):
    """The workers cannot be reached any more (the connection to the cluster is
    lost, or the worker processes cannot be started): the run cannot go on,
    but nothing is wrong with its files."""


def default_workers() -> int:
    """All the cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:                       # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


class CaseExecutor:
    """The interface (see the module docstring)."""

    workers: int = 1
    #: The fewest cases kept in flight, however few workers there are.
    min_in_flight: int = PER_WORKER
    #: Worker processes lost (each break of a local pool counts one; a Dask worker that
    #: left the cluster without being retired counts one) and restarts (a new local pool,
    #: the job submitted again after a lost connection).
    lost_workers: int = 0
    restarts: int = 0
    #: Where what was lost is told (set by :func:`run_cases`).
    notice: Callable[[str], None] = staticmethod(lambda message: None)

    def capacity(self) -> int:
        """Worker threads now (0: none yet); :func:`run_cases` asks after every result."""
        return self.workers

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

    def lost(self, exc: BaseException) -> str:
        """Whether ``exc`` (from ``future.result()``, ``submit`` or ``start``)
        means that the case's worker was lost (``"worker"``: the case runs
        again, at most :data:`LOST_ATTEMPTS` times) or the connection to every
        worker (``"connection"``: every case without a result runs again);
        ``""``: neither."""
        return ""

    def cancel(self, futures) -> None:
        """Give up ``futures`` (the run ends before their results)."""
        for fut in futures:
            fut.cancel()

    def restart(self) -> None:
        """Make :meth:`submit` work again after a lost worker."""

    def reconnect(self) -> None:
        """Wait until the workers can be reached again after a lost connection (or
        raise :class:`WorkersLost`)."""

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
    # Ctrl-C reaches the whole process group: the run (in the parent) stops and keeps what
    # has finished; a worker lets its case end rather than print a traceback
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    pin_threads()
    warm_up()
    _FN, _JOB = fn, job


def _run_installed(k):
    return _FN(_JOB, k)


class _QuietStart(multiprocessing.context.SpawnProcess):
    """A spawned worker started with SIGINT blocked (the signal mask survives ``exec``):
    Ctrl-C reaches the whole process group, and a worker still importing flixpy, before
    :func:`_install` ignores SIGINT, died with a KeyboardInterrupt traceback.  A SIGINT
    that reaches the parent meanwhile waits until the worker has started."""

    def start(self):
        block = getattr(signal, "pthread_sigmask", None)
        old = block(signal.SIG_BLOCK, {signal.SIGINT}) if block else None
        try:
            super().start()
        finally:
            if block:
                block(signal.SIG_SETMASK, old)


class _QuietSpawn(multiprocessing.context.SpawnContext):
    Process = _QuietStart


class LocalExecutor(CaseExecutor):
    """Worker processes on this machine (``workers``: default all cores)."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers) if workers else default_workers()
        if self.workers < 1:
            raise FlixpyError(f"the number of workers must be 1 or more, got {self.workers}")
        self._pool = None
        self._init = None
        self.restarts = 0
        self.lost_workers = 0

    def start(self, fn, job):
        self._init = (fn, job)
        self._pool = self._new_pool()

    def _new_pool(self):
        return cf.ProcessPoolExecutor(max_workers=self.workers,
                                      mp_context=_QuietSpawn(),
                                      initializer=_install, initargs=self._init)

    def submit(self, k):
        return self._pool.submit(_run_installed, k)

    def wait(self, futures, timeout=None):
        done, _ = cf.wait(futures, timeout=timeout, return_when=cf.FIRST_COMPLETED)
        return done

    def lost(self, exc):
        return "worker" if isinstance(exc, cf.process.BrokenProcessPool) else ""

    def restart(self):
        old, self._pool = self._pool, self._new_pool()
        self.restarts += 1
        self.lost_workers += 1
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


def _job_of(job):
    """The job as a task's result: kept on the worker that computed it."""
    return job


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

    #: An empty cluster (an adaptive one before it grows) still sees this many cases: an
    #: adaptive cluster sizes itself on the work queued on its scheduler.
    min_in_flight = 16
    #: How often the workers are counted (seconds).
    POLL = 0.5

    def __init__(self, address: str | None = None, client=None):
        distributed = _dask()
        self._own = client is None
        if client is None:
            try:
                client = distributed.Client(address, timeout="20s")
            except (OSError, TimeoutError) as exc:
                raise FlixpyError(f"{address}: cannot connect to the Dask scheduler ({exc})") from None
        self.client = client
        self.address = address or getattr(getattr(client, "scheduler", None), "address", "") or ""
        self._distributed = distributed
        self._job = None                          # the job's future
        self._fn = self._job_value = None
        self._run = 0
        self.restarts = 0
        self.lost_workers = 0
        self._seen: dict[str, int] = {}          # worker address -> threads, since start
        self._counted = 0.0
        self._threads = 0

    @property
    def workers(self) -> int:
        """Worker threads of the cluster now (at least 1: what a message shows)."""
        return max(1, self._count(force=True))

    def _count(self, force: bool = False) -> int:
        now = time.monotonic()
        if not force and now - self._counted < self.POLL:
            return self._threads
        try:
            threads = dict(self.client.nthreads())
        except Exception as exc:                   # noqa: BLE001 - a lost connection, told below
            if self.lost(exc):
                return self._threads
            raise
        self._counted = now
        if self._job is not None:
            gone = [a for a in self._seen if a not in threads]
            for a in gone:
                del self._seen[a]
                if self._retired(a):
                    continue
                self.lost_workers += 1
                self.notice(f"the Dask worker {a} was lost; the scheduler runs its cases "
                            "on the other workers")
            self._seen.update(threads)
        self._threads = sum(threads.values())
        return self._threads

    def _retired(self, address: str) -> bool:
        """Whether the scheduler removed ``address`` on purpose (an adaptive cluster
        scaling down, a retirement): its last remove-worker event says so."""
        try:
            events = self.client.get_events(address)
        except Exception:                          # noqa: BLE001 - unknown: counted as lost
            return False
        for _, msg in reversed(list(events or ())):
            if isinstance(msg, dict) and msg.get("action") == "remove-worker":
                return bool(msg.get("expected"))
        return False

    def capacity(self):
        return self._count()

    def start(self, fn, job):
        self._fn, self._job_value = fn, job
        self._run += 1
        self._job = self.client.submit(_job_of, job, pure=False,
                                       key=f"flixpy-job-{id(self)}-{self._run}-{time.monotonic_ns()}")
        self._seen = dict(self.client.nthreads())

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
        except cf.CancelledError:
            # a lost connection to the scheduler cancels every future, and wait raises
            # FuturesCancelledError: hand them back, their result() says the connection
            # was lost (run_cases reconnects or ends with WorkersLost)
            return {f for f in futures if f.done() or f.cancelled()}
        return set(res.done)

    def lost(self, exc):
        from distributed.comm.core import CommClosedError

        if isinstance(exc, (CommClosedError, cf.CancelledError)):
            return "connection"      # the futures are cancelled when the connection is lost
        if isinstance(exc, OSError):          # a closed stream, a timeout of the scheduler
            return "connection"
        return ""

    def reconnect(self):
        """Wait until the client is connected again (it reconnects by itself)."""
        deadline = time.monotonic() + 60.0
        while getattr(self.client, "status", "running") != "running":
            if self.client.status in ("closed", "closing") or time.monotonic() > deadline:
                raise WorkersLost(f"lost the connection to the Dask scheduler {self.address} "
                                  f"(client {self.client.status})")
            time.sleep(0.5)

    def restart(self):
        """Submit the job again once the client is connected again."""
        self.reconnect()
        self.restarts += 1
        self.start(self._fn, self._job_value)

    def cancel(self, futures):
        futures = [f for f in futures if not f.done()]
        if futures:
            try:
                self.client.cancel(futures)
            except Exception:                      # noqa: BLE001 - the run is ending anyway
                pass

    def close(self):
        if self._own:
            self.client.close()


# ------------------------------------------------------------------ the loop
def run_cases(executor: CaseExecutor, fn: Callable, job, cases, *, window: int | None = None,
              failed: Callable[[int, str], object],
              notice: Callable[[str], None] | None = None) -> Iterator:
    """Run ``fn(job, k)`` for every case ``k`` of ``cases`` and yield the results
    as they come (in completion order).

    ``window`` cases at most are in flight (default: :data:`PER_WORKER` per
    worker thread the executor has now, counted again after every result, and at
    least its ``min_in_flight``).  A case whose worker is lost is submitted
    again (after :meth:`CaseExecutor.restart`); a case lost :data:`LOST_ATTEMPTS`
    times, or failing in a way that is not its own result, gives ``failed(k,
    message)`` instead.  A connection to the workers lost :data:`LOST_ATTEMPTS`
    times in a row raises :class:`WorkersLost`, as does an OS error of the
    executor (the workers cannot be started or reached).  What was lost is told
    to ``notice(message)``.  Closing the generator (or an exception, Ctrl-C)
    cancels the cases in flight.
    """
    if notice is not None:
        executor.notice = notice
    tell = executor.notice
    todo = deque(cases)
    pending: dict = {}
    attempts: dict[int, int] = {}
    in_a_row = 0                      # connections lost with no result in between

    def lost_connection(exc):
        nonlocal in_a_row
        in_a_row += 1
        if in_a_row >= LOST_ATTEMPTS:
            raise WorkersLost(f"lost the connection to the workers {in_a_row} times in a row "
                              f"({_what(exc)})") from None
        tell(f"the connection to the workers was lost ({_what(exc)}); the job and the "
             f"{len(pending) + len(todo)} cases without a result are submitted again")

    def starting():
        first = True
        while True:
            try:
                if not first:
                    executor.reconnect()
                    executor.restarts += 1
                executor.start(fn, job)
                return
            except BaseException as exc:          # noqa: BLE001 - sorted out here
                if isinstance(exc, (KeyboardInterrupt, SystemExit, FlixpyError)):
                    raise
                if not executor.lost(exc):
                    if isinstance(exc, OSError):
                        raise WorkersLost(f"cannot start the workers: {_what(exc)}") from None
                    raise
                lost_connection(exc)
                first = False
                time.sleep(0.5)

    try:
        starting()
        while todo or pending:
            broken = ""
            limit = window or max(executor.min_in_flight, PER_WORKER * executor.capacity())
            while todo and len(pending) < limit:
                try:
                    fut = executor.submit(todo[0])
                except BaseException as exc:          # noqa: BLE001 - sorted out below
                    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                        raise
                    broken = executor.lost(exc)
                    if not broken:
                        if isinstance(exc, OSError):
                            raise WorkersLost(f"the workers: {_what(exc)}") from None
                        raise
                    # a worker died since the last results: the pool refuses new cases;
                    # its pending futures fail too and are taken back below
                    if broken == "connection":
                        lost_connection(exc)
                    break
                pending[fut] = todo.popleft()
            try:
                done = executor.wait(set(pending), timeout=5.0) if pending else set()
            except OSError as exc:
                if not executor.lost(exc):
                    raise WorkersLost(f"the workers: {_what(exc)}") from None
                lost_connection(exc)
                broken, done = "connection", set()
            for fut in done:
                k = pending.pop(fut)
                try:
                    res = fut.result()
                except BaseException as exc:          # noqa: BLE001 - sorted out below
                    if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                        raise
                    kind = executor.lost(exc)
                    if kind == "connection":
                        if not broken:
                            lost_connection(exc)
                        broken = kind
                        todo.appendleft(k)
                        continue
                    if kind:
                        broken = broken or kind
                        attempts[k] = attempts.get(k, 0) + 1
                        if attempts[k] >= LOST_ATTEMPTS:
                            yield failed(k, f"its worker was lost {attempts[k]} times running it")
                        else:
                            todo.appendleft(k)
                        continue
                    yield failed(k, f"{type(exc).__name__}: {exc}")
                    continue
                in_a_row = 0
                yield res
            if broken:
                # every other future of the broken pool fails too: take them back
                for fut, k in list(pending.items()):
                    if fut.done() and not fut.cancelled() and fut.exception() is None:
                        continue                       # finished before the break: keep it
                    pending.pop(fut)
                    todo.appendleft(k)
                try:
                    executor.restart()
                except OSError as exc:
                    raise WorkersLost(f"cannot restart the workers: {_what(exc)}") from None
                if broken == "worker":
                    tell(f"a worker process was lost; the pool was restarted (restart "
                         f"{executor.restarts}): its {executor.workers} workers run again the "
                         "cases that were in flight")
    finally:
        if pending:
            executor.cancel(list(pending))


def _what(exc: BaseException) -> str:
    text = " ".join(str(exc).split())          # one line (Dask's messages have several)
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__
