"""Where the eigenvalues of a state matrix lie, decided per eigenvalue.

One stability decision for every command (``margins``, ``report``,
``sweep``, ``sim``, ``show``) and for the LQR program's checks of the
plant: :func:`spectrum` classifies each eigenvalue
of ``A`` as *stable*, *unstable*, *at the origin* or *on the imaginary axis*
by comparing it with its own uncertainty, never with a threshold relative to
``||A||`` (launch-vehicle models span 1e-3 to 1e8 rad/s: a slow rigid-body
pole of -0.01 and a flex mode of 1e6 rad/s live in one matrix).

Algorithm
---------
1. Balance: ``Ab = T^-1 A T`` (LAPACK ``dgebal``, a permutation and a
   powers-of-two scaling, an exact similarity).
2. Eigenvalues ``l_i`` of ``Ab`` with right and left eigenvectors ``x_i``,
   ``y_i`` (LAPACK ``dgeev``).
3. Condition number ``kappa_i = |x_i| |y_i| / |y_i^H x_i|`` (Wilkinson): a
   perturbation ``E`` of ``Ab`` moves ``l_i`` by at most
   ``kappa_i |E| + O(|E|^2)``.
4. Uncertainty radius ``r_i = TOL_FACTOR * kappa_i * eps * |Ab|_F``: the
   eigensolver is backward stable (the computed eigenvalues are exact for
   ``Ab + E`` with ``|E|`` a small multiple of ``eps |Ab|``), so ``r_i`` bounds
   the error of ``l_i``.  For a defective eigenvalue (a Jordan block of size
   m, e.g. the rigid-body double integrator) the computed eigenvectors are
   nearly parallel, ``kappa_i`` is huge, and ``kappa_i |E|`` is about ``1/m``
   of the actual scatter; ``TOL_FACTOR = 10`` covers blocks up to size ten.
   When the computed eigenvectors of a repeated eigenvalue are exactly
   parallel (``kappa_i eps > 1e-3``: an exactly defective matrix whose block
   did not split, e.g. ``[[-2, -1], [1, 0]]``), the first-order bound is
   meaningless; the eigenvalues of ``Ab + E`` with a fixed random
   ``|E|_F = eps |Ab|_F`` (within the solver's own backward error) are used
   instead: the block splits by its true sensitivity.
5. Classes: ``"origin"`` when ``|l_i| <= r_i``; ``"axis"`` (imaginary axis,
   away from the origin) when ``|Re l_i| <= r_i``; ``"unstable"`` when
   ``Re l_i > r_i``; ``"stable"`` when ``Re l_i < -r_i``.

Verdict: *unstable* when any eigenvalue is unstable, *marginal* when none is
but one lies on the imaginary axis away from the origin (an undamped
oscillation), *stable* otherwise.  Eigenvalues at the origin are *neutral*:
counted and reported, not judged (uncontrolled integrators such as the
altitude of a closed-loop simulation model).

:func:`state_class` and :meth:`Spectrum.mode_class` name what an
eigenvalue is (rigid / aero / slosh / flex / actuator / control / other)
from the state labels, weighted by participation factors.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg

from .errors import FlixpyError

__all__ = ["spectrum", "Spectrum", "TOL_FACTOR", "STATE_CLASSES", "state_class", "balance"]

_EPS = np.finfo(float).eps
#: Multiple of ``kappa_i eps |Ab|_F`` taken as the uncertainty of eigenvalue i.
TOL_FACTOR = 10.0
#: ``kappa eps`` above this means an exactly defective block that did not split.
KAPPA_EPS_MAX = 1e-3

#: (class, pattern) tried in order on a state label (case-insensitive).
STATE_CLASSES = (
    ("slosh", r"slosh"),
    ("flex", r"flex|bending|elastic"),
    ("actuator", r"actuator|nozzle|piston|gimbal|ram force|servo|tvc|engine.*deflection"),
    ("aero", r"angle of attack|side[- ]?slip|\balpha\b|\balfa\b|\bbeta\b"),
    ("rigid", r"attitude|\brate\b|\bphi\b|\btheta\b|\bpsi\b|velocity|altitude|position|"
              r"cross[- ]?range|\broll\b|\bpitch\b|\byaw\b"),
    ("control", r"tf block|filter|integrator|compensator|controller|notch|low[- ]pass|"
                r"lead|lag|\bfcs\b|block"),
)
_STATE_RES = [(name, re.compile(p, re.IGNORECASE)) for name, p in STATE_CLASSES]


@lru_cache(maxsize=4096)
def state_class(label: str) -> str:
    """Class of a state from its label: the first of :data:`STATE_CLASSES`
    whose pattern matches, else ``"other"``.

    >>> state_class("LOX Slosh Velocity y (ft/sec)")
    'slosh'
    >>> state_class("Nozzle deflection rate (rad/sec) [1] [2]")
    'actuator'
    """
    for name, rx in _STATE_RES:
        if rx.search(label or ""):
            return name
    return "other"


@dataclass
class Spectrum:
    """Eigenvalues of a state matrix with their classification.

    Attributes
    ----------
    eigenvalues : ndarray of complex, shape (n,)
        Sorted by real part, then imaginary part.
    radius : ndarray of float
        Uncertainty radius ``r_i`` of each eigenvalue (see module docstring).
    condition : ndarray of float
        Eigenvalue condition numbers ``kappa_i`` (of the balanced matrix).
    kind : ndarray of str
        ``"stable"``, ``"unstable"``, ``"origin"`` or ``"axis"``.
    norm : float
        ``|Ab|_F`` of the balanced matrix.
    """

    eigenvalues: np.ndarray
    radius: np.ndarray
    condition: np.ndarray
    kind: np.ndarray
    norm: float
    _right: np.ndarray | None = None     # eigenvectors in the original coordinates
    _left: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.eigenvalues.size)

    def count(self, kind: str) -> int:
        """Number of eigenvalues of one kind."""
        return int(np.sum(self.kind == kind))

    @property
    def n_unstable(self) -> int:
        return self.count("unstable")

    @property
    def n_origin(self) -> int:
        return self.count("origin")

    @property
    def n_axis(self) -> int:
        return self.count("axis")

    @property
    def verdict(self) -> str:
        """``"unstable"``, ``"marginal"`` or ``"stable"`` (see module docstring)."""
        if self.n_unstable:
            return "unstable"
        if self.n_axis:
            return "marginal"
        return "stable"

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    @property
    def max_real(self) -> float:
        """Largest real part of the eigenvalues not at the origin (-inf if none)."""
        keep = self.kind != "origin"
        return float(self.eigenvalues.real[keep].max()) if keep.any() else float("-inf")

    def mask(self, *kinds: str) -> np.ndarray:
        """Boolean mask of the eigenvalues of the given kinds."""
        return np.isin(self.kind, kinds)

    def participation(self, i: int) -> np.ndarray:
        """Participation factors of eigenvalue i in each state, summing to 1:
        ``|x_ki y_ki| / sum_k |x_ki y_ki|`` (invariant under state scaling)."""
        if self._right is None:
            raise FlixpyError("participation factors need the eigenvectors")
        p = np.abs(self._right[:, i] * self._left[:, i])
        s = p.sum()
        return p / s if s > 0 else np.full(p.size, 1.0 / max(p.size, 1))

    def mode_class(self, i: int, states) -> tuple[str, str]:
        """(class, dominant state label) of eigenvalue i: the state class
        (:func:`state_class`) with the largest total participation, and the
        label of the state that participates most."""
        p = self.participation(i)
        totals: dict[str, float] = {}
        for k, lab in enumerate(states):
            c = state_class(lab)
            totals[c] = totals.get(c, 0.0) + float(p[k])
        cls = max(totals, key=totals.get) if totals else "other"
        k = int(np.argmax(p)) if p.size else 0
        return cls, (states[k] if len(states) > k else "")

    def residues(self, B, C) -> np.ndarray:
        """Residues ``R_i = (C x_i)(y_i^H B) / (y_i^H x_i)`` of a SISO
        ``C (sI - A)^-1 B`` at each eigenvalue (valid for simple eigenvalues;
        defective ones get large, mutually cancelling values)."""
        if self._right is None:
            raise FlixpyError("residues need the eigenvectors")
        B = np.asarray(B, dtype=float).reshape(-1)
        C = np.asarray(C, dtype=float).reshape(-1)
        cx = C @ self._right
        yb = self._left.conj().T @ B
        yx = np.sum(self._left.conj() * self._right, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(yx != 0, cx * yb / yx, np.inf)

    def summary(self) -> str:
        """One line: verdict, counts and the largest real part."""
        v = self.verdict
        out = f"{v}: {self.n_unstable} unstable, {self.n_axis} on the imaginary axis, " \
              f"{self.n_origin} at the origin (neutral) of {len(self)} eigenvalues"
        mr = self.max_real
        if np.isfinite(mr):
            out += f"; largest real part {mr:.6g}"
        return out


def _eig(Ab):
    lam, yl, xr = scipy.linalg.eig(Ab, left=True, right=True)
    nx = np.linalg.norm(xr, axis=0)
    ny = np.linalg.norm(yl, axis=0)
    yx = np.abs(np.sum(yl.conj() * xr, axis=0))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        kappa = np.where(yx > 0, nx * ny / yx, np.inf)
    return lam, yl, xr, kappa


def balance(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(T^-1 A T, T)``: the exact similarity of LAPACK dgebal (a permutation and
    powers-of-two scaling), ``scipy.linalg.matrix_balance(A, permute=True, scale=True)``.

    scipy casts dgebal's whole scale/permutation array to int to read the
    permutation; a scale factor beyond 2**63 (a model whose entries span 1e-24
    to 1e26: a dispersed flex damping of 1e25) makes that cast warn "invalid
    value encountered in cast", about entries it does not use.  Silenced here.
    """
    with np.errstate(invalid="ignore"):
        return scipy.linalg.matrix_balance(A, permute=True, scale=True, separate=False)


def spectrum(A, vectors: bool = True) -> Spectrum:
    """Classify the eigenvalues of ``A`` (see the module docstring).

    Parameters
    ----------
    A : array_like, shape (n, n)
        Real state matrix.
    vectors : bool, optional
        Keep the eigenvectors (in the original coordinates) for
        :meth:`Spectrum.participation` and :meth:`Spectrum.residues`.

    Returns
    -------
    Spectrum

    Raises
    ------
    FlixpyError
        If ``A`` is not square or holds NaN or infinity.
    """
    A = np.asarray(A, dtype=float)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise FlixpyError(f"the state matrix must be square, got shape {A.shape}")
    n = A.shape[0]
    if n == 0:
        z = np.zeros(0)
        return Spectrum(np.zeros(0, complex), z, z, np.zeros(0, dtype="<U8"), 0.0,
                        np.zeros((0, 0), complex), np.zeros((0, 0), complex))
    if not np.all(np.isfinite(A)):
        raise FlixpyError("the state matrix holds NaN or infinite entries")
    Ab, T = balance(A)
    norm = float(np.linalg.norm(Ab, "fro"))
    lam, yl, xr, kappa = _eig(Ab)
    if np.any(kappa * _EPS > KAPPA_EPS_MAX) and norm > 0:
        # exactly repeated eigenvalues with parallel eigenvectors (an exactly
        # defective matrix: the computed Jordan block did not split), where
        # the first-order bound is meaningless.  The eigenvalues of Ab + E,
        # |E|_F = eps |Ab|_F, are as good (the solver's backward error is of
        # that size anyway) and generic: the block splits by its true
        # sensitivity and the first-order rule applies again.
        G = np.random.default_rng(0).standard_normal(Ab.shape)
        lam, yl, xr, kappa = _eig(Ab + G * (_EPS * norm / np.linalg.norm(G, "fro")))
    radius = TOL_FACTOR * kappa * _EPS * norm
    kind = np.full(n, "stable", dtype="<U8")
    kind[lam.real > radius] = "unstable"
    kind[np.abs(lam.real) <= radius] = "axis"
    kind[np.abs(lam) <= radius] = "origin"
    order = np.lexsort((lam.imag, lam.real))
    right = left = None
    if vectors:
        Tinv = T.T.copy()
        nz = Tinv != 0.0
        Tinv[nz] = 1.0 / Tinv[nz]
        right = (T @ xr)[:, order]               # eigenvectors of A: x = T xb
        left = (Tinv.T @ yl)[:, order]           # y^H = yb^H T^-1
    return Spectrum(lam[order], radius[order], kappa[order], kind[order], norm, right, left)
