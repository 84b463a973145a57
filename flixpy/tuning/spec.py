"""The tune file: which numbers are free, against which requirements, how to search.

A tune file is TOML, kept beside the requirements file (docs/tuning.md)::

    title = "Space-plane FCS, Max-Q"
    requirements = "requirements.toml"          # relative to this file (or a list: every one applies)
    inputs = ["Analysis_Models/T82/Space_Plane_T82.Inp"]   # or globs; or on the command line
    open_loop = "Open-Loop System"              # the loops' system: its title or its start

    [options]                                   # all optional (defaults below)
    method = "cobyqa"                           # cobyqa, nelder-mead, powell, cobyla
    starts = 3                                  # the file's design, then seeded random starts
    seed = 0
    spread = 0.25                               # random starts within +-spread of the box around the design
    max_evaluations = 300                       # per start
    stall = 100                                 # a start ends after this many evaluations without progress
    softmin = 0.05                              # smoothing of the minimum slack
    digits = 4                                  # significant digits written to the files
    grid_points = 1000                          # frequency grid of the search (the check uses the full one)

    [[free]]                                    # a wiring gain, by its label
    dataset = "Flight Control System"           # a transfer-function title or its start
    gain = "Km_the"
    factor = [0.5, 2.0]                         # bounds as factors of the value in the file

    [[free]]                                    # one factor on several gains
    name = "roll row"
    dataset = "Flight Control System"
    gains = ["Kl_phi", "Kl_p", "Kl_psi", "Kl_r"]
    factor = [0.5, 2.0]

    [[free]]                                    # a filter parameter
    dataset = "Flight Control System"
    block = "Pitch Low-Pass"                    # block number or the start of its label
    field = "wn"
    bounds = [2.0, 30.0]
    conditions = ["T=82 sec"]                   # only for these conditions (default: all)

    [[goal]]                                    # optional time-domain goals
    conditions = ["T=82 sec"]
    system = "Closed-Loop Simulation System"
    t_end = 40.0
    pulses = [ { input = 4, amplitude = 30.0, start = 1.0, duration = 5.0 } ]
    output = "Roll Attitude"
    measure = "peak"                            # peak, settling_time, overshoot
    degrees = true                              # radian signals in degrees
    max = 6.0

:func:`load_tune` reads and validates it into a :class:`TuneSpec`; the
free-parameter declarations stay dictionaries until
:func:`flixpy.tuning.params.resolve` places them in a parsed input file.
"""

from __future__ import annotations

import glob
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import FlixpyError
from ..inp import missing_file
from ..limits import MAX_FREQUENCIES
from ..tomlfile import as_float, parse_toml, read_toml_text, shown

__all__ = ["TuneSpec", "Options", "Goal", "load_tune", "parse_tune", "METHODS",
           "matches_condition"]

METHODS = ("cobyqa", "nelder-mead", "powell", "cobyla")
MEASURES = ("peak", "settling_time", "overshoot")


def _norm(text) -> str:
    return re.sub(r"\s+", " ", str(text)).strip().lower()


def matches_condition(selector: list[str] | None, condition: str, name: str = "") -> bool:
    """Whether a ``conditions = [...]`` list selects a condition (given by its
    title text such as "T=82 sec" or its input's name such as "T82")."""
    if selector is None:
        return True
    keys = {_norm(condition), _norm(name)}
    return any(_norm(s) in keys for s in selector)


@dataclass
class Options:
    """How to search (see the module docstring for the meaning and defaults)."""

    method: str = "cobyqa"
    starts: int = 3
    seed: int = 0
    spread: float = 0.25
    max_evaluations: int = 300
    softmin: float = 0.05
    digits: int = 4
    grid_points: int = 1000
    stall: int = 100


@dataclass
class Goal:
    """A time-domain goal on one output of a simulated system."""

    system: str
    output: str | int
    measure: str
    t_end: float
    dt: float = 0.01
    steps: list = field(default_factory=list)       # (input, amplitude, start)
    pulses: list = field(default_factory=list)      # (input, amplitude, start, duration)
    degrees: bool = False
    max: float | None = None
    min: float | None = None
    band: float = 0.02                              # settling band (fraction of the step)
    step_time: float = 0.0
    conditions: list | None = None
    name: str = ""
    where: str = ""                                 # "[[goal]] #n", for messages


@dataclass
class TuneSpec:
    """A validated tune file."""

    source: str
    title: str = ""
    requirements: list = field(default_factory=list)   # paths; a loop must meet every file
    inputs: list[Path] = field(default_factory=list)
    open_loop: str = "Open-Loop System"
    options: Options = field(default_factory=Options)
    free: list[dict] = field(default_factory=list)     # declarations, with 'conditions'
    goals: list[Goal] = field(default_factory=list)
    lqr: list[dict] = field(default_factory=list)      # [[lqr]] links, with 'conditions'
    base: Path = Path(".")                             # relative paths start here

    def free_for(self, condition: str, name: str = "") -> list[dict]:
        """The declarations that apply to a condition."""
        return [d for d in self.free if matches_condition(d.get("conditions"), condition, name)]


def load_tune(path) -> TuneSpec:
    """Read and validate a tune file (see the module docstring).

    Raises
    ------
    FlixpyError
        One line naming the file (and the line, for TOML syntax errors) and
        what was expected.
    """
    p = Path(path)
    return parse_tune(read_toml_text(p, "tune file"), str(p), base=p.parent)


def _number(v, where, source, lo=None, positive=False) -> float:
    x = as_float(v)
    if x is None or not math.isfinite(x):
        raise FlixpyError(f"{where}: expected a finite number, got {shown(v)}", file=source)
    v = x
    if positive and v <= 0 or lo is not None and v < lo:
        raise FlixpyError(f"{where}: expected a {'positive' if positive else f'>= {lo:g}'} number, "
                          f"got {v:g}", file=source)
    return v


def _int(v, where, source, lo=1, hi=None) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < lo or hi is not None and v > hi:
        want = f">= {lo}" if hi is None else f"from {lo} to {hi}"
        raise FlixpyError(f"{where}: expected a whole number {want}, got {shown(v)}", file=source)
    return v


#: [options] key -> (lowest, highest) whole number: the starts as --starts allows, the digits
#: a double has, the grid a search can hold (flixpy.limits.MAX_FREQUENCIES).
_INT_RANGES = {"starts": (1, 100), "max_evaluations": (1, None), "digits": (2, 17),
               "grid_points": (50, MAX_FREQUENCIES), "stall": (1, None)}


def _selector(v, where, source):
    if v is None:
        return None
    vals = v if isinstance(v, list) else [v]
    if not vals or not all(isinstance(x, str) for x in vals):
        raise FlixpyError(f"{where}: expected a condition name or a list of them "
                          "(\"T=82 sec\" or the input's name \"T82\")", file=source)
    return vals


_FREE_KEYS = {"name", "dataset", "gain", "gains", "block", "field", "shape", "bounds", "factor",
              "scale", "conditions", "design", "weight", "diagonal"}
_LQR_KEYS = {"design", "dataset", "gains", "conditions"}
_GOAL_KEYS = {"name", "conditions", "system", "t_end", "dt", "steps", "pulses", "output", "measure",
              "degrees", "max", "min", "band", "step_time"}


def parse_tune(text: str, source: str = "<tune>", base: Path | None = None) -> TuneSpec:
    """Validate a tune file given as TOML text (see :func:`load_tune`);
    relative paths are taken from ``base``."""
    base = Path(".") if base is None else base
    data = parse_toml(text, source, "tune file")
    known = {"title", "requirements", "inputs", "open_loop", "options", "free", "goal", "lqr"}
    for k in data:
        if k not in known:
            raise FlixpyError(f"unknown top-level key '{k}' (expected " + ", ".join(sorted(known))
                              + ")", file=source)
    spec = TuneSpec(source=source, base=base)
    spec.title = data.get("title", "")
    if not isinstance(spec.title, str):
        raise FlixpyError("'title' must be a string", file=source)
    reqs = data.get("requirements", [])
    reqs = [reqs] if isinstance(reqs, str) else reqs
    if not isinstance(reqs, list) or not all(isinstance(r, str) for r in reqs):
        raise FlixpyError("'requirements' must be the path of a requirements file or a list of "
                          "them", file=source)
    spec.requirements = [base / r for r in reqs]
    for r, path in zip(reqs, spec.requirements):
        problem = missing_file(path, r, "requirements")
        if problem:
            raise FlixpyError(problem, file=source)
    ins = data.get("inputs", [])
    if isinstance(ins, str):
        ins = [ins]
    if not isinstance(ins, list) or not all(isinstance(x, str) for x in ins):
        raise FlixpyError("'inputs' must be a list of input files (globs allowed)", file=source)
    for pattern in ins:
        hits = sorted(glob.glob(str(base / pattern)))
        if not hits:
            raise FlixpyError(f"inputs: '{pattern}' matches no file (relative to {base})",
                              file=source)
        spec.inputs.extend(Path(h) for h in hits)
    if "open_loop" in data:
        if not isinstance(data["open_loop"], str) or not data["open_loop"].strip():
            raise FlixpyError("'open_loop' must be a system title or its start", file=source)
        spec.open_loop = data["open_loop"]
    spec.options = _options(data.get("options", {}), source)
    spec.free = _tables(data, "free", _FREE_KEYS, source)
    spec.lqr = _tables(data, "lqr", _LQR_KEYS, source)
    goals = data.get("goal", [])
    if not isinstance(goals, list) or not all(isinstance(g, dict) for g in goals):
        raise FlixpyError("'goal' must be an array of tables ([[goal]])", file=source)
    spec.goals = [_goal(g, f"[[goal]] #{n}", source) for n, g in enumerate(goals, start=1)]
    return spec


def _tables(data, name, keys, source) -> list[dict]:
    """The ``[[name]]`` tables, their keys checked, with ``conditions`` read and
    ``where`` (``"[[name]] #n"``) added for messages."""
    items = data.get(name, [])
    if not isinstance(items, list) or not all(isinstance(f, dict) for f in items):
        raise FlixpyError(f"'{name}' must be an array of tables ([[{name}]])", file=source)
    out = []
    for n, f in enumerate(items, start=1):
        where = f"[[{name}]] #{n}"
        for k in f:
            if k not in keys:
                raise FlixpyError(f"{where}: unknown key '{k}' (expected "
                                  + ", ".join(sorted(keys)) + ")", file=source)
        f = dict(f)
        f["conditions"] = _selector(f.get("conditions"), f"{where} conditions", source)
        f["where"] = where
        out.append(f)
    return out


def _options(o, source) -> Options:
    if not isinstance(o, dict):
        raise FlixpyError("[options] must be a table", file=source)
    opt = Options()
    for k, v in o.items():
        w = f"[options] {k}"
        if k == "method":
            if v not in METHODS:
                raise FlixpyError(f"{w}: expected one of {', '.join(METHODS)}, got {shown(v)}", file=source)
            opt.method = v
        elif k in _INT_RANGES:
            setattr(opt, k, _int(v, w, source, *_INT_RANGES[k]))
        elif k == "seed":
            opt.seed = _int(v, w, source, lo=0)
        elif k == "spread":
            opt.spread = _number(v, w, source, positive=True)
            if opt.spread > 1:
                raise FlixpyError(f"{w}: expected a fraction of the box, 0 < spread <= 1", file=source)
        elif k == "softmin":
            opt.softmin = _number(v, w, source, positive=True)
        else:
            raise FlixpyError(f"[options]: unknown key '{k}' (expected method, starts, seed, spread, "
                              "max_evaluations, stall, softmin, digits, grid_points)", file=source)
    return opt


def _signal(v, where, source):
    if isinstance(v, bool) or not isinstance(v, (str, int)):
        raise FlixpyError(f"{where}: expected a 1-based number or a label", file=source)
    return v


def _goal(g, where, source) -> Goal:
    for k in g:
        if k not in _GOAL_KEYS:
            raise FlixpyError(f"{where}: unknown key '{k}' (expected " + ", ".join(sorted(_GOAL_KEYS))
                              + ")", file=source)
    for k in ("system", "output", "measure", "t_end"):
        if k not in g:
            raise FlixpyError(f"{where}: missing '{k}'", file=source)
    if not isinstance(g["system"], str):
        raise FlixpyError(f"{where} system: expected a system title or its start", file=source)
    if g["measure"] not in MEASURES:
        raise FlixpyError(f"{where} measure: expected one of {', '.join(MEASURES)}, got "
                          f"{shown(g['measure'])}", file=source)
    goal = Goal(system=g["system"], output=_signal(g["output"], f"{where} output", source),
                measure=g["measure"], t_end=_number(g["t_end"], f"{where} t_end", source, positive=True),
                where=where)
    goal.dt = _number(g.get("dt", 0.01), f"{where} dt", source, positive=True)
    if goal.dt > goal.t_end:
        raise FlixpyError(f"{where}: dt = {goal.dt:g} s is longer than t_end = {goal.t_end:g} s",
                          file=source)
    if goal.t_end / goal.dt > 1e6:
        raise FlixpyError(f"{where}: t_end/dt is over a million steps", file=source)
    for key, need in (("steps", ("input", "amplitude", "start")),
                      ("pulses", ("input", "amplitude", "start", "duration"))):
        items = g.get(key, [])
        if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
            raise FlixpyError(f"{where} {key}: expected a list of tables", file=source)
        for i, x in enumerate(items):
            w = f"{where} {key}[{i}]"
            if set(x) != set(need):
                raise FlixpyError(f"{w}: expected the keys {', '.join(need)}", file=source)
            vals = [_signal(x["input"], w + " input", source)]
            vals += [_number(x[k], f"{w} {k}", source, lo=0.0 if k != "amplitude" else None)
                     for k in need[1:]]
            getattr(goal, key).append(tuple(vals))
    if not goal.steps and not goal.pulses:
        raise FlixpyError(f"{where}: give 'steps' or 'pulses' (the inputs of the simulation)",
                          file=source)
    goal.degrees = g.get("degrees", False)
    if not isinstance(goal.degrees, bool):
        raise FlixpyError(f"{where} degrees: expected true or false", file=source)
    for k in ("max", "min"):
        if k in g:
            setattr(goal, k, _number(g[k], f"{where} {k}", source, positive=True))
    if goal.max is None and goal.min is None:
        raise FlixpyError(f"{where}: give 'max' and/or 'min'", file=source)
    if goal.max is not None and goal.min is not None and not goal.min < goal.max:
        raise FlixpyError(f"{where}: needs min < max", file=source)
    goal.band = _number(g.get("band", 0.02), f"{where} band", source, positive=True)
    goal.step_time = _number(g.get("step_time", min((s[2] for s in goal.steps), default=0.0)),
                             f"{where} step_time", source, lo=0.0)
    goal.conditions = _selector(g.get("conditions"), f"{where} conditions", source)
    goal.name = g.get("name") or f"{goal.measure} of {goal.output}"
    if not isinstance(goal.name, str):
        raise FlixpyError(f"{where} name: expected a string", file=source)
    return goal
