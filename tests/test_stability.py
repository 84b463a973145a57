"""Scale-aware eigenvalue classification (flixpy.spectrum).

Every case has a known answer by construction (block-diagonal spectra mixed
by a well-conditioned similarity and then scaled badly), or is checked with
plain numpy eigenvalues and an explicit tolerance chosen where the spectrum
has a wide gap."""

import shutil

import numpy as np
import pytest
import scipy.linalg

from flixpy import System
from flixpy.spectrum import TOL_FACTOR, spectrum, state_class

from conftest import EXAMPLES


def block(lam):
    """Real 1x1 or 2x2 block with eigenvalue(s) lam (and conj)."""
    lam = complex(lam)
    if lam.imag == 0:
        return np.array([[lam.real]])
    return np.array([[lam.real, lam.imag], [-lam.imag, lam.real]])


def mixed(eigs, scales, seed=0):
    """A with the given eigenvalues: block diagonal, mixed by an orthogonal Q,
    then scaled by the diagonal similarity diag(scales)."""
    A0 = scipy.linalg.block_diag(*[block(e) for e in eigs])
    n = A0.shape[0]
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))
    S = np.diag(scales)
    return np.linalg.solve(S, Q @ A0 @ Q.T) @ S


def kinds_of(sp, targets):
    """Kind of the computed eigenvalue nearest each target."""
    return [sp.kind[int(np.argmin(np.abs(sp.eigenvalues - t)))] for t in targets]


def test_badly_scaled_regular_matrix_entries_1e_minus3_to_1e8():
    # slow rigid body, a slow divergence, a neutral integrator, an undamped
    # oscillation and a stiff flex mode at 1e5 rad/s
    eigs = [-0.01, 0.005, 0.0, 3j, -2 + 5j, -0.005 + 1e5j, -40.0, -1e3]
    n = 11
    A = mixed(eigs, np.logspace(-2.5, 3.5, n), seed=1)
    a = np.abs(A[A != 0])
    assert a.min() < 1e-3 and a.max() > 1e8          # the brief's span, and more
    # an ||A||-relative origin test (sqrt(eps) |A|_1) would swallow -0.01 and +0.005
    assert np.sqrt(np.finfo(float).eps) * np.linalg.norm(A, 1) > 0.01
    sp = spectrum(A)
    assert kinds_of(sp, [-0.01, 0.005, 0.0, 3j, -3j, -2 + 5j, -0.005 + 1e5j, -40, -1e3]) == \
        ["stable", "unstable", "origin", "axis", "axis", "stable", "stable", "stable", "stable"]
    assert sp.verdict == "unstable" and sp.n_unstable == 1 and sp.n_origin == 1
    assert sp.n_axis == 2
    # the radii are tiny compared with the slow eigenvalues
    k = int(np.argmin(np.abs(sp.eigenvalues - 0.005)))
    assert sp.radius[k] < 1e-6
    # numpy agrees on the values
    np.testing.assert_allclose(np.sort_complex(sp.eigenvalues),
                               np.sort_complex(np.linalg.eigvals(A)), rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("size", [2, 3])
def test_defective_eigenvalues_at_the_origin(size):
    # a Jordan block (double/triple integrator) next to slow stable poles: the
    # computed eigenvalues scatter by eps^(1/size) but stay inside their radius
    J = np.diag(np.ones(size - 1), 1) * 50.0
    A0 = scipy.linalg.block_diag(J, block(-0.01), block(-0.3 + 2j), block(-500.0))
    n = A0.shape[0]
    Q, _ = np.linalg.qr(np.random.default_rng(size).standard_normal((n, n)))
    A = Q @ A0 @ Q.T
    ev = np.linalg.eigvals(A)
    assert np.max(np.abs(ev[np.argsort(np.abs(ev))[:size]])) > 1e-12   # really scattered
    sp = spectrum(A)
    assert sp.n_origin == size and sp.verdict == "stable"
    assert kinds_of(sp, [-0.01, -0.3 + 2j, -500.0]) == ["stable"] * 3
    assert sp.max_real == pytest.approx(-0.01, rel=1e-9)


def test_slow_unstable_pole_is_unstable_whatever_the_scale():
    for fast in (1e2, 1e6):
        A = mixed([0.005, -fast + 1j * fast, -0.02], [1e-2, 1.0, 1e3, 1e4], seed=4)
        sp = spectrum(A)
        assert sp.verdict == "unstable" and sp.max_real == pytest.approx(0.005, rel=1e-6)


def test_radius_formula_is_kappa_eps_norm():
    A = mixed([-1.0, -2.0 + 1j, 0.5], [1, 1, 1, 1], seed=5)
    sp = spectrum(A)
    Ab, _ = scipy.linalg.matrix_balance(A, permute=True, scale=True, separate=False)
    w, vl, vr = scipy.linalg.eig(Ab, left=True, right=True)
    kap = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0) / np.abs(
        np.sum(vl.conj() * vr, axis=0))
    for lam, r in zip(sp.eigenvalues, sp.radius):
        k = int(np.argmin(np.abs(w - lam)))
        assert r == pytest.approx(TOL_FACTOR * kap[k] * np.finfo(float).eps
                                  * np.linalg.norm(Ab, "fro"), rel=1e-6)


def test_participation_and_mode_class():
    # two decoupled blocks: a slosh pair and a flex pair, mixed only within each
    A = scipy.linalg.block_diag(block(-0.05 + 3j), block(-0.06 + 12.6j))
    states = ["LOX Slosh Displacement y (ft)", "LOX Slosh Velocity y (ft/sec)",
              "Flex Mode 1 Displacement (eta-1)", "Flex Mode 1 Rate (eta_dot-1)"]
    sp = spectrum(A)
    for i, lam in enumerate(sp.eigenvalues):
        p = sp.participation(i)
        assert p.sum() == pytest.approx(1.0)
        cls, st = sp.mode_class(i, states)
        assert cls == ("slosh" if abs(lam.imag) < 5 else "flex")
        assert st in states
    assert state_class("Nozzle deflection rate (rad/sec) [1] [2]") == "actuator"
    assert state_class("Angle of Sideslip (beta) (rad)") == "aero"
    assert state_class("Pitch Rate (q-body) (rad/sec)") == "rigid"
    assert state_class("TF Block #3 state 1") == "control"
    assert state_class("x17") == "other"


def test_residues_sum_to_the_transfer_function():
    A = mixed([-1.0, -0.2 + 3j, -5.0], [1, 10, 0.1, 1], seed=7)
    B = np.array([[1.0], [0.5], [-2.0], [0.3]])
    C = np.array([[0.2, -1.0, 0.0, 4.0]])
    sp = spectrum(A)
    R = sp.residues(B, C)
    s = 0.7j
    direct = (C @ np.linalg.solve(s * np.eye(4) - A, B))[0, 0]
    assert np.sum(R / (s - sp.eigenvalues)) == pytest.approx(direct, rel=1e-10)


# ---------------------------------------------------------------------------
# the example

@pytest.fixture(scope="module")
def stiff_t20(tmp_path_factory):
    """The T20 analysis model with flex mode 1 moved to 1e6 rad/s (issue 14, item 5)."""
    from flixpy.runner import run_file

    d = tmp_path_factory.mktemp("stiff")
    src = EXAMPLES / "Analysis_Models" / "T20" / "Space_Plane_T20.Inp"
    text = src.read_text()
    old = "MODE # 1  Frequency (rad/sec), Damping (zeta), Generalized Mass (slug)"
    i = text.index(old)
    j = text.index("\n", i)
    line = text[i:j]
    head, _, vals = line.rpartition(":")
    assert vals.split()[0] == "12.6"
    text = text[:i] + head + ":  1.0e6 " + " ".join(vals.split()[1:]) + text[j:]
    (d / src.name).write_text(text)
    run_file(d / src.name, log=lambda m: None)
    from flixpy import open_systems
    return open_systems(d / "Space_Plane_T20.h5")


def test_stiff_model_is_stable(stiff_t20):
    cl = stiff_t20.system("Closed-Loop Simulation System at T=20 sec")
    ev = np.linalg.eigvals(cl.A)
    assert np.max(np.abs(ev)) > 9e5                       # the stiff flex mode is there
    assert np.linalg.norm(cl.A, 1) > 1e11                 # an ||A||-relative test fails
    top = np.max(ev.real)
    assert -0.04 < top < -0.03                            # numpy: largest real part -0.035
    sp = spectrum(cl.A)
    assert sp.verdict == "stable" and sp.n_origin == 0 and sp.n_axis == 0
    assert sp.max_real == pytest.approx(top, rel=1e-6)
    ol = stiff_t20.system("Open-Loop System at T=20 sec")
    from flixpy.analysis.loops import loop_transfer
    for loop in (1, 2, 3):
        L = loop_transfer(ol, loop)
        assert spectrum(L.A - L.B @ L.C).verdict == "stable"


@pytest.mark.parametrize("A, kinds", [
    ([[-2.0, -1.0], [1.0, 0.0]], ["stable", "stable"]),            # (s + 1)^2, exactly defective
    ([[0.0, 1.0], [0.0, 0.0]], ["origin", "origin"]),
    ([[0, 1, 0], [0, 0, 1], [0, 0, 0]], ["origin"] * 3),
    ([[-1, 1, 0], [0, -1, 1], [0, 0, -1]], ["stable"] * 3),
])
def test_exactly_defective_blocks(A, kinds):
    # LAPACK returns exactly repeated eigenvalues with parallel eigenvectors
    # here (kappa ~ 1/eps); the classification must still see -1 as stable
    sp = spectrum(np.array(A, dtype=float))
    assert list(sp.kind) == kinds
    assert np.all(sp.radius < 1e-4)
