"""Frequency response of state-space systems, exact and fast.

The engine evaluates

    G(jw) = C (jw I - A)^-1 B + D

for every frequency of a grid, for any real state-space model: defective
(rigid-body double integrators), with repeated eigenvalues (identical
actuators in parallel), lightly damped (slosh and flex modes) or unstable.

Algorithm (see ``docs/analysis.md``):

0. Balancing (LAPACK ``dgebal``: permutation and powers-of-two scaling, an
   exact similarity); Flixan models often have |A| ~ 1e7 unbalanced.
1. Real Schur form ``A = Q T Q^T`` (backward stable, orthogonal).
2. Block diagonalization in the manner of Bavely and Stewart (1979): the
   Schur form is split, eigenvalue cluster by eigenvalue cluster, by solving
   ``T11 X - X T22 = -T12``; a split is refused when ``max|X|`` exceeds
   :data:`SPLIT_BOUND` and the cluster then grows by the nearest remaining
   eigenvalue.  Close or defective eigenvalues (Jordan blocks of rigid-body
   integrators, coupled identical actuators) stay together in one small
   block.  The transformation and its inverse are carried along.
3. Extended-precision refinement (one Newton step of the block
   diagonalization, :meth:`FrequencyEvaluator._refine_all`): every block is
   replaced by its two-sided Rayleigh quotient ``(U V)^-1 U A V`` and the
   residues ``C V``, ``U B`` are corrected for the remaining coupling, all
   products in extended precision (error-free BLAS splitting), so the
   residues are right to ~eps where the modal sum cancels (transmission
   zeros, high relative degree at high frequency).
4. Modal evaluation, per chunk of frequencies: real poles and complex pairs
   in real arithmetic (a few element-wise passes and ONE matrix product each
   with the residues), clusters by their Laurent series
   ``sum_j C N^j B / (s - mu)^(j+1)`` (exact for Jordan blocks, as one more
   matrix product), or where that series does not converge fast: small
   clusters (<= :data:`SMALL_CLUSTER`, e.g. the rigid-body cluster) by the
   closed-form entries of their triangular resolvent and one complex
   product with the rank-one residues, larger ones by vectorized back
   substitution.  Cost linear in the number of frequencies, memory bounded
   by the chunk size; single-threaded (a 2-thread pool was slower on 2
   cores next to the threaded BLAS), and with ONE BLAS thread during
   set-up and evaluation (``one_blas_thread``, with threadpoolctl: the
   products are too small for BLAS threads to pay; the previous count is
   restored).
5. Accuracy check on every call against a dense solve refined in long
   double at ~8 frequencies, tolerance :data:`CHECK_TOL`;
   when it fails, the whole grid is recomputed with the backward-stable
   fallback (complex Schur form, a triangular solve per frequency).
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
import os
import threading

import numpy as np
import scipy.linalg
from scipy.linalg import lapack
from threadpoolctl import ThreadpoolController

from ..errors import FlixpyError
from ..spectrum import balance

__all__ = ["default_grid", "freq_response", "system_freq_response",
           "FrequencyEvaluator", "FreqInfo", "SPLIT_BOUND", "CHECK_TOL", "one_blas_thread"]

#: Largest accepted ``max|X|`` of a Sylvester solution when splitting a
#: cluster off the Schur form (Bavely-Stewart bound).
SPLIT_BOUND = 1.0e3
#: Clusters larger than this are solved per frequency with LAPACK instead of
#: vectorized back substitution; a cluster never grows beyond
#: :data:`MAX_CLUSTER` eigenvalues by splitting (the rest stays one block,
#: as does the whole matrix in the Schur fallback).  The same back
#: substitution either way; vectorized over the frequencies it costs fewer
#: Python calls up to this size with one BLAS thread (the 91-state Schur
#: fallback of the T20 roll loop, 46 405 frequencies: 0.36 s against 0.82 s
#: per frequency; the solutions agree to 6e-12).
VECTOR_CLUSTER = 128
MAX_CLUSTER = 48
#: Clusters up to this size are evaluated by their resolvent in closed form
#: (see ``_add_small_triangular``): one complex product with the residues.
SMALL_CLUSTER = 6
#: Target number of complex elements of one chunk of work (memory bound);
#: with single-threaded BLAS (see ``one_blas_thread``) larger chunks pay
#: (T82: evaluation 33 ms at 40 000, 26 ms at 120 000).
CHUNK_ELEMENTS = 120_000
#: Laurent series of a cluster: used when radius < LAURENT_RATIO * distance
#: to the grid, with at most LAURENT_MAX_TERMS terms, truncated when the
#: bound of every further computed term is below LAURENT_TOL * largest term.
LAURENT_RATIO = 0.25
LAURENT_MAX_TERMS = 48
LAURENT_TOL = 1e-18
#: A block is refined in extended precision (see ``FrequencyEvaluator._refine``)
#: when ``eps |A| |U| |V| > REFINE_TOL * min |Re l|`` over its eigenvalues.
REFINE_TOL = 1e-12
#: Largest relative deviation ``|G - G_ref|_F / |G_ref|_F`` accepted by the
#: built-in check (reference: dense LU solve refined in long double).
CHECK_TOL = 1e-9

_HAVE_LONG = np.finfo(np.longdouble).eps < 1e-18      # x86-64 80-bit long double

#: Worker threads for the evaluation chunks: 1.  (A 2-thread pool was
#: slower on 2 cores: BLAS threads and lock contention ate the gain.)
THREADS = 1

_EPS = np.finfo(float).eps


def _split(trsyl, T, i, j):
    """Sylvester solution X of ``T11 X - X T22 = -T12`` that decouples the
    leading block ``T[i:j, i:j]`` from ``T[j:, j:]`` (Bavely-Stewart), or
    None when LAPACK fails or ``max|X|`` exceeds :data:`SPLIT_BOUND` (an
    ill-conditioned split).  ``trsyl`` is ``lapack.dtrsyl`` (real Schur form)
    or ``lapack.ztrsyl`` (complex)."""
    X, scale, info = trsyl(T[i:j, i:j], T[j:, j:], -T[i:j, j:], isgn=-1)
    if info < 0 or not scale > 0:
        return None
    X = X / scale
    xmax = np.max(np.abs(X)) if X.size else 0.0
    return X if np.isfinite(xmax) and xmax <= SPLIT_BOUND else None


# ---------------------------------------------------------------------------
# BLAS threads.  Every product here is small (n ~ 100, a few columns or a
# chunk of a few hundred rows): a threaded OpenBLAS spends more on waking and
# synchronizing its threads than on the arithmetic (T82 on 2 cores: 29 ms of
# _dot_ext, 19 ms of LU solves vs 5 ms and 0.6 ms single-threaded; total
# ~110 ms vs ~65 ms).  The engine therefore runs with one BLAS thread,
# restoring the previous count afterwards, through threadpoolctl (any BLAS
# that numpy and scipy load: OpenBLAS, MKL, BLIS).
_BLAS_LOCK = threading.Lock()
_BLAS_STATE = {"controller": None, "depth": 0, "limiter": None}


@contextmanager
def one_blas_thread():
    """Run the block with one BLAS thread (re-entrant, thread-safe): the
    engine's own calls do; a caller making many small evaluations enters it
    once around them, so the inner ones cost a counter."""
    if os.environ.get("FLIXPY_BLAS_THREADS") == "keep":
        yield
        return
    with _BLAS_LOCK:
        if _BLAS_STATE["depth"] == 0:
            if _BLAS_STATE["controller"] is None:      # after numpy and scipy have loaded their BLAS
                _BLAS_STATE["controller"] = ThreadpoolController()
            _BLAS_STATE["limiter"] = _BLAS_STATE["controller"].limit(limits=1, user_api="blas")
        _BLAS_STATE["depth"] += 1
    try:
        yield
    finally:
        with _BLAS_LOCK:
            _BLAS_STATE["depth"] -= 1
            if _BLAS_STATE["depth"] == 0:
                _BLAS_STATE["limiter"].restore_original_limits()
                _BLAS_STATE["limiter"] = None


def default_grid() -> np.ndarray:
    """The seed's frequency grid: ``logspace(-3, 3, 44000)`` rad/s.

    Returns
    -------
    ndarray
        44 000 logarithmically spaced frequencies from 1e-3 to 1e3 rad/s.
    """
    return np.logspace(-3.0, 3.0, 44000)


@dataclass
class FreqInfo:
    """How a frequency response was computed and how accurate it is.

    Attributes
    ----------
    method : str
        ``"block-diagonal"`` (fast path), ``"schur"`` (fallback) or
        ``"static"`` (no states).
    clusters : list of int
        Sizes of the diagonal blocks used.
    check_points : int
        Number of frequencies compared against a dense solve.
    check_error : float
        Largest relative deviation ``|G - G_dense|_F / |G_dense|_F`` found at
        the check points.
    check_tolerance : float
        Deviation accepted at the worst check point.
    fallback : bool
        True when the fast path failed its check and the fallback was used.
    """

    method: str = ""
    clusters: list = field(default_factory=list)
    check_points: int = 0
    check_error: float = 0.0
    check_tolerance: float = 0.0
    fallback: bool = False


def _as_real(name, value):
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim != 2:
        raise FlixpyError(f"{name} must be a 2-D matrix, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise FlixpyError(f"{name} contains NaN or infinite values")
    return arr


def _check_omega(omega) -> np.ndarray:
    w = np.asarray(omega, dtype=float)
    if w.ndim == 0:
        w = w.reshape(1)
    if w.ndim != 1:
        raise FlixpyError(f"frequencies must be a 1-D array, got shape {w.shape}")
    bad = ~np.isfinite(w)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        raise FlixpyError(f"frequency {i + 1} of {w.size} is {w[i]!r}; "
                          "frequencies must be finite numbers in rad/s")
    return w


class FrequencyEvaluator:
    """Precomputed frequency-response evaluator of one state-space model.

    The balancing, Schur form, block diagonalization and the modal
    (partial-fraction) data are computed once; each call then costs
    O(n p m) per frequency, essentially one matrix product.

    Parameters
    ----------
    A, B, C, D : array_like
        Real state-space matrices, shapes (n, n), (n, m), (p, n), (p, m).

    Examples
    --------
    >>> ev = FrequencyEvaluator([[0, 1], [0, 0]], [[0], [1]], [[1, 0]], [[0]])
    >>> complex(ev([2.0])[0, 0, 0])
    (-0.25+0j)
    """

    def __init__(self, A, B, C, D):
        with one_blas_thread():
            self._setup(A, B, C, D)

    def _setup(self, A, B, C, D):
        D = _as_real("D", D)
        p, m = D.shape
        A = np.asarray(A, dtype=float)
        n = A.shape[0] if A.ndim == 2 else int(round(np.sqrt(A.size)))
        A = _as_real("A", A.reshape(n, n)) if n else np.zeros((0, 0))
        try:
            B = _as_real("B", np.asarray(B, dtype=float).reshape(n, m))
            C = _as_real("C", np.asarray(C, dtype=float).reshape(p, n))
        except FlixpyError:
            raise
        except ValueError:
            raise FlixpyError(f"inconsistent shapes: A {np.shape(A)}, B {np.shape(B)}, "
                              f"C {np.shape(C)}, D {D.shape}") from None
        self.A, self.B, self.C, self.D = A, B, C, D
        self.n, self.m, self.p = n, B.shape[1], C.shape[0]
        self.info = FreqInfo()
        if n == 0:
            self.normA = 0.0
            self.info.method = "static"
            self.poles = np.zeros(0, complex)
            return
        # exact similarity: permutation and powers-of-two scaling (LAPACK dgebal)
        Ab, Tb = balance(A)
        Tinv = Tb.T.copy()
        nz = Tinv != 0.0
        Tinv[nz] = 1.0 / Tinv[nz]
        self._Ab, self._Bb, self._Cb = Ab, Tinv @ B, C @ Tb
        self.normA = float(np.linalg.norm(Ab, 1))
        T, Q = scipy.linalg.schur(Ab, output="real")
        self._T_schur, self._Q_schur = T, Q
        self._B_schur = Q.T @ self._Bb
        self._C_schur = self._Cb @ Q
        # block diagonalize, carrying the transformation S (C S) and its
        # inverse (S^-1 B) along: Baug = S^-1 [B, I], Caug = [C; I] S
        Baug = np.hstack([self._B_schur, Q.T])
        Caug = np.vstack([self._C_schur, Q])
        blocks = self._block_diagonalize(T.copy(), Baug, Caug)
        blocks = self._refine_all(blocks) if _HAVE_LONG else self._refine(blocks)
        self.poles = np.concatenate([np.linalg.eigvals(Tk) for Tk, _, _, _ in blocks])
        self.info.method = "block-diagonal"
        self.info.clusters = [blk[0].shape[0] for blk in blocks]
        self._prepare(blocks)

    # ------------------------------------------------------------------
    # set-up
    @staticmethod
    def _block_diagonalize(T, Bs, Cs):
        """Split the real Schur form into well-conditioned clusters.

        Bavely-Stewart: the leading cluster ``T[i:j, i:j]`` is decoupled
        from the trailing part by ``Y = [[I, X], [0, I]]`` with
        ``T11 X - X T22 = -T12``; when ``max|X| > SPLIT_BOUND`` the diagonal
        block of the trailing part nearest in eigenvalue is moved next to
        the cluster (``dtrexc``) and joins it.

        Returns a list of ``(Tk, Bk, Ck)``, ``Tk`` real quasi-triangular.
        """
        n = T.shape[0]
        blocks = []
        i = 0
        while i < n:
            j = i + _bsize(T, i)
            while j < n:
                if j - i >= MAX_CLUSTER:
                    j = n          # stop splitting: the rest is one block
                    break
                X = _split(lapack.dtrsyl, T, i, j)
                if X is not None:
                    # Y = [[I, X], [0, I]]:  Y^-1 T Y = diag(T11, T22)
                    Bs[i:j] -= X @ Bs[j:]
                    Cs[:, j:] += Cs[:, i:j] @ X
                    T[i:j, j:] = 0.0
                    break
                # bring the nearest remaining diagonal block next to the cluster
                mine = np.linalg.eigvals(T[i:j, i:j])
                rest = _diag_eigs(T[j:, j:])
                dist = np.min(np.abs(rest[:, None] - mine[None, :]), axis=1)
                k = int(np.argmin(dist))
                if k > 0 and T[j + k, j + k - 1] != 0.0:
                    k -= 1                 # second row of a 2x2 block
                if k > 0:
                    t22, q, info = lapack.dtrexc(T[j:, j:], np.eye(n - j), k + 1, 1)
                    if info != 0:
                        j = n
                        break
                    T[j:, j:] = np.triu(t22, -1)
                    # q differs from I only in its leading r x r part
                    r = min(n - j, k + 3)
                    q = q[:r, :r]
                    e = j + r
                    T[i:j, j:e] = T[i:j, j:e] @ q
                    Bs[j:e] = q.T @ Bs[j:e]
                    Cs[:, j:e] = Cs[:, j:e] @ q
                j += _bsize(T, j)
            blocks.append((T[i:j, i:j].copy(), Bs[i:j].copy(), Cs[:, i:j].copy()))
            i = j
        return blocks

    def _refine(self, blocks):
        """Two-sided Rayleigh quotients of the blocks in extended precision.

        For a block, ``V`` (n x k, from ``Caug``) and ``U`` (k x n, from
        ``Baug``) span its right and left invariant subspaces (``U V = I``
        to working precision).  The block matrix ``(U V)^-1 U A V``
        computed in long double is accurate to second order in the subspace
        errors, so its poles (rigid-body double integrators near s = 0,
        lightly damped modes) are no longer perturbed by ``eps |A|``, which
        the response near them would amplify by ``1/|jw - l|``.  Only blocks
        whose estimated pole error ``eps |A| |U| |V|`` exceeds
        ``REFINE_TOL`` times their distance to the imaginary axis are
        refined (one long-double product ``A [V_1 ... V_r]`` in all).

        Returns a list of ``(Tk', Bk, Ck, original Tk)``.
        """
        p, m = self.p, self.m
        out, sel = [], []
        for Tk, Baug, Caug in blocks:
            U, V = Baug[:, m:], Caug[p:]
            item = [Tk, Baug[:, :m], Caug[:p], Tk]
            out.append(item)
            dist = float(np.min(np.abs(np.linalg.eigvals(Tk).real)))
            kappa = np.linalg.norm(U) * np.linalg.norm(V)
            if _HAVE_LONG and _EPS * self.normA * kappa > REFINE_TOL * dist:
                sel.append((item, U, V))
        self.info_refined = len(sel)
        if not sel:
            return out
        Vall = np.hstack([V for _, _, V in sel]).astype(np.longdouble)
        AV = self._Ab.astype(np.longdouble) @ Vall
        c = 0
        for item, U, V in sel:
            k = V.shape[1]
            Ul = U.astype(np.longdouble)
            UAV = Ul @ AV[:, c:c + k]
            E = Ul @ Vall[:, c:c + k] - np.eye(k, dtype=np.longdouble)   # U V - I
            c += k
            Tn = np.asarray(UAV - E @ UAV + E @ (E @ UAV), dtype=float)  # (UV)^-1 UAV
            if np.all(np.isfinite(Tn)):
                item[0] = Tn
                item[1] = item[1] - np.asarray(E, dtype=float) @ item[1]
        return out

    def _refine_all(self, blocks):
        """One Newton step of the block diagonalization in extended precision.

        ``V = [V_1 ... V_r]`` (from ``Caug``) and ``U`` (from ``Baug``) are
        the computed transformation and its inverse; they are exact only to
        ``eps |A| kappa``, and those residue errors are what a modal sum
        amplifies where the response cancels (``|G| << sum |R_k/(s - l_k)|``:
        transmission zeros, high relative degree at high frequency).  Here,
        in long double, ``A' = (UV)^-1 U A V`` (to second order), its
        diagonal blocks become the new blocks (two-sided Rayleigh
        quotients) and its off-diagonal coupling ``E`` (~ eps kappa |A|) is
        removed to first order by ``V <- V (I + X)``,
        ``U <- (I - X) (UV)^-1 U`` with the block Sylvester equations
        ``L_i X_ij - X_ij L_j = -E_ij`` (solved in double: ``X`` is tiny and
        only needs a few correct digits).  The residues ``C V`` and ``U B``
        are formed in long double, so they are correct to ~eps.

        Returns a list of ``(Tk', Bk, Ck, original Tk)``.
        """
        p, m, n = self.p, self.m, self.n
        LD = np.longdouble
        sizes = [Tk.shape[0] for Tk, _, _ in blocks]
        off = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
        U = np.vstack([Ba[:, m:] for _, Ba, _ in blocks])
        V = np.hstack([Ca[p:] for _, _, Ca in blocks])
        # only U A V, U V, U B and C V need the extra precision (they cancel):
        # error-free splitting into BLAS products (see _dot_ext); products
        # with the small F = U V - I are done in double
        AV = _dot_ext(self._Ab, V)
        AVh = np.asarray(AV, dtype=float)
        AVl = np.asarray(AV - AVh, dtype=float)
        KF = _dot_ext(U, np.hstack([AVh, V, self._Bb]))
        K, F, UB = KF[:, :n], KF[:, n:2 * n], KF[:, 2 * n:]
        K += _dot_ext(U, AVl, 2)
        F[np.diag_indices(n)] -= 1
        CV = _dot_ext(self._Cb, V)
        Fd = np.asarray(F, dtype=float)
        Ap = K - (Fd @ np.asarray(K, dtype=float)).astype(LD)   # (UV)^-1 U A V, 1st order
        UBd = np.asarray(UB, dtype=float)
        WUB = UB - (Fd @ UBd - Fd @ (Fd @ UBd)).astype(LD)
        # block diagonal part -> new blocks; the rest is the coupling E
        Td = [np.asarray(Ap[a:b, a:b], dtype=float) for a, b in zip(off[:-1], off[1:])]
        E = np.asarray(Ap, dtype=float)
        bid = np.repeat(np.arange(len(sizes)), sizes)
        E[bid[:, None] == bid[None, :]] = 0.0
        out = [[Tk, Bk, Ck, blk[0]] for Tk, Bk, Ck, blk in
               zip(Td, np.split(np.asarray(WUB, dtype=float), off[1:-1], axis=0),
                   np.split(np.asarray(CV, dtype=float), off[1:-1], axis=1), blocks)]
        if not np.all(np.isfinite(E)) or not np.any(E):
            self.info_refined = len(blocks)
            return [tuple(o) for o in out]
        # complex eigenbasis of the 1x1 / 2x2 blocks; clusters kept as they are
        P = np.zeros((n, n), complex)
        Pinv = np.zeros((n, n), complex)
        lam = np.zeros(n, complex)
        simple = np.zeros(n, bool)
        clusters = []
        for k, (a, b) in enumerate(zip(off[:-1], off[1:])):
            Tk, T0 = Td[k], blocks[k][0]
            if b - a == 1:
                P[a, a] = Pinv[a, a] = 1.0
                lam[a] = Tk[0, 0]
                simple[a] = True
            elif b - a == 2 and T0[1, 0] != 0.0:
                l, Pk = np.linalg.eig(Tk)
                P[a:b, a:b], Pinv[a:b, a:b] = Pk, np.linalg.inv(Pk)
                lam[a:b] = l
                simple[a:b] = True
            else:
                P[a:b, a:b] = Pinv[a:b, a:b] = np.eye(b - a)
                clusters.append((a, b, Tk.astype(complex)))
        Ec = Pinv @ E @ P
        X = np.zeros((n, n), complex)
        si = np.flatnonzero(simple)
        with np.errstate(divide="ignore", invalid="ignore"):
            den = lam[si, None] - lam[None, si]
            Xs = -Ec[np.ix_(si, si)] / den
        Xs[bid[si][:, None] == bid[si][None, :]] = 0.0
        X[np.ix_(si, si)] = Xs
        for a, b, L in clusters:
            k = b - a
            if si.size:
                I = np.eye(k)
                # columns: (L - l_j) x_j = -E[c, j];  rows: x_i (l_i - L) = -E[i, c]
                Mc = L[None] - lam[si, None, None] * I
                X[a:b, si] = _solve_batch(Mc, -Ec[a:b, si].T).T
                Mr = np.swapaxes(lam[si, None, None] * I - L[None], 1, 2)
                X[si, a:b] = _solve_batch(Mr, -Ec[si, a:b])
            for a2, b2, L2 in clusters:
                if a2 != a:
                    try:
                        X[a:b, a2:b2] = scipy.linalg.solve_sylvester(L, -L2, -Ec[a:b, a2:b2])
                    except (np.linalg.LinAlgError, ValueError):
                        pass
        # (nearly) equal eigenvalues in different blocks (identical actuators
        # split apart): that coupling cannot be removed by a small similarity
        X[~np.isfinite(X) | (np.abs(X) > 1e-6)] = 0.0
        Xr = (P @ X @ Pinv).real
        if not np.all(np.isfinite(Xr)) or np.max(np.abs(Xr)) > 1e-3:
            # no safe correction: keep the (long-double) residues as they are
            self.info_refined = len(blocks)
            return [tuple(o) for o in out]
        CV2 = CV + CV @ Xr.astype(LD)
        UB2 = WUB - Xr.astype(LD) @ WUB
        Cn = np.asarray(CV2, dtype=float)
        Bn = np.asarray(UB2, dtype=float)
        self.info_refined = len(blocks)
        return [(Td[k], Bn[a:b], Cn[:, a:b], blocks[k][0])
                for k, (a, b) in enumerate(zip(off[:-1], off[1:]))]

    def _prepare(self, blocks):
        """Modal data: residues of the simple poles, Laurent data of clusters.

        * 1x1 blocks: real pole ``l`` and residue ``W = c b^T``;
        * 2x2 blocks (a complex pair): ``(N0 + s N1) / (s^2 + d1 s + d0)``;
        * larger blocks: complex Schur form of the block, split once more
          (complex Bavely-Stewart, e.g. the ``l`` copies from the
          ``conj(l)`` copies of a repeated pair) into clusters, each kept
          as a small triangular matrix (see :class:`_Cluster`).
        """
        p, m = self.p, self.m
        real_l, real_W = [], []
        d0, d1, N0, N1 = [], [], [], []
        clusters = []
        for Tk, Bk, Ck, T0 in blocks:
            k = Tk.shape[0]
            if k == 1:
                real_l.append(Tk[0, 0])
                real_W.append(np.outer(Ck[:, 0], Bk[0]).ravel())
            elif k == 2 and T0[1, 0] != 0.0:
                (a, b), (c, d) = Tk
                d0.append(a * d - b * c)
                d1.append(-(a + d))
                N1.append((Ck @ Bk).ravel())
                N0.append((Ck @ np.array([[-d, b], [c, -a]]) @ Bk).ravel())
            else:
                Tc, Z = scipy.linalg.schur(Tk, output="complex")
                Tc = np.triu(Tc)
                for Ts, Bs, Cs in _split_complex(Tc, Z.conj().T @ Bk, Ck @ Z):
                    clusters.append(_Cluster(Ts, Bs, Cs))
        pm = p * m
        self._real_l = np.array(real_l, dtype=float)
        self._real_W = np.array(real_W, dtype=float).reshape(-1, pm)
        self._real_l2 = self._real_l ** 2
        self._d0 = np.array(d0, dtype=float)
        self._d1 = np.array(d1, dtype=float)
        self._N01 = np.hstack([np.array(N0, dtype=float).reshape(-1, pm),
                               np.array(N1, dtype=float).reshape(-1, pm)])
        self._clusters = clusters

    # ------------------------------------------------------------------
    # evaluation
    def __call__(self, omega, check: bool = True) -> np.ndarray:
        """Frequency response at ``omega`` (rad/s).

        Parameters
        ----------
        omega : array_like
            1-D array of frequencies in rad/s (any sign).
        check : bool, optional
            Compare with a dense solve at a few points and fall back to the
            Schur triangular solve when the comparison fails (default True).

        Returns
        -------
        ndarray, shape (len(omega), p, m), complex

        Raises
        ------
        FlixpyError
            If ``omega`` holds NaN or infinity, or a frequency is a pole of
            the system (the response is infinite there).
        """
        with one_blas_thread():
            return self._response(omega, check)

    def _response(self, omega, check):
        w = _check_omega(omega)
        N = w.size
        if self.n == 0 or N == 0:
            return np.broadcast_to(self.D.astype(complex), (N, self.p, self.m)).copy()
        self._check_poles(w)
        G = self._evaluate(w)
        if check and N:
            err, tol, npts = self._accuracy(w, G)
            self.info.check_points, self.info.check_error = npts, err
            self.info.check_tolerance = tol
            self.info.fallback = False
            self.info.method = "block-diagonal"
            if not err <= tol:
                G = self._evaluate_schur(w)
                err2, tol2, _ = self._accuracy(w, G)
                self.info.fallback = True
                self.info.method = "schur"
                self.info.check_error, self.info.check_tolerance = err2, tol2
        if not np.all(np.isfinite(G)):
            bad = int(np.flatnonzero(~np.isfinite(G).all(axis=(1, 2)))[0])
            raise FlixpyError(f"the frequency response is infinite at "
                              f"{w[bad]:.9g} rad/s (a pole of the system)")
        return G

    def _check_poles(self, w):
        """Raise when a frequency coincides with a pole to working precision."""
        lam = self.poles
        near = lam[np.abs(lam.real) <= 8 * _EPS * max(self.normA, 1e-300)]
        if near.size == 0:
            return
        s = 1j * w
        scale = 8 * _EPS * np.maximum(np.abs(w)[:, None], self.normA)
        hit = np.abs(s[:, None] - near[None, :]) <= scale
        if hit.any():
            i, k = np.argwhere(hit)[0]
            raise FlixpyError(
                f"frequency {w[i]:.9g} rad/s is at a pole of the system "
                f"(eigenvalue {near[k].real:.3g}{near[k].imag:+.9g}j): "
                "the response is infinite there")

    def _evaluate(self, w):
        """Modal evaluation, chunked over the frequencies.

        Per chunk: the real simple poles and the complex pairs in real
        arithmetic (a few element-wise passes over a (chunk x poles) array
        and real matrix products with the residues), the clusters whose
        Laurent series converges on the whole grid as one complex matrix
        product of the powers ``1/(jw - mu)^(j+1)`` with the moments
        ``C N^j B``, the remaining clusters by vectorized back substitution.
        """
        N, p, m = w.size, self.p, self.m
        pm = p * m
        G = np.empty((N, pm), dtype=complex)
        laurent, tri = self._plan(w)
        small = [cl for cl in tri if cl.k <= SMALL_CLUSTER]
        tri = [cl for cl in tri if cl.k > SMALL_CLUSTER]
        width = (self._real_l.size + 2 * self._d0.size + laurent[2]
                 + sum(cl.small_W.shape[0] for cl in small))
        chunk = int(max(64, min(N, CHUNK_ELEMENTS // max(width, 1))))
        # single thread: on 2 cores the pool only added lock contention
        # with the (threaded) BLAS, see benchmarks/README.md
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            for start in range(0, N, chunk):
                stop = min(N, start + chunk)
                self._chunk(w[start:stop], laurent, G[start:stop], small)
        G = G.reshape(N, p, m)
        for cl in tri:
            cl.add_triangular(G, w)
        return G

    def _plan(self, w):
        """Which clusters are summed by their Laurent series on this grid."""
        mus, Js, Ms, tri = [], [], [], []
        for cl in self._clusters:
            J = cl.laurent_terms(w)
            if J is None:
                tri.append(cl)
            else:
                mus.append(cl.mu)
                Js.append(J)
                Ms.append(cl.moments[:J])
        if not mus:
            return (np.zeros(0, complex), 0, 0, None), tri
        Jmax = max(Js)
        M = np.zeros((len(mus), Jmax, self.p * self.m), dtype=complex)
        for i, Mi in enumerate(Ms):
            M[i, :Mi.shape[0]] = Mi
        return (np.array(mus), Jmax, len(mus) * Jmax, M.reshape(-1, self.p * self.m)), tri

    def _chunk(self, wc, laurent, out, small=()):
        """Response of the simple poles and Laurent clusters into ``out`` (Nc, p*m)."""
        pm = self.p * self.m
        Nc = wc.size
        col = wc[:, None]
        x = col * col
        gr = np.empty((Nc, pm))
        gr[:] = self.D.ravel()
        gi = np.zeros((Nc, pm))
        nr, npair = self._real_l.size, self._d0.size
        if nr:
            # sum W / (jw - l) = sum W (-l - jw) / (l^2 + w^2):  one product
            # of [q; q l] with W, q = 1 / (l^2 + w^2)
            Q = np.empty((2, Nc, nr))
            np.add(self._real_l2, x, out=Q[0])
            np.reciprocal(Q[0], out=Q[0])
            np.multiply(Q[0], self._real_l, out=Q[1])
            U = Q.reshape(2 * Nc, nr) @ self._real_W
            gi -= col * U[:Nc]
            gr -= U[Nc:]
        if npair:
            # (N0 + jw N1) / ((d0 - w^2) + j d1 w):  one product of
            # [Re 1/den; -Im 1/den] with [N0, N1]
            RI = np.empty((2, Nc, npair))
            re, im = RI[0], RI[1]
            np.subtract(self._d0, x, out=re)
            np.multiply(self._d1, col, out=im)
            den = re * re
            den += im * im
            np.reciprocal(den, out=den)
            re *= den
            im *= den
            PR = RI.reshape(2 * Nc, npair) @ self._N01
            P, R = PR[:Nc], PR[Nc:]
            gr += P[:, :pm]
            gr += col * R[:, pm:]
            gi += col * P[:, pm:]
            gi -= R[:, :pm]
        out.real = gr
        out.imag = gi
        for cl in small:
            out += _small_resolvent(cl.T, 1j * wc).T @ cl.small_W
        mus, J, width, M = laurent
        if width:
            z = 1.0 / (1j * col - mus)                        # (Nc, clusters)
            Z = np.cumprod(np.broadcast_to(z[:, :, None], (Nc, mus.size, J)), axis=2)
            out += Z.reshape(Nc, width) @ M

    def _evaluate_schur(self, w):
        """Fallback: complex Schur form, one triangular solve per frequency."""
        T, Z = scipy.linalg.rsf2csf(self._T_schur, np.eye(self.n))
        G = np.empty((w.size, self.p, self.m), dtype=complex)
        G[:] = self.D
        _add_triangular(G, np.triu(T), Z.conj().T @ self._B_schur,
                        self._C_schur @ Z, w)
        return G

    def _accuracy(self, w, G, npoints: int = 8):
        """Compare G with an accurate dense solve at a few well-chosen points.

        Points: 4 spread over the grid, the 2 largest and the 2 smallest
        ``|G|`` (a transmission zero or a high-frequency roll-off is where a
        modal sum cancels), the 2 most lightly damped resonances.  The
        reference is an LU solve of ``(jwI - A) X = B`` with two steps of
        iterative refinement, the residual computed in long double, so it is
        good to far below :data:`CHECK_TOL` even where ``cond(jwI - A)`` is
        ~1e9; the tolerance is :data:`CHECK_TOL` relative, with no allowance
        for cancellation in ``C X``.
        """
        N = w.size
        pick = set(np.linspace(0, N - 1, min(N, 4)).round().astype(int).tolist())
        mag = np.linalg.norm(G.reshape(N, -1), axis=1)
        finite = np.isfinite(mag)
        if finite.any():
            order = np.argsort(np.where(finite, mag, -1.0))[::-1]
            pick.update(order[:2].tolist())
            small = order[finite[order]][-2:]
            pick.update(small.tolist())
        light = self.poles[(np.abs(self.poles.imag) > 0)
                           & (np.abs(self.poles.real) < 0.05 * np.abs(self.poles))]
        if light.size:
            light = light[np.argsort(np.abs(light.real) / np.abs(light))][:npoints]
            for lam in light[:2]:
                pick.add(int(np.argmin(np.abs(w - lam.imag))))
        worst_ratio, err, tol_worst = -1.0, 0.0, CHECK_TOL
        A, B, C = self._Ab, self._Bb, self._Cb           # exact similarity of A, B, C
        I = np.eye(self.n)
        ext = np.longdouble if _HAVE_LONG else float
        pts, lus, Xs = [], [], []
        for i in sorted(pick):
            try:
                lu = scipy.linalg.lu_factor(1j * w[i] * I - A, check_finite=False)
                X = scipy.linalg.lu_solve(lu, B, check_finite=False)
            except (np.linalg.LinAlgError, ValueError):
                continue
            if np.all(np.isfinite(X)):
                pts.append(i)
                lus.append(lu)
                Xs.append((X.real.astype(ext), X.imag.astype(ext)))
        m = self.m
        for _ in range(2):
            # residual B - (jwI - A) X of all points, A X by one error-free product
            if not pts:
                break
            hi = np.hstack([np.asarray(x, dtype=float) for X in Xs for x in X])
            lo = np.hstack([np.asarray(x - np.asarray(x, dtype=float), dtype=float)
                            for X in Xs for x in X])
            AX = _dot_ext(A, hi) + _dot_ext(A, lo, 2)
            for q, (i, lu) in enumerate(zip(pts, lus)):
                Xr, Xi = Xs[q]
                AXr, AXi = AX[:, 2 * q * m:(2 * q + 1) * m], AX[:, (2 * q + 1) * m:(2 * q + 2) * m]
                wl = ext(w[i])
                Rr = B - (-wl * Xi - AXr)
                Ri = -(wl * Xr - AXi)
                dX = scipy.linalg.lu_solve(lu, np.asarray(Rr, dtype=float)
                                           + 1j * np.asarray(Ri, dtype=float), check_finite=False)
                Xs[q] = (Xr + dX.real.astype(ext), Xi + dX.imag.astype(ext))
        for q, i in enumerate(pts):
            Xr, Xi = Xs[q]
            Gd = (np.asarray(C.astype(ext) @ Xr, dtype=float)
                  + 1j * np.asarray(C.astype(ext) @ Xi, dtype=float) + self.D)
            ref = np.linalg.norm(Gd)
            if not np.isfinite(ref) or ref == 0.0:
                continue
            e = np.linalg.norm(G[i] - Gd) / ref
            if not e <= worst_ratio * CHECK_TOL:
                worst_ratio, err = e / CHECK_TOL, e
        return err, tol_worst, len(pick)


class _Cluster:
    """A cluster of close or defective eigenvalues: ``C (sI - T)^-1 B``.

    ``T`` is complex upper triangular with eigenvalues near the centre
    ``mu``.  With ``N = T - mu I`` the response is the Laurent series

        C (sI - T)^-1 B = sum_j  C N^j B / (s - mu)^(j+1),

    finite for a Jordan block (``N`` nilpotent: rigid-body double
    integrators) and fast converging for a cluster much smaller than its
    distance to the imaginary axis (repeated actuator eigenvalues).  Where
    it does not converge fast enough on the grid, back substitution on
    ``(sI - T)`` is used instead.
    """

    def __init__(self, T, B, C):
        self.T, self.B, self.C = T, B, C
        k = T.shape[0]
        self.k = k
        d = np.diag(T)
        self.mu = complex(np.mean(d))
        self.radius = float(np.max(np.abs(d - self.mu)))
        Nmat = T - self.mu * np.eye(k)
        P = B.astype(complex)
        moments, bounds = [], []
        normC = np.linalg.norm(C)
        for _ in range(LAURENT_MAX_TERMS + 1):
            moments.append((C @ P).ravel())
            bounds.append(normC * np.linalg.norm(P))
            P = Nmat @ P
        self.small_W = _small_residues(T, B, C) if k <= SMALL_CLUSTER else None
        self.moments = np.array(moments)
        self.bounds = np.array(bounds)           # |C| |N^j B| >= |C N^j B|
        self._cache = {}

    def laurent_terms(self, w):
        """Number of Laurent terms needed on grid ``w``, or None."""
        dist = float(np.min(np.abs(1j * w - self.mu)))
        if dist <= 0.0 or self.radius >= LAURENT_RATIO * dist:
            return None
        key = dist
        if key in self._cache:
            return self._cache[key]
        j = np.arange(self.bounds.size)
        # a zero bound times an overflowing power is NaN: no usable Laurent
        # series on this grid (the max below is then not finite)
        with np.errstate(over="ignore", divide="ignore", under="ignore", invalid="ignore"):
            t = self.bounds * np.exp(-(j + 1) * np.log(dist))
        lead = np.max(t)
        J = None
        if np.isfinite(lead) and lead > 0:
            small = t <= LAURENT_TOL * lead
            # first J from which every remaining computed term is negligible
            # and the terms decrease geometrically (ratio <= LAURENT_RATIO)
            for J0 in range(self.k, self.bounds.size - 2):
                if small[J0:].all():
                    J = J0
                    break
        elif lead == 0:
            J = 1
        self._cache[key] = J
        return J

    def add_triangular(self, G, w):
        _add_triangular(G, self.T, self.B, self.C, w)


def _split_complex(T, B, C):
    """Bavely-Stewart block diagonalization of a complex triangular matrix."""
    n = T.shape[0]
    T, B, C = T.copy(), B.astype(complex), C.astype(complex)
    out = []
    i = 0
    while i < n:
        j = i + 1
        while j < n:
            X = _split(lapack.ztrsyl, T, i, j)
            if X is not None:
                B[i:j] -= X @ B[j:]
                C[:, j:] += C[:, i:j] @ X
                T[i:j, j:] = 0.0
                break
            mine = np.diag(T)[i:j]
            rest = np.diag(T)[j:]
            k = int(np.argmin(np.min(np.abs(rest[:, None] - mine[None, :]), axis=1)))
            if k > 0:
                t22, q, info = lapack.ztrexc(T[j:, j:], np.eye(n - j, dtype=complex), k + 1, 1)
                if info != 0:
                    j = n
                    break
                T[j:, j:] = np.triu(t22)
                T[i:j, j:] = T[i:j, j:] @ q
                B[j:] = q.conj().T @ B[j:]
                C[:, j:] = C[:, j:] @ q
            j += 1
        out.append((T[i:j, i:j].copy(), B[i:j].copy(), C[:, i:j].copy()))
        i = j
    return out


def _add_triangular(G, Tk, Bk, Ck, w):
    """G += Ck (jwI - Tk)^-1 Bk for upper triangular complex Tk."""
    k, m = Bk.shape
    s_all = 1j * w
    if k <= SMALL_CLUSTER:
        _add_small_triangular(G, Tk, Bk, Ck, s_all)
        return
    if k <= VECTOR_CLUSTER:
        chunk = max(128, 65536 // (k * m))
        for start in range(0, w.size, chunk):
            s = s_all[start:start + chunk]
            X = _triangular_resolvent(Tk, Bk, s)          # (k, Nc, m)
            G[start:start + chunk] += np.einsum("pk,knm->npm", Ck, X)
        return
    M = np.empty((k, k), dtype=complex, order="F")
    negT = -Tk
    diag = np.arange(k)
    for idx, sv in enumerate(s_all):
        M[:] = negT
        M[diag, diag] += sv
        X, info = lapack.ztrtrs(M, Bk)
        if info != 0:
            X = np.full((k, m), np.inf, dtype=complex)
        G[idx] += Ck @ X


def _small_residues(Tk, Bk, Ck):
    """Rank-one residues ``Ck[:, i] Bk[j, :]`` (i <= j) of a small cluster, (P, p*m)."""
    k = Tk.shape[0]
    return np.array([np.outer(Ck[:, i], Bk[j]).ravel()
                     for i in range(k) for j in range(i, k)]).reshape(-1, Ck.shape[0] * Bk.shape[1])


def _small_resolvent(Tk, s):
    """Entries ``R_ij(s)``, i <= j, of ``(sI - Tk)^-1`` for small upper triangular Tk.

    ``R_ii = z_i = 1 / (s - t_ii)`` and ``R_ij = z_i sum_{i<l<=j} t_il R_lj``
    (back substitution on the identity, vectorized over the frequencies).
    Returns an array (k(k+1)/2, len(s)), rows ordered as
    :func:`_small_residues`.
    """
    k = Tk.shape[0]
    pos = {}
    for i in range(k):
        for j in range(i, k):
            pos[i, j] = len(pos)
    R = np.empty((len(pos), s.size), dtype=complex)
    for i in range(k - 1, -1, -1):
        zi = R[pos[i, i]]
        np.subtract(s, Tk[i, i], out=zi)
        np.reciprocal(zi, out=zi)
        for j in range(i + 1, k):
            acc = Tk[i, i + 1] * R[pos[i + 1, j]]
            for l in range(i + 2, j + 1):
                acc += Tk[i, l] * R[pos[l, j]]
            np.multiply(zi, acc, out=R[pos[i, j]])
    return R


def _add_small_triangular(G, Tk, Bk, Ck, s_all):
    """G += Ck (sI - Tk)^-1 Bk, small upper triangular Tk, in closed form:
    ``sum_{i<=j} R_ij(s) Ck[:, i] Bk[j, :]``, one complex matrix product."""
    N = s_all.size
    W = _small_residues(Tk, Bk, Ck)
    Gf = G.reshape(N, -1)
    chunk = 8192
    for start in range(0, N, chunk):
        R = _small_resolvent(Tk, s_all[start:start + chunk])
        Gf[start:start + chunk] += R.T @ W


def _slices(M, axis, beta, count):
    """Split ``M`` exactly into ``count`` slices of ``53 - beta`` bits each,
    relative to the largest entry of each row (axis=1) or column (axis=0)."""
    out = []
    R = M.copy()
    for _ in range(count):
        mu = np.max(np.abs(R), axis=axis, keepdims=True)
        pos = mu > 0
        tau = np.where(pos, 2.0 ** np.ceil(np.log2(np.where(pos, mu, 1.0))), 1.0)
        sigma = 0.75 * 2.0 ** beta * tau
        S = (R + sigma) - sigma
        out.append(S)
        R = R - S
    return out


def _dot_ext(X, Y, count=4):
    """``X @ Y`` of double matrices to ~1e-19 relative (of ``|X||Y|``), as long double.

    Ozaki's error-free splitting: each factor is cut into slices short
    enough that every slice product is exact in a double-precision BLAS
    GEMM; the slice products are summed in long double.  Dropped slices
    leave ~``2^-(count (53 - beta))`` relative, beta = (53 + log2 n) / 2.
    """
    X = np.asarray(X, dtype=float)
    Y = np.asarray(Y, dtype=float)
    ext = np.longdouble if _HAVE_LONG else float
    k = X.shape[1]
    acc = np.zeros((X.shape[0], Y.shape[1]), ext)
    if k == 0 or acc.size == 0:
        return acc
    beta = int(np.ceil((53 + np.log2(max(k, 2))) / 2))
    Xs = _slices(X, 1, beta, count)
    Ys = _slices(Y, 0, beta, count)
    for i in range(count):
        for j in range(count - i):
            acc += Xs[i] @ Ys[j]
    return acc


def _solve_batch(M, rhs):
    """Solve ``M[j] x_j = rhs[j]`` for every j; zero where ``M[j]`` is singular."""
    try:
        return np.linalg.solve(M, rhs[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        out = np.zeros(rhs.shape, complex)
        for j in range(M.shape[0]):
            try:
                out[j] = np.linalg.solve(M[j], rhs[j])
            except np.linalg.LinAlgError:
                pass
        return out


def _bsize(T, i):
    """Size (1 or 2) of the diagonal block of a real Schur form at row i."""
    return 2 if i + 1 < T.shape[0] and T[i + 1, i] != 0.0 else 1


def _diag_eigs(T):
    """Eigenvalue of the diagonal block at each row of a real Schur form."""
    n = T.shape[0]
    d = np.diag(T).astype(complex)
    if n < 2:
        return d
    sub = np.diag(T, -1)
    for i in np.flatnonzero(sub != 0.0):
        a, b, c, e = T[i, i], T[i, i + 1], T[i + 1, i], T[i + 1, i + 1]
        mid = 0.5 * (a + e)
        rad = np.sqrt(complex(0.25 * (a - e) ** 2 + b * c))
        d[i], d[i + 1] = mid + rad, mid - rad
    return d


def _triangular_resolvent(Tk, Bk, s):
    """Solve (s I - Tk) X = Bk for upper triangular Tk, for every s.

    Returns X with shape (k, len(s), m).
    """
    k, m = Bk.shape
    X = np.empty((k, s.size, m), dtype=complex)
    for i in range(k - 1, -1, -1):
        rhs = np.broadcast_to(Bk[i], (s.size, m)).copy()
        if i + 1 < k:
            rhs += np.tensordot(Tk[i, i + 1:], X[i + 1:], axes=(0, 0))
        X[i] = rhs / (s - Tk[i, i])[:, None]
    return X


def freq_response(A, B, C, D, omega=None, *, return_info: bool = False,
                  check: bool = True):
    """Frequency response ``G(jw) = C (jwI - A)^-1 B + D`` of a state-space model.

    Parameters
    ----------
    A, B, C, D : array_like
        Real state-space matrices, shapes (n, n), (n, m), (p, n), (p, m).
    omega : array_like, optional
        Frequencies in rad/s; default :func:`default_grid`.
    return_info : bool, optional
        Also return a :class:`FreqInfo` (method, clusters, accuracy check).
    check : bool, optional
        Verify against a dense solve at a few points (default True).

    Returns
    -------
    G : ndarray, shape (len(omega), p, m), complex
        ``G[k]`` is the response matrix at ``omega[k]``.
    info : FreqInfo
        Only when ``return_info`` is True.

    Raises
    ------
    FlixpyError
        For NaN/infinite frequencies, inconsistent shapes, or a frequency
        at a pole of the system.
    """
    ev = FrequencyEvaluator(A, B, C, D)
    G = ev(default_grid() if omega is None else omega, check=check)
    return (G, ev.info) if return_info else G


def system_freq_response(system, omega=None, *, return_info: bool = False):
    """Frequency response of a :class:`flixpy.System`.

    Parameters
    ----------
    system : flixpy.System
        The state-space system.
    omega : array_like, optional
        Frequencies in rad/s; default :func:`default_grid`.
    return_info : bool, optional
        Also return the :class:`FreqInfo`.

    Returns
    -------
    ndarray, shape (len(omega), p, m), complex
        (and a :class:`FreqInfo` when ``return_info`` is True).

    Raises
    ------
    FlixpyError
        As :func:`freq_response`; the message names the system.
    """
    try:
        return freq_response(system.A, system.B, system.C, system.D, omega,
                             return_info=return_info)
    except FlixpyError as exc:
        raise exc.located(title=system.title)
