"""LQR weights as free parameters, and the link from an LQR design to the FCS gains.

In the example the flight control gains of an analysis file were taken from
the LQR designs of a design file (``Design_T56.Inp``: ``Kq_t56 =
lqr(...)``) and adjusted by hand; the weights ``Qc``, ``Rc`` are matrices
the design file's batch retains (``Retain Matrix`` lines, read from the
systems file beside it).  A tune file can free a **diagonal weight**
(``weight = "Qc4"``, ``diagonal = 1``) of such a design and **link** the
design's gain matrix to wiring gains of the flight control system::

    [[lqr]]
    design = "System_Design/T56/Design_T56.Inp"
    dataset = "Flight Control System"
    gains = { Km_the = "Kq_t56[1,1]", Km_q = "Kq_t56[1,2]", Km_alf = "Kq_t56[1,3]" }

A linked wiring gain keeps its ratio to the LQR gain as the files have it
(the sign of the flight control system and any hand adjustment), and moves
with the LQR gain: ``gain = (file gain / file LQR gain) * new LQR gain``.
Each evaluation reruns the design file in memory (:class:`Rebuilder` with
the weights replaced in its retained store, a few ms) and reads the gains.
``--write`` writes the weights into the design's retained-matrices file
(``Design_T56.retained.Qdr``) and the linked gains into the analysis file.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import FlixpyError, did_you_mean
from ..inp import InputFile, parse_file, read_text
from ..io_text import parse_text as parse_systems_text
from ..runner import Rebuilder, initial_store, plan_steps, retained_source
from ..systems_file import SystemsFile
from .params import Target, WiringGain, find_gain, replace_tokens, find_tf_dataset

__all__ = ["LqrWeight", "LqrDesign", "resolve_design", "weight_target", "weight_edit"]

_ENTRY = re.compile(r"^\s*([A-Za-z_][\w.\-]*)\s*\[\s*(\d+)\s*,\s*(\d+)\s*\]\s*$")


@dataclass
class LqrWeight(Target):
    """A diagonal entry of a retained LQR weight matrix of a design file."""

    design: Path = Path()
    matrix: str = ""            # the matrix name (Qc4)
    index: int = 0              # 0-based diagonal position
    LQR = True

    def describe(self) -> str:
        return f"{self.matrix}[{self.index + 1},{self.index + 1}]"


@dataclass
class LqrDesign:
    """A design file whose LQR gains feed wiring gains of an analysis file.

    Attributes
    ----------
    path : Path
    inp : InputFile
    retained : SystemsFile
        The matrices its batch starts from (the weights).
    links : list of (WiringGain, matrix name, row, column, ratio)
    nominal : dict
        The gain matrices of the file's weights, by name.
    qdr : Path or None
        The text systems file the retained matrices are read from
        (``<design>.retained.Qdr``, :func:`flixpy.runner.retained_source`),
        where ``--write`` writes the weights.
    """

    path: Path
    inp: InputFile
    retained: SystemsFile
    links: list = field(default_factory=list)
    nominal: dict = field(default_factory=dict)
    qdr: Path | None = None

    def gains(self, weights: dict) -> dict[str, np.ndarray]:
        """The gain matrices designed with the weights changed:
        ``weights`` maps (matrix name, 0-based diagonal index) to a value."""
        if not weights:
            return self.nominal
        store = SystemsFile()
        store.systems = dict(self.retained.systems)
        store.matrices = dict(self.retained.matrices)
        for (name, i), v in weights.items():
            m = store.matrices[name]
            values = np.array(m.values, dtype=float)
            values[i, i] = v
            store.matrices[name] = dataclasses.replace(m, values=values)
        made = Rebuilder(self.inp, retained=store).nominal
        return {name: made.matrix(name).values for name in self.nominal}

    def linked_values(self, weights: dict) -> list[tuple[WiringGain, float]]:
        """Each linked wiring gain and its value for these weights."""
        k = self.gains(weights)
        return [(t, ratio * float(k[name][i, j])) for t, name, i, j, ratio in self.links]


def resolve_design(decl: dict, inp: InputFile, base: Path, where: str,
                   texts: dict | None = None) -> LqrDesign:
    """An ``[[lqr]]`` declaration placed in the analysis file ``inp``.

    ``texts`` may give the text of the design's ``.Qdr`` (a rewritten design,
    checked before it is written): the weights are then read from it.
    """
    if not isinstance(decl.get("design"), str):
        raise FlixpyError(f"{where}: 'design' (the design input file) is required")
    path = (base / decl["design"]).resolve()
    dinp = parse_file(path)
    batch, _steps = plan_steps(dinp)
    source = retained_source(path)
    qdr = source if source is not None and source.suffix.lower() == ".qdr" else None
    if texts and qdr in texts:
        given = parse_systems_text(texts[qdr], qdr.name)
        retained = SystemsFile()
        for step in (batch.retained if batch is not None else []):
            retained.put_matrix(given.matrix_by_title(step.title))
    else:
        retained = initial_store(dinp, batch, source, path.with_suffix(".Qdr").name)
    made = Rebuilder(dinp, retained=retained).nominal
    gains = decl.get("gains")
    if not isinstance(gains, dict) or not gains:
        raise FlixpyError(f"{where}: 'gains' must be a table {{label = \"K[i,j]\", ...}} linking "
                          "wiring gains to entries of the design's gain matrices")
    d = find_tf_dataset(inp, decl.get("dataset", ""), where) if isinstance(decl.get("dataset"), str) else None
    if d is None:
        raise FlixpyError(f"{where}: 'dataset' (the flight control system's title) is required")
    out = LqrDesign(path, dinp, retained, qdr=qdr)
    for label, entry in gains.items():
        m = _ENTRY.match(entry) if isinstance(entry, str) else None
        if m is None:
            raise FlixpyError(f"{where}: gains.{label}: expected \"NAME[row,column]\" (1-based), "
                              f"got {entry!r}")
        name, i, j = m.group(1), int(m.group(2)) - 1, int(m.group(3)) - 1
        if name not in made.matrices or name in retained.matrices:
            made_names = [n for n in made.matrices if n not in retained.matrices]
            raise FlixpyError(f"{where}: gains.{label}: the design {path.name} makes no gain matrix "
                              f"'{name}'" + did_you_mean(name, made_names, none="it makes none"))
        k = made.matrix(name).values
        if not (0 <= i < k.shape[0] and 0 <= j < k.shape[1]):
            raise FlixpyError(f"{where}: gains.{label}: {name} is {k.shape[0]} x {k.shape[1]}, "
                              f"no entry [{i + 1},{j + 1}]")
        if k[i, j] == 0.0:
            raise FlixpyError(f"{where}: gains.{label}: {name}[{i + 1},{j + 1}] is 0 in the design, so "
                              "the ratio of the wiring gain to it is undefined")
        t = find_gain(d, label, where)
        out.links.append((t, name, i, j, t.read(d) / float(k[i, j])))
        out.nominal[name] = k
    return out


def weight_target(decl: dict, designs: list[LqrDesign], base: Path, where: str) -> tuple[LqrWeight, float]:
    """The target of a ``weight`` declaration and its value in the file."""
    if not isinstance(decl.get("design"), str):
        raise FlixpyError(f"{where}: a weight needs 'design' (the design input file of an [[lqr]] entry)")
    path = (base / decl["design"]).resolve()
    des = next((d for d in designs if d.path == path), None)
    if des is None:
        raise FlixpyError(f"{where}: no [[lqr]] entry links the design {decl['design']} to this "
                          "condition's gains, so its weights would change nothing")
    name = decl["weight"]
    mats = des.retained.matrices
    m = mats.get(name) or next((x for x in mats.values() if x.title == name), None)
    if m is None:
        raise FlixpyError(f"{where}: {path.name} retains no weight matrix '{name}'"
                          + did_you_mean(name, list(mats), none="it retains none"))
    k = decl.get("diagonal")
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= min(m.values.shape):
        raise FlixpyError(f"{where}: 'diagonal' must be a 1-based diagonal position of "
                          f"{m.name} ({m.values.shape[0]} x {m.values.shape[1]})")
    line = _qdr_row_line(des.qdr, m.name, k - 1) if des.qdr is not None else 0
    return LqrWeight("", line, path, m.name, k - 1), float(m.values[k - 1, k - 1])


def _qdr_row_line(qdr: Path, name: str, row: int) -> int:
    """Line number of row ``row`` (0-based) of matrix ``name`` in a text systems file."""
    lines = read_text(qdr).split("\n")
    for n, text in enumerate(lines):
        if re.match(rf"^\s*Name\s*=\s*{re.escape(name)}\s*$", text):
            for k in range(n + 1, min(n + 4, len(lines))):
                if re.match(r"^\s*Size\s*=", lines[k]):
                    return k + 2 + row
    raise FlixpyError(f"{qdr.name}: no matrix named '{name}' in its text", file=str(qdr))


def weight_edit(t: LqrWeight, lines: list[str], value: float, digits: int) -> str:
    """The text systems file's row line with the diagonal weight replaced."""
    return replace_tokens(lines[t.line - 1], [f"{value:.8E}"], t.index)
