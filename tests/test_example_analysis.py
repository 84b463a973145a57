"""Analysis of the example's T82 (Max-Q) models, checked independently.

The loop-at-a-time response is recomputed here with plain numpy: the 3x3
open-loop response G(jw) by a dense solve at each frequency, the other two
loops closed through +I (as the example's closed loop does):
T_kk = G_kk + G_ko (I - G_oo)^-1 G_ok, and L = -T_kk for the negative-feedback
margins.  flixpy's margins must agree with it at every crossing it reports,
and every crossing the dense grid shows must be among them."""

import shutil

import numpy as np
import pytest

import flixpy
from flixpy.analysis.margins import loop_margins
from flixpy.runner import run_file

from conftest import T82_INP

OPEN = "Open-Loop System at T=82 sec"
CLOSED = "Closed-Loop Simulation System at T=82 sec"


@pytest.fixture(scope="module")
def t82(tmp_path_factory):
    d = tmp_path_factory.mktemp("t82")
    shutil.copy(T82_INP, d / T82_INP.name)
    run_file(d / T82_INP.name, log=lambda m: None)
    return flixpy.open_systems(d / "Space_Plane_T82.h5")


def loop_response_dense(sys, k, omega):
    """-T_kk(jw) with numpy only (no flixpy analysis code)."""
    n = sys.n_states
    out = np.empty(len(omega), dtype=complex)
    o = [j for j in range(sys.n_inputs) if j != k]
    for i, w in enumerate(omega):
        G = sys.C @ np.linalg.solve(1j * w * np.eye(n) - sys.A, sys.B) + sys.D
        T = G[k, k] + G[k, o] @ np.linalg.solve(np.eye(len(o)) - G[np.ix_(o, o)], G[o, k])
        out[i] = -T
    return out


@pytest.mark.parametrize("loop", [1, 2])        # pitch and yaw, 0-based
def test_margins_agree_with_dense_numpy(t82, loop):
    sys = t82.system(OPEN)
    m = loop_margins(sys, loop + 1)
    assert m.closed_loop_stable
    # every reported crossing, evaluated independently
    wg = np.array([g.frequency for g in m.gain_crossovers])
    if len(wg):
        Lg = loop_response_dense(sys, loop, wg)
        np.testing.assert_allclose(np.abs(Lg), 1.0, rtol=1e-6)
        pm = np.degrees(np.angle(Lg)) + 180.0
        pm = (pm + 180.0) % 360.0 - 180.0
        np.testing.assert_allclose(pm, [g.phase_margin_deg for g in m.gain_crossovers], atol=1e-4)
    finite = [p for p in m.phase_crossovers if 0 < p.frequency < np.inf]
    if finite:
        Lp = loop_response_dense(sys, loop, np.array([p.frequency for p in finite]))
        assert np.all(Lp.real < 0)
        np.testing.assert_allclose(np.abs(Lp.imag) / np.abs(Lp), 0.0, atol=1e-6)
        np.testing.assert_allclose(-20 * np.log10(np.abs(Lp)), [p.gain_margin_db for p in finite],
                                   atol=1e-5)
    # every gain crossover a dense grid sees lies in a reported one's grid interval
    w = np.logspace(-3, 3, 6000)
    L = loop_response_dense(sys, loop, w)
    s = np.sign(np.log(np.abs(L)))
    for i in np.flatnonzero(s[:-1] != s[1:]):
        assert np.any((wg >= w[i]) & (wg <= w[i + 1])), (w[i], w[i + 1])


def test_slosh_and_tail_wags_dog_show_in_pitch_and_yaw(t82):
    """Seed: slosh near 3 rad/s and the TWD zero near 40 rad/s in the pitch and yaw responses."""
    sys = t82.system(OPEN)
    for loop in (1, 2):
        m = loop_margins(sys, loop + 1)
        slosh = [p for p in m.peaks if 2.5 <= p.frequency <= 3.7]
        assert slosh, f"no slosh peak in loop {loop + 1}: {[p.frequency for p in m.peaks]}"
        # the TWD zero: a deep notch of |L| between 36 and 46 rad/s
        w = np.linspace(30.0, 50.0, 801)
        mag = np.abs(loop_response_dense(sys, loop, w))
        i = int(np.argmin(mag))
        assert 36.0 <= w[i] <= 46.0 and mag[i] < 0.05 * np.median(mag), (w[i], mag[i])


def test_vehicle_statically_unstable_and_closed_loop_stable(t82):
    vehicle = t82.system("Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex")
    ip = [2, 3, 6]                                   # theta, q, alpha: rigid pitch block
    assert np.max(np.linalg.eigvals(vehicle.A[np.ix_(ip, ip)]).real) > 0.1
    ev = t82.system(CLOSED).eigenvalues()
    assert np.max(ev.real) < 0
