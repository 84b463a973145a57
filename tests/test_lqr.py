"""Tests of flixpy.programs.lqr (LQR state-feedback design)."""

import control
import numpy as np
import pytest

from flixpy.datasets import LQRDesign, Ref
from flixpy.errors import FlixpyError
from flixpy.model import Matrix, System
from flixpy.programs.lqr import lqr_design


def dataset(**kw):
    d = dict(title="Pitch LQR Control Design", file="Design_T20.Inp", line=161,
             plant=Ref("Augmented Pitch Design Model", 163),
             criterion="Criteria Optimization Output is Matrix C",
             q_name=Ref("Qc4", 165), q_title="Pitch State Weight Matrix Qc (4x4)",
             r_name=Ref("Rc", 166), r_title="Pitch Control Weight Matrix Rc",
             method="Continuous LQR Solution Using Laub Method",
             gain_name="Kq_t20", gain_title="Pitch LQR State-Feedback Controller", gain_line=168)
    d.update(kw)
    return LQRDesign(**d)


def pitch_plant():
    """A 4-state augmented pitch-like plant (theta, q, alpha, theta-integral), C = I."""
    A = np.array([[0.0, 1.0, 0.0, 0.0],
                  [0.0, -0.05, 1.2, 0.0],
                  [0.0, 1.0, -0.4, 0.0],
                  [1.0, 0.0, 0.0, 0.0]])
    B = np.array([[0.0], [-2.5], [-0.03], [0.0]])
    return System("Augmented Pitch Design Model", A, B, np.eye(4), np.zeros((4, 1)),
                  states=["theta", "q", "alpha", "theta-int"])


def test_pitch_design_vs_control_lqr():
    plant = pitch_plant()
    Qc = Matrix("Qc4", "Pitch State Weight Matrix Qc (4x4)", np.diag([1e-3, 1e-3, 1e-4, 1e-4]))
    Rc = Matrix("Rc", "Pitch Control Weight Matrix Rc", [[40.0]])
    res = lqr_design(dataset(), plant, Qc, Rc)
    K = res.gain
    Kref, Pref, Eref = control.lqr(plant.A, plant.B, Qc.values, Rc.values, method="scipy")
    np.testing.assert_allclose(K.values, Kref, rtol=1e-8)
    np.testing.assert_allclose(res.P, Pref, rtol=1e-8)
    np.testing.assert_allclose(np.sort_complex(res.eigenvalues), np.sort_complex(Eref),
                               rtol=1e-8)
    assert K.name == "Kq_t20" and K.title == "Pitch LQR State-Feedback Controller"
    assert K.shape == (1, 4)
    assert res.riccati_residual < 1e-10
    assert np.all(res.eigenvalues.real < 0)
    assert res.criterion == "output"


def test_scalar_closed_form():
    # x' = a x + b u, J = int(q x^2 + r u^2): p = r (a + sqrt(a^2 + b^2 q / r)) / b^2, k = b p / r
    a, b, q, r = 0.7, 2.0, 3.0, 0.5
    plant = System("s", [[a]], [[b]], [[1.0]], [[0.0]])
    res = lqr_design(dataset(), plant, Matrix("Q", "q", [[q]]), Matrix("R", "r", [[r]]))
    K = res.gain
    p = r * (a + np.sqrt(a * a + b * b * q / r)) / b ** 2
    assert K.values[0, 0] == pytest.approx(b * p / r, rel=1e-12)
    assert res.eigenvalues[0].real == pytest.approx(-np.sqrt(a * a + b * b * q / r),
                                                        rel=1e-12)


def test_output_weight_with_d_cross_term_vs_control_lqr_with_n():
    rng = np.random.default_rng(3)
    n, m, p = 4, 2, 3
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    D = rng.normal(size=(p, m))
    plant = System("P", A, B, C, D)
    W = rng.normal(size=(p, p))
    Qc = W @ W.T + 0.1 * np.eye(p)
    Rc = np.diag([0.5, 2.0])
    res = lqr_design(dataset(), plant, Matrix("Qc", "q", Qc), Matrix("Rc", "r", Rc))
    K = res.gain
    Q, R = C.T @ Qc @ C, Rc + D.T @ Qc @ D
    Kref, _, _ = control.lqr(A, B, (Q + Q.T) / 2, (R + R.T) / 2, C.T @ Qc @ D,
                             method="scipy")
    np.testing.assert_allclose(K.values, Kref, rtol=1e-8)
    np.testing.assert_allclose(res.N, C.T @ Qc @ D)
    assert res.riccati_residual < 1e-10


def test_state_criterion():
    plant = System("P", [[0.0, 1.0], [2.0, -1.0]], [[0.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    Q = np.diag([2.0, 1.0])
    res = lqr_design(dataset(criterion="Criteria Optimization is the State Vector"),
                         plant, Matrix("Qx", "q", Q), Matrix("R", "r", [[1.0]]))
    K = res.gain
    Kref, _, _ = control.lqr(plant.A, plant.B, Q, [[1.0]], method="scipy")
    np.testing.assert_allclose(K.values, Kref, rtol=1e-9)
    assert res.criterion == "state"


def test_not_stabilizable_names_the_mode():
    # second state is unstable (+0.5) and not reachable from u
    plant = System("Bad Plant", [[-1.0, 0.0], [0.0, 0.5]], [[1.0], [0.0]], np.eye(2),
                   np.zeros((2, 1)), states=["good", "runaway"])
    with pytest.raises(FlixpyError) as e:
        lqr_design(dataset(), plant, Matrix("Qc4", "q", np.eye(2)), Matrix("Rc", "r", [[1.0]]))
    msg = str(e.value)
    assert msg.startswith("Design_T20.Inp:163: LQR design 'Pitch LQR Control Design': "
                          "plant 'Bad Plant' is not stabilizable")
    assert "s = 0.5" in msg and "'runaway'" in msg and "PBH" in msg


def test_unweighted_integrator_is_reported():
    # integrator mode not seen by the cost: Hamiltonian has eigenvalues at 0
    plant = System("Int", [[0.0, 0.0], [1.0, -1.0]], [[1.0], [0.0]], [[0.0, 1.0], [0.0, 0.0]],
                   np.zeros((2, 1)), states=["int", "x"])
    # C picks only x; the mode s=0 is observable through x -> fine
    lqr_design(dataset(), plant, Matrix("Qc4", "q", np.eye(2)), Matrix("Rc", "r", [[1.0]]))
    plant = System("Int", [[0.0]], [[1.0]], [[0.0]], [[0.0]], states=["int"])
    with pytest.raises(FlixpyError, match=r"mode at s = 0 on the imaginary axis.*'int'"):
        lqr_design(dataset(), plant, Matrix("Qc4", "q", [[1.0]]), Matrix("Rc", "r", [[1.0]]))


@pytest.mark.parametrize("Q, R, line, text", [
    (np.eye(3), [[1.0]], 165, "state penalty weight Qc4 is 3x3, expected 4x4"),
    (np.eye(4), np.eye(2), 166, "control penalty weight Rc is 2x2, expected 1x1"),
    (np.diag([1.0, 1.0, -1.0, 1.0]), [[1.0]], 165, "not positive semi-definite"),
    (np.eye(4), [[0.0]], 166, "not positive definite"),
    (np.triu(np.ones((4, 4))), [[1.0]], 165, "not symmetric"),
])
def test_weight_errors(Q, R, line, text):
    with pytest.raises(FlixpyError) as e:
        lqr_design(dataset(), pitch_plant(), Matrix("Qc4", "q", Q), Matrix("Rc", "r", R))
    assert e.value.line == line
    assert text in str(e.value)


def test_discrete_method_not_supported():
    with pytest.raises(FlixpyError, match="discrete LQR is not supported"):
        lqr_design(dataset(method="Discrete LQR Solution"), pitch_plant(),
                   Matrix("Qc4", "q", np.eye(4)), Matrix("Rc", "r", [[1.0]]))


def test_stiff_plant_with_a_slow_uncontrollable_stable_mode():
    """The plant checks classify eigenvalues each against its own error bound
    (flixpy.spectrum), not against ||A||: a slow, stable, uncontrollable mode
    (-0.05) beside a 1e8 rad/s one is stable, so the plant is stabilizable
    (a tolerance of 1e-9 ||A|| = 0.1 called it marginal and refused the design)."""
    A = np.diag([-0.05, -1e8, 1.0])
    B = np.array([[0.0], [1e8], [1.0]])
    plant = System("Stiff", A, B, np.eye(3), np.zeros((3, 1)), states=["slow", "fast", "unstable"])
    Q = np.eye(3)
    res = lqr_design(dataset(criterion="Criteria Optimization is the State Vector"),
                     plant, Matrix("Qx", "q", Q), Matrix("R", "r", [[1.0]]))
    Kref, _, Eref = control.lqr(A, B, Q, [[1.0]], method="scipy")
    np.testing.assert_allclose(res.gain.values, Kref, rtol=1e-6, atol=1e-12)
    assert np.all(res.eigenvalues.real < 0)
