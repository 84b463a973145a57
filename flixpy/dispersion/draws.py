"""The values of the dispersed parameters, case by case.

A dispersion run has ``N`` Monte Carlo draws and ``m`` vertex parameters;
every draw is run at each of the ``2**m`` corners, so the run has
``N * 2**m`` cases.  Case ``k`` is draw ``j = k // 2**m`` at corner
``c = k % 2**m``; bit ``i`` of ``c`` puts the ``i``-th vertex parameter at
its high end (1) or low end (0).  Without vertex parameters case ``k`` is
draw ``k``.

Draw ``j`` of the parameter on parameter line ``p`` (counted from 0, vertex
lines included) comes from its own random stream,
``numpy.random.SeedSequence(seed, spawn_key=(j, p))`` -- the ``p``-th child
of the stream spawned for case (draw) ``j`` from the base seed -- so a
case's values depend on the seed and on its own number only: not on the
number of workers, the order the cases run in, or which cases run at all
(the rule RocketPy had to learn, PR #1071).

Distributions of the delta (docs/dispersions.md): uniform on ``[low,
high]``; normal with standard deviation ``sigma``, truncated to ``+-T
sigma`` by inverting the normal CDF on ``[Phi(-T), Phi(T)]``; vertex
``low`` or ``high``.  The value is ``nominal + delta`` or, for a relative
line, ``nominal * (1 + delta)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ndtr, ndtri

from ..datasets import DispersedParameter
from ..errors import FlixpyError
from ..limits import MAX_CASES
from ..parameters import Parameter

__all__ = ["Dispersed", "CasePlan", "delta", "stream"]


def stream(seed: int, draw: int, line_index: int) -> np.random.Generator:
    """The random stream of parameter line ``line_index`` in draw ``draw``."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(draw, line_index)))


def delta(spec: DispersedParameter, rng: np.random.Generator) -> float:
    """One random delta of a uniform or normal line (fraction if relative)."""
    if spec.distribution == "uniform":
        return float(spec.low + (spec.high - spec.low) * rng.random())
    if spec.distribution == "normal":
        u = rng.random()
        if spec.truncation is None:
            return float(spec.sigma * ndtri(u)) if u > 0 else float(-np.inf)
        lo = ndtr(-spec.truncation)
        return float(spec.sigma * ndtri(lo + u * (1.0 - 2.0 * lo)))
    raise ValueError(f"no random delta for a {spec.distribution} line")


@dataclass(frozen=True)
class Dispersed:
    """A parameter line resolved against the input file: what it changes
    (``parameter``), how (``spec``) and its nominal value."""

    parameter: Parameter
    spec: DispersedParameter
    nominal: float
    index: int                         # the line's position among the parameter lines

    @property
    def name(self) -> str:
        """The parameter as its line names it: ``kind 'title' field``."""
        return self.parameter.label

    def value(self, d: float) -> float:
        """The parameter's value for delta ``d``."""
        return self.nominal * (1.0 + d) if self.spec.relative else self.nominal + d


@dataclass(frozen=True)
class CasePlan:
    """How the cases of a run are numbered (module docstring)."""

    lines: tuple                       # of Dispersed, in file order
    seed: int
    n_draws: int

    @classmethod
    def of(cls, lines, seed, n_draws) -> "CasePlan":
        for d in lines:
            if d.spec.relative and d.nominal == 0.0:
                raise FlixpyError(f"{d.spec.field}: a relative (%) dispersion of a value that is 0 "
                                  "changes nothing; give the delta in the field's units",
                                  line=d.spec.line)
        n, corners = int(n_draws), 1
        if n > MAX_CASES:
            raise FlixpyError(f"{n} cases is beyond the limit of {MAX_CASES} cases of one run "
                              "(docs/dispersions.md)")
        for d in lines:
            if d.spec.distribution == "vertex":
                corners *= 2
                if n * corners > MAX_CASES:
                    raise FlixpyError(f"{d.spec.field}: {n} draws at the {corners} corners of the vertex "
                                      f"lines up to this one are {n * corners} cases, beyond the limit "
                                      f"of {MAX_CASES} cases of one run (docs/dispersions.md)",
                                      line=d.spec.line)
        return cls(tuple(lines), int(seed or 0), n)

    @property
    def vertex(self) -> tuple:
        return tuple(d for d in self.lines if d.spec.distribution == "vertex")

    @property
    def corners(self) -> int:
        return 2 ** len(self.vertex)

    @property
    def n_cases(self) -> int:
        return self.n_draws * self.corners

    def split(self, k: int) -> tuple[int, int]:
        """(draw, corner) of case ``k``."""
        if not 0 <= k < self.n_cases:
            raise FlixpyError(f"case {k}: the run has cases 0 to {self.n_cases - 1}")
        return divmod(k, self.corners)

    def values(self, k: int) -> np.ndarray:
        """The value of every parameter line in case ``k``, in file order."""
        j, c = self.split(k)
        out = np.empty(len(self.lines))
        bit = 0
        for i, d in enumerate(self.lines):
            if d.spec.distribution == "vertex":
                out[i] = d.value(d.spec.high if (c >> bit) & 1 else d.spec.low)
                bit += 1
            else:
                out[i] = d.value(delta(d.spec, stream(self.seed, j, d.index)))
        return out
