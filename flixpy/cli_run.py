"""``flixpy run`` and ``flixpy list``: running input files and listing their datasets."""

from __future__ import annotations

import sys
from pathlib import Path

import click

from .cli_common import log

__all__ = ["run", "list_", "RUN_HINT"]

#: How to write elsewhere when a run's outputs cannot be written.
RUN_HINT = " (use --systems FILE and --out-dir FOLDER to write elsewhere)"


def _quiet(msg: str) -> None:
    pass


@click.command()
@click.argument("inputs", nargs=-1, required=True, type=click.Path(exists=True, path_type=Path))
@click.option("--dataset", "-d", metavar="TITLE",
              help="Run only the dataset with this title (a batch title runs that batch).")
@click.option("--systems", "-s", type=click.Path(path_type=Path), metavar="FILE",
              help="Systems file to read and write (.h5 or .Qdr); default: <input>.h5 and <input>.Qdr.")
@click.option("--out-dir", "-o", type=click.Path(file_okay=False, path_type=Path),
              help="Folder for Matlab files (default: beside the input).")
@click.option("--quiet", "-q", is_flag=True, help="No progress on stderr.")
def run(inputs, dataset, systems, out_dir, quiet):
    """Run input files (.Inp) or every .Inp file in the given folders.

    Each file runs its first BATCH MODE INSTRUCTIONS dataset, or with
    --dataset only the dataset of that title, or, when it has no batch, all
    its datasets in file order.  'Retain Matrix' lines read <input>.retained.Qdr
    when it exists, else the systems file being rewritten.  The systems
    files and Matlab files are written together once every step has
    succeeded, or not at all.  Prints one line per input file to stdout:
    the systems files written.  Exit status 1 if any file failed.
    """
    from .runner import run_paths

    if (dataset or systems) and len(inputs) > 1:
        raise click.UsageError("--dataset and --systems need exactly one input file")
    results, failures = run_paths(inputs, log=_quiet if quiet else log, error=log,
                                  dataset=dataset, systems=systems, out_dir=out_dir,
                                  hint=RUN_HINT)
    for r in results:
        if not r.written:
            click.echo(f"{r.input}: nothing to run")
            continue
        click.echo(f"{r.input}: {', '.join(str(p) for p in r.written)}"
                   f" ({len(r.systems.systems)} systems, {len(r.systems.matrices)} matrices,"
                   f" {len(r.exports)} Matlab files)")
    if failures:
        log(f"flixpy: {len(failures)} of {len(results) + len(failures)} input files failed")
        sys.exit(1)


@click.command(name="list")
@click.argument("input", type=click.Path(exists=True, dir_okay=False, path_type=Path))
def list_(input):
    """List the datasets of an input file: line, kind and title."""
    from .inp import parse_file
    from .transaction import check_regular_file

    inp = parse_file(check_regular_file(input))
    width = max((len(d.KIND) for d in inp.datasets), default=0)
    for d in inp.datasets:
        click.echo(f"{d.line:6d}  {d.KIND:<{width}}  {d.title}")
