"""Free parameters: where a tunable number lives in the datasets of an input file.

A free parameter is a number the tuner may change, within bounds, and the
places in the typed datasets (:mod:`flixpy.datasets`) it is written to;
:mod:`flixpy.parameters` finds, reads and sets the numbers there (the same
rules as a dispersion's ``gain NAME``, ``block K from input J``), this
module adds what tuning needs on top:

* a **wiring gain** of a transfer-function dataset (``SYSTEM OF TRANSFER
  FUNCTIONS``), found by the label written after it on its line
  (``2  2  -0.0942  Km_the`` has the label ``Km_the``) or by its place
  (``{block = 2, input = 5}``, ``{block = 2, from_block = 8}``,
  ``{output = 1, block = 4}``);
* a **filter parameter** of a block of such a dataset: a natural frequency,
  damping, zero or pole of one of the shapes of :mod:`flixpy.tuning.filters`,
  the block found by number or by the start of its label.

A parameter is either a **value** (one place; ``x`` is the number itself)
or a **factor** on several places at once (``x`` multiplies each place's
value in the file, 1 in the file), e.g. one factor on a whole roll row.

:func:`resolve` turns declarations (plain dictionaries, as read from a tune
file by :mod:`flixpy.tuning.spec`) into :class:`FreeParameter` objects for
one parsed file (the bounds and scale, the tune file's words for a place and
their messages); :func:`replacements` makes the datasets of a candidate
design for :meth:`flixpy.runner.Rebuilder.build`; :meth:`Target.text_edit`
gives the new text of the input line, for ``flixpy tune --write``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from .. import datasets as ds
from ..errors import FlixpyError, did_you_mean
from ..fortran import NUMBER, to_float
from ..inp import InputFile, normalize_title, read_text
from ..limits import MAX_MAGNITUDE
from ..tomlfile import as_float
from ..parameters import WIRING, Parameter, coefficient, wiring_gains, wiring_label
from . import filters

__all__ = ["FreeParameter", "Target", "WiringGain", "FilterField", "resolve", "replacements",
           "source_lines", "format_number", "format_like"]

#: How messages name the wiring sections (:data:`flixpy.parameters.WIRING`).
_SECTIONS = {"from_inputs": "from input", "from_blocks": "from block", "to_outputs": "output from block"}


def source_lines(inp: InputFile) -> list[str]:
    """The lines of the file ``inp`` was parsed from (index = line number - 1)."""
    return read_text(inp.path, inp.name).split("\n")


def format_number(x: float, digits: int) -> str:
    """``x`` with ``digits`` significant digits, always with a decimal point
    (``-0.09423``, ``34.81``, ``1.0``, ``1.5E-05``)."""
    if x == 0.0 or not math.isfinite(x):
        return "0.0"
    s = f"{x:.{digits}g}"
    if "e" in s:
        mant, ex = s.split("e")
        if "." not in mant:
            mant += ".0"
        return f"{mant}E{int(ex):+03d}"
    return s if "." in s else s + ".0"


_OLD_NUMBER = re.compile(r"(?P<int>\d*)(?P<dot>\.?)(?P<frac>\d*)(?P<exp>[eEdD][+-]?\d+)?")


def _significant(token: str) -> int:
    """Significant digits a number is written with (``-2.0800``: 5)."""
    return len(re.split(r"[eEdD]", token.lstrip("+-"))[0].replace(".", "").lstrip("0"))


def format_like(x: float, old: str, digits: int) -> str:
    """``x`` written the way the file wrote ``old``, with at least
    ``digits`` and at least ``old``'s significant digits.

    A fixed-point number keeps at least its decimals, trailing zeros
    included (``-2.0800`` -> ``-2.1000``, not ``-2.1``); one with an
    exponent keeps its letter (``1.0D+00`` -> ``2.500D+00``).  Anything
    else, or a number fixed point cannot hold, is :func:`format_number`'s.
    """
    sig = max(digits, _significant(old))
    m = _OLD_NUMBER.fullmatch(old.lstrip("+-"))
    if m is None or x == 0.0 or not math.isfinite(x):
        return format_number(x, sig)
    frac = m.group("frac")
    if m.group("exp"):
        s = f"{x:.{max(sig - 1, len(frac), 1)}E}"
        return s.replace("E", m.group("exp")[0])
    mag = math.floor(math.log10(abs(x)))
    dec = max(len(frac), sig - 1 - mag, 1 if m.group("dot") else 0)
    if mag > 15 or dec > 17:
        return format_number(x, sig)
    return f"{x:.{dec}f}"


# --------------------------------------------------------------------------- targets
@dataclass
class Target:
    """One place a free parameter is written to (see the subclasses)."""

    dataset: str            # title of the transfer-function dataset
    line: int               # the input line that holds the number(s)
    #: True for a place outside the input file (an LQR weight of a design file).
    LQR = False

    def read(self, d: ds.TransferFunctions) -> float:
        """The value in ``d``."""
        raise NotImplementedError

    def write(self, d: ds.TransferFunctions, value: float) -> ds.TransferFunctions:
        """A copy of ``d`` with the value set; ``d`` is not changed."""
        raise NotImplementedError

    def text_edit(self, d: ds.TransferFunctions, lines: list[str], digits: int) -> dict[int, str]:
        """``{line number: new text}`` writing ``d``'s numbers of this place
        into the file's lines, everything else on them kept."""
        raise NotImplementedError


#: What separates the numbers of a line, as the parser reads them (blanks, commas).
_SEPARATOR = r"[,\s]+"


def tokens(line: str) -> list[str]:
    """The words of ``line`` as the parser splits them (``1,1,-1.0,K`` has four)."""
    return [t for t in re.split(_SEPARATOR, line) if t]


def replace_tokens(line: str, values: list[str], first: int, keep_columns: bool = False) -> str:
    """``line`` with its number tokens ``first, first+1, ...`` (:func:`tokens`)
    replaced by ``values`` (the separators and any trailing text kept).

    ``keep_columns``: the blanks after a replaced number absorb the change
    of its length (one blank at least), so the words after it (a gain's
    label) stay in their column."""
    parts = re.split(f"({_SEPARATOR})", line)     # words at even places, separators at odd
    k = 0
    out = []
    todo = dict(enumerate(values, start=first))
    shift = 0               # length change of the number just replaced
    for i, p in enumerate(parts):
        if i % 2 == 0 and p:
            shift = 0
            if k in todo and NUMBER.match(p):
                new = todo.pop(k)
                shift = len(new) - len(p)
                p = new
            k += 1
        elif i % 2 == 1 and keep_columns and shift and p.strip(" ") == "" \
                and i + 1 < len(parts) and parts[i + 1]:
            p = " " * max(1, len(p) - shift)    # the blanks right after it absorb it
            shift = 0
        out.append(p)
    if todo:
        raise FlixpyError(f"cannot rewrite this line: fewer numbers than expected: {line.strip()!r}")
    return "".join(out)


@dataclass
class WiringGain(Target):
    """A gain of a wiring line ``to from gain [label]``."""

    gain: Parameter | None = None   # the number (flixpy.parameters.wiring_gains)
    label: str = ""

    @property
    def place(self) -> tuple:
        """The dataset and the line: equal for two ways of naming one gain."""
        return self.gain.key, self.gain.paths

    def describe(self) -> str:
        return self.label or f"line {self.line}"

    def read(self, d):
        return self.gain.get(d)

    def write(self, d, value):
        return self.gain.set(d, value)

    def text_edit(self, d, lines, digits):
        g = self.gain.get(d)
        old = tokens(lines[self.line - 1])[2]
        if to_float(old) == g:
            return {}
        # the file's own format and as many significant digits as its number
        # has, at least ``digits``; the label stays in its column
        return {self.line: replace_tokens(lines[self.line - 1], [format_like(g, old, digits)], 2,
                                          keep_columns=True)}


@dataclass
class FilterField(Target):
    """One parameter of a filter block (``wn``, ``zeta``, ...)."""

    number: int = 0                 # the block's number
    shape: filters.Shape | None = None
    field: str = ""
    label: str = ""
    numer: tuple = ()               # the block's coefficients (flixpy.parameters.coefficient)
    denom: tuple = ()

    def describe(self) -> str:
        return f"block {self.number} {self.field}"

    def coefficients(self, d) -> tuple[list[float], list[float]]:
        """The block's numerator and denominator in ``d``."""
        return [p.get(d) for p in self.numer], [p.get(d) for p in self.denom]

    def read(self, d):
        return filters.parameters(*self.coefficients(d), self.shape)[self.field]

    def write(self, d, value):
        num, den = filters.coefficients(*self.coefficients(d), self.shape, **{self.field: float(value)})
        for p, c in zip(self.numer + self.denom, num + den, strict=True):
            d = p.set(d, c)
        return d

    def text_edit(self, d, lines, digits):
        num, den = self.coefficients(d)
        out = {}
        for offset, word in ((1, "Numer"), (2, "Denom")):
            n = self.line + offset
            if not lines[n - 1].lstrip().lower().startswith(word.lower()):
                raise FlixpyError(f"cannot rewrite block {self.number}: line {n} is not its "
                                  f"'{word}' line", line=n)
        num, den = _normalized_like(num, den, tokens(lines[self.line + 1])[1:])
        for offset, coefs in ((1, num), (2, den)):
            n = self.line + offset
            text = lines[n - 1]
            old = tokens(text)[1:]
            out[n] = replace_tokens(text, [format_like(c, o, max(digits + 3, 8)) if NUMBER.match(o)
                                           else format_number(c, max(digits + 3, 8))
                                           for c, o in zip(coefs, old + [""] * len(coefs))], 1)
        header = _relabel(lines[self.line - 1], filters.parameters(num, den, self.shape), self.shape,
                          digits)
        if header != lines[self.line - 1]:
            out[self.line] = header
        return out


def _normalized_like(num, den, old_den) -> tuple[list[float], list[float]]:
    """``num``, ``den`` scaled together (the transfer function unchanged) so
    that the denominator coefficient the file wrote as 1 is 1 again: a
    lead-lag written ``Numer 1/z 1.0``, ``Denom 1/p 1.0`` stays in that form
    (the filters compute monic denominators, ``Denom 1.0 p``)."""
    try:
        old = [to_float(t) for t in old_den]
    except (ValueError, FlixpyError):
        return num, den
    j = next((k for k, v in enumerate(old) if v == 1.0 and k < len(den) and den[k] != 0.0), None)
    if j is None or den[j] == 1.0:
        return num, den
    c = 1.0 / den[j]
    return [v * c for v in num], [v * c for v in den]


_NUM = r"[+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?"


def _relabel(line: str, p: dict, shape, digits: int) -> str:
    """The block header with the parameter values its label states updated:
    ``wn=5.9 z=0.616`` (low-pass), ``wn=22.1 z=0.005/0.201`` (notch),
    ``(s/1.07+1)/(s/19.1+1)`` (lead-lag); the ``Order of Numer`` column kept
    where it was when the label fits."""
    m = re.search(r"Order\s+of\s+Numer", line, re.I)
    if not m:
        return line
    label, rest = line[:m.start()], line[m.start():]
    f = lambda v: format_number(v, digits)        # noqa: E731
    new = label
    if shape.name in ("lowpass2", "notch"):
        new = re.sub(rf"\bwn=({_NUM})", lambda _: f"wn={f(p['wn'])}", new)
    if shape.name == "lowpass2":
        new = re.sub(rf"\bz=({_NUM})(?!\s*/)", lambda _: f"z={f(p['zeta'])}", new)
    if shape.name == "notch":
        new = re.sub(rf"\bz=({_NUM})\s*/\s*({_NUM})",
                     lambda _: f"z={f(p['zeta_num'])}/{f(p['zeta_den'])}", new)
    if shape.name == "leadlag":
        new = re.sub(rf"\(s/({_NUM})\+1\)/\(s/({_NUM})\+1\)",
                     lambda _: f"(s/{f(p['zero'])}+1)/(s/{f(p['pole'])}+1)", new)
    if new == label:
        return line
    body = new.rstrip()
    return (body.ljust(len(label)) if len(body) < len(label) else body + " ") + rest


# ------------------------------------------------------------------ free parameters
@dataclass
class FreeParameter:
    """A number the tuner may change, and where it goes.

    Attributes
    ----------
    name : str
        For tables and progress (the gain label, or "block N field").
    targets : list of Target
    mode : {"value", "factor"}
        ``value``: x is the number at the one target; ``factor``: x
        multiplies each target's value in the file.
    lo, hi : float
        Bounds of x.
    nominal : float
        x of the design in the file (the target's value, or 1 for a factor).
    nominals : list of float
        Each target's value in the file.
    log : bool
        The optimizer moves x on a logarithmic scale (bounds of one sign,
        not containing 0); otherwise linearly.
    """

    name: str
    targets: list
    mode: str
    lo: float
    hi: float
    nominal: float
    nominals: list = field(default_factory=list)
    log: bool = False

    def to_unit(self, x: float) -> float:
        """x as a point of [0, 1] (the optimizer's coordinate)."""
        if self.hi == self.lo:
            return 0.0
        if self.log:
            s = math.copysign(1.0, self.lo)
            return (math.log(s * x) - math.log(s * self.lo)) / (math.log(s * self.hi) - math.log(s * self.lo))
        return (x - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            s = math.copysign(1.0, self.lo)
            a, b = math.log(s * self.lo), math.log(s * self.hi)
            return s * math.exp(a + u * (b - a))
        return self.lo + u * (self.hi - self.lo)

    def values(self, x: float) -> list[float]:
        """The number written to each target for x."""
        if self.mode == "value":
            return [x]
        return [v * x for v in self.nominals]

    def rounded(self, x: float, digits: int) -> float:
        """x rounded as the file will hold it: each target's number to
        ``digits`` significant digits (a factor: the factor to ``digits``),
        kept within the bounds."""
        r = float(format_number(x, digits)) if x != 0 else 0.0
        return min(max(r, min(self.lo, self.hi)), max(self.lo, self.hi))


def find_tf_dataset(inp: InputFile, given: str, where: str) -> ds.TransferFunctions:
    tfs = [d for d in inp.datasets if isinstance(d, ds.TransferFunctions)]
    t = normalize_title(given)
    exact = [d for d in tfs if d.title == t]
    if exact:
        return exact[0]
    starts = [d for d in tfs if d.title.lower().startswith(t.lower())]
    if len(starts) == 1:
        return starts[0]
    titles = [d.title for d in tfs]
    if len(starts) > 1:
        raise FlixpyError(f"{where}: '{given}' starts {len(starts)} transfer-function titles in "
                          f"{inp.name} (" + ", ".join(d.title for d in starts) + "): give more of it")
    raise FlixpyError(f"{where}: {inp.name} has no transfer-function dataset titled '{given}'"
                      + did_you_mean(given, titles, none="it has none"))


def _place(spec, where: str) -> tuple[str, int, int]:
    """(section, to, source) of a gain's place in a tune file: ``{block = 2,
    input = 5}``, ``{block = 2, from_block = 8}`` or ``{output = 1, block = 4}``."""
    if not isinstance(spec, dict):
        raise FlixpyError(f"{where}: 'gain' must be a label or a table such as "
                          "{block = 2, input = 5}")
    keys = set(spec)
    if keys == {"block", "input"}:
        return "from_inputs", spec["block"], spec["input"]
    if keys == {"block", "from_block"}:
        return "from_blocks", spec["block"], spec["from_block"]
    if keys == {"output", "block"}:
        return "to_outputs", spec["output"], spec["block"]
    raise FlixpyError(f"{where}: a gain's place is {{block = k, input = j}}, "
                      f"{{block = k, from_block = j}} or {{output = i, block = k}}; got "
                      f"{sorted(keys)}")


def find_gain(d: ds.TransferFunctions, spec, where: str) -> WiringGain:
    """The wiring gain a tune file names: a label (``"Km_the"``) or a place
    (:func:`_place`), found by :func:`flixpy.parameters.wiring_gains`; none or
    several lines there is an error naming the declaration."""
    if isinstance(spec, str):
        hits = wiring_gains(d, label=spec)
        several = f"carry the label '{spec}'", "give the place instead, e.g. {block = 2, input = 5}"
        labels = [x for x in dict.fromkeys(wiring_label(g) for s in WIRING for g in getattr(d, s)) if x]
        none = (f"no wiring line of '{d.title}' has the label '{spec}'"
                + did_you_mean(spec, labels, none="its lines have no labels"))
    else:
        section, to, src = _place(spec, where)
        hits = wiring_gains(d, place=(section, to, src))
        several = (f"are {to} {src} in its '{_SECTIONS[section]}' section",
                   "their gains add; give the label of one instead")
        none = f"'{d.title}' has no wiring line {to} {src} in its '{_SECTIONS[section]}' section"
    if not hits:
        raise FlixpyError(f"{where}: {none}")
    if len(hits) > 1:
        raise FlixpyError(f"{where}: {len(hits)} wiring lines of '{d.title}' {several[0]} (lines "
                          f"{', '.join(str(g.line) for g, _ in hits)}): {several[1]}")
    g, gain = hits[0]
    return WiringGain(d.title, g.line, gain, wiring_label(g))


def _short(label: str) -> str:
    """A block's label without the numbers it states: ``"Pitch Low-Pass"`` of
    ``"Pitch Low-Pass, wn=5.9 z=0.616"``, ``"Yaw Lead-Lag"`` of ``"Yaw Lead-Lag
    (s/1.07+1)/(s/19.1+1)"``."""
    return re.split(r",|\s+wn=|\s*\(s/|\s+\d", label, maxsplit=1)[0].strip()


def _find_block(d: ds.TransferFunctions, spec, where: str) -> int:
    if isinstance(spec, bool) or not isinstance(spec, (int, str)):
        raise FlixpyError(f"{where}: 'block' must be a block number or the start of a block's label")
    if isinstance(spec, int):
        hits = [i for i, b in enumerate(d.blocks) if b.number == spec]
    else:
        hits = [i for i, b in enumerate(d.blocks) if b.comment.lower().startswith(spec.lower().strip())]
    if len(hits) == 1:
        return hits[0]
    known = [f"{b.number} '{b.comment}'" for b in d.blocks]
    if len(hits) > 1:
        raise FlixpyError(f"{where}: '{spec}' starts the labels of blocks "
                          + ", ".join(str(d.blocks[i].number) for i in hits) + f" of '{d.title}'")
    raise FlixpyError(f"{where}: '{d.title}' has no block {spec!r} (blocks: {'; '.join(known)})")


def declared_bounds(decl: dict, nominal: float, mode: str, where: str) -> tuple[float, float]:
    if ("bounds" in decl) == ("factor" in decl):
        raise FlixpyError(f"{where}: give either 'bounds' (the values) or 'factor' (bounds as "
                          "factors of the value in the file)")
    key = "bounds" if "bounds" in decl else "factor"
    b = decl[key]
    if (not isinstance(b, list) or len(b) != 2
            or not all(as_float(v) is not None and math.isfinite(as_float(v)) for v in b)):
        raise FlixpyError(f"{where}: '{key}' must be two finite numbers [low, high]")
    lo, hi = float(b[0]), float(b[1])
    if not lo < hi:
        raise FlixpyError(f"{where}: '{key}' needs low < high, got [{lo:g}, {hi:g}]")
    reach = max(abs(lo), abs(hi)) * (abs(nominal) if key == "factor" and mode != "factor" else 1.0)
    if reach > MAX_MAGNITUDE:
        # the search scales its variables by the box: a box of 1e308 gives NaN designs
        raise FlixpyError(f"{where}: '{key}' [{lo:g}, {hi:g}] reaches {reach:.3g}, beyond "
                          f"{MAX_MAGNITUDE:g}, the largest magnitude of a gain or physical "
                          "value (docs/input_format.md)")
    if key == "bounds":
        if mode == "factor":
            raise FlixpyError(f"{where}: a factor on several gains takes 'factor' bounds, not 'bounds'")
        slack = 1e-9 * max(abs(lo), abs(hi))          # a value written on a bound, read back
        if not lo - slack <= nominal <= hi + slack:
            raise FlixpyError(f"{where}: the value in the file, {nominal:g}, is outside the bounds "
                              f"[{lo:g}, {hi:g}]")
        return min(lo, nominal), max(hi, nominal)
    if mode == "factor":
        if not lo <= 1.0 <= hi:
            raise FlixpyError(f"{where}: 'factor' bounds must contain 1 (the design in the file)")
        return lo, hi
    if nominal == 0.0:
        raise FlixpyError(f"{where}: the value in the file is 0, so 'factor' bounds cannot move it; "
                          "give 'bounds'")
    a, b2 = sorted((lo * nominal, hi * nominal))
    if not lo <= 1.0 <= hi:
        raise FlixpyError(f"{where}: 'factor' bounds must contain 1 (the design in the file)")
    return a, b2


def resolve(decl: dict, inp: InputFile, where: str = "free parameter") -> FreeParameter:
    """A free parameter of the file ``inp`` from its declaration.

    Parameters
    ----------
    decl : dict
        ``dataset`` (a transfer-function title, or the start of exactly one),
        then ``gain`` (a label or a place), ``gains`` (a list of them: one
        factor on all) or ``block`` and ``field``; ``bounds = [lo, hi]`` or
        ``factor = [lo, hi]``; optional ``name`` and ``scale``
        (``"log"``/``"linear"``; default log when the bounds have one sign).
    inp : InputFile
    where : str
        How messages name the declaration.
    """
    if "dataset" not in decl or not isinstance(decl["dataset"], str):
        raise FlixpyError(f"{where}: 'dataset' (a transfer-function dataset's title) is required")
    d = find_tf_dataset(inp, decl["dataset"], where)
    given = [k for k in ("gain", "gains", "block") if k in decl]
    if len(given) != 1:
        raise FlixpyError(f"{where}: give exactly one of 'gain', 'gains' or 'block' (with 'field')")
    kind = given[0]
    if kind == "block":
        if not isinstance(decl.get("field"), str):
            raise FlixpyError(f"{where}: a filter parameter needs 'field' ("
                              + "; ".join(f"{s.name}: {', '.join(s.params)}"
                                          for s in filters.SHAPES.values()) + ")")
        i = _find_block(d, decl["block"], where)
        b = d.blocks[i]
        fld = decl["field"]
        try:
            if "shape" in decl:
                shape = filters.SHAPES.get(decl["shape"])
                if shape is None:
                    raise FlixpyError(f"unknown shape '{decl['shape']}' (shapes: "
                                      + ", ".join(filters.SHAPES) + ")")
                if fld not in shape.params:
                    raise FlixpyError(f"a {shape.name} has no parameter '{fld}' "
                                      f"({', '.join(shape.params)})")
                filters.parameters(b.numerator, b.denominator, shape)
            else:
                shape = filters.identify(b.numerator, b.denominator, fld)
        except FlixpyError as exc:
            raise FlixpyError(f"{where}: block {b.number} '{b.comment}' of '{d.title}': "
                              f"{exc.message}") from None
        numer = tuple(coefficient(d, b.number, "numer", j) for j in range(1, len(b.numerator) + 1))
        denom = tuple(coefficient(d, b.number, "denom", j) for j in range(1, len(b.denominator) + 1))
        targets = [FilterField(d.title, b.line, b.number, shape, fld, b.comment, numer, denom)]
        mode = "value"
        name = decl.get("name") or f"{_short(b.comment) or f'block {b.number}'} {fld}"
    elif kind == "gain":
        targets = [find_gain(d, decl["gain"], where)]
        mode = "value"
        name = decl.get("name") or targets[0].describe()
    else:
        specs = decl["gains"]
        if not isinstance(specs, list) or not specs:
            raise FlixpyError(f"{where}: 'gains' must be a list of labels or places")
        targets = [find_gain(d, s, where) for s in specs]
        if len({t.place for t in targets}) != len(targets):
            raise FlixpyError(f"{where}: 'gains' names a wiring line twice")
        mode = "factor"
        name = decl.get("name") or "factor on " + ", ".join(t.describe() for t in targets)
    nominals = [t.read(d) for t in targets]
    nominal = nominals[0] if mode == "value" else 1.0
    lo, hi = declared_bounds(decl, nominal, mode, where)
    if kind == "block" and fld in filters.FREQUENCIES and not lo > 0:
        # the filter forms are read only with positive frequencies, and a lead-lag's zero
        # divides: a search that reached 0 failed mid-way (ZeroDivisionError)
        raise FlixpyError(f"{where}: a filter's {fld} is a frequency (rad/s): the bounds must be "
                          f"positive, got [{lo:g}, {hi:g}]")
    scale = decl.get("scale")
    if scale not in (None, "log", "linear"):
        raise FlixpyError(f"{where}: 'scale' must be \"log\" or \"linear\"")
    one_sign = lo > 0 or hi < 0
    if scale == "log" and not one_sign:
        raise FlixpyError(f"{where}: a log scale needs bounds of one sign, got [{lo:g}, {hi:g}]")
    log = one_sign if scale is None else scale == "log"
    if not isinstance(name, str):
        raise FlixpyError(f"{where}: 'name' must be a string")
    return FreeParameter(name, targets, mode, lo, hi, nominal, nominals, log)


def replacements(inp: InputFile, params: list[FreeParameter], x, designs=()) -> list[ds.Dataset]:
    """The datasets of the design ``x`` (one value per parameter): copies of
    the file's transfer-function datasets with the free numbers set, for
    :meth:`flixpy.runner.Rebuilder.build`.

    ``designs`` are the LQR designs linked to wiring gains
    (:class:`flixpy.tuning.lqr.LqrDesign`): the weights among the free
    parameters are designed with, and the linked gains set from the result.
    """
    copies: dict[str, ds.TransferFunctions] = {}

    def put(t, v):
        d = copies.get(t.dataset)
        copies[t.dataset] = t.write(inp.find(ds.TransferFunctions, t.dataset) if d is None else d, v)

    weights: dict = {}
    for p, xi in zip(params, x):
        for t, v in zip(p.targets, p.values(float(xi))):
            if t.LQR:
                weights.setdefault(t.design, {})[(t.matrix, t.index)] = v
            else:
                put(t, v)
    for des in designs:
        w = weights.get(des.path)
        if w:
            for t, v in des.linked_values(w):
                put(t, v)
    return list(copies.values())
