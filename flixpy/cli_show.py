"""``flixpy show``: the items of a systems file, one system's modes, or a matrix."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from .errors import FlixpyError, did_you_mean

__all__ = ["show", "matrix_lines", "ZERO_RATIO"]

#: An entry below this fraction of its matrix's largest entry prints as 0
#: (rounding noise such as 1e-17 beside entries of order 1).
ZERO_RATIO = 1e-12


def matrix_lines(values, spec: str = ".8g", indent: str = "  ") -> list[str]:
    """The rows of a matrix as text, columns right-aligned to a common width;
    an entry smaller than :data:`ZERO_RATIO` times the matrix's largest
    entry (in magnitude) prints as ``0``."""
    m = np.atleast_2d(np.asarray(values, dtype=float))
    if m.size == 0:
        return []
    finite = np.abs(m[np.isfinite(m)])
    scale = float(finite.max()) if finite.size else 0.0
    text = [[("0" if (np.isfinite(v) and abs(v) < ZERO_RATIO * scale) or v == 0 else
              format(v, spec)) for v in row] for row in m]
    widths = [max(len(row[j]) for row in text) for j in range(m.shape[1])]
    return [indent + "  ".join(t.rjust(w) for t, w in zip(row, widths)) for row in text]


@click.command()
@click.argument("systems", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.argument("title", required=False)
@click.option("--matrices", is_flag=True, help="Also print a system's A, B, C and D.")
def show(systems, title, matrices):
    """Show a systems file: every item with its size, or one system or matrix
    by title or name.

    For a system: its sizes and signal labels, the stability verdict, and
    a table of its eigenvalues as MATLAB's damp lists them (natural
    frequency, damping ratio, time constant, sorted by frequency, complex
    pairs together), each with where it lies when not in the left
    half-plane (the scale-aware classification that margins and report
    use), its class and the state with the largest participation factor.
    --matrices adds A, B, C and D.  For a matrix: its values.  Matrices are
    printed in aligned columns; an entry below 1e-12 of its matrix's
    largest entry prints as 0.
    """
    from .systems_file import load

    sf = load(systems)
    if title is None:
        for s in sf.systems.values():
            click.echo(f"system  {s.n_inputs:3d} in {s.n_states:4d} states {s.n_outputs:3d} out  {s.title}")
        for m in sf.matrices.values():
            click.echo(f"matrix  {m.shape[0]:3d} x {m.shape[1]:<3d}  {m.name:<12s}  {m.title}")
        return
    if sf.has_system(title):
        _show_system(sf.system(title), matrices)
        return
    m = sf.matrices.get(title) or next((m for m in sf.matrices.values() if m.title == title), None)
    if m is None:
        known = sf.titles + sf.names + [m.title for m in sf.matrices.values()]
        raise FlixpyError(f"{systems}: no system titled '{title}' and no matrix with that name or title"
                          + did_you_mean(title, known, none="the systems file has none"))
    click.echo(f"{m.name}: {m.title}\n  source: {m.source}\n  {m.shape[0]} x {m.shape[1]}")
    for line in matrix_lines(m.values):
        click.echo(line)


def _show_system(s, matrices: bool) -> None:
    from .analysis.damp import damp, damp_table
    from .spectrum import spectrum

    click.echo(f"{s.title}\n  source: {s.source}\n  {s.n_inputs} inputs, {s.n_states} states, {s.n_outputs} outputs")
    for name, labels in (("inputs", s.inputs), ("states", s.states), ("outputs", s.outputs)):
        click.echo(f"  {name}:")
        for i, lab in enumerate(labels, start=1):
            click.echo(f"    {i:4d}  {lab}")
    click.echo(f"  stability: {spectrum(s.A, vectors=False).summary()}")
    click.echo(f"  eigenvalues: {s.n_states}, sorted by natural frequency wn; zeta = -Re/wn, "
               "tau = -1/Re; dominant state: largest participation factor")
    if s.n_states:
        for line in damp_table(damp(s)).splitlines():
            click.echo("    " + line)
    if matrices:
        for name in ("A", "B", "C", "D"):
            values = getattr(s, name)
            click.echo(f"  {name} ({values.shape[0]} x {values.shape[1]}):")
            for line in matrix_lines(values, indent="    "):
                click.echo(line)
