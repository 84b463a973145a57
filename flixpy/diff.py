"""Compare two systems files item by item.

:func:`diff_systems_files` lists the differences between two
:class:`~flixpy.systems_file.SystemsFile` objects, one line per finding:

- systems (by title) and matrices (by name) present in only one file;
- a matrix stored under the same name with a different title;
- shape differences (number of inputs, outputs, states; matrix size);
- label differences (first differing input, state or output label);
- value differences beyond tolerance, naming the matrix (``A``, ``B``,
  ``C``, ``D`` or the matrix name), the worst element (1-based row and
  column), the two values, the largest absolute and relative differences
  and how many elements fail.

Comparison rule, with ``b`` as the reference: by default
(``relative_to="matrix"``) an element passes when ``|a - b| <= atol + rtol *
max|B|``, the relative tolerance taken of the largest element of the
reference matrix (a norm-wise comparison: it does not fail on elements that
are zero in exact arithmetic and rounding noise in floating point, such as
``1.29e-17`` against ``0.0`` in a rebuilt vehicle model).  With
``relative_to="element"`` it is :func:`numpy.isclose`'s element-wise rule
``|a - b| <= atol + rtol * |b|``.

Comments and sources are only compared with ``metadata=True``; the order of
items is not compared.
"""

from __future__ import annotations

import numpy as np

__all__ = ["diff_systems_files", "diff_arrays", "tolerance_rule"]


def diff_arrays(a: np.ndarray, b: np.ndarray, what: str, rtol: float = 1e-9,
                atol: float = 0.0, relative_to: str = "matrix") -> str | None:
    """One message if ``a`` and ``b`` differ beyond tolerance, else None.

    Parameters
    ----------
    a, b : ndarray
        2-D arrays; ``b`` is the reference for the relative tolerance.
    what : str
        Name used in the message, e.g. ``"system 'Plant': A"``.
    rtol, atol : float
        An element passes when ``|a - b| <= atol + rtol * max|b|`` (the
        largest element of ``b``'s matrix), or with ``relative_to="element"``
        ``|a - b| <= atol + rtol * |b|``.
    relative_to : {"matrix", "element"}
        ``"matrix"`` (default): rtol is taken of ``max|b|`` over the whole
        matrix; ``"element"``: of each element's own ``|b|``.

    Returns
    -------
    str or None
    """
    if relative_to not in ("element", "matrix"):
        raise ValueError(f"relative_to must be 'element' or 'matrix', not {relative_to!r}")
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    if a.shape != b.shape:
        return (f"{what}: size {a.shape[0]} X {a.shape[1]} in the first file, "
                f"{b.shape[0]} X {b.shape[1]} in the second")
    if a.size == 0:
        return None
    err = np.abs(a - b)
    ref = np.abs(b) if relative_to == "element" else np.full(b.shape, np.abs(b).max())
    bad = ~(err <= atol + rtol * ref)
    if not bad.any():
        return None
    with np.errstate(divide="ignore", invalid="ignore"):
        # relative to what the tolerance is relative to: each element of B,
        # or max|B| of the matrix (then never inf for an element that is 0)
        rel = np.where(err == 0, 0.0, err / ref)
    # worst element: the one exceeding its tolerance by the largest factor
    # (the largest absolute difference among the failing ones when the
    # tolerance is zero)
    tol = atol + rtol * ref
    with np.errstate(divide="ignore", invalid="ignore"):
        excess = np.where(tol > 0, err / np.where(tol > 0, tol, 1.0), np.inf)
    score = np.where(bad, excess, -1.0)
    cand = np.flatnonzero(score == score.max())
    k = cand[np.argmax(err.ravel()[cand])]
    i, j = np.unravel_index(k, a.shape)
    return (f"{what}: {int(bad.sum())} of {a.size} elements differ beyond tolerance; "
            f"worst ({i + 1},{j + 1}): {float(a[i, j])!r} vs {float(b[i, j])!r}; "
            f"max abs diff {float(err.max()):.3g}, "
            + (f"max rel diff {float(rel.max()):.3g} (rtol={rtol:g}, atol={atol:g})"
               if relative_to == "element" else
               f"max diff / max|B| {float(rel.max()):.3g} (rtol={rtol:g}, atol={atol:g}, "
               "relative to max|B|)"))


def tolerance_rule(rtol: float = 1e-9, atol: float = 0.0, relative_to: str = "matrix") -> str:
    """The comparison rule in words, e.g. for the line ``flixpy diff`` prints
    when the files agree."""
    if relative_to == "matrix":
        return f"|a - b| <= atol + rtol * max|B| of each matrix (rtol={rtol:g}, atol={atol:g})"
    return f"|a - b| <= atol + rtol * |b| for each element (rtol={rtol:g}, atol={atol:g})"


def _labels(a: list[str], b: list[str], what: str) -> str | None:
    if a == b:
        return None
    if len(a) != len(b):
        return f"{what}: {len(a)} labels in the first file, {len(b)} in the second"
    k = next(i for i, (x, y) in enumerate(zip(a, b)) if x != y)
    n = sum(x != y for x, y in zip(a, b))
    return f"{what} {k + 1}: {a[k]!r} vs {b[k]!r}" + (f" ({n} labels differ)" if n > 1 else "")


def _only_in(a: dict, b: dict, what: str, na: str, nb: str) -> list[str]:
    """The keys of one file's table that the other file lacks (``what`` names one)."""
    return ([f"{what.format(k)}: only in the first file ({na})" for k in a if k not in b]
            + [f"{what.format(k)}: only in the second file ({nb})" for k in b if k not in a])


def _in_both(a: dict, b: dict):
    """(key, a's item, b's item) for the keys both tables have, in a's order."""
    return [(k, x, b[k]) for k, x in a.items() if k in b]


def diff_systems_files(a, b, rtol: float = 1e-9, atol: float = 0.0,
                       metadata: bool = False, relative_to: str = "matrix") -> list[str]:
    """Differences between two systems files, one message per finding.

    Parameters
    ----------
    a, b : SystemsFile
        ``b`` is the reference for relative tolerances.
    rtol, atol : float, optional
        An element passes when ``|a - b| <= atol + rtol * max|B|`` (B: the
        reference matrix; see ``relative_to``).
    metadata : bool, optional
        Also compare comments and sources.
    relative_to : {"matrix", "element"}, optional
        See :func:`diff_arrays` (default ``"matrix"``).

    Returns
    -------
    list of str
        Empty when the files agree.
    """
    out: list[str] = []
    na = str(a.path.name) if getattr(a, "path", None) else "first file"
    nb = str(b.path.name) if getattr(b, "path", None) else "second file"
    out += _only_in(a.systems, b.systems, "system '{}'", na, nb)
    for t, sa, sb in _in_both(a.systems, b.systems):
        w = f"system '{t}'"
        dims_a = (sa.n_inputs, sa.n_outputs, sa.n_states)
        dims_b = (sb.n_inputs, sb.n_outputs, sb.n_states)
        if dims_a != dims_b:
            out.append(f"{w}: inputs, outputs, states = {dims_a[0]} {dims_a[1]} "
                       f"{dims_a[2]} in the first file, {dims_b[0]} {dims_b[1]} "
                       f"{dims_b[2]} in the second")
            continue
        for what, la, lb in (("input", sa.inputs, sb.inputs), ("state", sa.states, sb.states),
                             ("output", sa.outputs, sb.outputs)):
            msg = _labels(la, lb, f"{w}: {what} label")
            if msg:
                out.append(msg)
        for letter in "ABCD":
            msg = diff_arrays(getattr(sa, letter), getattr(sb, letter), f"{w}: {letter}",
                              rtol, atol, relative_to)
            if msg:
                out.append(msg)
        if metadata:
            out += _metadata(sa, sb, w)
    out += _only_in(a.matrices, b.matrices, "matrix {}", na, nb)
    for n, ma, mb in _in_both(a.matrices, b.matrices):
        w = f"matrix {n}"
        if ma.title != mb.title:
            out.append(f"{w}: title {ma.title!r} vs {mb.title!r}")
        msg = diff_arrays(ma.values, mb.values, w, rtol, atol, relative_to)
        if msg:
            out.append(msg)
        if metadata:
            out += _metadata(ma, mb, w)
    return out


def _metadata(x, y, w) -> list[str]:
    out = []
    if x.source != y.source:
        out.append(f"{w}: source {x.source!r} vs {y.source!r}")
    if x.comments != y.comments:
        out.append(f"{w}: comments differ ({len(x.comments)} vs {len(y.comments)} lines)")
    return out
