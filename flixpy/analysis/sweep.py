"""Parameter sweeps: rebuild an input file's systems with one value changed.

:func:`slosh_damping_boundary` finds, by bisection, the smallest damping
ratio of one slosh mode for which the closed loop is stable (the seed,
Section 1: "baffles will be required inside the LOX tank to increase the
damping coefficient").  Each trial rebuilds the batch in memory with the
flight-vehicle dataset replaced (:class:`flixpy.runner.Rebuilder`, the same
machinery as ``flixpy run``; nothing is written): the mixing logic, plant,
open-loop and closed-loop interconnections are rebuilt from it, the steps
before it are reused.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable

from .. import datasets as ds
from ..errors import FlixpyError
from ..inp import normalize_title
from ..runner import Rebuilder, rebuild
from .sim import stability

__all__ = ["Rebuilder", "rebuild", "with_slosh_damping", "slosh_damping_boundary",
           "smallest_stable", "SweepResult"]


def _quiet(msg: str) -> None:
    pass


def with_slosh_damping(vehicle: ds.FlightVehicle, slosh_name: str, damping: float,
                       axes: str = "yz") -> ds.FlightVehicle:
    """Copy of a flight-vehicle dataset with one slosh mode's damping set.

    Parameters
    ----------
    vehicle : FlightVehicle
    slosh_name : str
        Name of the slosh mode (first word of its label, e.g. ``"LOX"``;
        case-insensitive).
    damping : float
        Damping ratio (zeta), >= 0.
    axes : {"yz", "y", "z"}
        Which damping to set (default both).
    """
    if not (math.isfinite(damping) and damping >= 0):
        raise FlixpyError(f"slosh damping must be a number >= 0, got {damping!r}")
    names = [s.name for s in vehicle.slosh]
    hits = [i for i, s in enumerate(vehicle.slosh) if s.name.lower() == slosh_name.strip().lower()]
    if not hits:
        raise FlixpyError(f"flight vehicle '{vehicle.title}' has no slosh mode '{slosh_name}' "
                          + (f"(it has: {', '.join(names)})" if names else "(it has none)"))
    if axes not in ("yz", "y", "z"):
        raise FlixpyError(f"axes must be 'yz', 'y' or 'z', got {axes!r}")
    slosh = list(vehicle.slosh)
    s = slosh[hits[0]]
    kw = {}
    if "y" in axes:
        kw["damping_y"] = float(damping)
    if "z" in axes:
        kw["damping_z"] = float(damping)
    slosh[hits[0]] = dataclasses.replace(s, **kw)
    return dataclasses.replace(vehicle, slosh=slosh)


@dataclass
class SweepResult:
    """Result of :func:`slosh_damping_boundary`.

    Attributes
    ----------
    damping : float or None
        Smallest damping in ``[lo, hi]`` found to keep the closed loop
        stable (upper end of the final bisection bracket); ``lo`` when the
        loop is already stable at ``lo``; None when it is unstable at ``hi``.
    status : str
        ``"boundary"`` (found inside the range), ``"stable at lo"`` or
        ``"unstable at hi"``.
    nominal_damping : float
        The damping of the mode in the input file.
    nominal_stable : bool or None
        Stability with the nominal damping (always evaluated; None only
        for a result built by hand).
    evaluations : list of (damping, max real part, stable)
    """

    input: str
    vehicle: str
    slosh: str
    closed_loop: str
    lo: float
    hi: float
    damping: float | None
    status: str
    bracket: tuple
    nominal_damping: float
    nominal_stable: bool | None = None
    evaluations: list = field(default_factory=list)

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["bracket"] = list(self.bracket)
        d["evaluations"] = [{"damping": z, "max_real": r, "stable": s}
                            for z, r, s in self.evaluations]
        return d


def smallest_stable(is_stable: Callable[[float], bool], lo: float, hi: float, *,
                    rtol: float = 1e-3, max_iter: int = 60):
    """Bisection for the smallest value in ``[lo, hi]`` with ``is_stable`` true.

    ``is_stable`` must be monotonic (false below a boundary, true above).
    The bisection is geometric (``sqrt(a b)``) when ``lo > 0``, arithmetic
    otherwise, and stops when the bracket ``[a, b]`` is narrower than
    ``rtol * b``.

    Returns
    -------
    status : str
        ``"boundary"``, ``"stable at lo"`` or ``"unstable at hi"``.
    value : float or None
        Upper end of the final bracket (a stable value), ``lo``, or None.
    bracket : tuple of float
    """
    lo, hi = float(lo), float(hi)
    if not is_stable(hi):
        return "unstable at hi", None, (lo, hi)
    if is_stable(lo):
        return "stable at lo", lo, (lo, lo)
    a, b = lo, hi
    for _ in range(max_iter):
        if b - a <= rtol * b:
            break
        mid = math.sqrt(a * b) if a > 0 else 0.5 * (a + b)
        if not a < mid < b:
            break
        if is_stable(mid):
            b = mid
        else:
            a = mid
    return "boundary", b, (a, b)


def _closed_loop_title(rb: Rebuilder, given: str | None) -> str:
    if given is not None:
        return normalize_title(given)
    made = [d.title for d in rb.steps
            if isinstance(d, ds.Interconnection) and d.title.lower().startswith("closed-loop")]
    if len(made) == 1:
        return made[0]
    raise FlixpyError("cannot tell which system is the closed loop "
                      + (f"({', '.join(made)}); " if made else "(no 'Closed-Loop ...' "
                         "interconnection among the steps); ")
                      + "give its title", file=rb.inp.name)


def slosh_damping_boundary(inp_path, vehicle_title: str | None, slosh_name: str,
                           closed_loop_title: str | None, lo: float, hi: float, *,
                           rtol: float = 1e-3, max_iter: int = 60, axes: str = "yz",
                           log: Callable[[str], None] = _quiet) -> SweepResult:
    """Smallest slosh damping that keeps the closed loop stable, by bisection.

    The vehicle of ``inp_path`` is rebuilt with the damping of slosh mode
    ``slosh_name`` set to a trial value (both y and z by default), all
    downstream systems of the batch are rebuilt in memory, and the closed
    loop is judged by the shared stability decision
    (:mod:`flixpy.spectrum`: every eigenvalue not at the origin
    has a negative real part beyond its own error bound).  Stability is
    assumed to be monotonic in the damping inside ``[lo, hi]``.  The nominal
    damping of the file is evaluated too (``nominal_stable``).

    Parameters
    ----------
    inp_path : path-like
        The ``.Inp`` file (its systems file is not written).
    vehicle_title : str or None
        Title of the flight-vehicle dataset; None for the only one.
    slosh_name : str
        Slosh mode name, e.g. ``"LOX"``.
    closed_loop_title : str or None
        Title of the closed-loop system; None for the only interconnection
        whose title starts with "Closed-Loop".
    lo, hi : float
        Damping range, ``0 <= lo < hi``.
    rtol : float, optional
        Bisection stops when the bracket is narrower than ``rtol * hi_bracket``
        (geometric bisection when ``lo > 0``).
    max_iter : int, optional
    axes : {"yz", "y", "z"}, optional
    log : callable, optional
        Progress messages.

    Returns
    -------
    SweepResult
    """
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise FlixpyError(f"damping range must satisfy 0 <= lo < hi, got {lo!r}:{hi!r}")
    rb = Rebuilder(inp_path)
    vehicle = rb.find(ds.FlightVehicle, vehicle_title)
    cl_title = _closed_loop_title(rb, closed_loop_title)
    if not rb.affected(vehicle, until=cl_title):
        raise FlixpyError(f"'{cl_title}' is made before '{vehicle.title}' is used: changing the "
                          "vehicle does not change it", file=rb.inp.name)
    with_slosh_damping(vehicle, slosh_name, lo, axes)     # validates the name
    mode = next(s for s in vehicle.slosh if s.name.lower() == slosh_name.strip().lower())
    nominal = mode.damping_y if "y" in axes else mode.damping_z
    evals = []

    def is_stable(z):
        sf = rb.build(with_slosh_damping(vehicle, slosh_name, z, axes), until=cl_title)
        st = stability(sf.system(cl_title))
        evals.append((float(z), st.max_real, st.stable))
        log(f"    {slosh_name} damping {z:.6g}: max real part {st.max_real:+.6g} "
            f"-> {'stable' if st.stable else 'unstable'}")
        return st.stable

    res = SweepResult(input=str(inp_path), vehicle=vehicle.title, slosh=mode.name,
                      closed_loop=cl_title, lo=float(lo), hi=float(hi), damping=None,
                      status="", bracket=(float(lo), float(hi)), nominal_damping=float(nominal),
                      evaluations=evals)
    res.status, res.damping, res.bracket = smallest_stable(is_stable, lo, hi, rtol=rtol,
                                                           max_iter=max_iter)
    for z, _r, s in evals:
        if z == nominal:
            res.nominal_stable = s
    if res.nominal_stable is None:          # the bisection did not visit it
        res.nominal_stable = is_stable(nominal)
    return res
