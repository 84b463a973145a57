"""Writing a tuned design into the input file's text: the numbers, nothing else.

Only the lines holding a free parameter change, and on them only the number
tokens of that parameter (a wiring line's gain; a filter block's ``Numer``
and ``Denom`` coefficients, and the values its label states such as
``wn=5.9 z=0.616``); blanks, labels, comments and every other line are kept
as they were, so the tuned design is an ordinary, reviewable diff.  The file
keeps its line endings and encoding.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from ..errors import FlixpyError
from ..inp import read_text
from .params import replacements

__all__ = ["rewrite_text", "file_format", "encode", "write_files"]


def rewrite_text(condition, x, digits: int) -> tuple[str, list[int], dict]:
    """The text of ``condition``'s input file with design ``x`` written in.

    Returns
    -------
    text : str
        With ``"\n"`` line ends (see :func:`encode` for the file's own).
    changed : list of int
        The line numbers that differ from the file.
    others : dict
        ``{path: text}`` of the other files the design changes: the text
        systems files holding free LQR weights.
    """
    from .lqr import weight_edit

    lines = list(condition.lines)
    copies = {d.title: d for d in replacements(condition.inp, condition.params, x, condition.designs)}
    edits: dict[int, str] = {}
    targets = [t for p in condition.params for t in p.targets if not t.LQR]
    targets += [t for des in condition.designs for t, *_ in des.links]
    for t in targets:
        if t.dataset not in copies:
            continue                                   # a link whose design did not change
        try:
            edits.update(t.text_edit(copies[t.dataset], lines, digits))
        except FlixpyError as exc:
            raise exc.located(file=condition.inp.name, line=t.line) from None
    changed = []
    for n, text in sorted(edits.items()):
        if lines[n - 1] != text:
            lines[n - 1] = text
            changed.append(n)
    others: dict = {}
    for p, xi in zip(condition.params, x):
        for t in p.targets:
            if not t.LQR:
                continue
            des = next(d for d in condition.designs if d.path == t.design)
            if des.qdr is None:
                raise FlixpyError(f"{des.path.name}: its retained weights are not in a text systems "
                                  "file (<design>.retained.Qdr), so the tuned weights cannot be written")
            if des.qdr not in others:
                others[des.qdr] = read_text(des.qdr).split("\n")
            others[des.qdr][t.line - 1] = weight_edit(t, others[des.qdr], float(xi), digits)
    return "\n".join(lines), changed, {k: "\n".join(v) for k, v in others.items()}


def file_format(path) -> tuple[str, str, bool]:
    """(encoding, line end, UTF-8 byte-order mark) of an input file, as
    :func:`flixpy.inp.read_text` decodes it."""
    data = Path(path).read_bytes()
    bom = data.startswith(b"\xef\xbb\xbf")
    try:
        data.decode("utf-8-sig")
        enc = "utf-8"
    except UnicodeDecodeError:
        enc = "cp1252"
    newline = "\r\n" if b"\r\n" in data else "\n"
    return enc, newline, bom


def encode(text: str, path) -> bytes:
    """``text`` (``"\\n"`` line ends) as the bytes of the file at ``path``
    would be: its encoding, line ends and byte-order mark."""
    enc, newline, bom = file_format(path)
    out = text.replace("\n", newline).encode(enc)
    return (b"\xef\xbb\xbf" + out) if bom else out


def write_files(contents: dict) -> None:
    """Write ``{path: bytes}``: every file to a temporary file beside it
    first, then all renamed into place, so that a failure to write any of
    them leaves every file as it was."""
    tmps = {}
    try:
        for path, data in contents.items():
            path = Path(path)
            fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
            tmps[path] = tmp
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
            os.chmod(tmp, os.stat(path).st_mode & 0o7777 if path.exists() else 0o644)
        for path, tmp in tmps.items():
            os.replace(tmp, path)
    except OSError as e:
        raise FlixpyError(f"cannot write the tuned design: {e.strerror or e}") from None
    finally:
        for tmp in tmps.values():
            if os.path.exists(tmp):
                os.unlink(tmp)
