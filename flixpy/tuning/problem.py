"""One flight condition as a tuning problem: design in, slacks and cost out.

:class:`Condition` holds an input file parsed once (a
:class:`flixpy.runner.Rebuilder`), its free parameters (resolved from the
tune file's declarations) and the requirements of its loops.
:meth:`Condition.evaluate` rebuilds the design (only the transfer-function
datasets are replaced, so only the flight control system and what follows
it are rerun), finds every loop's margins with
:func:`flixpy.analysis.margins.loop_margins` (every crossing, peaks, disk
margin, the closed-loop eigenvalues), turns them into slacks
(:mod:`flixpy.tuning.goals`), simulates the time-domain goals, and returns
an :class:`Evaluation` with the cost.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FlixpyError, did_you_mean
from ..inp import InputFile, normalize_title, parse_file, parse_text
from ..runner import Rebuilder
from ..tomlfile import shown
from . import goals as G
from .lqr import resolve_design, weight_target
from .params import FreeParameter, WiringGain, declared_bounds, replacements, resolve, source_lines
from ..analysis.requirements import condition_of
from .spec import TuneSpec, matches_condition

__all__ = ["Condition", "Evaluation", "find_title"]


@dataclass
class Evaluation:
    """What one design gave.

    Attributes
    ----------
    x : list of float
        The free parameters' values.
    slacks : list of Slack
    stable : bool
        The closed loop (all loops closed) is stable.
    max_real : float or None
        Its largest real part (1/s; eigenvalues at the origin excepted).
    cost : float
    margins : list of Margins
        Per loop (kept only when asked for).
    goal_values : dict
        Goal name -> measured value.
    """

    x: list
    slacks: list
    stable: bool
    max_real: float | None
    cost: float
    margins: list = field(default_factory=list)
    goal_values: dict = field(default_factory=dict)

    @property
    def worst(self) -> G.Slack | None:
        return min(self.slacks, key=lambda s: s.slack) if self.slacks else None


def find_title(inp: InputFile, given: str, what: str, steps=None, *, key: str = "",
               source=None) -> str:
    """The title of the dataset (a step of the file) that is ``given`` or
    starts with it -- exactly one.  An error names ``source`` (the tune
    file) and its ``key`` when given, the input file otherwise."""
    pool = steps if steps is not None else [d for d in inp.datasets if not d.NOT_RUNNABLE]
    t = normalize_title(given)
    exact = [d.title for d in pool if d.title == t]
    if exact:
        return exact[0]
    hits = sorted({d.title for d in pool if d.title.lower().startswith(t.lower())})
    if len(hits) == 1:
        return hits[0]
    head = f"{key}: " if key else ""
    where = dict(file=str(source)) if source is not None else dict(file=inp.name)
    if hits:
        raise FlixpyError(f"{head}{shown(given, 60)} starts {len(hits)} titles of {inp.name} "
                          f"({', '.join(hits)}): give the {what}'s title", **where)
    raise FlixpyError(f"{head}no {what} titled {shown(given, 60)} (or starting so) in {inp.name}"
                      + did_you_mean(given, [d.title for d in pool], none="it has no steps"),
                      **where)


def _check_signals(g, sysm, source) -> None:
    """The inputs and the output a goal names exist in its system, else an error naming
    the tune file and the goal (not first met in a worker, mid-search)."""
    from ..analysis.sim import select

    try:
        for inp in [s[0] for s in g.steps] + [p[0] for p in g.pulses]:
            select(sysm, [inp], "inputs")
        select(sysm, [g.output], "outputs")
    except FlixpyError as exc:
        raise FlixpyError(f"{g.where or g.name}: {exc.message}", file=source) from None


def _axis(n: int, i: int) -> str | None:
    return ("roll", "pitch", "yaw")[i] if n == 3 else None


class Condition:
    """One input file to tune (see the module docstring).

    Parameters
    ----------
    source : path-like or InputFile
    spec : TuneSpec
        The free-parameter declarations (those whose ``conditions`` select
        this file), the goals and the options.
    requirements : Requirements, list of them, or None
        :func:`flixpy.analysis.requirements.load_requirements`; a loop must
        meet every one; none: only the goals (and stability) count.
    text : str, optional
        The file's text instead of reading ``source`` (a rewritten design,
        checked before it is written).
    others : dict, optional
        ``{path: text}`` of rewritten design systems files (LQR weights).
    """

    def __init__(self, source, spec: TuneSpec, requirements=None, *, text: str | None = None,
                 others: dict | None = None):
        if text is not None:
            path = Path(source)
            self.inp = parse_text(text, path.name, path)
            self.lines = text.split("\n")
        else:
            self.inp = source if isinstance(source, InputFile) else parse_file(source)
            self.lines = source_lines(self.inp)
        self.path = Path(self.inp.path)
        self.spec = spec
        if requirements is None:
            requirements = []
        self.requirements = list(requirements) if isinstance(requirements, (list, tuple)) else [requirements]
        steps = [d for d in self.inp.datasets if not d.NOT_RUNNABLE and not d.EXPORTS]
        self.open_loop = find_title(self.inp, spec.open_loop, "open-loop system", steps,
                                    key="open_loop", source=spec.source)
        self.condition = condition_of(self.open_loop)
        self.name = self.path.stem
        here = lambda d: matches_condition(d.get("conditions"), self.condition, self.name)  # noqa: E731
        try:            # the declarations' messages name their table; the file is the tune file
            self.designs = [resolve_design(d, self.inp, spec.base, d.get("where", "[[lqr]]"), others)
                            for d in spec.lqr if here(d)]
            self.params: list[FreeParameter] = [self._resolve(d) for d in spec.free if here(d)]
        except FlixpyError as exc:
            raise exc.located(file=spec.source) from None
        linked = {t.place: des.path.name for des in self.designs for t, *_ in des.links}
        for p in self.params:
            for t in p.targets:
                if isinstance(t, WiringGain) and t.place in linked:
                    raise FlixpyError(f"free parameter '{p.name}': this gain is set by the LQR design "
                                      f"{linked[t.place]} ([[lqr]]); free its weights instead",
                                      file=spec.source)
        self.goals = [g for g in spec.goals if matches_condition(g.conditions, self.condition, self.name)]
        self.goal_systems = {g.name: find_title(self.inp, g.system, "system", steps,
                                                key=f"{g.where or g.name}: system", source=spec.source)
                             for g in self.goals}
        order = {d.title: i for i, d in enumerate(steps)}
        last = max([self.open_loop, *self.goal_systems.values()], key=lambda t: order[t])
        self.rb = Rebuilder(self.inp, until=last)
        for g in self.goals:
            _check_signals(g, self.rb.nominal.system(self.goal_systems[g.name]), spec.source)
        ol = self.rb.nominal.system(self.open_loop)
        if ol.n_inputs != ol.n_outputs:
            raise FlixpyError(f"'{self.open_loop}' has {ol.n_inputs} inputs and {ol.n_outputs} "
                              "outputs: the loops' system needs one input and one output per loop",
                              file=self.inp.name)
        self.loops = [(i + 1, _axis(ol.n_inputs, i), ol.inputs[i]) for i in range(ol.n_inputs)]
        self.tables = [self._table(n, axis, label) for n, axis, label in self.loops]
        self.omega = np.logspace(-3.0, 3.0, spec.options.grid_points)
        self.evaluations = 0

    def _resolve(self, d: dict) -> FreeParameter:
        where = d.get("where", "free parameter")
        if "weight" not in d:
            return resolve(d, self.inp, where=where)
        t, value = weight_target(d, self.designs, self.spec.base, where)
        lo, hi = declared_bounds(d, value, "value", where)
        if lo <= 0:
            raise FlixpyError(f"{where}: a weight must stay positive: bounds [{lo:g}, {hi:g}]")
        return FreeParameter(d.get("name") or t.describe(), [t], "value", lo, hi, value, [value],
                             d.get("scale", "log") == "log")

    def _table(self, n, axis, label) -> list[dict]:
        """The loop's requirement table of every requirements file."""
        return [r.for_loop(self.condition, [axis, label, str(n)]) for r in self.requirements]

    @property
    def x0(self) -> list[float]:
        """The design in the file."""
        return [p.nominal for p in self.params]

    def loop_name(self, k: int) -> str:
        n, axis, label = self.loops[k]
        return axis or label

    def build(self, x):
        """The systems of design ``x`` (in memory)."""
        return self.rb.build(*replacements(self.inp, self.params, x, self.designs))

    def evaluate(self, x=None, *, full: bool = False, keep: bool = False) -> Evaluation:
        """Slacks and cost of design ``x`` (default: the file's).

        Parameters
        ----------
        full : bool
            Margins on the full default grid (the check), not the search grid.
        keep : bool
            Keep every loop's Margins in the result.
        """
        from ..analysis.margins import loop_margins

        x = self.x0 if x is None else [float(v) for v in x]
        self.evaluations += 1
        sf = self.build(x)
        ol = sf.system(self.open_loop)
        omega = None if full else self.omega
        slacks, kept = [], []
        stable, max_real = True, None
        for k, (n, axis, label) in enumerate(self.loops):
            m = loop_margins(ol, n, omega=omega)
            if k == 0:
                stable = bool(m.closed_loop_stable)
                max_real = m.closed_loop_max_real
                if not stable and not full and not keep:
                    return Evaluation(x, [], False, max_real, G.cost([], False, max_real, 1.0))
            if keep:
                kept.append(m)
            for table in self.tables[k]:
                slacks += G.margin_slacks(m, table, self.condition, axis or label)
        values = {}
        for g in self.goals:
            v = self._measure(sf, g) if stable else None
            values[g.name] = v
            slacks += G.goal_slack(g, v, self.condition)
        c = G.cost(slacks, stable, max_real, self.spec.options.softmin)
        return Evaluation(x, slacks, stable, max_real, c, kept, values)

    def _measure(self, sf, g) -> float | None:
        from ..analysis import time_response
        from ..analysis.sim import is_angle_label, select
        from ..analysis.stepinfo import step_info

        sysm = sf.system(self.goal_systems[g.name])

        def amp(inp, a):
            if g.degrees:
                (j,) = select(sysm, [inp], "inputs")
                if is_angle_label(sysm.inputs[j]):
                    return math.radians(a)
            return a
        steps = [(i, amp(i, a), s) for i, a, s in g.steps]
        pulses = [(i, amp(i, a), s, d) for i, a, s, d in g.pulses]
        t, y, _u = time_response(sysm, g.t_end, g.dt, steps=steps, pulses=pulses)
        (j,) = select(sysm, [g.output], "outputs")
        yj = y[:, j]
        if g.degrees and is_angle_label(sysm.outputs[j]):
            yj = np.degrees(yj)
        if not np.all(np.isfinite(yj)):
            return None
        if g.measure == "peak":
            return float(np.abs(yj).max())
        info = step_info(t, yj, step_time=g.step_time, settling_threshold=g.band)
        if g.measure == "settling_time":
            return info.settling_time
        return info.overshoot
