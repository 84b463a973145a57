"""Dask faults (issue 23, item 11) and the lost workers a run reports.

- A cluster that starts with no worker (an adaptive cluster before it grows, a
  dask-jobqueue cluster waiting for its jobs) gets work, and the cases in flight follow
  the workers as they join: the count was fixed at connect time (4 per worker then
  present), and the job was scattered to the workers present, which waits for one.
- A worker lost while the run starts: the run completes, or says that the connection or
  the worker was lost -- it said "cannot write ... results file ... Stream is closed".
- Lost workers and restarts are told on stderr and kept in the results file.
"""

import os
import signal
import threading
import time

import h5py
import numpy as np
import pytest

from conftest import require_optional
from flixpy.analysis.dispersion_results import read_results
from flixpy.dispersion.engine import evaluate, load_job
from flixpy.dispersion.executors import PER_WORKER, DaskExecutor, LocalExecutor
from flixpy.dispersion.run import run


def _distributed():
    try:
        import distributed
    except ImportError:
        distributed = None
    return require_optional(distributed, "dask.distributed", "pip install 'flixpy[dask]'")


@pytest.fixture
def loop_job(tmp_path):
    from test_dispersion_closed_form import DISPERSION as GAIN, LOOP

    (tmp_path / "loop.Inp").write_text(LOOP)
    (tmp_path / "gain.Inp").write_text(GAIN.format(n=60))
    return tmp_path, load_job(tmp_path / "gain.Inp")


def _cluster(distributed, **kw):
    return distributed.LocalCluster(host="127.0.0.1", protocol="tcp://", dashboard_address=None, **kw)


def _every_case_its_own(path, job):
    res = read_results(path)
    assert res.done.all() and not res.failed.any(), res.error
    for k in range(job.n_cases):
        assert np.array_equal(res.margins[k], evaluate(job, k).margins[0], equal_nan=True)
    return res


class _Counting(DaskExecutor):
    """Records, at every submission, the worker threads there were and the cases then
    in flight (submitted, their results not yet handed back)."""

    def __init__(self, client):
        super().__init__(client=client)
        self.out = set()
        self.log = []

    def submit(self, k):
        fut = super().submit(k)
        self.out.add(fut)
        self.log.append((self._threads, len(self.out)))
        return fut

    def wait(self, futures, timeout=None):
        done = super().wait(futures, timeout)
        self.out -= done
        return done


def test_an_empty_cluster_gets_work_and_the_cases_in_flight_follow_the_workers(loop_job):
    """No worker at the start; one (2 threads) joins after a second; after 10 results two
    more join: the run finishes, the empty cluster had cases queued, and with 6 worker
    threads 4 per thread are in flight (the old count stayed at 4 per thread present at
    the start)."""
    distributed = _distributed()
    d, j = loop_job
    with _cluster(distributed, n_workers=0, processes=False, threads_per_worker=2) as cluster, \
            distributed.Client(cluster) as client:
        threading.Timer(1.0, lambda: cluster.scale(1)).start()

        def progress(done, total):
            if done == 10:
                cluster.scale(3)
                client.wait_for_workers(3, timeout=60)

        with _Counting(client) as ex:
            stats = run(j, d / "grown.h5", ex, progress=progress)
    assert stats.cases == 60 and stats.failed == 0
    _every_case_its_own(d / "grown.h5", j)
    empty = [n for threads, n in ex.log if threads == 0]
    assert empty and max(empty) >= ex.min_in_flight > PER_WORKER   # work for an empty cluster
    assert max(n for _, n in ex.log) >= PER_WORKER * 6 > PER_WORKER * 2


def test_an_adaptive_cluster_that_starts_empty_grows_and_finishes(loop_job):
    """cluster.adapt(minimum=0): the scheduler sizes the cluster on its queued work; the
    job was scattered, which waits for a worker that adapt never starts (nothing queued)."""
    distributed = _distributed()
    d, j = loop_job
    with _cluster(distributed, n_workers=0, processes=False, threads_per_worker=1) as cluster, \
            distributed.Client(cluster) as client:
        cluster.adapt(minimum=0, maximum=2, interval="200ms")
        t0 = time.monotonic()
        with DaskExecutor(client=client) as ex:
            stats = run(j, d / "adaptive.h5", ex)
        assert time.monotonic() - t0 < 120
    assert stats.cases == 60
    _every_case_its_own(d / "adaptive.h5", j)


class _StreamClosesAtStart(DaskExecutor):
    """The first start fails as the scatter did when a worker was killed meanwhile."""

    def __init__(self, client):
        super().__init__(client=client)
        self.failed_starts = 0

    def start(self, fn, job):
        if not self.failed_starts:
            from distributed.comm.core import CommClosedError

            self.failed_starts += 1
            raise CommClosedError("in <TCP (closed) Scheduler connection>: Stream is closed")
        super().start(fn, job)


def test_a_connection_lost_at_the_start_is_retried_not_blamed_on_the_file(loop_job):
    distributed = _distributed()
    d, j = loop_job
    notes = []
    with _cluster(distributed, n_workers=1, processes=False, threads_per_worker=1) as cluster, \
            distributed.Client(cluster) as client, _StreamClosesAtStart(client) as ex:
        stats = run(j, d / "r.h5", ex, notice=notes.append)
    assert stats.cases == 60 and stats.restarts == 1
    assert any("connection to the workers was lost" in n and "Stream is closed" in n
               for n in notes), notes
    _every_case_its_own(d / "r.h5", j)
    with h5py.File(d / "r.h5") as f:
        assert f.attrs["restarts"] == 1


class _KillsAWorkerAtStart(DaskExecutor):
    def __init__(self, client, cluster):
        super().__init__(client=client)
        self.cluster, self.killed = cluster, []

    def start(self, fn, job):
        super().start(fn, job)
        if not self.killed:
            nanny = next(iter(self.cluster.workers.values()))
            pid = nanny.process.pid
            os.kill(pid, signal.SIGKILL)
            self.killed.append(pid)


def test_a_worker_killed_as_the_run_starts(loop_job):
    """A real worker process (under its nanny, which starts another) killed with SIGKILL
    right after the job is submitted: the run completes with every case its own, and the
    lost worker is told and kept in the results file; or, if the cluster cannot go on,
    the message says the workers were lost -- never the results file."""
    from flixpy.errors import FlixpyError

    distributed = _distributed()
    d, j = loop_job
    notes = []
    with _cluster(distributed, n_workers=2, processes=True, threads_per_worker=1) as cluster, \
            distributed.Client(cluster) as client, _KillsAWorkerAtStart(client, cluster) as ex:
        try:
            stats = run(j, d / "r.h5", ex, notice=notes.append)
        except FlixpyError as exc:
            assert "results file" not in str(exc) and "lost" in str(exc), str(exc)
            return
        deadline = time.monotonic() + 10
        while not ex.lost_workers and time.monotonic() < deadline:
            ex._count(force=True)                  # the scheduler may notice late
            time.sleep(0.2)
    assert ex.killed
    assert stats.cases == 60
    _every_case_its_own(d / "r.h5", j)
    with h5py.File(d / "r.h5") as f:
        assert f.attrs["lost_workers"] == stats.lost_workers
    assert ex.lost_workers >= 1, notes
    assert any("was lost" in n for n in notes), notes


class _KillsALocalWorker(LocalExecutor):
    def __init__(self, workers):
        super().__init__(workers)
        self.results, self.killed = 0, []

    def wait(self, futures, timeout=None):
        done = super().wait(futures, timeout)
        self.results += len(done)
        if self.results >= 30 and not self.killed:
            pid = self.worker_pids()[0]
            os.kill(pid, signal.SIGKILL)
            self.killed.append(pid)
        return done


def test_lost_workers_and_restarts_are_told_and_kept(loop_job, monkeypatch, capsys):
    """`flixpy dispersions` with a local worker killed after 30 results: stderr says a
    worker was lost and the pool restarted, the closing line counts them, and the
    results file keeps both counts (they were counted and never shown)."""
    import flixpy.cli_dispersions as cd
    from flixpy.cli import main

    d, j = loop_job
    made = []

    def executor(workers, scheduler):
        made.append(_KillsALocalWorker(2))
        return made[0]

    monkeypatch.setattr(cd, "_executor", executor)
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(d / "gain.Inp"), "--no-plots", "-o", str(d / "r.h5")])
    assert e.value.code == 0
    err = capsys.readouterr().err
    assert made[0].killed and made[0].restarts >= 1
    assert "dispersions: a worker process was lost; the pool was restarted (restart 1): " \
        "its 2 workers run again the cases that were in flight" in err, err
    n, r = made[0].lost_workers, made[0].restarts
    assert f"; {n} worker{'s' * (n != 1)} lost, {r} restart{'s' * (r != 1)}" in err, err
    with h5py.File(d / "r.h5") as f:
        assert f.attrs["restarts"] == made[0].restarts >= 1
        assert f.attrs["lost_workers"] == made[0].lost_workers >= 1
    _every_case_its_own(d / "r.h5", j)


def test_the_scheduler_lost_mid_run_says_so_and_keeps_the_finished_cases(loop_job):
    """The scheduler goes away after 10 results (its machine rebooted, the job ended):
    the client gives up reconnecting and cancels every future.  The run says that the
    connection was lost (WorkersLost, a FlixpyError: exit 1, one line) and keeps the
    finished cases for --resume; it ended in 'internal error: FuturesCancelledError',
    raised by distributed.wait, with nothing kept."""
    from flixpy.dispersion.executors import WorkersLost

    distributed = _distributed()
    d, j = loop_job
    notes = []
    with _cluster(distributed, n_workers=1, processes=False, threads_per_worker=1) as cluster, \
            distributed.Client(cluster.scheduler_address, timeout="2s") as client, \
            DaskExecutor(client=client) as ex:
        def progress(done, total):
            if done == 10:
                cluster.close()

        with pytest.raises(WorkersLost) as e:
            run(j, d / "lost.h5", ex, progress=progress, notice=notes.append)
    assert "lost the connection" in str(e.value), str(e.value)
    assert any("connection to the workers was lost" in n for n in notes), notes
    assert all("\n" not in n for n in notes), notes        # each told on one line
    with h5py.File(d / "lost.h5") as f:
        assert not f.attrs["complete"] and 10 <= f.attrs["cases_run"] < 60
