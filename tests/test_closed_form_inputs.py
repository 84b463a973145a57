"""Closed-form vehicle cases written as small input files and run through the
whole pipeline (parser, batch, vehicle and mixing programs, systems file).

Each file is in tests/data/closed_form/; the expected values are computed
here from textbook formulas, not taken from flixpy."""

import shutil
from pathlib import Path

import numpy as np
import pytest

import flixpy
from flixpy.runner import run_file

DATA = Path(__file__).parent / "data" / "closed_form"
D = 180.0 / np.pi


def run(tmp_path, name):
    src = DATA / name
    shutil.copy(src, tmp_path / name)
    run_file(tmp_path / name, log=lambda m: None)
    return flixpy.open_systems((tmp_path / name).with_suffix(".h5"))


def test_aero_only_pitch_instability(tmp_path):
    # q' = M_alpha alpha, alpha' = q (no normal force, no gravity):  s = +-sqrt(M_alpha)
    sf = run(tmp_path, "aero_pitch.Inp")
    s = sf.system("Aero Pitch Vehicle")
    q, S, c, Cma, Iyy = 200.0, 100.0, 10.0, 0.002, 2.0e5
    Ma = q * S * c * Cma * D / Iyy
    ev = np.linalg.eigvals(s.A[np.ix_([2, 3, 6], [2, 3, 6])])
    np.testing.assert_allclose(np.sort(ev.real), [-np.sqrt(Ma), 0.0, np.sqrt(Ma)], atol=1e-12)
    assert np.max(s.eigenvalues().real) == pytest.approx(np.sqrt(Ma), rel=1e-12)


def test_tvc_moment_arm_and_mixing(tmp_path):
    # one engine 20 ft behind the CG, 1e4 lb: |q-dot| per rad of pitch deflection = T l / Iyy;
    # the mixing matrix must make the pitch demand give q-dot = 1 exactly.
    sf = run(tmp_path, "tvc_arm.Inp")
    v = sf.system("TVC Arm Vehicle")
    assert abs(v.B[3, 0]) == pytest.approx(1e4 * 20.0 / 2.0e5, rel=1e-12)
    assert abs(v.B[5, 1]) == pytest.approx(1e4 * 20.0 / 2.0e5, rel=1e-12)
    tvc = sf.matrix("TVC").values
    assert tvc.shape == (2, 2)
    rows = v.B[[3, 5]][:, :2] @ tvc                     # q-dot and r-dot rows times TVC
    np.testing.assert_allclose(rows, np.eye(2), atol=1e-12)
    plant = sf.system("TVC Arm Design Model")
    np.testing.assert_allclose(plant.B[[3, 5]], np.eye(2), atol=1e-12)


def test_slosh_mass_on_still_vehicle(tmp_path):
    # a slosh mass at the CG of a free vehicle with no aero, no engines: mu y'' + 2 z w y' + w^2 y = 0,
    # w = w1g sqrt(Ax/g), mu = 1 - ms/m (the vehicle mass includes the slosh mass)
    sf = run(tmp_path, "slosh.Inp")
    s = sf.system("Slosh Vehicle")
    ms, m, w1, zeta, ax, g = 250.0, 1000.0, 2.0, 0.02, 64.34, 32.17
    w = w1 * np.sqrt(ax / g)
    lam = np.roots([1.0 - ms / m, 2 * zeta * w, w ** 2])
    osc = [e for e in s.eigenvalues() if abs(e.imag) > 1e-6]
    assert len(osc) == 4
    for root in lam:
        assert min(abs(e - root) for e in osc) < 1e-9


def test_uncoupled_flex_mode(tmp_path):
    # mode shapes zero at every station: the mode keeps its frequency and damping
    sf = run(tmp_path, "flex.Inp")
    s = sf.system("Flex Vehicle")
    w, z = 25.0, 0.03
    expect = -z * w + 1j * w * np.sqrt(1 - z * z)
    assert min(abs(e - expect) for e in s.eigenvalues()) < 1e-10
    assert s.states[-2:] == ["Flex Mode 1 Displacement (eta-1)", "Flex Mode 1 Rate (eta_dot-1)"]


def test_gust_angle(tmp_path):
    # gust from azimuth 30 deg (from +y toward +z), elevation 60 deg: per ft/s of gust
    # alpha_w = sin(E) sin(A) / V0, beta_w = sin(E) cos(A) / V0, read by a vane at the CG
    sf = run(tmp_path, "gust.Inp")
    s = sf.system("Gust Vehicle")
    A, E, V0 = np.deg2rad(30.0), np.deg2rad(60.0), 500.0
    i_alpha = s.outputs.index("Alpha Sensed at Vane # 1 (radian)")
    i_beta = s.outputs.index("Beta Sensed at Vane # 1 (radian)")
    assert s.D[i_alpha, -1] == pytest.approx(np.sin(E) * np.sin(A) / V0, rel=1e-12)
    assert s.D[i_beta, -1] == pytest.approx(np.sin(E) * np.cos(A) / V0, rel=1e-12)
    # the gust acts exactly as the flow angles alpha_w, beta_w would
    np.testing.assert_allclose(s.B[:, -1], s.A[:, 6] * np.sin(E) * np.sin(A) / V0
                               + s.A[:, 7] * np.sin(E) * np.cos(A) / V0, atol=1e-14)
