"""Margins against closed forms, dense grids, python-control and an
independent closed-loop gain sweep (tests/gain_sweep.py)."""

import json
import math

import numpy as np
import pytest

from flixpy import FlixpyError, System
from flixpy.analysis.margins import loop_margins, margins
from flixpy.analysis.loops import loop_transfer

import gain_sweep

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
    # the peak's height below 0 dB is an attenuation, not a gain margin
    assert pk.kind == "gain stabilized" and pk.attenuation_db == pytest.approx(-pk.magnitude_db)
    assert pk.mode_eigenvalue.imag == pytest.approx(wf * np.sqrt(1 - zf * zf), rel=1e-9)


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


# ---------------------------------------------------------------------------
# synthetic loops with known answers, checked against an eigenvalue gain sweep

def assert_sweep_agrees(L, m, lo_db=-40.0, hi_db=40.0, step_db=0.25):
    """Every stability boundary of k L within [lo, hi] dB is a reported phase
    crossover (0.05 dB, same change of the unstable count) and every reported
    crossover in range is a boundary."""
    found, nominal = gain_sweep.boundaries(
        lambda k: gain_sweep.siso_closed_loop(L.A, L.B, L.C, L.D, k), lo_db, hi_db, step_db)
    rep = sorted((p.gain_margin_db, p.stability_change) for p in m.phase_crossovers
                 if lo_db + 0.05 < p.gain_margin_db < hi_db - 0.05)
    found = [f for f in found if lo_db + 0.05 < f[0] < hi_db - 0.05]
    assert len(found) == len(rep), (found, rep)
    for (db, below, above), (gm, change) in zip(found, rep):
        assert abs(db - gm) < 0.05 and above - below == change, (found, rep)
    assert nominal == m.closed_loop_unstable
    return found


def with_states(L, A, B, C, D):
    return System(L.title, A, B, C, D)


def test_conditionally_stable_two_phase_crossovers_on_each_side():
    # open-loop unstable (aero 1/(s^2 - 1.5)), a lightly damped low-frequency
    # resonance adding two gain-reduction crossings and a flex mode at 45 rad/s
    # adding two gain-increase crossings
    num, den = conditionally_stable()
    num = np.polymul(np.polymul(num, [1, 2 * 0.3 * 0.6, 0.36]), [1, 2 * 0.05 * 45, 45 * 45])
    den = np.polymul(np.polymul(den, [1, 2 * 0.02 * 0.6, 0.36]), [1, 2 * 0.005 * 45, 45 * 45])
    L = tf_system(num, den)
    m = margins(L)
    red = [p for p in m.phase_crossovers if p.kind == "gain reduction"]
    inc = [p for p in m.phase_crossovers if p.kind == "gain increase"]
    assert len(red) >= 2 and len(inc) >= 2
    assert m.open_loop_unstable == 1 and m.open_loop_at_origin == 1
    assert m.closed_loop_stable and m.nyquist_consistent and m.nyquist_unstable == 0
    assert_sweep_agrees(L, m)
    # python-control (polynomial based, fine at this order) finds the same crossings
    _, _, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den), returnall=True)
    np.testing.assert_allclose(sorted(p.frequency for p in m.phase_crossovers
                                      if 0 < p.frequency < np.inf),
                               sorted(np.atleast_1d(wpc)), rtol=1e-6)
    np.testing.assert_allclose(sorted(g.frequency for g in m.gain_crossovers),
                               sorted(np.atleast_1d(wgc)), rtol=1e-6)
    # the summary is the worst in each direction
    assert m.gm_high_db == min(p.gain_margin_db for p in inc)
    assert m.gm_low_db == max(p.gain_margin_db for p in red)


def test_static_gain_on_the_critical_line_badly_scaled():
    # PD on an aero-unstable axis with a first-order actuator, L(0) = -2.5:
    # the Nyquist plot starts on the negative real axis.  Realized with states
    # scaled 1e-4 .. 1e4 so that A has entries from 1e-3 to 1e8 and
    # cond(A) > 1e12 (the old code skipped w = 0 there).
    num = np.polymul([1.25, 2.5], [50.0])
    den = np.polymul([1.0, 0.0, -1.0], [1.0, 50.0])
    L0 = tf_system(num, den)
    S = np.diag([1e-4, 1.0, 1e4])
    A = np.linalg.solve(S, L0.A) @ S
    L = System("scaled", A, np.linalg.solve(S, L0.B), L0.C @ S, L0.D)
    a = np.abs(A[A != 0])
    assert a.min() <= 1e-3 and a.max() >= 1e8 and np.linalg.cond(A) > 1e12
    m = margins(L)
    p = m.phase_crossovers[0]
    assert p.frequency == 0.0 and p.magnitude == pytest.approx(2.5, rel=1e-10)
    assert p.gain_margin_db == pytest.approx(-20 * math.log10(2.5), abs=1e-9)
    assert p.kind == "gain reduction" and p.stability_change == -1
    assert m.gm_low_frequency == 0.0 and m.static_gain == pytest.approx(-2.5, rel=1e-10)
    assert m.closed_loop_stable and m.nyquist_consistent
    assert_sweep_agrees(L, m)
    # the same answers as the well-scaled realization
    m0 = margins(L0)
    assert [q.gain_margin_db for q in m.phase_crossovers] == pytest.approx(
        [q.gain_margin_db for q in m0.phase_crossovers], abs=1e-9)


def test_static_gain_with_an_uncontrollable_integrator():
    # the same PD loop plus a neutral integrator the loop neither drives nor
    # sees through C (an altitude state): A is singular, L(0) is still -2.5
    num = np.polymul([1.25, 2.5], [50.0])
    den = np.polymul([1.0, 0.0, -1.0], [1.0, 50.0])
    L0 = tf_system(num, den)
    n = L0.n_states
    A = np.zeros((n + 1, n + 1))
    A[:n, :n] = L0.A
    A[n, :n] = 1.0                      # integrates the loop states, feeds nothing back
    B = np.vstack([L0.B, [[0.0]]])
    C = np.hstack([L0.C, [[0.0]]])
    L = System("with altitude", A, B, C, L0.D)
    m = margins(L)
    assert m.open_loop_at_origin == 1 and m.origin_pole_order == 0
    assert m.static_gain == pytest.approx(-2.5, rel=1e-9)
    assert m.phase_crossovers[0].frequency == 0.0
    assert m.closed_loop_at_origin == 1 and m.closed_loop_stable     # neutral, not judged
    assert m.nyquist_consistent


@pytest.mark.parametrize("a, b, stable", [(0.5, 5.0, True), (5.0, 0.5, False)])
def test_type2_loop(a, b, stable):
    # K (s + a) / (s^2 (s + b)): two poles at the origin.  Lead (a < b): stable
    # for every K > 0, no phase crossover; lag (a > b): unstable for every K
    K = 2.0
    L = tf_system([K, K * a], [1.0, b, 0.0, 0.0])
    m = margins(L)
    assert m.open_loop_at_origin == 2 and m.origin_pole_order == 2 and m.static_gain is None
    assert m.closed_loop_stable == stable and m.closed_loop_unstable == (0 if stable else 2)
    assert m.nyquist_consistent and m.nyquist_unstable == m.closed_loop_unstable
    assert not m.phase_crossovers                 # phase -> -180 only as w -> 0
    assert len(m.gain_crossovers) == 1
    assert_sweep_agrees(L, m)


def test_end_at_infinity_direct_feedthrough():
    # L = -0.5 + 3/(s + 1): L(inf) = D = -0.5 on the negative real axis
    L = System("D", np.array([[-1.0]]), np.array([[1.0]]), np.array([[3.0]]),
               np.array([[-0.5]]))
    m = margins(L)
    p = m.phase_crossovers[-1]
    assert p.frequency == math.inf and p.gain_margin == pytest.approx(2.0)
    assert p.stability_change == 1            # above k = 2 a real pole comes back from +inf
    k = 2.1
    ev = np.linalg.eigvals(L.A - k * L.B @ L.C / (1 + k * L.D[0, 0]))
    assert ev.real.max() > 0
    k = 1.9
    ev = np.linalg.eigvals(L.A - k * L.B @ L.C / (1 + k * L.D[0, 0]))
    assert ev.real.max() < 0


@pytest.mark.parametrize("case", ["gain", "phase"])
def test_flex_pair_zeta_0002_gain_and_phase_stabilized(case):
    # rigid-body PD loop 1/s^2 with a lead, a flex mode w = 20 rad/s, zeta = 0.002.
    # "gain": the mode's residue puts the peak below 0 dB; "phase": a larger
    # residue puts it above 0 dB, its phase (that of the rigid loop, -110 deg)
    # far from -180
    wf, zf = 20.0, 0.002
    rigid_num, rigid_den = np.array([2.0, 1.0]), np.array([1.0, 0.0, 0.0])
    zeta_zero = 0.005 if case == "gain" else 0.05      # peak -12 dB or +7.6 dB
    flex_num = [1.0, 2 * zeta_zero * wf, wf * wf]
    num = np.polymul(rigid_num, flex_num)
    den = np.polymul(np.polymul(rigid_den, [1.0, 2 * zf * wf, wf * wf]), [1.0, 60.0])
    num = np.polymul(num, [60.0])
    L = tf_system(num, den)
    m = margins(L)
    pk = [p for p in m.peaks if abs(p.frequency - wf) < 1.0]
    assert len(pk) == 1
    pk = pk[0]
    assert pk.mode_frequency == pytest.approx(wf, rel=1e-9)
    assert pk.mode_damping == pytest.approx(zf, rel=1e-6)
    w = np.linspace(wf * 0.99, wf * 1.01, 400_001)
    l = poly_eval(num, den, w)
    k = int(np.argmax(np.abs(l)))
    assert pk.magnitude_db == pytest.approx(20 * np.log10(abs(l[k])), abs=1e-5)
    phase = np.degrees(np.angle(l[k]))
    dist = abs((phase + 180.0 + 180.0) % 360.0 - 180.0)
    assert pk.phase_distance_deg == pytest.approx(dist, abs=1e-3)
    if case == "gain":
        assert pk.kind == "gain stabilized" and pk.magnitude_db < -6
    else:
        assert pk.kind == "phase stabilized" and pk.magnitude_db > 0 and dist > 60
        flex_x = [g for g in m.gain_crossovers if abs(g.frequency - wf) < 1.0]
        assert len(flex_x) == 2                      # the peak's circle crosses 0 dB twice
    assert m.closed_loop_stable and m.nyquist_consistent
    assert_sweep_agrees(L, m)


def test_peaks_tagged_with_their_own_eigenvalues():
    # two slosh-like modes 0.27 rad/s apart (the T108 pitch case: 3.35 and
    # 3.62 rad/s) and a broad maximum from a lead-lag that is no resonance
    modes = [(3.35, 0.028), (3.62, 0.017)]
    num = np.array([5.0, 1.0])
    den = np.array([1.0, 0.0, 0.0])
    for wm, zm in modes:
        num = np.polymul(num, [1.0, 2 * 0.15 * wm, wm * wm])
        den = np.polymul(den, [1.0, 2 * zm * wm, wm * wm])
    num = np.polymul(num, [1.0, 0.05])       # a lag/lead pair making a broad hump
    den = np.polymul(den, [1.0, 0.02])
    L = tf_system(num, den)
    m = margins(L)
    got = sorted((p.mode_frequency, p.mode_damping) for p in m.peaks)
    assert len(got) == 2
    for (w0, z0), (wm, zm) in zip(got, modes):
        assert w0 == pytest.approx(wm, rel=1e-9) and z0 == pytest.approx(zm, rel=1e-6)
    for p in m.peaks:
        assert abs(p.frequency - p.mode_frequency) < 0.1


def test_delay_margin_against_pade_closed_loop():
    # L = 3 (s + 1) / (s (s + 0.5) (s + 4)): one gain crossover; the loop with
    # a delay just below the delay margin is stable, just above unstable
    num, den = [3.0, 3.0], np.polymul([1.0, 0.5, 0.0], [1.0, 4.0])
    m = margins(tf_system(num, den))
    (g,) = m.gain_crossovers
    assert g.delay_margin == pytest.approx(math.radians(g.phase_margin_deg) / g.frequency)
    assert m.delay_margin == g.delay_margin
    for f, stable in ((0.97, True), (1.03, False)):
        pn, pd = control.pade(f * g.delay_margin, 12)
        Lp = control.tf(num, den) * control.tf(pn, pd)
        poles = control.poles(control.feedback(Lp, 1))
        assert (poles.real.max() < 0) == stable, (f, poles.real.max())


def test_negative_phase_margin_delay_margin_adds_360():
    # a crossover with PM < 0: the lag that reaches -1 is PM + 360 deg
    num, den = conditionally_stable()
    m = margins(tf_system(num, den, "cs"))
    for g in m.gain_crossovers:
        lag = g.phase_margin_deg if g.phase_margin_deg >= 0 else g.phase_margin_deg + 360
        assert g.delay_margin == pytest.approx(math.radians(lag) / g.frequency)
        s = 1j * g.frequency
        Ld = poly_eval(num, den, g.frequency) * np.exp(-s * g.delay_margin)
        assert abs(1 + Ld) < 1e-6


def test_docs_worked_example_conditionally_stable_negative_pm():
    """docs/analysis.md, "Phase margin and delay margin": the table's numbers are
    python-control's, and flixpy's agree with them."""
    num, den = conditionally_stable()
    num = np.polymul(num, [1.0, -2 * 0.05 * 20, 400.0])      # non-collocated flex at 20 rad/s
    den = np.polymul(den, [1.0, 2 * 0.005 * 20, 400.0])
    gm, pm, _, wpc, wgc, _ = control.stability_margins(control.tf(num, den), returnall=True)
    doc_pc = [(0.455, -12.50), (18.73, 4.28), (31.37, 12.25)]
    doc_gc = [(8.14, 64.3, 0.138), (19.49, -34.3, 0.292), (20.50, 110.9, 0.094)]
    np.testing.assert_allclose(wpc, [w for w, _ in doc_pc], atol=0.005)
    np.testing.assert_allclose(20 * np.log10(gm), [g for _, g in doc_pc], atol=0.005)
    np.testing.assert_allclose(wgc, [w for w, _, _ in doc_gc], atol=0.005)
    np.testing.assert_allclose(pm, [p for _, p, _ in doc_gc], atol=0.05)
    L = tf_system(num, den)
    m = margins(L)
    np.testing.assert_allclose([p.frequency for p in m.phase_crossovers], wpc, rtol=1e-7)
    np.testing.assert_allclose([p.gain_margin_db for p in m.phase_crossovers],
                               20 * np.log10(gm), atol=1e-7)
    np.testing.assert_allclose([g.phase_margin_deg for g in m.gain_crossovers], pm, atol=1e-6)
    np.testing.assert_allclose([g.delay_margin for g in m.gain_crossovers],
                               [d for _, _, d in doc_gc], atol=0.0005)
    assert [p.stability_change for p in m.phase_crossovers] == [-2, 2, 2]
    assert m.open_loop_unstable == 1 and m.nyquist_encirclements == 1
    assert m.nyquist_unstable == 0 and m.closed_loop_stable and m.nyquist_consistent
    assert m.delay_margin == pytest.approx(0.094, abs=0.0005)
    assert_sweep_agrees(L, m)


def test_undamped_mode_peak_and_nyquist_arcs():
    # K (s + 1) / ((s^2 + 4)(s + 5)): open-loop poles +-2j on the axis.  The
    # Nyquist contour detours around them; the peak is infinite
    L = tf_system(np.polymul([10.0], [1.0, 1.0]), np.polymul([1.0, 0.0, 4.0], [1.0, 5.0]))
    m = margins(L)
    assert m.open_loop_on_imag_axis == 2 and m.open_loop_unstable == 0
    assert m.closed_loop_stable and m.nyquist_consistent and m.nyquist_unstable == 0
    (pk,) = m.peaks
    assert pk.frequency == pytest.approx(2.0) and pk.magnitude_db == math.inf
    # the branches leave along arg(-jR) and return along arg(jR): R from the
    # partial fraction of the polynomials at s = 2j
    s0 = 2j
    R = 10 * (s0 + 1) / ((s0 + 2j) * (s0 + 5))
    dist = [abs((math.degrees(np.angle(d * R)) + 360) % 360 - 180) for d in (-1j, 1j)]
    assert pk.phase_distance_deg == pytest.approx(min(dist), abs=1e-3)
    assert_sweep_agrees(L, m)
    json.dumps(m.to_dict(), allow_nan=False)


def test_marginal_and_ill_posed_closed_loops():
    m = margins(tf_system([4.0], [1.0, 0.0, 0.0]))        # s^2 + 4 = 0: poles at +-2j
    assert m.closed_loop_verdict == "marginal" and not m.closed_loop_stable
    assert m.nyquist_unstable is None and any("critical point" in n for n in m.notes)
    assert m.disk.alpha == 0.0
    L = System("x", np.array([[-1.0]]), np.array([[1.0]]), np.array([[1.0]]), np.array([[-1.0]]))
    m = margins(L)                                          # 1 + D = 0
    assert m.closed_loop_verdict == "not well posed" and not m.closed_loop_stable
    g = margins(System("g", np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)),
                       np.array([[-2.0]])))                 # a static gain: one crossing
    assert [(p.frequency, p.gain_margin) for p in g.phase_crossovers] == [(0.0, 0.5)]
    assert g.closed_loop_stable and g.nyquist_consistent


def test_response_is_the_loop_on_the_grid_and_its_dense_points():
    # the same flex loop: Margins.response (what the report draws) holds every point of
    # the given grid, more points near the lightly damped mode, and L there as the
    # polynomials give it; it stays out of to_dict
    wf, zf = 7.3, 0.002
    num = np.polymul([0.02, 0.02], [1.0, 2 * 0.3 * wf, wf * wf])
    den = np.polymul([1.0, 0.0, 0.0], [1.0, 2 * zf * wf, wf * wf])
    grid = np.logspace(-1, 2, 60)
    m = margins(tf_system(num, den), grid)
    w, l = m.response
    assert np.all(np.diff(w) > 0) and w[0] == grid[0] and w[-1] == grid[-1]
    assert np.isin(grid, w).all()
    near = lambda x: np.sum((x > 0.95 * wf) & (x < 1.05 * wf))
    assert near(w) > near(grid) + 10
    ref = poly_eval(num, den, w)
    assert np.max(np.abs(l - ref) / np.abs(ref)) < 1e-9
    d = m.to_dict()
    assert "response" not in d and "transfer" not in d
    json.dumps(d)
