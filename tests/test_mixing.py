"""Mixing logic: the TVC matrix decouples the rigid-body angular accelerations."""

import copy
import importlib.util
from pathlib import Path

import numpy as np
import pytest

from flixpy.datasets import Engine
from flixpy.errors import FlixpyError
from flixpy.model import Matrix
from flixpy.programs.mixing import build_mixing, mixing_matrix
from flixpy.programs.vehicle import build_vehicle

_spec = importlib.util.spec_from_file_location(
    "vehicle_cases", Path(__file__).parent / "data" / "vehicle" / "cases.py")
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)


def _rigid(v):
    v = copy.deepcopy(v)
    v.twd, v.slosh, v.n_bending = False, [], 0
    return v


@pytest.mark.parametrize("make", [cases.t20_vehicle, cases.t82_vehicle])
def test_example_tvc_decouples(make):
    v = make()
    K = mixing_matrix(v, cases.DIRECTIONS)
    assert K.shape == (12, 3)
    s = build_vehicle(_rigid(v))
    resid = s.B[[1, 3, 5], :12] @ K - np.eye(3)
    assert np.abs(resid).max() < 1e-10
    # symmetric ring: the pitch demand uses the pitch gimbals only, mirror-symmetric
    # left/right, and on average Iyy / (sum T l cos Dy) per engine (nose-up = negative
    # deflection in our sign convention); the upper/lower engines differ by ~2 % because
    # the -5 deg mount gives an axial force component with a z lever arm.
    assert np.allclose(K[6:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(K[:6, 1], K[:6, 1][::-1], rtol=1e-12)
    lever = v.cg_ft[0] - v.engines[0].gimbal_ft[0]
    ref = v.inertia_slugft2[1] / (6 * v.engines[0].thrust_nominal_lb * lever * np.cos(np.deg2rad(5)))
    assert -K[:6, 1].mean() == pytest.approx(ref, rel=0.01)


def _asym_vehicle():
    v = cases.t20_vehicle()
    v = copy.deepcopy(v)
    v.engines = v.engines[:4]
    lim = [(10.0, 10.0), (4.0, 8.0), (6.0, 2.0), (10.0, 5.0)]
    for e, (ly, lz), dx, T in zip(v.engines, lim, [0.0, 3.0, -2.0, 1.0], [4e5, 3e5, 5e5, 4.5e5]):
        e.max_pitch_deg, e.max_yaw_deg = ly, lz
        e.gimbal_ft = e.gimbal_ft + np.array([dx, 0.7, -0.4])
        e.thrust_nominal_lb = T
        e.mount_yaw_deg = 1.5
    v.engines.append(Engine("single", "Single_Gimbal", 2e5, 2e5, -3.0, 0.0, 7.0, 0.0,
                            50.0, 500.0, 3.0, np.array([-170.0, 0.0, 12.0])))
    v.inertia_slugft2 = np.array([0.392e7, 0.7976e8, 0.79e8, 1e5, -2e6, 3e5])
    return v


def test_asymmetric_layout_with_unequal_limits():
    v = _asym_vehicle()
    K = mixing_matrix(v, cases.DIRECTIONS)
    assert K.shape == (9, 3)                       # 5 pitch + 4 yaw deflection inputs
    s = build_vehicle(_rigid(v))
    assert np.abs(s.B[[1, 3, 5], :9] @ K - np.eye(3)).max() < 1e-10
    # independent check of the weighting: K minimizes sum (delta_i/delta_max_i)^2,
    # i.e. K = Dm pinv(Be Dm) with Dm = diag(delta_max)
    lim = np.deg2rad([10, 4, 6, 10, 7, 10, 8, 2, 5])
    Be = s.B[[1, 3, 5], :9]
    K_ref = np.diag(lim) @ np.linalg.pinv(Be @ np.diag(lim))
    np.testing.assert_allclose(K, K_ref, rtol=1e-9, atol=1e-14)
    # and it differs from the unweighted pseudo-inverse (the weighting matters here)
    assert np.abs(K - np.linalg.pinv(Be)).max() > 1e-3 * np.abs(K).max()


def test_column_order_follows_directions():
    v = cases.t20_vehicle()
    K = mixing_matrix(v, cases.DIRECTIONS)
    K2 = mixing_matrix(v, [cases.DIRECTIONS[2], cases.DIRECTIONS[0]])
    np.testing.assert_allclose(K2, K[:, [2, 0]], atol=1e-14)


def test_build_mixing_returns_named_matrix():
    v = cases.t20_vehicle()
    ds = cases.mixing_dataset()
    M = build_mixing(ds, v)
    assert isinstance(M, Matrix)
    assert (M.name, M.title, M.shape) == ("TVC", ds.title, (12, 3))


def test_unknown_direction_lists_known_codes():
    v = cases.t20_vehicle()
    ds = cases.mixing_dataset()
    ds.directions = [("W-dot", "nonsense")]
    with pytest.raises(FlixpyError, match="P-dot, Q-dot, R-dot") as info:
        build_mixing(ds, v)
    assert info.value.kind == "mixing logic" and info.value.line == ds.directions_line == 90
    with pytest.raises(FlixpyError, match="unknown control direction"):
        mixing_matrix(v, ["X-dot"])


def test_uncontrollable_direction_is_reported():
    v = copy.deepcopy(cases.t20_vehicle())
    for e in v.engines:                               # all engines on the x axis: no roll
        e.gimbal_ft = np.array([-173.5, 0.0, 0.22])
    with pytest.raises(FlixpyError, match="cannot be decoupled"):
        mixing_matrix(v, cases.DIRECTIONS)
