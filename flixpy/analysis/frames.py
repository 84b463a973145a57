"""Analysis results as pandas DataFrames and as short reprs for notebooks.

pandas is optional (``pip install "flixpy[pandas]"``); only ``to_frame``
needs it, and without it raises :class:`PandasMissing` (an ImportError and a
:class:`~flixpy.errors.FlixpyError`) that says how to install it.

Column names carry their unit, one name per quantity (the same in every
frame; docs/analysis_cli.md, "Names and units"): ``frequency_rad_s``,
``phase_deg``, ``magnitude_db``, ``phase_margin_deg``, ``gain_margin_db``,
``delay_margin_s``, ``damping``, ``time_constant_s``.  What an eigenvalue *is*
(rigid, slosh, flex, ...) is ``mode_class``; where it *lies* (stable,
unstable, axis, origin) is ``location``; the sort of a margin row
(``gain crossover``, ``phase crossover``, ``peak``) is ``row``, and its
qualifier (``gain increase``, ``phase stabilized``, ...) ``kind``.
"""

from __future__ import annotations

import math

from ..display import html_table, short
from ..errors import FlixpyError

__all__ = ["PandasMissing", "pandas", "margins_frame", "margins_summary_frame", "damp_frame",
           "results_frame", "margins_repr", "margins_html", "DampTable"]


class PandasMissing(FlixpyError, ImportError):
    """``to_frame()`` was called where pandas is not installed."""


def pandas():
    """The pandas module, or :class:`PandasMissing` saying how to get it."""
    try:
        import pandas as pd
    except ImportError:
        raise PandasMissing("to_frame() needs pandas, an optional dependency of flixpy: "
                            "pip install 'flixpy[pandas]' (or pip install pandas)") from None
    return pd


def _num(v):
    """A float for a frame cell: None and non-finite stay as NaN/inf."""
    if v is None:
        return math.nan
    return float(v)


_MARGIN_COLUMNS = ["loop", "loop_name", "row", "frequency_rad_s", "magnitude_db", "phase_deg",
                   "phase_margin_deg", "delay_margin_s", "gain_margin_db", "kind",
                   "stability_change", "mode_class", "mode_state", "mode_frequency_rad_s",
                   "mode_damping"]


def _db(mag: float) -> float:
    return 20.0 * math.log10(mag) if mag > 0 else -math.inf


def margin_rows(m) -> list[dict]:
    """One dict per gain crossover, phase crossover and peak of a
    :class:`~flixpy.analysis.margins.Margins`, in frequency order."""
    rows = []
    base = {"loop": m.loop, "loop_name": m.loop_name}
    for g in m.gain_crossovers:
        rows.append({**base, "row": "gain crossover", "frequency_rad_s": g.frequency,
                     "magnitude_db": 0.0, "phase_deg": g.phase_deg,
                     "phase_margin_deg": g.phase_margin_deg, "delay_margin_s": g.delay_margin})
    for p in m.phase_crossovers:
        rows.append({**base, "row": "phase crossover", "frequency_rad_s": p.frequency,
                     "magnitude_db": _db(p.magnitude), "phase_deg": -180.0,
                     "gain_margin_db": p.gain_margin_db, "kind": p.kind,
                     "stability_change": p.stability_change})
    for k in m.peaks:
        rows.append({**base, "row": "peak", "frequency_rad_s": k.frequency,
                     "magnitude_db": k.magnitude_db, "phase_deg": k.phase_deg, "kind": k.kind,
                     "mode_class": k.mode_class, "mode_state": k.mode_state,
                     "mode_frequency_rad_s": _num(k.mode_frequency),
                     "mode_damping": _num(k.mode_damping)})
    rows.sort(key=lambda r: r["frequency_rad_s"])
    return rows


def margins_frame(m):
    """Every crossing and peak of one loop's margins as a DataFrame (one row
    each; columns :data:`_MARGIN_COLUMNS`, NaN where a row has no such value)."""
    pd = pandas()
    return pd.DataFrame(margin_rows(m), columns=_MARGIN_COLUMNS)


_SUMMARY = [("gm_high_db", "gain_margin_increase_db"),
            ("gm_high_frequency", "gain_margin_increase_frequency_rad_s"),
            ("gm_low_db", "gain_margin_reduction_db"),
            ("gm_low_frequency", "gain_margin_reduction_frequency_rad_s"),
            ("pm_deg", "phase_margin_deg"), ("pm_frequency", "phase_margin_frequency_rad_s"),
            ("delay_margin", "delay_margin_s"),
            ("closed_loop_max_real", "closed_loop_max_real_1_s")]


def margins_summary_frame(margins_list):
    """One row per loop (a list of :class:`Margins`, e.g. from
    :func:`flixpy.analysis.all_loop_margins`): the summary margins, the disk
    margin and the closed-loop verdict."""
    pd = pandas()
    rows = []
    for m in margins_list:
        r = {"loop": m.loop, "loop_name": m.loop_name, "title": m.title}
        r.update({new: _num(getattr(m, old)) for old, new in _SUMMARY})
        r["disk_alpha"] = _num(m.disk.alpha) if m.disk is not None else math.nan
        r["disk_phase_deg"] = _num(m.disk.phase_deg) if m.disk is not None else math.nan
        r["closed_loop"] = m.closed_loop_verdict
        rows.append(r)
    return pd.DataFrame(rows)


def _f(v, spec=".4g") -> str:
    return "-" if v is None else format(v, spec)


def margins_repr(m) -> str:
    loop = f" loop {m.loop} ({m.loop_name})" if m.loop is not None else ""
    return (f"<Margins '{short(m.title, 40)}'{loop}: GM +{_f(m.gm_high_db, '.2f')}/"
            f"{_f(m.gm_low_db, '.2f')} dB, PM {_f(m.pm_deg, '.2f')} deg at "
            f"{_f(m.pm_frequency)} rad/s; {len(m.gain_crossovers)} gain, "
            f"{len(m.phase_crossovers)} phase crossovers, {len(m.peaks)} peaks; "
            f"closed loop {m.closed_loop_verdict}>")


def margins_html(m) -> str:
    loop = f" loop {m.loop} ({m.loop_name})" if m.loop is not None else ""
    head = html_table([
        ("gain margin (increase)", f"{_f(m.gm_high_db, '.3f')} dB at {_f(m.gm_high_frequency)} rad/s"),
        ("gain margin (reduction)", f"{_f(m.gm_low_db, '.3f')} dB at {_f(m.gm_low_frequency)} rad/s"),
        ("phase margin", f"{_f(m.pm_deg, '.3f')} deg at {_f(m.pm_frequency)} rad/s"),
        ("delay margin", f"{_f(m.delay_margin)} s"),
        ("closed loop", m.closed_loop_verdict)])
    rows = [[r["row"], f"{r['frequency_rad_s']:.6g}", f"{r.get('magnitude_db', math.nan):.2f}",
             f"{r.get('phase_deg', math.nan):.2f}",
             _f(r.get("phase_margin_deg"), ".2f") if "phase_margin_deg" in r
             else _f(r.get("gain_margin_db"), ".2f"), r.get("kind", ""), r.get("mode_class", "")]
            for r in margin_rows(m)]
    body = html_table(rows, ("row", "frequency (rad/s)", "|L| (dB)", "phase (deg)",
                             "margin (deg | dB)", "kind", "mode class"))
    import html
    return f"<div><b>Margins</b> {html.escape(m.title)}{html.escape(loop)}{head}{body}</div>"


def damp_frame(rows):
    """A :func:`~flixpy.analysis.damp` table as a DataFrame, one row per
    eigenvalue (``real``, ``imag``, ``location``, ``frequency_rad_s``,
    ``damping``, ``time_constant_s``, ``mode_class``, ``state``,
    ``participation``)."""
    pd = pandas()
    return pd.DataFrame([{"real": r.eigenvalue.real, "imag": r.eigenvalue.imag,
                          "location": r.kind, "frequency_rad_s": r.frequency_rad_s,
                          "damping": _num(r.damping), "time_constant_s": r.time_constant_s,
                          "mode_class": r.mode_class, "state": r.state,
                          "participation": r.participation} for r in rows])


class DampTable(list):
    """What :func:`~flixpy.analysis.damp` returns: a list of
    :class:`~flixpy.analysis.damp.DampRow` with :meth:`to_frame`, the text
    table as ``str()`` and an HTML table in Jupyter."""

    def to_frame(self):
        """The table as a pandas DataFrame (see :func:`damp_frame`)."""
        return damp_frame(self)

    def __repr__(self) -> str:
        n = len(self)
        unstable = sum(r.kind == "unstable" for r in self)
        return f"<damp table: {n} eigenvalues, {unstable} unstable>"

    def __str__(self) -> str:
        from .damp import damp_table
        return damp_table(list(self))

    def _repr_html_(self) -> str:
        return html_table([[f"{r.eigenvalue.real:.6g}{r.eigenvalue.imag:+.6g}j", r.kind,
                            f"{r.frequency_rad_s:.6g}", _f(r.damping), _f(r.time_constant_s),
                            r.mode_class, f"{r.state} ({100 * r.participation:.0f} %)"]
                           for r in self],
                          ("eigenvalue", "location", "wn (rad/s)", "zeta", "tau (s)", "class",
                           "dominant state"))


def results_frame(res, nominal: bool = False):
    """A dispersion results file (:class:`~flixpy.analysis.dispersion_results.Results`)
    as a DataFrame: one row per case and loop written, with ``case``,
    ``draw``, ``corner``, ``loop`` (its label), one column per parameter,
    one per margin (named ``<margin>_<unit>`` when the unit is not already
    in the name), ``passed`` (every requirement of the loop met), ``failed``
    and ``error``.  ``nominal=True``: the nominal case instead."""
    import numpy as np

    pd = pandas()
    g = res.nominal if nominal else {k: getattr(res, k) for k in (
        "case", "draw", "corner", "loop", "values", "margins", "passed", "failed", "error",
        "done")}
    done = np.asarray(g["done"], bool)
    rows = np.flatnonzero(done)
    data = {"case": np.asarray(g["case"])[rows], "draw": np.asarray(g["draw"])[rows],
            "corner": np.asarray(g["corner"])[rows],
            "loop": [res.loops[int(i)] for i in np.asarray(g["loop"])[rows]]}
    values = np.asarray(g["values"]).reshape(len(done), -1)
    for j, name in enumerate(res.parameters):
        data[name] = values[rows, j]
    margins = np.asarray(g["margins"]).reshape(len(done), -1)
    for j, (name, unit) in enumerate(zip(res.margin_names, res.margin_units)):
        suffix = unit.replace("/", "_").replace(" ", "_")
        col = name if not suffix or name.endswith(suffix) else f"{name}_{suffix}"
        data[col] = margins[rows, j]
    passed = np.asarray(g["passed"]).reshape(len(done), -1)[rows]
    data["passed"] = [bool(np.all(p != 0)) for p in passed]
    data["failed"] = np.asarray(g["failed"], bool)[rows]
    data["error"] = [g["error"][i] for i in rows]
    return pd.DataFrame(data)
