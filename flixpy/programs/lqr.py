"""LINEAR QUADRATIC REGULATOR STATE-FEEDBACK CONTROL DESIGN.

Minimizes ``J = integral(z' Qc z + u' Rc u) dt`` for the plant
``x' = A x + B u`` with state feedback ``u = -K x``.

- Criterion "Output is Matrix C" (the default): ``z = C x + D u``, so
  ``Q = C' Qc C``, ``N = C' Qc D``, ``R = Rc + D' Qc D``.
- Criterion naming the state vector (the word "State" in the criterion
  line): ``z = x``, ``Q = Qc``, ``N = 0``, ``R = Rc``.

The continuous algebraic Riccati equation

    A' P + P A - (P B + N) R^-1 (B' P + N') + Q = 0

is solved with :func:`scipy.linalg.solve_continuous_are` (Laub's Schur
method) and ``K = R^-1 (B' P + N')``.  See ``docs/programs.md``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..datasets import LQRDesign
from ..errors import ProgramError
from ..model import Matrix, System
from ..spectrum import spectrum

__all__ = ["run", "lqr_design", "LQRResult", "SYMMETRY_RTOL", "PSD_RTOL"]

#: Relative asymmetry ``max|W - W'| / max(1, max|W|)`` accepted in a weight.
SYMMETRY_RTOL = 1e-9
#: Eigenvalues of a PSD weight may be as negative as ``-PSD_RTOL * max|eig|``.
PSD_RTOL = 1e-10
#: PBH rank tolerance, relative to ``max(1, ||[A B]||)``.
PBH_RTOL = 1e-9


@dataclass
class LQRResult:
    """What :func:`lqr_design` finds.

    Attributes
    ----------
    gain : Matrix
        K, named ``ds.gain_name``, titled ``ds.gain_title``; shape (m, n);
        the control law is ``u = -K x``.
    eigenvalues : ndarray
        Closed-loop eigenvalues (of ``A - B K``), sorted by real part.
    riccati_residual : float
        Relative Frobenius norm of the ARE residual.
    P : ndarray
        The stabilizing Riccati solution.
    Q, R, N : ndarray
        The weights actually used.
    criterion : str
        ``"output"`` or ``"state"``.
    """

    gain: Matrix
    eigenvalues: np.ndarray
    riccati_residual: float
    P: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    N: np.ndarray
    criterion: str

    def summary(self) -> list[str]:
        """The lines ``flixpy run`` logs: eigenvalues, residual and the gain."""
        ev = ", ".join(f"{e.real:.5g}{e.imag:+.5g}j" if abs(e.imag) > 0 else f"{e.real:.5g}"
                       for e in self.eigenvalues)
        rows = "; ".join(" ".join(f"{v:.6g}" for v in row) for row in self.gain.values)
        return [f"closed-loop eigenvalues: {ev}",
                f"Riccati residual (relative): {self.riccati_residual:.2e}",
                f"{self.gain.name} = [{rows}]"]


def run(d: LQRDesign, ctx) -> Matrix:
    """The program of an LQR dataset (see :mod:`flixpy.programs`): the gain,
    with the closed-loop eigenvalues and the residual logged."""
    result = lqr_design(d, ctx.system(d.plant), ctx.matrix(d.q_name), ctx.matrix(d.r_name))
    for line in result.summary():
        ctx.log(f"    {line}")
    return result.gain


def lqr_design(ds: LQRDesign, plant: System, Qc: Matrix, Rc: Matrix) -> LQRResult:
    """Design the LQR state-feedback gain of an LQR dataset.

    Parameters
    ----------
    ds : LQRDesign
        The dataset (criterion, method, gain name and title).
    plant : System
        The design plant (looked up by the caller from ``ds.plant``).
    Qc : Matrix
        Output (p x p) or state (n x n) weight, by criterion.
    Rc : Matrix
        Control weight (m x m), positive definite.

    Returns
    -------
    LQRResult
        The gain K and what the design found (eigenvalues, residual, the
        Riccati solution and the weights used).

    Raises
    ------
    FlixpyError
        Unsupported method or criterion, weights of the wrong size, not
        symmetric, not semi-definite (Qc) or not definite (Rc), a plant that
        is not stabilizable (the mode is named), a mode on the imaginary axis
        that the cost does not see, or a failed Riccati solution.
    """
    plant_line = ds.plant.line if ds.plant is not None else ds.line
    q_line = ds.q_name.line if ds.q_name is not None else ds.line
    r_line = ds.r_name.line if ds.r_name is not None else ds.line

    def fail(msg, line=None):
        return ProgramError(msg, file=ds.file, line=line or ds.line,
                            kind=ds.KIND, title=ds.title)

    method = (ds.method or "").strip()
    if "discrete" in method.lower():
        raise fail(f"'{method}': discrete LQR is not supported yet "
                   "(only 'Continuous LQR Solution Using Laub Method')")
    crit = (ds.criterion or "").lower()
    if "state" in crit:
        criterion = "state"
    elif crit == "" or "output" in crit or "matrix c" in crit:
        criterion = "output"
    else:
        raise fail(f"criterion '{ds.criterion}' not understood (expected "
                   "'Criteria Optimization Output is Matrix C' or a criterion "
                   "naming the State vector)")

    A, B, C, D = plant.A, plant.B, plant.C, plant.D
    n, m, p = plant.n_states, plant.n_inputs, plant.n_outputs
    pname = f"plant '{plant.title}'"
    if n == 0:
        raise fail(f"{pname} has no states", plant_line)
    if m == 0:
        raise fail(f"{pname} has no inputs", plant_line)

    Wq = np.asarray(Qc.values, dtype=float)
    Wr = np.asarray(Rc.values, dtype=float)
    if criterion == "output":
        want = (p, p)
        why = f"{p}x{p}: {pname} has {p} outputs and the criterion is Output (z = C x + D u)"
    else:
        want = (n, n)
        why = f"{n}x{n}: {pname} has {n} states and the criterion is the State vector"
    if Wq.shape != want:
        raise fail(f"state penalty weight {Qc.name} is {Wq.shape[0]}x{Wq.shape[1]}, "
                   f"expected {why}", q_line)
    if Wr.shape != (m, m):
        raise fail(f"control penalty weight {Rc.name} is {Wr.shape[0]}x{Wr.shape[1]}, "
                   f"expected {m}x{m}: {pname} has {m} inputs", r_line)
    Wq = _symmetric(Wq, Qc.name, q_line, fail)
    Wr = _symmetric(Wr, Rc.name, r_line, fail)
    eq = np.linalg.eigvalsh(Wq)
    if eq.min() < -PSD_RTOL * max(np.abs(eq).max(), np.finfo(float).tiny):
        raise fail(f"state penalty weight {Qc.name} is not positive semi-definite "
                   f"(smallest eigenvalue {eq.min():.6g})", q_line)
    er = np.linalg.eigvalsh(Wr)
    if er.min() <= PSD_RTOL * max(np.abs(er).max(), np.finfo(float).tiny):
        raise fail(f"control penalty weight {Rc.name} is not positive definite "
                   f"(smallest eigenvalue {er.min():.6g})", r_line)

    if criterion == "output":
        Q = C.T @ Wq @ C
        N = C.T @ Wq @ D
        R = Wr + D.T @ Wq @ D
    else:
        Q, N, R = Wq, np.zeros((n, m)), Wr
    Q = 0.5 * (Q + Q.T)
    R = 0.5 * (R + R.T)

    _check_stabilizable(A, B, plant, plant_line, fail)
    _check_axis_modes(A, B, Q, N, R, plant, plant_line, fail)

    try:
        P = scipy.linalg.solve_continuous_are(A, B, Q, R, s=N)
    except (np.linalg.LinAlgError, ValueError) as e:
        raise fail(f"the Riccati equation for {pname} has no stabilizing solution "
                   f"(scipy: {e})", plant_line) from None
    if not np.all(np.isfinite(P)):
        raise fail(f"the Riccati solution for {pname} is not finite", plant_line)
    K = np.linalg.solve(R, B.T @ P + N.T)

    Acl = A - B @ K
    ev = np.linalg.eigvals(Acl)
    ev = ev[np.lexsort((ev.imag, ev.real))]
    PBN = P @ B + N
    res = A.T @ P + P @ A - PBN @ K + Q
    scale = (np.linalg.norm(A.T @ P) + np.linalg.norm(P @ A)
             + np.linalg.norm(PBN @ K) + np.linalg.norm(Q))
    rel = float(np.linalg.norm(res) / scale) if scale > 0 else float(np.linalg.norm(res))
    if ev.real.max() >= 0:
        raise fail(f"the Riccati solution does not stabilize {pname}: closed-loop "
                   f"eigenvalue {_fmt_ev(ev[-1])}", plant_line)

    src = f"{ds.KIND} '{ds.title}' for '{plant.title}'"
    gain = Matrix(name=ds.gain_name, title=ds.gain_title, values=K,
                  source=f"{ds.file}: {src}" if ds.file else src,
                  comments=list(ds.comments))
    return LQRResult(gain=gain, eigenvalues=ev, riccati_residual=rel, P=P, Q=Q, R=R, N=N,
                     criterion=criterion)


def _symmetric(W, name, line, fail):
    asym = np.abs(W - W.T).max() if W.size else 0.0
    if asym > SYMMETRY_RTOL * max(1.0, np.abs(W).max()):
        raise fail(f"weight matrix {name} is not symmetric (max |W - W'| = {asym:.3g})", line)
    return 0.5 * (W + W.T)


def _fmt_ev(z: complex) -> str:
    z = complex(z)
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g} {'+' if z.imag > 0 else '-'} {abs(z.imag):.6g}j"


def _mode_states(v, labels, top=3) -> str:
    """The state labels with the largest share of a mode (its participation
    factors, which do not depend on the states' units)."""
    a = np.abs(v)
    order = np.argsort(-a)[:top]
    return ", ".join(f"'{labels[i]}'" for i in order if a[i] > 1e-3 * a.max())


def _check_stabilizable(A, B, plant, line, fail):
    """PBH test: every eigenvalue with Re >= -tol must have rank[A - lam I, B] = n."""
    n = A.shape[0]
    sp = spectrum(A)
    scale = max(1.0, np.linalg.norm(np.hstack([A, B]), 2))
    for k, lam in enumerate(sp.eigenvalues):
        if sp.kind[k] == "stable":
            continue
        Mk = np.hstack([A - lam * np.eye(n), B])
        s = np.linalg.svd(Mk, compute_uv=False)
        if s[-1] <= PBH_RTOL * scale:
            kind = "unstable" if sp.kind[k] == "unstable" else "marginally stable"
            raise fail(f"plant '{plant.title}' is not stabilizable: the {kind} mode at "
                       f"s = {_fmt_ev(lam)} (mostly states "
                       f"{_mode_states(sp.participation(k), plant.states)}) "
                       "is uncontrollable from the inputs (PBH test)", line)


def _check_axis_modes(A, B, Q, N, R, plant, line, fail):
    """A stabilizing ARE solution needs no unobservable mode of
    (Q - N R^-1 N', A - B R^-1 N') on the imaginary axis."""
    n = A.shape[0]
    Rinv_Nt = np.linalg.solve(R, N.T)
    At = A - B @ Rinv_Nt
    Qt = Q - N @ Rinv_Nt
    Qt = 0.5 * (Qt + Qt.T)
    sp = spectrum(At)
    w, U = np.linalg.eigh(Qt)
    keep = w > PSD_RTOL * max(np.abs(w).max(), np.finfo(float).tiny)
    Cq = (U[:, keep] * np.sqrt(w[keep])).T           # Qt = Cq' Cq
    scale = max(1.0, np.linalg.norm(At, 2), np.linalg.norm(Cq, 2) if Cq.size else 0.0)
    for k, lam in enumerate(sp.eigenvalues):
        if sp.kind[k] not in ("axis", "origin"):
            continue
        Mk = np.vstack([At - lam * np.eye(n), Cq.astype(complex)]) if Cq.size else \
            At - lam * np.eye(n)
        s = np.linalg.svd(Mk, compute_uv=False)
        if s[-1] <= PBH_RTOL * scale:
            raise fail(f"plant '{plant.title}': the mode at s = {_fmt_ev(lam)} on the "
                       f"imaginary axis (mostly states {_mode_states(sp.participation(k), plant.states)}) "
                       "is not seen by the cost (unobservable from the state weight), so the "
                       "Riccati equation has no stabilizing solution; penalize it in Qc", line)
