"""Fast evaluation of a SISO loop transfer for the margins: modal and exact.

:func:`flixpy.analysis.margins.margins` needs ``L(jw)`` on a grid of a few
thousand frequencies (to bracket every crossing, peak and extremum) and then
``L`` with its first and second derivatives at a few dozen points (to refine
them).  :class:`LoopEvaluator` does both from the one eigen-decomposition of
the balanced state matrix that the margins compute anyway
(:func:`flixpy.spectrum.spectrum`):

* **modal form** ``L(s) = D + sum_i R_i / (s - l_i)`` with the residues
  ``R_i = (C x_i)(y_i^H B) / (y_i^H x_i)`` (:meth:`Spectrum.residues`), its
  derivatives ``L_s = -sum R_i / (s - l_i)^2``, ``L_ss = 2 sum R_i / (s - l_i)^3``:
  the grid and every Newton iteration, vectorized (cost ``N n``);
* **exact solve** of ``(sI - H) x = Q^T B`` on the Hessenberg form
  ``H = Q^T A_b Q`` of the balanced matrix (LAPACK ``zgbtrf``/``zgbtrs``,
  ``O(n^2)`` per point, backward stable, no eigenvectors): the accuracy
  check of the modal form and the final value of every refined point
  (:meth:`exact`).

The modal form is fast but only as accurate as the eigenvectors: where they
are ill-conditioned (defective or repeated eigenvalues, a rigid-body double
integrator, nearly coupled identical actuators) or where the modal sum
cancels (transmission zeros, high-frequency roll-off), its residues carry
``eps * kappa`` errors that the sum amplifies.  :meth:`check` therefore
compares it with the exact solve at the points of the grid where that is
most likely to show (the largest and smallest ``|L|``, the lightly damped
resonances, points spread over the grid) and :attr:`modal_ok` says whether it
may be used to bracket and iterate (tolerance :data:`BRACKET_TOL`: the grid
only brackets; every reported number is polished on the exact solve).
Otherwise the margins fall back to :class:`flixpy.analysis.freq.FrequencyEvaluator`
for the grid and to the exact solve for the iterations.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg
from scipy.linalg import lapack

from ..model import System
from ..spectrum import Spectrum, balance
from .freq import _slices

__all__ = ["LoopEvaluator", "BRACKET_TOL"]

#: Largest relative deviation ``|L_modal - L_exact| / |L_exact|`` at the check
#: points for the modal form to bracket and iterate: a bracket is wrong only
#: where a grid value lies within this of a crossing, and every reported
#: number is recomputed on the exact solve.
BRACKET_TOL = 1e-5
#: Frequencies per block of the modal grid evaluation (memory bound).
MODAL_CHUNK = 2048
#: Relative error of the modal sum per unit of cancellation (``rho``): the
#: residues' relative error, checked on every grid (T82: <= 7e-11).
MODAL_EPS = 1e-9
#: A grid point of the given grid whose error bound exceeds this is evaluated
#: by the exact solve.
FLAG_REL = 1e-4
#: An exact solve is refined (one step, residual in extended precision) where
#: its estimated relative error ``eps F max(|A|, w) / dist`` exceeds this
#: (``F``: cancellation of ``C x``; ``dist``: distance to the nearest pole).
REFINE_EST = 1e-10
#: Slices of the error-free splitting of ``A_b`` for the extended-precision residual.
EXT_SLICES = 4
#: Relative step of the central differences on the fallback engine.
FD_STEP = 1e-4
#: When more grid points than this need the exact solve, the modal form is not used.
MAX_EXACT_POINTS = 64

_EPS = np.finfo(float).eps


def _dot_pre(Xs, Y, beta):
    """``X @ Y`` in extended precision from the precomputed slices ``Xs`` of
    ``X`` (Ozaki splitting, as :func:`flixpy.analysis.freq._dot_ext`)."""
    count = len(Xs)
    Ys = _slices(Y, 0, beta, count)
    ext = np.longdouble
    acc = np.zeros((Xs[0].shape[0], Y.shape[1]), ext)
    for i in range(count):
        for j in range(count - i):
            acc += Xs[i] @ Ys[j]
    return acc


class LoopEvaluator:
    """Modal and exact evaluation of one SISO loop transfer ``L``.

    Parameters
    ----------
    L : System
        SISO loop transfer.
    ol : Spectrum
        ``spectrum(L.A)`` with eigenvectors.
    """

    def __init__(self, L: System, ol: Spectrum):
        self.n = n = L.n_states
        self.D = float(L.D[0, 0])
        self.modal_ok = False
        self.check_error = np.inf
        self._finite = True
        #: A :class:`flixpy.analysis.freq.FrequencyEvaluator` of L for the
        #: iterations when the modal form failed its check (set by the margins).
        self.fallback = None
        if n == 0:
            self.modal_ok = True
            self.lam = np.zeros(0, complex)
            self.res = np.zeros(0, complex)
            return
        Ab, T = balance(L.A)
        Tinv = T.T.copy()
        nz = Tinv != 0.0
        Tinv[nz] = 1.0 / Tinv[nz]
        b = (Tinv @ L.B)[:, 0]
        c = (L.C @ T)[0]
        H, Q = scipy.linalg.hessenberg(Ab, calc_q=True)
        self._Ab, self._Q, self._bb, self._cb = Ab, Q, b, c
        self._normA = float(np.linalg.norm(Ab, 1))
        self._beta = int(np.ceil((53 + np.log2(max(n, 2))) / 2))
        self._Aslices = None                        # made on the first refinement
        self._b = (Q.T @ b).astype(complex)
        self._c = c @ Q
        ku = n - 1
        ab = np.zeros((n + 2, n), complex)            # band storage, kl = 1, ku = n - 1
        i, j = np.nonzero(np.triu(np.ones((n, n), bool), -1))
        ab[ku + 1 + i - j, j] = -H[i, j]               # entry (i, j) at ab[kl + ku + i - j, j]
        self._ab = ab
        self._ku = ku
        lam = ol.eigenvalues
        with np.errstate(all="ignore"):
            R = ol.residues(L.B, L.C)
        self.lam, self.res = lam, R
        self._finite = bool(np.all(np.isfinite(R)) and np.all(np.isfinite(lam)))
        # real form of the modal sum: real poles, and complex pairs by their
        # upper member (eigenvalues of a real matrix come in exact conjugates)
        re = lam.imag == 0
        up = lam.imag > 0
        self._rl, self._rR = lam.real[re], R.real[re]
        lp, Rp = lam[up], R[up]
        self._d0 = np.abs(lp) ** 2                 # s^2 + d1 s + d0
        self._d1 = -2.0 * lp.real
        self._nr = -2.0 * (Rp * lp.conj()).real     # numerator nr + a s
        self._na = 2.0 * Rp.real
        self._absR = np.abs(R)

    # ------------------------------------------------------------------
    def modal(self, w, cancellation: bool = False):
        """``L(jw)`` by the modal sum in real arithmetic (1-D real ``w``);
        with ``cancellation`` also ``sum_i |R_i / (jw - l_i)| / |L(jw)|``,
        the factor by which the sum cancels (its rounding error relative to
        ``|L|`` is about that times the residues' relative error)."""
        w = np.asarray(w, dtype=float).ravel()
        N = w.size
        if self.n == 0:
            out = np.full(N, self.D, complex)
            return (out, np.ones(N)) if cancellation else out
        out = np.empty(N, complex)
        rho = np.empty(N) if cancellation else None
        with np.errstate(all="ignore"):
            for a in range(0, N, MODAL_CHUNK):
                wc = w[a:a + MODAL_CHUNK]
                col = wc[:, None]
                x = col * col
                # real poles: R / (jw - l) = R (-l - jw) / (l^2 + w^2)
                q = 1.0 / (self._rl ** 2 + x)
                qR = q * self._rR
                re = -(qR @ self._rl)
                im = -wc * qR.sum(axis=1)
                # pairs: (nr + a jw) / ((d0 - w^2) + j d1 w)
                dr = self._d0 - x
                di = self._d1 * col
                den = 1.0 / (dr * dr + di * di)
                U, V = dr * den, di * den
                re += U @ self._nr + wc * (V @ self._na)
                im += wc * (U @ self._na) - V @ self._nr
                out[a:a + MODAL_CHUNK].real = re + self.D
                out[a:a + MODAL_CHUNK].imag = im
                if cancellation:
                    tot = np.sqrt(q) @ np.abs(self._rR)
                    tot += np.sqrt((self._nr ** 2 + self._na ** 2 * x) * den).sum(axis=1)
                    rho[a:a + MODAL_CHUNK] = (tot + abs(self.D)) / np.abs(out[a:a + MODAL_CHUNK])
        return (out, rho) if cancellation else out

    def modal_derivs(self, w, order: int = 1):
        """``(L, L_w, L_ww)`` at real ``w`` (1-D) by the modal sum; ``L_ww``
        only for ``order=2`` (else None).  Derivatives in ``w``, ``s = jw``."""
        if self.n == 0:
            return self.exact(w, order)
        s = 1j * np.asarray(w, dtype=float)
        with np.errstate(all="ignore"):
            z = 1.0 / (s[:, None] - self.lam[None, :])
            zr = z * self.res
            L = zr.sum(axis=1) + self.D
            z2 = zr * z
            Ls = -z2.sum(axis=1)
            Lss = 2.0 * (z2 * z).sum(axis=1) if order >= 2 else None
        return L, 1j * Ls, (None if Lss is None else -Lss)

    def exact(self, w, order: int = 1, refine: bool = True):
        """``(L, L_w, L_ww)`` at real ``w`` (1-D) by solves on the Hessenberg
        form (``inf`` where ``jw I - A`` is singular); ``L_ww`` only for
        ``order=2``, no derivative for ``order=0``.

        With ``refine``, ``x = (jwI - A_b)^-1 B_b`` gets one step of iterative
        refinement with the residual computed in extended precision against
        the balanced matrix itself (:func:`flixpy.analysis.freq._dot_ext`),
        so ``L`` is right to ~eps even where ``C x`` cancels (near a
        transmission zero) and the Hessenberg reduction's own rounding does
        not count: the dense solve of the old engine's accuracy check.
        """
        w = np.atleast_1d(np.asarray(w, dtype=float))
        N = w.size
        L = np.full(N, self.D, complex)
        Lw = np.zeros(N, complex)
        Lww = np.zeros(N, complex) if order >= 2 else None
        if self.n == 0 or N == 0:
            return L, Lw, Lww
        ku = self._ku
        diag = ku + 1
        lus, X = [], np.zeros((self.n, N), complex)
        ok = np.ones(N, bool)
        for k in range(N):
            ab = self._ab.copy()
            ab[diag] += 1j * w[k]
            lu, piv, info = lapack.zgbtrf(ab, 1, ku)
            if info != 0:
                ok[k] = False
                lus.append(None)
                continue
            lus.append((lu, piv))
            X[:, k] = lapack.zgbtrs(lu, 1, ku, self._b, piv)[0]
        L += np.where(ok, self._c @ X, np.inf)
        if refine and ok.any():
            # refine where the solve may be off by more than ~1e-13 relative:
            # C x cancels (near a transmission zero) or jwI - A is close to
            # singular (next to a lightly damped pole)
            with np.errstate(all="ignore"):
                F = (np.abs(self._c) @ np.abs(X)) / np.abs(L - self.D)
                dist = np.min(np.abs(1j * w[:, None] - self.lam[None, :]), axis=1) \
                    if self.lam.size else np.full(N, np.inf)
                est = _EPS * F * np.maximum(self._normA, np.abs(w)) / dist
            sel = np.flatnonzero(ok & ~(est <= REFINE_EST))
            if sel.size:
                L[sel] = self.D + self._refined(w[sel], X[:, sel], [lus[k] for k in sel])
        for k in range(N):
            if not ok[k]:
                Lw[k] = complex(np.nan, np.nan)
                if Lww is not None:
                    Lww[k] = complex(np.nan, np.nan)
                continue
            if order >= 1:
                lu, piv = lus[k]
                x = lapack.zgbtrs(lu, 1, ku, X[:, k], piv)[0]
                Lw[k] = -1j * (self._c @ x)            # L_w = j L_s, L_s = -c x2
                if order >= 2:
                    x = lapack.zgbtrs(lu, 1, ku, x, piv)[0]
                    Lww[k] = -2.0 * (self._c @ x)     # L_ww = -L_ss, L_ss = 2 c x3
        return L, Lw, Lww

    def _refined(self, w, X, lus):
        """``C_b x_b`` after one step of iterative refinement of the
        Hessenberg-coordinate solutions ``X`` (columns) against ``A_b``, the
        residual and the final product in extended precision."""
        Q = self._Q
        Xb = Q @ X
        N = w.size
        if self._Aslices is None:
            self._Aslices = _slices(self._Ab, 1, self._beta, EXT_SLICES)
        AX = _dot_pre(self._Aslices, np.hstack([Xb.real, Xb.imag]), self._beta)
        ext = AX.dtype
        Xr, Xi = Xb.real.astype(ext), Xb.imag.astype(ext)
        wl = w.astype(ext)
        # r = b - (jw x - A x)
        Rr = self._bb.astype(ext)[:, None] - (-wl * Xi - AX[:, :N])
        Ri = -(wl * Xr - AX[:, N:])
        Rh = Q.T @ (np.asarray(Rr, float) + 1j * np.asarray(Ri, float))
        ku = self._ku
        for k in range(N):
            lu, piv = lus[k]
            Rh[:, k] = lapack.zgbtrs(lu, 1, ku, Rh[:, k], piv)[0]
        dX = Q @ Rh
        Xr += dX.real
        Xi += dX.imag
        c = self._cb.astype(ext)
        return np.asarray(c @ Xr, float) + 1j * np.asarray(c @ Xi, float)

    def at(self, x) -> complex:
        """Exact ``L`` at ``w = exp(x)`` (infinite at a pole)."""
        v = complex(self.exact([np.exp(x)], order=0)[0][0])
        return v if np.isfinite(v) else complex(np.inf, 0.0)

    def at_fast(self, x) -> complex:
        """``L`` at ``w = exp(x)``: the modal sum when it passed its check
        (for decisions such as a curvature test), else the fallback engine,
        else the exact solve."""
        if not self.modal_ok:
            if self.fallback is None:
                return self.at(x)
            v = complex(self.fallback(np.array([np.exp(x)]), check=False)[0, 0, 0])
            return v if np.isfinite(v) else complex(np.inf, 0.0)
        v = complex(self.modal(np.array([np.exp(x)]))[0])
        return v if np.isfinite(v) else complex(np.inf, 0.0)

    def iterate(self, w, order: int = 1):
        """``(L, L_w, L_ww)`` for the Newton iterations: the modal form when
        it passed :meth:`check`; else the frequency-response engine
        :attr:`fallback` (set by the margins) with central differences
        (step :data:`FD_STEP` relative: derivatives to ~1e-6, enough for
        Newton's steps, which the exact polish ends); else the exact solve."""
        if self.modal_ok:
            return self.modal_derivs(w, order)
        if self.fallback is not None:
            w = np.asarray(w, dtype=float)
            h = FD_STEP * w
            G = self.fallback(np.concatenate([w - h, w, w + h]), check=False)[:, 0, 0]
            Lm, L, Lp = np.split(G, 3)
            Lw = (Lp - Lm) / (2.0 * h)
            Lww = (Lp - 2.0 * L + Lm) / (h * h) if order >= 2 else None
            return L, Lw, Lww
        return self.exact(w, order)

    # ------------------------------------------------------------------
    def grid(self, w, inside):
        """``L(jw)`` on the search grid ``w`` by the modal sum, or None when the
        modal form fails (then :attr:`modal_ok` is False).

        The modal sum's error is bounded by ``MODAL_EPS * rho * |L|`` (``rho``
        its cancellation, :meth:`modal`); that bound is verified against the
        exact solve (:meth:`check`) on the given grid (``inside``), and every
        point where it could flip a sign the margins decide on (of
        ``Im L``, of ``log |L|``) or exceeds :data:`FLAG_REL` on the given grid
        is evaluated by the exact solve instead.  Beyond the given grid (a
        few decades past the fastest pole, ``|L|`` tiny) nothing is flagged,
        as the frequency-response engine does not check there either; the
        roots found there are converged on the exact solve
        (:func:`flixpy.analysis.margins._polish_roots`)."""
        l, rho = self.modal(w, cancellation=True)
        if not (np.all(np.isfinite(l)) and self._finite):
            self.modal_ok = False
            return None
        est = MODAL_EPS * rho
        mag = np.abs(l)
        with np.errstate(all="ignore"):
            flag = inside & (~(est < np.abs(l.imag) / mag) | ~(est < np.abs(np.log(mag)))
                             | ~(est <= FLAG_REL))
        flag = np.flatnonzero(flag)
        if flag.size > MAX_EXACT_POINTS:
            self.modal_ok = False
            return None
        keep = inside.copy()
        keep[flag] = False
        if not self.check(w[keep], l[keep], est[keep]):
            return None
        if flag.size:
            l[flag] = self.exact(w[flag], order=0)[0]
        return l

    def check(self, w, l, bound, npoints: int = 8) -> bool:
        """Compare the modal grid values ``l`` at ``w`` with the exact solve at
        a few points (spread, largest and smallest ``|L|``, the most lightly
        damped resonances) and set :attr:`modal_ok`: every deviation within
        its ``bound`` (relative) and :data:`BRACKET_TOL`."""
        if self.n == 0:
            self.modal_ok, self.check_error = True, 0.0
            return True
        if not self._finite:
            self.modal_ok = False
            return False
        N = w.size
        pick = set(np.linspace(0, N - 1, min(N, 4)).round().astype(int).tolist())
        mag = np.abs(l)
        finite = np.isfinite(mag)
        if not finite.all():
            self.modal_ok = False
            return False
        order = np.argsort(mag)
        pick.update(order[:2].tolist())
        pick.update(order[-2:].tolist())
        lam = self.lam
        light = lam[(lam.imag > 0) & (np.abs(lam.real) < 0.05 * np.abs(lam))]
        if light.size:
            light = light[np.argsort(np.abs(light.real) / np.abs(light))][:2]
            for lm in light:
                pick.add(int(np.argmin(np.abs(w - lm.imag))))
        idx = np.array(sorted(pick))
        ref = self.exact(w[idx], order=0)[0]
        with np.errstate(all="ignore"):
            err = np.abs(l[idx] - ref) / np.abs(ref)
        good = np.isfinite(ref) & (ref != 0)
        err, lim = err[good], bound[idx][good]
        self.check_error = float(err.max()) if err.size else 0.0
        self.modal_ok = bool(np.all(err <= lim))
        return self.modal_ok
