"""Every margin of all 21 example loops against an independent gain sweep.

For each of the 7 conditions x roll/pitch/yaw of "Open-Loop System at
T=nn sec" (loops closed with u = +y), the gain of the opened loop is scaled
by k in the closed loop ``A + B K (I - D K)^-1 C`` (K = I except k on the
loop) and every change of the number of unstable closed-loop eigenvalues
within +-40 dB of k = 1 is bisected (tests/gain_sweep.py, plain
numpy/scipy).  flixpy must report each such boundary as a phase crossover to
0.05 dB with the same change of the unstable count, and report no crossover
in that range that the sweep does not show.  The open-loop pole counts are
checked against numpy eigenvalues with an explicit tolerance, and the
Nyquist count against the closed-loop eigenvalues.
"""

import numpy as np
import pytest

import flixpy
from flixpy.analysis.margins import loop_margins

import gain_sweep
from reference_outputs import run_example

CONDITIONS = (0, 20, 56, 82, 108, 160, 300)
LOOPS = ("roll", "pitch", "yaw")
RANGE_DB = 40.0
MATCH_DB = 0.05
#: Sweep step.  A single boundary always changes the count and is found;
#: only two opposite changes inside one step could hide each other, and then
#: flixpy would have to miss both too (crossovers flixpy reports closer
#: together than this are confirmed by a 0.01 dB local sweep).
STEP_DB = 0.5
#: Test tolerance for "unstable" and "at the origin" on these models: no
#: eigenvalue of any opened or closed loop has |l| or |Re l| in [1e-6, 1.6e-5]
#: (asserted below), so 4e-6 rad/s is an unambiguous divider.
ORIGIN_TOL = 4e-6

# the issue's gain-reduction margins at w = 0 (issue 14, item 1), with the example as
# tuned in issue 11 (before it: T82 roll -13.5, T82 yaw -6.9, T108 yaw -2.3 dB)
ISSUE_LOW_GM = {(56, "roll"): -14.1, (82, "roll"): -13.6, (82, "yaw"): -7.4,
                (108, "yaw"): -7.0, (160, "roll"): -11.8}


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    root = tmp_path_factory.mktemp("example")
    run_example(root)
    return {t: flixpy.open_systems(root / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5")
            .system(f"Open-Loop System at T={t} sec") for t in CONDITIONS}


_cache = {}


def analysed(example, t, loop):
    key = (t, loop)
    if key not in _cache:
        ol = example[t]
        i = LOOPS.index(loop)
        m = loop_margins(ol, loop)
        acl = lambda k: gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, i, k)
        found, nominal = gain_sweep.boundaries(acl, -RANGE_DB - 0.5, RANGE_DB + 0.5, STEP_DB)
        _cache[key] = (ol, m, acl, found, nominal)
    return _cache[key]


CASES = [(t, loop) for t in CONDITIONS for loop in LOOPS]


@pytest.mark.parametrize("t, loop", CASES)
def test_every_stability_boundary_is_reported(example, t, loop):
    ol, m, acl, found, nominal = analysed(example, t, loop)
    swept = [f for f in found if abs(f[0]) <= RANGE_DB]
    reported = [p for p in m.phase_crossovers if abs(p.gain_margin_db) <= RANGE_DB]
    # every boundary the sweep shows is a reported crossover, same direction
    for db, below, above in swept:
        near = [p for p in reported if abs(p.gain_margin_db - db) <= MATCH_DB]
        if not near and RANGE_DB - abs(db) < MATCH_DB:
            continue                    # at the edge of the range
        assert near, f"T{t} {loop}: boundary at {db:+.3f} dB ({below}->{above}) not reported"
        assert any(p.stability_change == above - below for p in near), (db, near)
    # nothing reported that the sweep does not show (a finer local sweep
    # settles crossovers closer together than the coarse sweep's step)
    for p in reported:
        if any(abs(p.gain_margin_db - db) <= MATCH_DB for db, _, _ in swept):
            continue
        if RANGE_DB - abs(p.gain_margin_db) < MATCH_DB:
            continue
        local = gain_sweep.local_boundaries(acl, p.gain_margin_db)
        assert any(abs(p.gain_margin_db - db) <= MATCH_DB and above - below == p.stability_change
                   for db, below, above in local), \
            f"T{t} {loop}: reported GM {p.gain_margin_db:+.3f} dB at {p.frequency:.4g} rad/s " \
            "is no stability boundary"
    # the nominal verdict and the Nyquist count agree with the eigenvalues
    assert m.closed_loop_unstable == nominal
    assert m.closed_loop_stable == (nominal == 0)
    assert m.nyquist_consistent is True and m.nyquist_unstable == nominal, m.notes


@pytest.mark.parametrize("t, loop", CASES)
def test_open_loop_pole_counts(example, t, loop):
    ol, m, _, _, _ = analysed(example, t, loop)
    i = LOOPS.index(loop)
    A_open = gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, i, 0.0)
    A_closed = gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, i, 1.0)
    for A in (A_open, A_closed):
        ev = np.linalg.eigvals(A)
        ambiguous = ((np.abs(ev) >= 1e-6) & (np.abs(ev) <= 1.6e-5)) | (
            (np.abs(ev.real) >= 1e-6) & (np.abs(ev.real) <= 1.6e-5) & (np.abs(ev) > 1.6e-5))
        assert not ambiguous.any(), ev[ambiguous]
    ev = np.linalg.eigvals(A_open)
    origin = np.abs(ev) <= ORIGIN_TOL
    assert m.open_loop_at_origin == int(origin.sum())
    assert m.open_loop_unstable == int(np.sum(~origin & (ev.real > ORIGIN_TOL)))
    assert m.open_loop_on_imag_axis == int(np.sum(~origin & (np.abs(ev.real) <= ORIGIN_TOL)))


@pytest.mark.parametrize("t, loop", sorted(ISSUE_LOW_GM))
def test_low_frequency_gain_reduction_margins_of_the_issue(example, t, loop):
    _, m, _, found, _ = analysed(example, t, loop)
    want = ISSUE_LOW_GM[(t, loop)]
    reductions = [db for db, _, _ in found if db < 0]
    assert max(reductions) == pytest.approx(want, abs=0.05)          # the sweep shows it
    assert m.gm_low_db == pytest.approx(max(reductions), abs=MATCH_DB)  # flixpy reports it
    assert m.gm_low_frequency == 0.0                                 # at the start of the plot
    assert m.static_gain == pytest.approx(-10 ** (-m.gm_low_db / 20), rel=1e-9)


def test_t108_pitch_open_loop_counts(example):
    """Issue 14: 2 unstable (+0.0105, +0.611) and 1 at the origin (the theta
    integrator, -7e-16; the next eigenvalue is the leaky integrator at -0.01)."""
    _, m, _, _, _ = analysed(example, 108, "pitch")
    assert m.open_loop_unstable == 2 and m.open_loop_at_origin == 1
    np.testing.assert_allclose(sorted(p.real for p in m.open_loop_unstable_poles),
                               [0.0105, 0.611], rtol=5e-3)


def test_t108_yaw_gain_reduction_margin_at_w_0(example):
    """Issue 14: the T108 yaw loop's gain-reduction margin lies at w = 0 (L(0) real
    and negative: the Nyquist plot starts on the critical line), which the report
    missed (it said -6.52 dB, pitch).  It was -2.31 dB before the example was tuned
    (issue 11) and is about -8 dB after; the value is checked against numpy's dense
    loop response at 1e-4 rad/s (lower, the dense solve loses digits to the eigenvalues at
    the origin)."""
    ol, m, _, _, _ = analysed(example, 108, "yaw")
    (p0,) = [p for p in m.phase_crossovers if p.frequency == 0.0]
    l0 = dense_loop_response(ol, LOOPS.index("yaw"), np.array([1e-4]))[0]
    assert l0.real < 0 and abs(l0.imag) < 1e-3 * abs(l0)
    assert p0.kind == "gain reduction"
    assert p0.gain_margin_db == pytest.approx(-20 * np.log10(abs(l0)), abs=0.01)


def dense_loop_response(ol, i, w):
    """-T_ii(jw) of loop i with the others closed through +I, numpy only."""
    n = ol.n_states
    o = [j for j in range(ol.n_inputs) if j != i]
    out = np.empty(w.size, complex)
    for a in range(0, w.size, 100):
        ws = w[a:a + 100]
        M = 1j * ws[:, None, None] * np.eye(n) - ol.A
        X = np.linalg.solve(M, np.broadcast_to(ol.B.astype(complex), (ws.size, n, ol.n_inputs)))
        G = ol.C @ X + ol.D
        Goo = G[:, o][:, :, o]
        T = G[:, i, i] + np.einsum("kj,kj->k", G[:, i, o],
                                   np.linalg.solve(np.eye(len(o)) - Goo, G[:, o, i][..., None])[..., 0])
        out[a:a + 100] = -T
    return out


@pytest.mark.parametrize("t, loop", CASES)
def test_gain_crossovers_and_phase_margins(example, t, loop):
    ol, m, _, _, _ = analysed(example, t, loop)
    i = LOOPS.index(loop)
    wg = np.array([g.frequency for g in m.gain_crossovers])
    if wg.size:
        Lg = dense_loop_response(ol, i, wg)
        np.testing.assert_allclose(np.abs(Lg), 1.0, rtol=1e-6)
        pm = (np.degrees(np.angle(Lg)) + 360.0) % 360.0 - 180.0        # wrap(phase + 180)
        np.testing.assert_allclose(pm, [g.phase_margin_deg for g in m.gain_crossovers],
                                   atol=1e-4)
    # every gain crossover a dense grid over the searched range shows is reported
    w = np.geomspace(max(m.search_min, 1e-4), m.search_max, 1500)
    s = np.sign(np.log(np.abs(dense_loop_response(ol, i, w))))
    for k in np.flatnonzero(s[:-1] != s[1:]):
        assert np.any((wg >= w[k]) & (wg <= w[k + 1])), (t, loop, w[k], w[k + 1])


def test_shipped_requirements_verdicts_agree_with_the_sweep(example):
    """The example's requirements file, checked on all 21 loops: the gain-margin
    verdict equals the sweep's (no stability boundary within +-6 dB), the
    closed-loop verdict the sweep's nominal count."""
    from flixpy.analysis.requirements import load_requirements
    from conftest import EXAMPLES

    req = load_requirements(EXAMPLES / "requirements.toml")
    spec = req.default["gain_margin"][0]
    assert (spec["increase_db"], spec["reduction_db"]) == (6.0, 6.0)
    failing = []
    for t, loop in CASES:
        _, m, _, found, nominal = analysed(example, t, loop)
        checks = {c.key: c for c in req.check(m)}
        inside = [db for db, _, _ in found if -6.0 < db < 6.0]
        assert checks["gain_margin[0]"].passed == (not inside), (t, loop, inside)
        assert checks["closed_loop_max_real"].passed == (nominal == 0)
        if not all(c.passed for c in checks.values()):
            failing.append(f"T{t} {loop}: " + ", ".join(
                f"{c.key} {c.value:+.3g}" for c in checks.values() if not c.passed))
    print("\nloops failing examples/Space_Plane/requirements.toml:\n  " + "\n  ".join(failing))


@pytest.mark.parametrize("t, loop", CASES)
def test_peaks_are_resonances_of_their_eigenvalues(example, t, loop):
    """Each reported peak: its eigenvalue is one of numpy's (of the opened loop),
    the peak lies within three half-power bandwidths (6 |Re l|) of that mode,
    no mode has two peaks, |L| there matches a dense solve, and the state
    labels name slosh peaks slosh and flex peaks flex."""
    ol, m, _, _, _ = analysed(example, t, loop)
    i = LOOPS.index(loop)
    ev = np.linalg.eigvals(gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, i, 0.0))
    if not m.peaks:
        return
    Lp = dense_loop_response(ol, i, np.array([p.frequency for p in m.peaks]))
    modes = [int(np.argmin(np.abs(ev - p.mode_eigenvalue))) for p in m.peaks]
    assert len(set(modes)) == len(modes), f"T{t} {loop}: a mode tags two peaks"
    for p, l in zip(m.peaks, Lp):
        lam = p.mode_eigenvalue
        assert np.min(np.abs(ev - lam)) <= 1e-6 * abs(lam)
        assert abs(p.frequency - lam.imag) <= 6 * abs(lam.real)
        assert p.magnitude_db == pytest.approx(20 * np.log10(abs(l)), abs=1e-6)
        if p.mode_class in ("slosh", "flex"):
            assert p.mode_class in p.mode_state.lower()


def test_t82_yaw_hump_is_not_the_lh2_slosh_peak(example):
    """Issue 23 item 3.  T82 yaw has three maxima of |L| between 2 and 4 rad/s
    (a dense numpy solve): 2.245 rad/s below the yaw notch's zero near
    2.97 rad/s, 3.185 rad/s at the LH2 slosh mode (-0.092+3.145j) and 3.486 rad/s
    above the LOX slosh mode (-0.061+3.260j).  The first lies 0.9 rad/s, ten
    half-bandwidths |Re l|, from the nearest lightly damped eigenvalue (numpy):
    a maximum, not a resonance.  The other two are the resonances of two
    different modes, each tagged once."""
    ol, m, _, _, _ = analysed(example, 82, "yaw")
    w = np.linspace(2.0, 4.0, 20001)
    mag = np.abs(dense_loop_response(ol, 2, w))
    k = np.flatnonzero((mag[1:-1] > mag[:-2]) & (mag[1:-1] > mag[2:])) + 1
    dense = w[k]
    np.testing.assert_allclose(dense, [2.2446, 3.1847, 3.4863], atol=2e-4)
    ev = np.linalg.eigvals(gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, 2, 0.0))
    light = ev[(ev.imag > 0) & (-ev.real <= 0.2 * np.abs(ev)) & (np.abs(ev) < 10)]
    nearest = light[np.argmin(np.abs(dense[0] - light.imag))]
    assert abs(dense[0] - nearest.imag) > 6 * abs(nearest.real)      # 9.8 |Re l| away
    # flixpy: the 2.245 rad/s maximum is a maximum, untagged; one peak per slosh mode
    assert any(abs(g.frequency - dense[0]) < 2e-4 for g in m.gain_maxima)
    band = [p for p in m.peaks if 2.0 < p.frequency < 4.0]
    np.testing.assert_allclose([p.frequency for p in band], dense[1:], atol=2e-4)
    got = [complex(p.mode_eigenvalue) for p in band]
    for g, want in zip(got, [-0.0922 + 3.1453j, -0.0609 + 3.2602j]):
        assert abs(g - want) < 1e-3
        assert np.min(np.abs(light - g)) <= 1e-6 * abs(g)
    assert [p.mode_class for p in band] == ["slosh", "slosh"]
    assert "LH2" in band[0].mode_state and "LOX" in band[1].mode_state


LATERAL = [(t, loop) for t in CONDITIONS for loop in ("roll", "yaw")]


def test_lateral_loops_are_gain_stabilized_above_8_rad_s(example):
    """requirements_classical.toml's rule on all 14 roll and yaw loops, by a dense
    sweep: |L| (numpy solves, the other loops closed) on a log grid from 8 rad/s to
    100 times the fastest open-loop eigenvalue (800 points a decade), 721 extra points
    across each lightly damped eigenvalue's resonance band (+-30 half-bandwidths, every
    0.01 of one within 3), and |L(inf)| from D.  Every loop stays below
    0 dB, and flixpy's largest |L| over [8, inf) (Margins.largest_gain, which the
    gain_stabilized check reports) is the sweep's to 1e-3 dB: at least it (less
    rounding) and within the sweep's resolution above it."""
    rows = []
    for t, loop in LATERAL:
        ol, m, _, _, _ = analysed(example, t, loop)
        i = LOOPS.index(loop)
        ev = np.linalg.eigvals(gain_sweep.multiloop_closed_loop(ol.A, ol.B, ol.C, ol.D, i, 0.0))
        top = 100.0 * np.abs(ev).max()
        parts = [np.geomspace(8.0, top, 4001)]
        for lam in ev[(ev.imag > 4.0) & (-ev.real <= 0.2 * np.abs(ev))]:
            sigma = max(abs(lam.real), 1e-9 * lam.imag)
            parts += [lam.imag + sigma * np.linspace(-30.0, 30.0, 121),
                      lam.imag + sigma * np.linspace(-3.0, 3.0, 601)]
        w = np.unique(np.concatenate(parts))
        w = w[(w >= 8.0) & (w <= top)]
        dense = 20 * np.log10(np.abs(dense_loop_response(ol, i, w)))
        o = [j for j in range(ol.n_inputs) if j != i]             # w = inf: G = D
        D = ol.D
        l_inf = D[i, i] + D[i, o] @ np.linalg.solve(np.eye(len(o)) - D[np.ix_(o, o)], D[o, i])
        assert abs(l_inf) < 1.0
        k = int(np.argmax(dense))
        got = m.largest_gain(8.0, np.inf)
        rows.append(f"T{t} {loop}: sweep {dense[k]:+.3f} dB at {w[k]:.4g} rad/s, "
                    f"flixpy {got.magnitude_db:+.3f} dB at {got.frequency:.4g} rad/s")
        assert dense.max() < 0.0, rows[-1]
        assert got.magnitude_db < 0.0
        assert dense.max() - 1e-9 <= got.magnitude_db <= dense.max() + 1e-3, rows[-1]
    print("\nlargest |L| above 8 rad/s:\n  " + "\n  ".join(rows))
