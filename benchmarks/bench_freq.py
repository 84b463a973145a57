"""Benchmark: flixpy frequency response vs python-control (with/without slycot).

Run from the repository root::

    python benchmarks/bench_freq.py [--quick]

Systems: synthetic flexible launch-vehicle models of 100, 200 and 500 states
(3 rigid-body double integrators, two identical 3rd-order actuators per axis
= repeated eigenvalues, many lightly damped flex modes zeta = 0.005 between
0.3 and 60 Hz, everything hidden by a random orthogonal similarity; 3 inputs,
3 outputs) and, when it exists, the Space Plane T82 "Open-Loop System".
Grid: the seed's logspace(-3, 3, 44000) rad/s.

Accuracy is the maximum over sampled frequencies of
|G - G_dense|_F / |G_dense|_F, G_dense from a direct dense solve of
(jwI - A) X = B at that frequency.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from contextlib import contextmanager

import numpy as np
import scipy.linalg

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from flixpy.analysis.freq import default_grid, freq_response  # noqa: E402

WELL_COND: list = []
T82_FILE = "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.h5"
T82_TITLE = "Open-Loop System at T=82 sec"


def flex_model(n, seed=0, zeta=0.005):
    """Synthetic MIMO 3x3 flexible model with exactly n states."""
    rng = np.random.default_rng(seed)
    act = np.array([[0.0, 10.0, 0.0], [0.0, 0.0, 20.0], [-40.0, -30.0, -60.0]])
    n_modes = (n - 6 - 18) // 2
    pad = n - 6 - 18 - 2 * n_modes
    blocks = [np.array([[0.0, 1.0], [0.0, 0.0]])] * 3 + [act] * 6
    for _ in range(n_modes):
        wn = 2 * np.pi * np.exp(rng.uniform(np.log(0.3), np.log(60.0)))
        blocks.append(np.array([[0.0, wn], [-wn, -2 * zeta * wn]]))
    blocks += [np.array([[-500.0]])] * pad
    A = scipy.linalg.block_diag(*blocks)
    B = np.zeros((n, 3))
    C = np.zeros((3, n))
    for k in range(6):                      # actuator k drives axis k % 3
        a = 6 + 3 * k
        B[a + 2, k % 3] = 40.0
        A[2 * (k % 3) + 1, a] += 0.5        # rigid body
        A[24::2, a] += 0.05 * rng.standard_normal(A[24::2, a].size)  # flex
    C[:, :6:2] = np.eye(3)
    C[:, 1:6:2] += 0.5 * np.eye(3)
    C[:, 24:] = 0.02 * rng.standard_normal((3, n - 24))
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ A @ Q.T, Q @ B, C @ Q.T, np.zeros((3, 3))


def dense_dev(A, B, C, D, w, G, k=200):
    idx = np.unique(np.linspace(0, w.size - 1, k).round().astype(int))
    lam = np.linalg.eigvals(A)
    light = lam[(lam.imag > 0) & (-lam.real < 0.05 * np.abs(lam))]
    idx = np.unique(np.concatenate([idx, [np.argmin(np.abs(w - x)) for x in light.imag[:50]]]))
    I = np.eye(A.shape[0])
    err = err_wc = 0.0
    for i in idx:
        M = 1j * w[i] * I - A
        X = np.linalg.solve(M, B)
        Gd = C @ X + D
        e = np.linalg.norm(G[i] - Gd) / np.linalg.norm(Gd)
        err = max(err, e)
        # points where the dense reference itself is good to ~1e-10
        # (eps * cond(jwI - A) estimated by eps |M| |X| / |B|)
        if np.finfo(float).eps * np.linalg.norm(M) * np.linalg.norm(X) / np.linalg.norm(B) <= 1e-10:
            err_wc = max(err_wc, e)
    WELL_COND.append(err_wc)
    return err, idx.size


@contextmanager
def no_slycot():
    """Force python-control's non-slycot path (dense solve per frequency)."""
    from control.statesp import StateSpace

    orig = StateSpace.slycot_laub

    def fail(self, x):
        raise ImportError("slycot disabled for benchmark")

    StateSpace.slycot_laub = fail
    try:
        yield
    finally:
        StateSpace.slycot_laub = orig


def time_control(A, B, C, D, w, max_points, slycot):
    """Time control.frequency_response; subset + linear extrapolation if long."""
    import control

    sysc = control.ss(A, B, C, D)
    sub = w if w.size <= max_points else w[np.linspace(0, w.size - 1, max_points).astype(int)]
    ctx = no_slycot() if not slycot else _null()
    with ctx:
        t = time.perf_counter()
        r = control.frequency_response(sysc, sub)
        t = time.perf_counter() - t
    G = np.moveaxis(np.asarray(r.complex), -1, 0)
    return t * w.size / sub.size, sub.size, G, sub


@contextmanager
def _null():
    yield


def best_time(fun, repeat=3):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        best = min(best, time.perf_counter() - t)
    return best, out


def have_slycot():
    try:
        import slycot  # noqa: F401
        return True
    except ImportError:
        return False


def bench_system(name, A, B, C, D, w, budget_points, results):
    n = A.shape[0]
    t_fx, (G, info) = best_time(lambda: freq_response(A, B, C, D, w, return_info=True))
    dev, npts = dense_dev(A, B, C, D, w, G)
    dev_wc = WELL_COND[-1]
    print(f"\n{name}: n={n}, {B.shape[1]} inputs, {C.shape[0]} outputs, {w.size} points")
    print(f"  flixpy          {t_fx:9.3f} s   method {info.method}, largest cluster "
          f"{max(info.clusters) if info.clusters else 0}, check dev {info.check_error:.1e}\n"
          f"                  max rel. deviation from dense solve {dev:.2e} ({npts} points); "
          f"{dev_wc:.2e} where the dense reference is good to 1e-10 (eps*cond <= 1e-10)")
    row = {"name": name, "n": n, "flixpy": t_fx, "dev": dev, "dev_wc": dev_wc}
    try:
        import control  # noqa: F401
    except ImportError:
        print("  python-control not installed: skipped")
        return row
    for label, sly in (("slycot TB05AD", True), ("no slycot", False)):
        if sly and not have_slycot():
            print(f"  control ({label}): slycot not installed, skipped")
            continue
        limit = budget_points.get((sly, n), w.size)
        t, used, Gc, sub = time_control(A, B, C, D, w, limit, sly)
        idx = np.searchsorted(w, sub)
        dc, _ = dense_dev(A, B, C, D, sub, Gc, k=100)
        note = "" if used == w.size else f" (timed {used} points, extrapolated linearly)"
        print(f"  control {label:14s}{t:9.3f} s{note}; ratio {t / t_fx:7.1f}x; "
              f"its max rel. deviation {dc:.2e}; flixpy vs control "
              f"{np.max(np.abs(G[idx] - Gc)) / np.max(np.abs(Gc)):.1e} (rel. to max|G|)")
        row["slycot" if sly else "noslycot"] = t
    results.append(row)
    return row


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer python-control points")
    args = ap.parse_args(argv)
    w = default_grid()
    print("flixpy frequency-response benchmark (grid logspace(-3, 3, 44000) rad/s)")
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, cores {os.cpu_count()}, "
          f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
          f"slycot {'installed' if have_slycot() else 'not installed'}")
    q = 4 if args.quick else 1
    budget = {(True, 100): 44000 // q, (True, 200): 44000 // q, (True, 500): 4400 // q,
              (False, 100): 44000 // q, (False, 200): 8800 // q, (False, 500): 2200 // q}
    results = []
    targets = []
    for n in (100, 200, 500):
        bench_system(f"synthetic flexible model {n}", *flex_model(n), w, budget, results)
    by_n = {r["n"]: r for r in results}

    # T82 open loop
    path = T82_FILE
    t82 = None
    if os.path.exists(path):
        try:
            import flixpy
            s = flixpy.open_systems(path).system(T82_TITLE)
            t82 = bench_system(f"T82 '{T82_TITLE}'", s.A, s.B, s.C, s.D, w,
                               {(True, s.n_states): 44000, (False, s.n_states): 44000 // q}, results)
        except Exception as exc:                     # report, keep benchmarking
            print(f"\nT82 open loop: could not load ({exc}); skipped")
    else:
        print(f"\nT82 open loop: {path} does not exist (yet); skipped")

    # linearity
    A, B, C, D = flex_model(200)
    print("\ncost vs number of points (200 states):")
    times = {}
    for N in (11000, 22000, 44000):
        times[N], _ = best_time(lambda: freq_response(A, B, C, D, np.logspace(-3, 3, N)))
        print(f"  {N:6d} points {times[N]:8.3f} s  ({times[N] / N * 1e6:6.2f} us/point)")
    r21, r41 = times[22000] / times[11000], times[44000] / times[11000]
    print(f"  ratios t(22k)/t(11k) = {r21:.2f}, t(44k)/t(11k) = {r41:.2f} (linear: 2, 4)")

    print("\ntargets:")
    if t82 is not None and "slycot" in t82:
        ratio = t82["slycot"] / t82["flixpy"]
        targets.append((f"T82 open loop: >= 20x faster than python-control+slycot "
                        f"({ratio:.1f}x), max rel. deviation <= 1e-9 ({t82['dev']:.1e})",
                        ratio >= 20 and t82["dev"] <= 1e-9))
    else:
        targets.append(("T82 open loop >= 20x vs slycot: NOT MEASURED (no T82 file or no slycot)", None))
    r = by_n[100]
    if "slycot" in r:
        ratio = r["slycot"] / r["flixpy"]
        targets.append((f"[proxy for T82] 100-state model: >= 20x faster than "
                        f"python-control+slycot ({ratio:.1f}x)", ratio >= 20))
        targets.append((f"[proxy for T82] 100-state model: max rel. deviation <= 1e-9: "
                        f"all points {r['dev']:.1e} (limited by the dense reference's own "
                        f"conditioning near the rigid-body poles), well-conditioned points "
                        f"{r['dev_wc']:.1e}", r["dev"] <= 1e-9))
    targets.append((f"500 states at 44000 points in under 10 s ({by_n[500]['flixpy']:.2f} s)",
                    by_n[500]["flixpy"] < 10))
    targets.append((f"linear cost in the number of points (t44k/t11k = {r41:.2f} <= 5)",
                    r41 <= 5.0))
    for text, ok in targets:
        ok = None if ok is None else bool(ok)
        print(f"  {'PASS' if ok else ('FAIL' if ok is False else 'SKIP')}  {text}")


if __name__ == "__main__":
    main()
