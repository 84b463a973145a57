"""Reading Flixan ``.Inp`` input files.

An input file is a sequence of datasets.  Each starts with a header line in
capitals (``INTERCONNECTION OF SYSTEMS .....``), then the title line, then
optional ``!`` comment lines, then the body; it ends at the next header or at
the end of the file.  :func:`parse_file` splits the file, parses every
dataset body with its lark grammar (:mod:`flixpy.linelexer`) and builds the
typed datasets of :mod:`flixpy.datasets` (:mod:`flixpy.transform`).

Accepted: CRLF, LF or CR line ends, tabs, trailing blanks, blank lines,
header dots of any length, Fortran numbers, commas or blanks between values.
"""

from __future__ import annotations

import os
import re
import stat
import unicodedata
from dataclasses import dataclass, field
from pathlib import Path

from . import datasets as ds
from .errors import FlixpyError, InputError
from .limits import MAX_LINE_LENGTH, max_signals

__all__ = ["headers", "InputFile", "RawDataset", "parse_file", "parse_text", "normalize_title",
           "missing_file"]


def headers() -> list[tuple[str, type]]:
    """(header prefix, dataset class) of every kind of :data:`flixpy.datasets.KINDS`,
    longest prefix first (a header is matched at the start of a line)."""
    return sorted(((cls.HEADER, cls) for cls in ds.KINDS), key=lambda h: -len(h[0]))


# A line that looks like a dataset header: capitals, then a run of dots.
# (No two neighbouring parts of a pattern may match the same text: on a long line
# that fails to match, that costs time quadratic in its length.)
_HEADER_LIKE = re.compile(r"^[A-Z][A-Z0-9 ,/&\-]{6,}\.{3,}")
_DEFINITIONS = re.compile(r"^Definitions\s+of\s+(Inputs|Outputs|States)\s*=\s*(.*)$", re.I)


def normalize_title(text: str) -> str:
    """Titles are compared after trimming and collapsing blanks."""
    return " ".join(text.split())


@dataclass
class RawDataset:
    """A dataset as split from the file, before its body is parsed."""

    cls: type
    header: str
    header_extra: str              # text after the header words and dots
    line: int
    title: str = ""
    title_line: int = 0
    extra_titles: list[tuple[int, str]] = field(default_factory=list)
    comments: list[str] = field(default_factory=list)
    body: list[tuple[int, str]] = field(default_factory=list)
    definitions: dict[str, tuple[int, int, list[str]]] = field(default_factory=dict)
    end_line: int = 0


@dataclass
class InputFile:
    """The parsed datasets of one ``.Inp`` file, in file order."""

    path: Path
    name: str
    datasets: list[ds.Dataset]

    def find(self, cls_or_kind, title: str) -> ds.Dataset | None:
        """The dataset of this kind (class or ``KIND`` string) and title."""
        kind = cls_or_kind if isinstance(cls_or_kind, str) else cls_or_kind.KIND
        t = normalize_title(title)
        for d in self.datasets:
            if d.KIND == kind and d.title == t:
                return d
        return None

    def titles(self, kind: str) -> list[str]:
        return [d.title for d in self.datasets if d.KIND == kind]

    @property
    def batches(self) -> list[ds.Batch]:
        return [d for d in self.datasets if isinstance(d, ds.Batch)]


def read_text(path: Path, name: str | None = None) -> str:
    """Decode an input file; refuse binary content with a clear message."""
    from .transaction import read_regular_file

    name = name or str(path)
    try:
        data = read_regular_file(path, "input file")      # a FIFO or a device is not read
    except FlixpyError as exc:
        exc.file = name
        raise
    if b"\x00" in data:
        raise InputError("this is not a text file (it contains NUL bytes)", file=name)
    if data.endswith(b"\x1a"):           # the end-of-file mark of DOS editors
        data = data[:-1]
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        text = data.decode("cp1252", errors="replace")
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    longest = max(text.split("\n"), key=len)
    if len(longest) > MAX_LINE_LENGTH:
        line = text.split("\n").index(longest) + 1
        raise InputError(f"a line of {len(longest)} characters: no input line is longer than "
                         f"{MAX_LINE_LENGTH}", file=name, line=line)
    bad = _NOT_TEXT.search(text) or _not_text_unicode(text)
    if bad is not None:
        where = bad.start()
        line = text.count("\n", 0, where) + 1
        column = where - (text.rfind("\n", 0, where) + 1) + 1
        raise InputError(f"this does not look like a text input file: {_describe_char(bad.group())} "
                         f"at column {column}", file=name, line=line)
    return text


#: ASCII control characters other than tab and line end, the C1 controls, and
#: the replacement character of undecodable bytes.
_NOT_TEXT = re.compile("[\x01-\x08\x0b-\x1f\x7f-\x9f\ufffd]")


def _not_text_unicode(text: str):
    """The first line or paragraph separator or invisible formatting character
    (Unicode categories Zl, Zp, Cf, Cs) of ``text``, as a match; None if none."""
    if text.isascii():
        return None
    for m in re.finditer("[^\x00-\x7f]", text):
        if unicodedata.category(m.group()) in ("Zl", "Zp", "Cf", "Cs"):
            return m
    return None


def _describe_char(c: str) -> str:
    code = f"U+{ord(c):04X}"
    if c == "\ufffd":
        return "a byte that is neither UTF-8 nor Windows-1252 text"
    category = unicodedata.category(c)
    if category == "Cc":
        return f"control character {code}"
    if category in ("Zl", "Zp"):
        return f"{unicodedata.name(c, 'separator').lower()} {code}"
    return f"invisible formatting character {code} ({unicodedata.name(c, 'unnamed')})"


def split_datasets(text: str, filename: str) -> list[RawDataset]:
    """Split file text into raw datasets (header, title, comments, body)."""
    lines = [line.expandtabs(8).rstrip() for line in text.split("\n")]
    raws: list[RawDataset] = []
    current: RawDataset | None = None
    for lineno, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        hit = _match_header(line)
        if hit is not None:
            cls, prefix = hit
            current = RawDataset(cls=cls, header=prefix, header_extra=line[len(prefix):].strip(" ."),
                                 line=lineno, end_line=lineno)
            raws.append(current)
            continue
        if _HEADER_LIKE.match(line):
            known = ", ".join(cls.HEADER for cls in ds.KINDS)
            raise InputError(f"unknown dataset header '{line.strip()}' (known headers: {known})",
                             file=filename, line=lineno)
        if current is None:
            if line.lstrip().startswith("!"):
                continue
            raise InputError(f"expected a dataset header such as 'BATCH MODE INSTRUCTIONS' "
                             f"or 'FLIGHT VEHICLE INPUT DATA', found '{line.strip()[:60]}'",
                             file=filename, line=lineno)
        current.end_line = lineno
        _add_line(current, lineno, line, filename)
    if not raws:
        raise InputError("the file holds no datasets (it is empty or has only comments)", file=filename)
    for raw in raws:
        if not raw.title:
            raise InputError(f"the {raw.cls.KIND} dataset ends before its title line", file=filename,
                             line=raw.line, kind=raw.cls.KIND)
        missing = raw.cls.EXTRA_TITLES[len(raw.extra_titles):]
        if missing:
            raise InputError(f"expected {missing[0]} on line {3 + len(raw.extra_titles)}",
                             file=filename, line=raw.end_line, kind=raw.cls.KIND, title=raw.title)
    return raws


def _match_header(line: str):
    for prefix, cls in headers():
        if line.startswith(prefix):
            rest = line[len(prefix):]
            if cls.HEADER_VALUE or _header_rest(rest) or rest.startswith((" .", ".")):
                return cls, prefix
    return None


def _header_rest(rest: str) -> bool:
    """What may follow a header's words: dots and blanks around an optional
    parenthesised hint."""
    inner = rest.strip(" \t.")
    return not inner or (inner.startswith("(") and inner.endswith(")"))


def _add_line(raw: RawDataset, lineno: int, line: str, filename: str) -> None:
    stripped = line.strip()
    if not raw.title:
        if stripped.startswith("!"):
            shown = stripped if len(stripped) <= 40 else stripped[:37] + "..."
            raise InputError(f"expected the title of the {raw.cls.KIND} dataset on the line after its "
                             f"header (line {raw.line}), found the comment '{shown}'",
                             file=filename, line=lineno, kind=raw.cls.KIND)
        raw.title, raw.title_line = normalize_title(stripped), lineno
        return
    if len(raw.extra_titles) < len(raw.cls.EXTRA_TITLES) and not stripped.startswith("!"):
        raw.extra_titles.append((lineno, normalize_title(stripped)))
        return
    if stripped.startswith("!"):
        if not raw.body and not raw.definitions:
            raw.comments.append(stripped[1:].strip())
        return
    raw.body.append((lineno, stripped))


def take_definitions(raw: RawDataset, filename: str) -> None:
    """Move ``Definitions of X = N`` blocks and their N label lines out of the body."""
    from .linelexer import integer

    body, defs, i = [], {}, 0
    lines = raw.body
    while i < len(lines):
        lineno, text = lines[i]
        m = _DEFINITIONS.match(text)
        if not m:
            body.append((lineno, text))
            i += 1
            continue
        what = m.group(1).capitalize()
        count_text = m.group(2).strip()
        if not re.fullmatch(r"\d+", count_text):
            raise InputError(f"Definitions of {what}: expected a whole number after '=', found '{count_text}'",
                             file=filename, line=lineno, kind=raw.cls.KIND, title=raw.title)
        if what in defs:
            raise InputError(f"Definitions of {what} given twice (first on line {defs[what][0]})",
                             file=filename, line=lineno, kind=raw.cls.KIND, title=raw.title)
        count = integer(count_text, f"Definitions of {what}", lineno)   # at most 18 digits
        j = i + 1
        while j < len(lines) and not _DEFINITIONS.match(lines[j][1]):
            j += 1
        labels = [t for _, t in lines[i + 1:j]]
        if len(labels) != count:
            where = "before the next Definitions line" if j < len(lines) else "to the end of the dataset"
            raise InputError(f"Definitions of {what} = {count}, but {len(labels)} label lines follow {where}",
                             file=filename, line=lineno, kind=raw.cls.KIND, title=raw.title)
        defs[what] = (lineno, count, labels)
        i = j
    raw.body, raw.definitions = body, defs


def parse_text(text: str, filename: str = "<input>", path: Path | None = None) -> InputFile:
    """Parse the text of an input file into typed datasets."""
    from .transform import build_dataset

    raws = split_datasets(text, filename)
    datasets: list[ds.Dataset] = []
    seen: dict[tuple[str, str], int] = {}
    for raw in raws:
        key = (raw.cls.KIND, raw.title)
        if key in seen:
            article = "an" if raw.cls.KIND[0].lower() in "aeiou" else "a"
            raise InputError(f"duplicate title: {article} {raw.cls.KIND} dataset with this title "
                             f"is already on line {seen[key]}", file=filename, line=raw.title_line,
                             kind=raw.cls.KIND, title=raw.title)
        seen[key] = raw.title_line
        try:
            if raw.cls.DEFINITIONS:
                take_definitions(raw, filename)
            datasets.append(build_dataset(raw, filename))
        except FlixpyError as exc:
            raise exc.located(file=filename, kind=raw.cls.KIND, title=raw.title) from None
    return InputFile(path=path or Path(filename), name=filename, datasets=datasets)


def missing_file(path, given: str, key: str) -> str | None:
    """Why the file an input names under ``key`` (as ``given``, resolved to
    ``path``) cannot be read -- no such file, a folder, not a regular file (a
    FIFO would block, a device never end), a name the system refuses (too
    long, ...) -- as the message's text; None for a regular file."""
    path = Path(path)
    shown = given if len(given) <= 60 else given[:57] + "..."
    try:
        mode = os.stat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return f"{key}: no file '{shown}' (looked for {path if len(str(path)) <= 200 else '...'})"
    except OSError as exc:                       # e.g. ENAMETOOLONG
        return f"{key}: cannot use '{shown}': {exc.strerror or exc}"
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return f"{key}: '{shown}' is a folder, not a file"
    kind = ("a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode)
            else "a device")
    return f"{key}: '{shown}' is not a regular file ({kind})"


def parse_file(path, display_name: str | None = None) -> InputFile:
    """Parse an ``.Inp`` file.  Errors name the file as ``display_name``
    (default: the file's name)."""
    max_signals()                      # a bad FLIXPY_MAX_SIGNALS is said before anything else
    path = Path(path)
    name = display_name or path.name
    if not path.exists():
        raise FlixpyError(f"{path}: no such input file")
    if path.is_dir():
        raise FlixpyError(f"{path}: is a folder, not an input file")
    return parse_text(read_text(path, name), name, path)
