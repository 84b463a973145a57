"""Stability margins of a SISO negative-feedback loop, every crossing found.

``margins(L)`` takes the loop transfer ``L`` of the NEGATIVE-feedback
convention (closed loop ``1 + L = 0``; see :mod:`flixpy.analysis.loops` for
how Flixan's positive ``+I`` closure maps onto it) and reports, like
MATLAB's ``allmargin``:

* every gain crossover (``|L| = 1``) with its phase margin;
* every phase crossover (``L`` real and negative, phase = -180 deg mod 360)
  with its gain margin: gain-reduction margins (``|L| > 1``, negative dB; the
  low-frequency margin of an aero-unstable, conditionally stable loop) and
  gain-increase margins (``|L| < 1``, positive dB);
* the resonance peaks (local maxima of ``|L|``: slosh, flex) with their gain
  margin (peak below 0 dB) or phase distance from -180 deg (peak above 0 dB);
* the balanced (skew 0) disk margin and the vector margin ``min |1 + L|``;
* closed-loop eigenvalues and an open-loop/closed-loop Nyquist count check.

Crossings are bracketed on the frequency grid and then refined to full
precision on the exact response (``brentq`` in ``log w``), peaks with a
bounded scalar optimizer, so the values do not depend on the grid spacing.
Frequencies are in rad/s, phases in degrees, gains as ratios and in dB
(``20 log10``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..errors import FlixpyError
from ..model import System
from .freq import FrequencyEvaluator, default_grid
from .loops import loop_index, loop_transfer

__all__ = ["margins", "loop_margins", "Margins", "GainCrossover", "PhaseCrossover",
           "Peak", "DiskMargin"]

_EPS = np.finfo(float).eps
#: Poles with damping ratio up to this are "lightly damped modes" whose
#: resonance peaks are reported (within 20 half-bandwidths of the pole).
PEAK_ZETA = 0.2


@dataclass
class GainCrossover:
    """A gain crossover ``|L(jw)| = 1``.

    Attributes
    ----------
    frequency : float
        rad/s.
    phase_deg : float
        Phase of L in (-180, 180] degrees.
    phase_margin_deg : float
        ``phase + 180`` wrapped to (-180, 180]; negative means the
        closed loop is on the wrong side of the critical point.
    """

    frequency: float
    phase_deg: float
    phase_margin_deg: float


@dataclass
class PhaseCrossover:
    """A phase crossover: ``L(jw)`` real and negative.

    Attributes
    ----------
    frequency : float
        rad/s; ``0.0`` for the Nyquist plot's start (``L(0) < 0``, no pole at
        the origin) and ``inf`` for its end (``D < 0``).
    magnitude : float
        ``|L|`` there.
    gain_margin : float
        ``1/|L|``: the factor the loop gain can be multiplied by before the
        crossing passes through -1.
    gain_margin_db : float
        ``-20 log10 |L|``; negative for a gain-reduction margin.
    kind : str
        ``"gain increase"`` (``|L| < 1``) or ``"gain reduction"``
        (``|L| > 1``).
    """

    frequency: float
    magnitude: float
    gain_margin: float
    gain_margin_db: float
    kind: str


@dataclass
class Peak:
    """A local maximum of ``|L|`` (a lightly damped mode's resonance).

    Attributes
    ----------
    frequency : float
        rad/s, refined between grid points.
    magnitude_db : float
        ``20 log10 |L|`` at the peak.
    phase_deg : float
        Phase in (-180, 180] degrees at the peak.
    kind : str
        ``"gain stabilized"`` (peak below 0 dB) or ``"phase stabilized"``.
    gain_margin_db : float or None
        ``-magnitude_db`` for a gain-stabilized peak.
    phase_distance_deg : float or None
        ``|phase + 180|`` wrapped to [0, 180] for a phase-stabilized peak.
    distance : float
        ``|1 + L|``, the distance from the critical point.
    mode_frequency, mode_damping : float or None
        Natural frequency (rad/s) and damping ratio of the nearest lightly
        damped open-loop pole, when there is one within 20 half-bandwidths.
    """

    frequency: float
    magnitude_db: float
    phase_deg: float
    kind: str
    gain_margin_db: float | None
    phase_distance_deg: float | None
    distance: float
    mode_frequency: float | None = None
    mode_damping: float | None = None


@dataclass
class DiskMargin:
    """Balanced (skew sigma = 0) loop-at-a-time disk margin.

    ``alpha = 2 / max_w |(1 - L)/(1 + L)| = 1 / max_w |S - 1/2|``
    (Seiler, Packard & Gahinet, "An Introduction to Disk Margins", IEEE
    Control Systems Magazine 40(5), 2020, eq. for sigma = 0; MATLAB
    ``diskmargin``).  The loop tolerates simultaneous gain and phase
    variations ``f`` in the disk with real-axis interval ``[gain_low,
    gain_high] = [(2 - alpha)/(2 + alpha), (2 + alpha)/(2 - alpha)]``, or
    pure phase variations of ``+-phase_deg = 2 atan(alpha/2)``.  Zero when
    the nominal closed loop is unstable.
    """

    alpha: float
    frequency: float | None
    gain_low: float
    gain_high: float | None
    gain_low_db: float | None
    gain_high_db: float | None
    phase_deg: float


@dataclass
class Margins:
    """All stability margins of one loop (see module docstring).

    Summary attributes (``None`` when there is no such crossing):
    ``gm_high_db``/``gm_high_frequency`` (smallest gain-increase margin),
    ``gm_low_db``/``gm_low_frequency`` (gain-reduction margin closest to
    0 dB), ``pm_deg``/``pm_frequency`` (phase margin of smallest
    magnitude).
    """

    title: str
    omega_min: float
    omega_max: float
    n_points: int
    gain_crossovers: list = field(default_factory=list)
    phase_crossovers: list = field(default_factory=list)
    peaks: list = field(default_factory=list)
    disk: DiskMargin | None = None
    vector_margin: float | None = None
    vector_margin_frequency: float | None = None
    gm_high_db: float | None = None
    gm_high_frequency: float | None = None
    gm_low_db: float | None = None
    gm_low_frequency: float | None = None
    pm_deg: float | None = None
    pm_frequency: float | None = None
    open_loop_states: int = 0
    open_loop_unstable: int = 0
    open_loop_at_origin: int = 0
    open_loop_on_imag_axis: int = 0
    closed_loop_eigenvalues: list = field(default_factory=list)
    closed_loop_unstable: int = 0
    closed_loop_marginal: int = 0
    closed_loop_stable: bool = False
    closed_loop_max_real: float | None = None
    nyquist_unstable: int | None = None
    nyquist_consistent: bool | None = None
    loop: int | None = None
    loop_name: str | None = None
    closure_sign: int | None = None
    notes: list = field(default_factory=list)

    def to_dict(self) -> dict:
        """JSON-serializable dictionary (non-finite numbers become None,
        eigenvalues ``[re, im]`` pairs)."""
        return _jsonable(asdict(self))

    def table(self) -> str:
        """Text table of all margins, for people."""
        out = [f"Stability margins: {self.title}"]
        if self.loop is not None:
            out.append(f"  loop {self.loop} ({self.loop_name}), other loops closed with "
                       f"u = {'+' if (self.closure_sign or 1) > 0 else '-'}y; "
                       "margins for negative feedback L = "
                       f"{'-' if (self.closure_sign or 1) > 0 else '+'}G")
        out.append(f"  grid {self.n_points} points, {self.omega_min:.4g} .. "
                   f"{self.omega_max:.4g} rad/s")
        stab = "STABLE" if self.closed_loop_stable else "UNSTABLE"
        out.append(f"  closed loop {stab}: {self.closed_loop_unstable} unstable, "
                   f"{self.closed_loop_marginal} marginal of "
                   f"{len(self.closed_loop_eigenvalues)} eigenvalues "
                   f"(max real part {_fmt(self.closed_loop_max_real, '.4g')})")
        out.append(f"  open loop: {self.open_loop_unstable} unstable poles, "
                   f"{self.open_loop_at_origin} at the origin, "
                   f"{self.open_loop_on_imag_axis} on the imaginary axis; Nyquist count "
                   f"{_fmt(self.nyquist_unstable, 'd')} unstable -> "
                   f"{ {True: 'consistent', False: 'INCONSISTENT', None: 'not checked'}[self.nyquist_consistent] }")
        out.append("")
        out.append("  Gain crossovers          freq (rad/s)   phase (deg)   PM (deg)")
        for g in self.gain_crossovers:
            out.append(f"  {'':24s} {g.frequency:12.6g} {g.phase_deg:13.3f} {g.phase_margin_deg:10.3f}")
        if not self.gain_crossovers:
            out.append("  (none)")
        out.append("  Phase crossovers         freq (rad/s)   |L|           GM (dB)   kind")
        for p in self.phase_crossovers:
            out.append(f"  {'':24s} {_fmt(p.frequency, '12.6g'):>12s} {p.magnitude:13.5g} "
                       f"{p.gain_margin_db:9.3f}   {p.kind}")
        if not self.phase_crossovers:
            out.append("  (none)")
        out.append("  Peaks                    freq (rad/s)   |L| (dB)   phase (deg)  margin")
        for k in self.peaks:
            mg = (f"GM {k.gain_margin_db:.3f} dB" if k.gain_margin_db is not None
                  else f"{k.phase_distance_deg:.2f} deg from -180")
            mode = (f"  mode {k.mode_frequency:.4g} rad/s zeta {k.mode_damping:.3g}"
                    if k.mode_frequency is not None else "")
            out.append(f"  {'':24s} {k.frequency:12.6g} {k.magnitude_db:10.3f} "
                       f"{k.phase_deg:12.3f}  {k.kind}, {mg}{mode}")
        if not self.peaks:
            out.append("  (none)")
        out.append("")
        out.append(f"  Gain margin (increase)  {_fmt(self.gm_high_db, '.3f')} dB at "
                   f"{_fmt(self.gm_high_frequency, '.6g')} rad/s")
        out.append(f"  Gain margin (reduction) {_fmt(self.gm_low_db, '.3f')} dB at "
                   f"{_fmt(self.gm_low_frequency, '.6g')} rad/s")
        out.append(f"  Phase margin            {_fmt(self.pm_deg, '.3f')} deg at "
                   f"{_fmt(self.pm_frequency, '.6g')} rad/s")
        if self.disk is not None:
            d = self.disk
            out.append(f"  Disk margin (sigma=0)   alpha {d.alpha:.4g} at "
                       f"{_fmt(d.frequency, '.6g')} rad/s: gain "
                       f"[{_fmt(d.gain_low_db, '.3f')}, {_fmt(d.gain_high_db, '.3f')}] dB, "
                       f"phase +-{d.phase_deg:.3f} deg")
        out.append(f"  Vector margin min|1+L|  {_fmt(self.vector_margin, '.4g')} at "
                   f"{_fmt(self.vector_margin_frequency, '.6g')} rad/s")
        for n in self.notes:
            out.append(f"  note: {n}")
        return "\n".join(out)


def _fmt(v, spec):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf"
    return format(v, spec)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (complex, np.complexfloating)):
        return [_jsonable(float(obj.real)), _jsonable(float(obj.imag))]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    return obj


def _wrap180(deg):
    """Wrap degrees to (-180, 180]."""
    d = math.fmod(deg + 180.0, 360.0)
    if d <= 0.0:
        d += 360.0
    return d - 180.0


def _augment(grid, poles, lo, hi, zeta_max=0.1):
    """Grid plus dense points around lightly damped poles/zeros in range."""
    extra = []
    for lam in poles:
        wd = abs(lam.imag)
        if wd <= 0 or not lo <= wd <= hi:
            continue
        sig = abs(lam.real)
        if sig > zeta_max * abs(lam):
            continue
        sig = max(sig, 1e-9 * wd)
        extra.append(wd + sig * np.sinh(np.linspace(-7.0, 7.0, 81)))
    if not extra:
        return grid
    pts = np.concatenate([grid] + extra)
    pts = pts[(pts >= lo) & (pts <= hi)]
    return np.unique(pts)


def _zeros_siso(A, B, C, D):
    """Finite transmission zeros of a SISO state-space system."""
    import scipy.linalg

    n = A.shape[0]
    if n == 0:
        return np.zeros(0, complex)
    M = np.block([[A, B], [C, D]])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    try:
        z = scipy.linalg.eigvals(M, N)
    except (np.linalg.LinAlgError, ValueError):
        return np.zeros(0, complex)
    z = z[np.isfinite(z)]
    return z[np.abs(z) < 1e12]


def margins(L: System, omega=None) -> Margins:
    """All stability margins of a SISO negative-feedback loop transfer.

    Parameters
    ----------
    L : System
        SISO loop transfer, negative-feedback convention (closed loop
        ``x' = (A - B (1 + D)^-1 C) x``).
    omega : array_like, optional
        Frequency grid in rad/s (positive); default :func:`default_grid`.
        Crossings are searched between the grid's ends; dense points are
        added around lightly damped poles and zeros inside that range.

    Returns
    -------
    Margins

    Raises
    ------
    FlixpyError
        If L is not SISO, the grid is invalid (NaN, non-positive) or a grid
        frequency is a pole of L.
    """
    if L.n_inputs != 1 or L.n_outputs != 1:
        raise FlixpyError(f"margins need a SISO loop transfer; system '{L.title}' has "
                          f"{L.n_inputs} inputs and {L.n_outputs} outputs "
                          "(use loop_margins to open one loop of a multi-loop system)")
    w = default_grid() if omega is None else np.asarray(omega, dtype=float).ravel()
    if w.size < 2 or not np.all(np.isfinite(w)) or np.any(w <= 0):
        raise FlixpyError(f"system '{L.title}': the margin frequency grid must hold at "
                          "least 2 finite positive frequencies (rad/s)")
    w = np.unique(w)
    lo, hi = float(w[0]), float(w[-1])
    ev = FrequencyEvaluator(L.A, L.B, L.C, L.D)
    poles = np.linalg.eigvals(L.A) if L.n_states else np.zeros(0, complex)
    zeros = _zeros_siso(L.A, L.B, L.C, L.D)
    grid = _augment(w, np.concatenate([poles, zeros]), lo, hi)
    try:
        l = ev(grid)[:, 0, 0]
    except FlixpyError as exc:
        raise exc.located(title=L.title)
    res = Margins(title=L.title, omega_min=lo, omega_max=hi, n_points=int(grid.size),
                  open_loop_states=L.n_states)
    if ev.info.fallback:
        res.notes.append("frequency response used the Schur fallback "
                         f"(check deviation {ev.info.check_error:.2g})")

    def at(x):
        """L at w = exp(x)."""
        return complex(ev(np.array([math.exp(x)]), check=False)[0, 0, 0])

    x = np.log(grid)
    mag = np.abs(l)
    with np.errstate(divide="ignore"):
        logmag = np.log(mag)

    # ---- gain crossovers: sign changes of log|L|
    for k in _sign_changes(logmag):
        xc = _root(lambda t: math.log(abs(at(t)) or 1e-300), x[k], x[k + 1], logmag[k])
        Lc = at(xc)
        ph = math.degrees(math.atan2(Lc.imag, Lc.real))
        res.gain_crossovers.append(GainCrossover(math.exp(xc), ph, _wrap180(ph + 180.0)))

    # ---- phase crossovers: Im L changes sign while Re L < 0
    sinph = np.where(mag > 0, l.imag / np.where(mag > 0, mag, 1.0), 0.0)
    for k in _sign_changes(sinph):
        if not (l.real[k] < 0 or l.real[k + 1] < 0):
            continue
        xc = _root(lambda t: (lambda v: v.imag / abs(v) if v != 0 else 0.0)(at(t)),
                   x[k], x[k + 1], sinph[k])
        Lc = at(xc)
        if Lc.real >= 0:
            continue
        m = abs(Lc)
        gm = 1.0 / m
        res.phase_crossovers.append(PhaseCrossover(
            math.exp(xc), m, gm, 20.0 * math.log10(gm),
            "gain increase" if m < 1.0 else "gain reduction"))

    # ---- the Nyquist plot's ends: w = 0 (no pole at the origin) and w = inf
    if L.n_states:
        try:
            l0 = float(L.D[0, 0] - (L.C @ np.linalg.solve(L.A, L.B))[0, 0])
        except np.linalg.LinAlgError:
            l0 = None
        if l0 is not None and l0 < 0 and np.linalg.cond(L.A) < 1e12:
            m = -l0
            res.phase_crossovers.insert(0, PhaseCrossover(
                0.0, m, 1.0 / m, -20.0 * math.log10(m),
                "gain increase" if m < 1.0 else "gain reduction"))
    if L.D[0, 0] < 0:
        m = -float(L.D[0, 0])
        res.phase_crossovers.append(PhaseCrossover(
            math.inf, m, 1.0 / m, -20.0 * math.log10(m),
            "gain increase" if m < 1.0 else "gain reduction"))

    # ---- resonance peaks of |L| (lightly damped modes, zeta <= PEAK_ZETA)
    light = [lam for lam in poles if lam.imag > 0 and abs(lam.real) <= PEAK_ZETA * abs(lam)]
    for k in _local_maxima(logmag):
        r = minimize_scalar(lambda t: -math.log(abs(at(t)) or 1e-300),
                            bounds=(x[k - 1], x[k + 1]), method="bounded",
                            options={"xatol": 1e-12})
        xp = r.x if -r.fun >= logmag[k] else x[k]
        Lp = at(xp)
        wp = math.exp(xp)
        mdb = 20.0 * math.log10(abs(Lp))
        ph = math.degrees(math.atan2(Lp.imag, Lp.real))
        mode_w = mode_z = None
        if light:
            lam = min(light, key=lambda p: abs(p.imag - wp) / max(abs(p.real), 1e-300))
            if abs(lam.imag - wp) <= 20 * max(abs(lam.real), 1e-9 * abs(lam)):
                mode_w, mode_z = abs(lam), -lam.real / abs(lam)
        if mode_w is None:
            continue               # a broad maximum, not a mode's resonance
        if mdb < 0:
            kind, gmdb, pdist = "gain stabilized", -mdb, None
        else:
            kind, gmdb, pdist = "phase stabilized", None, abs(_wrap180(ph + 180.0))
        res.peaks.append(Peak(wp, mdb, ph, kind, gmdb, pdist, abs(1.0 + Lp), mode_w, mode_z))

    # ---- closed loop and Nyquist count
    _closed_loop(L, ev, poles, res)

    # ---- vector margin min |1 + L| and disk margin max |(1 - L)/(1 + L)|
    d1 = np.abs(1.0 + l)
    k = int(np.argmin(d1))
    xv, vm = _refine_extremum(lambda t: abs(1.0 + at(t)), x, k, minimize=True)
    res.vector_margin, res.vector_margin_frequency = vm, math.exp(xv)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.abs((1.0 - l) / (1.0 + l))
    k = int(np.nanargmax(f))
    xd, fmax = _refine_extremum(lambda t: (lambda v: abs((1 - v) / (1 + v)))(at(t)),
                                x, k, minimize=False)
    wd = math.exp(xd)
    Dinf = complex(L.D[0, 0])
    if Dinf != -1 and abs((1 - Dinf) / (1 + Dinf)) > fmax:      # omega -> infinity
        fmax, wd = abs((1 - Dinf) / (1 + Dinf)), math.inf
    if res.closed_loop_stable:
        res.disk = _disk(fmax, wd)
    else:
        res.disk = DiskMargin(0.0, None, 1.0, 1.0, 0.0, 0.0, 0.0)
        res.notes.append("disk margin is 0: the nominal closed loop is not stable")

    # ---- summaries
    inc = [p for p in res.phase_crossovers if p.kind == "gain increase"]
    red = [p for p in res.phase_crossovers if p.kind == "gain reduction"]
    if inc:
        p = min(inc, key=lambda p: p.gain_margin_db)
        res.gm_high_db, res.gm_high_frequency = p.gain_margin_db, p.frequency
    if red:
        p = max(red, key=lambda p: p.gain_margin_db)
        res.gm_low_db, res.gm_low_frequency = p.gain_margin_db, p.frequency
    if res.gain_crossovers:
        g = min(res.gain_crossovers, key=lambda g: abs(g.phase_margin_deg))
        res.pm_deg, res.pm_frequency = g.phase_margin_deg, g.frequency
    return res


def _sign_changes(v):
    """Indices k with a sign change (or an exact zero at k) between k, k+1."""
    v = np.asarray(v)
    ok = np.isfinite(v[:-1]) & np.isfinite(v[1:])
    s = np.sign(v)
    idx = np.flatnonzero(ok & ((s[:-1] * s[1:] < 0) | ((s[:-1] == 0) & (s[1:] != 0))))
    return idx.tolist()


def _root(fun, a, b, fa):
    """brentq on [a, b]; exact-zero ends handled."""
    if fa == 0:
        return a
    fb = fun(b)
    if fb == 0:
        return b
    fa2 = fun(a)
    if fa2 * fb > 0:
        # The grid evaluation saw a sign change that the point evaluation does
        # not (|L| within rounding of 1 at both ends: a near-tangent double
        # crossing).  Look for a genuine bracket inside; failing that, return
        # the point of the interval closest to a crossing.
        xs = np.linspace(a, b, 65)
        fs = [fun(t) for t in xs]
        for i in range(64):
            if fs[i] == 0:
                return float(xs[i])
            if fs[i] * fs[i + 1] < 0:
                return brentq(fun, xs[i], xs[i + 1], xtol=1e-14, rtol=4 * _EPS, maxiter=200)
        r = minimize_scalar(lambda t: abs(fun(t)), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-14})
        return float(r.x)
    return brentq(fun, a, b, xtol=1e-14, rtol=4 * _EPS, maxiter=200)


def _local_maxima(logmag, min_prominence=0.01 / 20 * math.log(10)):
    """Interior strict local maxima of log|L| with a small prominence."""
    from scipy.signal import find_peaks

    v = np.where(np.isfinite(logmag), logmag, -np.inf)
    peaks, _ = find_peaks(v, prominence=min_prominence)
    return [int(k) for k in peaks if 0 < k < v.size - 1]


def _refine_extremum(fun, x, k, minimize):
    """Refine a grid extremum at index k with a bounded scalar search."""
    a, b = x[max(k - 1, 0)], x[min(k + 1, x.size - 1)]
    fk = fun(x[k])
    if b <= a:
        return x[k], fk
    sign = 1.0 if minimize else -1.0
    r = minimize_scalar(lambda t: sign * fun(t), bounds=(a, b), method="bounded",
                        options={"xatol": 1e-12})
    if r.fun < sign * fk:
        return float(r.x), float(sign * r.fun)
    return float(x[k]), float(fk)


def _disk(fmax, wd):
    if fmax <= 0:
        return DiskMargin(math.inf, wd, 0.0, math.inf, -math.inf, math.inf, 180.0)
    alpha = 2.0 / fmax
    glow = (2.0 - alpha) / (2.0 + alpha)
    ghigh = (2.0 + alpha) / (2.0 - alpha) if alpha < 2.0 else math.inf
    return DiskMargin(alpha, wd, max(glow, 0.0), ghigh,
                      20 * math.log10(glow) if glow > 0 else -math.inf,
                      20 * math.log10(ghigh) if math.isfinite(ghigh) else math.inf,
                      math.degrees(2.0 * math.atan(alpha / 2.0)))


def _closed_loop(L, ev, poles, res):
    """Closed-loop eigenvalues, open-loop counts and the Nyquist check."""
    A, B, C, D = L.A, L.B, L.C, L.D
    n = A.shape[0]
    scale = max(1.0, float(np.linalg.norm(A, 1)) if n else 1.0)
    tol_re = 1e-10 * scale
    tol0 = math.sqrt(_EPS) * scale
    den = 1.0 + D[0, 0]
    if abs(den) <= 1e-12:
        res.notes.append("1 + D = 0: the closed loop is not well posed")
        res.closed_loop_stable = False
        return
    Acl = A - B @ C / den if n else A
    ecl = np.linalg.eigvals(Acl) if n else np.zeros(0, complex)
    ecl = ecl[np.lexsort((ecl.imag, ecl.real))]
    res.closed_loop_eigenvalues = [complex(e) for e in ecl]
    res.closed_loop_unstable = int(np.sum(ecl.real > tol_re))
    res.closed_loop_marginal = int(np.sum(np.abs(ecl.real) <= tol_re))
    res.closed_loop_stable = bool(res.closed_loop_unstable == 0
                                  and res.closed_loop_marginal == 0)
    res.closed_loop_max_real = float(ecl.real.max()) if n else None
    org = np.abs(poles) <= tol0
    axis = (~org) & (np.abs(poles.real) <= tol_re)
    res.open_loop_at_origin = int(org.sum())
    res.open_loop_on_imag_axis = int(axis.sum())
    res.open_loop_unstable = int(np.sum((~org) & (poles.real > tol_re)))
    if n == 0:
        res.nyquist_unstable, res.nyquist_consistent = 0, True
        return
    org_cl = np.abs(ecl) <= tol0
    axis_cl = (~org_cl) & (np.abs(ecl.real) <= tol_re)
    if axis.any() or axis_cl.any():
        res.notes.append("Nyquist count not checked: poles on the imaginary axis")
        return
    # arg(1 + L) = arg det(sI - Acl) - arg det(sI - A): over w in (0+, inf)
    # its change is (pi/2) [2 (P - Z) + (P0 - Z0)]
    roots = np.concatenate([poles[~org], ecl[~org_cl]])
    if roots.size == 0:
        res.nyquist_unstable = res.closed_loop_unstable
        res.nyquist_consistent = True
        return
    rmin, rmax = np.abs(roots).min(), np.abs(roots).max()
    wlo = max(1e-4 * rmin, 10 * tol0)
    whi = 1e4 * rmax
    grid = np.logspace(math.log10(wlo), math.log10(whi),
                       int(100 * math.log10(whi / wlo)) + 2)
    grid = _augment(grid, roots, wlo, whi, zeta_max=1.0)
    try:
        l = ev(grid, check=False)[:, 0, 0]
    except FlixpyError:
        res.notes.append("Nyquist count not checked: grid hit a pole")
        return
    ph = np.unwrap(np.angle(1.0 + l))
    dphi = ph[-1] - ph[0]
    P, P0, Z0 = res.open_loop_unstable, res.open_loop_at_origin, int(org_cl.sum())
    znyq = P + 0.5 * (P0 - Z0) - dphi / math.pi
    zr = int(round(znyq))
    res.nyquist_unstable = zr
    res.nyquist_consistent = bool(abs(znyq - zr) < 0.1 and zr == res.closed_loop_unstable)
    if not res.nyquist_consistent:
        res.notes.append(f"Nyquist count {znyq:.3f} unstable closed-loop poles "
                         f"(eigenvalues: {res.closed_loop_unstable})")


def loop_margins(open_loop_system: System, loop, closure_sign: float = +1,
                 omega=None) -> Margins:
    """Margins of one loop of a multi-loop open-loop system, others closed.

    Parameters
    ----------
    open_loop_system : System
        Square open-loop system, loops broken at the actuator input (Flixan
        "Open-Loop System": closed loop is ``u = +y``).
    loop : int or str
        1-based loop number, ``"roll"``/``"pitch"``/``"yaw"`` or an input label.
    closure_sign : {+1, -1}, optional
        Sign of the unity feedback that closes the loops (default +1).
    omega : array_like, optional
        Frequency grid (rad/s); default :func:`default_grid`.

    Returns
    -------
    Margins
        Margins of ``L = -closure_sign * G_loop`` (negative feedback).
    """
    i = loop_index(open_loop_system, loop)
    L = loop_transfer(open_loop_system, i + 1, closure_sign)
    res = margins(L, omega)
    res.title = open_loop_system.title
    res.loop = i + 1
    res.loop_name = open_loop_system.inputs[i]
    res.closure_sign = int(closure_sign)
    return res
