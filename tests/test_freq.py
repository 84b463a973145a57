"""Accuracy of flixpy.analysis.freq against independent computations."""

import numpy as np
import pytest
import scipy.linalg

from flixpy import FlixpyError, System
from flixpy.analysis import freq as freqmod
from flixpy.analysis.freq import (FrequencyEvaluator, default_grid, freq_response,
                                  system_freq_response)


def dense(A, B, C, D, w, iters=3):
    """Accurate reference: dense LU solve of (jwI - A) X = B at every point,
    iteratively refined with the residual computed in long double (X kept in
    long double where the platform has an 80-bit long double), so the
    reference itself is good to far below 1e-9 even where cond(jwI - A) ~ 1e9
    (rigid-body double integrators at 1e-3 rad/s)."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    I = np.eye(A.shape[0])
    Al, Bl = A.astype(np.longdouble), B.astype(np.clongdouble)
    out = []
    for x in w:
        lu = scipy.linalg.lu_factor(1j * x * I - A)
        X = scipy.linalg.lu_solve(lu, B).astype(np.clongdouble)
        for _ in range(iters):
            R = Bl - (1j * np.longdouble(x) * X - Al @ X)
            X = X + scipy.linalg.lu_solve(lu, R.astype(complex)).astype(np.clongdouble)
        out.append((C.astype(np.longdouble) @ X).astype(complex) + D)
    return np.array(out)


def test_reference_is_accurate():
    # 1/s^2 exactly, where a plain float64 solve is fine too; and a hidden
    # double integrator where the long-double refinement must agree with the
    # closed form of the similar system far better than 1e-9
    rng = np.random.default_rng(0)
    Q, _ = np.linalg.qr(rng.standard_normal((4, 4)))
    A0 = scipy.linalg.block_diag([[0, 1], [0, 0]], [[-1, 3], [-3, -1]])
    w = np.array([1e-3, 1.0, 1e3])
    G = dense(Q @ A0 @ Q.T, Q @ np.array([[0], [1], [1], [0]]),
              np.array([[1, 0, 1, 0]]) @ Q.T, [[0]], w)
    s = 1j * w
    exact = 1 / s**2 + (s + 1) / ((s + 1) ** 2 + 9)
    assert np.max(np.abs(G[:, 0, 0] - exact) / np.abs(exact)) < 1e-8   # Q itself is rounded


def relerr(G, Gd):
    """max over points of |G - Gd|_F / |Gd|_F."""
    N = len(Gd)
    return float(np.max(np.linalg.norm((G - Gd).reshape(N, -1), axis=1)
                        / np.linalg.norm(Gd.reshape(N, -1), axis=1)))


def sample(N=44000, k=400):
    w = default_grid()
    return w[np.linspace(0, N - 1, k).round().astype(int)]


def actuator():
    """3rd-order actuator s^3 + 60 s^2 + 600 s + 8000, scaled companion form."""
    return np.array([[0.0, 10.0, 0.0], [0.0, 0.0, 20.0], [-40.0, -30.0, -60.0]])


def test_default_grid_is_seed_grid():
    w = default_grid()
    assert w.size == 44000 and w[0] == pytest.approx(1e-3) and w[-1] == pytest.approx(1e3)
    np.testing.assert_allclose(np.diff(np.log10(w)), 6 / 43999, rtol=1e-9)


def test_defective_jordan_blocks():
    # rigid-body double integrator theta' = q, q' = u  +  a 3x3 Jordan block
    # at -2 + a 2x2 Jordan block at -0.5, coupled upper-triangularly
    rng = np.random.default_rng(1)
    A = scipy.linalg.block_diag([[0, 1], [0, 0]], [[-2, 1, 0], [0, -2, 1], [0, 0, -2]],
                                [[-0.5, 1], [0, -0.5]], actuator())
    A[np.triu_indices(10, 1)] += 0.3 * np.triu(rng.standard_normal((10, 10)), 1)[np.triu_indices(10, 1)]
    # exact similarity: permutation and powers-of-two scaling
    P = np.eye(10)[rng.permutation(10)] * 2.0 ** rng.integers(-3, 4, 10)
    A = P @ A @ np.linalg.inv(P)
    B, C, D = rng.standard_normal((10, 3)), rng.standard_normal((3, 10)), np.zeros((3, 3))
    w = sample()
    G, info = freq_response(A, B, C, D, w, return_info=True)
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9
    assert max(info.clusters) > 1          # Jordan blocks kept together
    # closed form of the pure double integrator 1/s^2
    G2 = freq_response([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]], w)
    np.testing.assert_allclose(G2[:, 0, 0], -1.0 / w**2, rtol=1e-14)


def test_repeated_identical_actuators():
    # six identical actuators in parallel (repeated eigenvalues) driving a rigid body
    n_act = 6
    Aa = scipy.linalg.block_diag(*[actuator()] * n_act)
    A = scipy.linalg.block_diag([[0, 1], [0, 0]], Aa)
    for k in range(n_act):                  # actuator deflections drive q'
        A[1, 2 + 3 * k] = 0.25
    B = np.zeros((A.shape[0], 3))
    for k in range(n_act):
        B[2 + 3 * k + 2, k % 3] = 40.0
    C = np.zeros((3, A.shape[0]))
    C[0, 0], C[1, 1], C[2, 2] = 1.0, 1.0, 1.0
    D = np.zeros((3, 3))
    w = sample()
    G, info = freq_response(A, B, C, D, w, return_info=True)
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9
    assert not info.fallback
    # closed form of one actuator: 8000 / (s^3 + 60 s^2 + 600 s + 8000)
    s = 1j * w
    Ga = freq_response(actuator(), [[0], [0], [40.0]], [[1.0, 0, 0]], [[0]], w)[:, 0, 0]
    np.testing.assert_allclose(Ga, 8000 / (s**3 + 60 * s**2 + 600 * s + 8000), rtol=1e-11)


def flex_model(n_modes, seed, zeta=(1e-4, 5e-3), wmax=30.0):
    rng = np.random.default_rng(seed)
    blocks = [np.array([[0.0, 1.0], [0.0, 0.0]])]
    modes = []
    for _ in range(n_modes):
        wn = np.exp(rng.uniform(np.log(0.5), np.log(wmax)))
        z = np.exp(rng.uniform(np.log(zeta[0]), np.log(zeta[1])))
        modes.append((wn, z))
        blocks.append(np.array([[0.0, wn], [-wn, -2 * z * wn]]))
    A = scipy.linalg.block_diag(*blocks)
    n = A.shape[0]
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ A @ Q.T, rng.standard_normal((n, 3)), rng.standard_normal((3, n)), modes


def test_lightly_damped_modes_hidden_by_similarity():
    A, B, C, modes = flex_model(30, seed=2)
    D = np.zeros((3, 3))
    # grid samples plus the resonance frequencies themselves
    w = np.sort(np.concatenate([sample(k=300), [wn * np.sqrt(1 - z * z) for wn, z in modes]]))
    G = freq_response(A, B, C, D, w)
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9


@pytest.mark.parametrize("seed", range(4))
def test_random_stable_and_unstable(seed):
    rng = np.random.default_rng(10 + seed)
    n, m, p = 25, 2, 3
    A = rng.standard_normal((n, n)) / np.sqrt(n) + (0.3 if seed % 2 else -1.2) * np.eye(n)
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    w = sample(k=300)
    G = freq_response(A, B, C, D, w)
    assert G.shape == (w.size, p, m)
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9
    if seed % 2:
        assert np.linalg.eigvals(A).real.max() > 0


def test_against_python_control():
    control = pytest.importorskip("control")
    A, B, C, _ = flex_model(20, seed=3, zeta=(2e-3, 5e-3))
    D = np.zeros((3, 3))
    w = sample(k=500)
    ref = control.frequency_response(control.ss(A, B, C, D), w)
    Gc = ref.complex if hasattr(ref, "complex") else ref.fresp
    Gc = np.moveaxis(np.asarray(Gc), -1, 0)
    assert relerr(freq_response(A, B, C, D, w), Gc) <= 1e-9


def test_system_wrapper_and_chunks():
    A, B, C, _ = flex_model(10, seed=4)
    sysm = System("flex", A, B, C, np.ones((3, 3)))
    w = np.logspace(-3, 3, 100_000)              # many chunks
    G = system_freq_response(sysm, w)
    parts = np.concatenate([system_freq_response(sysm, w[:30_000]),
                            system_freq_response(sysm, w[30_000:])])
    np.testing.assert_allclose(G, parts, rtol=1e-13, atol=0)
    idx = np.arange(0, w.size, 997)
    assert relerr(G[idx], dense(A, B, C, sysm.D, w[idx])) <= 1e-9


def test_static_and_scalar_omega():
    G = freq_response(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 2.0]], [1.0, 2.0])
    assert G.shape == (2, 1, 2) and np.all(G == [[1.0, 2.0]])
    g = freq_response([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 1.0)
    assert g.shape == (1, 1, 1) and g[0, 0, 0] == pytest.approx(1 / (1j + 1), rel=1e-15)


def test_errors_nan_and_pole():
    A = [[0, 1], [0, 0]]
    B, C, D = [[0], [1]], [[1, 0]], [[0]]
    with pytest.raises(FlixpyError, match="frequency 2 of 3"):
        freq_response(A, B, C, D, [1.0, np.nan, 2.0])
    with pytest.raises(FlixpyError, match="pole"):
        freq_response(A, B, C, D, [0.0, 1.0])            # integrator at s = 0
    with pytest.raises(FlixpyError, match="pole"):
        freq_response([[0, 2.0], [-2.0, 0]], [[0], [1]], [[1, 0]], [[0]], [1.0, 2.0])
    with pytest.raises(FlixpyError, match="'mysys'"):
        system_freq_response(System("mysys", A, B, C, D), [0.0])


def test_accuracy_check_triggers_fallback(monkeypatch):
    A, B, C, _ = flex_model(8, seed=5)
    D = np.zeros((3, 3))
    w = sample(k=200)
    good = FrequencyEvaluator._evaluate

    def broken(self, omega):
        return good(self, omega) * (1 + 1e-6)       # a wrong fast path

    monkeypatch.setattr(FrequencyEvaluator, "_evaluate", broken)
    G, info = freq_response(A, B, C, D, w, return_info=True)
    assert info.fallback and info.method == "schur"
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9


@pytest.mark.parametrize("vector_cluster", [24, 128])
def test_large_cluster_path(monkeypatch, vector_cluster):
    # force one big cluster: the per-point LAPACK triangular solve path
    # (beyond VECTOR_CLUSTER) and the vectorized back substitution (within)
    monkeypatch.setattr(freqmod, "SPLIT_BOUND", 0.0)
    monkeypatch.setattr(freqmod, "VECTOR_CLUSTER", vector_cluster)
    A, B, C, _ = flex_model(20, seed=6)
    D = np.zeros((3, 3))
    w = sample(k=200)
    G, info = freq_response(A, B, C, D, w, return_info=True)
    assert (max(info.clusters) > vector_cluster) == (vector_cluster == 24)
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9


def cancelling_chain(seed=7):
    """SISO relative-degree-3 chain whose modal sum cancels at high frequency.

    Several poles of very different speed (0.5 ... 120 rad/s) in a cascade
    feeding a relative-degree-3 output, hidden by a random orthogonal
    similarity: the residues are large and of opposite sign, and
    ``|G| ~ 1/w^3`` at 1000 rad/s is many orders below
    ``sum_k |R_k| / |jw - l_k|``.
    """
    rng = np.random.default_rng(seed)
    poles = [-0.5, -2.0, -7.0, -20.0, -45.0, -80.0, -120.0]
    n = len(poles) + 2
    A = np.diag(poles + [-1.0, -3.0]).astype(float)
    for i in range(n - 1):
        A[i + 1, i] = 1.0 + rng.random()          # cascade: x_{i+1}' += x_i
    B = np.zeros((n, 1))
    B[0, 0] = 1.0
    C = np.zeros((1, n))
    C[0, n - 1] = 1.0                             # relative degree n >= 3
    A[2:, 0] += 1e-3 * rng.standard_normal(n - 2)  # keep it generic
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    return Q @ A @ Q.T, Q @ B, C @ Q.T, np.zeros((1, 1))


def test_high_frequency_cancellation():
    A, B, C, D = cancelling_chain()
    w = np.concatenate([np.logspace(-3, 3, 2000), [999.0, 1000.0, 1000.0 * (1 + 1e-9)]])
    G, info = freq_response(A, B, C, D, w, return_info=True)
    assert not info.fallback
    assert relerr(G, dense(A, B, C, D, w)) <= 1e-9


T82_INP = ("examples/Space_Plane/Analysis_Models/T82/Space_Plane_T82.Inp")


def _t82_open_loop(tmp_path):
    from pathlib import Path
    import shutil
    import flixpy
    import flixpy.runner
    root = Path(__file__).resolve().parents[1]
    src = root / T82_INP
    path = tmp_path / src.name
    shutil.copy(src, path)
    flixpy.runner.run_file(path, log=lambda msg: None)
    return flixpy.open_systems(path.with_suffix(".h5")).system("Open-Loop System at T=82 sec")


def test_t82_open_loop_accuracy(tmp_path):
    # the example's T82 open loop (91 states, 3x3): its modal sum cancels
    # between ~15 rad/s (transmission zeros) and 1000 rad/s (relative degree 4)
    s = _t82_open_loop(tmp_path)
    w = np.concatenate([np.logspace(-3, 3, 2000), [37.69, 999.0, 1000.0]])
    G, info = freq_response(s.A, s.B, s.C, s.D, w, return_info=True)
    assert info.method == "block-diagonal" and not info.fallback
    assert info.check_error <= 1e-9
    assert relerr(G, dense(s.A, s.B, s.C, s.D, w)) <= 1e-9


def test_check_catches_small_errors(monkeypatch):
    # the built-in check has no cancellation allowance: a 1e-7 relative error
    # of the fast path at high frequency only must trigger the fallback
    A, B, C, D = cancelling_chain()
    w = np.logspace(-3, 3, 400)
    good = FrequencyEvaluator._evaluate

    def broken(self, omega):
        G = good(self, omega)
        return G * (1 + 1e-7 * (np.asarray(omega) > 100)[:, None, None])

    monkeypatch.setattr(FrequencyEvaluator, "_evaluate", broken)
    _, info = freq_response(A, B, C, D, w, return_info=True)
    assert info.fallback and info.method == "schur"


def test_balancing_a_matrix_of_wide_range_says_nothing():
    # scipy casts dgebal's scale factors to int to read the permutation, and warns "invalid
    # value encountered in cast" when one is beyond 2**63 (a dispersed damping of 1e25 did it
    # on stderr, tools/fuzz_specs.py); flixpy.spectrum.balance is silent and exact
    import warnings

    from flixpy.spectrum import balance

    A = np.array([[-1.0, 1e40, 0.0], [1e-40, -2.0, 0.0], [0.0, 0.0, -3.0]])
    with pytest.warns(RuntimeWarning, match="invalid value encountered in cast"):
        scipy.linalg.matrix_balance(A, permute=True, scale=True, separate=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        Ab, T = balance(A)
        G = FrequencyEvaluator(A, np.ones((3, 1)), np.ones((1, 3)), np.zeros((1, 1)))(np.array([1.0]))
    d = np.diag(T)
    assert np.array_equal(T, np.diag(d)) and np.all(np.log2(d) == np.round(np.log2(d)))  # powers of 2
    assert np.array_equal(Ab, A * d[None, :] / d[:, None])                       # T^-1 A T, exactly
    # C (jI - A)^-1 B by a dense solve
    ref = np.ones(3) @ np.linalg.solve(1j * np.eye(3) - A, np.ones(3))
    assert G[0, 0, 0] == pytest.approx(ref, rel=1e-9)
    assert FrequencyEvaluator(A, np.ones((3, 1)), np.ones((1, 3)), np.zeros((1, 1)))([]).shape == (0, 1, 1)
