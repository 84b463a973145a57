"""T=82 s (Max-Q) analysis vehicle: TWD, slosh, flex, sensors (seed: TWD zero
"at 40 rad/sec", slosh "at around 3 rad/sec", statically unstable)."""

import copy
import importlib.util
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl

from flixpy.errors import FlixpyError
from flixpy.physics.slosh import scaled_frequency
from flixpy.physics.twd import twd_zero
from flixpy.programs.vehicle import RIGID_OUTPUT_LABELS, build_vehicle

_spec = importlib.util.spec_from_file_location(
    "vehicle_cases", Path(__file__).parent / "data" / "vehicle" / "cases.py")
cases = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(cases)

SEED_OUTPUTS_12_18 = [
    "Rate-Gyro # 1, Roll Rate (Body) (rad/sec)", "Rate-Gyro # 2, Pitch Rate (Body) (rad/sec)",
    "Rate-Gyro # 3, Yaw Rate (Body) (rad/sec)",
    "Accelerom # 1, (along Y), (ft/sec^2) Translat. Accelerat.",
    "Accelerom # 2, (along Z), (ft/sec^2) Translat. Accelerat.",
    "Alpha Sensed at Vane # 1 (radian)", "Beta Sensed at Vane # 1 (radian)"]


@pytest.fixture(scope="module")
def t82():
    v, md = cases.t82_vehicle(), cases.t82_modal()
    return v, md, build_vehicle(v, md)


def _zeros_with_gimbal(s, out, defl, accel):
    """Transmission zeros of output ``out`` when the inputs ``defl`` move together and the
    TWD inputs ``accel`` receive their second derivative (delta_ddot = s^2 delta)."""
    n = s.n_states
    bd, bdd = s.B[:, defl].sum(1), s.B[:, accel].sum(1)
    dd, ddd = s.D[out, defl].sum(), s.D[out, accel].sum()
    A = np.zeros((n + 2, n + 2)); A[:n, :n] = s.A; A[:n, n] = bd; A[n, n + 1] = 1.0
    B = np.zeros((n + 2, 1)); B[:n, 0] = bdd; B[n + 1, 0] = 1.0
    C = np.zeros((1, n + 2)); C[0, :n] = s.C[out]; C[0, n] = dd
    M = np.block([[A, B], [C, np.array([[ddd]])]])
    N = np.zeros_like(M); N[:n + 2, :n + 2] = np.eye(n + 2)
    z = sl.eig(M, N, right=False)
    return z[np.isfinite(z)]


def test_io_counts_and_labels(t82):
    v, _, s = t82
    assert s.title == cases.T82_TITLE
    assert s.n_inputs == 25 and s.n_outputs == 30
    assert s.n_states == 8 + 2 * 4 + 5 * 2
    assert s.inputs[24] == "Wind-Gust Velocity (ft/sec)"
    assert all("Pitch Gimbal Acceleration" in lab for lab in s.inputs[12:18])
    assert all("Yaw Gimbal Acceleration" in lab for lab in s.inputs[18:24])
    assert s.outputs[:11] == RIGID_OUTPUT_LABELS
    assert s.outputs[11:18] == SEED_OUTPUTS_12_18
    assert all("Pitch Load-Torque" in lab for lab in s.outputs[18:24])
    assert all("Yaw Load-Torque" in lab for lab in s.outputs[24:30])


def test_twd_zero_near_40_rad_s(t82):
    v, _, s = t82
    # closed form (single engine plane): sqrt(T l / (I_e + m_e l_e l))
    e = v.engines[0]
    lever = v.cg_ft[0] - e.gimbal_ft[0]
    w_cf = twd_zero(e.thrust_nominal_lb, lever, e.mass_slug, e.inertia_slugft2, e.arm_ft)
    assert w_cf == pytest.approx(40.0, abs=3.0)
    # q-dot per rad / per rad/s^2 of the rigid model: the zero of M(s) = b_d + b_dd s^2
    vr = copy.deepcopy(v); vr.slosh = []; vr.n_bending = 0; vr.qbar_psf = 0.0
    sr = build_vehicle(vr)
    bd, bdd = sr.B[3, :6].sum(), sr.B[3, 12:18].sum()
    assert np.sqrt(bd / bdd) == pytest.approx(w_cf, rel=0.01)
    # full model (aero, slosh, flex): pitch-rate response to the six pitch gimbals
    z = _zeros_with_gimbal(s, 3, list(range(6)), list(range(12, 18)))
    # the other zeros in this band sit next to flex poles (pole-zero pairs of modes 3, 4)
    zt = z[np.argmin(np.abs(np.abs(z) - w_cf))]
    assert abs(abs(zt.imag) - 40.0) <= 3.0 and abs(zt.real) < 0.05 * abs(zt), z
    # yaw plane too (seed: "the tail-wags-dog zero is at 40 (rad/sec)" in yaw)
    z = _zeros_with_gimbal(s, 5, list(range(6, 12)), list(range(18, 24)))
    zt = z[np.argmin(np.abs(np.abs(z) - w_cf))]
    assert abs(abs(zt.imag) - 40.0) <= 3.0 and abs(zt.real) < 0.05 * abs(zt), z


def test_slosh_modes_near_3_rad_s(t82):
    v, _, s = t82
    a = v.accel_ftps2[0]
    w = [scaled_frequency(sm.freq_y_1g_rps, a, v.gravity_ftps2) for sm in v.slosh]
    assert w[0] == pytest.approx(2.1 * np.sqrt(54.8 / 32.17))
    assert all(2.5 < x < 3.5 for x in w)
    ev = s.eigenvalues()
    slosh_like = ev[(ev.imag > 2.0) & (ev.imag < 4.5)]
    assert len(slosh_like) == 4                       # LOX and LH2, y and z
    assert np.all(np.abs(slosh_like.imag - 3.0) < 0.5)


def test_statically_unstable_rigid_aero_plant(t82):
    v, _, _ = t82
    vr = copy.deepcopy(v); vr.slosh = []; vr.n_bending = 0; vr.twd = False
    s = build_vehicle(vr)
    ip = [2, 3, 6]
    ev = np.linalg.eigvals(s.A[np.ix_(ip, ip)])
    real_pos = ev[(np.abs(ev.imag) < 1e-9) & (ev.real > 0)]
    assert real_pos.size >= 1
    # dominated by sqrt(M_alpha) with M_alpha from the aft CG (MRC 15.83 ft ahead of it)
    d = 180 / np.pi
    Ma = (v.qbar_psf * v.sref_ft2 * (v.cbar_ft * -0.0063 - (v.mrc_ft[0] - v.cg_ft[0]) * -0.0588)
          * d / v.inertia_slugft2[1])
    assert real_pos.max() == pytest.approx(np.sqrt(Ma), rel=0.15)


def test_flex_modes_present_and_stable(t82):
    _, md, s = t82
    ev = s.eigenvalues()
    assert np.all(ev[np.abs(ev.imag) > 5].real < 0)
    for mode in md.modes:
        assert np.min(np.abs(np.abs(ev.imag) - mode.freq_rps)) < 0.1 * mode.freq_rps


def test_load_torque_closed_form(t82):
    # Rigid vehicle, engine 1 pitch gimbal acceleration dd, everything else at rest.
    # The nozzle reaction turns the vehicle (and rolls it, engine 1 is at y = 5.4 ft): w_dot_y = -(I_e + m_e l_e l) dd / Iyy, and the
    # gimbal point accelerates a_z = -m_e l_e dd / m + l w_dot_y.  The load torque entering
    # I_e dd + B_e d + K_b d = R F + T_L is T_L = -I_e w_dot_y - m_e l_e a_z (> 0: the
    # vehicle's recoil helps the nozzle).  Mount angle and the z offset of engine 1 are
    # neglected in this closed form, hence 5 %.
    v, _, _ = t82
    vr = copy.deepcopy(v); vr.slosh = []; vr.n_bending = 0
    s = build_vehicle(vr)
    e = v.engines[0]
    lev = v.cg_ft[0] - e.gimbal_ft[0]
    ml = e.mass_slug * e.arm_ft
    wdot = -(e.inertia_slugft2 + ml * lev) / v.inertia_slugft2[1]
    rho_y = e.gimbal_ft[1] - v.cg_ft[1]          # engine 1 is off the roll axis:
    pdot = -rho_y * ml / v.inertia_slugft2[0]       # roll reaction of the side force
    az = -ml / v.mass_slug + lev * wdot + rho_y * pdot
    expected = -e.inertia_slugft2 * wdot - ml * az
    assert s.D[18, 12] == pytest.approx(expected, rel=0.05)
    assert s.D[18, 12] > 0
    # the pendulum stiffness term -m_e l_e A_x on the deflection input (no aero-free
    # motion coupling besides the thrust): compare with the TWD-pendulum option off
    s0 = build_vehicle(vr, twd_pendulum=False)
    pend = s.D[18, 0] - s0.D[18, 0]
    assert pend == pytest.approx(-ml * v.accel_ftps2[0], rel=0.05)


def test_missing_modal_location_is_reported(t82):
    v, md, _ = t82
    md2 = copy.deepcopy(md)
    del md2.modes[2].shapes["Vane No 1"]
    with pytest.raises(FlixpyError, match="Vane No 1"):
        build_vehicle(v, md2)
    with pytest.raises(FlixpyError, match="modal data"):
        build_vehicle(v, None)
