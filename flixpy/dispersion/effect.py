"""Whether a dispersed parameter changes the analysed system at all.

A parameter line whose whole range leaves the system the run analyses
unchanged (a mode slope at a sensor that does not sense that component, a
coefficient of a block nothing reads) adds nothing to the run but a column
of noise that the statistics may name among the worst cases' parameters.
:func:`ineffective_lines` finds such lines before the run: it rebuilds the
analysed system (:class:`~flixpy.runner.Rebuilder`) with the line at each end
of its range and the others nominal (at most two rebuilds per line), and
calls the line ineffective when both are the nominal system exactly (the
same A, B, C, D to the last bit).  Before calling it so it rules out an
effect that the other lines' nominal values hide (a gain that is 0 at
nominal and dispersed on its own line): two more rebuilds, with every other
line at the end of its range farther from nominal, must also give the same
system at both ends of this line.  A rebuild that fails (a value the
programs refuse) counts as an effect: such a case fails with its message.
"""

from __future__ import annotations

import numpy as np

from ..parameters import apply
from ..runner import Rebuilder
from .draws import Dispersed

__all__ = ["range_ends", "ineffective_lines", "UNTRUNCATED_SIGMAS"]

#: Where the range of a normal line without truncation is probed: +-3 sigma.
UNTRUNCATED_SIGMAS = 3.0


def range_ends(d: Dispersed) -> tuple[float, float]:
    """The parameter's values at the two ends of its line's range: ``LOW`` and ``HIGH`` of a
    uniform or vertex line, ``+-T sigma`` of a normal truncated at ``T`` sigma and
    ``+-3 sigma`` (:data:`UNTRUNCATED_SIGMAS`) of one that is not."""
    s = d.spec
    if s.distribution == "normal":
        t = s.truncation if s.truncation is not None else UNTRUNCATED_SIGMAS
        return d.value(-t * s.sigma), d.value(t * s.sigma)
    return d.value(s.low), d.value(s.high)


def _same(a, b) -> bool:
    """The same state-space matrices, bit for bit (NaN never equal: an effect)."""
    return all(x.shape == y.shape and np.array_equal(x, y)
               for x, y in zip((a.A, a.B, a.C, a.D), (b.A, b.B, b.C, b.D)))


def _system(rb: Rebuilder, system: str, values: list):
    """The analysed system rebuilt with ``values`` ((parameter, value) pairs), or None
    when it cannot be built with them."""
    try:
        return rb.build(*apply(rb.inp, values)).system(system)
    except Exception:                   # noqa: BLE001 - a refused value is an effect
        return None


def ineffective_lines(rb: Rebuilder, system: str, lines) -> list[Dispersed]:
    """The parameter lines whose range leaves ``system`` unchanged (module docstring).

    Parameters
    ----------
    rb : Rebuilder
        The input file, up to ``system``.
    system : str
        The title of the analysed system.
    lines : sequence of Dispersed
        The resolved parameter lines, in file order.

    Returns
    -------
    list of Dispersed
        The ineffective lines, in file order (empty: every line changes the system).
    """
    nominal = rb.nominal.system(system)
    lines = list(lines)
    far = [(d.parameter, max(range_ends(d), key=lambda v, n=d.nominal: abs(v - n))) for d in lines]
    out = []
    for i, d in enumerate(lines):
        ends = range_ends(d)
        changed = False
        for v in ends:
            s = _system(rb, system, [(d.parameter, v)])
            if s is None or not _same(s, nominal):
                changed = True
                break
        if changed:
            continue
        others = far[:i] + far[i + 1:]
        if others:
            a, b = (_system(rb, system, others + [(d.parameter, v)]) for v in ends)
            if a is None or b is None or not _same(a, b):
                continue
        out.append(d)
    return out
