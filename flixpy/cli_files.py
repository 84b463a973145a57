"""``flixpy convert``, ``export`` and ``diff``: systems files as files."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import click

from .cli_common import FiniteFloat, log
from .errors import FlixpyError

__all__ = ["convert", "export", "diff", "mfile_name"]

_EXISTING = click.Path(exists=True, dir_okay=False, path_type=Path)


@click.command()
@click.argument("source", type=_EXISTING)
@click.argument("dest", type=click.Path(dir_okay=False, path_type=Path))
def convert(source, dest):
    """Convert a systems file between HDF5 (.h5) and text (.Qdr) by extension."""
    from .systems_file import load, save

    sf = load(source)
    save(sf, dest, hint=" (give DEST in a writable folder)", make_folders=False)
    click.echo(f"{dest}: {len(sf.systems)} systems, {len(sf.matrices)} matrices")


@click.command()
@click.argument("systems", type=_EXISTING)
@click.argument("titles", nargs=-1, required=True)
@click.option("--out-dir", "-o", type=click.Path(file_okay=False, path_type=Path), default=Path("."),
              show_default=True, help="Folder for the Matlab files.")
@click.option("--mat-format", type=click.Choice(["ascii", "binary"]), default="ascii",
              show_default=True,
              help="Matrices as the ASCII NAME.mat of 'load NAME -ascii', or as a binary MAT-file for plain 'load NAME' (systems then also as a MAT-file struct).")
def export(systems, titles, out_dir, mat_format):
    """Write Matlab files for chosen systems (by title: an m-file named after
    the title; '[A,B,C,D] = name' gives the matrices, 'sys = name' a named ss
    object) and matrices (by name or title: NAME.mat, an ASCII file for
    'load NAME -ascii' as the seed's scripts do, or with --mat-format binary
    a MAT-file that plain 'load NAME' and scipy.io.loadmat read; systems then
    also get a MAT-file with one struct of matrices and names)."""
    from . import datasets as ds
    from .programs.export import export_files
    from .systems_file import load
    from .transaction import Transaction, check_folder

    hint = " (use --out-dir FOLDER to write elsewhere)"
    sf = load(systems)
    txn = Transaction(hint)
    if out_dir.is_dir():
        check_folder(out_dir, hint)
    elif out_dir.parent.is_dir():
        txn.make_folder(out_dir)
    else:
        raise FlixpyError(f"{out_dir}: cannot create this folder: {out_dir.parent} does not exist")
    written = []
    for t in titles:
        if sf.has_system(t):
            d = ds.MatlabConversion(title=t, what="System", filename=mfile_name(t))
        else:
            m = sf.matrix(t) if t in sf.matrices else sf.matrix_by_title(t)
            d = ds.MatlabConversion(title=m.title, what="Matrix", matrix_name=m.name)
        for p, data in export_files(d, sf, out_dir, mat_format=mat_format):
            txn.add(p, data)
            written.append(p)
    txn.commit()                       # all the files, or none
    for p in dict.fromkeys(written):
        click.echo(str(p))


def mfile_name(title: str) -> str:
    """A valid Matlab function/file name made from a system title."""
    name = re.sub(r"[^A-Za-z0-9_]+", "_", title).strip("_") or "system"
    if not name[0].isalpha():
        name = "sys_" + name
    return name[:60] + ".m"


@click.command()
@click.argument("a", type=_EXISTING)
@click.argument("b", type=_EXISTING)
@click.option("--rtol", type=FiniteFloat(min=0.0), default=1e-9, show_default=True,
              help="Relative tolerance.")
@click.option("--atol", type=FiniteFloat(min=0.0), default=0.0, show_default=True,
              help="Absolute tolerance.")
@click.option("--relative-to", type=click.Choice(["matrix", "element"]), default="matrix",
              show_default=True, help="Take rtol of the largest element of each matrix of B, or of each element of B.")
def diff(a, b, rtol, atol, relative_to):
    """Compare two systems files item by item; exit 1 when they differ.

    B is the reference.  An element passes when |a - b| <= atol + rtol *
    max|B|, max|B| the largest element of its matrix in B (rounding noise
    such as 1e-17 against 0 passes); with --relative-to element, when
    |a - b| <= atol + rtol * |b|.
    """
    from .diff import diff_systems_files, tolerance_rule
    from .systems_file import load

    lines = diff_systems_files(load(a), load(b), rtol=rtol, atol=atol, relative_to=relative_to)
    for line in lines:
        click.echo(line)
    if lines:
        sys.exit(1)
    log(f"same: {tolerance_rule(rtol, atol, relative_to)}; --relative-to {relative_to}")
