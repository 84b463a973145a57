"""Benchmark: the T82 dispersion run of the example (issue 10's performance targets).

Run from the repository root (after ``flixpy run examples/Space_Plane``)::

    python benchmarks/bench_dispersions.py [--cases 1705] [--scaling 80] [--compare 8]
                                           [--skip-full] [--skip-scaling] [--skip-dask]

Four measurements, each printed with the machine's load average (``os.getloadavg``) before
and after, since the development machine is shared:

1. **Full run**: ``examples/Space_Plane/Dispersions/Dispersions_T82.Inp`` (24 dispersed
   parameters; every case rebuilt from the input through ``Rebuilder`` with the vehicle,
   modal data and actuator replaced, all three loops' margins, the example's requirements
   checked, one results file) with ``--cases`` cases on local worker processes, one per
   core.  Prints the wall time, cases/s (from start, and steady: first to last result),
   the cost split per case (rebuild / margins / requirements in the workers, results file
   in the main process) and PASS/FAIL for the target of 1705 cases in <= 300 s.
2. **Memory**: the main process's and the workers' resident memory at 10 %, 50 % and 100 %
   of the full run: flat (results streamed to the file) when it grows by less than 10 %.
3. **Scaling**: ``--scaling`` cases on 1 and on 2 local workers, then on a Dask
   LocalCluster of 1 and of 2 worker processes; the steady rates (start-up excluded) and
   their ratio, PASS/FAIL for >= 1.8.
4. **The alternative**: ``--compare`` cases done as a script would without the rebuild API
   -- the input file run with ``run_file`` (parse, every step, the systems files written),
   the systems file loaded, the three loops' margins -- against ``evaluate`` of the
   dispersion engine (in memory), interleaved in this process; the ratio.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flixpy.analysis.dispersion_results import read_results  # noqa: E402
from flixpy.dispersion.engine import evaluate, load_job, pin_threads  # noqa: E402
from flixpy.dispersion.executors import DaskExecutor, LocalExecutor, default_workers  # noqa: E402
from flixpy.dispersion.run import run  # noqa: E402

T82 = ROOT / "examples" / "Space_Plane" / "Dispersions" / "Dispersions_T82.Inp"


def load() -> str:
    return "load average %.2f %.2f %.2f" % os.getloadavg()


def rss_mb(pid: int | None = None) -> float:
    import psutil

    return psutil.Process(pid).memory_info().rss / 2 ** 20


class Clock:
    """Timestamps of the results, and memory at 10/50/100 % of the cases."""

    def __init__(self, total: int, executor=None):
        self.total, self.ex = total, executor
        self.times: list[float] = []
        self.memory: dict[int, tuple[float, float]] = {}

    def __call__(self, done: int, total: int) -> None:
        self.times.append(time.perf_counter())
        for pct in (10, 50, 100):
            if done == max(1, (pct * total) // 100) and pct not in self.memory:
                workers = sum(rss_mb(p) for p in self.ex.worker_pids()) if self.ex else 0.0
                self.memory[pct] = (rss_mb(), workers)

    def steady_rate(self) -> float:
        if len(self.times) < 2:
            return 0.0
        return (len(self.times) - 1) / (self.times[-1] - self.times[0])


def full_run(job, out: Path, n: int) -> None:
    workers = default_workers()
    print(f"1. full run: {n} cases of '{job.title}' ({len(job.plan.lines)} parameters, "
          f"{len(job.loops)} loops, requirements {'checked' if job.requirements else 'none'}, "
          f"grid {'default' if job.omega is None else len(job.omega)}), {workers} local workers")
    print(f"   before: {load()}")
    with LocalExecutor(workers) as ex:
        clock = Clock(n, ex)
        stats = run(job, out, ex, progress=clock)
    print(f"   after:  {load()}")
    print(f"   {stats.text()}")
    print(f"   wall {stats.wall:.1f} s: {n / stats.wall:.2f} cases/s from start, "
          f"{clock.steady_rate():.2f} cases/s steady (first to last result)")
    projected = stats.wall * 1705 / n
    print(f"   1705 cases: {projected:.0f} s {'(measured)' if n == 1705 else '(projected)'} "
          f"-> {'PASS' if projected <= 300 else 'FAIL'} (target <= 300 s)")
    res = read_results(out)
    print(f"   results file {out.stat().st_size / 2 ** 20:.1f} MB, {int(res.done.sum())} rows, "
          f"{int(res.failed.sum() // len(res.loops))} failed cases")
    print("2. memory (resident, MB)      main    workers")
    for pct, (main, w) in sorted(clock.memory.items()):
        print(f"   after {pct:3d} % of the cases   {main:7.1f}   {w:7.1f}")
    if 10 in clock.memory and 100 in clock.memory:
        grow = clock.memory[100][0] / clock.memory[10][0] - 1.0
        print(f"   main process grew {100 * grow:+.1f} % from 10 % to 100 % of the cases -> "
              f"{'flat (PASS)' if grow < 0.10 else 'NOT flat (FAIL)'}")


def scaling(job, tmp: Path, n: int, dask: bool) -> None:
    print(f"3. scaling: {n} cases, steady rate (start-up excluded); {load()}")
    rates = {}
    for w in (1, 2):
        with LocalExecutor(w) as ex:
            clock = Clock(n)
            run(job, tmp / f"local{w}.h5", ex, cases=range(n), progress=clock)
        rates[("local", w)] = clock.steady_rate()
        print(f"   local {w} worker{'s' if w > 1 else ' '}: {rates[('local', w)]:6.2f} cases/s")
    r = rates[("local", 2)] / rates[("local", 1)]
    print(f"   local 2 vs 1: x{r:.2f} -> {'PASS' if r >= 1.8 else 'FAIL'} (target >= 1.8)")
    if dask:
        from distributed import Client, LocalCluster

        for w in (1, 2):
            with LocalCluster(n_workers=w, threads_per_worker=1, processes=True, host="127.0.0.1",
                              dashboard_address=None) as cluster, Client(cluster) as client:
                with DaskExecutor(client=client) as ex:
                    clock = Clock(n)
                    run(job, tmp / f"dask{w}.h5", ex, cases=range(n), progress=clock)
            rates[("dask", w)] = clock.steady_rate()
            print(f"   Dask {w} worker{'s' if w > 1 else ' '}:  {rates[('dask', w)]:6.2f} cases/s")
        r = rates[("dask", 2)] / rates[("dask", 1)]
        print(f"   Dask 2 vs 1: x{r:.2f} -> {'PASS' if r >= 1.8 else 'FAIL'} (target >= 1.8)")
    print(f"   {load()}")


def alternative(job, tmp: Path, n: int) -> None:
    """run_file + load + margins per case, against evaluate, interleaved."""
    from flixpy.dispersion.engine import case_margins
    from flixpy.runner import run_file
    from flixpy.systems_file import load as load_systems

    pin_threads()
    src = Path(job.input_path)
    copy = tmp / "alt" / src.name
    copy.parent.mkdir()
    shutil.copy(src, copy)
    a, b = [], []
    evaluate(job, 0)                                  # warm both paths
    for k in range(n):
        t = time.perf_counter()
        evaluate(job, k)
        a.append(time.perf_counter() - t)
        t = time.perf_counter()
        run_file(copy, log=lambda m: None)
        ol = load_systems(copy.with_suffix(".h5")).system(job.system)
        case_margins(ol, job.closure, job.omega)
        b.append(time.perf_counter() - t)
    ma, mb = sorted(a)[n // 2], sorted(b)[n // 2]
    print(f"4. per case, one process, {n} cases interleaved; {load()}")
    print(f"   flixpy dispersion case (Rebuilder, in memory)       {ma * 1e3:8.1f} ms")
    print(f"   script: run_file + load the .h5 + the 3 loops' margins {mb * 1e3:8.1f} ms   "
          f"x{mb / ma:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=1705)
    ap.add_argument("--scaling", type=int, default=80)
    ap.add_argument("--compare", type=int, default=8)
    ap.add_argument("--skip-full", action="store_true")
    ap.add_argument("--skip-scaling", action="store_true")
    ap.add_argument("--skip-dask", action="store_true")
    args = ap.parse_args()
    job = load_job(T82, n_cases=max(args.cases, args.scaling))
    tmp = Path(tempfile.mkdtemp())
    print(f"flixpy dispersions benchmark, {os.cpu_count()} cores; {load()}")
    try:
        if not args.skip_full:
            job_full = load_job(T82, n_cases=args.cases)
            full_run(job_full, tmp / "full.h5", args.cases)
        if not args.skip_scaling:
            scaling(job, tmp, args.scaling, not args.skip_dask)
        if args.compare:
            alternative(job, tmp, args.compare)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
