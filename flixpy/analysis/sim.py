"""Linear time simulation of state-space systems, with exact discretization.

:func:`simulate` integrates ``x' = A x + B u, y = C x + D u`` on a uniform
time grid by the EXACT discretization of the continuous system for an input
history that is

- ``"zoh"`` (default): piecewise constant, ``u(t) = u[k]`` on
  ``[t[k], t[k+1])`` (zero-order hold).  Steps and square pulses whose edges
  fall on grid points are reproduced exactly, so this is the default for the
  attitude-step and wind-gust-pulse simulations of the seed (Section 8).
- ``"foh"``: piecewise linear between the samples (first-order hold, the
  interpolation of ``scipy.signal.lsim`` and ``control.forced_response``).

The discrete matrices are scipy's (:func:`scipy.signal.cont2discrete`, one
matrix exponential of an augmented matrix, no numerical integration), with
``Phi = e^(A dt)``, ``G1 = int_0^dt e^(A s) ds B`` and ``G2`` the response to
a unit ramp over one step::

    ZOH:  x[k+1] = Phi x[k] + G1 u[k]
    FOH:  x[k+1] = Phi x[k] + (G1 - G2) u[k] + G2 u[k+1]

The result is exact (to rounding) for any A: unstable, defective, or with
eigenvalues at the origin (the rigid-body attitude integrators).

Signal builders :func:`step` and :func:`pulse` make input histories;
:func:`select` finds inputs or outputs by label or 1-based index.
:func:`modes` and :func:`stability` summarize the eigenvalues of a closed
loop (least-damped modes, stable yes/no).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import scipy.signal

from ..errors import FlixpyError
from ..model import System, signal_index
from ..spectrum import spectrum

__all__ = ["simulate", "discretize", "step", "pulse", "select", "input_history",
           "is_angle_label", "modes", "Mode", "stability", "Stability", "time_grid",
           "settling_bound", "simulate_many", "is_command_label", "commanded_outputs"]


# ---------------------------------------------------------------------------
# time grid and discretization

def time_grid(t_end: float, dt: float) -> np.ndarray:
    """Uniform grid ``0, dt, 2 dt, ..., t_end`` (``t_end`` rounded to a step).

    Raises
    ------
    FlixpyError
        If ``dt`` or ``t_end`` is not a positive finite number.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise FlixpyError(f"time step must be a positive number of seconds, got {dt!r}")
    if not (np.isfinite(t_end) and t_end > 0):
        raise FlixpyError(f"end time must be a positive number of seconds, got {t_end!r}")
    n = int(round(t_end / dt))
    if n < 1:
        raise FlixpyError(f"end time {t_end:g} s is shorter than one time step {dt:g} s")
    if n > 50_000_000:
        raise FlixpyError(f"{n} time steps is too many; use a larger time step")
    return np.arange(n + 1) * float(dt)


def _uniform_step(t: np.ndarray) -> float:
    if t.ndim != 1 or t.size < 2:
        raise FlixpyError(f"time vector must be 1-D with at least 2 points, got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise FlixpyError("time vector contains NaN or infinite values")
    d = np.diff(t)
    dt = (t[-1] - t[0]) / (t.size - 1)
    if dt <= 0 or np.max(np.abs(d - dt)) > 1e-6 * dt + 1e-12 * max(abs(t[0]), abs(t[-1])):
        raise FlixpyError("time vector must be uniformly spaced and increasing "
                          f"(steps range from {d.min():.6g} to {d.max():.6g} s)")
    return float(dt)


def discretize(A, B, dt: float, method: str = "zoh"):
    """Exact discrete-time matrices of ``x' = A x + B u`` for one step ``dt``.

    Parameters
    ----------
    A, B : ndarray
        Shapes (n, n), (n, m).
    dt : float
        Time step in seconds.
    method : {"zoh", "foh"}
        Input hold between samples.

    Returns
    -------
    Phi, G1, G2 : ndarray
        ``x[k+1] = Phi x[k] + G1 u[k] + G2 (u[k+1] - u[k])``; ``G2`` is zero
        for ``"zoh"``.
    """
    if method not in ("zoh", "foh"):
        raise FlixpyError(f"hold method must be 'zoh' or 'foh', got {method!r}")
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n, m = B.shape
    # with C = I and D = 0 the discrete D is G2; scipy's FOH state is x - G2 u,
    # so its B is G1 - G2 + Phi G2
    Phi, Bd, _C, G2, _dt = scipy.signal.cont2discrete((A, B, np.eye(n), np.zeros((n, m))), dt,
                                                       method=method)
    if method == "zoh":
        return Phi, Bd, np.zeros((n, m))
    return Phi, Bd + G2 - Phi @ G2, G2


def simulate(system: System, t, u, x0=None, method: str = "zoh",
             return_states: bool = False):
    """Response of a linear system to an input history.

    Parameters
    ----------
    system : System
        Continuous-time state-space system.
    t : array_like, shape (N,)
        Uniformly spaced, increasing times in seconds (``t[0]`` need not be 0).
    u : array_like, shape (N, m)
        Input history, one column per system input (a 1-D array is accepted
        for a single-input system).
    x0 : array_like, shape (n,), optional
        Initial state at ``t[0]`` (default zero).
    method : {"zoh", "foh"}, optional
        Hold between samples, see the module docstring (default ``"zoh"``).
    return_states : bool, optional
        Also return the state history.

    Returns
    -------
    y : ndarray, shape (N, p)
        Output history.
    x : ndarray, shape (N, n)
        State history (only when ``return_states``).

    Raises
    ------
    FlixpyError
        For a non-uniform time vector or inputs of the wrong shape.
    """
    t = np.asarray(t, dtype=float)
    dt = _uniform_step(t)
    N = t.size
    n, m = system.n_states, system.n_inputs
    u = np.asarray(u, dtype=float)
    if u.ndim == 1 and m == 1 and u.size == N:
        u = u.reshape(N, 1)
    if u.ndim == 1 and N == 1:
        u = u.reshape(1, -1)
    if u.shape != (N, m):
        raise FlixpyError(f"system '{system.title}': input history has shape {u.shape}, "
                          f"expected ({N}, {m}) (one row per time, one column per input)")
    if not np.all(np.isfinite(u)):
        raise FlixpyError("input history contains NaN or infinite values")
    x = np.zeros((N, n))
    if x0 is not None:
        x0 = np.asarray(x0, dtype=float).ravel()
        if x0.size != n:
            raise FlixpyError(f"system '{system.title}': initial state has {x0.size} "
                              f"values, expected {n}")
        x[0] = x0
    if n:
        _march(x, discretize(system.A, system.B, dt, method), u, method)
    with np.errstate(over="ignore", invalid="ignore"):
        y = x @ system.C.T + u @ system.D.T
    return (y, x) if return_states else y


def _march(x, discrete, u, method):
    """``x[k+1] = Phi x[k] + drive[k]`` in place: ``x`` (N, n) and ``u``
    (N, m) for one run, or (N, r, n) and (N, r, m) for a batch of r runs;
    the initial states in ``x[0]``."""
    Phi, G1, G2 = discrete
    drive = u[:-1] @ G1.T
    if method == "foh":
        drive += (u[1:] - u[:-1]) @ G2.T
    PhiT = Phi.T
    # the rows as a list of views once, the product written in place: the
    # same arithmetic as x[k + 1] = x[k] @ PhiT + drive[k], 2.5 times faster
    # (indexing the arrays again at every step cost more than the product)
    xs, ds, mul = list(x), list(drive), np.matmul
    with np.errstate(over="ignore", invalid="ignore"):
        for k in range(len(ds)):
            nxt = xs[k + 1]
            mul(xs[k], PhiT, out=nxt)
            nxt += ds[k]


def simulate_many(system: System, t, inputs, method: str = "zoh") -> list:
    """Responses of one system to several input histories from rest, in one
    pass over the time grid (each step advances every run: the same
    arithmetic as :func:`simulate` per run, for about the cost of one).

    Parameters
    ----------
    system : System
    t : array_like, shape (N,)
        Uniformly spaced times.
    inputs : sequence of array_like, each shape (N, m)
    method : {"zoh", "foh"}, optional

    Returns
    -------
    list of ndarray, each shape (N, p)
        The output history of each input history, in order.
    """
    t = np.asarray(t, dtype=float)
    dt = _uniform_step(t)
    N, n, m = t.size, system.n_states, system.n_inputs
    us = [np.asarray(u, dtype=float) for u in inputs]
    for u in us:
        if u.shape != (N, m):
            raise FlixpyError(f"system '{system.title}': input history has shape {u.shape}, "
                              f"expected ({N}, {m}) (one row per time, one column per input)")
        if not np.all(np.isfinite(u)):
            raise FlixpyError("input history contains NaN or infinite values")
    if not us:
        return []
    U = np.stack(us, axis=1)                         # (N, r, m)
    X = np.zeros((N, len(us), n))
    if n:
        _march(X, discretize(system.A, system.B, dt, method), U, method)
    with np.errstate(over="ignore", invalid="ignore"):
        Y = X @ system.C.T + U @ system.D.T
    return [Y[:, i, :] for i in range(len(us))]


# ---------------------------------------------------------------------------
# signals

def _tol(t) -> float:
    t = np.asarray(t, dtype=float)
    span = float(np.max(np.abs(t))) if t.size else 1.0
    return 1e-9 * max(span, 1.0)


def step(t, start: float = 0.0, amplitude: float = 1.0) -> np.ndarray:
    """Step of ``amplitude`` at time ``start``: ``amplitude`` for ``t >= start``.

    Parameters
    ----------
    t : array_like
        Times in seconds.
    start : float
        Step time in seconds.
    amplitude : float
        Step size, in the units of the input it drives.

    Returns
    -------
    ndarray, same shape as ``t``
    """
    t = np.asarray(t, dtype=float)
    return np.where(t >= start - _tol(t), float(amplitude), 0.0)


def pulse(t, start: float, duration: float, amplitude: float = 1.0) -> np.ndarray:
    """Square pulse: ``amplitude`` for ``start <= t < start + duration``.

    With the zero-order hold of :func:`simulate` and edges on grid points the
    pulse lasts exactly ``duration`` seconds (e.g. the seed's 30 ft/s wind
    gust of 5 s).

    Raises
    ------
    FlixpyError
        If ``duration`` is not positive.
    """
    if not (np.isfinite(duration) and duration > 0):
        raise FlixpyError(f"pulse duration must be positive, got {duration!r}")
    t = np.asarray(t, dtype=float)
    tol = _tol(t)
    return np.where((t >= start - tol) & (t < start + duration - tol), float(amplitude), 0.0)


# ---------------------------------------------------------------------------
# signal selection

def select(system: System, names_or_indices, which: str = "outputs") -> list[int]:
    """0-based indices of inputs or outputs given by label or 1-based number.

    Parameters
    ----------
    system : System
    names_or_indices : int, str or sequence of them
        Each item is a 1-based number (an ``int`` or a string of digits), a
        label (case-insensitive, surrounding blanks ignored), or a piece of a
        label that matches exactly one label (e.g. ``"Roll Attitude (phi)"``).
    which : {"outputs", "inputs"}

    Returns
    -------
    list of int

    Raises
    ------
    FlixpyError
        When a number is out of range or a name matches no label or several;
        the message lists the closest labels.
    """
    if which not in ("outputs", "inputs"):
        raise FlixpyError(f"which must be 'outputs' or 'inputs', got {which!r}")
    labels = system.outputs if which == "outputs" else system.inputs
    if isinstance(names_or_indices, (str, int, np.integer)):
        names_or_indices = [names_or_indices]
    return [signal_index(labels, item, what=which[:-1], owner=system.title)
            for item in names_or_indices]


_ANGLE_UNIT = re.compile(r"\brad(ians?)?\b", re.IGNORECASE)


def is_angle_label(label: str) -> bool:
    """True when a signal label states radians (``rad``, ``radians``, ``rad/sec``)."""
    return bool(_ANGLE_UNIT.search(label))


_COMMAND = re.compile(r"^(?P<what>.*?)\b(command|cmd)\b", re.IGNORECASE)
_PARENS = re.compile(r"\([^()]*\)")


def _words(text: str) -> list[str]:
    return re.findall(r"[a-z0-9]+", _PARENS.sub(" ", text).lower())


def is_command_label(label: str) -> bool:
    """True when an input label names a command (``Pitch Attitude Command
    (rad)``): the word ``command`` or ``cmd`` after what it commands."""
    m = _COMMAND.match(label)
    return bool(m and _words(m.group("what")))


def commanded_outputs(system: System, inputs) -> dict:
    """The outputs that command inputs command: ``{output index: input
    index}`` (0-based).

    An input labelled ``<quantity> Command ...`` commands the outputs whose
    label, without its parenthesized parts, begins with ``<quantity>``:
    ``Pitch Attitude Command (rad)`` commands ``Pitch Attitude (thet)
    (radians)``, not ``Pitch Rate (q-body)`` nor ``Roll Attitude (phi)``.
    Step metrics (rise, settling, overshoot) belong to these outputs; the
    others respond to the command only through coupling.
    """
    out = {}
    for j in inputs:
        m = _COMMAND.match(system.inputs[j])
        what = _words(m.group("what")) if m else []
        if not what:
            continue
        for i, lab in enumerate(system.outputs):
            if _words(lab)[:len(what)] == what:
                out.setdefault(i, j)
    return out


def label_in_degrees(label: str) -> str:
    """The label of a signal converted from radians to degrees:
    ``Pitch Attitude (thet) (radians)`` -> ``Pitch Attitude (thet) (deg)``."""
    return _ANGLE_UNIT.sub("deg", label)


def input_history(system: System, t, steps=(), pulses=()) -> np.ndarray:
    """Input history (len(t), m) from steps and pulses, summed per input.

    Parameters
    ----------
    system : System
    t : array_like
    steps : iterable of (input, amplitude, start)
        ``input`` by label or 1-based number (see :func:`select`).
    pulses : iterable of (input, amplitude, start, duration)
    """
    t = np.asarray(t, dtype=float)
    u = np.zeros((t.size, system.n_inputs))
    for inp, amp, start in steps:
        (j,) = select(system, [inp], "inputs")
        u[:, j] += step(t, start, amp)
    for inp, amp, start, dur in pulses:
        (j,) = select(system, [inp], "inputs")
        u[:, j] += pulse(t, start, dur, amp)
    return u


# ---------------------------------------------------------------------------
# closed-loop modes

@dataclass
class Mode:
    """One eigenvalue (or complex pair, listed once with ``imag >= 0``)."""

    eigenvalue: complex
    frequency_rad_s: float        # natural frequency |lambda|
    damping: float                # -Re(lambda) / |lambda|; 1 for lambda = 0

    def to_dict(self) -> dict:
        return {"real": float(self.eigenvalue.real), "imag": float(self.eigenvalue.imag),
                "frequency_rad_s": self.frequency_rad_s, "damping": self.damping}


def modes(system: System) -> list[Mode]:
    """Modes of a system sorted from the least damped, origin modes left out.

    Eigenvalues classified at the origin by
    :func:`flixpy.spectrum.spectrum` (within their own error
    bound of zero) are neutral rigid-body integrators (altitude,
    cross-range) and are not listed.  A complex pair is listed once
    (positive imaginary part).
    """
    sp = spectrum(system.A, vectors=False)
    out = []
    for e, kind in zip(sp.eigenvalues, sp.kind):
        if kind == "origin" or e.imag < 0:
            continue
        w = float(abs(e))
        out.append(Mode(complex(e), w, float(-e.real / w)))
    out.sort(key=lambda md: (md.damping, md.frequency_rad_s))
    return out


@dataclass
class Stability:
    """Stability of a system from its classified eigenvalues
    (:func:`flixpy.spectrum.spectrum`)."""

    stable: bool
    max_real: float               # largest real part of the eigenvalues not at the origin
    neutral: int                  # eigenvalues at the origin (neutral, not judged)
    unstable: int                 # eigenvalues with a positive real part (beyond their error)
    marginal: int = 0             # eigenvalues on the imaginary axis away from the origin
    verdict: str = "stable"       # "stable", "marginal" or "unstable"

    def to_dict(self) -> dict:
        return {"stable": self.stable, "verdict": self.verdict, "max_real": self.max_real,
                "neutral": self.neutral, "unstable": self.unstable, "marginal": self.marginal}


def stability(system: System) -> Stability:
    """The shared stability decision (:mod:`flixpy.spectrum`).

    Stable when no eigenvalue is unstable or on the imaginary axis; each is
    judged against its own error bound, not a threshold relative to
    ``||A||``.  Eigenvalues at the origin belong to uncontrolled integrators
    such as the altitude of the seed's closed-loop systems; they are counted
    as ``neutral`` and do not make the system unstable.
    """
    sp = spectrum(system.A, vectors=False)
    return Stability(stable=sp.stable, max_real=sp.max_real, neutral=sp.n_origin,
                     unstable=sp.n_unstable, marginal=sp.n_axis, verdict=sp.verdict)


# ---------------------------------------------------------------------------
# how long a step response takes to settle, from the modes

def settling_bound(system: System, amplitudes, outputs, band: float = 0.02) -> list:
    """Time after a step of the inputs by which each output has settled, a
    bound from the modal expansion of the step response.

    For ``x' = A x + B u``, ``y = C x + D u`` and a step ``u = a`` at ``t = 0``
    from rest, with ``A`` diagonalizable (right and left eigenvectors ``x_k``,
    ``y_k`` of the shared :func:`~flixpy.spectrum.spectrum`)::

        y(t) = y_ss + sum_k c_k exp(l_k t),   c_k = C x_k (y_k^H B a) / (y_k^H x_k) / l_k

    so ``|y(t) - y_ss| <= sum_k |c_k| exp(Re l_k t)``, which decreases in ``t``.
    The time where that sum falls to ``band * |y_ss|`` bounds the settling
    time into the band (MATLAB's ``stepinfo`` definition, the band relative
    to the final value) from above: after it the response never leaves the
    band again.

    Parameters
    ----------
    system : System
    amplitudes : array_like, shape (m,)
        The step of every input (0 for inputs that stay at rest).
    outputs : sequence of int
        0-based output indices.
    band : float, optional
        Settling band as a fraction of ``|y_ss|`` (default 2 %).

    Returns
    -------
    list of float or None
        Seconds after the step, per output; None where the output does not
        settle to a nonzero value: the system has an unstable or undamped
        mode, a mode at the origin drives the output (a ramp), or its final
        value is 0.
    """
    a = np.asarray(amplitudes, dtype=float).ravel()
    sp = spectrum(system.A, vectors=True)
    if sp.n_unstable or sp.n_axis:
        return [None for _ in outputs]
    X, Y, lam = sp._right, sp._left, sp.eigenvalues
    yx = np.sum(Y.conj() * X, axis=0)
    r = (system.C @ X) * ((Y.conj().T @ (system.B @ a)) / yx)[None, :]       # residues (p, n)
    origin = sp.kind == "origin"
    c = r[:, ~origin] / lam[~origin]
    decay = lam[~origin].real
    y_ss = (system.D @ a) - c.sum(axis=1).real
    out = []
    for i in outputs:
        ci = np.abs(c[i])
        scale = ci.sum() + abs(y_ss[i])
        target = band * abs(y_ss[i])
        if np.any(np.abs(r[i, origin]) > 1e-12 * max(scale, 1e-300)) or not target > 0:
            out.append(None)
            continue

        def excess(tau, ci=ci):
            return float(np.sum(ci * np.exp(decay * tau))) - target

        if excess(0.0) <= 0:
            out.append(0.0)
            continue
        lo, hi = 0.0, 1.0
        while excess(hi) > 0 and hi < 1e9:
            lo, hi = hi, 2.0 * hi
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if excess(mid) > 0 else (lo, mid)
        out.append(hi)
    return out
