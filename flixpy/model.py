"""The two things a systems file holds: state-space systems and matrices.

A :class:`System` is a continuous-time linear state-space model

    x' = A x + B u,    y = C x + D u

with a label for every input, state and output.  A :class:`Matrix` is a
named, titled real matrix (a TVC mixing matrix, LQR weights, a gain).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import FlixpyError

__all__ = ["System", "Matrix"]


def _as_matrix(value, rows: int | None, cols: int | None, what: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim == 1 and rows is not None and cols is not None and arr.size == rows * cols:
        arr = arr.reshape(rows, cols)
    if arr.ndim != 2:
        raise FlixpyError(f"{what} must be a 2-D matrix, got shape {arr.shape}")
    if rows is not None and arr.shape[0] != rows or cols is not None and arr.shape[1] != cols:
        raise FlixpyError(f"{what} has shape {arr.shape[0]}x{arr.shape[1]}, "
                          f"expected {rows}x{cols}")
    if not np.all(np.isfinite(arr)):
        raise FlixpyError(f"{what} contains NaN or infinite values")
    return np.ascontiguousarray(arr)


@dataclass
class System:
    """A titled continuous-time state-space system with signal labels.

    Parameters
    ----------
    title : str
        The key of the system in a systems file.
    A, B, C, D : array_like
        State-space matrices, shapes (n, n), (n, m), (p, n), (p, m).
    inputs, states, outputs : list of str, optional
        One label per input, state and output.  Missing labels are
        generated as ``"Input 1"``, ``"State 1"``, ``"Output 1"``, ...
    source : str, optional
        Which dataset of which input file made the system, e.g.
        ``"Design_T20.Inp: interconnection 'Design Model with TVC'"``.
    comments : list of str, optional
        Description lines carried over from the dataset.
    """

    title: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: list[str] = field(default_factory=list)
    states: list[str] = field(default_factory=list)
    outputs: list[str] = field(default_factory=list)
    source: str = ""
    comments: list[str] = field(default_factory=list)

    def __post_init__(self):
        A = np.asarray(self.A, dtype=float)
        n = A.shape[0] if A.ndim == 2 else (0 if A.size == 0 else 1)
        B = np.asarray(self.B, dtype=float)
        C = np.asarray(self.C, dtype=float)
        D = np.asarray(self.D, dtype=float)
        m = B.shape[1] if B.ndim == 2 else (D.shape[1] if D.ndim == 2 else 0)
        p = C.shape[0] if C.ndim == 2 else (D.shape[0] if D.ndim == 2 else 0)
        where = f"system '{self.title}'"
        self.A = _as_matrix(A.reshape(n, n) if A.size == 0 else A, n, n, f"{where}: A")
        self.B = _as_matrix(B.reshape(n, m) if B.size == 0 else B, n, m, f"{where}: B")
        self.C = _as_matrix(C.reshape(p, n) if C.size == 0 else C, p, n, f"{where}: C")
        self.D = _as_matrix(D.reshape(p, m) if D.size == 0 else D, p, m, f"{where}: D")
        self.inputs = _labels(self.inputs, m, "Input", where, "inputs")
        self.states = _labels(self.states, n, "State", where, "states")
        self.outputs = _labels(self.outputs, p, "Output", where, "outputs")
        self.comments = list(self.comments)

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    @property
    def n_inputs(self) -> int:
        return self.B.shape[1]

    @property
    def n_outputs(self) -> int:
        return self.C.shape[0]

    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of A, sorted by real part then imaginary part."""
        if self.n_states == 0:
            return np.zeros(0, dtype=complex)
        ev = np.linalg.eigvals(self.A)
        return ev[np.lexsort((ev.imag, ev.real))]

    def to_control(self):
        """Return a :class:`control.StateSpace` with named signals."""
        import control

        return control.ss(self.A, self.B, self.C, self.D,
                          inputs=_unique(self.inputs), states=_unique(self.states),
                          outputs=_unique(self.outputs), name=self.title)

    def equals(self, other: "System", rtol: float = 0.0, atol: float = 0.0) -> bool:
        """True when shapes, labels and all four matrices agree within tolerance."""
        return (self.inputs == other.inputs and self.states == other.states
                and self.outputs == other.outputs
                and all(a.shape == b.shape and np.allclose(a, b, rtol=rtol, atol=atol)
                        for a, b in zip((self.A, self.B, self.C, self.D),
                                        (other.A, other.B, other.C, other.D))))


@dataclass
class Matrix:
    """A titled, named real matrix.

    Parameters
    ----------
    name : str
        Short name, used by ``Via Matrix +NAME`` and by LQR datasets.
    title : str
        Descriptive title, used by ``Retain Matrix : TITLE``.
    values : array_like
        The matrix (2-D; a scalar becomes 1x1).
    """

    name: str
    title: str
    values: np.ndarray
    source: str = ""
    comments: list[str] = field(default_factory=list)

    def __post_init__(self):
        self.values = _as_matrix(self.values, None, None, f"matrix '{self.name}'")
        self.comments = list(self.comments)

    @property
    def shape(self) -> tuple[int, int]:
        return self.values.shape


def _labels(labels, count, prefix, where, what):
    labels = [str(s) for s in (labels or [])]
    if not labels:
        return [f"{prefix} {i + 1}" for i in range(count)]
    if len(labels) != count:
        raise FlixpyError(f"{where}: {len(labels)} {what} labels for {count} {what}")
    return labels


def _unique(labels):
    """Signal names for python-control, which needs them unique."""
    seen: dict[str, int] = {}
    out = []
    for s in labels:
        if s in seen:
            seen[s] += 1
            out.append(f"{s} #{seen[s]}")
        else:
            seen[s] = 1
            out.append(s)
    return out
