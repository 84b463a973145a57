"""Loop-at-a-time analysis of a multi-loop open-loop system.

Flixan's "Open-Loop System" has the control loops broken at the TVC input:
input ``j`` is the TVC demand of loop ``j``, output ``j`` is the flight
control output of loop ``j``, and the closed loop is formed with POSITIVE
unity feedback ``u = +I y`` (the flight control system carries the minus
signs).  To analyse one loop, the other loops are closed
(``u_j = closure_sign * y_j``) and the SISO transfer from input ``loop`` to
output ``loop`` is kept.

Stability margins use the usual NEGATIVE-feedback convention: the loop
transfer handed to :func:`flixpy.analysis.margins.margins` is
``L = -closure_sign * G_loop``, so that the closed-loop characteristic
equation ``1 - closure_sign * G_loop = 0`` reads ``1 + L = 0``.
"""

from __future__ import annotations

import numpy as np

from ..errors import FlixpyError
from ..model import System, signal_index
from ..wiring import AlgebraicLoop, close_loops
from .freq import default_grid, system_freq_response

__all__ = ["loop_index", "loop_name", "close_other_loops", "loop_transfer", "loop_response",
           "AXIS_LOOPS"]

#: Axis names of a 3-loop launch-vehicle system, 1-based loop numbers.
AXIS_LOOPS = {"roll": 1, "pitch": 2, "yaw": 3}


def loop_index(system: System, name_or_index) -> int:
    """0-based index of a control loop of a square open-loop system.

    Parameters
    ----------
    system : System
        The open-loop system (as many inputs as outputs).
    name_or_index : int or str
        A 1-based loop number (``1`` is the first input/output pair), an
        input label, an axis name ``"roll"``, ``"pitch"``, ``"yaw"`` (loops
        1, 2, 3 of a 3-loop system), or a piece of exactly one input label,
        as :func:`flixpy.model.signal_index` reads them.

    Returns
    -------
    int
        The Python (0-based) index of the loop's input and output.

    Raises
    ------
    FlixpyError
        If the system is not square, the number is out of range or the name
        matches no loop.
    """
    nloops = _square(system)
    return signal_index(system.inputs, name_or_index, what="loop", owner=system.title,
                        aliases=AXIS_LOOPS if nloops == 3 else None)


def _square(system: System) -> int:
    if system.n_inputs != system.n_outputs or system.n_inputs == 0:
        raise FlixpyError(f"system '{system.title}' has {system.n_inputs} inputs and "
                          f"{system.n_outputs} outputs: loop-at-a-time analysis needs "
                          "an open-loop system with one input and one output per loop")
    return system.n_inputs


def close_other_loops(system: System, loop, closure_sign: float = +1) -> System:
    """SISO system of one loop with all other loops closed.

    The other loops are closed by ``u_j = closure_sign * y_j`` (Flixan's
    open-loop systems close with ``+I``: ``closure_sign=+1``).  With
    ``o`` the other loops and ``M = (I - closure_sign D_oo)^-1``::

        A' = A + s B_o M C_o            B' = B_i + s B_o M D_oi
        C' = C_i + s D_io M C_o         D' = D_ii + s D_io M D_oi

    (``s = closure_sign``), the elimination of :func:`flixpy.wiring.close_loops`
    with the other loops as internal links.  The result is exact in state
    space (same states, no cancellation or reduction).

    Parameters
    ----------
    system : System
        Square open-loop system (input ``j`` and output ``j`` form loop ``j``).
    loop : int or str
        Loop to keep open, as accepted by :func:`loop_index` (1-based).
    closure_sign : {+1, -1}, optional
        Sign of the unity feedback that closes the other loops.

    Returns
    -------
    System
        SISO system from input ``loop`` to output ``loop``; its title names
        the loop, its states are the open-loop system's states.

    Raises
    ------
    FlixpyError
        If the loop does not exist, ``closure_sign`` is not +-1, or
        ``I - closure_sign * D_oo`` is singular (an algebraic loop with no
        solution).
    """
    if closure_sign not in (1, -1):
        raise FlixpyError(f"closure_sign must be +1 or -1, got {closure_sign!r}")
    s = float(closure_sign)
    i = loop_index(system, loop)
    nl = system.n_inputs
    o = [k for k in range(nl) if k != i]
    # u_i = U, u_o = s y_o, Y = y_i: the other loops are internal links
    L = np.zeros((nl, nl))
    L[o, o] = s
    Kin = np.zeros((nl, 1))
    Kin[i, 0] = 1.0
    try:
        A2, B2, C2, D2 = close_loops(system.A, system.B, system.C, system.D, L, Kin, Kin.T)
    except AlgebraicLoop as exc:
        raise FlixpyError(
            f"system '{system.title}': closing the other loops of loop {i + 1} "
            f"needs (I - {'+' if s > 0 else '-'}D) of the other loops to be "
            f"invertible, but it is singular (reciprocal condition number {exc.rcond:.3g}): "
            "algebraic loop without solution") from None
    closed = [f"{k + 1}" for k in o]
    title = (f"{system.title}: loop {i + 1} ({system.inputs[i]}) open"
             + (f", loops {', '.join(closed)} closed with u = {'+' if s > 0 else '-'}y"
                if closed else ""))
    return System(title=title, A=A2, B=B2, C=C2, D=D2,
                  inputs=[system.inputs[i]], states=list(system.states),
                  outputs=[system.outputs[i]], source=system.source,
                  comments=list(system.comments))


def loop_transfer(system: System, loop, closure_sign: float = +1) -> System:
    """Negative-feedback loop transfer ``L = -closure_sign * G_loop``.

    Parameters
    ----------
    system, loop, closure_sign
        As for :func:`close_other_loops`.

    Returns
    -------
    System
        SISO ``L`` with ``1 + L = 0`` the closed-loop characteristic equation
        of the loop, ready for :func:`flixpy.analysis.margins.margins`.
    """
    G = close_other_loops(system, loop, closure_sign)
    s = float(closure_sign)
    return System(title=f"L = {'-' if s > 0 else '+'}G of {G.title}", A=G.A, B=G.B,
                  C=-s * G.C, D=-s * G.D, inputs=G.inputs, states=G.states,
                  outputs=G.outputs, source=G.source, comments=G.comments)


def loop_name(system: System, i: int) -> str:
    """``roll``/``pitch``/``yaw`` for the loops of a 3-loop system, else
    ``loop k``."""
    if system.n_inputs == 3:
        return ("roll", "pitch", "yaw")[i]
    return f"loop {i + 1}"


def loop_response(system: System, loop=None, closure_sign: int = +1, omega=None,
                  raw: bool = False):
    """Loop transfer of one opened loop and its frequency response.

    Parameters
    ----------
    system : System
        Square open-loop system, or a SISO system.
    loop : int or str, optional
        Loop to open (see :func:`flixpy.analysis.loops.loop_index`); None
        for a SISO system, which is then taken as it is.
    closure_sign : {+1, -1}
        Sign of the unity feedback closing the loops (Flixan: +1).
    omega : array_like, optional
        Frequencies (rad/s); default the seed's ``logspace(-3, 3, 44000)``.
    raw : bool
        Return the transfer ``G`` across the break instead of the
        negative-feedback loop transfer ``L = -closure_sign G``.

    Returns
    -------
    (System, ndarray)
        The SISO system and its complex response at ``omega``.
    """
    w = default_grid() if omega is None else np.asarray(omega, dtype=float)
    if loop is None:
        if system.n_inputs != 1 or system.n_outputs != 1:
            raise FlixpyError(f"system '{system.title}' has {system.n_inputs} inputs and "
                              f"{system.n_outputs} outputs: choose the loop to open "
                              "(a 1-based number, roll/pitch/yaw or an input label)")
        L = system
    elif raw:
        L = close_other_loops(system, loop, closure_sign)
    else:
        L = loop_transfer(system, loop, closure_sign)
    return L, system_freq_response(L, w)[:, 0, 0]
