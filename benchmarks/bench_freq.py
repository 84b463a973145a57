"""Benchmark: flixpy frequency response vs python-control (with/without slycot).

Run from the repository root::

    python benchmarks/bench_freq.py [--quick] [--mpmath]

Systems:

* the Space Plane T82 "Open-Loop System at T=82 sec", produced here by
  running ``examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp``
  in a temporary folder (``flixpy.runner.run_file``) -- no pre-generated file;
* synthetic flexible launch-vehicle models of 100, 200 and 500 states
  (3 rigid-body double integrators, two identical 3rd-order actuators per
  axis = repeated eigenvalues, many lightly damped flex modes zeta = 0.005
  between 0.3 and 60 Hz, everything hidden by a random orthogonal
  similarity; 3 inputs, 3 outputs).

Grid: the seed's logspace(-3, 3, 44000) rad/s.  Times are medians of
several runs (time.perf_counter), flixpy and python-control in the same run.

Accuracy: max over sampled frequencies of |G - G_ref|_F / |G_ref|_F, with two
references at the same points:

* ``dense``: a plain float64 dense solve of (jwI - A) X = B -- itself only
  good to ~eps cond(jwI - A), i.e. ~1e-8 near the rigid-body double
  integrators at 1e-3 rad/s;
* ``accurate``: the same LU plus iterative refinement with the residual
  B - (jwI - A) X computed in long double (64-bit mantissa) and X kept in
  long double (agrees with mpmath at 40 digits to ~1e-18; ``--mpmath``
  re-checks that at a few points).

The 1e-9 target is judged against the accurate reference.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import scipy.linalg

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from flixpy.analysis.freq import FrequencyEvaluator, default_grid, freq_response  # noqa: E402

T82_INP = ROOT / "examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp"
T82_TITLE = "Open-Loop System at T=82 sec"


def t82_system():
    """Run the T82 example in a temp folder; return its open-loop System."""
    import flixpy
    import flixpy.runner

    tmp = Path(tempfile.mkdtemp(prefix="flixpy_t82_"))
    try:
        path = tmp / T82_INP.name
        shutil.copy(T82_INP, path)
        flixpy.runner.run_file(path, log=lambda msg: None)
        return flixpy.open_systems(path.with_suffix(".h5")).system(T82_TITLE)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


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


def references(A, B, C, D, w, iters=4):
    """Plain float64 dense solve and long-double-refined solve at each w.

    Returns ``(G_dense, G_accurate)``, G_accurate as complex128 (rounded).
    """
    n = A.shape[0]
    I = np.eye(n)
    Al = A.astype(np.longdouble)
    Bl = B.astype(np.clongdouble)
    Cl, Dl = C.astype(np.longdouble), D.astype(np.longdouble)
    Gd = np.empty((w.size,) + D.shape, complex)
    Ga = np.empty_like(Gd)
    for i, x in enumerate(w):
        lu = scipy.linalg.lu_factor(1j * x * I - A)
        X0 = scipy.linalg.lu_solve(lu, B)
        Gd[i] = C @ X0 + D
        X = X0.astype(np.clongdouble)
        xl = np.longdouble(x)
        for _ in range(iters):
            R = Bl - (1j * xl * X - Al @ X)              # residual in long double
            X = X + scipy.linalg.lu_solve(lu, R.astype(complex)).astype(np.clongdouble)
        Ga[i] = (Cl @ X + Dl).astype(complex)
    return Gd, Ga


def mp_reference(A, B, C, D, x, dps=40):
    """mpmath reference at one frequency (slow: seconds per point)."""
    import mpmath

    mpmath.mp.dps = dps
    n = A.shape[0]
    M = mpmath.matrix(n, n)
    for r in range(n):
        for c in range(n):
            M[r, c] = -A[r, c]
        M[r, r] += 1j * mpmath.mpf(x)
    Cm = mpmath.matrix(C.tolist())
    G = np.array(D, complex)
    for q in range(B.shape[1]):
        g = Cm * mpmath.lu_solve(M, mpmath.matrix(B[:, q].tolist()))
        for r in range(C.shape[0]):
            G[r, q] += complex(g[r])
    return G


def relerr(G, Gref):
    N = len(Gref)
    return (np.linalg.norm((G - Gref).reshape(N, -1), axis=1)
            / np.linalg.norm(Gref.reshape(N, -1), axis=1))


def sample_points(A, w, k=200, extra=20):
    """200 log-spaced grid points, the lowest/highest points, the resonances."""
    idx = [np.linspace(0, w.size - 1, k).round().astype(int),
           np.arange(min(extra, w.size)), np.arange(max(0, w.size - extra), w.size)]
    lam = np.linalg.eigvals(A)
    light = lam[(lam.imag > 0) & (-lam.real < 0.05 * np.abs(lam))]
    light = light[(light.imag > w[0]) & (light.imag < w[-1])]
    idx.append(np.array([np.argmin(np.abs(w - x)) for x in light.imag[:60]], dtype=int))
    return np.unique(np.concatenate(idx))


def accuracy(A, B, C, D, w, G, k=200, scan=800):
    """Deviation of G from the dense and the accurate reference.

    The accurate reference is computed at ``sample_points`` plus the 15
    points where G deviates most from a plain dense solve on a wider scan.
    """
    idx = sample_points(A, w, k)
    if scan:
        sc = np.unique(np.linspace(0, w.size - 1, scan).round().astype(int))
        I = np.eye(A.shape[0])
        Gs = np.array([C @ np.linalg.solve(1j * w[i] * I - A, B) + D for i in sc])
        worst = sc[np.argsort(relerr(G[sc], Gs))[-15:]]
        idx = np.unique(np.concatenate([idx, worst]))
    Gd, Ga = references(A, B, C, D, w[idx])
    e_acc = relerr(G[idx], Ga)
    return {"dense": float(relerr(G[idx], Gd).max()), "acc": float(e_acc.max()),
            "w_acc": float(w[idx][np.argmax(e_acc)]), "npts": int(idx.size),
            "dense_vs_acc": float(relerr(Gd, Ga).max()), "idx": idx, "Ga": Ga}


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


@contextmanager
def _null():
    yield


def median_time(fun, repeat=5):
    ts, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        ts.append(time.perf_counter() - t)
    return float(np.median(ts)), out, ts


def time_control(A, B, C, D, w, max_points, slycot, repeat):
    """Median time of control.frequency_response; subset + linear extrapolation if long."""
    import control

    sysc = control.ss(A, B, C, D)
    sub = w if w.size <= max_points else w[np.linspace(0, w.size - 1, max_points).astype(int)]
    with (no_slycot() if not slycot else _null()):
        t, r, ts = median_time(lambda: control.frequency_response(sysc, sub), repeat)
    G = np.moveaxis(np.asarray(r.complex), -1, 0)
    return t * w.size / sub.size, sub.size, G, sub, ts


def have_slycot():
    try:
        import slycot  # noqa: F401
        return True
    except ImportError:
        return False


def bench_system(name, A, B, C, D, w, budget, repeat, ctl_repeat, scan):
    n = A.shape[0]
    t_fx, (G, info), ts = median_time(
        lambda: freq_response(A, B, C, D, w, return_info=True), repeat)
    acc = accuracy(A, B, C, D, w, G, scan=scan)
    print(f"\n{name}: n={n}, {B.shape[1]} inputs, {C.shape[0]} outputs, {w.size} points")
    print(f"  flixpy          {t_fx:9.4f} s  (median of {repeat}: "
          + " ".join(f"{t:.4f}" for t in ts) + ")")
    print(f"                  method {info.method}, blocks {len(info.clusters)}, largest "
          f"{max(info.clusters) if info.clusters else 0}, built-in check dev "
          f"{info.check_error:.1e} at {info.check_points} points")
    print(f"                  max rel. deviation at {acc['npts']} points: from the accurate "
          f"(long-double refined) reference {acc['acc']:.2e} (worst at {acc['w_acc']:.4g} rad/s);"
          f"\n                  from a plain float64 dense solve {acc['dense']:.2e} "
          f"(the plain dense solve itself deviates {acc['dense_vs_acc']:.2e} from the accurate one)")
    row = {"name": name, "n": n, "flixpy": t_fx, "dev": acc["acc"], "dev_dense": acc["dense"]}
    try:
        import control  # noqa: F401
    except ImportError:
        print("  python-control not installed: skipped")
        return row
    for label, sly in (("slycot TB05AD", True), ("no slycot", False)):
        if sly and not have_slycot():
            print(f"  control ({label}): slycot not installed, skipped")
            continue
        limit = budget.get((sly, n), w.size)
        rep = ctl_repeat if sly else 1           # the dense path is slow: one run
        t, used, Gc, sub, tsc = time_control(A, B, C, D, w, limit, sly, rep)
        note = "" if used == w.size else f", timed {used} points, extrapolated linearly"
        pos = np.searchsorted(w, sub)
        common = np.intersect1d(acc["idx"], pos)
        if common.size:
            sel = np.searchsorted(acc["idx"], common)
            dc = float(relerr(Gc[np.searchsorted(pos, common)], acc["Ga"][sel]).max())
            dtxt = f"its max rel. deviation from the accurate reference {dc:.2e} ({common.size} points)"
        else:
            dtxt = "deviation not sampled"
        print(f"  control {label:14s}{t:9.4f} s  (median of {rep}{note}); "
              f"ratio {t / t_fx:7.1f}x; {dtxt}")
        row["slycot" if sly else "noslycot"] = t
    return row


def linearity(A, B, C, D, label, repeat=9):
    """Median time vs N; marginal cost per point between doublings."""
    print(f"\ncost vs number of points ({label}; median of {repeat}):")
    Ns = (11000, 22000, 44000, 88000)
    ts = {}
    for N in Ns:
        wN = np.logspace(-3, 3, N)
        ts[N], _, _ = median_time(lambda: freq_response(A, B, C, D, wN), repeat)
        print(f"  {N:6d} points {ts[N]:8.4f} s  ({ts[N] / N * 1e6:6.3f} us/point overall)")
    x = np.array(Ns, float)
    y = np.array([ts[N] for N in Ns])
    b, a = np.polyfit(x, y, 1)
    marg = [(ts[Ns[i + 1]] - ts[Ns[i]]) / (Ns[i + 1] - Ns[i]) for i in range(len(Ns) - 1)]
    print(f"  least-squares fit t = {a * 1e3:.2f} ms (set-up) + {b * 1e6:.3f} us x N")
    print("  marginal cost per point: " + ", ".join(
        f"{Ns[i] // 1000}k->{Ns[i + 1] // 1000}k {m * 1e6:.3f} us" for i, m in enumerate(marg)))
    spread = max(marg) / min(marg) if min(marg) > 0 else np.inf
    return spread, marg, b


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer python-control points/runs")
    ap.add_argument("--mpmath", action="store_true",
                    help="check the long-double reference against mpmath at 3 T82 points")
    args = ap.parse_args(argv)
    w = default_grid()
    print("flixpy frequency-response benchmark (grid logspace(-3, 3, 44000) rad/s)")
    print(f"numpy {np.__version__}, scipy {scipy.__version__}, cores {os.cpu_count()}, "
          f"OPENBLAS_CORETYPE={os.environ.get('OPENBLAS_CORETYPE', '(unset)')}, "
          f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', '(unset)')}, "
          f"slycot {'installed' if have_slycot() else 'not installed'}, "
          f"long double eps {np.finfo(np.longdouble).eps:.1e}")
    q = 4 if args.quick else 1
    repeat = 3 if args.quick else 7
    results = {}

    s = t82_system()
    A, B, C, D = s.A, s.B, s.C, s.D
    budget = {(True, s.n_states): 44000, (False, s.n_states): 44000 // (4 * q)}
    results["T82"] = bench_system(f"T82 '{T82_TITLE}' (run from the example .Inp in a temp dir)",
                                  A, B, C, D, w, budget, repeat, 3, 800)
    if args.mpmath:
        idx = sample_points(A, w)
        pts = [w[0], w[idx[len(idx) // 2]], 39.8]
        _, Ga = references(A, B, C, D, np.array(pts))
        for x, g in zip(pts, Ga):
            gm = mp_reference(A, B, C, D, x)
            print(f"  mpmath (40 digits) vs long-double reference at {x:.4g} rad/s: "
                  f"{np.linalg.norm(g - gm) / np.linalg.norm(gm):.1e}")

    budget = {(True, 100): 44000 // q, (True, 200): 11000 // q, (True, 500): 2200 // q,
              (False, 100): 2200 // q, (False, 200): 1100 // q, (False, 500): 440 // q}
    for n in (100, 200, 500):
        results[n] = bench_system(f"synthetic flexible model {n}", *flex_model(n), w, budget,
                                  repeat if n < 500 else 3, 3 if n < 500 else 1,
                                  800 if n < 500 else 200)

    spread, marg, slope = linearity(A, B, C, D, "T82 open loop")

    print("\ntargets:")
    targets = []
    t82 = results["T82"]
    if "slycot" in t82:
        ratio = t82["slycot"] / t82["flixpy"]
        targets.append((f"T82 open loop, 44000 points: >= 20x faster than python-control+slycot "
                        f"({t82['slycot']:.3f} s / {t82['flixpy']:.4f} s = {ratio:.1f}x)",
                        ratio >= 20))
    else:
        targets.append(("T82 open loop >= 20x vs slycot: NOT MEASURED (slycot not installed)", None))
    targets.append((f"T82 open loop: max rel. deviation <= 1e-9 from the accurate reference "
                    f"({t82['dev']:.1e}; from a plain float64 dense solve {t82['dev_dense']:.1e})",
                    t82["dev"] <= 1e-9))
    targets.append((f"cost linear in the number of points: marginal cost per point constant within "
                    f"25% (max/min = {spread:.2f}; {slope * 1e6:.3f} us/point)", spread <= 1.25))
    targets.append((f"500 states at 44000 points in under 10 s ({results[500]['flixpy']:.2f} s)",
                    results[500]["flixpy"] < 10))
    for n in (100, 200, 500):
        r = results[n]
        extra = ""
        if "slycot" in r:
            extra = f", {r['slycot'] / r['flixpy']:.1f}x vs slycot"
        targets.append((f"[info] synthetic {n}: max rel. deviation from the accurate reference "
                        f"{r['dev']:.1e} (<= 1e-9?){extra}", r["dev"] <= 1e-9))
    for text, ok in targets:
        ok = None if ok is None else bool(ok)
        print(f"  {'PASS' if ok else ('FAIL' if ok is False else 'SKIP')}  {text}")


if __name__ == "__main__":
    main()
