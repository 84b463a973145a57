"""Benchmark: ``flixpy.spectrum.spectrum`` against one ``scipy.linalg.eig`` (with
left and right eigenvectors, which spectrum needs) on the six T82 loop matrices.

Run from the repository root::

    python benchmarks/bench_spectrum.py [--repeat 30]

The T82 example input is run in a temporary folder (``flixpy.runner.run_file``; no
pre-generated file is used); for each loop 1..3 of "Open-Loop System at T=82 sec",
``L = loop_transfer(ol, loop)``, the matrices ``L.A`` and ``L.A - L.B @ L.C``
(91 states; six identical engines and actuators give clusters of repeated
eigenvalues).  Under ``threadpoolctl.threadpool_limits(1)`` (one BLAS thread),
interleaved call by call, each timed ``--repeat`` times, ``spectrum(M,
vectors=False)`` and ``scipy.linalg.eig(balanced M, left=True, right=True)``: the
median CPU time of the process (``time.process_time``; with one thread the work
itself, little disturbed by other processes on a shared machine) and the minimum
wall time, in ms, and the ratios.  Prints the load average before and after, and
PASS/FAIL for the target spectrum <= 2x eig (CPU medians) on every matrix.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg
from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

T82_INP = ROOT / "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp"
T82_TITLE = "Open-Loop System at T=82 sec"
TARGET = 2.0


def t82_loop_matrices():
    """[(name, matrix)]: L.A and L.A - L.B L.C of the three T82 loops."""
    import flixpy
    import flixpy.runner
    from flixpy.analysis.loops import loop_transfer

    tmp = Path(tempfile.mkdtemp(prefix="flixpy_t82_"))
    try:
        path = tmp / T82_INP.name
        shutil.copy(T82_INP, path)
        flixpy.runner.run_file(path, log=lambda msg: None)
        ol = flixpy.open_systems(path.with_suffix(".h5")).system(T82_TITLE)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    out = []
    for loop in (1, 2, 3):
        L = loop_transfer(ol, loop)
        out.append((f"loop {loop} L.A", np.asarray(L.A, dtype=float)))
        out.append((f"loop {loop} L.A-B*C", np.asarray(L.A - L.B @ L.C, dtype=float)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=30)
    args = ap.parse_args(argv)
    from flixpy.spectrum import balance, spectrum

    mats = t82_loop_matrices()
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'matrix':<18} {'n':>3} {'spectrum ms':>15} {'eig ms':>15} {'ratio':>11}")
    print(f"{'':<18} {'':>3} {'cpu':>7} {'wall':>7} {'cpu':>7} {'wall':>7} {'cpu':>5} {'wall':>5}")
    ok = True
    with threadpool_limits(1):
        for name, M in mats:
            Ab, _ = balance(M)
            spectrum(M, vectors=False)                   # warm caches
            ts, te = ([], []), ([], [])
            for _ in range(args.repeat):
                for f, out in ((lambda: spectrum(M, vectors=False), ts),
                               (lambda: scipy.linalg.eig(Ab, left=True, right=True), te)):
                    c, w = time.process_time(), time.perf_counter()
                    f()
                    out[0].append(time.process_time() - c)
                    out[1].append(time.perf_counter() - w)
            cs, ws = statistics.median(ts[0]), min(ts[1])
            ce, we = statistics.median(te[0]), min(te[1])
            ok &= cs / ce <= TARGET
            print(f"{name:<18} {M.shape[0]:>3} {1e3 * cs:7.2f} {1e3 * ws:7.2f} {1e3 * ce:7.2f} "
                  f"{1e3 * we:7.2f} {cs / ce:5.2f} {ws / we:5.2f}")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    print(f"{'PASS' if ok else 'FAIL'}: spectrum <= {TARGET:g}x eig (with vectors, CPU time) on every matrix")
    return 0


if __name__ == "__main__":
    sys.exit(main())
