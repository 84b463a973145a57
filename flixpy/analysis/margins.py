"""Stability margins of a SISO negative-feedback loop, every crossing found.

``margins(L)`` takes the loop transfer ``L`` of the NEGATIVE-feedback
convention (closed loop ``1 + L = 0``; see :mod:`flixpy.analysis.loops` for
how Flixan's positive ``+I`` closure maps onto it) and reports, like
MATLAB's ``allmargin``, over the whole frequency axis ``0 <= w <= inf``:

* every gain crossover (``|L| = 1``) with its phase margin (the signed
  distance of the phase from the nearest odd multiple of -180 deg; its
  sign is the direction, lag or lead, of the phase change that reaches
  -180 deg) and its delay margin;
* every phase crossover (``L`` real and negative) with its gain margin,
  including the ends of the Nyquist plot ``w = 0`` (``L(0) < 0``, no pole at
  the origin) and ``w = inf`` (``D < 0``): gain-reduction margins
  (``|L| > 1``, negative dB) and gain-increase margins (``|L| < 1``), each
  with the change of the number of unstable closed-loop poles when the loop
  gain rises through it;
* the resonance peaks of ``|L|`` (slosh, flex) with the eigenvalue that
  produces each (largest modal curvature term ``|R_i| / |jw - l_i|^3``,
  within three half-power bandwidths of the mode and at least the curvature
  of the rest of L there; one peak per mode) and its class (rigid / aero /
  slosh / flex / actuator / control) from the state labels; every local maximum of ``|L|`` (``gain_maxima``, broad humps
  too), from which :meth:`Margins.largest_gain` finds the largest ``|L|``
  over a band;
* the balanced (skew 0) disk margin and the vector margin ``min |1 + L|``;
* the open- and closed-loop eigenvalues classified by
  :mod:`flixpy.spectrum` (scale-aware, per eigenvalue) and an
  integer Nyquist count on a contour indented around the open-loop poles on
  the imaginary axis, checked against the closed-loop eigenvalues.

Crossings are bracketed on a frequency grid (the given grid, extended to two
decades beyond the slowest and fastest pole, dense around lightly damped
poles and zeros) evaluated by the modal form of one eigen-decomposition of
the balanced state matrix (:class:`flixpy.analysis.loop_eval.LoopEvaluator`,
checked against an exact Hessenberg solve; where the check fails, by
:class:`flixpy.analysis.freq.FrequencyEvaluator`).  Every crossing, peak and
extremum is then refined for all brackets at once by a safeguarded Newton
iteration in ``log w`` on that form and polished by Newton steps on the exact
solve (refined in extended precision where it cancels), whose values are
reported, so the values do not depend on the grid spacing; a bracket where
the iteration finds nothing goes to the scalar search (``brentq``,
``minimize_scalar``) on the exact solve.  Frequencies are in rad/s, phases in degrees, gains as ratios
and in dB (``20 log10``), delays in seconds.  See docs/analysis.md.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
import scipy.linalg
from scipy.optimize import brentq, minimize_scalar

from ..errors import FlixpyError
from ..model import System
from .freq import FrequencyEvaluator, default_grid, one_blas_thread
from .loop_eval import LoopEvaluator
from .loops import AXIS_LOOPS, loop_index, loop_transfer
from ..spectrum import Spectrum, balance, spectrum

__all__ = ["margins", "loop_margins", "Margins", "GainCrossover", "PhaseCrossover",
           "Peak", "GainMaximum", "DiskMargin", "PEAK_ZETA", "pm_direction", "pm_text"]

_EPS = np.finfo(float).eps
#: A local maximum of |L| is a resonance peak when the eigenvalue producing
#: it has a damping ratio up to this.
PEAK_ZETA = 0.2
#: ... and the maximum lies within this many half-bandwidths |Re l| of it
#: (three half-power bandwidths 2 |Re l|).
PEAK_BAND = 6.0
#: The search covers this many decades below the slowest and above the
#: fastest pole (open or closed loop, origin excluded), beyond the grid.
SEARCH_DECADES = 2.0
#: Points per decade of the grid extension and of the Nyquist path.
EXTENSION_DENSITY = 100
#: :attr:`Margins.convention` of :func:`margins`: the system handed over is L.
SISO_CONVENTION = "the system is the loop transfer L (negative feedback, closed loop 1 + L = 0)"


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
        Signed distance of the phase from the nearest odd multiple of
        -180 deg, ``wrap(phase + 180)`` in (-180, 180]: positive when extra
        phase LAG of that many degrees moves this crossing onto -1, negative
        when extra phase LEAD of ``|PM|`` does (see docs/analysis.md for what
        that means on a conditionally stable loop).
    delay_margin : float
        Pure delay (s) that moves this crossing onto -1:
        ``(PM mod 360 deg, in rad) / frequency`` (MATLAB ``allmargin``).
    phase_margin_direction : str
        ``"lag"`` (PM > 0), ``"lead"`` (PM < 0) or ``"none"`` (PM = 0, the
        crossing is on -1): the direction of the phase change of ``|PM|``
        degrees that reaches -180 deg (:func:`pm_direction`).
    """

    frequency: float
    phase_deg: float
    phase_margin_deg: float
    delay_margin: float = math.inf
    phase_margin_direction: str = field(init=False, default="none")

    def __post_init__(self):
        self.phase_margin_direction = pm_direction(self.phase_margin_deg)


def pm_direction(pm_deg: float) -> str:
    """The direction of the phase change that moves a gain crossover onto -1.

    Parameters
    ----------
    pm_deg : float
        Signed phase margin, ``wrap(phase + 180)`` in (-180, 180] degrees.

    Returns
    -------
    str
        ``"lag"`` when ``pm_deg > 0`` (extra phase lag of ``pm_deg`` reaches
        -180 deg), ``"lead"`` when ``pm_deg < 0`` (extra lead of ``|pm_deg|``
        does), ``"none"`` at 0 (the crossing is on -1).
    """
    return "lag" if pm_deg > 0 else "lead" if pm_deg < 0 else "none"


def pm_text(pm_deg: float, spec: str = ".3f") -> str:
    """A phase margin for people: ``"35.040 deg lead"`` for PM = -35.04
    (its size and the direction of :func:`pm_direction`; ``"0 deg"`` on -1)."""
    d = pm_direction(pm_deg)
    return f"{format(abs(pm_deg), spec)} deg" + ("" if d == "none" else f" {d}")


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
        ``1/|L|``: the factor on the loop gain that puts this crossing on -1
        (a closed-loop pole on the imaginary axis at ``frequency``).
    gain_margin_db : float
        ``-20 log10 |L|``; negative for a gain-reduction margin.
    kind : str
        ``"gain increase"`` (``|L| < 1``) or ``"gain reduction"``
        (``|L| > 1``).
    stability_change : int or None
        Change of the number of unstable closed-loop poles when the loop
        gain rises through ``gain_margin`` (+2/-2 for a complex pair, +1/-1
        for a real pole at ``w = 0`` or ``inf``); None when the crossing is
        tangent (no change to first order).
    """

    frequency: float
    magnitude: float
    gain_margin: float
    gain_margin_db: float
    kind: str
    stability_change: int | None = None


@dataclass
class Peak:
    """A resonance peak: a local maximum of ``|L|`` produced by a lightly
    damped eigenvalue (slosh, flex, ...).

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
    attenuation_db : float
        ``-magnitude_db``: how far the peak lies below 0 dB (negative when
        above).  Not a gain margin: that is found at the phase crossovers.
    phase_distance_deg : float
        Distance of the peak's phase from the nearest odd multiple of
        -180 deg, in [0, 180].
    distance : float
        ``|1 + L|`` at the peak, the distance from the critical point.
    mode_eigenvalue : complex
        The open-loop eigenvalue that produces the peak.
    mode_frequency, mode_damping : float
        Its natural frequency (rad/s) and damping ratio.
    mode_class : str
        ``rigid``, ``aero``, ``slosh``, ``flex``, ``actuator``, ``control``
        or ``other``, from the state labels weighted by participation
        (:meth:`flixpy.spectrum.Spectrum.mode_class`).
    mode_state : str
        Label of the state that participates most in that eigenvalue.
    """

    frequency: float
    magnitude_db: float
    phase_deg: float
    kind: str
    attenuation_db: float
    phase_distance_deg: float
    distance: float
    mode_eigenvalue: complex = 0j
    mode_frequency: float | None = None
    mode_damping: float | None = None
    mode_class: str = "other"
    mode_state: str = ""


@dataclass
class GainMaximum:
    """A local maximum of ``|L|``: a resonance peak or a broad hump.

    Attributes
    ----------
    frequency : float
        rad/s, refined between grid points on the exact response.
    magnitude_db : float
        ``20 log10 |L|`` there; ``inf`` at an undamped mode (a pole on the
        imaginary axis).
    """

    frequency: float
    magnitude_db: float


@dataclass
class DiskMargin:
    """Balanced (skew sigma = 0) loop-at-a-time disk margin.

    ``alpha = 2 / sup_w |(1 - L)/(1 + L)| = 1 / sup_w |S - 1/2|``
    (Seiler, Packard & Gahinet, "An Introduction to Disk Margins", IEEE
    Control Systems Magazine 40(5), 2020, eq. for sigma = 0; MATLAB
    ``diskmargin``), the supremum over ``0 <= w <= inf``.  The loop tolerates
    simultaneous gain and phase variations ``f`` in the disk with real-axis
    interval ``[gain_low, gain_high] = [(2 - alpha)/(2 + alpha),
    (2 + alpha)/(2 - alpha)]``, or pure phase variations of
    ``+-phase_deg = 2 atan(alpha/2)``.  Zero when the nominal closed loop is
    not stable.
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
    0 dB), ``pm_deg``/``pm_frequency``/``pm_direction`` (phase margin of
    smallest magnitude, signed, and the direction, ``"lag"`` or ``"lead"``,
    of the phase change that reaches -180 deg: :func:`pm_direction`),
    ``delay_margin``/``delay_margin_frequency`` (smallest delay margin).
    ``convention`` says how L was formed from the system (the system is L
    itself, or ``L = -closure_sign * G`` of a loop opened at its break).
    ``omega_min``/``omega_max`` are the given grid's ends,
    ``search_min``/``search_max`` the frequencies actually searched.
    ``gain_maxima`` holds every local maximum of ``|L|`` searched (the
    ``peaks`` are those a lightly damped mode produces), ``transfer`` the
    loop transfer L itself (not in :meth:`to_dict`), with which
    :meth:`largest_gain` evaluates the ends of a band.  ``response`` is
    ``(omega, L(j omega))`` on the search grid between ``omega_min`` and
    ``omega_max`` (the given grid with the dense points added around lightly
    damped poles and zeros, poles on the axis left out; not in
    :meth:`to_dict`): what a chart of the loop draws, without evaluating L
    again.
    """

    title: str
    omega_min: float
    omega_max: float
    n_points: int
    search_min: float = 0.0
    search_max: float = math.inf
    gain_crossovers: list = field(default_factory=list)
    phase_crossovers: list = field(default_factory=list)
    peaks: list = field(default_factory=list)
    gain_maxima: list = field(default_factory=list)
    disk: DiskMargin | None = None
    vector_margin: float | None = None
    vector_margin_frequency: float | None = None
    gm_high_db: float | None = None
    gm_high_frequency: float | None = None
    gm_low_db: float | None = None
    gm_low_frequency: float | None = None
    pm_deg: float | None = None
    pm_frequency: float | None = None
    pm_direction: str | None = None
    delay_margin: float | None = None
    delay_margin_frequency: float | None = None
    static_gain: float | None = None
    origin_pole_order: int = 0
    open_loop_states: int = 0
    open_loop_unstable: int = 0
    open_loop_at_origin: int = 0
    open_loop_on_imag_axis: int = 0
    open_loop_unstable_poles: list = field(default_factory=list)
    closed_loop_eigenvalues: list = field(default_factory=list)
    closed_loop_unstable: int = 0
    closed_loop_marginal: int = 0
    closed_loop_at_origin: int = 0
    closed_loop_verdict: str = "unstable"
    closed_loop_stable: bool = False
    closed_loop_max_real: float | None = None
    nyquist_encirclements: int | None = None
    nyquist_unstable: int | None = None
    nyquist_consistent: bool | None = None
    loop: int | None = None
    loop_name: str | None = None
    axis: str | None = None
    closure_sign: int | None = None
    convention: str = SISO_CONVENTION
    notes: list = field(default_factory=list)
    transfer: System | None = field(default=None, repr=False, compare=False)
    response: tuple | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict:
        """JSON-serializable dictionary (non-finite numbers become None,
        complex numbers ``[re, im]`` pairs), without ``transfer`` and
        ``response``."""
        d = asdict(replace(self, transfer=None, response=None))
        del d["transfer"], d["response"]
        return _jsonable(d)

    def __repr__(self) -> str:                      # the summary; .table() has it all
        from .frames import margins_repr
        return margins_repr(self)

    def _repr_html_(self) -> str:
        from .frames import margins_html
        return margins_html(self)

    def to_frame(self):
        """Every crossing and peak as a pandas DataFrame (:func:`.frames.margins_frame`)."""
        from .frames import margins_frame
        return margins_frame(self)

    def band_gains(self, lo: float = 0.0, hi: float = math.inf) -> list[GainMaximum]:
        """The candidates for the largest ``|L|`` over the band ``lo <= w < hi``.

        ``|L|`` is continuous between poles on the imaginary axis, so its
        supremum over the band is at a local maximum inside it or at one of its
        ends: the band's ``gain_maxima``, then ``|L|`` at ``lo`` and at ``hi``
        (the supremum of a half-open band includes the limit at ``hi``; at
        ``hi = inf`` it is ``|D|``).  The ends are evaluated by a dense solve of
        ``(jw I - A) x = B`` on the balanced loop transfer; ``w = 0`` is the
        static gain (infinite with a pole at the origin).

        Parameters
        ----------
        lo, hi : float
            Band in rad/s, ``0 <= lo < hi <= inf``.

        Returns
        -------
        list of GainMaximum
            In frequency order, the ends included.

        Raises
        ------
        FlixpyError
            If the margins carry no loop transfer (not made by :func:`margins`).
        """
        if self.transfer is None:
            raise FlixpyError(f"margins of '{self.title}' carry no loop transfer to evaluate "
                              "|L| at the ends of a band")
        inside = [g for g in self.gain_maxima if lo <= g.frequency < hi]
        return [self._gain_at(lo)] + inside + [self._gain_at(hi)]

    def largest_gain(self, lo: float = 0.0, hi: float = math.inf) -> GainMaximum:
        """The largest ``|L|`` over the band ``lo <= w < hi`` and where it is
        (the first of :meth:`band_gains` that reaches it)."""
        gains = self.band_gains(lo, hi)
        return max(gains, key=lambda g: g.magnitude_db)

    def _gain_at(self, w: float) -> GainMaximum:
        """``|L(jw)|`` in dB at one frequency (0 and inf included)."""
        L = self.transfer
        if w == math.inf:
            return GainMaximum(w, _db(float(L.D[0, 0])))
        if w == 0.0:
            l0 = self.static_gain
            return GainMaximum(0.0, math.inf if l0 is None else _db(l0))
        try:
            v = complex(_Balanced(L)(1j * w)[0])
        except np.linalg.LinAlgError:          # a pole on the imaginary axis at w
            v = complex(math.inf, 0.0)
        return GainMaximum(w, _db(v))

    def table(self) -> str:
        """Text table of all margins, for people."""
        out = [f"Stability margins: {self.title}"]
        out.append(f"  {self.convention}")
        out.append(f"  searched {self.search_min:.4g} .. {self.search_max:.4g} rad/s and "
                   f"w = 0, inf ({self.n_points} points; grid {self.omega_min:.4g} .. "
                   f"{self.omega_max:.4g} rad/s)")
        out.append(f"  closed loop {self.closed_loop_verdict.upper()}: "
                   f"{self.closed_loop_unstable} unstable, {self.closed_loop_marginal} on the "
                   f"imaginary axis, {self.closed_loop_at_origin} at the origin (neutral) of "
                   f"{len(self.closed_loop_eigenvalues)} eigenvalues (largest real part "
                   f"{_fmt(self.closed_loop_max_real, '.6g')})")
        unst = ", ".join(_fmt_complex(p, pair=True) for p in self.open_loop_unstable_poles[:6])
        more = ", ..." if len(self.open_loop_unstable_poles) > 6 else ""
        out.append(f"  open loop: {self.open_loop_unstable} unstable poles"
                   + (f" ({unst}{more})" if unst else "")
                   + f", {self.open_loop_at_origin} at the origin, "
                   f"{self.open_loop_on_imag_axis} on the imaginary axis")
        if self.nyquist_unstable is None:
            out.append("  Nyquist count: not checked (see notes)")
        else:
            word = "consistent" if self.nyquist_consistent else "INCONSISTENT"
            out.append(f"  Nyquist: 1 + L encircles 0 {self.nyquist_encirclements} times "
                       f"counterclockwise -> {self.nyquist_unstable} unstable closed-loop "
                       f"poles (P - N); eigenvalues: {self.closed_loop_unstable} -> {word}")
        out.append("")
        out += _section("Gain crossovers          freq (rad/s)   phase (deg)   PM (deg, lag/lead "
                        "to -180)  delay margin (s)",
                        [f"{g.frequency:12.6g} {g.phase_deg:13.3f} "
                         f"{pm_text(g.phase_margin_deg):>23s}  "
                         f"{_fmt(g.delay_margin, '.4g'):>14s}" for g in self.gain_crossovers])
        out += _section("Phase crossovers         freq (rad/s)   |L|           GM (dB)   kind"
                        "            unstable poles as gain rises",
                        [f"{_fmt(p.frequency, '12.6g'):>12s} {p.magnitude:13.5g} "
                         f"{p.gain_margin_db:9.3f}   {p.kind:<15s} "
                         + ("" if p.stability_change is None else f"{p.stability_change:+d}")
                         for p in self.phase_crossovers])
        out += _section("Peaks                    freq (rad/s)   |L| (dB)   phase (deg)  "
                        "stabilization, mode", [_peak_row(k) for k in self.peaks])
        out.append("")
        out.append(f"  Gain margin (increase)  {_fmt(self.gm_high_db, '.3f')} dB at "
                   f"{_fmt(self.gm_high_frequency, '.6g')} rad/s")
        out.append(f"  Gain margin (reduction) {_fmt(self.gm_low_db, '.3f')} dB at "
                   f"{_fmt(self.gm_low_frequency, '.6g')} rad/s")
        if self.pm_deg is None:
            out.append("  Phase margin            - (no gain crossover)")
        else:
            out.append(f"  Phase margin            {pm_text(self.pm_deg)} at "
                       f"{_fmt(self.pm_frequency, '.6g')} rad/s (signed PM {self.pm_deg:+.3f}: "
                       f"{_PM_MEANING[self.pm_direction]})")
        out.append(f"  Delay margin            {_fmt(self.delay_margin, '.4g')} s at "
                   f"{_fmt(self.delay_margin_frequency, '.6g')} rad/s")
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


#: What the sign of the summary phase margin means, for :meth:`Margins.table`.
_PM_MEANING = {"lag": "that much extra phase lag puts the crossing on -1",
               "lead": "that much extra phase LEAD puts the crossing on -1",
               "none": "the crossing is on -1"}


def _section(heading: str, rows: list[str]) -> list[str]:
    """Lines of one section of :meth:`Margins.table`: its heading, then its
    rows in the value columns, or "(none)"."""
    return [f"  {heading}"] + ([f"  {'':24s} {r}" for r in rows] or ["  (none)"])


def _peak_row(k: Peak) -> str:
    st = (f"gain: {k.attenuation_db:.2f} dB below 0 dB" if k.kind == "gain stabilized"
          else f"phase: {k.phase_distance_deg:.1f} deg from -180")
    mode = (f"{k.mode_class} {_fmt_complex(k.mode_eigenvalue)} "
            f"(zeta {k.mode_damping:.3g}; {k.mode_state})")
    return f"{k.frequency:12.6g} {k.magnitude_db:10.3f} {k.phase_deg:12.3f}  {st}; {mode}"


def _fmt(v, spec):
    if v is None:
        return "-"
    if isinstance(v, float) and not math.isfinite(v):
        return "inf" if v > 0 else "-inf"
    return format(v, spec)


def _fmt_complex(z, pair=False) -> str:
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:+.4g}"
    if pair:
        return f"{z.real:+.4g}\u00b1{abs(z.imag):.4g}j"
    return f"{z.real:+.4g}{z.imag:+.4g}j"


def _jsonable(obj):
    if isinstance(obj, dict):
        return {k: _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, np.ndarray)):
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
    if isinstance(obj, np.str_):
        return str(obj)
    return obj


def _db(v) -> float:
    """``20 log10 |v|`` (``-inf`` at 0, ``inf`` at infinity)."""
    a = abs(v)
    return 20.0 * math.log10(a) if a > 0 else -math.inf


def _wrap180(deg):
    """Wrap degrees to (-180, 180]."""
    d = math.fmod(deg + 180.0, 360.0)
    if d <= 0.0:
        d += 360.0
    return d - 180.0


def _augment(grid, roots, lo, hi, zeta_max=0.1):
    """Grid plus dense points around lightly damped roots in range."""
    roots = np.asarray(roots, complex)
    wd = np.abs(roots.imag)
    sig = np.abs(roots.real)
    with np.errstate(invalid="ignore"):
        keep = (wd > 0) & (lo <= wd) & (wd <= hi) & ~(sig > zeta_max * np.abs(roots))
    if not keep.any():
        return grid
    wd = wd[keep]
    sig = np.maximum(sig[keep], 1e-9 * wd)
    extra = wd[:, None] + sig[:, None] * _SINH_OFFSETS[None, :]
    pts = np.concatenate([grid, extra.ravel()])
    pts = pts[(pts >= lo) & (pts <= hi)]
    return np.unique(pts)


#: Offsets (in half-bandwidths) of the dense points :func:`_augment` adds.
_SINH_OFFSETS = np.sinh(np.linspace(-7.0, 7.0, 81))


def _zeros_siso(A, B, C, D):
    """Finite transmission zeros of a SISO state-space system."""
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


class _Balanced:
    """Balanced realization of a SISO L for evaluations off the axis."""

    def __init__(self, L: System):
        self.n = L.n_states
        self.D = float(L.D[0, 0])
        if self.n:
            Ab, T = balance(L.A)
            Tinv = T.T.copy()
            nz = Tinv != 0.0
            Tinv[nz] = 1.0 / Tinv[nz]
            self.A, self.B, self.C = Ab, (Tinv @ L.B)[:, 0], (L.C @ T)[0]

    def __call__(self, s) -> np.ndarray:
        """L(s) at complex s by dense solves of (s I - A) x = B."""
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        if self.n == 0:
            return np.full(s.shape, self.D, dtype=complex)
        M = s[:, None, None] * np.eye(self.n) - self.A[None, :, :]
        x = np.linalg.solve(M, np.broadcast_to(self.B.astype(complex), (s.size, self.n))[..., None])
        return x[..., 0] @ self.C + self.D


def margins(L: System, omega=None) -> Margins:
    """All stability margins of a SISO negative-feedback loop transfer.

    Parameters
    ----------
    L : System
        SISO loop transfer, negative-feedback convention (closed loop
        ``x' = (A - B (1 + D)^-1 C) x``).  Its state labels name the modes
        that produce the resonance peaks.
    omega : array_like, optional
        Frequency grid in rad/s (positive); default :func:`default_grid`.
        The search also covers two decades beyond the slowest and fastest
        poles and the ends ``w = 0`` and ``w = inf``; dense points are added
        around lightly damped poles and zeros.

    Returns
    -------
    Margins

    Raises
    ------
    FlixpyError
        If L is not SISO or the grid is invalid (NaN, non-positive).
    """
    with one_blas_thread():        # once for the many small evaluations below
        return _margins(L, omega)


def _margins(L: System, omega, cl_all: Spectrum | None = None) -> Margins:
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
    n = L.n_states
    ol = spectrum(L.A)
    res = Margins(title=L.title, omega_min=lo, omega_max=hi, n_points=0, open_loop_states=n)
    res.open_loop_unstable = ol.n_unstable
    res.open_loop_at_origin = ol.n_origin
    res.open_loop_on_imag_axis = ol.n_axis
    res.open_loop_unstable_poles = [complex(p) for p in ol.eigenvalues[ol.mask("unstable")]
                                    if p.imag >= 0]
    cl = _closed_loop(L, res, cl_all)
    D = float(L.D[0, 0])

    # ---- the frequencies searched
    zeros = _zeros_siso(L.A, L.B, L.C, L.D)
    roots = ol.eigenvalues[~ol.mask("origin")]
    if cl is not None:
        roots = np.concatenate([roots, cl.eigenvalues[~cl.mask("origin")]])
    extent0 = float(np.max(np.abs(ol.eigenvalues[ol.mask("origin")]), initial=0.0))
    mags = np.abs(roots)
    mags = mags[mags > 0]
    w_low = min(lo, 10.0 ** -SEARCH_DECADES * float(mags.min())) if mags.size else lo
    w_low = max(w_low, 100.0 * extent0) if extent0 > 0 else w_low
    w_low = min(w_low, lo)
    w_high = max(hi, 10.0 ** SEARCH_DECADES * float(mags.max())) if mags.size else hi
    parts = [w]
    if w_low < lo:
        parts.append(np.geomspace(w_low, lo, _count(w_low, lo)))
    if w_high > hi:
        parts.append(np.geomspace(hi, w_high, _count(hi, w_high)))
    light = np.concatenate([ol.eigenvalues, zeros] + ([cl.eigenvalues] if cl is not None else []))
    grid = _augment(np.unique(np.concatenate(parts)), light, w_low, w_high)
    grid = _off_poles(grid, ol)
    res.search_min, res.search_max, res.n_points = float(grid[0]), float(grid[-1]), int(grid.size)
    inside = (grid >= lo) & (grid <= hi)
    if not inside.any():
        # an imaginary-axis eigenvalue whose real part is uncertain by more than the grid's
        # span (a dispersed flex damping of 1e25 gives entries from 1e-24 to 1e26)
        raise FlixpyError(f"every frequency of the grid ({lo:.4g}..{hi:.4g} rad/s) lies within the "
                          "uncertainty of an open-loop eigenvalue on the imaginary axis: the "
                          "model's entries span too wide a range for its margins", title=L.title)
    # modal grid (checked against the exact solve on the given grid), else the
    # frequency-response engine with its own accuracy check and fallback
    lev = LoopEvaluator(L, ol)
    l = lev.grid(grid, inside)
    if l is not None:
        def on_axis(ws):
            return lev.modal(np.asarray(ws, float))
    else:
        l = np.empty(grid.size, complex)
        try:
            # the built-in accuracy check judges the given grid; beyond it (a few
            # decades past the fastest pole, |L| tiny) relative accuracy is moot
            ev = FrequencyEvaluator(L.A, L.B, L.C, L.D)
            l[inside] = ev(grid[inside])[:, 0, 0]
            if not inside.all():
                l[~inside] = ev(grid[~inside], check=False)[:, 0, 0]
        except FlixpyError as exc:
            raise exc.located(title=L.title)
        if ev.info.fallback:
            res.notes.append("frequency response used the Schur fallback "
                             f"(check deviation {ev.info.check_error:.2g})")

        lev.fallback = ev

        def on_axis(ws):
            return ev(np.asarray(ws, float), check=False)[:, 0, 0]
    res.response = (grid[inside], l[inside])
    at = lev.at

    # brackets holding an undamped open-loop pole: L passes through infinity
    # there, which changes signs without crossing anything
    wpoles = np.abs(ol.eigenvalues[ol.mask("axis")].imag)

    def at_pole(k):
        return bool(np.any((wpoles >= grid[k]) & (wpoles <= grid[k + 1])))

    x = np.log(grid)
    mag = np.abs(l)
    with np.errstate(divide="ignore"):
        logmag = np.log(mag)

    # ---- gain crossovers: sign changes of log|L|
    ks = [k for k in _sign_changes(logmag) if not at_pole(k)]
    for k, xc, Lc, _ in _crossings(lev, "gain", x, ks, logmag,
                                   lambda t: math.log(abs(at(t)) or 1e-300)):
        wc = math.exp(xc)
        ph = math.degrees(math.atan2(Lc.imag, Lc.real))
        pm = _wrap180(ph + 180.0)
        lag = pm if pm >= 0 else pm + 360.0
        res.gain_crossovers.append(GainCrossover(wc, ph, pm, math.radians(lag) / wc))

    # ---- phase crossovers: Im L changes sign while Re L < 0
    sinph = np.where(mag > 0, l.imag / np.where(mag > 0, mag, 1.0), 0.0)
    ks = [k for k in _sign_changes(sinph)
          if (l.real[k] < 0 or l.real[k + 1] < 0) and not at_pole(k)]
    def sin_phase(t):
        v = at(t)
        return v.imag / abs(v) if v != 0 else 0.0

    for k, xc, Lc, dldw in _crossings(lev, "phase", x, ks, sinph, sin_phase):
        if not (Lc.real < 0 and math.isfinite(abs(Lc))) or abs(Lc.imag) > 1e-6 * abs(Lc):
            continue                     # the sign change was a pole, not a crossing
        wc = math.exp(xc)
        change = _change_at(at, xc, Lc) if dldw is None else _change_from(Lc, dldw)
        res.phase_crossovers.append(_phase_crossover(wc, abs(Lc), change))

    # ---- the Nyquist plot's ends: w = 0 and w = inf
    l0, dl0, order = _static(L, ol, w_low)
    res.static_gain, res.origin_pole_order = l0, order
    if l0 is not None and l0 < 0:
        ch = None if dl0 is None or dl0 == 0 else (1 if dl0 > 0 else -1)
        res.phase_crossovers.insert(0, _phase_crossover(0.0, -l0, ch))
    if D < 0 and n:             # (a static gain's plot is one point: reported at w = 0)
        cb = float((L.C @ L.B)[0, 0])
        ch = None if cb == 0 else (1 if cb > 0 else -1)
        res.phase_crossovers.append(_phase_crossover(math.inf, -D, ch))

    # ---- local maxima of |L| and the resonance peaks among them, tagged with
    # the eigenvalue producing each
    maxima = _gain_maxima(ol, at, x, logmag, lev)
    res.gain_maxima = [GainMaximum(wp, _db(Lp)) for wp, Lp, _ in maxima]
    res.transfer = L
    _peaks(L, ol, lev.at_fast, maxima, res)

    # ---- Nyquist count on the indented contour
    if cl is not None:
        _nyquist(L, on_axis, ol, cl, res, (grid, l))

    # ---- vector margin min |1 + L| and disk margin sup |(1 - L)/(1 + L)|
    d1 = np.abs(1.0 + l)
    k = int(np.argmin(d1))
    xv, vm = _extremum(lev, ((1.0, 1.0, 1.0),), x, k, False,
                       lambda t: abs(1.0 + at(t)), lambda v: abs(1.0 + v), l[k])
    res.vector_margin, res.vector_margin_frequency = vm, math.exp(xv)
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.abs((1.0 - l) / (1.0 + l))
    k = int(np.nanargmax(np.where(np.isfinite(f), f, np.inf)))
    xd, fmax = _extremum(lev, ((1.0, 1.0, -1.0), (-1.0, 1.0, 1.0)), x, k, True,
                         lambda t: _disk_ratio(at(t)), _disk_ratio, l[k])
    wd = math.exp(xd)
    for wend, lend in ((0.0, l0), (math.inf, D)):      # the ends of the axis
        if lend is None:
            continue
        if abs(1.0 + lend) < vm:
            res.vector_margin, res.vector_margin_frequency = abs(1.0 + lend), wend
        fend = _disk_ratio(lend)
        if fend > fmax:
            fmax, wd = fend, wend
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
        res.pm_direction = g.phase_margin_direction
        g = min(res.gain_crossovers, key=lambda g: g.delay_margin)
        res.delay_margin, res.delay_margin_frequency = g.delay_margin, g.frequency
    return res


def _disk_ratio(v) -> float:
    """|(1 - L)/(1 + L)|, infinite on the critical point."""
    den = 1.0 + v
    return abs((1.0 - v) / den) if den != 0 and math.isfinite(abs(v)) else math.inf


def _count(a, b):
    return max(int(EXTENSION_DENSITY * math.log10(b / a)) + 2, 2)


def _off_poles(grid, ol: Spectrum):
    """Drop grid points that sit on an open-loop pole on the imaginary axis."""
    on = ol.eigenvalues[ol.mask("axis", "origin")]
    if on.size == 0:
        return grid
    keep = np.ones(grid.size, bool)
    for lam in on:
        keep &= np.abs(grid - abs(lam.imag)) > 1e-9 * np.maximum(grid, 1.0) + abs(lam.real)
    return grid[keep]


def _phase_crossover(w, m, change):
    gm = 1.0 / m
    return PhaseCrossover(w, m, gm, -20.0 * math.log10(m),
                          "gain increase" if m < 1.0 else "gain reduction", change)


def _change_at(at, xc, Lc):
    """Change of the unstable closed-loop pole count (+-2) as the gain rises
    through a phase crossover at w = exp(xc) where L = Lc < 0.

    The closed-loop root ``s(k)`` of ``1 + k L(s) = 0`` through ``j w`` moves
    with ``ds/dk = -L / (k L'(s)) = j L^2 / (dL/dw)``.
    """
    h = 1e-6
    wc = math.exp(xc)
    dldw = (at(xc + h) - at(xc - h)) / (2.0 * h * wc)
    if dldw == 0:
        return None
    dsdk = 1j * Lc * Lc / dldw
    if abs(dsdk.real) <= 1e-8 * abs(dsdk):
        return None
    return 2 if dsdk.real > 0 else -2


def _change_from(Lc, dldw):
    """:func:`_change_at` with the derivative ``dL/dw`` given (exact solve)."""
    if dldw == 0 or not np.isfinite(dldw):
        return None
    dsdk = 1j * Lc * Lc / dldw
    if abs(dsdk.real) <= 1e-8 * abs(dsdk):
        return None
    return 2 if dsdk.real > 0 else -2


def _crossings(lev, kind, x, ks, fgrid, scalar_fun):
    """Refined crossings of the brackets ``[x[k], x[k+1]]``, ``k`` in ``ks``:
    ``(k, log w, L, dL/dw)`` in bracket order, by the vectorized Newton
    iteration and exact polish (:func:`_newton_roots`); a bracket where that
    finds no sign change (a near-tangent double crossing) goes to the scalar
    search :func:`_root` on ``scalar_fun`` (then ``dL/dw`` is None)."""
    if not ks:
        return []
    ks = np.asarray(ks, int)
    a, b = x[ks], x[ks + 1]
    xr = _newton_roots(lev, kind, a, b)
    good = np.isfinite(xr)
    xp = Lp = Lwp = None
    if good.any():
        xp, Lp, Lwp = _polish_roots(lev, kind, xr[good], a[good], b[good])
    out, j = [], 0
    for i, k in enumerate(ks):
        if good[i]:
            out.append((int(k), float(xp[j]), complex(Lp[j]), complex(Lwp[j])))
            j += 1
        else:
            xc = _root(scalar_fun, x[k], x[k + 1], fgrid[k])
            out.append((int(k), xc, lev.at(xc), None))
    return out


#: A refined extremum is kept unless it is worse than the grid point by more
#: than this (relative; the grid's values carry the modal form's error).
GRID_VALUE_TOL = 1e-9
#: Grid points closer than this in ``log w`` (the dense points that
#: :func:`_augment` puts around a root on the imaginary axis are ~1e-6 apart)
#: do not bound an extremum's bracket.
BRACKET_GAP = 1e-5


def _bracket(x, k):
    """``(x[i], x[j])``, the grid neighbours of the extremum at ``x[k]``,
    passing over points within :data:`BRACKET_GAP` of it: which of two nearly
    equal points is the grid's extremum is decided by rounding."""
    i = max(k - 1, 0)
    while i > 0 and x[k] - x[i] < BRACKET_GAP:
        i -= 1
    j = min(k + 1, x.size - 1)
    while j < x.size - 1 and x[j] - x[k] < BRACKET_GAP:
        j += 1
    return x[i], x[j]


def _extremum(lev, terms, x, k, maximize, fun, value, lk):
    """:func:`_refine_extremum` by the vectorized Newton iteration on
    ``sum c log|alpha + beta L|`` (``terms``, see :func:`_ext_fd`); ``fun``
    is the (exact) value at ``log w``, ``value(L)`` the same of a given ``L``
    and ``lk`` the grid's ``L`` at ``x[k]``; the scalar search where the
    bracket ``[x[k-1], x[k+1]]`` holds no stationary point of the right kind."""
    a, b = _bracket(x, k)
    if b <= a:
        return x[k], fun(x[k])
    xs, _, Ls = _newton_extrema(lev, terms, [a], [b], [x[k]], maximize)
    if not np.isfinite(xs[0]):
        return _refine_extremum(fun, x, k, minimize=not maximize)
    v = value(complex(Ls[0]))
    vk = value(complex(lk))
    tol = GRID_VALUE_TOL * abs(vk)                 # (the grid's values are the modal form's)
    if (v >= vk - tol) if maximize else (v <= vk + tol):
        return float(xs[0]), float(v)
    return float(x[k]), float(fun(x[k]))


def _static(L: System, ol: Spectrum, w_low: float):
    """``(L(0), dL/ds(0), pole order)`` of L at s = 0.

    Without eigenvalues at the origin: ``L(0) = D - C A^-1 B`` and
    ``L'(0) = -C A^-2 B`` on the balanced realization.  With them, the
    ordered real Schur form puts the origin cluster first and a Sylvester
    solve decouples it: ``L = D + C2 (sI - T22)^-1 B2 + sum_j M_j / s^(j+1)``
    with ``M_j = C1 N^j B1``.  The origin is a pole of L when the pole part is
    visible at the lowest frequency searched (more than 1e-6 of the finite
    part there); otherwise the cluster is uncontrollable or unobservable in
    this loop and ``L(0)`` is the finite part.  Returns ``(None, None, m)``
    for a pole of order m.
    """
    n = L.n_states
    D = float(L.D[0, 0])
    if n == 0:
        return D, 0.0, 0
    Ab, T = balance(L.A)
    Tinv = T.T.copy()
    nz = Tinv != 0.0
    Tinv[nz] = 1.0 / Tinv[nz]
    Bb, Cb = Tinv @ L.B, L.C @ T
    m0 = ol.n_origin
    try:
        if m0 == 0:
            lu = scipy.linalg.lu_factor(Ab)
            x1 = scipy.linalg.lu_solve(lu, Bb)
            x2 = scipy.linalg.lu_solve(lu, x1)
            return float(D - (Cb @ x1)[0, 0]), float(-(Cb @ x2)[0, 0]), 0
        if m0 == n:
            return None, None, n
        org = np.abs(ol.eigenvalues[ol.mask("origin")])
        rest = np.abs(ol.eigenvalues[~ol.mask("origin")])
        split = math.sqrt(max(org.max(), 1e-300) * rest.min())
        Ts, Q, sdim = scipy.linalg.schur(Ab, output="real",
                                         sort=lambda re, im: math.hypot(re, im) <= split)
        if sdim != m0:
            return None, None, m0
        T11, T12, T22 = Ts[:m0, :m0], Ts[:m0, m0:], Ts[m0:, m0:]
        X = scipy.linalg.solve_sylvester(T11, -T22, -T12)
        Bq, Cq = Q.T @ Bb, Cb @ Q
        B1 = Bq[:m0] - X @ Bq[m0:]
        B2 = Bq[m0:]
        C1 = Cq[:, :m0]
        C2 = C1 @ X + Cq[:, m0:]
        lu = scipy.linalg.lu_factor(T22)
        x1 = scipy.linalg.lu_solve(lu, B2)
        x2 = scipy.linalg.lu_solve(lu, x1)
        l0 = float(D - (C2 @ x1)[0, 0])
        dl0 = float(-(C2 @ x2)[0, 0])
        s = 1j * w_low
        terms, v = [], B1
        for j in range(m0):
            terms.append(complex((C1 @ v)[0, 0]) / s ** (j + 1))
            v = T11 @ v
        pole = abs(sum(terms))
        if pole > 1e-6 * max(abs(l0), 1e-300):
            big = [j + 1 for j, t in enumerate(terms) if abs(t) > 1e-6 * pole]
            return None, None, max(big)
        return l0, dl0, 0
    except (np.linalg.LinAlgError, ValueError):
        return None, None, m0


def _gain_maxima(ol: Spectrum, at, x, logmag, lev=None) -> list:
    """Every local maximum of |L| on the grid, refined on the exact response
    (all at once by :func:`_newton_extrema` when ``lev`` is given; the bounded
    scalar search below where that finds no maximum in the bracket).

    A maximum found between grid points ``x[k-1]`` and ``x[k+1]`` (``log w``)
    is refined by a bounded scalar search of ``|L(jw)|`` there (kept at the
    grid point when the search does worse).  When an undamped open-loop
    eigenvalue (``Im l > 0`` on the imaginary axis) lies in that bracket,
    ``|L|`` is infinite at ``w = Im l`` and nothing is refined.

    Returns
    -------
    list of (w, L, i)
        Frequency (rad/s), ``L(jw)`` there (``inf`` at an undamped mode) and
        the index of that undamped eigenvalue in ``ol`` (else None).
    """
    lam = ol.eigenvalues
    axis = [int(i) for i in np.flatnonzero(ol.mask("axis")) if lam[i].imag > 0]
    out = []
    ks = _local_maxima(logmag)
    found = {}
    if lev is not None and ks:
        # all at once: vectorized Newton on d log|L| / d log w = 0, exact polish
        kk = np.array(ks, int)
        lr = np.array([_bracket(x, k) for k in ks])
        xs, fs, Ls = _newton_extrema(lev, ((1.0, 0.0, 1.0),), lr[:, 0], lr[:, 1], x[kk], True)
        found = {int(k): (float(xp), float(fp), complex(Lp))
                 for k, xp, fp, Lp in zip(kk, xs, fs, Ls) if np.isfinite(xp)}
    for k in ks:
        near = [i for i in axis if math.exp(x[k - 1]) <= lam[i].imag <= math.exp(x[k + 1])]
        if near:
            out.append((float(lam[near[0]].imag), complex(math.inf, 0.0), near[0]))
            continue
        if k in found:
            xp, fp, Lp = found[k]
            if fp < logmag[k] - GRID_VALUE_TOL:       # (the grid's values are the modal form's)
                xp, Lp = x[k], at(x[k])
            out.append((math.exp(xp), Lp, None))
            continue
        r = minimize_scalar(lambda t: -math.log(abs(at(t)) or 1e-300),
                            bounds=(x[k - 1], x[k + 1]), method="bounded",
                            options={"xatol": 1e-12})
        xp = r.x if -r.fun >= logmag[k] else x[k]
        out.append((math.exp(xp), at(xp), None))
    return out


def _peaks(L, ol: Spectrum, at, maxima, res):
    """Resonance peaks: the local maxima of |L| (:func:`_gain_maxima`)
    produced by a lightly damped eigenvalue.

    The candidate of a maximum at ``w_p`` is the lightly damped eigenvalue
    (``Im l > 0``, damping ratio <= PEAK_ZETA) with the largest modal
    curvature ``|d^2/dw^2 R_i/(jw - l_i)| = 2 |R_i| / |jw_p - l_i|^3``.  The
    maximum is its resonance when

    * it lies within PEAK_BAND half-bandwidths ``|Re l|`` of the mode, and
    * the mode's modal term (with its conjugate, and with any light
      eigenvalue within ``|Re l| / 2`` of it: a nearly defective cluster,
      whose residues are huge and cancel, counts as one mode) makes at least
      as much of the curvature ``d^2 L / dw^2`` there as the rest of the loop,
      ``L'' - term''`` (``L''`` a second difference on the exact response).
      The rest is taken from L itself, not from the other residues, so a
      nearly defective cluster elsewhere cannot outweigh the mode.

    Otherwise the maximum is a broad hump of the rest of the loop (a
    well-damped mode, a notch's flank) and stays an untagged
    ``gain_maxima`` entry.  One mode produces at most one peak: when several
    maxima qualify for the same mode, the one it dominates most (largest
    ``|term''| / |L'' - term''|``) keeps it.
    """
    lam_all = ol.eigenvalues
    wn_all = np.abs(lam_all)
    light = np.flatnonzero((lam_all.imag > 0) & ~ol.mask("origin")
                           & (-lam_all.real <= PEAK_ZETA * wn_all))
    if light.size == 0:
        return
    R = ol.residues(L.B, L.C)[light]
    ok = np.isfinite(R)
    light, R = light[ok], R[ok]
    if light.size == 0:
        return
    lam_light = lam_all[light]
    found = []                          # (dominance, members, Peak)
    for wp, Lp, i in maxima:
        if i is not None:               # an undamped mode: the peak is infinite
            if i in light:
                found.append((math.inf, {int(i)}, _undamped_peak(L, ol, i, at)))
            continue
        if not math.isfinite(abs(Lp)):
            continue
        curv = 2.0 * np.abs(R) / np.abs(1j * wp - lam_light) ** 3
        j = int(np.argmax(curv))
        i = int(light[j])
        lam = complex(lam_all[i])
        sigma = max(abs(lam.real), 1e-9 * wp)
        if abs(wp - lam.imag) > PEAK_BAND * sigma:
            continue                    # outside the mode's resonance band
        h = 0.05 * sigma
        if h >= 0.5 * wp:
            continue
        d2 = (at(math.log(wp + h)) - 2.0 * Lp + at(math.log(wp - h))) / (h * h)
        near = np.abs(lam_light - lam) <= 0.5 * sigma
        lm, Rm = lam_light[near], R[near]
        term2 = complex(np.sum(-2.0 * Rm / (1j * wp - lm) ** 3
                               - 2.0 * np.conj(Rm) / (1j * wp - np.conj(lm)) ** 3))
        rest2 = abs(d2 - term2)
        if not abs(term2) >= rest2:
            continue                    # the rest of the loop makes this maximum
        wn = abs(lam)
        zeta = -lam.real / wn
        mdb = 20.0 * math.log10(abs(Lp))
        ph = math.degrees(math.atan2(Lp.imag, Lp.real))
        cls, state = ol.mode_class(i, L.states)
        found.append((abs(term2) / rest2 if rest2 > 0 else math.inf,
                      {int(k) for k in light[near]},
                      Peak(wp, mdb, ph, "gain stabilized" if mdb < 0 else "phase stabilized",
                           -mdb, abs(_wrap180(ph + 180.0)), abs(1.0 + Lp), lam, wn, zeta,
                           cls, state)))
    taken = set()
    for _, members, peak in sorted(found, key=lambda f: -f[0]):
        if not members & taken:         # one peak per mode
            taken |= members
            res.peaks.append(peak)
    res.peaks.sort(key=lambda p: p.frequency)


def _undamped_peak(L, ol: Spectrum, i, at) -> Peak:
    """The infinite peak of an undamped open-loop mode at ``j w0``.

    Near it ``L ~ R / (j (w - w0))``: the Nyquist plot leaves along the
    direction ``arg(-j R)`` below ``w0`` and comes back along ``arg(j R)``
    above it.  ``phase_deg`` is the phase just below the mode and
    ``phase_distance_deg`` the smaller distance of the two branches from
    -180 deg.
    """
    lam = complex(ol.eigenvalues[i])
    w0 = lam.imag
    h = 1e-6 * w0
    below, above = at(math.log(w0 - h)), at(math.log(w0 + h))
    dist = min(abs(_wrap180(math.degrees(math.atan2(v.imag, v.real)) + 180.0))
               for v in (below, above))
    ph = math.degrees(math.atan2(below.imag, below.real))
    cls, state = ol.mode_class(i, L.states)
    return Peak(w0, math.inf, ph, "phase stabilized", -math.inf, dist, math.inf, lam,
                abs(lam), -lam.real / abs(lam), cls, state)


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


def _closed_loop(L, res, cl: Spectrum | None = None) -> Spectrum | None:
    """Closed-loop eigenvalues of ``A - B (1 + D)^-1 C``, classified (``cl``
    when given: the same closed loop, of all loops closed at once)."""
    A, B, C, D = L.A, L.B, L.C, L.D
    den = 1.0 + float(D[0, 0])
    if abs(den) <= 1e-12:
        res.notes.append("1 + D = 0: the closed loop is not well posed")
        res.closed_loop_stable, res.closed_loop_verdict = False, "not well posed"
        return None
    if cl is None:
        cl = spectrum(A - B @ C / den if L.n_states else A, vectors=False)
    res.closed_loop_eigenvalues = [complex(e) for e in cl.eigenvalues]
    res.closed_loop_unstable = cl.n_unstable
    res.closed_loop_marginal = cl.n_axis
    res.closed_loop_at_origin = cl.n_origin
    res.closed_loop_verdict = cl.verdict
    res.closed_loop_stable = cl.stable
    res.closed_loop_max_real = cl.max_real if len(cl) and np.isfinite(cl.max_real) else None
    return cl


# ---------------------------------------------------------------------------
# Nyquist count

def _nyquist(L, on_axis, ol: Spectrum, cl: Spectrum, res, sampled=None):
    """Integer Nyquist count ``Z = P - N`` on the indented contour.

    The contour runs up the imaginary axis, around every open-loop pole on
    it by a small arc to its right (a quarter circle at the origin), and
    closes through ``Re s -> +inf`` (where ``1 + L -> 1 + D``).  By the
    symmetry ``L(conj s) = conj L(s)`` the winding of ``1 + L`` around 0 is
    twice its argument change ``dphi`` along the upper half, so the number
    of counterclockwise encirclements is ``N = dphi / pi`` and the closed
    loop has ``Z = P - N`` poles inside (``P`` unstable open-loop poles).
    The argument is tracked on the exact response (adaptive refinement until
    consecutive points differ by less than 0.5 rad); the arcs are evaluated
    by dense solves.  ``Z`` is then compared with the closed-loop eigenvalue
    count.
    """
    on_ol = ol.mask("origin", "axis")
    on_cl = cl.mask("origin", "axis")
    # clusters on the upper imaginary axis: (center w_c, open-loop members, cl members)
    clusters = []
    if ol.n_origin or cl.n_origin:
        clusters.append([0.0, list(np.flatnonzero(ol.mask("origin"))),
                         list(np.flatnonzero(cl.mask("origin")))])
    for i in np.flatnonzero(ol.mask("axis")):
        lam = ol.eigenvalues[i]
        wc = abs(lam.imag)
        for c in clusters:
            if c[0] > 0 and abs(c[0] - wc) <= 2 * ol.radius[i]:
                c[1].append(i)
                break
        else:
            clusters.append([wc, [i], []])
    for i in np.flatnonzero(cl.mask("axis")):
        mu = cl.eigenvalues[i]
        for c in clusters:
            if c[0] > 0 and c[1] and any(abs(abs(mu.imag) - abs(ol.eigenvalues[j].imag))
                                         <= cl.radius[i] + ol.radius[j] for j in c[1]):
                c[2].append(i)
                break
        else:
            res.notes.append("Nyquist count not checked: a closed-loop eigenvalue lies on the "
                             f"imaginary axis ({complex(mu):.6g}): the critical point is on "
                             "the Nyquist plot")
            return
    if cl.n_origin and not ol.n_origin:
        res.notes.append("Nyquist count not checked: a closed-loop eigenvalue at the origin "
                         "that is not an open-loop pole: L(0) = -1")
        return
    allroots = np.concatenate([ol.eigenvalues, cl.eigenvalues])
    nol = len(ol)
    arcs = []
    for wc, mo, mc in clusters:
        members = set(mo) | {nol + j for j in mc}
        center = 1j * wc
        if wc > 0.0:         # the conjugates (at -j wc) count as far neighbours
            members = {k for k in members if allroots[k].imag >= 0}
        d_in = [abs(allroots[k] - center) for k in members]
        others = [abs(allroots[k] - center) for k in range(allroots.size) if k not in members]
        e = max(d_in) if d_in else 0.0
        d = min(others) if others else max(1.0, 10 * e)
        if d <= 4.0 * e:
            res.notes.append(f"Nyquist count not checked: the roots at {wc:.4g} rad/s on the "
                             "imaginary axis cannot be separated from their neighbours")
            return
        eps_c = d * max(math.sqrt(e / d), 1e-3)
        arcs.append((wc, eps_c))
    arcs.sort()
    bal = _Balanced(L)
    mags = np.abs(allroots)
    mags = mags[mags > 0]
    rmax = float(mags.max()) if mags.size else 1.0
    rmin = float(mags.min()) if mags.size else 1.0
    w_top = 1e3 * max(rmax, 1.0)
    light = allroots[np.abs(allroots.real) <= 0.5 * np.abs(allroots)]
    dphi = 0.0
    start = 0.0
    if arcs and arcs[0][0] == 0.0:
        eps0 = arcs[0][1]
        dphi += _track(lambda t: 1.0 + bal(eps0 * np.exp(1j * t)), 0.0, math.pi / 2, 33)
        start = eps0
        arcs = arcs[1:]
    pieces = []
    a = start
    for wc, eps_c in arcs:
        pieces.append(("axis", a, wc - eps_c))
        pieces.append(("arc", wc, eps_c))
        a = wc + eps_c
    pieces.append(("axis", a, w_top))
    for kind, p, q in pieces:
        if kind == "arc":
            dphi += _track(lambda t, p=p, q=q: 1.0 + bal(1j * p + q * np.exp(1j * t)),
                           -math.pi / 2, math.pi / 2, 65)
            continue
        if p == 0.0:        # no pole at the origin: start at w = 0 exactly
            w0 = 1e-3 * rmin
            dphi += _track_w(on_axis, np.linspace(0.0, w0, 9))
            p = w0
        if q <= p:
            continue
        pts = np.geomspace(p, q, max(int(40 * math.log10(q / p)) + 2, 3))
        pts = _augment(pts, light, p, q, zeta_max=0.5)
        known = None
        if sampled is not None:
            # the search grid's values where it covers the piece (it is denser
            # there); the refinement below resolves any larger step
            gw, gl = sampled
            cover = np.flatnonzero((gw > p) & (gw < q))
            if cover.size:
                gin = gw[cover]
                new = pts[(pts < gin[0]) | (pts > gin[-1])]
                order = np.argsort(np.concatenate([new, gin]), kind="stable")
                pts = np.concatenate([new, gin])[order]
                known = np.concatenate([on_axis(new), gl[cover]])[order]
        dphi += _track_w(on_axis, pts, known)
    tail = abs(1.0 + complex(on_axis(np.array([w_top]))[0]) - (1.0 + float(L.D[0, 0])))
    if tail > 0.05 * abs(1.0 + float(L.D[0, 0])):
        res.notes.append(f"Nyquist: 1 + L has not settled at {w_top:.3g} rad/s")
    ccw = dphi / math.pi
    z = ol.n_unstable - ccw
    zr = int(round(z))
    res.nyquist_encirclements = int(round(ccw))
    res.nyquist_unstable = zr
    res.nyquist_consistent = bool(abs(z - zr) < 0.1 and zr == cl.n_unstable)
    if not res.nyquist_consistent:
        res.notes.append(f"Nyquist count {z:.3f} unstable closed-loop poles "
                         f"(eigenvalues: {cl.n_unstable})")


def _track(fun, t0, t1, npts, max_rounds=30):
    """Argument change of fun(t) from t0 to t1, refined until every step is
    below 0.5 rad."""
    t = np.linspace(t0, t1, npts)
    f = fun(t)
    for _ in range(max_rounds):
        ph = np.unwrap(np.angle(f))
        big = np.flatnonzero(np.abs(np.diff(ph)) > 0.5)
        if big.size == 0 or t.size > 200000:
            break
        mid = 0.5 * (t[big] + t[big + 1])
        fm = fun(mid)
        t = np.concatenate([t, mid])
        f = np.concatenate([f, fm])
        o = np.argsort(t)
        t, f = t[o], f[o]
    ph = np.unwrap(np.angle(f))
    return float(ph[-1] - ph[0])


def _track_w(on_axis, w, known=None):
    """Argument change of 1 + L(jw) along the axis points w (refined);
    ``on_axis(w)`` is ``L(jw)``, ``known`` its values at ``w`` if at hand."""
    def fun(ws):
        return 1.0 + on_axis(np.asarray(ws, float))

    if w[0] == 0.0:
        return _track(fun, w[0], w[-1], w.size)
    t = np.log(w)
    f = fun(w) if known is None else 1.0 + known
    for _ in range(30):
        ph = np.unwrap(np.angle(f))
        big = np.flatnonzero(np.abs(np.diff(ph)) > 0.5)
        if big.size == 0 or t.size > 400000:
            break
        mid = 0.5 * (t[big] + t[big + 1])
        t = np.concatenate([t, mid])
        f = np.concatenate([f, fun(np.exp(mid))])
        o = np.argsort(t)
        t, f = t[o], f[o]
    ph = np.unwrap(np.angle(f))
    return float(ph[-1] - ph[0])


# ---------------------------------------------------------------------------
# Vectorized refinement (see flixpy.analysis.loop_eval): every crossing and
# extremum of one kind is iterated at once by a safeguarded Newton method on
# the modal form (the exact solve when the modal form failed its check),
# then polished by one Newton step on the exact solve, whose values are the
# ones reported.

#: Newton iterations before a bracket is given up to the scalar search.
NEWTON_ITERATIONS = 60
#: Newton steps on the exact solve that polish a root or an extremum, at most,
#: and the step (relative, in log w) below which the polish stops: the values
#: are carried over that last step by their Taylor series.
POLISH_STEPS = 4
POLISH_TOL = 1e-12
#: The iteration on the modal form stops at this step (relative, in log w):
#: the polish on the exact solve converges from there in one step.
NEWTON_TOL = 1e-11


def _cross_fd(kind, L, Lw, w):
    """``(f, df/dx)`` in ``x = log w`` of ``log|L|`` (``gain``) or
    ``Im L / |L|`` (``phase``)."""
    with np.errstate(all="ignore"):
        m = np.abs(L)
        q = Lw / L
        if kind == "gain":
            return np.log(np.where(m > 0, m, 1e-300)), w * q.real
        return np.where(m > 0, L.imag / np.where(m > 0, m, 1.0), 0.0), w * (L.real / m) * q.imag


def _ext_fd(terms, L, Lw, Lww, w):
    """``(f, f', f'')`` in ``x = log w`` of ``f = sum c log|alpha + beta L|``."""
    f = np.zeros(L.shape)
    g = np.zeros(L.shape)
    h = np.zeros(L.shape)
    with np.errstate(all="ignore"):
        for c, al, be in terms:
            u = al + be * L
            q1 = be * Lw / u
            q2 = be * Lww / u
            f += c * np.log(np.abs(u))
            g += c * w * q1.real
            h += c * (w * q1.real + w * w * (q2 - q1 * q1).real)
    return f, g, h


def _newton_roots(ev, kind, a, b):
    """Roots of :func:`_cross_fd` in the brackets ``[a, b]`` (arrays in
    ``log w``), converged on the iteration form of ``ev``; NaN where the
    bracket holds no sign change there."""
    a, b = np.array(a, float), np.array(b, float)
    x = np.full(a.size, np.nan)
    if a.size == 0:
        return x
    La = ev.iterate(np.exp(np.concatenate([a, b])))
    fab, _ = _cross_fd(kind, La[0], La[1], np.exp(np.concatenate([a, b])))
    fa, fb = fab[:a.size], fab[a.size:]
    x[fa == 0] = a[fa == 0]
    x[fb == 0] = b[fb == 0]
    act = np.flatnonzero((fa * fb < 0) & np.isfinite(fa) & np.isfinite(fb))
    a, b, fa, fb = a[act], b[act], fa[act], fb[act]
    xc = a - fa * (b - a) / (fb - fa)
    xc = np.where((xc > a) & (xc < b), xc, 0.5 * (a + b))
    live = np.ones(act.size, bool)
    for _ in range(NEWTON_ITERATIONS):
        i = np.flatnonzero(live)
        if i.size == 0:
            break
        wi = np.exp(xc[i])
        Li, Lwi, _ = ev.iterate(wi)
        f, d = _cross_fd(kind, Li, Lwi, wi)
        zero = f == 0
        left = np.sign(f) == np.sign(fa[i])
        a[i] = np.where(left, xc[i], a[i])
        fa[i] = np.where(left, f, fa[i])
        b[i] = np.where(left, b[i], xc[i])
        fb[i] = np.where(left, fb[i], f)
        with np.errstate(all="ignore"):
            xn = xc[i] - f / d
        bad = ~((xn > a[i]) & (xn < b[i]))
        xn = np.where(bad, 0.5 * (a[i] + b[i]), xn)
        step = np.abs(xn - xc[i])
        tol = NEWTON_TOL * np.maximum(np.abs(xc[i]), 1.0)
        done = zero | ((step <= tol) & ~bad) | (b[i] - a[i] <= tol)
        xc[i] = np.where(zero, xc[i], xn)
        live[i[done]] = False
    x[act] = xc
    return x


def _polish_roots(ev, kind, x, a, b):
    """Newton steps of the roots ``x`` on the exact solve (within a bracket
    width of ``[a, b]``) until the step is below rounding, at most
    :data:`POLISH_STEPS`; returns ``(x, L, L_w)`` there, the values from the
    exact ones at the last point evaluated by their Taylor series (the last
    step is of the order of rounding, its square terms are far below it)."""
    lo, hi = a - (b - a), b + (b - a)
    x = np.array(x, float)
    L = np.zeros(x.size, complex)
    Lw = np.zeros(x.size, complex)
    todo = np.arange(x.size)
    for _ in range(POLISH_STEPS):
        w = np.exp(x[todo])
        Lt, Lwt, Lwwt = ev.exact(w, order=2)
        f, d = _cross_fd(kind, Lt, Lwt, w)
        with np.errstate(all="ignore"):
            xn = x[todo] - f / d
        ok = np.isfinite(xn) & (xn >= lo[todo]) & (xn <= hi[todo]) & (f != 0)
        xn = np.where(ok, xn, x[todo])
        dw = np.exp(xn) - w
        L[todo] = Lt + dw * (Lwt + 0.5 * dw * Lwwt)
        Lw[todo] = Lwt + dw * Lwwt
        step = np.abs(xn - x[todo])
        x[todo] = xn
        todo = todo[step > POLISH_TOL * np.maximum(np.abs(xn), 1.0)]
        if todo.size == 0:
            break
    if todo.size:                     # not converged: the exact values where it stopped
        L[todo], Lw[todo], _ = ev.exact(np.exp(x[todo]))
    return x, L, Lw


def _newton_extrema(ev, terms, a, b, x0, maximize):
    """Stationary points of ``f = sum c log|alpha + beta L|`` (see
    :func:`_ext_fd`) in ``[a, b]`` from ``x0``, a maximum (``maximize``) or a
    minimum, iterated on ``ev``'s iteration form and polished by one
    Newton step on the exact solve.  Returns ``(x, f, L)`` by the exact
    solve, NaN where ``f'`` does not change sign as required over ``[a, b]``."""
    a, b, x0 = np.array(a, float), np.array(b, float), np.array(x0, float)
    sgn = -1.0 if maximize else 1.0            # f' goes from sgn*(-) to sgn*(+)
    a0, b0 = a.copy(), b.copy()
    out_x = np.full(a.size, np.nan)
    out_f = np.full(a.size, np.nan)
    out_L = np.full(a.size, np.nan, complex)
    if a.size == 0:
        return out_x, out_f, out_L
    wab = np.exp(np.concatenate([a, b]))
    Lab = ev.iterate(wab, order=2)
    _, gab, _ = _ext_fd(terms, Lab[0], Lab[1], Lab[2], wab)
    ga, gb = sgn * gab[:a.size], sgn * gab[a.size:]
    act = np.flatnonzero((ga < 0) & (gb > 0))
    a, b, xc = a[act], b[act], np.clip(x0[act], a[act], b[act])
    a0, b0 = a0[act], b0[act]
    live = np.ones(act.size, bool)
    for _ in range(NEWTON_ITERATIONS):
        i = np.flatnonzero(live)
        if i.size == 0:
            break
        wi = np.exp(xc[i])
        Li, Lwi, Lwwi = ev.iterate(wi, order=2)
        _, g, h = _ext_fd(terms, Li, Lwi, Lwwi, wi)
        g, h = sgn * g, sgn * h
        zero = g == 0
        a[i] = np.where(g < 0, xc[i], a[i])
        b[i] = np.where(g > 0, xc[i], b[i])
        with np.errstate(all="ignore"):
            xn = xc[i] - g / h
        bad = ~((xn > a[i]) & (xn < b[i]) & (h > 0))
        xn = np.where(bad, 0.5 * (a[i] + b[i]), xn)
        step = np.abs(xn - xc[i])
        tol = NEWTON_TOL * np.maximum(np.abs(xc[i]), 1.0)
        done = zero | ((step <= tol) & ~bad) | (b[i] - a[i] <= tol)
        xc[i] = np.where(zero, xc[i], xn)
        live[i[done]] = False
    # polish: Newton steps on the exact solve (within the bracket) until the
    # step is below rounding; the values at the last step by the Taylor series
    # of the exact ones (see _polish_roots)
    f = np.zeros(xc.size)
    L = np.zeros(xc.size, complex)
    todo = np.arange(xc.size)
    for _ in range(POLISH_STEPS):
        w = np.exp(xc[todo])
        Lt, Lwt, Lwwt = ev.exact(w, order=2)
        ft, g, h = _ext_fd(terms, Lt, Lwt, Lwwt, w)
        with np.errstate(all="ignore"):
            xn = xc[todo] - g / h
        ok = np.isfinite(xn) & (xn >= a0[todo]) & (xn <= b0[todo]) & (sgn * h > 0) & (g != 0)
        xn = np.where(ok, xn, xc[todo])
        dw = np.exp(xn) - w
        L2 = Lt + dw * (Lwt + 0.5 * dw * Lwwt)
        f2 = _ext_fd(terms, L2, np.zeros_like(L2), np.zeros_like(L2), np.exp(xn))[0]
        step = np.abs(xn - xc[todo])
        small = step <= POLISH_TOL * np.maximum(np.abs(xn), 1.0)
        # a last (tiny) step is taken when it does not make f worse
        better = (f2 >= ft) if maximize else (f2 <= ft)
        take = ok & (better | ~small)
        xc[todo] = np.where(take, xn, xc[todo])
        L[todo] = np.where(take, L2, Lt)
        f[todo] = np.where(take, f2, ft)
        todo = todo[~small & ok]
        if todo.size == 0:
            break
    if todo.size:                     # not converged: the exact values where it stopped
        Lt = ev.exact(np.exp(xc[todo]), order=0)[0]
        L[todo] = Lt
        f[todo] = _ext_fd(terms, Lt, np.zeros_like(Lt), np.zeros_like(Lt), np.exp(xc[todo]))[0]
    out_x[act], out_f[act], out_L[act] = xc, f, L
    return out_x, out_f, out_L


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
    with one_blas_thread():
        res = _margins(L, omega, _all_closed(open_loop_system, closure_sign))
    res.title = open_loop_system.title
    res.loop = i + 1
    res.loop_name = open_loop_system.inputs[i]
    if open_loop_system.n_inputs == 3:
        res.axis = {v: k for k, v in AXIS_LOOPS.items()}[i + 1]
    res.closure_sign = int(closure_sign)
    res.convention = loop_convention(open_loop_system, i, closure_sign)
    return res


def loop_convention(open_loop_system: System, i: int, closure_sign: float) -> str:
    """:attr:`Margins.convention` of loop ``i`` (0-based) opened at its break.

    ``"loop 3 (label) opened, loops 1, 2 closed with u = +y; margins of L =
    -G (negative feedback, closed loop 1 + L = 0)"``; a single-loop system
    has no other loops to close.
    """
    s = "+" if closure_sign > 0 else "-"
    others = [str(k + 1) for k in range(open_loop_system.n_inputs) if k != i]
    closed = (f"loop{'s' if len(others) > 1 else ''} {', '.join(others)} closed with u = {s}y"
              if others else f"the loop closes with u = {s}y")
    return (f"loop {i + 1} ({open_loop_system.inputs[i]}) opened, {closed}; margins of "
            f"L = {'-' if closure_sign > 0 else '+'}G (negative feedback, closed loop 1 + L = 0)")


#: The last :func:`_all_closed` result: ``(key, Spectrum)``.
_ALL_CLOSED = [None, None]


def _all_closed(system: System, closure_sign) -> Spectrum | None:
    """Spectrum of ``A + s B (I - s D)^-1 C``: every loop closed at once.

    Closing the one open loop of any loop transfer gives this same matrix, so
    the loops of one system share its eigen-decomposition (kept for the last
    system seen, compared by value).  None when ``I - s D`` is singular
    (each loop then decides for itself) or the system has no states.
    """
    if system.n_states == 0:
        return None
    s = float(closure_sign)
    key = (s, system.A.tobytes(), system.B.tobytes(), system.C.tobytes(), system.D.tobytes())
    last_key, last = _ALL_CLOSED
    if last_key == key:
        return last
    M = np.eye(system.n_inputs) - s * system.D
    try:
        if np.linalg.cond(M) > 1e12:
            return None
        K = np.linalg.solve(M, system.C)
    except np.linalg.LinAlgError:
        return None
    cl = spectrum(system.A + s * system.B @ K, vectors=False)
    _ALL_CLOSED[:] = [key, cl]
    return cl
