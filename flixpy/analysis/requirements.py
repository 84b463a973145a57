"""Stability requirements as data: a TOML file, checked loop by loop.

A requirements file states the thresholds a design must meet; the analysis
holds none of its own.  :func:`load_requirements` reads and validates the
file, :meth:`Requirements.check` judges one loop's
:class:`~flixpy.analysis.margins.Margins` and returns one :class:`Check`
(PASS/FAIL, the worst value, every violation) per requirement.  Format
(docs/analysis.md, section 4)::

    title = "Space-plane ascent"

    [default]                      # every loop of every condition
    gain_margin = [ { from = 0.0, to = inf, increase_db = 6.0, reduction_db = 6.0 } ]
    phase_margin = [ { from = 0.0, to = 10.0, min_deg = 30.0 },
                     { from = 10.0, to = inf, min_deg = 45.0 } ]
    closed_loop_max_real = 0.0     # 1/s, strict: every eigenvalue not at the origin
    disk_margin_alpha = 0.4
    delay_margin_s = 0.05
    peaks = [ { modes = ["slosh"], gain_db = 6.0, phase_deg = 30.0 },
              { modes = ["flex"], gain_db = 6.0, phase_deg = 45.0 } ]
    gain_stabilized = [ { from = 16.0, to = inf, below_db = 0.0 } ]

    [[override]]                   # later overrides win; keys replace the default's
    condition = "T=82 sec"         # text after "at" in the system title (or a list)
    loop = "pitch"                 # roll/pitch/yaw, a 1-based number or an input label
    disk_margin_alpha = 0.3        # false removes a requirement

Meaning of each requirement (a band ``[from, to)`` in rad/s; ``to = inf``
includes the phase crossover at infinity):

* ``gain_margin``: every phase crossover in the band has a gain-increase
  margin of at least ``increase_db`` or a gain-reduction margin of at least
  ``reduction_db`` (both positive numbers; a reduction margin of -7 dB meets
  6 dB).
* ``phase_margin``: every gain crossover in the band is at least ``min_deg``
  from the nearest odd multiple of -180 deg (``|PM| >= min_deg``).
* ``closed_loop_max_real``: the closed loop is stable (shared decision of
  :mod:`flixpy.spectrum`) and its largest real part, eigenvalues
  at the origin excepted, is below the value.
* ``disk_margin_alpha``: the balanced disk margin alpha is at least this.
* ``delay_margin_s``: the smallest delay margin is at least this (s).
* ``peaks``: every resonance peak whose eigenvalue is of one of ``modes``
  (rigid, aero, slosh, flex, actuator, control, other; optionally within
  ``from``/``to``) is gain-stabilized, at least ``gain_db`` below 0 dB, or
  phase-stabilized, its phase at least ``phase_deg`` from -180 deg (omit
  ``phase_deg`` to demand gain stabilization).
* ``gain_stabilized``: the loop is gain-stabilized over the band: ``|L|``
  is at most ``-below_db`` dB at every frequency of it (``below_db`` >= 0,
  default 0), so no gain crossover lies in it.  Unlike ``peaks`` this
  judges every frequency, the band's ends and broad humps included: the
  value is the largest ``|L|`` over the band
  (:meth:`~flixpy.analysis.margins.Margins.largest_gain`, on the exact
  response).  A band where ``|L|`` stays above 0 dB holds no crossover
  either, but is not gain-stabilized and fails.

TOML is read with the standard library's ``tomllib`` (Python 3.11+).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FlixpyError
from ..tomlfile import as_float, parse_toml, read_toml_text, shown

__all__ = ["load_requirements", "parse_requirements", "Requirements", "Check",
           "checks_text", "condition_of", "band", "in_band", "frequency_text",
           "REQUIREMENT_KEYS"]

OPEN_RE = re.compile(r"^open-loop system at\s+(.+)$", re.IGNORECASE)
MODE_CLASSES = ("rigid", "aero", "slosh", "flex", "actuator", "control", "other")
#: Keys of a requirement table and what each holds.
REQUIREMENT_KEYS = {
    "gain_margin": "list of {from, to, increase_db, reduction_db}",
    "phase_margin": "list of {from, to, min_deg}",
    "closed_loop_max_real": "number (1/s)",
    "disk_margin_alpha": "number",
    "delay_margin_s": "number (s)",
    "peaks": "list of {modes, gain_db, phase_deg, from, to}",
    "gain_stabilized": "list of {from, to, below_db}",
}
_ITEM_KEYS = {
    "gain_margin": ({"increase_db", "reduction_db"}, {"from", "to"}),
    "phase_margin": ({"min_deg"}, {"from", "to"}),
    "peaks": ({"modes", "gain_db"}, {"phase_deg", "from", "to"}),
    "gain_stabilized": (set(), {"from", "to", "below_db"}),
}


def condition_of(title: str) -> str:
    """Flight condition of a system title: the text after "Open-Loop System
    at" (``"T=82 sec"``), else the whole title."""
    m = OPEN_RE.match(title.strip())
    return m.group(1).strip() if m else title.strip()


def _norm(text) -> str:
    return re.sub(r"\s+", " ", str(text)).strip().lower()


@dataclass
class Check:
    """One requirement judged on one loop.

    Attributes
    ----------
    key : str
        Requirement key, with the band index for lists (``"phase_margin[1]"``).
    requirement : str
        What is required, for people (``"|PM| >= 45 deg at 10..inf rad/s"``).
    passed : bool
    value : float or None
        The worst value found (dB, deg, 1/s, alpha or s); None when nothing
        in the band was there to judge.
    limit : float
        The threshold.
    detail : str
        Where the worst value is, and every violation.
    condition, loop : str
        Which loop (``loop`` is the axis name or the loop label).
    """

    key: str
    requirement: str
    passed: bool
    value: float | None
    limit: float
    detail: str
    condition: str = ""
    loop: str = ""

    @property
    def status(self) -> str:
        return "PASS" if self.passed else "FAIL"

    def to_dict(self) -> dict:
        v = self.value
        return {"key": self.key, "requirement": self.requirement, "status": self.status,
                "value": v if v is None or math.isfinite(v) else None,
                "limit": self.limit if math.isfinite(self.limit) else None,
                "detail": self.detail, "condition": self.condition, "loop": self.loop}


@dataclass
class Requirements:
    """A validated requirements file (see the module docstring)."""

    title: str
    source: str
    default: dict = field(default_factory=dict)
    overrides: list = field(default_factory=list)     # (conditions, loops, table)

    def for_loop(self, condition: str, loop_keys) -> dict:
        """The requirement table of one loop: the default with every matching
        override applied in file order."""
        table = dict(self.default)
        keys = {_norm(k) for k in loop_keys if k is not None}
        for conds, loops, over in self.overrides:
            if conds is not None and _norm(condition) not in conds:
                continue
            if loops is not None and not (keys & loops):
                continue
            for k, v in over.items():
                if v is False:
                    table.pop(k, None)
                else:
                    table[k] = v
        return table

    def check(self, m, condition: str | None = None) -> list[Check]:
        """Judge one loop's margins against every requirement that applies.

        Parameters
        ----------
        m : Margins
            From :func:`flixpy.analysis.margins.loop_margins` or ``margins``.
        condition : str, optional
            Flight condition; default :func:`condition_of` of ``m.title``.
        """
        cond = condition_of(m.title) if condition is None else condition
        loop = m.axis or m.loop_name or m.title
        keys = [m.axis, m.loop_name, str(m.loop) if m.loop is not None else None]
        table = self.for_loop(cond, keys)
        out = []
        for key in REQUIREMENT_KEYS:
            if key not in table:
                continue
            spec = table[key]
            if key == "gain_margin":
                out += [_gain(i, b, m) for i, b in enumerate(spec)]
            elif key == "phase_margin":
                out += [_phase(i, b, m) for i, b in enumerate(spec)]
            elif key == "closed_loop_max_real":
                out.append(_closed(spec, m))
            elif key == "disk_margin_alpha":
                out.append(_disk(spec, m))
            elif key == "delay_margin_s":
                out.append(_delay(spec, m))
            elif key == "peaks":
                out += [_peaks(i, b, m) for i, b in enumerate(spec)]
            elif key == "gain_stabilized":
                out += [_gain_stabilized(i, b, m) for i, b in enumerate(spec)]
        for c in out:
            c.condition, c.loop = cond, loop
        return out


def checks_text(req: Requirements, loops) -> str:
    """PASS/FAIL per loop and per requirement, for people.

    ``loops`` is a sequence of ``(label, [Check, ...])``; the last line says
    how many loops fail.
    """
    out = [f"Requirements: {req.source}" + (f" ({req.title})" if req.title else "")]
    failed = []
    for label, checks in loops:
        bad = [c for c in checks if not c.passed]
        if bad:
            failed.append(label)
        out.append(f"  {label}: {'FAIL' if bad else 'PASS'} "
                   f"({len(checks) - len(bad)} of {len(checks)} requirements met)")
        for c in checks:
            out.append(f"    {c.status}  {c.requirement}: {c.detail}")
    n = len(loops)
    out.append(f"{len(failed)} of {n} loops FAIL: {', '.join(failed)}" if failed
               else f"all {n} loops PASS")
    return "\n".join(out)


# ---------------------------------------------------------------------------
# the checks

def band(item) -> tuple[float, float]:
    """The band ``(from, to)`` of a requirement item, rad/s (defaults 0, inf)."""
    return float(item.get("from", 0.0)), float(item.get("to", math.inf))


def in_band(w, lo, hi) -> bool:
    """Whether frequency ``w`` lies in the band ``[lo, hi)`` (``hi = inf``
    includes ``w = inf``)."""
    return lo <= w < hi or (w == math.inf and hi == math.inf)


def _band_text(lo, hi) -> str:
    return f"{lo:g}..{'inf' if hi == math.inf else f'{hi:g}'} rad/s"


def _gain(i, b, m) -> Check:
    lo, hi = band(b)
    inc, red = float(b["increase_db"]), float(b["reduction_db"])
    req = (f"gain margin >= +{inc:g} dB (increase) and <= -{red:g} dB (reduction) at every "
           f"phase crossover, {_band_text(lo, hi)}")
    items = [p for p in m.phase_crossovers if in_band(p.frequency, lo, hi)]
    if not items:
        return Check(f"gain_margin[{i}]", req, True, None, inc, "no phase crossover in the band")
    def slack(p):
        return p.gain_margin_db - inc if p.kind == "gain increase" else -red - p.gain_margin_db
    bad = [p for p in items if slack(p) < 0]
    worst = min(items, key=slack)
    detail = (f"worst {worst.gain_margin_db:+.3f} dB at {frequency_text(worst.frequency)} "
              f"({worst.kind})")
    if bad:
        detail += "; violated at " + ", ".join(
            f"{p.gain_margin_db:+.3f} dB at {frequency_text(p.frequency)}" for p in bad)
    return Check(f"gain_margin[{i}]", req, not bad, worst.gain_margin_db,
                 inc if worst.kind == "gain increase" else -red, detail)


def _phase(i, b, m) -> Check:
    lo, hi = band(b)
    need = float(b["min_deg"])
    req = f"|phase margin| >= {need:g} deg at every gain crossover, {_band_text(lo, hi)}"
    items = [g for g in m.gain_crossovers if in_band(g.frequency, lo, hi)]
    if not items:
        return Check(f"phase_margin[{i}]", req, True, None, need, "no gain crossover in the band")
    bad = [g for g in items if abs(g.phase_margin_deg) < need]
    worst = min(items, key=lambda g: abs(g.phase_margin_deg))
    detail = f"worst {_pm(worst)} at {frequency_text(worst.frequency)}"
    if bad:
        detail += "; violated at " + ", ".join(
            f"{_pm(g)} at {frequency_text(g.frequency)}" for g in bad)
    return Check(f"phase_margin[{i}]", req, not bad, worst.phase_margin_deg, need, detail)


def _pm(g) -> str:
    """A crossover's phase margin with the direction of the phase change that
    reaches -180 deg: ``"35.04 deg lead (PM -35.04)"``."""
    from .margins import pm_text

    return f"{pm_text(g.phase_margin_deg, '.2f')} (PM {g.phase_margin_deg:+.2f})"


def _closed(limit, m) -> Check:
    limit = float(limit)
    req = f"closed loop stable, largest real part < {limit:g} 1/s (origin excepted)"
    mr = m.closed_loop_max_real
    ok = m.closed_loop_verdict == "stable" and mr is not None and mr < limit
    detail = (f"{m.closed_loop_verdict}: {m.closed_loop_unstable} unstable, "
              f"{m.closed_loop_marginal} on the imaginary axis, {m.closed_loop_at_origin} at the "
              f"origin; largest real part {'-' if mr is None else f'{mr:.6g}'}")
    return Check("closed_loop_max_real", req, ok, mr, limit, detail)


def _disk(limit, m) -> Check:
    limit = float(limit)
    req = f"disk margin alpha >= {limit:g}"
    d = m.disk
    a = d.alpha if d is not None else 0.0
    detail = (f"alpha {a:.4g}" + (f" at {frequency_text(d.frequency)}: "
                                   f"gain +-{d.gain_high_db:.2f} dB, "
                                   f"phase +-{d.phase_deg:.2f} deg"
                                   if d is not None and a > 0 and d.frequency is not None
                                   and d.gain_high_db is not None else ""))
    return Check("disk_margin_alpha", req, a >= limit, a, limit, detail)


def _delay(limit, m) -> Check:
    limit = float(limit)
    req = f"delay margin >= {limit:g} s"
    dm = m.delay_margin
    if dm is None:
        return Check("delay_margin_s", req, True, None, limit, "no gain crossover")
    return Check("delay_margin_s", req, dm >= limit, dm, limit,
                 f"{dm:.4g} s at {frequency_text(m.delay_margin_frequency)}")


def _peaks(i, b, m) -> Check:
    lo, hi = band(b)
    modes = [str(x).lower() for x in b["modes"]]
    gdb = float(b["gain_db"])
    pdeg = b.get("phase_deg")
    req = (f"{'/'.join(modes)} peaks at least {gdb:g} dB below 0 dB"
           + (f" or {float(pdeg):g} deg from -180" if pdeg is not None else "")
           + (f", {_band_text(lo, hi)}" if (lo, hi) != (0.0, math.inf) else ""))
    items = [k for k in m.peaks if k.mode_class in modes and in_band(k.frequency, lo, hi)]
    if not items:
        return Check(f"peaks[{i}]", req, True, None, gdb, "no such peak")

    def ok(k):
        return k.attenuation_db >= gdb or (pdeg is not None
                                           and k.phase_distance_deg >= float(pdeg))
    bad = [k for k in items if not ok(k)]
    worst = max(items, key=lambda k: k.magnitude_db) if not bad else \
        max(bad, key=lambda k: k.magnitude_db)
    def one(k):
        return (f"{k.mode_class} {k.magnitude_db:+.2f} dB, {k.phase_distance_deg:.1f} deg from "
                f"-180 at {frequency_text(k.frequency)}")
    detail = f"highest {one(worst)}"
    if bad:
        detail = "violated: " + "; ".join(one(k) for k in bad)
    return Check(f"peaks[{i}]", req, not bad, worst.magnitude_db, -gdb, detail)


def _gain_stabilized(i, b, m) -> Check:
    lo, hi = band(b)
    below = float(b.get("below_db", 0.0))
    limit = -below if below else 0.0
    req = f"|L| <= {limit:g} dB (gain-stabilized, no gain crossover), {_band_text(lo, hi)}"
    gains = m.band_gains(lo, hi)
    worst = max(gains, key=lambda g: g.magnitude_db)
    crossings = [g for g in m.gain_crossovers if in_band(g.frequency, lo, hi)]
    bad = [g for g in gains if g.magnitude_db > limit]
    detail = f"largest |L| {worst.magnitude_db:+.2f} dB at {frequency_text(worst.frequency)}"
    if bad:
        detail = "violated: |L| " + ", ".join(
            f"{g.magnitude_db:+.2f} dB at {frequency_text(g.frequency)}" for g in bad)
    if crossings:
        detail += "; gain crossovers at " + ", ".join(
            frequency_text(g.frequency) for g in crossings)
    return Check(f"gain_stabilized[{i}]", req, not bad, worst.magnitude_db, limit, detail)


def frequency_text(w) -> str:
    """A frequency for people: ``"3.142 rad/s"``, ``"w = inf"``, ``"-"`` for None."""
    if w is None:
        return "-"
    return "w = inf" if w == math.inf else f"{w:.4g} rad/s"


# ---------------------------------------------------------------------------
# reading

def load_requirements(path) -> Requirements:
    """Read and validate a requirements file (TOML, see the module docstring).

    Raises
    ------
    FlixpyError
        One line naming the file (and line, for TOML syntax errors) and what
        was expected: unknown keys, wrong types, negative thresholds, an
        unknown mode class.
    """
    return parse_requirements(read_toml_text(path, "requirements file"), str(Path(path)))


def parse_requirements(text: str, source: str = "<requirements>") -> Requirements:
    """Validate requirements given as TOML text (see :func:`load_requirements`)."""
    data = parse_toml(text, source, "requirements file")
    known = {"title", "default", "override"}
    for k in data:
        if k not in known:
            raise FlixpyError(f"unknown top-level key '{k}' (expected title, [default] and "
                              "[[override]] tables)", file=source)
    title = data.get("title", "")
    if not isinstance(title, str):
        raise FlixpyError("'title' must be a string", file=source)
    default = _table(data.get("default", {}), "[default]", source)
    overrides = []
    raw = data.get("override", [])
    if not isinstance(raw, list):
        raise FlixpyError("'override' must be an array of tables ([[override]])", file=source)
    for n, o in enumerate(raw, start=1):
        where = f"[[override]] #{n}"
        if not isinstance(o, dict):
            raise FlixpyError(f"{where} must be a table", file=source)
        o = dict(o)
        conds = _selector(o.pop("condition", None), f"{where} condition", source)
        loops = _selector(o.pop("loop", None), f"{where} loop", source)
        overrides.append((conds, loops, _table(o, where, source, allow_false=True)))
    if not default and not overrides:
        raise FlixpyError("no requirements: give a [default] table or [[override]] tables",
                          file=source)
    return Requirements(title, source, default, overrides)


def _selector(v, where, source):
    if v is None:
        return None
    vals = v if isinstance(v, list) else [v]
    out = set()
    for x in vals:
        if isinstance(x, bool) or not isinstance(x, (str, int)):
            raise FlixpyError(f"{where}: expected a name, a 1-based number or a list of them, "
                              f"got {shown(x)}", file=source)
        out.add(_norm(x))
    return out


def _number(v, where, source, positive=False, allow_negative=False):
    x = as_float(v)
    if x is None or math.isnan(x):
        raise FlixpyError(f"{where}: expected a number, got {shown(v)}", file=source)
    v = x
    if not allow_negative and v < 0 or positive and v <= 0:
        raise FlixpyError(f"{where}: expected a {'positive' if positive else 'non-negative'} "
                          f"number, got {v:g}", file=source)
    return v


def _table(t, where, source, allow_false=False) -> dict:
    if not isinstance(t, dict):
        raise FlixpyError(f"{where} must be a table", file=source)
    out = {}
    for k, v in t.items():
        if k not in REQUIREMENT_KEYS:
            raise FlixpyError(f"{where}: unknown requirement '{k}' (expected "
                              + ", ".join(REQUIREMENT_KEYS) + ")", file=source)
        w = f"{where} {k}"
        if v is False and allow_false:
            out[k] = False
            continue
        if k in _ITEM_KEYS:
            items = v if isinstance(v, list) else [v]
            if not items or not all(isinstance(x, dict) for x in items):
                raise FlixpyError(f"{w}: expected {REQUIREMENT_KEYS[k]}", file=source)
            out[k] = [_item(k, x, f"{w}[{i}]", source) for i, x in enumerate(items)]
        elif k == "closed_loop_max_real":
            out[k] = _number(v, w, source, allow_negative=True)
        elif k == "disk_margin_alpha":
            out[k] = _number(v, w, source)
        elif k == "delay_margin_s":
            out[k] = _number(v, w, source)
    return out


def _item(kind, x, where, source) -> dict:
    need, opt = _ITEM_KEYS[kind]
    for k in x:
        if k not in need | opt:
            raise FlixpyError(f"{where}: unknown key '{k}' (expected "
                              + ", ".join(sorted(need | opt)) + ")", file=source)
    missing = sorted(need - set(x))
    if missing:
        raise FlixpyError(f"{where}: missing {', '.join(missing)}", file=source)
    out = {}
    for k, v in x.items():
        if k == "modes":
            vals = v if isinstance(v, list) else [v]
            bad = [m for m in vals if not isinstance(m, str) or m.lower() not in MODE_CLASSES]
            if bad or not vals:
                raise FlixpyError(f"{where}: modes must be a list of "
                                  + ", ".join(MODE_CLASSES) + f"; got {shown(v)}", file=source)
            out[k] = [m.lower() for m in vals]
        else:
            out[k] = _number(v, f"{where} {k}", source)
            if k == "below_db" and not math.isfinite(out[k]):
                raise FlixpyError(f"{where} {k}: expected a finite number, got {out[k]:g}",
                                  file=source)
    lo, hi = out.get("from", 0.0), out.get("to", math.inf)
    if not lo < hi:
        raise FlixpyError(f"{where}: the band needs from < to, got {lo:g}..{hi:g}", file=source)
    return out
