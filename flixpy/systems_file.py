"""The systems file: the titled systems and named matrices a run produces.

This is flixpy's equivalent of Flixan's ``.Qdr`` file.  It has two forms
with the same content:

- HDF5 (``.h5``), see :mod:`flixpy.io_hdf5`;
- text (``.Qdr``), the human-readable layout of ``docs/formats.md``, see
  :mod:`flixpy.io_text`.

Both round-trip losslessly.  :func:`load` and :func:`save` choose the form
from the file extension.  :func:`save` writes to a temporary file beside the
target and renames it into place, so a failure never leaves a half-written
systems file behind.
"""

from __future__ import annotations

import difflib
import os
import tempfile
from pathlib import Path

from .errors import FlixpyError
from .model import Matrix, System

__all__ = ["SystemsFile", "load", "save", "HDF5_SUFFIXES"]

HDF5_SUFFIXES = (".h5", ".hdf5", ".hdf")


class SystemsFile:
    """Systems by title and matrices by name, in the order they were stored."""

    def __init__(self, systems=(), matrices=(), path: str | os.PathLike | None = None):
        self.path = Path(path) if path is not None else None
        self.systems: dict[str, System] = {}
        self.matrices: dict[str, Matrix] = {}
        for s in systems:
            self.put_system(s)
        for m in matrices:
            self.put_matrix(m)

    # -- access ---------------------------------------------------------------
    @property
    def titles(self) -> list[str]:
        """Titles of the systems."""
        return list(self.systems)

    @property
    def names(self) -> list[str]:
        """Names of the matrices."""
        return list(self.matrices)

    def system(self, title: str) -> System:
        """The system with this title; :class:`FlixpyError` if there is none."""
        try:
            return self.systems[title]
        except KeyError:
            raise FlixpyError(f"no system titled '{title}'"
                              + _known(title, self.titles)) from None

    def matrix(self, name: str) -> Matrix:
        """The matrix with this name (``I<n>`` is not stored: see
        :func:`flixpy.programs.connect.via_matrix`)."""
        try:
            return self.matrices[name]
        except KeyError:
            raise FlixpyError(f"no matrix named {name}" + _known(name, self.names)) from None

    def matrix_by_title(self, title: str) -> Matrix:
        for m in self.matrices.values():
            if m.title == title:
                return m
        raise FlixpyError(f"no matrix titled '{title}'"
                          + _known(title, [m.title for m in self.matrices.values()]))

    def has_system(self, title: str) -> bool:
        return title in self.systems

    # -- change ---------------------------------------------------------------
    def put_system(self, system: System) -> None:
        """Store a system, replacing one of the same title."""
        self.systems.pop(system.title, None)
        self.systems[system.title] = system

    def put_matrix(self, matrix: Matrix) -> None:
        """Store a matrix, replacing one of the same name or the same title."""
        for name, m in list(self.matrices.items()):
            if name == matrix.name or m.title == matrix.title:
                del self.matrices[name]
        self.matrices[matrix.name] = matrix

    def __repr__(self) -> str:
        return (f"SystemsFile({str(self.path) if self.path else '<memory>'}: "
                f"{len(self.systems)} systems, {len(self.matrices)} matrices)")


def _known(key: str, known: list[str]) -> str:
    if not known:
        return " (the systems file has none)"
    close = difflib.get_close_matches(key, known, n=3, cutoff=0.6)
    if close:
        return " (did you mean " + ", ".join(f"'{c}'" for c in close) + "?)"
    if len(known) <= 8:
        return " (known: " + ", ".join(known) + ")"
    return f" ({len(known)} known, e.g. " + ", ".join(known[:5]) + ")"


def is_hdf5_path(path) -> bool:
    return Path(path).suffix.lower() in HDF5_SUFFIXES


def load(path) -> SystemsFile:
    """Read a systems file, HDF5 or text by extension."""
    path = Path(path)
    if not path.exists():
        raise FlixpyError(f"{path}: no such systems file")
    if is_hdf5_path(path):
        from .io_hdf5 import read_hdf5
        sf = read_hdf5(path)
    else:
        from .io_text import read_text
        sf = read_text(path)
    sf.path = path
    return sf


def save(sf: SystemsFile, path) -> None:
    """Write a systems file atomically (temporary file, then rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        if is_hdf5_path(path):
            from .io_hdf5 import write_hdf5
            write_hdf5(sf, tmp)
        else:
            from .io_text import write_text
            write_text(sf, tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
