"""Where a dispersion run runs does not change its results; a lost worker loses nothing.

- The same 40 T82 cases (vehicle aero, mass, thrust, slosh, flex, actuator and FCS
  parameters) with 1 worker process, 2 worker processes and a Dask LocalCluster of 2 worker
  processes on the loopback interface give identical results, bit for bit.
- A worker killed in the middle of a run: its cases run again, every case completes, and
  the results are those of an undisturbed run.
"""

import os
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from flixpy.analysis.dispersion_results import read_results
from flixpy.dispersion.engine import load_job
from flixpy.dispersion.executors import DaskExecutor, LocalExecutor
from flixpy.dispersion.run import run

ROOT = Path(__file__).resolve().parents[1]
T82 = ROOT / "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp"

DISPERSION = f"""DISPERSION ANALYSIS ........
Forty Cases at T=82 sec
Input File          : {T82}
System to Analyse   : Open-Loop System at T=82 sec
Number of Cases     : 40
Base Seed           : 4082
Frequency Points    : 2000
flight vehicle  Cm_alfa              : normal 3sigma 20% truncated at 3 sigma
flight vehicle  Xcg                  : uniform -0.5 +0.5
flight vehicle  engine 3 thrust      : normal 3sigma 3%
flight vehicle  slosh LOX damping    : uniform -95% +100%
modal data      mode 2 frequency     : normal 3sigma 10% truncated at 3 sigma
modal data      mode 2 damping       : uniform -50% +50%
actuator        bandwidth            : uniform -10% +10%
transfer functions 'Flight Control System at T=82 sec' gain Km_q : uniform -10% +10%
"""
ARRAYS = ("case", "draw", "corner", "loop", "values", "margins", "passed", "check_value",
          "failed", "done")


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    d = tmp_path_factory.mktemp("runs")
    (d / "forty.Inp").write_text(DISPERSION)
    return d, load_job(d / "forty.Inp")


def same(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y, equal_nan=True), name
    assert a.error == b.error
    assert np.array_equal(a.nominal["margins"], b.nominal["margins"], equal_nan=True)


def test_one_worker_two_workers_and_dask_agree_bit_for_bit(job):
    from distributed import Client, LocalCluster

    d, j = job
    with LocalExecutor(1) as ex:
        run(j, d / "one.h5", ex)
    with LocalExecutor(2) as ex:
        run(j, d / "two.h5", ex)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster, Client(cluster) as client:
        with DaskExecutor(client=client) as ex:
            assert ex.workers == 2
            run(j, d / "dask.h5", ex)
    one, two, dask = (read_results(d / f"{n}.h5") for n in ("one", "two", "dask"))
    assert one.done.all() and one.n_cases == 40 and len(one.loops) == 3
    assert np.isfinite(one.margin("pm_deg")).sum() >= 100          # margins were found
    assert np.ptp(one.values, axis=0).min() > 0                     # every parameter varied
    same(one, two)
    same(one, dask)


def test_a_killed_worker_loses_only_its_cases(tmp_path):
    """A fast model (the closed-form loop of test_dispersion_closed_form) and 160 cases; one
    worker is killed (SIGKILL) after 30 results: the pool is rebuilt, the cases in flight
    run again, and the results are every case's own (each case evaluated here, alone)."""
    from flixpy.dispersion.engine import evaluate
    from test_dispersion_closed_form import DISPERSION as GAIN, LOOP

    (tmp_path / "loop.Inp").write_text(LOOP)
    (tmp_path / "gain.Inp").write_text(GAIN.format(n=160))
    j = load_job(tmp_path / "gain.Inp")
    killed = []
    with LocalExecutor(2) as ex:
        def progress(done, total):
            if done == 30 and not killed:
                pid = ex.worker_pids()[0]
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
        stats = run(j, tmp_path / "killed.h5", ex, progress=progress)
    assert killed and stats.restarts >= 1
    assert stats.cases == 160 and stats.failed == 0
    a = read_results(tmp_path / "killed.h5")
    assert a.done.all() and not a.failed.any()
    np.testing.assert_array_equal(a.case, np.arange(160))
    for k in range(160):
        alone = evaluate(j, k)
        assert np.array_equal(a.margins[k], alone.margins[0], equal_nan=True)
        assert np.array_equal(a.values[k], alone.values)



class _DiesBeforeASubmit(LocalExecutor):
    """Kills a worker just before the 31st submission and waits until the pool knows:
    the submission itself then meets the broken pool (BrokenProcessPool from submit,
    not from a future), as when a worker dies while the results are handled."""

    def __init__(self, workers):
        super().__init__(workers)
        self.submitted = 0
        self.killed = []

    def submit(self, k):
        self.submitted += 1
        if self.submitted == 31 and not self.killed:
            pid = self.worker_pids()[0]
            os.kill(pid, signal.SIGKILL)
            self.killed.append(pid)
            for _ in range(500):
                if getattr(self._pool, "_broken", False):
                    break
                time.sleep(0.01)
        return super().submit(k)


def test_a_worker_lost_between_results_and_the_next_submission(tmp_path):
    from flixpy.dispersion.engine import evaluate
    from test_dispersion_closed_form import DISPERSION as GAIN, LOOP

    (tmp_path / "loop.Inp").write_text(LOOP)
    (tmp_path / "gain.Inp").write_text(GAIN.format(n=60))
    j = load_job(tmp_path / "gain.Inp")
    with _DiesBeforeASubmit(2) as ex:
        stats = run(j, tmp_path / "killed.h5", ex)
    assert ex.killed and ex.restarts >= 1
    assert stats.cases == 60 and stats.failed == 0
    a = read_results(tmp_path / "killed.h5")
    assert a.done.all() and not a.failed.any()
    for k in range(60):
        assert np.array_equal(a.margins[k], evaluate(j, k).margins[0], equal_nan=True)


def test_a_case_that_cannot_be_built_is_recorded_with_its_message(tmp_path):
    """LOX slosh masses drawn on both sides of zero: the cases with a negative mass fail with
    the parameter's message (NaN margins, every requirement FAIL), the others are analysed,
    the run completes and the summary counts the failures by message."""
    from flixpy.analysis.dispersion_stats import summary_text

    (tmp_path / "neg.Inp").write_text(f"""DISPERSION ANALYSIS ........
Negative Masses
Input File          : {T82}
System to Analyse   : Open-Loop System at T=82 sec
Number of Cases     : 8
Base Seed           : 3
Requirements File   : {ROOT / 'examples/Space_Plane/requirements.toml'}
Frequency Points    : 1000
flight vehicle  slosh LOX mass       : uniform -12400 -12000
""")
    j = load_job(tmp_path / "neg.Inp")
    with LocalExecutor(1) as ex:
        stats = run(j, tmp_path / "neg.h5", ex)
    res = read_results(tmp_path / "neg.h5")
    mass = res.values[::3, 0]
    bad = mass <= 0
    assert 0 < bad.sum() < 8 and stats.failed == bad.sum() and res.done.all()
    for k in range(8):
        rows = slice(3 * k, 3 * k + 3)
        assert bool(res.failed[3 * k]) == bad[k]
        if bad[k]:
            assert "slosh LOX mass" in res.error[3 * k] and "must be positive" in res.error[3 * k]
            assert np.isnan(res.margins[rows]).all()
            assert (res.passed[rows][res.passed[rows] >= 0] == 0).all()
            assert (res.passed[rows] == 0).any()
        else:
            assert res.error[3 * k] == "" and np.isfinite(res.margin("pm_deg")[rows]).all()
    text = summary_text(res)
    assert f"failed: {bad.sum()} cases" in text and "must be positive" in text


def test_a_hostile_draw_fails_its_case_with_a_message(tmp_path):
    """tools/fuzz_specs.py: a flex damping of 1e25 ('normal sigma 1e29%') made scipy's
    balancing warn "invalid value encountered in cast" on stderr, then the case failed with
    "ValueError: zero-size array to reduction operation minimum" (every grid point lay within
    the uncertainty of an imaginary-axis eigenvalue).  Now the case fails with a message, and
    nothing is printed."""
    import warnings

    from flixpy.dispersion.engine import evaluate

    (tmp_path / "wide.Inp").write_text(f"""DISPERSION ANALYSIS ........
Wide Damping
Input File          : {T82}
System to Analyse   : Open-Loop System at T=82 sec
Number of Cases     : 1
Base Seed           : 1
Frequency Points    : 200
modal data      mode 2 damping       : uniform 1.0e25 1.0000001e25
""")
    j = load_job(tmp_path / "wide.Inp")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        res = evaluate(j, 0)
    assert res.error == (
        "'L = -G of Open-Loop System at T=82 sec: loop 1 (Roll TVC Demand from Flight Control) "
        "open, loops 2, 3 closed with u = +y': every frequency of the grid (0.001..1000 rad/s) "
        "lies within the uncertainty of an open-loop eigenvalue on the imaginary axis: the "
        "model's entries span too wide a range for its margins")
    assert np.isnan(res.margins).all()


def test_a_pool_that_broke_between_results_refuses_a_case_and_loses_none():
    """A worker lost while the results of its pool are handled (the pool refuses the next
    submit with BrokenProcessPool before any future reports it) failed the whole run with
    that error, one time in four in test_a_killed_worker_loses_only_its_cases: the case is
    submitted again on the new pool, and every case gives one result."""
    import concurrent.futures as cf

    from flixpy.dispersion.executors import CaseExecutor, run_cases

    class Breaks(CaseExecutor):
        workers = 1

        def __init__(self):
            self.submits, self.restarts = 0, 0

        def start(self, fn, job):
            self.fn, self.job = fn, job

        def submit(self, k):
            self.submits += 1
            if self.submits == 5 and not self.restarts:
                raise cf.process.BrokenProcessPool("a child process terminated abruptly")
            f = cf.Future()
            f.set_result(self.fn(self.job, k))
            return f

        def wait(self, futures, timeout=None):
            return set(futures)

        def lost(self, exc):
            return isinstance(exc, cf.process.BrokenProcessPool)

        def restart(self):
            self.restarts += 1

    ex = Breaks()
    got = list(run_cases(ex, lambda job, k: k, None, range(12), failed=lambda k, msg: ("failed", k)))
    assert sorted(got) == list(range(12)) and ex.restarts == 1


def test_the_workers_print_no_floating_point_notes(tmp_path):
    """tools/fuzz_specs.py (seed 5, #897): 'Cz_alf : vertex +-1e30' made numpy print
    "RuntimeWarning: overflow encountered in dot" from the spawned workers, which do not
    inherit the CLI's warning policy; the cases fail with their message and stderr stays
    clean (the worker's initializer applies the same policy)."""
    import subprocess
    import sys

    (tmp_path / "huge.Inp").write_text(f"""DISPERSION ANALYSIS ........
Huge Lift Slope
Input File          : {T82.parents[1] / 'T108/Space_Plane_T108.Inp'}
System to Analyse   : Open-Loop System at T=108 sec
Number of Cases     : 1
Base Seed           : 1
Frequency Points    : 200
flight vehicle  Cz_alf               : vertex +-1e30
""")
    env = {k: v for k, v in os.environ.items() if k != "FLIXPY_DEBUG"}
    r = subprocess.run([sys.executable, "-m", "flixpy", "dispersions", str(tmp_path / "huge.Inp"),
                        "--workers", "1", "--no-plots", "-q", "-o", str(tmp_path / "r.h5")],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stderr              # no requirements file: nothing to fail
    assert "Warning" not in r.stderr and r.stderr.strip() == "", r.stderr
    assert "2 failed to build or analyse" in r.stdout, r.stdout
