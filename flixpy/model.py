"""The model: state-space systems, matrices, and the systems file that holds them.

A :class:`System` is a continuous-time linear state-space model

    x' = A x + B u,    y = C x + D u

with a label for every input, state and output.  A :class:`Matrix` is a
named, titled real matrix (a TVC mixing matrix, LQR weights, a gain).  A
:class:`SystemsFile` holds systems by title and matrices by name; it is read
and written by :mod:`flixpy.systems_file` (HDF5 and text forms).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import FlixpyError, did_you_mean

__all__ = ["System", "Matrix", "SystemsFile", "signal_index", "control_name", "control_names"]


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

    def control_names(self) -> dict:
        """The python-control names :meth:`to_control` gives this system.

        Returns
        -------
        dict
            ``{"name": str, "inputs": [...], "states": [...], "outputs": [...]}``;
            the lists run parallel to :attr:`inputs`, :attr:`states` and
            :attr:`outputs`, so ``names["outputs"][i]`` is the name of the
            output labelled ``outputs[i]``.  See :func:`control_name` for the
            rule.
        """
        return {"name": control_name(self.title) or "sys",
                "inputs": control_names(self.inputs, "u"),
                "states": control_names(self.states, "x"),
                "outputs": control_names(self.outputs, "y")}

    def to_control(self):
        """Return a :class:`control.StateSpace` with named signals.

        A, B, C and D are passed unchanged (the round trip through
        :meth:`from_control` is exact).  Signal and system names follow
        :func:`control_name`: the label itself wherever python-control
        accepts it, unique within inputs, states and outputs.  The original
        labels stay reachable on the returned object as
        ``sys.flixpy_labels = {"title", "inputs", "states", "outputs"}``
        (parallel to ``sys.input_labels`` etc.) and from
        :meth:`control_names`.

        Returns
        -------
        control.StateSpace
            Continuous time (``dt = 0``).

        Examples
        --------
        >>> sys = flixpy.open_systems("Space_Plane_T82.h5").system(
        ...     "Closed-Loop Simulation System at T=82 sec").to_control()
        >>> k = sys.find_output("Accelerom # 1, (along Y), (ft/sec^2) Translat Accelerat")
        >>> sys.flixpy_labels["outputs"][k]
        'Accelerom # 1, (along Y), (ft/sec^2) Translat. Accelerat.'
        """
        import control

        names = self.control_names()
        sys = control.ss(self.A, self.B, self.C, self.D, 0, inputs=names["inputs"],
                         states=names["states"], outputs=names["outputs"],
                         name=names["name"])
        sys.flixpy_labels = {"title": self.title, "inputs": list(self.inputs),
                             "states": list(self.states), "outputs": list(self.outputs)}
        return sys

    @classmethod
    def from_control(cls, sys, title: str | None = None, inputs=None, states=None,
                     outputs=None, source: str = "", comments=()) -> "System":
        """A :class:`System` from a continuous-time python-control system.

        Parameters
        ----------
        sys : control.StateSpace or control.TransferFunction
            A transfer function is realized with ``control.ss`` first (its
            states are then that realization's).
        title : str, optional
            Default: the title recorded by :meth:`to_control`, else
            ``sys.name`` (unless it is python-control's generic ``sys[k]``).
        inputs, states, outputs : list of str, optional
            Labels.  Default: the original labels recorded by
            :meth:`to_control` (``sys.flixpy_labels``) when their counts
            still match, else python-control's signal names.
        source : str, optional
        comments : sequence of str, optional

        Returns
        -------
        System

        Raises
        ------
        FlixpyError
            For a discrete-time system or an object python-control cannot
            turn into a state-space system.
        """
        import control

        try:
            ss = sys if isinstance(sys, control.StateSpace) else control.ss(sys)
        except Exception as exc:
            raise FlixpyError(f"cannot make a state-space system of {type(sys).__name__}: "
                              f"{exc}") from None
        if ss.dt not in (0, None):
            raise FlixpyError(f"system '{ss.name}' is discrete-time (dt = {ss.dt}); "
                              "flixpy systems are continuous-time")
        rec = getattr(sys, "flixpy_labels", None) or {}

        def pick(given, key, own, count):
            if given is not None:
                return list(given)
            kept = rec.get(key)
            if kept is not None and len(kept) == count:
                return list(kept)
            return list(own)

        if title is None:
            title = rec.get("title") or ("" if _GENERIC_NAME.match(ss.name) else ss.name)
        A, B, C, D = (np.asarray(ss.A), np.asarray(ss.B), np.asarray(ss.C), np.asarray(ss.D))
        return cls(title, A, B, C, D,
                   inputs=pick(inputs, "inputs", ss.input_labels, ss.ninputs),
                   states=pick(states, "states", ss.state_labels, ss.nstates),
                   outputs=pick(outputs, "outputs", ss.output_labels, ss.noutputs),
                   source=source, comments=list(comments))

    def __repr__(self) -> str:
        """One line: title, sizes and stability (the matrices are in A, B, C, D)."""
        from .display import system_repr
        return system_repr(self)

    def _repr_html_(self) -> str:
        from .display import system_html
        return system_html(self)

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

    def __repr__(self) -> str:
        from .display import matrix_repr
        return matrix_repr(self)

    def _repr_html_(self) -> str:
        from .display import matrix_html
        return matrix_html(self)


def signal_index(labels, item, *, what: str, owner: str, aliases: dict | None = None) -> int:
    """0-based index of one signal among ``labels``, named the ways a user names it.

    Parameters
    ----------
    labels : list of str
        The labels of a system's inputs or outputs.
    item : int or str
        A 1-based number (an ``int`` or a string of digits), a label (case
        and runs of blanks ignored), an alias, or a piece of a label that
        matches exactly one label (``"Roll Attitude (phi)"``).
    what : str
        The signal in messages: ``"input"``, ``"output"``, ``"loop"``.
    owner : str
        The system's title, for messages.
    aliases : dict, optional
        Lower-case name -> 1-based number, tried after the labels
        (``roll``/``pitch``/``yaw`` for the loops of a 3-loop system).

    Raises
    ------
    FlixpyError
        When a number is out of range or a name matches no label or several;
        the message lists the closest labels.
    """
    count = len(labels)
    aliases = aliases or {}
    if isinstance(item, (bool, np.bool_)) or not isinstance(item, (int, np.integer, str)):
        raise FlixpyError(f"{what} must be a 1-based number or a label, got {item!r}")
    if isinstance(item, (int, np.integer)) or item.strip().isdigit():
        k = int(item)
        if not 1 <= k <= count:
            raise FlixpyError(f"{what} {k} does not exist: system '{owner}' has {what}s 1..{count} "
                              f"({what} numbers are 1-based)")
        return k - 1
    key = " ".join(item.split()).lower()
    norm = [" ".join(s.split()).lower() for s in labels]
    if key in norm:
        return norm.index(key)
    if key in aliases:
        return aliases[key] - 1
    part = [i for i, s in enumerate(norm) if key and key in s]
    if len(part) == 1:
        return part[0]
    if len(part) > 1:
        shown = ", ".join(f"{i + 1} '{labels[i]}'" for i in part[:8])
        raise FlixpyError(f"{what} '{item}' matches {len(part)} {what}s of system '{owner}': "
                          f"{shown}{', ...' if len(part) > 8 else ''}; give more of the label or its number")
    names = f"a number 1..{count}" + (f", {'/'.join(aliases)}" if aliases else "") + " or a label"
    raise FlixpyError(f"no {what} named '{item}' in system '{owner}': give {names}"
                      + did_you_mean(key, norm, show=lambda i: f"{i + 1} '{labels[i]}'", cutoff=0.4, n=4))


def _labels(labels, count, prefix, where, what):
    labels = [str(s) for s in (labels or [])]
    if not labels:
        return [f"{prefix} {i + 1}" for i in range(count)]
    if len(labels) != count:
        raise FlixpyError(f"{where}: {len(labels)} {what} labels for {count} {what}")
    return labels


#: Characters python-control gives a meaning inside signal names (0.10.2,
#: ``control/iosys.py``): ``'.'`` separates system and signal in
#: ``"sys.signal"`` specs and is refused in system, input and output names
#: (``_process_signal_list``, ``_name_or_default``); a leading ``'-'`` negates a
#: spec (``_parse_spec``); ``name[i:j]`` selects a slice of ``name[k]`` signals
#: (``_find_signals``).
_SLICE_LIKE = re.compile(r"^([\w$]+)\[(\d*):(\d*)\]$")
_DECIMAL_POINT = re.compile(r"(?<=\d)\.(?=\d)")
#: python-control's name for an unnamed system (``sys[3]``).
_GENERIC_NAME = re.compile(r"^sys\[\d*\]$")


def control_name(label: str) -> str:
    """A python-control signal (or system) name made from a flixpy label.

    The label is kept wherever python-control 0.10.2 accepts it and reads
    it back as one signal; otherwise the least change that makes it so:

    1. runs of blanks (tabs, line breaks) become one space, and the ends are
       stripped;
    2. a decimal point between digits becomes ``p`` (``0.5 Hz`` ->
       ``0p5 Hz``); every other ``'.'`` is dropped (``Translat. Accelerat.``
       -> ``Translat Accelerat``): python-control refuses ``'.'`` in system,
       input and output names because ``"sys.signal"`` addresses a signal of
       a subsystem;
    3. a leading ``'-'`` becomes ``minus `` (python-control reads
       ``"-sys.y"`` as the negated signal);
    4. a name of the form ``base[i:j]`` gets ``_`` for ``:`` (python-control
       reads it as the slice ``base[i]`` ... ``base[j-1]``).

    python-control accepts ``'.'`` in state names, but the same rule is
    applied to states, inputs and outputs, so one rule explains every name.
    An empty result is returned as ``""``; :func:`control_names` replaces it
    and makes names unique (python-control keeps signals in a
    ``{name: index}`` dictionary: a repeated name would silently hide a
    signal).

    Parameters
    ----------
    label : str

    Returns
    -------
    str
    """
    name = " ".join(str(label).split())
    name = _DECIMAL_POINT.sub("p", name).replace(".", "")
    name = " ".join(name.split())
    if name.startswith("-"):
        name = ("minus " + name.lstrip("-")).strip()
    m = _SLICE_LIKE.match(name)
    if m:
        name = f"{m.group(1)}[{m.group(2)}_{m.group(3)}]"
    return name


def control_names(labels, prefix: str = "s") -> list[str]:
    """python-control names for a list of labels: :func:`control_name` of
    each, unique.

    An empty name becomes python-control's default ``prefix[i]`` (0-based,
    e.g. ``u[0]``).  A repeated name gets `` #2``, `` #3``, ... in order of
    appearance (skipping any number another label already uses).

    Parameters
    ----------
    labels : sequence of str
    prefix : str, optional
        ``"u"`` for inputs, ``"x"`` for states, ``"y"`` for outputs.

    Returns
    -------
    list of str
        Parallel to ``labels``.
    """
    base = [control_name(s) or f"{prefix}[{i}]" for i, s in enumerate(labels)]
    taken = set(base)
    seen: set[str] = set()
    out = []
    for name in base:
        if name in seen:
            k = 2
            while f"{name} #{k}" in taken:
                k += 1
            name = f"{name} #{k}"
            taken.add(name)
        seen.add(name)
        out.append(name)
    return out


def _missing(message: str, key: str, known: list[str]) -> FlixpyError:
    return FlixpyError(message + did_you_mean(key, known, none="the systems file has none"))


class SystemsFile:
    """Systems by title and matrices by name, in the order they were stored."""

    def __init__(self, systems=(), matrices=(), path: str | os.PathLike | None = None):
        self.path = Path(path) if path is not None else None
        #: the generation the file read carried and its content matched
        #: (None: not read from a file, written before generations, or edited)
        self.generation: str | None = None
        self.systems: dict[str, System] = {}
        self.matrices: dict[str, Matrix] = {}
        for s in systems:
            self.put_system(s)
        for m in matrices:
            self.put_matrix(m)

    # -- access ---------------------------------------------------------------
    @property
    def titles(self) -> list[str]:
        """Titles of the systems."""
        return list(self.systems)

    @property
    def names(self) -> list[str]:
        """Names of the matrices."""
        return list(self.matrices)

    def system(self, title: str) -> System:
        """The system with this title; :class:`FlixpyError` if there is none."""
        if title in self.systems:
            return self.systems[title]
        raise _missing(f"no system titled '{title}'", title, self.titles)

    def matrix(self, name: str) -> Matrix:
        """The matrix with this name (``I<n>`` is not stored: see
        :func:`flixpy.programs.connect.via_matrix`)."""
        if name in self.matrices:
            return self.matrices[name]
        raise _missing(f"no matrix named {name}", name, self.names)

    def matrix_by_title(self, title: str) -> Matrix:
        for m in self.matrices.values():
            if m.title == title:
                return m
        raise _missing(f"no matrix titled '{title}'", title, [m.title for m in self.matrices.values()])

    def has_system(self, title: str) -> bool:
        return title in self.systems

    # -- change ---------------------------------------------------------------
    def put_system(self, system: System) -> None:
        """Store a system, replacing one of the same title."""
        self.systems.pop(system.title, None)
        self.systems[system.title] = system

    def put_matrix(self, matrix: Matrix) -> None:
        """Store a matrix, replacing one of the same name or the same title."""
        for name, m in list(self.matrices.items()):
            if name == matrix.name or m.title == matrix.title:
                del self.matrices[name]
        self.matrices[matrix.name] = matrix

    def __repr__(self) -> str:
        from .display import systems_file_repr
        return systems_file_repr(self)

    def _repr_html_(self) -> str:
        from .display import systems_file_html
        return systems_file_html(self)
