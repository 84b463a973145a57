"""flixpy's TOML files (requirements, tune files): read and decoded, errors located.

Both kinds are TOML, read with the standard library's ``tomllib`` (flixpy
needs Python 3.11 or later).  A file
that cannot be read, or is not valid TOML, is one :class:`FlixpyError`
naming the file, and the line for a syntax error.  What the tables mean is
the business of each kind's module (:mod:`flixpy.analysis.requirements`,
:mod:`flixpy.tuning.spec`).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from .errors import FlixpyError

__all__ = ["read_toml_text", "parse_toml", "as_float", "shown"]

_AT_LINE = re.compile(r"\s*\(at line (\d+), column (\d+)\)")
_INT_DIGITS = 4300
_LONG_NUMBER = re.compile(r"[0-9_]{%d,}" % (_INT_DIGITS + 1))


def read_toml_text(path, what: str) -> str:
    """The text of a TOML file.

    Parameters
    ----------
    path : str or Path
    what : str
        The kind of file, for the message (``"requirements file"``).

    Raises
    ------
    FlixpyError
        "cannot read the <what>: ..." naming the file.
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise FlixpyError(f"cannot read the {what}: {exc}", file=str(p)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:          # TOML is UTF-8: name the byte and its line
        bad = data[exc.start:exc.start + 1]
        raise FlixpyError(f"cannot read the {what}: byte 0x{bad.hex()} is not UTF-8 text (TOML files "
                          "are UTF-8)", file=str(p), line=data.count(b"\n", 0, exc.start) + 1) from None


def parse_toml(text: str, source: str, what: str) -> dict:
    """TOML text decoded into tables.

    Parameters
    ----------
    text : str
    source : str
        The file name the errors name.
    what : str
        The kind of file (kept for the callers; every Python flixpy runs on
        has ``tomllib``).

    Raises
    ------
    FlixpyError
        "not valid TOML: ..." naming ``source`` and the line.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        m = _AT_LINE.search(str(exc))
        msg = _AT_LINE.sub("", str(exc))
        raise FlixpyError(f"not valid TOML: {msg}", file=source,
                          line=int(m.group(1)) if m else None) from None
    except ValueError:      # a whole number beyond Python's int conversion limit (4300 digits)
        m = _LONG_NUMBER.search(text)
        raise FlixpyError(f"not valid TOML: a whole number of more than {_INT_DIGITS} digits",
                          file=source, line=text.count("\n", 0, m.start()) + 1 if m else None) from None


def as_float(v) -> float | None:
    """A TOML value as a float: None for what is not a number (a boolean, a
    string, a table) and for a whole number beyond a double's range (TOML
    integers have any number of digits here; ``float()`` of them overflows)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    try:
        return float(v)
    except OverflowError:
        return None


def shown(v, width: int = 40) -> str:
    """A TOML value in a message: its repr, at most ``width`` characters."""
    text = repr(v)
    if len(text) <= width:
        return text
    if isinstance(v, int) and not isinstance(v, bool):
        return f"a whole number of {len(text.lstrip('-'))} digits"
    return text[:width - 3] + "..."
