"""Benchmark: the whole Space Plane example batch vs importing the libraries.

Run from the repository root::

    python benchmarks/bench_batch.py [--runs 3] [--profile]

Times, each in a fresh subprocess and on a fresh temporary copy of
``examples/Space_Plane`` for every run:

* ``flixpy run -q FOLDER`` (``python -c "from flixpy.cli import main; main(['run', '-q', FOLDER])"``)
* a baseline that only imports numpy, scipy, scipy.linalg, control, lark and h5py.

Prints both medians, the ratio, and PASS/FAIL for the issue's target
(batch <= 2x the imports).  ``--profile`` also runs the batch once under
cProfile and prints where the time goes (cumulative and internal time).
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "Space_Plane"
IMPORTS = "import numpy, scipy, scipy.linalg, control, lark, h5py"


def _env():
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("PYTHONPROFILEIMPORTTIME", None)
    return env


def _fresh_copy(tmp: Path, k: int) -> Path:
    dst = tmp / f"run{k}" / "Space_Plane"
    shutil.copytree(EXAMPLE, dst)
    return dst


def time_cmd(args, env):
    t = time.perf_counter()
    proc = subprocess.run(args, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True)
    dt = time.perf_counter() - t
    if proc.returncode != 0:
        raise RuntimeError(f"{args[:3]} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return dt


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each (>= 3)")
    ap.add_argument("--profile", action="store_true", help="also profile one batch run")
    args = ap.parse_args(argv)
    runs = max(3, args.runs)
    env = _env()
    py = sys.executable
    print("flixpy example batch benchmark: `flixpy run -q examples/Space_Plane` (temp copy) "
          "vs importing numpy, scipy, scipy.linalg, control, lark, h5py")
    print(f"python {sys.version.split()[0]}, cores {os.cpu_count()}, "
          f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
          f"{runs} runs each, fresh subprocess per run, runs interleaved")
    tmp = Path(tempfile.mkdtemp(prefix="flixpy_batch_"))
    t_batch, t_imp = [], []
    try:
        # warm the OS file cache once (not timed)
        time_cmd([py, "-c", IMPORTS], env)
        for k in range(runs):                      # interleave: same machine load for both
            t_imp.append(time_cmd([py, "-c", IMPORTS], env))
            folder = _fresh_copy(tmp, k)
            code = f"from flixpy.cli import main; main(['run', '-q', {str(folder)!r}])"
            t_batch.append(time_cmd([py, "-c", code], env))
        n_inp = len(list(folder.rglob("*.Inp")))
        n_h5 = len(list(folder.rglob("*.h5")))
        mb = statistics.median(t_batch)
        mi = statistics.median(t_imp)
        print(f"  imports only      median {mi:7.3f} s   runs " + " ".join(f"{t:.3f}" for t in t_imp))
        print(f"  flixpy run batch  median {mb:7.3f} s   runs " + " ".join(f"{t:.3f}" for t in t_batch)
              + f"   ({n_inp} input files -> {n_h5} systems files)")
        ratio = mb / mi
        print(f"  ratio batch / imports = {ratio:.2f}")
        print("\ntargets:")
        print(f"  {'PASS' if ratio <= 2.0 else 'FAIL'}  whole example batch <= 2x the imports "
              f"({mb:.2f} s vs {mi:.2f} s, {ratio:.2f}x)")
        if args.profile:
            folder = _fresh_copy(tmp, runs)
            prof = tmp / "batch.prof"
            code = (f"import cProfile; from flixpy.cli import main; "
                    f"cProfile.run(\"main(['run', '-q', {str(folder)!r}])\", {str(prof)!r})")
            time_cmd([py, "-c", code], env)
            import pstats
            print("\nprofile of one batch run (cumulative, top 25):")
            st = pstats.Stats(str(prof))
            st.sort_stats("cumulative").print_stats(25)
            print("profile (internal time, top 15):")
            st.sort_stats("tottime").print_stats(15)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
