"""The ``flixpy`` command line.

Results go to stdout; progress and logs go to stderr.  No Python traceback
is shown unless ``FLIXPY_DEBUG=1`` is set.

Exit status:

====  ======================================================================
0     done
1     the files do not allow what was asked: a problem in an input,
      systems or requirements file (one line ``flixpy: error: FILE:LINE:
      kind 'title': message``), a title, loop, input or output that the
      file does not have, an output that cannot be written; also ``diff``
      finding differences, a requirement that FAILs, a run with a failed
      input file
2     the command line is wrong (click's usage error, before any file is
      read): an unknown command or option, a missing argument, a file
      argument that does not exist, an option value of the wrong type,
      range or format (``--grid 1``, ``--closure 2``, ``--dt 0``,
      ``--step 2=abc``, ``--out x.txt``), options that exclude each other
130   interrupted (Ctrl-C, SIGINT)
143   terminated (SIGTERM)
====  ======================================================================

An interrupted or terminated command stops as a failed one does (its
outputs as they were before it), except ``dispersions``, which keeps the
cases that have finished in its results file (``--resume`` runs the
others).

Commands
--------
Each command is a module-level click command in a module of its own
(``flixpy/cli_<name>.py``, the command-line layer: only the CLI imports
it).  :data:`COMMANDS` names them; a module is imported only when its
command runs or ``--help`` lists it, so a command module imports click and
``cli_common`` at the top and everything heavy inside the command.  Adding a
command is one line in :data:`COMMANDS` (see docs/architecture.md).
"""

from __future__ import annotations

import importlib
import os
import sys

import click

from .errors import FlixpyError

__all__ = ["main", "cli", "COMMANDS"]

#: Every command: its name and ``"module:attribute"`` of its click command.
#: One line per command.
COMMANDS = {
    "run": "flixpy.cli_run:run",
    "list": "flixpy.cli_run:list_",
    "show": "flixpy.cli_show:show",
    "convert": "flixpy.cli_files:convert",
    "export": "flixpy.cli_files:export",
    "diff": "flixpy.cli_files:diff",
    "freq": "flixpy.cli_freq:freq",
    "margins": "flixpy.cli_margins:margins",
    "sim": "flixpy.cli_sim:sim",
    "sweep": "flixpy.cli_sweep:sweep",
    "report": "flixpy.cli_report:report",
    "tune": "flixpy.cli_tune:tune",
    "dispersions": "flixpy.cli_dispersions:dispersions",
}


class LazyGroup(click.Group):
    """A click group whose commands are imported when they are used
    (click's documented lazy-loading pattern): ``lazy_commands`` maps a name to
    ``"module:attribute"``."""

    def __init__(self, *args, lazy_commands: dict[str, str], **kw):
        super().__init__(*args, **kw)
        self.lazy_commands = dict(lazy_commands)

    def list_commands(self, ctx):
        return sorted(set(super().list_commands(ctx)) | set(self.lazy_commands))

    def get_command(self, ctx, name):
        if name in self.lazy_commands and name not in self.commands:
            module, _, attr = self.lazy_commands[name].partition(":")
            command = getattr(importlib.import_module(module), attr)
            if not isinstance(command, click.Command):
                raise TypeError(f"{self.lazy_commands[name]} is not a click command")
            self.add_command(command, name)
        return super().get_command(ctx, name)


@click.group(cls=LazyGroup, lazy_commands=COMMANDS,
             context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="flixpy")
def cli():
    """flixpy: launch-vehicle modeling and flight-control analysis from Flixan .Inp files.

    Typical use: 'flixpy run examples/Space_Plane' runs every input file of the
    example and writes a systems file (.h5 and .Qdr) beside each input, plus
    the Matlab files its 'To Matlab Format' steps ask for.

    Exit status: 0 done; 1 a problem in the files (one line: flixpy: error:
    FILE:LINE: ...), or diff found differences, or a requirement FAILs; 2 a
    wrong command line (unknown option, bad option value); 130 interrupted
    (Ctrl-C); 143 terminated (SIGTERM).
    """


def _streams() -> None:
    """stdout and stderr never fail on a file name that is not UTF-8: its
    bytes are written back as they came (lone surrogates), anything else
    the terminal cannot show as a backslash escape."""
    import codecs

    def handler(exc):
        if isinstance(exc, UnicodeEncodeError):
            bad = exc.object[exc.start:exc.end]
            if all(0xDC80 <= ord(c) <= 0xDCFF for c in bad):
                return codecs.lookup_error("surrogateescape")(exc)
            return codecs.lookup_error("backslashreplace")(exc)
        raise exc

    try:
        codecs.lookup_error("flixpy")
    except LookupError:
        codecs.register_error("flixpy", handler)
    for stream in (sys.stdout, sys.stderr):
        if hasattr(stream, "reconfigure"):
            try:
                stream.reconfigure(errors="flixpy")
            except (ValueError, OSError):
                pass


_default_showwarning = None


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, as Ctrl-C raises KeyboardInterrupt: the
    command stops the same way (a dispersion run keeps its finished cases), and the
    exit status is 128 + 15."""


def _terminate(signum, frame):
    raise Terminated()


def _interrupted(exc: BaseException) -> None:
    """Exit 130 (Ctrl-C) or 143 (SIGTERM)."""
    if isinstance(exc, Terminated):
        click.echo("flixpy: terminated", err=True)
        sys.exit(143)
    click.echo("flixpy: interrupted", err=True)
    sys.exit(130)


def _show_warning(message, category, filename, lineno, file=None, line=None):
    from .errors import FlixpyWarning

    if issubclass(category, FlixpyWarning):
        click.echo(f"flixpy: warning: {message}", err=True)
    elif issubclass(category, RuntimeWarning) and not os.environ.get("FLIXPY_DEBUG"):
        # numpy's floating-point notes (an overflow in an intermediate product of
        # extreme input values): what reaches a result is checked finite where it is
        # made (flixpy.model), so they are no news to a user; FLIXPY_DEBUG shows them
        pass
    else:
        _default_showwarning(message, category, filename, lineno, file, line)


def main(argv=None):
    """Entry point: run the click group with ``argv`` (default
    ``sys.argv[1:]``) and exit with the status of the table in the module
    docstring; a flixpy error becomes one line on stderr."""
    import warnings

    _streams()
    global _default_showwarning
    if warnings.showwarning is not _show_warning:
        _default_showwarning = warnings.showwarning
        warnings.showwarning = _show_warning
    import signal
    import threading

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        _main(argv)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main(argv):
    try:
        cli.main(args=argv, prog_name="flixpy", standalone_mode=False)
    except click.exceptions.Abort as exc:
        # click turns a KeyboardInterrupt (Ctrl-C) inside a command into Abort
        cause = exc.__cause__ or exc.__context__
        if isinstance(cause, KeyboardInterrupt):
            _interrupted(cause)
        click.echo("flixpy: aborted", err=True)
        sys.exit(1)
    except click.ClickException as exc:   # usage errors: exit 2
        exc.show()
        sys.exit(exc.exit_code)
    except FlixpyError as exc:
        click.echo(f"flixpy: error: {exc}", err=True)
        sys.exit(1)
    except KeyboardInterrupt as exc:
        _interrupted(exc)
    except Exception as exc:   # never a traceback for users
        if os.environ.get("FLIXPY_DEBUG"):
            raise
        click.echo(f"flixpy: internal error: {type(exc).__name__}: {exc} "
                   "(set FLIXPY_DEBUG=1 for a traceback; please report it)", err=True)
        sys.exit(1)
    sys.exit(0)


if __name__ == "__main__":
    main()
