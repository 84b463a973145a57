"""Filter shapes of transfer-function blocks, read from and written to coefficients.

A tuner frees a filter's natural frequency or damping, not its polynomial
coefficients.  Each shape here is recognized from a block's numerator and
denominator (highest power first, as in the ``.Inp`` file) and maps its
parameters to coefficients and back:

============  ==========================================  =======================
shape         transfer function                           parameters
============  ==========================================  =======================
``lowpass2``  ``k wn^2 / (s^2 + 2 zeta wn s + wn^2)``     ``wn``, ``zeta``
``notch``     ``k (s^2 + 2 zeta_num wn s + wn^2) /``      ``wn``, ``zeta_num``,
              ``(s^2 + 2 zeta_den wn s + wn^2)``          ``zeta_den``
``leadlag``   ``k (s/zero + 1) / (s/pole + 1)``           ``zero``, ``pole``
``lowpass1``  ``k w / (s + w)``                           ``w``
============  ==========================================  =======================

The factor ``k`` (the block's gain at ``s = 0``) and the leading
denominator coefficient are kept as the block has them; frequencies are in
rad/s.  A numerator padded with leading zeros to the denominator's length
(as Flixan writes ``Numer 0.0 0.0 34.81``) stays padded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import FlixpyError

__all__ = ["SHAPES", "FREQUENCIES", "Shape", "identify", "parameters", "coefficients"]


def _close(a: float, b: float, rtol: float = 1e-9) -> bool:
    return abs(a - b) <= rtol * max(abs(a), abs(b))


def _strip(num: list[float], den: list[float]):
    """(numerator without leading zeros, padding length, denominator made monic, scale)."""
    lead = den[0]
    k = 0
    while k < len(num) - 1 and num[k] == 0.0:
        k += 1
    return [c / lead for c in num[k:]], k, [c / lead for c in den], lead


@dataclass(frozen=True)
class Shape:
    """A filter shape: its name, parameter names and the structure it needs."""

    name: str
    params: tuple[str, ...]
    num_order: int
    den_order: int
    text: str

    def read(self, num: list[float], den: list[float]) -> dict | None:
        """The parameters of a block of this shape (None if the block is not one)."""
        if len(den) - 1 != self.den_order or den[0] == 0.0:
            return None
        n, _pad, d, _lead = _strip(num, den)
        if len(n) - 1 != self.num_order:
            return None
        return _READERS[self.name](n, d)

    def write(self, values: dict, num: list[float], den: list[float]) -> tuple[list[float], list[float]]:
        """Coefficients of the block with these parameter values, the block's
        gain at s = 0, leading coefficient and numerator padding kept."""
        n, pad, d, lead = _strip(num, den)
        new_n, new_d = _WRITERS[self.name](values, n, d)
        return [0.0] * pad + [c * lead for c in new_n], [c * lead for c in new_d]


def _read_lowpass2(n, d):
    if d[2] <= 0 or d[1] <= 0:
        return None
    wn = math.sqrt(d[2])
    return {"wn": wn, "zeta": d[1] / (2.0 * wn), "k": n[0] / d[2]}


def _write_lowpass2(v, n, d):
    k = n[0] / d[2]
    wn, z = v["wn"], v["zeta"]
    return [k * wn * wn], [1.0, 2.0 * z * wn, wn * wn]


def _read_notch(n, d):
    if d[2] <= 0 or n[0] == 0 or not _close(n[2] / n[0], d[2]):
        return None
    wn = math.sqrt(d[2])
    return {"wn": wn, "zeta_num": n[1] / n[0] / (2.0 * wn), "zeta_den": d[1] / (2.0 * wn), "k": n[0]}


def _write_notch(v, n, d):
    k = n[0]
    wn = v["wn"]
    return ([k, k * 2.0 * v["zeta_num"] * wn, k * wn * wn], [1.0, 2.0 * v["zeta_den"] * wn, wn * wn])


def _read_leadlag(n, d):
    # n = [a, b], d = [1, c] (monic): k (s/z + 1)/(s/p + 1) = (k p / z) (s + z)/(s + p)
    a, b = n
    c = d[1]
    if a == 0 or b == 0 or c <= 0:
        return None
    zero = b / a
    if zero <= 0:
        return None
    return {"zero": zero, "pole": c, "k": b / c}


def _write_leadlag(v, n, d):
    k = n[1] / d[1]
    z, p = v["zero"], v["pole"]
    return [k * p / z, k * p], [1.0, p]


def _read_lowpass1(n, d):
    if d[1] <= 0:
        return None
    return {"w": d[1], "k": n[0] / d[1]}


def _write_lowpass1(v, n, d):
    k = n[0] / d[1]
    return [k * v["w"]], [1.0, v["w"]]


_READERS = {"lowpass2": _read_lowpass2, "notch": _read_notch, "leadlag": _read_leadlag,
            "lowpass1": _read_lowpass1}
_WRITERS = {"lowpass2": _write_lowpass2, "notch": _write_notch, "leadlag": _write_leadlag,
            "lowpass1": _write_lowpass1}

#: The shapes by name.
SHAPES = {s.name: s for s in (
    Shape("lowpass2", ("wn", "zeta"), 0, 2, "k wn^2/(s^2 + 2 zeta wn s + wn^2)"),
    Shape("notch", ("wn", "zeta_num", "zeta_den"), 2, 2,
          "k (s^2 + 2 zeta_num wn s + wn^2)/(s^2 + 2 zeta_den wn s + wn^2)"),
    Shape("leadlag", ("zero", "pole"), 1, 1, "k (s/zero + 1)/(s/pole + 1)"),
    Shape("lowpass1", ("w",), 0, 1, "k w/(s + w)"),
)}

#: The parameters that are frequencies (rad/s): positive in every shape that has them.
FREQUENCIES = ("wn", "zero", "pole", "w")


def identify(num: list[float], den: list[float], field: str | None = None) -> Shape:
    """The shape of a block (the one that has parameter ``field``, when given).

    Raises
    ------
    FlixpyError
        When no shape fits (the message lists the shapes and their parameters).
    """
    for s in SHAPES.values():
        if (field is None or field in s.params) and s.read(num, den) is not None:
            return s
    want = [s for s in SHAPES.values() if field is None or field in s.params]
    if not want:
        raise FlixpyError(f"no filter shape has a parameter '{field}' (shapes: "
                          + "; ".join(f"{s.name}: {', '.join(s.params)}" for s in SHAPES.values())
                          + ")")
    raise FlixpyError("the block is not a " + " or ".join(f"{s.name} {s.text}" for s in want)
                      + f" (numerator {num}, denominator {den})")


def parameters(num: list[float], den: list[float], shape: Shape) -> dict:
    """The parameters of a block of a known shape (``k`` included)."""
    p = shape.read(num, den)
    if p is None:
        raise FlixpyError(f"the block is no longer a {shape.name} {shape.text}")
    return p


def coefficients(num, den, shape: Shape, **values) -> tuple[list[float], list[float]]:
    """The block's coefficients with some parameters set (the others kept)."""
    p = parameters(num, den, shape)
    p.update(values)
    return shape.write(p, num, den)
