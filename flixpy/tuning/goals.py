"""Slacks: how far a design is inside (or outside) each requirement, and the cost.

Every requirement of a loop (a table as
:meth:`flixpy.analysis.requirements.Requirements.for_loop` returns it) is
turned into one :class:`Slack` per item it judges -- every phase crossover
for a gain-margin band, every gain crossover for a phase-margin band, every
slosh or flex peak -- with the value, the threshold and the normalized
slack ``(margin - threshold) / threshold``: 0 on the threshold, positive
inside, -1 with no margin at all.  The signs agree with the requirements
checker: a slack is negative exactly when that check FAILs.

=======================  ===================================================
requirement              slack of one item
=======================  ===================================================
``gain_margin``          ``(|GM| - t) / t`` at each phase crossover in the
                         band, ``t`` = ``increase_db`` for a gain-increase
                         margin, ``reduction_db`` for a gain reduction
``phase_margin``         ``(|PM| - min_deg) / min_deg`` at each gain crossover
``disk_margin_alpha``    ``(alpha - a) / a``
``delay_margin_s``       ``(delay - d) / d``
``peaks``                ``max((att - g) / g, (dist - p) / p)`` for each
                         peak of the classes named (``att`` dB below 0 dB,
                         ``dist`` deg from -180; the phase term only when
                         ``phase_deg`` is given)
``gain_stabilized``      ``(c - b) / b`` for each band, ``c`` dB by which the
                         largest ``|L|`` over the band lies below 0 dB
                         (``Margins.largest_gain``: its ends and every local
                         maximum, on the exact response), ``b`` =
                         ``below_db``; with ``below_db = 0``, ``c /``
                         :data:`CLEARANCE_SCALE_DB`
``closed_loop_max_real`` a hard constraint (see :func:`cost`); with a
                         negative limit ``r`` also ``(r - max Re) / |r|``
time-domain goal         ``(max - v) / max`` and ``(v - min) / min``
=======================  ===================================================

:func:`cost` makes one number of them for a minimizer: ``-softmin`` of the
slacks (a smooth minimum, ``-tau log sum exp(-s/tau)``, never above the
smallest slack) when the closed loop is stable, and a barrier above every
stable design's cost when it is not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..analysis.requirements import band, frequency_text, in_band

__all__ = ["Slack", "margin_slacks", "goal_slack", "softmin", "cost", "BARRIER"]

#: The cost of an unstable closed loop is at least this (every stable
#: design costs less: slacks are bounded below by the thresholds' scale).
BARRIER = 1.0e3
#: Slacks below ``-SLACK_FLOOR`` count as that in the cost, which keeps every
#: stable design's cost below the barrier.
SLACK_FLOOR = 100.0
#: The dB of clearance that make a slack of 1 for a ``gain_stabilized`` band
#: that asks for none (``below_db = 0``): the usual 6 dB of gain
#: stabilization.
CLEARANCE_SCALE_DB = 6.0


@dataclass
class Slack:
    """One item of one requirement on one loop.

    Attributes
    ----------
    condition, loop : str
    key : str
        The requirement (``"phase_margin[1]"``, ``"peaks[0]"``, ``"goal"``).
    what : str
        The item, for people (``"PM at 0.93 rad/s"``, ``"slosh peak at 3.3 rad/s"``).
    value : float
        The measured margin (dB, deg, alpha, s, or the goal's unit).
    limit : float
        The threshold it is judged against.
    slack : float
        Normalized; negative when the requirement is not met.
    """

    condition: str
    loop: str
    key: str
    what: str
    value: float
    limit: float
    slack: float


def margin_slacks(m, table: dict, condition: str = "", loop: str = "") -> list[Slack]:
    """The slacks of one loop's margins ``m`` under the requirement ``table``.

    Parameters
    ----------
    m : Margins
        :func:`flixpy.analysis.margins.loop_margins` of the loop.
    table : dict
        Requirement key -> specification, as in a requirements file's
        ``[default]`` table once validated (bands as dicts with ``from``,
        ``to`` and their thresholds).
    """
    out = []

    def add(key, what, value, limit, slack):
        out.append(Slack(condition, loop, key, what, float(value), float(limit), float(slack)))

    for i, b in enumerate(table.get("gain_margin", [])):
        lo, hi = band(b)
        inc, red = float(b["increase_db"]), float(b["reduction_db"])
        for p in m.phase_crossovers:
            if not in_band(p.frequency, lo, hi):
                continue
            if p.kind == "gain increase":
                add(f"gain_margin[{i}]", f"GM at {frequency_text(p.frequency)}",
                    p.gain_margin_db, inc, (p.gain_margin_db - inc) / inc)
            else:
                add(f"gain_margin[{i}]", f"GM at {frequency_text(p.frequency)}",
                    p.gain_margin_db, -red, (-p.gain_margin_db - red) / red)
    for i, b in enumerate(table.get("phase_margin", [])):
        lo, hi = band(b)
        need = float(b["min_deg"])
        for g in m.gain_crossovers:
            if in_band(g.frequency, lo, hi):
                add(f"phase_margin[{i}]", f"PM at {frequency_text(g.frequency)}",
                    g.phase_margin_deg, need, (abs(g.phase_margin_deg) - need) / need)
    if "disk_margin_alpha" in table:
        a = float(table["disk_margin_alpha"])
        alpha = m.disk.alpha if m.disk is not None else 0.0
        add("disk_margin_alpha", "disk margin alpha", alpha, a, (alpha - a) / a)
    if "delay_margin_s" in table and getattr(m, "delay_margin", None) is not None:
        d = float(table["delay_margin_s"])
        add("delay_margin_s", f"delay margin at {frequency_text(m.delay_margin_frequency)}",
            m.delay_margin, d, (m.delay_margin - d) / d)
    for i, b in enumerate(table.get("peaks", [])):
        lo, hi = band(b)
        modes = [str(x).lower() for x in b["modes"]]
        gdb = float(b["gain_db"])
        pdeg = b.get("phase_deg")
        for k in m.peaks:
            if k.mode_class not in modes or not in_band(k.frequency, lo, hi):
                continue
            s = (k.attenuation_db - gdb) / gdb
            if pdeg is not None:
                s = max(s, (k.phase_distance_deg - float(pdeg)) / float(pdeg))
            if not math.isfinite(s):
                s = -10.0 if s < 0 else 10.0
            add(f"peaks[{i}]", f"{k.mode_class} peak at {frequency_text(k.frequency)}",
                k.magnitude_db, -gdb, s)
    for i, b in enumerate(table.get("gain_stabilized", [])):
        lo, hi = band(b)
        below = float(b.get("below_db", 0.0))
        top = m.largest_gain(lo, hi)
        s = (-top.magnitude_db - below) / (below if below > 0 else CLEARANCE_SCALE_DB)
        if not math.isfinite(s):
            s = -10.0 if s < 0 else 10.0
        add(f"gain_stabilized[{i}]", f"largest |L| at {frequency_text(top.frequency)}",
            top.magnitude_db, -below if below else 0.0, s)
    limit = table.get("closed_loop_max_real")
    if limit is not None and float(limit) < 0 and m.closed_loop_max_real is not None:
        r = float(limit)
        add("closed_loop_max_real", "largest closed-loop real part", m.closed_loop_max_real, r,
            (r - m.closed_loop_max_real) / abs(r))
    return out


def goal_slack(goal, value: float | None, condition: str = "") -> list[Slack]:
    """The slacks of a time-domain goal (:class:`flixpy.tuning.spec.Goal`)
    whose measured value is ``value`` (None: not measurable, e.g. a response
    that never settles -- a slack of -1)."""
    out = []
    for limit, sign in ((goal.max, 1.0), (goal.min, -1.0)):
        if limit is None:
            continue
        s = -1.0 if value is None or not math.isfinite(value) else sign * (limit - value) / limit
        out.append(Slack(condition, "", "goal", f"{goal.name} {'<=' if sign > 0 else '>='} {limit:g}",
                         math.nan if value is None else float(value), limit, s))
    return out


def softmin(s, tau: float) -> float:
    """Smooth minimum ``-tau log sum exp(-s/tau)``: at most ``min(s)`` and at
    least ``min(s) - tau log(len(s))``."""
    s = np.asarray(s, dtype=float)
    if s.size == 0:
        return 0.0
    m = float(s.min())
    return m - tau * math.log(float(np.exp(-(s - m) / tau).sum()))


def cost(slacks: list[Slack], stable: bool, max_real: float | None, tau: float) -> float:
    """The number a minimizer sees (lower is better).

    Stable closed loop: ``-softmin(slacks, tau)`` (slacks below
    ``-SLACK_FLOOR`` taken as that).  Otherwise the barrier
    ``BARRIER * (1 + max Re)`` (``max Re`` in 1/s, capped at 1e3), so that a
    less unstable design is better and every stable one better still.
    """
    if not stable:
        mr = 0.0 if max_real is None or not math.isfinite(max_real) else min(max(max_real, 0.0), 1e3)
        return BARRIER * (1.0 + mr)
    return -softmin(np.clip([s.slack for s in slacks], -SLACK_FLOOR, None), tau)
