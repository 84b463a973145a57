"""The systems file: the titled systems and named matrices a run produces.

This is flixpy's equivalent of Flixan's ``.Qdr`` file.  The type,
:class:`flixpy.model.SystemsFile`, belongs to the model; this module reads
and writes it.  It has two forms with the same content:

- HDF5 (``.h5``), see :mod:`flixpy.io_hdf5`;
- text (``.Qdr``), the human-readable layout of ``docs/formats.md``, see
  :mod:`flixpy.io_text`.

Both round-trip losslessly.  :func:`load` and :func:`save` choose the form
from the file extension.  :func:`save` stages the whole file in memory and
replaces the target in one rename (:mod:`flixpy.transaction`), holding the
systems file's lock, so a failure never leaves a half-written systems file
behind.  Both forms carry the content's generation (:mod:`flixpy.generation`):
:func:`load` warns when the other form beside the file is not its pair.
"""

from __future__ import annotations

import os
import stat
import warnings
from pathlib import Path

from .errors import FlixpyError, FlixpyWarning
from .io_hdf5 import read_hdf5
from .io_text import read_text
from .model import SystemsFile

__all__ = ["SystemsFile", "load", "save", "to_bytes", "pair_of", "stored_generation",
           "pair_warning", "HDF5_SUFFIXES"]

HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")


def is_hdf5_path(path) -> bool:
    return Path(path).suffix.lower() in HDF5_SUFFIXES


def load(path) -> SystemsFile:
    """Read a systems file, HDF5 or text by extension.

    Warns (:class:`~flixpy.errors.FlixpyWarning`) when the other form of the
    same name beside it carries a different generation: the two are not one
    pair (an interrupted run, or one of them written alone).
    """
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise FlixpyError(f"{path}: no such systems file")
    if is_hdf5_path(path):
        sf = read_hdf5(path)
    else:
        sf = read_text(path)
    sf.path = path
    note = pair_warning(path, sf.generation)
    if note:
        warnings.warn(FlixpyWarning(note), stacklevel=2)
    return sf


def to_bytes(sf: SystemsFile, path) -> bytes:
    """The bytes of the systems file ``path`` (HDF5 or text by extension)."""
    if is_hdf5_path(path):
        from .io_hdf5 import hdf5_bytes
        return hdf5_bytes(sf, path)
    from .io_text import format_text
    return format_text(sf).encode("utf-8")


def save(sf: SystemsFile, path, hint: str = "", make_folders: bool = True) -> None:
    """Write a systems file atomically, holding its lock (see
    :mod:`flixpy.transaction`); a failure leaves the file as it was.

    With ``make_folders`` (the default) missing folders above ``path`` are
    created; the command line passes False (it creates only what the user
    names)."""
    from .transaction import FileLock, Transaction, journal_path, lock_path, recover, \
        remove_stale_temps

    path = Path(path)
    data = to_bytes(sf, path)
    if make_folders and not path.parent.is_dir():
        t = Transaction(hint)
        t.make_folder(path.parent, parents=True)
        t.add(path, data)
        t.commit()        # a new folder: nobody else can be writing there
        return
    with FileLock(lock_path(path), path.name, hint=hint):
        recover(journal_path(path))
        remove_stale_temps(path.parent, [path.name])
        t = Transaction(hint)
        t.add(path, data)
        t.commit()


# ---------------------------------------------------------------------------
# the .h5 / .Qdr pair

def pair_of(path) -> Path | None:
    """The other form of a systems file: ``X.Qdr`` for ``X.h5`` and back
    (None for a name that has no pair)."""
    path = Path(path)
    if is_hdf5_path(path):
        return path.with_suffix(".Qdr")
    if path.suffix.lower() == ".qdr":
        return path.with_suffix(".h5")
    return None


def stored_generation(path) -> str | None:
    """The generation a systems file says it has, read cheaply (the text
    file's ``! generation`` line, the HDF5 root attribute) without checking
    the content; None when it has none or cannot be read."""
    from .transaction import read_regular_file

    path = Path(path)
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):   # a FIFO would block, a device not end
            return None
        if is_hdf5_path(path):
            import io

            import h5py

            head = read_regular_file(path, "systems file")
            with h5py.File(io.BytesIO(head), "r") as f:
                g = f.attrs.get("generation")
            if isinstance(g, bytes):
                g = g.decode("ascii")
            return g if isinstance(g, str) else None
        from .io_text import _RE_GENERATION
        with open(path, "rb") as fh:
            for _ in range(64):
                line = fh.readline(4096).decode("utf-8", "replace").strip()
                if not line:
                    continue
                if not line.startswith("!"):
                    return None
                m = _RE_GENERATION.match(line)
                if m:
                    return m.group(1)
    except Exception:       # a damaged sibling: the reader of that file says why
        return None
    return None


def pair_warning(path, gen: str | None) -> str | None:
    """A message when the other form beside ``path`` carries a generation
    other than ``gen`` (the one ``path`` holds), else None."""
    path = Path(path)
    other = pair_of(path)
    if gen is None or other is None or not other.is_file():
        return None
    theirs = stored_generation(other)
    if theirs is None or theirs == gen:
        return None
    try:
        newer, older = ((path, other) if path.stat().st_mtime_ns >= other.stat().st_mtime_ns
                        else (other, path))
    except OSError:
        newer, older = path, other
    from .transaction import journal_path

    pending = journal_path(path).exists()
    why = ("an interrupted run left its commit unfinished: the next 'flixpy run' "
           "completes it" if pending else "one of them was written alone or changed")
    return (f"{newer} is newer than {older.name}: they are not one pair (generation "
            f"{gen if newer == path else theirs} vs {theirs if newer == path else gen}; {why})")
