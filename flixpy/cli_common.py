"""What the ``flixpy`` commands share: option types, the frequency-grid
options, output files and the hints that name command-line options.

An option value that is wrong in itself (``--grid 1``, ``--closure 2``,
``--dt 0``, ``--out x.txt``) fails in its click parameter type, so click
reports it as a usage error (exit status 2) before any file is read.  What
can only be judged against a file (a loop, input or title that is not in
it, an output folder that is not writable) is a
:class:`flixpy.errors.FlixpyError` raised by the command or the library
(exit status 1).

The library never names a command-line option; where its message should
say how to get around a problem on the command line (write elsewhere with
``--out``, choose a loop with ``--loop``), the command passes the hint
defined here.
"""

from __future__ import annotations

import math
from pathlib import Path

import click

from .errors import FlixpyError
from .limits import MAX_FREQUENCIES

__all__ = ["log", "Sign", "FiniteFloat", "Positive", "OutputFile", "SYSTEMS", "TITLE", "frequency_grid",
           "closure_option", "closure_given", "require_option", "grid", "check_output", "write_output", "csv_text", "OUT_HINT",
           "PLOT_SUFFIXES", "LOOP_HINT"]


def log(msg: str) -> None:
    """Progress and notes: stderr."""
    click.echo(msg, err=True)


# ---------------------------------------------------------------- option types
class Sign(click.ParamType):
    """``+1`` or ``-1`` (also ``1``): the sign of the unity feedback that
    closes the loops."""

    name = "+1|-1"

    def convert(self, value, param, ctx):
        if isinstance(value, int) and value in (1, -1):
            return value
        try:
            v = int(str(value).strip())
        except ValueError:
            v = 0
        if v not in (1, -1):
            self.fail(f"must be +1 or -1, got {value!r}", param, ctx)
        return v


class FiniteFloat(click.FloatRange):
    """A finite float within a range (click's FloatRange lets ``inf`` and
    ``nan`` through)."""

    def convert(self, value, param, ctx):
        v = super().convert(value, param, ctx)
        if not math.isfinite(v):
            self.fail(f"{value!r} is not a finite number", param, ctx)
        return v


class Positive(click.ParamType):
    """A positive finite number (seconds, a tolerance)."""

    name = "float>0"

    def convert(self, value, param, ctx):
        try:
            v = float(value)
        except (TypeError, ValueError):
            self.fail(f"{value!r} is not a number", param, ctx)
        if not (math.isfinite(v) and v > 0):
            self.fail(f"must be a positive finite number, got {value!r}", param, ctx)
        return v


class OutputFile(click.Path):
    """A file to write, of one of the formats named by ``suffixes``
    (case-insensitive): another extension is a usage error."""

    def __init__(self, suffixes, what: str):
        super().__init__(dir_okay=False, path_type=Path)
        self.suffixes = tuple(suffixes)
        self.what = what

    def convert(self, value, param, ctx):
        path = super().convert(value, param, ctx)
        if path.suffix.lower() not in self.suffixes:
            self.fail(f"{path}: unknown {self.what} format '{path.suffix}'; use "
                      + " or ".join(self.suffixes), param, ctx)
        return path


PLOT_SUFFIXES = (".png", ".pdf", ".svg")

#: The positional arguments of the commands that read one system.
SYSTEMS = click.argument("systems", type=click.Path(exists=True, dir_okay=False, path_type=Path))
TITLE = click.argument("title")

def require_option(help: str):
    """``--require FILE`` (a requirements file) of margins and report."""
    return click.option("--require", type=click.Path(exists=True, dir_okay=False, path_type=Path),
                        metavar="FILE", help=help)


closure_option = click.option(
    "--closure", type=Sign(), default="+1", show_default=True,
    help="Sign of the unity feedback closing the loops (Flixan open-loop systems: +1, u = +y).")


def closure_given() -> bool:
    """Whether ``--closure`` was given (on the command line or in the
    environment) rather than left at its default.  A single-loop system is
    then G across the loop break, closed by ``u = closure * y``; without it,
    the loop transfer L itself."""
    from click.core import ParameterSource

    source = click.get_current_context().get_parameter_source("closure")
    return source in (ParameterSource.COMMANDLINE, ParameterSource.ENVIRONMENT)


def frequency_grid(f):
    """The options of the frequency grid (``--grid``, ``--wmin``, ``--wmax``)
    and ``--closure``."""
    for option in reversed([
        click.option("--grid", "n_grid", type=click.IntRange(min=2, max=MAX_FREQUENCIES), default=44000,
                     show_default=True, help="Number of log-spaced frequencies (at least 2)."),
        click.option("--wmin", type=FiniteFloat(min=0.0, min_open=True), default=1e-3,
                     show_default=True, help="Lowest frequency (rad/s)."),
        click.option("--wmax", type=FiniteFloat(min=0.0, min_open=True), default=1e3,
                     show_default=True, help="Highest frequency (rad/s)."),
        closure_option,
    ]):
        f = option(f)
    return f


def grid(n_grid: int, wmin: float, wmax: float):
    """The log-spaced grid of the grid options; ``wmin >= wmax`` is a usage error."""
    import numpy as np

    if not wmin < wmax:
        raise click.BadParameter(f"the frequency range must satisfy wmin < wmax, got "
                                 f"{wmin:g}..{wmax:g}", param_hint="'--wmin' / '--wmax'")
    return np.logspace(math.log10(wmin), math.log10(wmax), int(n_grid))


# ---------------------------------------------------------------- output files
#: How to write elsewhere when an output of freq or sim cannot be written.
OUT_HINT = " (give --out and --plot paths in a writable folder)"
#: How to choose the loop of a multi-loop system.
LOOP_HINT = " with --loop (a 1-based number, roll/pitch/yaw or an input label)"


def check_output(path: Path, hint: str = OUT_HINT) -> None:
    """Before the work: the output's folder exists and is writable, and the
    path is not a folder (flixpy creates no folder for it)."""
    from .transaction import check_folder

    check_folder(path.parent, hint)
    if path.is_dir():
        raise FlixpyError(f"{path}: is a folder; cannot write a file there{hint}")


def write_output(path: Path, data, hint: str = OUT_HINT) -> None:
    """Replace ``path`` atomically; create no folder."""
    from .transaction import write_file

    write_file(path, data, hint=hint)


def csv_text(write_rows) -> str:
    """The text ``write_rows(file)`` writes."""
    import io

    buf = io.StringIO()
    write_rows(buf)
    return buf.getvalue()
