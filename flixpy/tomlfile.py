"""flixpy's TOML files (requirements, tune files): read and decoded, errors located.

Both kinds are TOML, read with the standard library's ``tomllib`` (flixpy
needs Python 3.11 or later).  A file
that cannot be read, or is not valid TOML, is one :class:`FlixpyError`
naming the file, and the line for a syntax error.  Only a regular file of
at most :data:`flixpy.limits.MAX_TOML_BYTES` is read (a FIFO or a device is
refused without being opened for a blocking read), and arrays, inline tables
and dotted keys nest at most :data:`flixpy.limits.MAX_TOML_DEPTH` deep (the
TOML reader recurses once per level).  What the tables mean is the business
of each kind's module (:mod:`flixpy.analysis.requirements`,
:mod:`flixpy.tuning.spec`).
"""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

from .errors import FlixpyError
from .limits import MAX_TOML_BYTES, MAX_TOML_DEPTH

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
        Naming the file: "cannot read the <what>: ...", not a regular file
        (a FIFO, a device), larger than :data:`flixpy.limits.MAX_TOML_BYTES`,
        not UTF-8.
    """
    from .transaction import read_regular_file

    p = Path(path)
    data = read_regular_file(p, what, limit=MAX_TOML_BYTES)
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
        The kind of file, for the message when no TOML reader is installed.

    Raises
    ------
    FlixpyError
        "not valid TOML: ..." naming ``source`` and the line.
    """
    check_depth(text, source)
    try:
        return tomllib.loads(text)
    except RecursionError:      # what check_depth does not foresee: still one line
        raise FlixpyError(f"nested too deep: expected arrays, inline tables and dotted keys "
                          f"nested at most {MAX_TOML_DEPTH} levels deep "
                          "(flixpy.limits.MAX_TOML_DEPTH)", file=source) from None
    except tomllib.TOMLDecodeError as exc:
        m = _AT_LINE.search(str(exc))
        msg = _AT_LINE.sub("", str(exc))
        raise FlixpyError(f"not valid TOML: {msg}", file=source,
                          line=int(m.group(1)) if m else None) from None
    except ValueError:      # a whole number beyond Python's int conversion limit (4300 digits)
        m = _LONG_NUMBER.search(text)
        raise FlixpyError(f"not valid TOML: a whole number of more than {_INT_DIGITS} digits",
                          file=source, line=text.count("\n", 0, m.start()) + 1 if m else None) from None


#: What the nesting scan stops at: brackets, string quotes, comments, dots,
#: the separators that start a key, and line ends.
_SCAN = re.compile(r"""[\[\]{}#"'.,=\n]""")


def check_depth(text: str, source: str) -> None:
    """Refuse TOML text whose arrays and inline tables, or whose dotted keys,
    nest more than :data:`flixpy.limits.MAX_TOML_DEPTH` deep, at the line
    where the limit is passed.

    A scan, not a parse: it skips strings and comments and counts open
    brackets and braces, and the dots of each key (at the start of a line
    outside brackets, in a table header, after ``{`` or ``,`` in an inline
    table).  Invalid TOML is left to the TOML reader.

    Raises
    ------
    FlixpyError
        "nested too deep", naming ``source`` and the line.
    """
    if text.count("[") + text.count("{") <= MAX_TOML_DEPTH and text.count(".") <= MAX_TOML_DEPTH:
        return                                  # cannot nest deeper: no scan
    stack: list[str] = []
    in_key, dots, line, pos, n = True, 0, 1, 0, len(text)
    while True:
        m = _SCAN.search(text, pos)
        if m is None:
            return
        c, pos = m.group(), m.end()
        if c == "\n":
            line += 1
            if not stack:
                in_key, dots = True, 0
        elif c == "#":
            end = text.find("\n", pos)
            pos = n if end < 0 else end
        elif c in "\"'":
            triple = text.startswith(c * 2, pos)
            close = c * 3 if triple else c
            i = pos + 2 if triple else pos
            while True:
                j = text.find(close, i)
                k = text.find("\n", i) if not triple else -1
                if j < 0 or 0 <= k < j:         # unterminated: the reader says so
                    j = k if k >= 0 else n
                    break
                if c == '"' and _escaped(text, j):
                    i = j + 1
                    continue
                j += len(close)
                for _ in range(2 if triple else 0):     # a text may end in 1 or 2 quotes
                    if j < n and text[j] == c:
                        j += 1
                break
            line += text.count("\n", pos, j) if triple else 0
            pos = j
        elif c in "[{":
            header = c == "[" and not stack and in_key
            stack.append(c)
            if header and text.startswith("[", pos):     # [[array of tables]]
                stack.append(c)
                pos += 1
            if len(stack) > MAX_TOML_DEPTH:
                _too_deep(source, line, "arrays and inline tables")
            in_key, dots = (c == "{" or header), 0
        elif c in "]}":
            if stack:
                stack.pop()
            in_key = False
        elif c == ",":
            in_key, dots = bool(stack) and stack[-1] == "{", 0
        elif c == "=":
            in_key = False
        elif c == "." and in_key:
            dots += 1
            if dots > MAX_TOML_DEPTH:
                _too_deep(source, line, "dotted keys")


def _escaped(text: str, j: int) -> bool:
    """Whether the quote at ``j`` follows an odd number of backslashes."""
    k = j
    while k > 0 and text[k - 1] == "\\":
        k -= 1
    return (j - k) % 2 == 1


def _too_deep(source: str, line: int, what: str) -> None:
    raise FlixpyError(f"{what} nested more than {MAX_TOML_DEPTH} levels deep: expected at most "
                      f"{MAX_TOML_DEPTH} (flixpy.limits.MAX_TOML_DEPTH)", file=source, line=line)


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
