"""Margins against closed forms, dense grids and python-control."""

import json
import math

import numpy as np
import pytest

from flixpy import FlixpyError, System
from flixpy.analysis.margins import loop_margins, margins
from flixpy.analysis.loops import loop_transfer

control = pytest.importorskip("control")


def tf_system(num, den, title="L"):
    s = control.ss(control.tf(num, den))
    return System(title, s.A, s.B, s.C, s.D)


def poly_eval(num, den, w):
    """Independent evaluation from the polynomials (fine for low order)."""
    s = 1j * w
    return np.polyval(num, s) / np.polyval(den, s)


def grid_crossings(l, w):
    """Frequencies of sign changes on a dense grid (midpoints) and the spacing."""
    gain = np.flatnonzero(np.diff(np.sign(np.log(np.abs(l)))) != 0)
    ph = np.flatnonzero((np.diff(np.sign(l.imag)) != 0) & (l.real[:-1] < 0))
    return w[gain], w[ph]


@pytest.mark.parametrize("K", [0.5, 2.0, 4.0])
def test_third_order_gain_margin_closed_form(K):
    # L = K / (s (s+1) (s+2)): phase -180 at w = sqrt(2), |L| = K/6
    m = margins(tf_system([K], [1, 3, 2, 0]))
    assert len(m.phase_crossovers) == 1
    p = m.phase_crossovers[0]
    assert p.frequency == pytest.approx(math.sqrt(2), rel=1e-12)
    assert p.gain_margin == pytest.approx(6 / K, rel=1e-10)
    assert m.gm_high_db == pytest.approx(20 * math.log10(6 / K), abs=1e-9)
    assert m.closed_loop_stable == (K < 6) and m.nyquist_consistent


@pytest.mark.parametrize("K", [0.3, 1.0, 10.0])
def test_second_order_phase_margin_closed_form(K):
    # L = K / (s (s+1)): wc^2 = (sqrt(1 + 4K^2) - 1)/2, PM = 90 - atan(wc)
    wc = math.sqrt((math.sqrt(1 + 4 * K * K) - 1) / 2)
    m = margins(tf_system([K], [1, 1, 0]))
    assert len(m.gain_crossovers) == 1 and not m.phase_crossovers
    g = m.gain_crossovers[0]
    assert g.frequency == pytest.approx(wc, rel=1e-12)
    assert g.phase_margin_deg == pytest.approx(90 - math.degrees(math.atan(wc)), abs=1e-9)


def conditionally_stable():
    # aero-unstable rigid body 1/(s^2 - 1.5), PI-D controller, 2nd-order actuator
    wa, za = 30.0, 0.5
    num = np.polymul(np.polymul([2.0, 1.0], [1.0, 0.4]), [4.0 * wa * wa])
    den = np.polymul(np.polymul([1.0, 0.0], [1.0, 0.0, -1.5]), [1.0, 2 * za * wa, wa * wa])
    return num, den


def test_conditionally_stable_low_and_high_gain_margins():
    num, den = conditionally_stable()
    L = tf_system(num, den)
    m = margins(L)
    kinds = [p.kind for p in m.phase_crossovers]
    assert "gain reduction" in kinds and "gain increase" in kinds
    assert m.gm_low_db < 0 < m.gm_high_db
    assert m.closed_loop_stable and m.open_loop_unstable == 1 and m.nyquist_consistent
    # independent check: scaling the loop gain by each margin puts a
    # closed-loop pole on the imaginary axis at the crossover frequency
    for p in m.phase_crossovers:
        Acl = L.A - p.gain_margin * (L.B @ L.C)
        ev = np.linalg.eigvals(Acl)
        k = np.argmin(np.abs(ev - 1j * p.frequency))
        assert abs(ev[k].real) < 1e-8 * max(1, p.frequency)
        assert abs(ev[k].imag - p.frequency) < 1e-8 * max(1, p.frequency)
    # dense 10^6-point polynomial evaluation shows the same crossings
    w = np.logspace(-3, 3, 1_000_000)
    gw, pw = grid_crossings(poly_eval(num, den, w), w)
    step = 10 ** (6 / 999_999)
    assert len(gw) == len(m.gain_crossovers) and len(pw) == len(m.phase_crossovers)
    for a, b in zip(gw, m.gain_crossovers):
        assert a <= b.frequency * step and b.frequency <= a * step * step
    for a, b in zip(pw, m.phase_crossovers):
        assert a <= b.frequency * step and b.frequency <= a * step * step


def test_refined_values_do_not_depend_on_grid():
    num, den = conditionally_stable()
    L = tf_system(num, den)
    a = margins(L)
    b = margins(L, np.logspace(-3, 3, 300))
    c = margins(L, np.geomspace(1e-3, 1e3, 7777))
    for other in (b, c):
        assert len(other.phase_crossovers) == len(a.phase_crossovers)
        for p, q in zip(a.phase_crossovers, other.phase_crossovers):
            assert q.frequency == pytest.approx(p.frequency, rel=1e-10)
            assert q.gain_margin_db == pytest.approx(p.gain_margin_db, abs=1e-9)
        for p, q in zip(a.gain_crossovers, other.gain_crossovers):
            assert q.phase_margin_deg == pytest.approx(p.phase_margin_deg, abs=1e-8)


def test_against_control_stability_margins():
    num, den = conditionally_stable()
    for n_, d_ in [([2.0], [1, 3, 2, 0]), ([1.0, 2.0], [1, 2, 3, 1, 0]), (num, den)]:
        m = margins(tf_system(n_, d_))
        gm, pm, sm, wpc, wgc, wms = control.stability_margins(control.tf(n_, d_), returnall=True)
        ours_pc = sorted(p.frequency for p in m.phase_crossovers if 0 < p.frequency < np.inf)
        theirs = sorted(x for x in np.atleast_1d(wpc) if 1e-3 < x < 1e3)
        np.testing.assert_allclose(ours_pc, theirs, rtol=1e-6)
        ours_gc = sorted(g.frequency for g in m.gain_crossovers)
        np.testing.assert_allclose(ours_gc, sorted(np.atleast_1d(wgc)), rtol=1e-6)
        assert m.vector_margin == pytest.approx(float(np.min(sm)), rel=1e-5)


def test_lightly_damped_peak_between_grid_points():
    # rigid loop times a flex mode w = 7.3 rad/s, zeta = 0.002 (peak above the
    # rigid response, still below 0 dB): coarse 60-point grid
    wf, zf = 7.3, 0.002
    num = np.polymul([0.02, 0.02], [1.0, 2 * 0.3 * wf, wf * wf])
    den = np.polymul([1.0, 0.0, 0.0], [1.0, 2 * zf * wf, wf * wf])
    L = tf_system(num, den)
    m = margins(L, np.logspace(-1, 2, 60))
    assert len(m.peaks) == 1
    pk = m.peaks[0]
    assert pk.mode_frequency == pytest.approx(wf, rel=1e-9)
    assert pk.mode_damping == pytest.approx(zf, rel=1e-6)
    # reference: dense polynomial evaluation around the mode
    w = np.linspace(wf * 0.98, wf * 1.02, 2_000_001)
    mag = np.abs(poly_eval(num, den, w))
    k = np.argmax(mag)
    assert pk.frequency == pytest.approx(w[k], abs=2 * (w[1] - w[0]))
    assert pk.magnitude_db == pytest.approx(20 * np.log10(mag[k]), abs=1e-6)
    assert pk.magnitude_db >= 20 * np.log10(mag[k]) - 1e-9
    assert pk.kind == "gain stabilized" and pk.gain_margin_db == pytest.approx(-pk.magnitude_db)


def test_disk_margin_formula_and_control():
    num, den = [2.0], [1, 3, 2, 0]
    m = margins(tf_system(num, den))
    w = np.logspace(-3, 3, 1_000_000)
    l = poly_eval(num, den, w)
    alpha = 2 / np.max(np.abs((1 - l) / (1 + l)))
    assert m.disk.alpha == pytest.approx(alpha, rel=1e-6)
    assert m.disk.alpha <= alpha * (1 + 1e-12)          # refined max >= grid max
    dm, dgm, dpm = control.disk_margins(control.tf(num, den), w[::50])
    assert m.disk.alpha == pytest.approx(dm, rel=1e-4)
    assert m.disk.phase_deg == pytest.approx(dpm, rel=1e-4)
    assert m.disk.gain_high_db == pytest.approx(dgm, rel=1e-4)
    assert m.disk.gain_high == pytest.approx((2 + alpha) / (2 - alpha), rel=1e-5)


def test_unstable_closed_loop_reported():
    m = margins(tf_system([10.0], [1, 3, 2, 0]))     # K = 10 > 6
    assert not m.closed_loop_stable and m.closed_loop_unstable == 2
    assert m.nyquist_unstable == 2 and m.nyquist_consistent
    assert m.gm_low_db < 0 and m.gm_high_db is None and m.disk.alpha == 0.0


def test_dc_phase_crossover_of_pd_loop():
    # aero-unstable 1/(s^2 - 1) with PD 3 (1 + 0.5 s): L(0) = -3 -> GM 1/3 at w = 0
    m = margins(tf_system([1.5, 3.0], [1, 0, -1]))
    p = m.phase_crossovers[0]
    assert p.frequency == 0.0 and p.gain_margin == pytest.approx(1 / 3, rel=1e-12)
    assert p.kind == "gain reduction" and m.closed_loop_stable and m.nyquist_consistent


def test_report_formats():
    num, den = conditionally_stable()
    m = margins(tf_system(num, den, "pitch loop"))
    d = m.to_dict()
    text = json.dumps(d, allow_nan=False)
    assert "phase_crossovers" in text and d["closed_loop_stable"] is True
    t = m.table()
    assert "pitch loop" in t and "Phase crossovers" in t and "Disk margin" in t


def test_loop_margins_three_loops():
    rng = np.random.default_rng(3)
    n = 9
    A = rng.standard_normal((n, n)) / 3 - 2 * np.eye(n)
    sysm = System("Open-Loop", A, rng.standard_normal((n, 3)), rng.standard_normal((3, n)),
                  np.zeros((3, 3)), inputs=["Roll", "Pitch", "Yaw"])
    a = loop_margins(sysm, "pitch")
    b = margins(loop_transfer(sysm, 2))
    assert a.loop == 2 and a.loop_name == "Pitch" and a.closure_sign == 1
    assert [g.frequency for g in a.gain_crossovers] == [g.frequency for g in b.gain_crossovers]
    # closed-loop eigenvalues equal those of the full +I closure
    full = A + sysm.B @ sysm.C
    np.testing.assert_allclose(np.sort_complex(np.array(a.closed_loop_eigenvalues)),
                               np.sort_complex(np.linalg.eigvals(full)), rtol=1e-9, atol=1e-10)


def test_margin_errors():
    two = System("two", -np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(FlixpyError, match="SISO"):
        margins(two)
    with pytest.raises(FlixpyError, match="positive"):
        margins(tf_system([1.0], [1.0, 1.0]), [0.0, 1.0])
