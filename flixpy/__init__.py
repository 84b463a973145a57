"""flixpy: Flixan-style launch-vehicle modeling and flight-control analysis."""

from .errors import FlixpyError
from .model import Matrix, System

__version__ = "0.1.0"

__all__ = ["FlixpyError", "System", "Matrix", "open_systems", "__version__"]


def open_systems(path):
    """Open a systems file (HDF5 ``.h5`` or text ``.Qdr``).

    Returns a :class:`flixpy.systems_file.SystemsFile` with ``.system(title)``,
    ``.matrix(name)``, ``.titles`` and ``.names``.
    """
    from .systems_file import load

    return load(path)
