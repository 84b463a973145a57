"""flixpy.analysis: stability and performance analysis of flixpy systems.

The entry points a user calls, one per question (``docs/python_api.md``
walks through them on the space-plane example):

=============================  =============================================
margins                        :func:`loop_margins` (one loop of a
                               multi-loop open-loop system, the others
                               closed), :func:`all_loop_margins` (every
                               loop), :func:`stability_margins` (a SISO loop
                               transfer); all return :class:`Margins`
frequency response             :func:`loop_frequency_response` (across one
                               opened loop), :func:`frequency_response`
                               (``G(jw)`` of any system), :func:`default_grid`
time response                  :func:`time_response` (steps and pulses on
                               named inputs), :func:`simulate` (any input
                               history), :func:`step_info` (rise, settling,
                               overshoot: :class:`StepInfo`)
modes                          :func:`damp` (MATLAB's ``damp`` table: natural
                               frequency, damping, time constant and the
                               dominant state of every eigenvalue:
                               :class:`DampRow`)
sweep                          :func:`slosh_damping_boundary` (smallest slosh
                               damping keeping the closed loop stable:
                               :class:`SweepResult`)
charts                         :func:`bode_plot`, :func:`nichols_plot`,
                               :func:`nyquist_plot`, :func:`time_plot` (each
                               draws into ``ax=`` when given)
tables                         ``to_frame()`` (pandas) of :class:`Margins`,
                               a :class:`DampTable` and dispersion results;
                               :func:`margins_summary_frame` (one row per
                               loop)
=============================  =============================================

The functions are thin: the work is done in the modules :mod:`.margins`,
:mod:`.freq`, :mod:`.loops`, :mod:`.sim`, :mod:`.damp`, :mod:`.stepinfo`, :mod:`.sweep`
and :mod:`.plots`, which remain importable for the rest of their API.  No
entry point is named like a module (``margins``, ``sim``, ...), so
``flixpy.analysis.margins`` is always the module.

Conventions: frequencies in rad/s, phases in degrees, gains in dB; loops are
numbered from 1 or named ``"roll"``, ``"pitch"``, ``"yaw"`` (or by an input
label); Flixan's open-loop systems close with positive feedback
``u = +y`` (``closure_sign=+1``) and margins are those of the
negative-feedback loop transfer ``L = -closure_sign * G``.
"""

import numpy as _np

from .damp import DampRow, damp
from .frames import DampTable, margins_summary_frame
from .freq import default_grid
from .freq import system_freq_response as _system_freq_response
from .loops import loop_index as _loop_index
from .loops import loop_transfer as _loop_transfer
from .margins import Margins, loop_margins
from .margins import margins as _siso_margins
from .plots import bode_plot, nichols_plot, nyquist_plot, time_plot
from .sim import input_history as _input_history
from .sim import simulate
from .sim import time_grid as _time_grid
from .stepinfo import StepInfo, step_info
from .sweep import SweepResult, slosh_damping_boundary

__all__ = ["loop_margins", "all_loop_margins", "stability_margins", "Margins",
           "loop_frequency_response", "frequency_response", "default_grid",
           "time_response", "simulate", "step_info", "StepInfo", "damp", "DampRow", "DampTable",
           "margins_summary_frame",
           "slosh_damping_boundary", "SweepResult",
           "bode_plot", "nichols_plot", "nyquist_plot", "time_plot"]


def stability_margins(loop_transfer_system, omega=None) -> Margins:
    """Every stability margin of a SISO negative-feedback loop transfer.

    Parameters
    ----------
    loop_transfer_system : flixpy.System
        SISO ``L`` of the negative-feedback convention: the closed loop is
        ``1 + L = 0`` (critical point -1, i.e. -180 deg and 0 dB).
    omega : array_like, optional
        Frequency grid (rad/s) on which crossings are bracketed before they
        are refined; default :func:`default_grid` (``logspace(-3, 3, 44000)``).

    Returns
    -------
    Margins
        Every gain crossover with its phase margin, every phase crossover
        with its gain-increase or gain-reduction margin, resonance peaks,
        disk and vector margins, closed-loop stability; ``.table()`` prints
        them, ``.to_dict()`` gives JSON-ready data.

    See Also
    --------
    loop_margins : one loop of a multi-loop open-loop system.
    flixpy.analysis.margins.margins : the implementation.

    Examples
    --------
    >>> from flixpy import System
    >>> L = System("L", [[-1.0]], [[1.0]], [[4.0]], [[0.0]])    # 4 / (s + 1)
    >>> round(stability_margins(L).pm_deg, 3)
    104.478
    """
    return _siso_margins(loop_transfer_system, omega)


def all_loop_margins(open_loop_system, closure_sign: float = +1, omega=None) -> list:
    """Margins of every loop of a square open-loop system, one loop opened
    at a time with the others closed (what ``flixpy margins`` prints).

    Parameters
    ----------
    open_loop_system : flixpy.System
        As many inputs as outputs; input ``k`` and output ``k`` are the two
        ends of loop ``k`` broken at the actuator command (Flixan's
        "Open-Loop System at ...").
    closure_sign : {+1, -1}, optional
        Sign of the unity feedback closing the loops (Flixan: +1).
    omega : array_like, optional
        Frequency grid (rad/s); default :func:`default_grid`.

    Returns
    -------
    list of Margins
        One per loop, in loop order (``.loop``, ``.loop_name`` say which).

    Raises
    ------
    FlixpyError
        If the system is not square.
    """
    n = open_loop_system.n_inputs
    _loop_index(open_loop_system, 1)               # checks that it is square
    return [loop_margins(open_loop_system, k, closure_sign, omega) for k in range(1, n + 1)]


def loop_frequency_response(open_loop_system, loop, omega=None, closure_sign: float = +1,
                            raw: bool = False):
    """Frequency response across one opened loop, the other loops closed.

    Parameters
    ----------
    open_loop_system : flixpy.System
        Square open-loop system (see :func:`all_loop_margins`).
    loop : int or str
        1-based loop number, ``"roll"``/``"pitch"``/``"yaw"`` or an input
        label.
    omega : array_like, optional
        Frequencies (rad/s); default :func:`default_grid`.
    closure_sign : {+1, -1}, optional
    raw : bool, optional
        Return the response of the transfer ``G`` across the break instead
        of the negative-feedback loop transfer ``L = -closure_sign G``.

    Returns
    -------
    omega : ndarray, shape (N,)
    response : ndarray, shape (N,), complex
        ``L(j omega)`` (or ``G``); feed ``(label, omega, response)`` to
        :func:`bode_plot`, :func:`nichols_plot` or :func:`nyquist_plot`.
    """
    from .loops import close_other_loops

    w = default_grid() if omega is None else _np.asarray(omega, dtype=float)
    L = (close_other_loops(open_loop_system, loop, closure_sign) if raw
         else _loop_transfer(open_loop_system, loop, closure_sign))
    return w, _system_freq_response(L, w)[:, 0, 0]


def frequency_response(system, omega=None) -> _np.ndarray:
    """``G(jw) = C (jw I - A)^-1 B + D`` of any system, exact and fast.

    Parameters
    ----------
    system : flixpy.System
    omega : array_like, optional
        Frequencies (rad/s); default :func:`default_grid`.

    Returns
    -------
    ndarray, shape (len(omega), n_outputs, n_inputs), complex

    See Also
    --------
    flixpy.analysis.freq : the engine (block-diagonal modal evaluation with
        an accuracy check on every call).
    """
    return _system_freq_response(system, omega)


def time_response(system, t_end: float, dt: float = 0.01, steps=(), pulses=(),
                  method: str = "zoh"):
    """Response of a system to steps and square pulses on named inputs.

    Parameters
    ----------
    system : flixpy.System
        Normally a "Closed-Loop Simulation System at ...".
    t_end, dt : float
        The time grid ``0, dt, ..., t_end`` (s).
    steps : iterable of (input, amplitude, start)
        ``input`` by 1-based number or label (a unique piece of a label is
        enough); ``amplitude`` in the input's units (radians for attitude
        commands).
    pulses : iterable of (input, amplitude, start, duration)
    method : {"zoh", "foh"}, optional
        Input hold of the exact discretization (see :func:`simulate`).

    Returns
    -------
    t : ndarray, shape (N,)
    y : ndarray, shape (N, n_outputs)
        Outputs, in the system's output order (labels: ``system.outputs``).
    u : ndarray, shape (N, n_inputs)
        The input history.

    Examples
    --------
    A 1 deg pitch command at 1 s and the step-response figures of the pitch
    attitude::

        t, y, u = time_response(cl, 30.0, steps=[("Pitch Attitude Command", np.radians(1), 1.0)])
        info = step_info(t, y[:, 2], step_time=1.0)
    """
    t = _time_grid(t_end, dt)
    u = _input_history(system, t, steps, pulses)
    return t, simulate(system, t, u, method=method), u
