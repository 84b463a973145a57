"""Benchmark: the margins engine of issue 24 against the engine before it,
side by side in one run.

Run from the repository root (a git checkout: the old code is taken from its
history)::

    python benchmarks/bench_margins.py [--runs 3] [--cases 20] [--dispersion-cases 200]
        [--evaluations 20] [--agreement 200] [--before REV] [--skip-dispersions]

The engine of commit ``REV`` (default :data:`BEFORE`: main when the fast
engine was merged against, after the marginsfix merge) is exported with
``git archive`` into a temporary folder; each measurement runs in a fresh
subprocess of either tree on the same inputs, the two interleaved run by run
(the machine is shared: compare the ratios, and the CPU time more than the
wall time):

* **margins per case**: ``all_loop_margins`` of ``--cases`` dispersed T82
  open-loop systems (``examples/Space_Plane/Dispersions/Dispersions_T82.Inp``,
  its 2000-point grid), rebuilt by each tree itself; median CPU and wall ms
  per case (3 loops);
* **dispersion throughput**: ``flixpy dispersions Dispersions_T82.Inp
  --cases N --workers 2 --no-plots``, cases per second of wall time;
* **tune evaluations**: ``--evaluations`` T82 designs (seeded, as
  ``bench_tune.py``) through ``flixpy.tuning.problem.Condition.evaluate``,
  the tuner's whole evaluation (rebuild + margins + requirements): a tune
  with a fixed number of evaluations costs that many times this;
* **scaling**: ``margins`` of the T82 pitch loop (91 states, 5 flex modes)
  with synthetic flex modes added in parallel -- 25 and 100 modes in all
  (131 and 281 states): ``L + sum_k g_k w_k^2 / (s^2 + 2 zeta w_k s + w_k^2)``,
  ``w_k`` log-spaced 120..900 rad/s, ``zeta = 0.005``, ``g_k = +-0.002``
  (peaks near -14 dB; generated, not a vehicle) -- ms per loop and the
  fitted exponent of ``t ~ n^p``;
* ``--agreement N``: the agreement check of ``tests/test_margins_agreement.py``
  on N dispersed T82 cases (the suite checks 20).

Prints the load average before and after each part, the medians, the ratios
and PASS/FAIL for the issue's targets (margins >= 5x, dispersions >= 5x, tune
>= 3x).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from old_tree import export_package  # noqa: E402  (tests/old_tree.py)
EXAMPLE = ROOT / "examples" / "Space_Plane"
DISPERSIONS = EXAMPLE / "Dispersions" / "Dispersions_T82.Inp"
#: main after the marginsfix, spectrum and ecosystem merges, before the fast margins engine (issue 24)
BEFORE = "6324ee1"
TARGETS = {"margins": 5.0, "dispersions": 5.0, "tune": 3.0}
MODES = (5, 25, 100)

#: The work of one measurement, run in a subprocess with ``sys.argv[1]`` (the
#: tree) first on the path; prints one JSON line.
WORKER = r'''
import json, os, sys, time
sys.path.insert(0, sys.argv[1])
import numpy as np
task, arg = sys.argv[2], json.loads(sys.argv[3])
out = {}
if task == "margins":
    from flixpy.dispersion.engine import case_systems, load_job
    from flixpy.analysis import all_loop_margins
    job = load_job(arg["inp"])
    w = job.omega
    systems = [case_systems(job, k).system(job.system) for k in range(arg["cases"])]
    all_loop_margins(systems[0], 1, w)                      # imports, caches
    cpu, wall = [], []
    for s in systems:
        c, t = time.process_time(), time.perf_counter()
        all_loop_margins(s, 1, w)
        cpu.append(time.process_time() - c)
        wall.append(time.perf_counter() - t)
    out = {"cpu": cpu, "wall": wall}
elif task == "tune":
    from flixpy.tuning import load_tune
    from flixpy.tuning.problem import Condition
    from flixpy.tuning.tune import _requirements
    spec = load_tune(arg["toml"])
    c = Condition(arg["inp"], spec, _requirements(spec.requirements))
    rng = np.random.default_rng(0)
    designs = [[p.from_unit(min(max(p.to_unit(v) + rng.uniform(-0.05, 0.05), 0), 1))
                for p, v in zip(c.params, c.x0)] for _ in range(arg["evaluations"])]
    c.evaluate(designs[0])
    cpu, wall = [], []
    for x in designs:
        t0, t1 = time.process_time(), time.perf_counter()
        c.evaluate(x)
        cpu.append(time.process_time() - t0)
        wall.append(time.perf_counter() - t1)
    out = {"cpu": cpu, "wall": wall}
elif task == "dispersions":
    from flixpy.cli import main
    t = time.perf_counter()
    try:
        main(["dispersions", arg["inp"], "--cases", str(arg["cases"]), "--workers", "2",
              "--no-plots", "-q", "-o", arg["out"]])
    except SystemExit:
        pass
    out = {"wall": time.perf_counter() - t}
elif task == "scaling":
    from flixpy.systems_file import load
    from flixpy.analysis.loops import loop_transfer
    from flixpy.analysis.margins import margins
    from flixpy.model import System
    ol = load(arg["h5"]).system("Open-Loop System at T=82 sec")
    L = loop_transfer(ol, 2, 1)
    w = np.logspace(-3.0, 3.0, 2000)
    res = {}
    for modes in arg["modes"]:
        extra = modes - 5
        n0 = L.n_states
        A = np.zeros((n0 + 2 * extra, n0 + 2 * extra))
        A[:n0, :n0] = L.A
        B = np.zeros((n0 + 2 * extra, 1)); B[:n0] = L.B
        C = np.zeros((1, n0 + 2 * extra)); C[:, :n0] = L.C
        wk = np.geomspace(120.0, 900.0, extra) if extra else np.zeros(0)
        sign = np.where(np.random.default_rng(1).random(extra) < 0.5, -1.0, 1.0)
        for k, (wm, sg) in enumerate(zip(wk, sign)):
            i = n0 + 2 * k
            A[i, i + 1] = 1.0
            A[i + 1, i] = -wm * wm
            A[i + 1, i + 1] = -2 * 0.005 * wm
            B[i + 1, 0] = 0.002 * wm * wm * sg
            C[0, i] = 1.0
        states = list(L.states) + [f"synthetic flex mode {k // 2 + 1}" for k in range(2 * extra)]
        Lm = System(title=f"T82 pitch + {extra} synthetic modes", A=A, B=B, C=C, D=L.D,
                    inputs=L.inputs, states=states, outputs=L.outputs)
        margins(Lm, w)
        ts = []
        for _ in range(arg["repeat"]):
            t = time.process_time()
            margins(Lm, w)
            ts.append(time.process_time() - t)
        res[str(modes)] = {"n": int(Lm.n_states), "cpu": ts}
    out = res
print(json.dumps(out))
'''


def export(rev: str, dest: Path) -> Path:
    """The package of commit ``rev``, importable from ``dest``."""
    return export_package(rev, dest)


def run(tree: Path, task: str, **arg) -> dict:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    proc = subprocess.run([sys.executable, "-c", WORKER, str(tree), task, json.dumps(arg)],
                          env=env, cwd=str(tree), capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"{task} in {tree} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def load() -> str:
    return "%.2f %.2f %.2f" % os.getloadavg()


def med(v):
    return statistics.median(v)


def verdict(name, ratio):
    return f"target >= {TARGETS[name]:g}x: {'PASS' if ratio >= TARGETS[name] else 'FAIL'}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="interleaved runs of each part")
    ap.add_argument("--cases", type=int, default=20, help="dispersed T82 cases timed per run")
    ap.add_argument("--dispersion-cases", type=int, default=200)
    ap.add_argument("--evaluations", type=int, default=20)
    ap.add_argument("--agreement", type=int, default=0, help="dispersed cases to compare")
    ap.add_argument("--before", default=BEFORE)
    ap.add_argument("--skip-dispersions", action="store_true")
    ap.add_argument("--skip-scaling", action="store_true")
    args = ap.parse_args(argv)
    print(f"margins engine: now ({ROOT}) against {args.before} (git archive), "
          f"{os.cpu_count()} CPUs, OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS')}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        old = export(args.before, tmp / "before")
        trees = (("before", old), ("now", ROOT))
        ratios = {}

        # ---- margins per case
        l0 = load()
        cpu = {n: [] for n, _ in trees}
        wall = {n: [] for n, _ in trees}
        for r in range(args.runs):
            for name, tree in (trees if r % 2 == 0 else trees[::-1]):
                d = run(tree, "margins", inp=str(DISPERSIONS), cases=args.cases)
                cpu[name] += d["cpu"]
                wall[name] += d["wall"]
        c = {n: 1e3 * med(v) for n, v in cpu.items()}
        wl = {n: 1e3 * med(v) for n, v in wall.items()}
        ratios["margins"] = c["before"] / c["now"]
        print(f"\nmargins per T82 case (3 loops, 2000-point grid), {args.cases} dispersed cases x "
              f"{args.runs} runs; load {l0} -> {load()}")
        for n in c:
            print(f"  {n:7s} CPU {c[n]:7.1f} ms   wall {wl[n]:7.1f} ms")
        print(f"  ratio CPU {ratios['margins']:.2f}x, wall {wl['before'] / wl['now']:.2f}x; "
              f"{verdict('margins', ratios['margins'])} (target <= 40 ms per case: "
              f"{'PASS' if c['now'] <= 40 else 'FAIL'})")

        # ---- tune evaluations
        l0 = load()
        cpu = {n: [] for n, _ in trees}
        wall = {n: [] for n, _ in trees}
        for r in range(args.runs):
            for name, tree in (trees if r % 2 == 0 else trees[::-1]):
                d = run(tree, "tune", toml=str(EXAMPLE / "tune.toml"),
                        inp=str(EXAMPLE / "Analysis_Models" / "T82" / "Space_Plane_T82.Inp"),
                        evaluations=args.evaluations)
                cpu[name] += d["cpu"]
                wall[name] += d["wall"]
        c = {n: 1e3 * med(v) for n, v in cpu.items()}
        wl = {n: 1e3 * med(v) for n, v in wall.items()}
        ratios["tune"] = c["before"] / c["now"]
        print(f"\nT82 tune evaluation (Condition.evaluate: rebuild + margins + requirements), "
              f"{args.evaluations} designs x {args.runs} runs; load {l0} -> {load()}")
        for n in c:
            print(f"  {n:7s} CPU {c[n]:7.1f} ms   wall {wl[n]:7.1f} ms per evaluation")
        print(f"  ratio CPU {ratios['tune']:.2f}x, wall {wl['before'] / wl['now']:.2f}x; "
              f"{verdict('tune', ratios['tune'])}")

        # ---- dispersions
        if not args.skip_dispersions:
            l0 = load()
            work = tmp / "Space_Plane"
            shutil.copytree(EXAMPLE, work, ignore=shutil.ignore_patterns(
                "*.h5", "*.Qdr", "*.m", "*.mat", "reference", "*.png"))
            for p in EXAMPLE.rglob("*.retained.Qdr"):
                shutil.copy(p, work / p.relative_to(EXAMPLE))
            inp = work / "Dispersions" / DISPERSIONS.name
            walls = {n: [] for n, _ in trees}
            for r in range(max(1, args.runs - 1)):
                for name, tree in (trees if r % 2 == 0 else trees[::-1]):
                    d = run(tree, "dispersions", inp=str(inp), cases=args.dispersion_cases,
                            out=str(tmp / f"{name}_results.h5"))
                    walls[name].append(d["wall"])
            rate = {n: args.dispersion_cases / med(v) for n, v in walls.items()}
            ratios["dispersions"] = rate["now"] / rate["before"]
            print(f"\nflixpy dispersions Dispersions_T82.Inp --cases {args.dispersion_cases} "
                  f"--workers 2; load {l0} -> {load()}")
            for n in rate:
                print(f"  {n:7s} {med(walls[n]):6.1f} s wall = {rate[n]:5.1f} cases/s "
                      f"(1705 cases: {1705 / rate[n]:5.0f} s)")
            print(f"  ratio {ratios['dispersions']:.2f}x; {verdict('dispersions', ratios['dispersions'])}")

        # ---- scaling with the number of flex modes
        if not args.skip_scaling:
            import numpy as np

            l0 = load()
            h5 = tmp / "T82"
            h5.mkdir()
            shutil.copy(EXAMPLE / "Analysis_Models" / "T82" / "Space_Plane_T82.Inp", h5)
            subprocess.run([sys.executable, "-m", "flixpy", "run", "-q", str(h5 / "Space_Plane_T82.Inp")],
                           check=True, cwd=str(ROOT), stdout=subprocess.DEVNULL,
                           env={**os.environ, "PYTHONPATH": str(ROOT)})
            res = {n: run(t, "scaling", h5=str(h5 / "Space_Plane_T82.h5"), modes=list(MODES),
                          repeat=3) for n, t in trees}
            print(f"\nmargins of one loop against the model size (T82 pitch + synthetic flex modes, "
                  f"2000-point grid); load {l0} -> {load()}")
            for n, d in res.items():
                ns = [d[str(m)]["n"] for m in MODES]
                ts = [1e3 * med(d[str(m)]["cpu"]) for m in MODES]
                p = np.polyfit(np.log(ns), np.log(ts), 1)[0]
                print(f"  {n:7s} " + ", ".join(f"{m} modes ({k} states) {t:7.1f} ms"
                                               for m, k, t in zip(MODES, ns, ts))
                      + f"; fitted exponent {p:.2f}")

        if args.agreement:
            sys.path.insert(0, str(ROOT / "tests"))
            sys.path.insert(0, str(ROOT))
            import numpy as np
            from test_margins_agreement import check_agreement, dispersed_systems, reference_margins

            from flixpy.analysis import all_loop_margins

            systems, grid = dispersed_systems(args.agreement)
            oldd = reference_margins(old, systems, [grid] * len(systems), tmp)
            w = np.logspace(-3.0, 3.0, grid)
            problems = []
            for s, o in zip(systems, oldd):
                problems += check_agreement(s, o, [m.to_dict() for m in all_loop_margins(s, 1, w)])
            print(f"\nagreement on {args.agreement} dispersed T82 cases ({3 * args.agreement} loops): "
                  f"{'every number agrees or is closer to the dense solve' if not problems else 'FAIL'}")
            for p in problems:
                print("  " + p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
