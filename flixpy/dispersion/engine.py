"""One dispersion case, from its number to its margins and requirement checks.

:func:`load_job` reads a DISPERSION ANALYSIS dataset, parses the input file
it names once (a :class:`~flixpy.runner.Rebuilder` up to the analysed
system), resolves every parameter line (:mod:`flixpy.parameters`) and reads
the requirements.  The :class:`Job` it returns is plain data, sent once to
every worker.  :func:`evaluate` runs case ``k``: the values of the case
(:class:`~flixpy.dispersion.draws.CasePlan`), the datasets with those values
(``dataclasses.replace`` copies, never text), the in-memory rebuild, every
loop's margins (:func:`case_margins`) and the requirements.  A case that
cannot be built or analysed (a singular loop, a value the vehicle program
refuses) comes back as a failed :class:`CaseResult` carrying its message.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import datasets as ds
from ..errors import FlixpyError, did_you_mean
from ..inp import missing_file, parse_file
from ..parameters import apply, resolve
from ..runner import Rebuilder
from .draws import CasePlan, Dispersed

__all__ = ["Job", "CaseResult", "load_job", "evaluate", "case_margins", "case_systems",
           "MARGIN_COLUMNS", "pin_threads", "warm_up", "grid_differences"]


def _num(v) -> float:
    return math.nan if v is None else float(v)


def _disk_alpha(m):
    return m.disk.alpha if m.disk is not None else None


def _max_real_frequency(m):
    """|Im| of the closed-loop eigenvalue with the largest real part (origin excepted):
    which mode is least stable (slosh near 3 rad/s, flex above 10)."""
    if m.closed_loop_max_real is None:
        return None
    hits = [abs(e.imag) for e in m.closed_loop_eigenvalues if e.real == m.closed_loop_max_real]
    return max(hits) if hits else None


#: The margins recorded per case and loop: (column, unit, how it is read from
#: a :class:`~flixpy.analysis.margins.Margins`).  Missing -> NaN.
MARGIN_COLUMNS = (
    ("gm_increase_db", "dB", lambda m: m.gm_high_db),
    ("gm_increase_rad_s", "rad/s", lambda m: m.gm_high_frequency),
    ("gm_reduction_db", "dB", lambda m: m.gm_low_db),
    ("gm_reduction_rad_s", "rad/s", lambda m: m.gm_low_frequency),
    ("pm_deg", "deg", lambda m: m.pm_deg),
    ("pm_rad_s", "rad/s", lambda m: m.pm_frequency),
    ("delay_margin_s", "s", lambda m: getattr(m, "delay_margin", None)),
    ("disk_alpha", "", _disk_alpha),
    ("vector_margin", "", lambda m: m.vector_margin),
    ("closed_loop_max_real", "1/s", lambda m: m.closed_loop_max_real),
    ("closed_loop_max_real_rad_s", "rad/s", _max_real_frequency),
    ("closed_loop_stable", "", lambda m: float(bool(m.closed_loop_stable))),
    ("gain_crossovers", "", lambda m: len(m.gain_crossovers)),
    ("phase_crossovers", "", lambda m: len(m.phase_crossovers)),
    ("peaks", "", lambda m: len(m.peaks)),
)


_PINNED = False


def pin_threads() -> None:
    """One BLAS/LAPACK thread in this process (once): the same arithmetic,
    so the same bits, whichever process runs a case."""
    global _PINNED
    if not _PINNED:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)
        _PINNED = True


def warm_up() -> None:
    """Import what a case uses, so that a worker's first case costs what the others do."""
    import scipy.optimize  # noqa: F401
    import scipy.signal  # noqa: F401

    from ..analysis import margins, requirements  # noqa: F401


@dataclass
class Job:
    """Everything a worker needs to run any case of a dispersion run.

    Attributes
    ----------
    source : str
        The dispersion file as given (messages).
    title : str
        The dispersion dataset's title.
    input_path : str
        The input file rebuilt.
    system : str
        The system analysed (its title).
    closure : int
        Sign of the unity feedback closing the other loops (+1: Flixan).
    plan : CasePlan
        The parameter lines and the numbering of the cases.
    rebuilder : Rebuilder
        The input file, parsed once and run once as it is.
    requirements : object or None
        The requirements (``flixpy.analysis.requirements``) or None.
    requirements_path : str or None
    omega : ndarray or None
        The margins' frequency grid (None: the margins' default).
    loops : list of str
        The loop (input) labels of the system.
    condition : str
        The flight condition (the text after "Open-Loop System at").
    target : (float, float)
        Probability and confidence of the order-statistics statement.
    text : str
        The dispersion dataset's lines, kept with the results.
    """

    source: str
    title: str
    input_path: str
    system: str
    closure: int
    plan: CasePlan
    rebuilder: Rebuilder
    requirements: object | None = None
    requirements_path: str | None = None
    omega: np.ndarray | None = None
    loops: list = field(default_factory=list)
    condition: str = ""
    target: tuple = (0.99865, 0.90)
    text: str = ""

    @property
    def n_cases(self) -> int:
        return self.plan.n_cases

    @property
    def parameter_names(self) -> list[str]:
        return [d.name for d in self.plan.lines]


@dataclass
class CaseResult:
    """What case ``k`` gave.

    ``values`` are the parameter values (file order); ``margins`` has one
    row per loop and one column per :data:`MARGIN_COLUMNS`; ``checks`` one
    dict per loop, requirement key -> (passed, value, limit); ``error`` the
    message of a failed case (then the margins are NaN and every check
    fails).  ``seconds`` is the (rebuild, margins, checks) split.
    """

    case: int
    values: np.ndarray
    margins: np.ndarray
    checks: list
    error: str = ""
    seconds: tuple = (0.0, 0.0, 0.0)


def _read_text(d: ds.Dataset, path: Path) -> str:
    lines = path.read_text(errors="replace").splitlines()
    return "\n".join(lines[d.line - 1:d.end_line])


def load_job(path, *, title: str | None = None, requirements=None, n_cases: int | None = None,
             seed: int | None = None, n_frequencies: int | None = None, hint: str = "") -> Job:
    """Read a dispersion dataset and prepare its run.

    Parameters
    ----------
    path : path-like
        A file holding DISPERSION ANALYSIS datasets.
    title : str, optional
        Which one (default: the file's only one).
    requirements : path-like, optional
        A requirements file in place of the dataset's ``Requirements File``.
    n_cases, seed, n_frequencies : int, optional
        In place of the dataset's Number of Cases, Base Seed and Frequency
        Points.
    hint : str, optional
        How the caller names a dataset (the command line names its option),
        added to the message when the file has several.

    Raises
    ------
    FlixpyError
        Located at the dispersion file's line: a missing input file, a
        system no step makes, a parameter the input file does not have.
    """
    path = Path(path)
    inp = parse_file(path)
    found = [d for d in inp.datasets if isinstance(d, ds.Dispersion)
             and (title is None or d.title == " ".join(title.split()))]
    if not found:
        raise FlixpyError(("no dispersion dataset" + (f" titled '{title}'" if title else "")
                           + " in this file")
                          + did_you_mean(title or "", inp.titles(ds.Dispersion.KIND),
                                         none="the file has none"), file=inp.name)
    if len(found) > 1:
        raise FlixpyError(f"{len(found)} dispersion datasets in this file: name one{hint} ("
                          + ", ".join(f"'{d.title}'" for d in found) + ")", file=inp.name)
    d = found[0]
    where = dict(file=inp.name, kind=d.KIND, title=d.title)
    if d.input_file is None or d.system is None:
        raise FlixpyError("expected 'Input File' and 'System to Analyse' lines", line=d.line, **where)
    target = (path.parent / d.input_file.text)
    problem = missing_file(target, d.input_file.text, "Input File")
    if problem:
        raise FlixpyError(problem, line=d.input_file.line, **where)
    try:
        rb = Rebuilder(target, until=d.system.text)
    except FlixpyError as exc:
        if exc.file == target.name and exc.line is None:      # no step makes the system
            raise FlixpyError(f"System to Analyse: {exc.message}", line=d.system.line,
                              **where) from None
        raise
    lines = []
    for i, spec in enumerate(d.parameters):
        p = resolve(rb.inp, spec.kind, spec.title, spec.field, line=spec.line, file=inp.name)
        for other in lines:
            if other.parameter.key == p.key and other.parameter.paths == p.paths \
                    and other.parameter.derived == p.derived:
                raise FlixpyError(f"{p.name}: dispersed twice (first on line {other.spec.line})",
                                  line=spec.line, **where)
        nominal = p.get(rb.inp.find(p.cls, p.title))
        lines.append(Dispersed(p, spec, nominal, i))
    try:
        plan = CasePlan.of(lines, seed if seed is not None else d.seed,
                           n_cases if n_cases is not None else d.n_cases)
    except FlixpyError as exc:
        raise exc.located(**where) from None
    ol = rb.nominal.system(d.system.text)
    if ol.n_inputs != ol.n_outputs or ol.n_inputs == 0:
        raise FlixpyError(f"System to Analyse: '{ol.title}' has {ol.n_inputs} inputs and "
                          f"{ol.n_outputs} outputs; the loops need one input and one output each",
                          line=d.system.line, **where)
    _refuse_ineffective(rb, ol.title, plan.lines, where)
    req, req_path = None, None
    if requirements is not None:
        req_path = str(requirements)
    elif d.requirements is not None:
        req_path = str(path.parent / d.requirements.text)
        problem = missing_file(req_path, d.requirements.text, "Requirements File")
        if problem:
            raise FlixpyError(problem, line=d.requirements.line, **where)
    if req_path is not None:
        req = _load_requirements(req_path)
    nf = n_frequencies if n_frequencies is not None else d.n_frequencies
    omega = None if nf is None else np.logspace(-3.0, 3.0, int(nf))
    from ..analysis.requirements import condition_of
    return Job(source=str(path), title=d.title, input_path=str(target), system=ol.title,
               closure=d.closure, plan=plan, rebuilder=rb, requirements=req,
               requirements_path=req_path, omega=omega, loops=list(ol.inputs),
               condition=condition_of(ol.title), target=tuple(d.target),
               text=_read_text(d, path))


def _refuse_ineffective(rb: Rebuilder, system: str, lines, where: dict) -> None:
    """One located error for the first parameter line whose range leaves the analysed
    system unchanged (:func:`flixpy.dispersion.effect.ineffective_lines`)."""
    from .effect import ineffective_lines, range_ends

    idle = ineffective_lines(rb, system, lines)
    if not idle:
        return
    d = idle[0]
    lo, hi = range_ends(d)
    more = [str(x.spec.line) for x in idle[1:]]
    raise FlixpyError(f"{d.name}: '{system}' is the same at both ends of this line's range "
                      f"({lo:.6g} and {hi:.6g}) as at the nominal {d.nominal:.6g} (A, B, C, D "
                      "identical): expected a parameter the analysed system depends on; remove "
                      "the line" + (f" (line{'s' if len(more) > 1 else ''} {', '.join(more)} "
                                    "likewise)" if more else ""),
                      line=d.spec.line, **where)


def _load_requirements(path):
    from ..analysis.requirements import load_requirements

    return load_requirements(path)


def case_margins(open_loop, closure: int, omega=None) -> list:
    """Every loop's margins of one case's open-loop system, the other loops
    closed (:func:`flixpy.analysis.margins.loop_margins`)."""
    from ..analysis.margins import loop_margins

    return [loop_margins(open_loop, i + 1, closure, omega=omega) for i in range(open_loop.n_inputs)]


#: How far a resonance peak's magnitude may move between grids (dB): the margins' peak
#: search starts from the grid's maximum, and on the T82 cases the refined magnitude of a
#: slosh-band peak differs by up to 0.005 dB between any two grids of 1000 to 44000 points.
PEAK_DB = 0.01


def grid_differences(reference: list, coarse: list) -> list[str]:
    """What the margins on a coarser grid miss or misplace, loop by loop, against the
    margins on the reference grid: every gain and phase crossover (same number, frequency
    and margin within 1e-9 relative) and every resonance peak (same number, magnitude
    within :data:`PEAK_DB`).  Empty: the coarse grid found every margin."""
    out = []
    for a, b in zip(reference, coarse):
        for what, value in (("gain_crossovers", "phase_margin_deg"),
                            ("phase_crossovers", "gain_margin_db"), ("peaks", "magnitude_db")):
            xa, xb = getattr(a, what), getattr(b, what)
            if len(xa) != len(xb):
                out.append(f"loop {a.loop}: {len(xa)} {what.replace('_', ' ')} on the reference "
                           f"grid, {len(xb)} on the coarse one")
                continue
            for p, q in zip(xa, xb):
                fa, fb = p.frequency, q.frequency
                va, vb = getattr(p, value), getattr(q, value)
                if what == "peaks":
                    ok = abs(va - vb) <= PEAK_DB
                else:
                    ok = (fa == fb or abs(fa - fb) <= 1e-9 * abs(fa)) and \
                        (va == vb or abs(va - vb) <= 1e-9 * max(abs(va), 1.0))
                if not ok:
                    out.append(f"loop {a.loop}: {what.replace('_', ' ')} at {fa:.9g} rad/s "
                               f"({value} {va:.9g}) moves to {fb:.9g} rad/s ({vb:.9g})")
    return out


def case_checks(job: Job, margins: list) -> list[dict]:
    """Per loop: requirement key -> (passed, worst value, limit)."""
    if job.requirements is None:
        return [{} for _ in margins]
    out = []
    for m in margins:
        out.append({c.key: (bool(c.passed), _num(c.value), float(c.limit))
                    for c in job.requirements.check(m, job.condition)})
    return out


def case_datasets(job: Job, k: int) -> list[ds.Dataset]:
    """The replaced datasets of case ``k`` (one per dataset a line changes)."""
    values = job.plan.values(k)
    return apply(job.rebuilder.inp, [(d.parameter, v) for d, v in zip(job.plan.lines, values)])


def case_systems(job: Job, k: int):
    """The systems file of case ``k`` (in memory), up to the analysed system."""
    return job.rebuilder.build(*case_datasets(job, k))


def evaluate(job: Job, k: int) -> CaseResult:
    """Run case ``k`` (see the module docstring); never raises for a case
    that fails to build or analyse."""
    pin_threads()
    t0 = time.perf_counter()
    values = job.plan.values(k)
    nl = len(job.loops)
    blank = np.full((nl, len(MARGIN_COLUMNS)), np.nan)
    t1 = t2 = t0
    try:
        sf = job.rebuilder.build(*apply(job.rebuilder.inp,
                                        [(d.parameter, v) for d, v in zip(job.plan.lines, values)]))
        ol = sf.system(job.system)
        t1 = time.perf_counter()
        ms = case_margins(ol, job.closure, job.omega)
        t2 = time.perf_counter()
        table = np.array([[_num(get(m)) for _, _, get in MARGIN_COLUMNS] for m in ms])
        checks = case_checks(job, ms)
    except Exception as exc:                  # noqa: BLE001 - a failed case is a result
        msg = str(exc) if isinstance(exc, FlixpyError) else f"{type(exc).__name__}: {exc}"
        return CaseResult(k, values, blank, [{} for _ in range(nl)], msg or type(exc).__name__,
                          (time.perf_counter() - t0, 0.0, 0.0))
    t3 = time.perf_counter()
    return CaseResult(k, values, table, checks, "", (t1 - t0, t2 - t1, t3 - t2))
