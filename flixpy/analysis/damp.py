"""The modes of a system as MATLAB's ``damp`` lists them, with the state that
dominates each.

:func:`damp` gives one row per eigenvalue of ``A``: natural frequency
``wn = |l|``, damping ratio ``zeta = -Re l / |l|`` and time constant
``tau = 1 / (zeta wn) = -1 / Re l`` (negative for an unstable mode: it grows
by a factor e in ``|tau|``), sorted by natural frequency as ``damp`` sorts
them, the two members of a complex pair next to each other (positive
imaginary part first).

Where an eigenvalue lies is the shared decision of
:func:`flixpy.spectrum.spectrum` (each eigenvalue against its own
error bound): an eigenvalue classified *at the origin* has ``wn = 0`` and no
damping ratio, one *on the imaginary axis* has ``zeta = 0``; both have an
infinite time constant.  The rows never contradict the stability verdict
that ``margins``, ``report`` and ``sweep`` print.

The dominant state of a mode is the state with the largest participation
factor ``p_k = |x_k y_k| / sum_j |x_j y_j|`` (``x``, ``y`` the right and left
eigenvectors; :meth:`flixpy.spectrum.Spectrum.participation`).
Participation factors do not change when a state is rescaled (feet to
inches, radians to degrees), which the largest eigenvector component would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import System
from ..spectrum import spectrum

__all__ = ["damp", "DampRow", "damp_table"]


@dataclass
class DampRow:
    """One eigenvalue of a :func:`damp` table.

    Attributes
    ----------
    eigenvalue : complex
    kind : str
        ``"stable"``, ``"unstable"``, ``"axis"`` or ``"origin"``
        (:func:`flixpy.spectrum.spectrum`).
    frequency_rad_s : float
        Natural frequency ``wn = |l|`` (0 at the origin).
    damping : float or None
        ``-Re l / |l|`` (0 on the imaginary axis, None at the origin).
    time_constant_s : float
        ``-1 / Re l`` (``inf`` on the axis and at the origin).
    state : str
        Label of the state with the largest participation factor.
    participation : float
        That state's participation factor (0..1).
    mode_class : str
        rigid / aero / slosh / flex / actuator / control / other
        (:meth:`flixpy.spectrum.Spectrum.mode_class`).
    radius : float
        The eigenvalue's uncertainty radius (its own error bound, by which
        :func:`~flixpy.spectrum.spectrum` classifies it).
    """

    eigenvalue: complex
    kind: str
    frequency_rad_s: float
    damping: float | None
    time_constant_s: float
    state: str
    participation: float
    mode_class: str
    radius: float = 0.0

    def to_dict(self) -> dict:
        tau = self.time_constant_s
        return {"real": float(self.eigenvalue.real), "imag": float(self.eigenvalue.imag),
                "kind": self.kind, "frequency_rad_s": self.frequency_rad_s,
                "damping": self.damping, "time_constant_s": tau if math.isfinite(tau) else None,
                "state": self.state, "participation": self.participation,
                "mode_class": self.mode_class, "radius": self.radius}


def damp(system: System) -> "DampTable":
    """One :class:`DampRow` per eigenvalue of ``system.A`` (see the module
    docstring), sorted by natural frequency, complex pairs together: a list
    (:class:`~flixpy.analysis.frames.DampTable`) with ``to_frame()``."""
    from .frames import DampTable

    sp = spectrum(system.A, vectors=True)
    lam = sp.eigenvalues
    states = list(system.states) or [f"state {k + 1}" for k in range(lam.size)]
    rows = []
    for i, e in enumerate(lam):
        kind = str(sp.kind[i])
        p = sp.participation(i)
        k = int(np.argmax(p))
        cls, _label = sp.mode_class(i, states)
        if kind == "origin":
            wn, zeta, tau = 0.0, None, math.inf
        elif kind == "axis":
            wn, zeta, tau = float(abs(e.imag)), 0.0, math.inf
        else:
            wn = float(abs(e))
            zeta, tau = float(-e.real / wn), float(-1.0 / e.real)
        rows.append(DampRow(complex(e), kind, wn, zeta, tau, states[k], float(p[k]), cls,
                            float(sp.radius[i])))
    # a complex pair is one mode: its members side by side, +imag first.  The
    # eigenvalues of a real matrix come in exact conjugate pairs.
    groups, used = [], set()
    for i, r in enumerate(rows):
        if i in used:
            continue
        used.add(i)
        group = [r]
        if r.eigenvalue.imag != 0.0:
            j = next((j for j in range(len(rows)) if j not in used
                      and rows[j].eigenvalue == r.eigenvalue.conjugate()), None)
            if j is not None:
                used.add(j)
                group.append(rows[j])
            group.sort(key=lambda x: -x.eigenvalue.imag)
        groups.append(group)
    groups.sort(key=lambda g: (g[0].frequency_rad_s, g[0].eigenvalue.real))
    return DampTable(r for g in groups for r in g)


def _num(v, spec):
    if v is None:
        return "-"
    if isinstance(v, float) and math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return format(v, spec)


_KIND_MARK = {"stable": "", "unstable": "unstable", "axis": "imaginary axis",
              "origin": "origin (neutral)"}


def damp_table(rows: list[DampRow]) -> str:
    """The rows as a text table with aligned columns: eigenvalue, where it
    lies when not in the open left half-plane (``unstable``, ``imaginary
    axis``, ``origin (neutral)``), natural frequency, damping ratio, time
    constant, mode class and dominant state with its participation.

    A real or imaginary part within the eigenvalue's own error bound prints
    as 0 (the noise of a computed zero, such as ``2e-14 + 2e-08j`` for a
    rigid-body double integrator), as the classification reads it.  A row on the
    imaginary axis (also a member of a cluster whose bound reaches the axis: undecided)
    prints its real part as 0 and its imaginary part as computed, the ``wn`` it shows."""
    cells = [("eigenvalue", "", "wn (rad/s)", "zeta", "tau (s)", "class",
              "dominant state (participation)")]
    for r in rows:
        re_ = 0.0 if abs(r.eigenvalue.real) <= r.radius or r.kind == "axis" else r.eigenvalue.real
        im = 0.0 if abs(r.eigenvalue.imag) <= r.radius and r.kind != "axis" else r.eigenvalue.imag
        ev = f"{re_: .6g}" + (f" {im:+.6g}j" if im != 0.0 else "")
        cells.append((ev, _KIND_MARK[r.kind], _num(r.frequency_rad_s, ".6g"),
                      _num(r.damping, ".4g"), _num(r.time_constant_s, ".4g"), r.mode_class,
                      f"{r.state} ({100 * r.participation:.0f} %)"))
    widths = [max(len(c[k]) for c in cells) for k in range(len(cells[0]))]
    left = {0, 1, 5, 6}
    lines = []
    for c in cells:
        parts = [c[k].ljust(widths[k]) if k in left else c[k].rjust(widths[k])
                 for k in range(len(c))]
        lines.append("  ".join(parts).rstrip())
    return "\n".join(lines)
