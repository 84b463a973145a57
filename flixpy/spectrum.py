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
   ``y_i`` (LAPACK ``dgeev``), and their condition numbers
   ``kappa_i = |x_i| |y_i| / |y_i^H x_i|`` (Wilkinson).
3. A simple eigenvalue gets the first-order radius
   ``r_i = TOL_FACTOR * kappa_i * eps * |Ab|_F``: the eigensolver is backward
   stable (exact for ``Ab + E``, ``|E|`` a small multiple of ``eps |Ab|``) and
   ``|dl_i| <= kappa_i |E| + O(|E|^2)``; ``TOL_FACTOR = 10`` covers the
   backward error (``BACKWARD_ERROR = 2``) and the neglected second order.
4. Eigenvalues whose disks overlap form a *cluster* (a defective eigenvalue:
   its computed copies have nearly parallel eigenvectors and huge
   ``kappa_i``; the rigid-body double integrator; repeated poles of identical
   engines), merged closest pair first.  A cluster gets its own bound, valid
   for every perturbation ``|E|_F <= eta = BACKWARD_ERROR eps |Ab|_F``: the
   complex Schur form (``dgees``, its 2 x 2 blocks rotated) is reordered to
   ``[[T11, T12], [0, T22]]`` with the
   cluster in ``T11``; the block Bauer-Fike step ``X = [[I, R], [0, I]]``
   (``R`` from ``ztrsen``'s condition ``s``) turns ``E`` into ``F`` on
   ``diag(T11, T22)``, ``|F| <= kappa(X) eta``; inside ``T11`` circles on
   which ``sigma_min(zI - T11) > |F|`` (``|det| / |adj|`` bounded on the
   circle) enclose groups of the cluster, each holding exactly as many
   eigenvalues of ``A`` as computed ones; and ``T22`` must stay away from
   them.  A cluster that cannot be isolated merges with the next.  For a
   Jordan block of size k and scale ``s`` the radius is about
   ``(eta s^(k-1))^(1/k)``, the distance its eigenvalue really moves.
   Cheaper certificates are tried first and kept where they already decide
   (the disks off the imaginary axis and clear of every other disk): a
   cluster whose unit eigenvectors are independent (repeated but not
   defective, as identical engines give) gets the first-order cluster bound
   ``kappa_c first_order`` from its eigenvectors alone, no Schur form
   (:func:`_semisimple_radius`); otherwise the whole cluster as one group
   with a closed-form Henrici radius (:func:`_henrici_upper`) before any
   circle is searched.  Those radii may be larger than the circles'.
5. Classes, decided per connected union of disks ``|z - l_i| <= r_i`` (such
   a union off the imaginary axis lies in one half-plane and holds as many
   eigenvalues of ``A`` as computed ones): ``"unstable"`` or ``"stable"`` by
   its side when no disk of it reaches the imaginary axis; otherwise
   ``"axis"`` (undecided: on or too near the axis to tell), and ``"origin"``
   for an eigenvalue whose own disk holds 0.

Matrices of fewer than :data:`ONE_THREAD_BELOW` states are decomposed with
one BLAS thread (threadpoolctl).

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

import contextlib
import re
import threading
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
from scipy.linalg.lapack import ztrsen, ztrsen_lwork, ztrtri

from .errors import FlixpyError

__all__ = ["spectrum", "Spectrum", "TOL_FACTOR", "BACKWARD_ERROR", "STATE_CLASSES", "state_class", "balance"]

_EPS = np.finfo(float).eps
#: Multiple of ``kappa_i eps |Ab|_F`` taken as the uncertainty of eigenvalue i.
TOL_FACTOR = 10.0
#: ``|E|_F <= BACKWARD_ERROR eps |Ab|_F`` is taken as the backward error of the
#: Schur form (LAPACK's own error bounds take ``eps |A|``); the cluster bounds
#: hold for any perturbation of that size.
BACKWARD_ERROR = 2.0
#: Largest condition number of a cluster's unit eigenvectors for the first-order
#: cluster bound from them (:func:`_semisimple_radius`).
SEMISIMPLE_CONDITION = 1e3
#: That bound is taken only where it is below this fraction of the distance from
#: the cluster to the rest of the spectrum.
SEMISIMPLE_SEPARATION = 1e-3
#: Matrices of fewer states than this are decomposed with one BLAS thread: on
#: 91 states a second thread only costs (synchronisation; a complex Schur form
#: took 1.5 s instead of 10 ms with 2 threads on a loaded 2-core machine).
ONE_THREAD_BELOW = 400
#: A cluster of more eigenvalues than this is bounded as one group.
MAX_GROUPED = 12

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
        Error bound ``r_i`` of each eigenvalue: the true eigenvalue lies in a
        disk ``|z - l_j| <= r_j`` of the connected union holding ``l_i`` (see
        the module docstring; a member of a cluster gets the cluster's bound).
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


def _components(adjacent: np.ndarray) -> np.ndarray:
    """Connected components of the graph of a symmetric boolean matrix, labelled
    0, 1, ... in order of their first node (as ``scipy.sparse.csgraph``, whose
    per-call overhead is many times the work on matrices of this size): each node
    takes the smallest label among its neighbours, then the label of its label,
    until nothing changes."""
    n = adjacent.shape[0]
    adj = adjacent | np.eye(n, dtype=bool)
    label = np.arange(n)
    while True:
        new = np.where(adj, label[None, :], n).min(axis=1)
        new = new[new]
        if np.array_equal(new, label):
            break
        label = new
    return np.unique(label, return_inverse=True)[1].reshape(n)


def _complex_schur(Ab: np.ndarray) -> np.ndarray:
    """Complex Schur form ``Tc`` of the real ``Ab`` (``Ab = Q Tc Q^H``, ``Q`` not
    formed: no caller needs it), from the real one ``Ab = Z T Z^T`` (LAPACK ``dgees``).

    Each 2 x 2 block ``[[a, b], [c, d]]`` of ``T`` is rotated by the unitary
    ``G = [[v0, -v1*], [v1, v0*]]`` whose first column ``v`` is the block's
    eigenvector ``(mu - d, c) / |.|``, ``Tc = G^H T G`` (``scipy.linalg.rsf2csf``,
    all blocks at once: they are disjoint, so each rotation touches two rows and
    two columns).  Far cheaper than ``zgees`` on ``Ab``; the rotations add
    rounding of order ``eps |Ab|``, as the Schur decomposition itself does.
    """
    T = scipy.linalg.schur(Ab, output="real")[0]
    Tc = T.astype(complex)
    i = np.flatnonzero(np.diag(T, -1) != 0.0)
    if i.size:
        a, b, c, d = T[i, i], T[i, i + 1], T[i + 1, i], T[i + 1, i + 1]
        mu = 0.5 * (a + d) + np.sqrt(complex(0.0) + (0.5 * (a - d)) ** 2 + b * c)
        v0, v1 = mu - d, c + 0j
        r = np.hypot(np.abs(v0), np.abs(v1))
        v0, v1 = v0 / r, v1 / r
        top, bottom = Tc[i, :], Tc[i + 1, :]                       # G^H from the left
        Tc[i, :] = v0.conj()[:, None] * top + v1.conj()[:, None] * bottom
        Tc[i + 1, :] = -v1[:, None] * top + v0[:, None] * bottom
        left, right = Tc[:, i], Tc[:, i + 1]                       # G from the right
        Tc[:, i] = left * v0[None, :] + right * v1[None, :]
        Tc[:, i + 1] = -left * v1.conj()[None, :] + right * v0.conj()[None, :]
    return np.triu(Tc)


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


def _henrici(eta: float, u: float, k: int) -> float:
    """Radius ``rho`` within which every eigenvalue of ``T11 + F`` lies of an
    eigenvalue of ``T11`` (Henrici): ``T11`` is k x k upper triangular with
    strictly upper part of norm ``u``, ``|F| <= eta``.

    For ``d = min_i |z - t_ii| > 0``, ``(zI - T11)^-1 = sum_{j<k} ((zI - D)^-1 N)^j
    (zI - D)^-1`` (``N`` nilpotent), so ``|(zI - T11)^-1| <= sum_{j<k} u^j / d^(j+1)``;
    an eigenvalue z of ``T11 + F`` has ``|(zI - T11)^-1| >= 1 / eta``, hence
    ``d <= rho``, the root of ``eta sum_{j<k} u^j / rho^(j+1) = 1``.  For a Jordan
    block (``u`` about the block's scale ``s``) ``rho ~ (eta s^(k-1))^(1/k)``.
    Solved by bisection in logarithms (k may be large, ``u^j`` overflow).
    """
    if eta <= 0.0:
        return 0.0
    if u <= 0.0 or k == 1:
        return eta
    j = np.arange(k)
    logs = np.log(eta) + j * np.log(u)
    excess = lambda logd: np.logaddexp.reduce(logs - (j + 1) * logd)   # noqa: E731, log of sum
    lo = np.log(eta)                                     # the j = 0 term alone is 1: sum >= 1
    hi = float(np.max((np.log(k) + logs) / (j + 1)))     # every term <= 1/k: sum <= 1
    for _ in range(200):
        if hi - lo < 1e-13:
            break
        mid = 0.5 * (lo + hi)
        if excess(mid) > 0.0:
            lo = mid
        else:
            hi = mid
    return float(np.exp(hi))


def _circle_holds(N: np.ndarray, inside: np.ndarray, R: np.ndarray, eta: float) -> np.ndarray:
    """For each radius in ``R``: whether no eigenvalue of ``N + F``
    (``|F| <= eta``) lies on the circle ``|w| = R``, for ``N`` upper triangular
    whose diagonal entries marked ``inside`` lie inside the circle and the
    others outside.

    ``w`` is an eigenvalue of ``N + F`` only if ``sigma_min(wI - N) <= eta``, and
    ``sigma_min(M) = |det M| / |adj M|_2``.  On the circle
    ``|det(wI - N)| >= prod_l |R - |n_ll||``; ``|adj(wI - N)|`` is bounded by
    the smaller of two bounds: expanding it over chains of the strictly upper
    part ``U`` gives, entry by entry, ``|adj(wI - N)| <= det(P) (P - |U|)^-1``
    with ``P = diag(R + |n_ll|)``; and ``|adj(wI - N)| <= sum_p R^(k-1-p) |B_p|``
    with the Faddeev-LeVerrier matrices ``B_p``.
    """
    a = np.abs(np.diag(N))
    gap = np.where(inside[None, :], R[:, None] - a[None, :], a[None, :] - R[:, None])
    P = R[:, None] + a[None, :]
    ok = np.all(gap > 0.0, axis=1)
    k = a.size
    M = np.zeros((R.size, k, k))
    M[:, np.arange(k), np.arange(k)] = P
    M -= np.abs(np.triu(N, 1))[None, :, :]
    # Faddeev-LeVerrier: adj(wI - N) = sum_p w^(k-1-p) B_p, B_0 = I,
    # B_p = N B_(p-1) + c_p I, c_p = -tr(N B_(p-1)) / p; it sees cancellation
    # (B_p ~ 0 for p >= 2 when N is nearly nilpotent of index 2, as for
    # repeated 2-blocks), which the chains do not.  Rounding is allowed for.
    logb = np.full(k, np.inf)                  # no second bound for a large cluster
    if k <= MAX_GROUPED:
        logb[0] = 0.5 * np.log(k)
        B = np.eye(k, dtype=complex)
        lognN = np.log(max(float(np.linalg.norm(N, "fro")), 1e-300))
        for p in range(1, k):
            NB = N @ B
            B = NB - (np.trace(NB) / p) * np.eye(k)
            with np.errstate(divide="ignore"):
                logb[p] = np.logaddexp(np.log(np.linalg.norm(B, "fro")),
                                       np.log(4.0 * k * (p + 1) * _EPS) + p * lognN)
    with np.errstate(divide="ignore", invalid="ignore"):
        chains = np.sum(np.log(P), axis=1) + np.log(np.linalg.norm(np.linalg.inv(M), axis=(1, 2)))
        faddeev = np.logaddexp.reduce(logb[None, :] + (k - 1 - np.arange(k))[None, :]
                                      * np.log(R)[:, None], axis=1)
        lhs = np.sum(np.log(np.where(gap > 0.0, gap, 1.0)), axis=1)
        return ok & (lhs > np.log(eta) + np.minimum(chains, faddeev))


def _group_disk(N: np.ndarray, inside: np.ndarray, eta: float):
    """Smallest radius R (of a geometric grid) for which :func:`_circle_holds`,
    or None: then the disk ``|w| < R`` holds exactly the eigenvalues of ``N + F``
    that continue those inside (continuity in ``t F``, ``0 <= t <= 1``)."""
    a = np.abs(np.diag(N))
    lo = max(float(a[inside].max()), eta) * (1.0 + 1e-9)
    hi = float(a[~inside].min()) * (1.0 - 1e-9) if (~inside).any() else \
        lo + 2.0 * _henrici(eta, float(np.linalg.norm(np.triu(N, 1), "fro")), N.shape[0])
    if not hi > lo:
        return None
    R = np.geomspace(lo, hi, 40)
    ok = _circle_holds(N, inside, R, eta)
    return float(R[np.argmax(ok)]) if ok.any() else None


def _sigma_min_lower(T22: np.ndarray, z: complex) -> float:
    """A lower bound of ``sigma_min(zI - T22)``, T22 upper triangular:
    ``1 / |(zI - T22)^-1|_F``."""
    M = -T22                                   # upper triangular: ztrtri leaves the
    M.flat[::M.shape[0] + 1] += z              # zero lower part as it is
    inv, info = ztrtri(M, lower=0, overwrite_c=1)
    if info != 0:
        return 0.0
    return float(1.0 / np.linalg.norm(inv, "fro"))


def _circle_clear(T22: np.ndarray, c: complex, R: float, eta: float) -> bool:
    """Whether ``sigma_min(zI - T22) > eta`` on the whole circle ``|z - c| = R``:
    a point z_j with ``s_j = sigma_min(z_j I - T22)`` clears the disk of radius
    ``s_j - eta`` about it (``sigma_min`` is 1-Lipschitz in z); the circle is
    sampled, up to 256 points, until consecutive disks overlap on it."""
    for m in (8, 32, 128, 256):
        phi = 2.0 * np.pi * np.arange(m) / m
        clear = np.array([_sigma_min_lower(T22, c + R * np.exp(1j * f)) for f in phi]) - eta
        chord = 2.0 * R * np.sin(np.pi / m)
        if np.all(clear > 0.0) and np.all(clear + np.roll(clear, -1) > chord):
            return True
        if np.any(clear <= 0.0):
            return False
    return False


def _henrici_upper(eta: float, u: float, k: int) -> float:
    """An upper bound of :func:`_henrici`'s radius in closed form: at
    ``rho = max_j (k eta u^j)^(1/(j+1))`` every term ``eta u^j / rho^(j+1)`` of
    the sum is at most ``1/k``, so the sum is at most 1 and the root (where the
    decreasing sum equals 1) is no larger; within a factor ``k`` of it."""
    if eta <= 0.0:
        return 0.0
    if u <= 0.0 or k == 1:
        return eta
    j = np.arange(k)
    return float(np.exp(np.max((np.log(k) + np.log(eta) + j * np.log(u)) / (j + 1))))


def _semisimple_radius(xr, yl, members, first_order) -> float | None:
    """First-order radius of a cluster with independent eigenvectors, from them
    alone (no Schur form), or None when they are not independent.

    ``W = [X_c, X_rest]`` (right eigenvectors) diagonalizes ``Ab``; the rows of
    ``W^-1`` for the cluster are ``G Y_c^H``, ``G = (Y_c^H X_c)^-1``, so to first
    order the cluster's eigenvalues under ``E`` are those of ``L_c + G Y_c^H E X_c``
    (``L_c`` diagonal) and lie, by Bauer-Fike, within
    ``kappa_c |E|``, ``kappa_c = |X_c|_2 |G Y_c^H|_2``, of the computed ones: the
    same first-order claim as ``kappa_i first_order`` of a simple eigenvalue (for
    k = 1 it is exactly that).  Taken only where the unit eigenvectors are
    independent (condition <= :data:`SEMISIMPLE_CONDITION`; a defective cluster's
    are nearly parallel) and, by the caller, only where the radius is far below
    the distance to the rest of the spectrum (the neglected second order).
    """
    k = members.size
    W = np.concatenate([xr[:, members], yl[:, members]], axis=1)
    C = W.conj().T @ W                         # all the k x k products at once
    XX, YY, YX = C[:k, :k], C[k:, k:], C[k:, :k]
    dx = np.sqrt(np.diag(XX).real)
    gram = np.linalg.eigvalsh(XX / np.outer(dx, dx))     # of the unit eigenvectors
    if not gram[0] * SEMISIMPLE_CONDITION ** 2 >= gram[-1]:
        return None
    try:
        G = np.linalg.inv(YX)
    except np.linalg.LinAlgError:
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        # |X_c|_2 |G Y_c^H|_2 from the largest eigenvalues of X^H X and G Y^H Y G^H
        kappa_c = float(np.sqrt(np.linalg.eigvalsh(XX)[-1]
                                * np.linalg.eigvalsh(G @ YY @ G.conj().T)[-1]))
    return kappa_c * first_order if np.isfinite(kappa_c) else None


def _cluster_radius(schur, members, lam, eta, accept=None):
    """Error radius of each member of a cluster of eigenvalues (None when the
    cluster cannot be isolated from the rest of the spectrum).

    The complex Schur form of ``Ab`` is reordered (LAPACK ``ztrsen``) to put
    the k eigenvalues nearest the members first, ``T = [[T11, T12], [0, T22]]``;
    ``ztrsen`` also returns ``s = 1 / sqrt(1 + |R|_F^2)``, where
    ``T11 R - R T22 = -T12``.  ``X = [[I, R], [0, I]]`` block-diagonalizes ``T``,
    so ``X^-1 (T + E) X = diag(T11, T22) + F`` with
    ``|F| <= |X| |X^-1| |E| = ((r + sqrt(r^2 + 4)) / 2)^2 eta =: eta1``,
    ``r = |R|_F`` (a block Bauer-Fike argument).  Every eigenvalue z of that
    matrix has ``sigma_min(zI - T11) <= eta1`` or ``sigma_min(zI - T22) <= eta1``.
    Within ``T11`` the members are split into groups, each certified by a
    circle on which ``sigma_min(zI - T11) > eta1`` (:func:`_circle_holds`); a
    group that cannot be certified is merged with its nearest one (the whole
    cluster always can).  The cluster is isolated when
    ``sigma_min(cI - T22) > eta1 + reach`` (``c`` its centre, ``reach`` the
    radius of a disk about ``c`` holding every circle; ``sigma_min`` is
    1-Lipschitz in z), ``sigma_min`` bounded below by ``1 / |(cI - T22)^-1|_F``,
    or else when ``sigma_min(zI - T22) > eta1`` on every circle
    (:func:`_circle_clear`) and no eigenvalue of ``T22`` lies inside one.  A member's radius is the distance from it to its
    circle's far side, plus the distance of the members from the Schur form's
    eigenvalues (two eigensolvers split a defective block differently).

    Cheap certificate first: the whole cluster as one group with the closed-form
    Henrici radius (:func:`_henrici_upper`), isolated by the one test at its
    centre.  When that succeeds and ``accept(members, radii)`` says those radii
    already decide (off the imaginary axis, clear of every other disk), they are
    returned, larger than the circles would give but a bound all the same; the
    circles are searched only where the cheap radii do not decide.
    """
    T = schur
    n = T.shape[0]
    k = len(members)
    d = np.abs(np.diag(T)[:, None] - lam[members][None, :]).min(axis=1)
    pick = np.argsort(d, kind="stable")[:k]
    if k == n:
        T11, eta1, T22 = T, eta, None
    else:
        select = np.zeros(n, dtype=np.int32)
        select[pick] = 1
        lwork, _ = ztrsen_lwork(select, T, job="E")
        Ts, _, _, m, s, _, info = ztrsen(select, T, T, job="E", wantq=0,
                                         lwork=max(int(lwork.real), 1))
        if info != 0 or m != k or not s > 0.0:
            return None
        r = np.sqrt(max(1.0 / (s * s) - 1.0, 0.0))
        eta1 = eta * (0.5 * (r + np.sqrt(r * r + 4.0))) ** 2
        T11, T22 = Ts[:k, :k], Ts[k:, k:]
    t = np.diag(T11)
    nearest = np.min(np.abs(np.diag(T22)[:, None] - t[None, :])) if T22 is not None else np.inf
    if not eta1 < nearest:                     # sigma_min(cI - T22) <= that distance
        return None
    mismatch = float(d[pick].max())
    if accept is not None:
        centre = t.mean()
        R = float(np.abs(t - centre).max()) + _henrici_upper(
            eta1, float(np.linalg.norm(np.triu(T11, 1), "fro")), k)
        if T22 is None or _sigma_min_lower(T22, centre) > eta1 + R:
            cheap = np.abs(lam[members] - centre) + R + mismatch
            if accept(members, cheap):
                return cheap
    # groups: single linkage of the diagonal closer than eta1 (inseparable); a
    # large cluster is one group (the search below costs about k^5)
    group = _components(np.abs(t[:, None] - t[None, :]) <= eta1)
    if k > MAX_GROUPED:
        group[:] = 0
    cache = {}
    while True:
        disks, failed = {}, None
        for g in np.unique(group):
            inside = group == g
            key = inside.tobytes()
            if key not in cache:
                c = t[inside].mean()
                R = _group_disk(T11 - c * np.eye(k), inside, eta1)
                cache[key] = None if R is None else (c, R)
            if cache[key] is None:
                failed = g
                break
            disks[g] = cache[key]
        if failed is None:
            break
        inside = group == failed
        if inside.all():                       # the whole cluster: Henrici's disk
            c = t.mean()
            u = float(np.linalg.norm(np.triu(T11, 1), "fro"))
            disks = {failed: (c, float(np.abs(t - c).max()) + _henrici(eta1, u, k))}
            break
        c = t[inside].mean()
        others = np.flatnonzero(~inside)
        group[group == group[others[np.argmin(np.abs(t[others] - c))]]] = failed
    centre = t.mean()
    reach = max(abs(c - centre) + R for c, R in disks.values())
    if T22 is not None and not _sigma_min_lower(T22, centre) > eta1 + reach:
        # the disk about the centre is not clear of T22: each circle then
        t22 = np.diag(T22)
        for c, R in disks.values():
            if np.any(np.abs(t22 - c) <= R) or not _circle_clear(T22, c, R, eta1):
                return None
    # each member of lam: the circle of the Schur eigenvalue nearest it
    near = np.argmin(np.abs(lam[members][:, None] - t[None, :]), axis=1)
    return np.array([abs(lam[i] - disks[group[j]][0]) + disks[group[j]][1] + mismatch
                     for i, j in zip(members, near)])


def _radii(schur_of, lam, xr, yl, kappa, first_order, eta) -> np.ndarray:
    """Error radius of each eigenvalue: the bound of the cluster it belongs to.

    Clusters start as single eigenvalues with the first-order bound
    ``kappa_i first_order`` (eigenvalues inside each other's disks start as
    one cluster).  While two clusters' disks overlap, the closest such pair
    is merged.  A cluster gets the first-order bound from its eigenvectors
    (:func:`_semisimple_radius`) where that decides, else :func:`_cluster_radius`
    (``schur_of()`` gives the complex Schur form, computed at the first need;
    ``xr``, ``yl`` are the right and left eigenvectors); a cluster
    that cannot be isolated (``inf``) merges on (one of more than
    :data:`MAX_GROUPED` takes in as many eigenvalues again, nearest first).
    The whole spectrum as one cluster always has a finite bound, so this ends
    with disjoint clusters.
    A complex pair's members then get the larger of their two radii.
    Returns the radii and each eigenvalue's cluster label.
    """
    n = lam.size
    with np.errstate(invalid="ignore", over="ignore"):
        radius = np.where(np.isfinite(kappa), kappa * first_order, np.inf)
    dist = np.abs(lam[:, None] - lam[None, :])
    # eigenvalues inside each other's disks (repeated poles) start as one cluster
    with np.errstate(invalid="ignore"):
        mutual = dist <= np.minimum(radius[:, None], radius[None, :])
    label = _components(mutual)

    def decided(members, r):
        """Whether radii r of the members keep their disks off the imaginary axis
        and clear of every other eigenvalue's present disk."""
        if not np.all(np.abs(lam[members].real) > r):
            return False
        d = dist[members]
        d[:, members] = np.inf                 # the members' own disks
        with np.errstate(invalid="ignore"):
            return bool(np.all(d > r[:, None] + radius[None, :]))

    def bound(members):
        """Radii of a cluster: the first-order bound from its eigenvectors where
        that decides (:func:`_semisimple_radius`), else :func:`_cluster_radius`."""
        r = _semisimple_radius(xr, yl, members, first_order)
        if r is not None:
            d = dist[members]
            d[:, members] = np.inf
            r = np.full(members.size, r)
            if r[0] <= SEMISIMPLE_SEPARATION * d.min() and decided(members, r):
                return r
        r = _cluster_radius(schur_of(), members, lam, eta, decided)
        return np.inf if r is None else r

    for c in np.flatnonzero(np.bincount(label) > 1):
        members = np.flatnonzero(label == c)
        radius[members] = bound(members)
    while True:
        with np.errstate(invalid="ignore"):
            gap = dist - (radius[:, None] + radius[None, :])
        overlap = (gap <= 0.0) & (label[:, None] != label[None, :])
        if not overlap.any():
            break
        i, j = np.unravel_index(np.argmin(np.where(overlap, dist, np.inf)), dist.shape)
        members = np.flatnonzero(label == label[i])
        if members.size > MAX_GROUPED and np.isinf(radius[i]):
            # a large cluster that failed takes in as many again, nearest first
            # (a cascade of single merges would cost about n^5)
            out = np.flatnonzero(label != label[i])
            near = out[np.argsort(dist[np.ix_(members, out)].min(axis=0))[:members.size]]
            for m in np.unique(label[near]):
                label[label == m] = label[i]
        else:
            label[label == label[j]] = label[i]
        members = np.flatnonzero(label == label[i])
        radius[members] = bound(members)
    cplx = np.flatnonzero(lam.imag != 0.0)               # conjugates: one radius
    if cplx.size:
        mirror = np.argmin(np.abs(lam[None, :] - lam[cplx].conjugate()[:, None]), axis=1)
        pair = np.maximum(radius[cplx], radius[mirror])
        np.maximum.at(radius, cplx, pair)
        np.maximum.at(radius, mirror, pair)
    return radius, label


def _unions(lam, radius) -> np.ndarray:
    """Label of the connected union of disks ``|z - l_i| <= r_i`` holding each eigenvalue."""
    return _components(np.abs(lam[:, None] - lam[None, :]) <= radius[:, None] + radius[None, :])


def _kinds(lam, radius, comp) -> np.ndarray:
    """Kind of each eigenvalue, decided per connected union of error disks
    ``|z - l_i| <= r_i``: the side it lies on when no disk of it reaches the
    imaginary axis (a connected union off the axis lies in one half-plane and
    holds as many eigenvalues of ``A`` as computed ones), else ``"axis"``, and
    ``"origin"`` for an eigenvalue whose own disk holds 0."""
    reaches = np.bincount(comp, weights=np.abs(lam.real) <= radius) > 0      # per union
    _, first = np.unique(comp, return_index=True)
    kind = np.where(reaches[comp], "axis",
                    np.where(lam[first].real[comp] > 0.0, "unstable", "stable")).astype("<U8")
    at_origin = np.abs(lam) <= radius
    kind[at_origin] = "origin"
    return kind


def _neutral_only_at_zero_mean(schur_of, lam, comp, kind, first_order) -> np.ndarray:
    """An undecided group of several eigenvalues is neutral only where their mean is 0.

    A disk that holds 0 cannot tell a Jordan block at the origin from one at
    ``+1e-2`` whose bound reaches past 0; but the mean of a cluster's
    eigenvalues (the trace of its restriction over k) moves only to first
    order, by at most ``|P| |E|`` (``P`` the cluster's spectral projector,
    ``|P| = 1 / s`` with ``s`` from LAPACK ``ztrsen``).  A group of overlapping
    disks that reaches 0 keeps its ``"origin"`` members only when
    ``|mean| <= TOL_FACTOR eps |Ab|_F / s``; otherwise all of it is ``"axis"``
    (undecided, verdict marginal), never neutral.
    """
    n = lam.size
    schur = None
    size = np.bincount(comp)
    has_origin = np.bincount(comp, weights=kind == "origin") > 0
    for c in np.flatnonzero((size >= 2) & has_origin):
        members = np.flatnonzero(comp == c)
        s = 1.0
        if members.size < n:
            if schur is None:
                schur = schur_of()
            T = schur
            d = np.abs(np.diag(T)[:, None] - lam[members][None, :]).min(axis=1)
            select = np.zeros(n, dtype=np.int32)
            select[np.argsort(d, kind="stable")[:members.size]] = 1
            lwork, _ = ztrsen_lwork(select, T, job="E")
            _, _, _, m, s, _, info = ztrsen(select, T, T, job="E", wantq=0,
                                            lwork=max(int(lwork.real), 1))
            if info != 0 or m != members.size:
                s = 0.0
        with np.errstate(divide="ignore"):
            bound = first_order / s if s > 0.0 else np.inf
        if not abs(lam[members].mean()) <= bound or not np.isfinite(bound):
            kind[members] = "axis"
    return kind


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
    if A.shape[0] >= ONE_THREAD_BELOW:
        return _spectrum(A, vectors)
    with _one_blas_thread():
        return _spectrum(A, vectors)


_BLAS = {"controller": None, "depth": 0, "limiter": None, "lock": threading.Lock()}


@contextlib.contextmanager
def _one_blas_thread():
    """Limit the BLAS/LAPACK libraries to one thread (threadpoolctl) while inside.

    The limit is process-wide: the first of concurrent callers (threads) sets
    it, the last restores the original; the controller is made at the first
    call (the libraries it sees are loaded by then)."""
    with _BLAS["lock"]:
        if _BLAS["controller"] is None:
            import threadpoolctl
            _BLAS["controller"] = threadpoolctl.ThreadpoolController()
        if _BLAS["depth"] == 0:
            _BLAS["limiter"] = _BLAS["controller"].limit(limits=1, user_api="blas")
        _BLAS["depth"] += 1
    try:
        yield
    finally:
        with _BLAS["lock"]:
            _BLAS["depth"] -= 1
            if _BLAS["depth"] == 0:
                _BLAS["limiter"].restore_original_limits()


def _spectrum(A: np.ndarray, vectors: bool) -> Spectrum:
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
    complex_schur = []

    def schur_of():
        """The complex Schur form of ``Ab``, computed once, when a cluster needs it."""
        if not complex_schur:
            complex_schur.append(_complex_schur(Ab))
        return complex_schur[0]

    radius, label = _radii(schur_of, lam, xr, yl, kappa, TOL_FACTOR * _EPS * norm,
                           BACKWARD_ERROR * _EPS * norm)
    comp = _unions(lam, radius)
    kind = _kinds(lam, radius, comp)
    kind = _neutral_only_at_zero_mean(schur_of, lam, comp, kind, TOL_FACTOR * _EPS * norm)
    if n > MAX_GROUPED and np.all(label == label[0]):
        # no cluster could be isolated: the bound is Henrici's for the whole
        # matrix, loose enough to hold 0 for all; undecided, never neutral
        kind[kind == "origin"] = "axis"
    order = np.lexsort((lam.imag, lam.real))
    right = left = None
    if vectors:
        Tinv = T.T.copy()
        nz = Tinv != 0.0
        Tinv[nz] = 1.0 / Tinv[nz]
        right = (T @ xr)[:, order]               # eigenvectors of A: x = T xb
        left = (Tinv.T @ yl)[:, order]           # y^H = yb^H T^-1
    return Spectrum(lam[order], radius[order], kappa[order], kind[order], norm, right, left)
