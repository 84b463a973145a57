"""The text form of the systems file (flixpy's ``.Qdr``).

The layout is the one proposed in ``formats.md`` section 4 and documented,
as implemented, in ``docs/formats.md``.  It is line oriented, styled like a
Flixan ``.Inp`` file::

    ! flixpy systems file, text layout 1 (see docs/formats.md)
    ! generation 0123456789abcdef (flixpy checks the content against it)
    ! file comments (only before the first block)
    STATE-SPACE SYSTEM ........ (Title, Dimensions, Matrices A B C D, Signal Definitions)
    <title>
    ! item comments
    Source = <which dataset of which input file made it>
    Number of Inputs, Outputs, States = m p n
    Matrix A  Size = n X n
    <n rows of n numbers>
    Matrix B  Size = n X m
    ...
    Definitions of Inputs = m
    <m labels, one a line>
    Definitions of States = n
    ...
    Definitions of Outputs = p
    ...

    MATRIX ........ (Title, Name, Size, Values by Row)
    <title>
    ! item comments
    Source = ...
    Name = <name>
    Size = r X c
    <r rows of c numbers>

The writer uses Python ``repr`` for numbers (the shortest text that reads
back to the same double), so a write/read cycle is bit exact.  Strings that
would not survive the line-oriented layout (empty, leading or trailing
blanks, control characters, a leading ``"`` or ``!``, or text that looks like
a keyword line) are written as JSON string literals in double quotes.

The ``! generation`` line (``flixpy.generation``) is the file's checksum:
the reader recomputes it from what it read.  A file whose content no longer
matches it was changed after flixpy wrote it -- edited by hand, which is how
Flixan users enter retained matrices, or damaged: it is read as it is, with
a :class:`~flixpy.errors.FlixpyWarning`, and its ``generation`` is None.

The reader is tolerant: CRLF or LF line ends, tabs, blank lines, Fortran
numbers (``0.2089E+08``, ``1.5D+03``, ``.5``, ``16500.``), ``!`` comment
lines, keywords in any letter case.  Everything it cannot read is reported
as a :class:`~flixpy.errors.FlixpyError` with the file, the line and what
was expected.
"""

from __future__ import annotations

import json
import math
import re
import unicodedata
import warnings
from pathlib import Path

import numpy as np

from .errors import FlixpyError, FlixpyWarning
from .fortran import NONFINITE, NUMBER, to_float
from .generation import GENERATION_DIGITS, generation
from .model import Matrix, System, SystemsFile

__all__ = ["read_text", "write_text", "parse_text", "format_text",
           "SYSTEM_HEADER", "MATRIX_HEADER", "TEXT_FORMAT_VERSION"]

TEXT_FORMAT_VERSION = 1

SYSTEM_HEADER = ("STATE-SPACE SYSTEM ........ "
                 "(Title, Dimensions, Matrices A B C D, Signal Definitions)")
MATRIX_HEADER = "MATRIX ........ (Title, Name, Size, Values by Row)"
FILE_BANNER = f"! flixpy systems file, text layout {TEXT_FORMAT_VERSION} (see docs/formats.md)"

# ------------------------------------------------------------------ patterns
_I = re.IGNORECASE
_RE_SYS_HEADER = re.compile(r"^STATE-SPACE\s+SYSTEM\b", _I)
_RE_MAT_HEADER = re.compile(r"^MATRIX\s*(\.\.|\(|$)", _I)
_RE_DIMS = re.compile(r"^Number\s+of\s+Inputs\s*,\s*Outputs\s*,\s*States\b\s*=?\s*(.*)$", _I)
_RE_MSIZE = re.compile(r"^Matrix\s+([ABCD])\s*,?\s*Size\b\s*=?\s*(.*)$", _I)
_RE_DEFS = re.compile(r"^Definitions\s+of\s+(Inputs|States|Outputs)\b\s*=?\s*(.*)$", _I)
_RE_NAME = re.compile(r"^Name\s*=\s*(.*)$", _I)
_RE_SIZE = re.compile(r"^Size\b\s*=?\s*(.*)$", _I)
_RE_SOURCE = re.compile(r"^Source\s*=\s*(.*)$", _I)
_RE_RC = re.compile(r"^([0-9]+)\s*[Xx*]\s*([0-9]+)$")
_RE_COUNT = re.compile(r"^[0-9]+$")
_RE_GENERATION = re.compile(r"^!\s*generation\s+([0-9a-f]{%d})\b" % GENERATION_DIGITS)
_RE_SPLIT = re.compile(r"[\s,]+")

_KEYWORD_PATTERNS = (_RE_SYS_HEADER, _RE_MAT_HEADER, _RE_DIMS, _RE_MSIZE, _RE_DEFS,
                     _RE_NAME, _RE_SIZE, _RE_SOURCE)


def _is_header(s: str) -> bool:
    return bool(_RE_SYS_HEADER.match(s) or _RE_MAT_HEADER.match(s))


def _is_keyword(s: str) -> bool:
    return any(p.match(s) for p in _KEYWORD_PATTERNS)


def _looks_like_row(s: str) -> bool:
    """A line meant as a row of numbers (possibly with a bad number in it)."""
    if _is_keyword(s) or s.startswith("!"):
        return False
    toks = [t for t in _RE_SPLIT.split(s) if t]
    return bool(toks) and (toks[0][0] in "+-.0123456789" or bool(NONFINITE.match(toks[0])))


def _is_numeric_row(s: str) -> bool:
    toks = [t for t in _RE_SPLIT.split(s) if t]
    return bool(toks) and all(NUMBER.match(t) or NONFINITE.match(t) for t in toks)


# ------------------------------------------------------------------- strings
def _encode(s: str) -> str:
    """One-line text for a string field; JSON-quoted when plain text would
    not read back identically."""
    s = str(s)
    if not _needs_quotes(s):
        return s
    q = json.dumps(s, ensure_ascii=False)
    # json leaves DEL, C1 controls, line/paragraph separators and lone
    # surrogates raw; escape them so the file is plain, encodable, one line.
    out = []
    for ch in q:
        o = ord(ch)
        if 0x7F <= o <= 0x9F or o in (0x2028, 0x2029) or 0xD800 <= o <= 0xDFFF:
            out.append(f"\\u{o:04x}")
        else:
            out.append(ch)
    return "".join(out)


def _needs_quotes(s: str) -> bool:
    if s == "" or s != s.strip() or s[0] in "\"!":
        return True
    if any(unicodedata.category(ch) in ("Cc", "Cs", "Zl", "Zp") for ch in s):
        return True
    return _is_keyword(s)


def _decode(s: str) -> str:
    """Inverse of :func:`_encode` for stripped text."""
    if len(s) >= 2 and s[0] == '"' and s[-1] == '"':
        try:
            v = json.loads(s, strict=False)
        except ValueError:
            return s
        if isinstance(v, str):
            return v
    return s


# ------------------------------------------------------------------- writing
def _fmt_number(x: float) -> str:
    # repr of a Python float is the shortest string that reads back exactly.
    return repr(float(x))


def _fmt_matrix(a: np.ndarray) -> list[str]:
    r, c = a.shape
    if r == 0 or c == 0:
        return []
    cells = [[_fmt_number(v) for v in row] for row in a.tolist()]
    width = max(len(t) for row in cells for t in row)
    return [" " + "  ".join(t.rjust(width) for t in row) for row in cells]


def format_text(sf: SystemsFile) -> str:
    """The text systems-file layout of ``sf``.

    Parameters
    ----------
    sf : SystemsFile
        Systems and matrices to write; systems first, then matrices, each in
        their stored order.

    Returns
    -------
    str
        The file text, LF line ends, ending with a newline.
    """
    lines = [FILE_BANNER, generation_line(sf)]
    for s in sf.systems.values():
        m, p, n = s.n_inputs, s.n_outputs, s.n_states
        lines.append("")
        lines.append(SYSTEM_HEADER)
        lines.append(_encode(s.title))
        lines.extend("! " + _encode(c) if c else "!" for c in s.comments)
        if s.source:
            lines.append("Source = " + _encode(s.source))
        lines.append(f"Number of Inputs, Outputs, States = {m} {p} {n}")
        for letter, a in zip("ABCD", (s.A, s.B, s.C, s.D)):
            lines.append(f"Matrix {letter}  Size = {a.shape[0]} X {a.shape[1]}")
            lines.extend(_fmt_matrix(a))
        for what, labels in (("Inputs", s.inputs), ("States", s.states),
                             ("Outputs", s.outputs)):
            lines.append(f"Definitions of {what} = {len(labels)}")
            lines.extend(_encode(x) for x in labels)
    for mat in sf.matrices.values():
        lines.append("")
        lines.append(MATRIX_HEADER)
        lines.append(_encode(mat.title))
        lines.extend("! " + _encode(c) if c else "!" for c in mat.comments)
        if mat.source:
            lines.append("Source = " + _encode(mat.source))
        lines.append("Name = " + _encode(mat.name))
        lines.append(f"Size = {mat.shape[0]} X {mat.shape[1]}")
        lines.extend(_fmt_matrix(mat.values))
    return "\n".join(lines) + "\n"


def generation_line(sf: SystemsFile) -> str:
    """The ``! generation ...`` line of ``sf`` (second line of the file)."""
    return f"! generation {generation(sf)} (flixpy checks the content against it)"


def write_text(sf: SystemsFile, path) -> None:
    """Write ``sf`` to ``path`` in the text layout (UTF-8, LF line ends),
    replacing the file atomically (:mod:`flixpy.transaction`).

    Parameters
    ----------
    sf : SystemsFile
    path : str or path-like
    """
    from .transaction import write_file

    write_file(path, format_text(sf).encode("utf-8"))


# ------------------------------------------------------------------- reading
def read_text(path) -> SystemsFile:
    """Read a text systems file.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    SystemsFile
        With ``path`` set.

    Raises
    ------
    FlixpyError
        If the file cannot be read or does not follow the layout; the error
        names the file and line.
    """
    from .transaction import check_regular_file, read_regular_file

    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise FlixpyError("no such systems file", file=str(path))
    check_regular_file(path, "systems file")
    data = read_regular_file(path, "systems file")       # opened without blocking on a FIFO
    sf = parse_text(_decode_bytes(data, str(path)), str(path))
    sf.path = path
    return sf


def _decode_bytes(data: bytes, filename: str) -> str:
    if data.startswith(b"\x89HDF\r\n\x1a\n"):
        raise FlixpyError("this is an HDF5 systems file, not a text one; give it an "
                          ".h5 extension to read it as HDF5", file=filename)
    if b"\x00" in data:
        raise FlixpyError("not a text systems file: it contains binary data "
                          "(NUL bytes)", file=filename)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError:
        pass
    text = data.decode("latin-1")
    bad = sum(1 for ch in text if unicodedata.category(ch) == "Cc" and ch not in "\t\r\n\f")
    if bad > max(2, len(text) // 100):
        raise FlixpyError("not a text systems file: it contains binary data",
                          file=filename)
    return text  # an 8-bit (Windows/Latin-1) text file


class _Lines:
    """A cursor over the lines of a file, skipping blank lines."""

    def __init__(self, text: str, filename: str):
        text = text.replace("\r\n", "\n").replace("\r", "\n")
        self.raw = text.split("\n")
        if self.raw and self.raw[-1] == "":
            self.raw.pop()
        self.filename = filename
        self.i = 0          # index of the next line
        self.kind: str | None = None
        self.title: str | None = None

    def error(self, message: str, lineno: int | None = None) -> FlixpyError:
        if lineno is None:
            lineno = self.i  # line number of the line last taken (1-based)
        return FlixpyError(message, file=self.filename, line=lineno or None,
                           kind=self.kind, title=self.title)

    def peek(self, comments: bool = True) -> tuple[int, str] | None:
        """(1-based number, stripped text) of the next non-blank line, or None.

        With ``comments=False`` ``!`` lines are skipped as well."""
        j = self.i
        while j < len(self.raw):
            s = self.raw[j].strip()
            if s and (comments or not s.startswith("!")):
                return j + 1, s
            j += 1
        return None

    def take(self, comments: bool = True) -> tuple[int, str] | None:
        nxt = self.peek(comments)
        if nxt is not None:
            self.i = nxt[0]
        else:
            self.i = len(self.raw)
        return nxt


def _first_use(seen: dict[str, int], key: str, what: str, *, line: int, **where) -> None:
    """Record that ``key`` (a system title, a matrix name or title) is used on
    ``line``; a second use is an error naming the line of the first."""
    if key in seen:
        raise FlixpyError(f"duplicate {what}: it was already used on line {seen[key]}",
                          line=line, **where)
    seen[key] = line


def parse_text(text: str, filename: str = "<text>") -> SystemsFile:
    """Parse the text of a systems file.

    Parameters
    ----------
    text : str
        The whole file.
    filename : str, optional
        Name used in error messages.

    Returns
    -------
    SystemsFile

    Raises
    ------
    FlixpyError
        With the file, the line and what was expected.
    """
    if "\x00" in text:
        raise FlixpyError("not a text systems file: it contains binary data (NUL)",
                          file=filename)
    if text.startswith("\ufeff"):
        text = text[1:]
    cur = _Lines(text, filename)
    if cur.peek() is None:
        raise FlixpyError("empty systems file: expected '!' comments and "
                          "'STATE-SPACE SYSTEM ...' or 'MATRIX ...' blocks", file=filename)
    sf = SystemsFile()
    stored = None
    matrix_titles: dict[str, int] = {}
    system_lines: dict[str, int] = {}
    matrix_lines: dict[str, int] = {}
    first = True
    while True:
        nxt = cur.take(comments=first)
        if nxt is None:
            break
        lineno, s = nxt
        if first and s.startswith("!"):
            m = _RE_GENERATION.match(s)
            if m and stored is None:
                stored = m.group(1)
            continue  # file comments before the first block
        cur.kind = cur.title = None
        if _RE_SYS_HEADER.match(s):
            first = False
            system = _parse_system(cur)
            where = dict(file=filename, line=lineno, kind="system", title=system.title)
            _first_use(system_lines, system.title, "system title", **where)
            sf.put_system(system)
        elif _RE_MAT_HEADER.match(s):
            first = False
            mat = _parse_matrix(cur)
            where = dict(file=filename, line=lineno, kind="matrix", title=mat.title)
            _first_use(matrix_lines, mat.name, f"matrix name {mat.name}", **where)
            _first_use(matrix_titles, mat.title, "matrix title", **where)
            sf.put_matrix(mat)
        else:
            hint = ""
            if first:
                hint = " (is this a flixpy text systems file?)"
            elif _is_numeric_row(s):
                hint = " (a row of numbers too many for the matrix before it?)"
            elif _is_keyword(s):
                hint = " (a keyword line out of place)"
            raise FlixpyError(f"unknown block header {_show(s)}: expected "
                              f"'STATE-SPACE SYSTEM ........' or 'MATRIX ........'{hint}",
                              file=filename, line=lineno)
    if stored is not None:
        actual = generation(sf)
        if actual != stored:
            warnings.warn(FlixpyWarning(
                f"{filename}: changed since flixpy wrote it (edited by hand, or damaged): "
                f"its content no longer matches its generation line; read as it is"),
                stacklevel=2)
            stored = None
    sf.generation = stored
    return sf


def _show(s: str, limit: int = 60) -> str:
    s = s if len(s) <= limit else s[:limit] + "..."
    return repr(s)


def _parse_title(cur: _Lines, kind: str) -> tuple[str, list[str]]:
    """Title line (the next non-blank line that is not a ``!`` line) and the
    ``!`` comment lines around it."""
    header_line = cur.i
    comments: list[str] = []
    while True:
        nxt = cur.peek()
        if nxt is None:
            raise cur.error(f"{kind} block without a title: the file ends after the "
                            f"header", header_line)
        if nxt[1].startswith("!"):
            cur.take()
            comments.append(_decode(nxt[1][1:].strip()))
            continue
        break
    lineno, s = nxt
    if _is_keyword(s):
        raise cur.error(f"expected the {kind} title on the line after the header, "
                        f"found the keyword line {_show(s)}", lineno)
    cur.take()
    title = _decode(s)
    cur.kind, cur.title = kind, title
    return title, comments


def _parse_preamble(cur: _Lines, comments: list[str]) -> str:
    """Comment and ``Source =`` lines after the title; returns the source."""
    source = ""
    while True:
        nxt = cur.peek()
        if nxt is None:
            return source
        lineno, s = nxt
        if s.startswith("!"):
            cur.take()
            comments.append(_decode(s[1:].strip()))
            continue
        m = _RE_SOURCE.match(s)
        if m:
            cur.take()
            source = _decode(m.group(1).strip())
            continue
        return source


def _expect(cur: _Lines, pattern: re.Pattern, expected: str) -> tuple[int, re.Match]:
    nxt = cur.take(comments=False)
    if nxt is None:
        raise cur.error(f"the file ends where {expected} was expected", len(cur.raw))
    lineno, s = nxt
    m = pattern.match(s)
    if not m:
        raise cur.error(f"expected {expected}, found {_show(s)}", lineno)
    return lineno, m


def _parse_rc(cur: _Lines, text: str, lineno: int, expected: str) -> tuple[int, int]:
    m = _RE_RC.match(text.strip())
    if not m:
        raise cur.error(f"bad size line: expected {expected} (two whole numbers "
                        f"separated by X), found {_show(text.strip())}", lineno)
    return int(m.group(1)), int(m.group(2))


def _parse_number(cur: _Lines, tok: str, lineno: int, what: str = "") -> float:
    what = f"{what}: " if what else ""
    if NONFINITE.match(tok):
        raise cur.error(f"{what}NaN or infinite value {tok!r}: a systems file holds "
                        f"finite numbers only", lineno)
    if not NUMBER.match(tok):
        raise cur.error(f"{what}bad number {tok!r}: expected a number such as 1.5, "
                        f"-2E-3, .5 or 1.5D+03", lineno)
    v = to_float(tok)
    if not math.isfinite(v):
        raise cur.error(f"{what}number {tok!r} is too large for a double (overflows "
                        f"to infinity)", lineno)
    return v


def _parse_rows(cur: _Lines, r: int, c: int, what: str) -> np.ndarray:
    """Read ``r`` lines of ``c`` numbers (nothing when r or c is zero)."""
    if r == 0 or c == 0:
        return np.zeros((r, c), dtype=float)
    rows = []      # allocated as read: a size line cannot claim more than the file holds
    for i in range(r):
        nxt = cur.peek(comments=False)
        if nxt is None or not _looks_like_row(nxt[1]):
            where = ("the end of the file" if nxt is None
                     else f"{_show(nxt[1])} on line {nxt[0]}")
            raise cur.error(f"{what}: too few rows: expected {r} rows of {c} numbers, "
                            f"found {i} before {where}",
                            nxt[0] if nxt is not None else len(cur.raw))
        cur.take(comments=False)
        lineno, s = nxt
        toks = [t for t in _RE_SPLIT.split(s) if t]
        if len(toks) != c:
            raise cur.error(f"{what}: row {i + 1} has {len(toks)} values, expected {c}",
                            lineno)
        rows.append([_parse_number(cur, t, lineno, f"{what} row {i + 1}") for t in toks])
    return np.array(rows, dtype=float).reshape(r, c)


def _parse_system(cur: _Lines) -> System:
    title, comments = _parse_title(cur, "system")
    source = _parse_preamble(cur, comments)
    expected_dims = "'Number of Inputs, Outputs, States = m p n'"
    lineno, m = _expect(cur, _RE_DIMS, expected_dims)
    toks = [t for t in _RE_SPLIT.split(m.group(1).strip()) if t]
    if len(toks) != 3 or not all(_RE_COUNT.match(t) for t in toks):
        raise cur.error(f"bad size line: expected {expected_dims} with three whole "
                        f"numbers, found {_show(m.group(1).strip())}", lineno)
    mi, pi, ni = (int(t) for t in toks)
    shapes = {"A": (ni, ni), "B": (ni, mi), "C": (pi, ni), "D": (pi, mi)}
    mats = {}
    for letter in "ABCD":
        r, c = shapes[letter]
        expected = f"'Matrix {letter}  Size = {r} X {c}'"
        lineno, mm = _expect(cur, _RE_MSIZE, expected)
        if mm.group(1).upper() != letter:
            raise cur.error(f"expected {expected}, found Matrix {mm.group(1).upper()} "
                            f"(matrices come in the order A, B, C, D)", lineno)
        rr, cc = _parse_rc(cur, mm.group(2), lineno, expected)
        if (rr, cc) != (r, c):
            raise cur.error(f"Matrix {letter} has size {rr} X {cc}, but the system has "
                            f"{mi} inputs, {pi} outputs and {ni} states: expected "
                            f"{r} X {c}", lineno)
        mats[letter] = _parse_rows(cur, r, c, f"Matrix {letter}")
    labels = {}
    counts = {"Inputs": mi, "States": ni, "Outputs": pi}
    for what in ("Inputs", "States", "Outputs"):
        nxt = cur.peek(comments=False)
        if nxt is None:
            break
        md = _RE_DEFS.match(nxt[1])
        if not md:
            break
        cur.take(comments=False)
        lineno = nxt[0]
        got = md.group(1).capitalize()
        if got != what:
            order = [w for w in ("Inputs", "States", "Outputs") if w not in labels]
            raise cur.error(f"expected 'Definitions of {what} = {counts[what]}', found "
                            f"'Definitions of {got}' (definitions come in the order "
                            f"{', '.join(order)})", lineno)
        ct = md.group(2).strip()
        if not _RE_COUNT.match(ct):
            raise cur.error(f"bad count: expected 'Definitions of {what} = "
                            f"{counts[what]}', found {_show(nxt[1])}", lineno)
        if int(ct) != counts[what]:
            raise cur.error(f"labels count mismatch: 'Definitions of {what} = {int(ct)}', "
                            f"but the system has {counts[what]} {what.lower()} "
                            f"(Number of Inputs, Outputs, States = {mi} {pi} {ni})",
                            lineno)
        labels[what] = _parse_labels(cur, counts[what], what.lower(), lineno)
    try:
        return System(title, mats["A"], mats["B"], mats["C"], mats["D"],
                      inputs=labels.get("Inputs", []), states=labels.get("States", []),
                      outputs=labels.get("Outputs", []), source=source,
                      comments=comments)
    except FlixpyError as e:
        raise e.located(file=cur.filename, line=cur.i) from None


def _parse_labels(cur: _Lines, count: int, what: str, def_line: int) -> list[str]:
    out = []
    while len(out) < count:
        nxt = cur.peek(comments=False)
        if nxt is None or _RE_DEFS.match(nxt[1]) or _is_header(nxt[1]):
            where = ("the end of the file" if nxt is None
                     else f"{_show(nxt[1])} on line {nxt[0]}")
            raise cur.error(f"labels count mismatch: 'Definitions of {what.capitalize()} "
                            f"= {count}' on line {def_line} is followed by {len(out)} "
                            f"labels before {where}",
                            nxt[0] if nxt is not None else len(cur.raw))
        cur.take(comments=False)
        out.append(_decode(nxt[1]))
    return out


def _parse_matrix(cur: _Lines) -> Matrix:
    title, comments = _parse_title(cur, "matrix")
    source = _parse_preamble(cur, comments)
    lineno, m = _expect(cur, _RE_NAME, "'Name = NAME'")
    name = _decode(m.group(1).strip())
    if not name:
        raise cur.error("empty matrix name: expected 'Name = NAME'", lineno)
    cur_source = _parse_preamble(cur, comments) or source
    lineno, m = _expect(cur, _RE_SIZE, "'Size = ROWS X COLUMNS'")
    r, c = _parse_rc(cur, m.group(1), lineno, "'Size = ROWS X COLUMNS'")
    values = _parse_rows(cur, r, c, f"matrix {name}")
    return Matrix(name=name, title=title, values=values, source=cur_source,
                  comments=comments)
