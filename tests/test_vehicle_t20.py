"""T=20 s design vehicle: structure of the model and the seed's published LQR gains.

Seed (des_t20.m): Kq = [0.0262 0.3012 0.0196 0.0016];
Kpr = [[0.0158 0.1846 0.0009 -0.0011 0.0018 0.0000],
       [-0.0002 -0.0014 0.0612 0.4237 -0.0284 0.0016]].
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

from flixpy.programs.mixing import mixing_matrix
from flixpy.programs.vehicle import RIGID_OUTPUT_LABELS, build_vehicle

_spec = importlib.util.spec_from_file_location(
    "vehicle_cases", Path(__file__).parent / "data" / "vehicle" / "cases.py")
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)


@pytest.fixture(scope="module")
def design():
    v = cases.t20_vehicle()
    sysv = build_vehicle(v)
    tvc = mixing_matrix(v, cases.DIRECTIONS)
    return v, sysv, tvc


def _lqr(A, B, Q, R):
    P = sl.solve_continuous_are(A, B, Q, R)
    return np.linalg.solve(R, B.T @ P)


def test_design_model_shape_and_labels(design):
    _, s, tvc = design
    assert s.title == cases.T20_TITLE
    assert (s.n_states, s.n_inputs, s.n_outputs) == (8, 13, 11)
    assert s.outputs == RIGID_OUTPUT_LABELS
    assert s.inputs[0] == "Engine #1 Pitch Deflection dy-1 (rad)"
    assert s.inputs[11] == "Engine #6 Yaw Deflection dz-6 (rad)"
    assert s.inputs[12] == "Wind-Gust Velocity (ft/sec)"
    assert tvc.shape == (12, 3)


def test_design_model_is_statically_unstable_in_pitch(design):
    # aft CG: the pitch (theta, q, alpha) plant has a real pole in the right half-plane
    _, s, _ = design
    ip = [2, 3, 6]
    ev = np.linalg.eigvals(s.A[np.ix_(ip, ip)])
    assert np.max(ev.real) > 0.01


def test_pitch_lqr_gains_match_seed(design):
    _, s, tvc = design
    B = s.B[:, :12] @ tvc                      # Design Model with TVC (3 demand inputs)
    ip = [2, 3, 6]                             # Extract States: 3 4 7
    Ap, Bp = s.A[np.ix_(ip, ip)], B[ip][:, [1]]
    A = np.zeros((4, 4)); A[:3, :3] = Ap; A[3, 0] = 1.0      # + theta integral
    Bm = np.vstack([Bp, [[0.0]]])
    K = _lqr(A, Bm, np.diag([0.001, 0.001, 0.0001, 0.0001]), np.array([[40.0]]))[0]
    seed = np.array([0.0262, 0.3012, 0.0196, 0.0016])
    # 1 % per element; the last printed value 0.0016 carries a print rounding of
    # +-0.00005 (3.1 %), so it is compared at that rounding instead.
    np.testing.assert_allclose(K[:3], seed[:3], rtol=0.01)
    assert abs(K[3] - seed[3]) <= 0.00005 + 1e-12


def test_lateral_lqr_gains_match_seed_on_large_terms(design):
    _, s, tvc = design
    B = s.B[:, :12] @ tvc
    il = [0, 1, 4, 5, 7]                       # Extract States: 1 2 5 6 8
    Al, Bl = s.A[np.ix_(il, il)], B[il][:, [0, 2]]
    A = np.zeros((6, 6)); A[:5, :5] = Al; A[5, 2] = 1.0      # + psi integral
    Bm = np.vstack([Bl, [[0.0, 0.0]]])
    K = _lqr(A, Bm, np.diag([0.01, 0.1, 0.1, 0.1, 0.001, 0.0001]), 40.0 * np.eye(2))
    seed = np.array([[0.0158, 0.1846, 0.0009, -0.0011, 0.0018, 0.0000],
                     [-0.0002, -0.0014, 0.0612, 0.4237, -0.0284, 0.0016]])
    for i, j in [(0, 0), (0, 1), (1, 2), (1, 3), (1, 4)]:
        assert K[i, j] == pytest.approx(seed[i, j], rel=0.05), (i, j, K[i, j])
    # the psi-integral gain sqrt(0.0001/40) is structural; printed with 4 decimals
    assert abs(K[1, 5] - seed[1, 5]) <= 0.00005 + 1e-12
    # small cross terms: same sign and order of magnitude only (see docs/equations.md §16)
    for i, j in [(0, 2), (0, 4), (1, 1)]:
        assert np.sign(K[i, j]) == np.sign(seed[i, j]) and abs(K[i, j]) < 0.01


def test_tvc_demand_gives_unit_pitch_acceleration(design):
    v, s, tvc = design
    B = s.B[:, :12] @ tvc
    np.testing.assert_allclose(B[[1, 3, 5]], np.eye(3), atol=1e-10)
    # the alpha coupling of a pitch demand: side force of the engines that make 1 rad/s^2,
    # F_z = Iyy / lever (closed form, lever = gimbal-to-CG distance 36.5 ft; ~0.2 % from the
    # axial-force lever of the -5 deg mount through the 0.22 ft CG offset)
    bz = v.inertia_slugft2[1] / (v.mass_slug * v.velocity_ftps * 36.5) * np.cos(0.64 * np.pi / 180)
    assert B[6, 1] == pytest.approx(bz, rel=0.005)


def test_pitch_plane_coefficients_closed_form(design):
    v, s, _ = design
    d = 180.0 / np.pi
    qS = v.qbar_psf * v.sref_ft2
    Ma = qS * (v.cbar_ft * -0.0063 - (v.mrc_ft[0] - v.cg_ft[0]) * -0.0547) * d / v.inertia_slugft2[1]
    assert s.A[3, 6] == pytest.approx(Ma, rel=2e-3)      # small Ca_alf * dz term
    th, a0 = 89.8 * np.pi / 180, 0.64 * np.pi / 180
    assert s.A[6, 2] == pytest.approx(-v.gravity_ftps2 * np.sin(th - a0) / v.velocity_ftps, rel=1e-9)
    Za = qS * -0.0547 * d / (v.mass_slug * v.velocity_ftps) - v.vdot_ftps2 / v.velocity_ftps
    assert s.A[6, 6] == pytest.approx(Za, rel=2e-3)
    assert s.A[6, 3] == pytest.approx(1.0)
