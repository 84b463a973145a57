"""Tests of flixpy.programs.actuator (hydraulic type-B nozzle actuator)."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as npp

from flixpy.datasets import HydraulicActuatorB
from flixpy.errors import FlixpyError
from flixpy.programs.actuator import hydraulic_type_b

SEED = dict(Kav=1.5, Kact=90.0, Kt=0.35e7, R=2.48, Ie=690.0, Be=16500.0, Kb=27160.0,
            Kl=0.35e7, Tc=0.1266, Kdpf=0.2e-6, Kfb=0.403)
S_POINTS = np.array([0.5j, 5j, 30j, 88j, 120j, 400j, 2 + 50j])


def dataset(**kw):
    d = dict(title="TVC Actuator", file="Space_Plane_T82.Inp", line=25, **SEED)
    d.update(kw)
    return HydraulicActuatorB(**d)


def freq(sys, s):
    return sys.C @ np.linalg.solve(s * np.eye(sys.n_states) - sys.A, sys.B) + sys.D


def keq(p):
    return p["Kt"] * p["Kl"] / (p["Kt"] + p["Kl"])


def laplace_polys(p):
    """The 2x2 Laplace-domain equations in (X_p, Delta), built by hand with
    polynomials in s (ascending coefficients):

        P11 X + P12 Delta = Kact Kav (1 + Tc s) Dc
        P21 X + P22 Delta = T_L
    """
    K = keq(p)
    one_tc = np.array([1.0, p["Tc"]])
    s = np.array([0.0, 1.0])
    P11 = npp.polyadd(npp.polyadd(npp.polymul(s, one_tc), p["Kact"] * p["Kav"] * p["Kfb"] * one_tc),
                      p["Kact"] * p["Kdpf"] * K * p["Tc"] * s)
    P12 = -p["Kact"] * p["Kdpf"] * K * p["Tc"] * p["R"] * s
    P21 = np.array([-p["R"] * K])
    P22 = np.array([p["Kb"] + K * p["R"] ** 2, p["Be"], p["Ie"]])
    Nc = p["Kact"] * p["Kav"] * one_tc
    return P11, P12, P21, P22, Nc


def test_structure_and_labels():
    sys = hydraulic_type_b(dataset())
    assert (sys.n_states, sys.n_inputs, sys.n_outputs) == (4, 2, 3)
    assert sys.inputs == ["Nozzle deflection command (rad)", "Load torque (ft-lb)"]
    assert sys.outputs[2] == "Nozzle deflection acceleration (rad/sec^2)"
    assert sys.title == "TVC Actuator"
    # acceleration output has the direct load-torque term 1/Ie (the algebraic loop)
    np.testing.assert_allclose(sys.D, [[0, 0], [0, 0], [0, 1 / 690.0]])


def test_dc_gain_and_compliance_from_static_equations():
    sys = hydraulic_type_b(dataset())
    G0 = sys.C @ np.linalg.solve(-sys.A, sys.B) + sys.D
    # static: x_p' = 0 and DPF state settled -> e = 0 -> x_p = dc / Kfb;
    # Kb d = R Keq (x_p - R d) + T_L
    K = keq(SEED)
    stiff = SEED["Kb"] + K * SEED["R"] ** 2
    assert G0[0, 0] == pytest.approx(SEED["R"] * K / SEED["Kfb"] / stiff, rel=1e-10)
    assert G0[0, 0] == pytest.approx(0.998, abs=1e-3)
    assert G0[0, 1] == pytest.approx(1.0 / stiff, rel=1e-10)          # rad per ft-lb
    np.testing.assert_allclose(G0[1:, 0], 0.0, atol=1e-9)    # rate, accel vanish at DC
    np.testing.assert_allclose(G0[1:, 1], 0.0, atol=1e-15)


def test_eigenvalues_vs_characteristic_polynomial():
    sys = hydraulic_type_b(dataset())
    P11, P12, P21, P22, _ = laplace_polys(SEED)
    char = npp.polysub(npp.polymul(P11, P22), npp.polymul(P12, P21))
    assert len(char) == 5
    roots = npp.polyroots(char)
    np.testing.assert_allclose(np.sort_complex(sys.eigenvalues()), np.sort_complex(roots),
                               rtol=1e-9)
    # the numbers of the research notes (our model's, not Flixan's)
    ev = np.sort_complex(sys.eigenvalues())
    np.testing.assert_allclose(ev, [-58.69, -25.55 - 117.43j, -25.55 + 117.43j, -7.929],
                               rtol=1e-3)
    # monic characteristic polynomial equals det(sI - A)
    np.testing.assert_allclose(np.poly(sys.A), char[::-1] / char[-1], rtol=1e-8)


def test_frequency_response_vs_laplace_solution():
    sys = hydraulic_type_b(dataset())
    P11, P12, P21, P22, Nc = laplace_polys(SEED)
    for s in S_POINTS:
        M = np.array([[npp.polyval(s, P11), npp.polyval(s, P12)],
                      [npp.polyval(s, P21), npp.polyval(s, P22)]])
        rhs = np.array([[npp.polyval(s, Nc), 0.0], [0.0, 1.0]])
        X = np.linalg.solve(M, rhs)               # rows: x_p, delta; cols: dc, T_L
        H = freq(sys, s)
        np.testing.assert_allclose(H[0], X[1], rtol=1e-9)
        np.testing.assert_allclose(H[1], s * X[1], rtol=1e-9)
        np.testing.assert_allclose(H[2], s * s * X[1], rtol=1e-9)     # accel = s^2 * defl


def test_bandwidth_is_sensible():
    sys = hydraulic_type_b(dataset())
    w = np.logspace(0, 3, 3000)
    mag = np.array([abs(freq(sys, 1j * x)[0, 0]) for x in w])
    bw = w[np.argmax(mag < mag[0] / np.sqrt(2))]
    assert 80 < bw < 200                       # rad/s; ~136 with the seed data
    assert 20 * np.log10(mag.max() / mag[0]) < 3.0    # DPF keeps the peak small


def test_no_dpf_gives_third_order():
    sys = hydraulic_type_b(dataset(Kdpf=0.0))
    assert sys.n_states == 3
    p = dict(SEED, Kdpf=0.0)
    P11, P12, P21, P22, _ = laplace_polys(p)
    # without DPF, (1 + Tc s) is a common factor of the char polynomial
    char = npp.polymul(npp.polydiv(P11, [1.0, p["Tc"]])[0], P22) - 0
    char = npp.polysub(char, npp.polymul(P12, P21))
    np.testing.assert_allclose(np.sort_complex(sys.eigenvalues()),
                               np.sort_complex(npp.polyroots(char)), rtol=1e-9)


def test_first_order_compensator():
    # C(s) = (0.1 s + 1) / (0.05 s + 1), coefficients numerator then denominator
    sys = hydraulic_type_b(dataset(compensator_order=1,
                                   compensator_coefficients=[0.1, 1.0, 0.05, 1.0]))
    base = hydraulic_type_b(dataset())
    assert sys.n_states == 5
    assert sys.states[-1] == "Compensator state 1"
    for s in S_POINTS:
        c = (0.1 * s + 1) / (0.05 * s + 1)
        np.testing.assert_allclose(freq(sys, s)[:, 0], c * freq(base, s)[:, 0], rtol=1e-9)
        np.testing.assert_allclose(freq(sys, s)[:, 1], freq(base, s)[:, 1], rtol=1e-9)


@pytest.mark.parametrize("kw, text", [
    (dict(Ie=0.0), "Ie = 0 must be > 0"),
    (dict(Kt=-1.0), "Kt = -1 must be > 0"),
    (dict(Tc=-0.1), "Tc = -0.1 must be >= 0"),
    (dict(compensator_order=3), "order 3 not supported"),
    (dict(compensator_order=2, compensator_coefficients=[1.0, 2.0]), "needs 6 coefficients"),
    (dict(compensator_order=1, compensator_coefficients=[1.0, 0.0, 0.0, 1.0]),
     "leading denominator coefficient is zero"),
    (dict(actuator_type="ELECTRIC TYPE A"), "not supported"),
])
def test_errors(kw, text):
    with pytest.raises(FlixpyError) as e:
        hydraulic_type_b(dataset(**kw))
    assert text in str(e.value)
    assert str(e.value).startswith("Space_Plane_T82.Inp:25: actuator 'TVC Actuator': ")
