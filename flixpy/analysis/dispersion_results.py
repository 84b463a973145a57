"""The results file of a dispersion run (HDF5), written case by case.

One row per case and loop (row ``k * n_loops + i`` is case ``k``, loop
``i``), so a case's rows have the same place whatever order the cases
finish in, and the writer holds nothing but the open file.  Layout::

    /                   attrs: format = "flixpy dispersion results", version = 1,
                        source, title, input, system, closure, condition, seed,
                        n_draws, n_corners, n_cases, target_probability,
                        target_confidence, requirements, requirements_text,
                        dispersion_text, grid, flixpy_version, input_sha256 (the
                        input file's bytes), cases_run (cases with results), cases_failed,
                        grid_check, lost_workers, restarts (summed over the sessions of a
                        resumed run), complete (False: an interrupted run, resumable)
    /parameters         names, nominal, distribution, relative, low, high, sigma,
                        truncation (NaN: none), line       (one entry per parameter line)
    /loops              names                               (the loop labels)
    /cases/case, draw, corner, loop     int, one per row
    /cases/values       float (rows x parameters)    the case's parameter values
    /cases/margins      float (rows x margins)       attrs names, units
    /checks/keys, text  the requirement keys (gain_margin[0], ...) and, per loop and key,
                        what the requirement says ("" where the loop has no such requirement)
    /cases/passed       int8  (rows x requirements)  1 PASS, 0 FAIL, -1 not required
                                                     for that loop
    /cases/check_value  float (rows x requirements)  the worst value judged
    /cases/check_limit  float (rows x requirements)
    /cases/failed       bool, /cases/error  str      a case that did not build or analyse
    /cases/done         bool                         the row has been written
    /nominal/...        the same arrays for the nominal case (one row per loop)

A failed case has NaN margins and every requirement FAIL (0).

The file a run leaves is written by :func:`write_canonical` from the file it
streamed into: every group, dataset and attribute in name order, the rows in
order, no timestamps.  It holds nothing of when, where or in what order the
cases ran (no wall time, no worker count), so an interrupted run finished by
a resumed one gives the same bytes as an uninterrupted run of the same cases.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FlixpyError

__all__ = ["RESULTS_FORMAT", "ResultsWriter", "Results", "read_results", "is_results_file",
           "write_canonical", "done_cases"]

RESULTS_FORMAT = "flixpy dispersion results"


def _h5py():
    import h5py

    return h5py


def _strings(f, name, values):
    h5py = _h5py()
    f.create_dataset(name, data=np.array([str(v) for v in values], dtype=object),
                     dtype=h5py.string_dtype())


class ResultsWriter:
    """Writes the results of one run into an open HDF5 file (see module docstring).

    Parameters
    ----------
    f : h5py.File
        Opened for writing.
    meta : dict
        The root attributes.
    parameters : list of dict
        Per parameter line: name, nominal, distribution, relative, low, high,
        sigma, truncation, line.
    loops : list of str
    margin_names, margin_units : list of str
    check_keys : list of str
        Every requirement key of any loop.
    check_text : list of list of str
        Per loop and key, what the requirement says (``""``: the loop has
        no such requirement).
    n_cases : int
    """

    def __init__(self, f, meta, parameters, loops, margin_names, margin_units, check_keys,
                 check_text, n_cases):
        h5py = _h5py()
        self.f = f
        for k, v in meta.items():
            f.attrs[k] = "" if v is None else v
        f.attrs["format"] = RESULTS_FORMAT
        f.attrs["version"] = 1
        f.attrs["complete"] = False
        g = f.create_group("parameters")
        _strings(g, "names", [p["name"] for p in parameters])
        _strings(g, "distribution", [p["distribution"] for p in parameters])
        for key in ("nominal", "low", "high", "sigma", "truncation"):
            g.create_dataset(key, data=np.array([_nan(p[key]) for p in parameters], float))
        g.create_dataset("relative", data=np.array([bool(p["relative"]) for p in parameters]))
        g.create_dataset("line", data=np.array([int(p["line"]) for p in parameters], np.int64))
        _strings(f.create_group("loops"), "names", loops)
        self.nl, self.keys = len(loops), list(check_keys)
        self.applies = np.array([[bool(t) for t in row] for row in check_text], bool).reshape(
            self.nl, len(self.keys))
        c = f.create_group("checks")
        _strings(c, "keys", self.keys)
        c.create_dataset("text", data=np.array([[str(t) for t in row] for row in check_text],
                                               dtype=object).reshape(self.nl, len(self.keys)),
                         dtype=h5py.string_dtype())
        self.cases = self._group(f.create_group("cases"), n_cases * self.nl, len(parameters),
                                 margin_names, margin_units, h5py)
        self.nominal = self._group(f.create_group("nominal"), self.nl, len(parameters),
                                   margin_names, margin_units, h5py)

    def _group(self, g, rows, n_par, names, units, h5py):
        chunk = max(1, min(rows, 1024))
        for key, dt in (("case", np.int64), ("draw", np.int64), ("corner", np.int64),
                        ("loop", np.int16), ("failed", bool), ("done", bool)):
            g.create_dataset(key, shape=(rows,), dtype=dt, chunks=(chunk,), fillvalue=0)
        for key, width, dt, fill in (("values", n_par, float, np.nan),
                                     ("margins", len(names), float, np.nan),
                                     ("passed", len(self.keys), np.int8, -1),
                                     ("check_value", len(self.keys), float, np.nan),
                                     ("check_limit", len(self.keys), float, np.nan)):
            g.create_dataset(key, shape=(rows, width), dtype=dt,
                             chunks=(chunk, width) if width else None, fillvalue=fill)
        g.create_dataset("error", shape=(rows,), dtype=h5py.string_dtype(), chunks=(chunk,))
        g["margins"].attrs["names"] = list(names)
        g["margins"].attrs["units"] = list(units)
        return g

    def write(self, result, draw: int, corner: int, nominal: bool = False) -> None:
        """Store one :class:`~flixpy.dispersion.engine.CaseResult`."""
        g = self.nominal if nominal else self.cases
        nl = self.nl
        r0 = 0 if nominal else result.case * nl
        sl = slice(r0, r0 + nl)
        g["case"][sl] = -1 if nominal else result.case
        g["draw"][sl] = draw
        g["corner"][sl] = corner
        g["loop"][sl] = np.arange(nl)
        g["values"][sl] = np.broadcast_to(result.values, (nl, result.values.size))
        g["margins"][sl] = result.margins
        failed = bool(result.error)
        passed = np.where(self.applies, 0 if failed else -1, -1).astype(np.int8)
        value = np.full((nl, len(self.keys)), np.nan)
        limit = np.full((nl, len(self.keys)), np.nan)
        for i, checks in enumerate(result.checks):
            for j, key in enumerate(self.keys):
                if key in checks:
                    ok, v, lim = checks[key]
                    passed[i, j], value[i, j], limit[i, j] = int(ok), v, lim
        g["passed"][sl] = passed
        g["check_value"][sl] = value
        g["check_limit"][sl] = limit
        g["failed"][sl] = failed
        g["error"][sl] = [result.error] * nl
        g["done"][sl] = True

    def take(self, other, cases) -> None:
        """Copy the rows of ``cases`` (finished in ``other``, an open results file of
        the same run) into this file."""
        nl, g, src = self.nl, self.cases, other["cases"]
        rows = np.sort(np.asarray(cases, np.int64))
        if rows.size == 0:
            return
        # runs of consecutive cases, at most _BLOCK rows at a time
        breaks = np.flatnonzero(np.diff(rows) != 1) + 1
        for run in np.split(rows, breaks):
            for i in range(0, run.size, max(1, _BLOCK // nl)):
                part = run[i:i + max(1, _BLOCK // nl)]
                sl = slice(int(part[0]) * nl, (int(part[-1]) + 1) * nl)
                for key in g:
                    if g[key].size:
                        g[key][sl] = src[key][sl]

    def finish(self, complete: bool = True, **attrs) -> None:
        for k, v in attrs.items():
            self.f.attrs[k] = v
        self.f.attrs["complete"] = bool(complete)


#: Rows copied at a time (:meth:`ResultsWriter.take`, :func:`write_canonical`).
_BLOCK = 65536


def write_canonical(src, dst) -> None:
    """Write the results file ``src`` again as ``dst``, in a form that depends only on
    its contents: groups, datasets and attributes created in name order, every dataset's
    rows copied in order (block by block), no timestamps (see the module docstring)."""
    h5py = _h5py()

    def attrs(a, b):
        for k in sorted(a.keys()):
            b[k] = a[k]

    def copy(a, b):
        attrs(a.attrs, b.attrs)
        for name in sorted(a.keys()):
            obj = a[name]
            if isinstance(obj, h5py.Group):
                copy(obj, b.create_group(name))
                continue
            kw = dict(shape=obj.shape, dtype=obj.dtype, chunks=obj.chunks, track_times=False)
            if h5py.check_string_dtype(obj.dtype) is None:
                kw["fillvalue"] = obj.fillvalue
            d = b.create_dataset(name, **kw)
            if obj.shape and obj.size:
                for i in range(0, obj.shape[0], _BLOCK):
                    d[i:i + _BLOCK] = obj[i:i + _BLOCK]
            elif obj.shape == ():
                d[()] = obj[()]
            attrs(obj.attrs, d.attrs)

    with h5py.File(str(src), "r") as a, h5py.File(str(dst), "w") as b:
        copy(a, b)


def done_cases(f) -> np.ndarray:
    """The case numbers whose rows an open results file holds (sorted)."""
    nl = max(1, len(f["loops/names"]))
    done = f["cases/done"][()].reshape(-1, nl)
    return np.flatnonzero(done.all(axis=1))


def _nan(v):
    return math.nan if v is None else float(v)


@dataclass
class Results:
    """A results file read back (see the module docstring); arrays by row."""

    path: str
    meta: dict
    parameters: list
    nominal_values: np.ndarray
    loops: list
    margin_names: list
    margin_units: list
    check_keys: list
    check_text: list
    case: np.ndarray
    draw: np.ndarray
    corner: np.ndarray
    loop: np.ndarray
    values: np.ndarray
    margins: np.ndarray
    passed: np.ndarray
    check_value: np.ndarray
    check_limit: np.ndarray
    failed: np.ndarray
    error: list
    done: np.ndarray
    nominal: dict = field(default_factory=dict)
    distributions: list = field(default_factory=list)
    relative: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    low: np.ndarray = field(default_factory=lambda: np.zeros(0))
    high: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sigma: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def n_cases(self) -> int:
        return int(self.meta["n_cases"])

    def margin(self, name: str) -> np.ndarray:
        """Column ``name`` of the margins, by row."""
        return self.margins[:, self.margin_names.index(name)]

    def __repr__(self) -> str:
        return (f"<Results {self.path}: {self.n_cases} cases x {len(self.loops)} loops, "
                f"{int(np.sum(self.done))} rows written, {len(self.parameters)} parameters>")

    def to_frame(self, nominal: bool = False):
        """One row per case and loop as a pandas DataFrame (:func:`.frames.results_frame`)."""
        from .frames import results_frame
        return results_frame(self, nominal)

    def rows(self, loop: int) -> np.ndarray:
        """The rows of loop ``loop`` (0-based) that have been written, in case order."""
        return np.flatnonzero((self.loop == loop) & self.done)


def is_results_file(path) -> bool:
    """Whether ``path`` is an HDF5 file of dispersion results."""
    h5py = _h5py()
    try:
        if not h5py.is_hdf5(str(path)):
            return False
        with h5py.File(str(path), "r") as f:
            return f.attrs.get("format") == RESULTS_FORMAT
    except OSError:
        return False


def _read_group(g):
    def s(key):
        return [x.decode() if isinstance(x, bytes) else str(x) for x in g[key][()]]
    return dict(case=g["case"][()], draw=g["draw"][()], corner=g["corner"][()], loop=g["loop"][()],
                values=g["values"][()], margins=g["margins"][()], passed=g["passed"][()],
                check_value=g["check_value"][()], check_limit=g["check_limit"][()],
                failed=g["failed"][()], error=s("error"), done=g["done"][()])


def read_results(path) -> Results:
    """Read a results file written by :class:`ResultsWriter`."""
    h5py = _h5py()
    if not is_results_file(path):
        raise FlixpyError("not a flixpy dispersion results file", file=str(path))
    with h5py.File(str(path), "r") as f:
        meta = {k: (v.item() if hasattr(v, "item") else v) for k, v in f.attrs.items()}
        g = f["parameters"]
        names = [x.decode() if isinstance(x, bytes) else x for x in g["names"][()]]
        dist = [x.decode() if isinstance(x, bytes) else x for x in g["distribution"][()]]
        loops = [x.decode() if isinstance(x, bytes) else x for x in f["loops/names"][()]]
        mnames = [str(x) for x in f["cases/margins"].attrs["names"]]
        munits = [str(x) for x in f["cases/margins"].attrs["units"]]
        keys = [x.decode() if isinstance(x, bytes) else x for x in f["checks/keys"][()]]
        text = [[x.decode() if isinstance(x, bytes) else x for x in row]
                for row in f["checks/text"][()].reshape(len(loops), len(keys))]
        cases = _read_group(f["cases"])
        nominal = _read_group(f["nominal"])
        nominal_values = g["nominal"][()]
        spec = {k: g[k][()] for k in ("relative", "low", "high", "sigma")}
    return Results(path=str(path), meta=meta, parameters=names, nominal_values=nominal_values,
                   loops=loops, margin_names=mnames, margin_units=munits, check_keys=keys,
                   check_text=text,
                   nominal=nominal, distributions=dist, **spec, **cases)
