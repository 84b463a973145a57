"""Short text and HTML views of flixpy objects, for a Python prompt and Jupyter.

``repr(system)`` is one line (title, sizes, stability), not the matrices;
``_repr_html_`` is what Jupyter shows: the same facts as a small table, with
the signal labels folded away.  :class:`~flixpy.model.System`,
:class:`~flixpy.model.Matrix` and :class:`~flixpy.model.SystemsFile` call
these; the analysis results have theirs in :mod:`flixpy.analysis.frames`.
"""

from __future__ import annotations

import html

__all__ = ["stability_words", "system_repr", "system_html", "matrix_repr", "matrix_html",
           "systems_file_repr", "systems_file_html", "html_table", "short"]

#: Longest title or label shown whole in a repr.
SHORT = 60


def short(text, limit: int = SHORT) -> str:
    """``text`` cut to ``limit`` characters with an ellipsis."""
    text = str(text)
    return text if len(text) <= limit else text[:limit - 1] + "\u2026"


def stability_words(system) -> str:
    """``"stable"``, or ``"unstable (2 unstable, 4 at the origin)"``: the
    verdict of :func:`flixpy.spectrum.spectrum`, the shared decision."""
    from .spectrum import spectrum

    if system.n_states == 0:
        return "static"
    sp = spectrum(system.A, vectors=False)
    parts = [f"{n} {what}" for n, what in ((sp.n_unstable, "unstable"),
                                            (sp.n_axis, "on the imaginary axis"),
                                            (sp.n_origin, "at the origin")) if n]
    return sp.verdict + (f" ({', '.join(parts)})" if parts else "")


def _sizes(system) -> str:
    def n(k, word):
        return f"{k} {word}{'' if k == 1 else 's'}"
    return f"{n(system.n_states, 'state')}, {n(system.n_inputs, 'input')}, " \
           f"{n(system.n_outputs, 'output')}"


def system_repr(system) -> str:
    return f"<System '{short(system.title)}': {_sizes(system)}; {stability_words(system)}>"


def html_table(rows, header=None) -> str:
    """A small HTML table of ``rows`` (sequences of cells, escaped)."""
    out = ["<table>"]
    if header:
        out.append("<tr>" + "".join(f"<th>{html.escape(str(h))}</th>" for h in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td style='text-align:left'>{html.escape(str(c))}</td>"
                                    for c in r) + "</tr>")
    out.append("</table>")
    return "".join(out)


def _labels(what: str, labels) -> str:
    items = "".join(f"<li>{html.escape(str(x))}</li>" for x in labels)
    return f"<details><summary>{len(labels)} {what}</summary><ol>{items}</ol></details>"


def system_html(system) -> str:
    rows = [("title", system.title), ("size", _sizes(system)),
            ("stability", stability_words(system))]
    if system.source:
        rows.append(("made by", system.source))
    return (f"<div><b>System</b> {html.escape(short(system.title))}"
            + html_table(rows) + _labels("inputs", system.inputs)
            + _labels("outputs", system.outputs) + _labels("states", system.states) + "</div>")


def matrix_repr(matrix) -> str:
    r, c = matrix.shape
    return f"<Matrix {matrix.name} '{short(matrix.title)}': {r} x {c}>"


def matrix_html(matrix) -> str:
    r, c = matrix.shape
    rows = [("name", matrix.name), ("title", matrix.title), ("size", f"{r} x {c}")]
    body = ""
    if r * c <= 100:
        body = html_table([[f"{v:.6g}" for v in row] for row in matrix.values])
    return f"<div><b>Matrix</b> {html.escape(matrix.name)}" + html_table(rows) + body + "</div>"


def systems_file_repr(sf) -> str:
    where = str(sf.path) if sf.path else "<memory>"
    return f"<SystemsFile {where}: {len(sf.systems)} systems, {len(sf.matrices)} matrices>"


def systems_file_html(sf) -> str:
    rows = [(s.title, _sizes(s)) for s in sf.systems.values()]
    rows += [(f"matrix {m.name}: {m.title}", f"{m.shape[0]} x {m.shape[1]}")
             for m in sf.matrices.values()]
    where = html.escape(str(sf.path) if sf.path else "<memory>")
    return f"<div><b>SystemsFile</b> {where}" + html_table(rows, ("system / matrix", "size")) \
        + "</div>"
