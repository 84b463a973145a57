"""The margins engine gives the numbers of the engine before issue 24.

Issue 24 replaced the margins engine (one balanced eigen-decomposition per
loop, a modal grid checked against an exact solve, crossings and extrema
refined by vectorized Newton steps polished on the exact solve) for speed.
The engine of commit :data:`REFERENCE` is exported from git history
(``git archive``, as ``benchmarks/bench_report.py`` does) into a temporary
folder and run in a subprocess on the same systems; every number of
``Margins.to_dict()`` (what ``flixpy margins --all-loops --json`` prints) must
agree to 1e-9 relative (1e-7 absolute near zero: dB, deg) -- or, where it
differs by more, the new value must be the closer one to an exact dense solve
(LU of ``jwI - A`` refined in long double, written here, independent of
both engines):

* a crossing (``|L| = 1``, or ``L`` real and negative) lies where the dense
  solve is nearer the crossing condition, and its values are the dense
  solve's there;
* an extremum (a peak or local maximum of ``|L|``, the vector margin's
  minimum of ``|1 + L|``, the disk margin's maximum of ``|1 - L|/|1 + L|``)
  lies where the dense solve's derivative of the objective is nearer zero
  (the old engine's bounded scalar search stopped at ``sqrt(eps) |log w|``),
  and its values are the dense solve's there.

Systems: the 21 example loops (7 conditions x 3 loops, the default grid of
``flixpy margins``) and :data:`N_DISPERSED` dispersed T82 cases of
``examples/Space_Plane/Dispersions/Dispersions_T82.Inp`` (its 2000-point grid);
``benchmarks/bench_margins.py --agreement 200`` checks 200.
"""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg

from flixpy import System
from flixpy.analysis import all_loop_margins
from flixpy.analysis.loops import loop_transfer
from flixpy.systems_file import load
from old_tree import export_package

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "Space_Plane"
#: main before the fast margins engine (issue 24), after the marginsfix, spectrum and
#: ecosystem merges
REFERENCE = "6324ee1"
#: Dispersed T82 cases checked here (the benchmark checks 200).
N_DISPERSED = 20
RTOL, ATOL = 1e-9, 1e-7


def export_reference(dest: Path, rev: str = REFERENCE) -> Path:
    """The flixpy package of commit ``rev``, importable from ``dest``."""
    return export_package(rev, dest)


_RUN_OLD = """
import json, sys
import numpy as np
sys.path.insert(0, sys.argv[1])
from flixpy.model import System
from flixpy.analysis import all_loop_margins
out = []
for d in json.load(open(sys.argv[2])):
    s = System(title=d["title"], A=np.array(d["A"], float).reshape(d["n"], d["n"]),
               B=np.array(d["B"], float).reshape(d["n"], -1),
               C=np.array(d["C"], float).reshape(-1, d["n"]), D=np.array(d["D"], float),
               inputs=d["inputs"], states=d["states"], outputs=d["outputs"])
    omega = None if d["grid"] is None else np.logspace(-3.0, 3.0, d["grid"])
    out.append([m.to_dict() for m in all_loop_margins(s, 1, omega)])
json.dump(out, sys.stdout)
"""


def reference_margins(tree: Path, systems, grids, work: Path) -> list:
    """``to_dict()`` of every loop of every system by the engine in ``tree``
    (a subprocess, so that the two packages never meet)."""
    spec = [{"title": s.title, "n": s.n_states, "A": s.A.tolist(), "B": s.B.tolist(),
             "C": s.C.tolist(), "D": s.D.tolist(), "inputs": list(s.inputs),
             "states": list(s.states), "outputs": list(s.outputs), "grid": g}
            for s, g in zip(systems, grids)]
    path = work / "systems.json"
    path.write_text(json.dumps(spec))
    env_code = subprocess.run([sys.executable, "-c", _RUN_OLD, str(tree), str(path)],
                              capture_output=True, text=True, check=True,
                              env={"PYTHONPATH": "", "PATH": "/usr/bin:/bin",
                                   "OPENBLAS_NUM_THREADS": "1"})
    return json.loads(env_code.stdout)


# ---------------------------------------------------------------------------
# comparison

def differences(a, b, path="") -> list[str]:
    """Paths where two ``to_dict()`` documents differ by more than the tolerance."""
    out = []
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                out.append(f"{path}.{k}")
            else:
                out += differences(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            out.append(f"{path}#len")
        else:
            for i, (x, y) in enumerate(zip(a, b)):
                out += differences(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        if a is None or b is None:
            if a != b:
                out.append(path)
        elif not (a == b or abs(a - b) <= RTOL * max(abs(a), abs(b)) or abs(a - b) <= ATOL):
            out.append(path)
    elif a != b:
        out.append(path)
    return out


def dense(L: System, w: float):
    """``(L, dL/dw, d2L/dw2)`` at ``jw`` by an LU solve of ``(jwI - A) x = B``
    with two steps of iterative refinement, the residual in long double."""
    n = L.n_states
    A = L.A
    M = 1j * w * np.eye(n) - A
    Ml = M.astype(np.clongdouble)
    lu = scipy.linalg.lu_factor(M)

    def solve(r):
        x = scipy.linalg.lu_solve(lu, np.asarray(r, complex)).astype(np.clongdouble)
        for _ in range(2):
            res = r - Ml @ x
            x = x + scipy.linalg.lu_solve(lu, np.asarray(res, complex))
        return x

    c = L.C[0].astype(np.longdouble)
    x1 = solve(L.B[:, 0].astype(np.clongdouble))
    x2 = solve(x1)
    x3 = solve(x2)
    val = complex(L.D[0, 0] + c @ x1)
    # L_w = j L_s = -j C x2, L_ww = -L_ss = -2 C x3
    return val, complex(-1j * (c @ x2)), complex(-2.0 * (c @ x3))


def _ld(L, w):
    """``L``, ``dL/dlog w``, ``d2L/dlog w^2`` (chain rule) by :func:`dense`."""
    v, Lw, Lww = dense(L, w)
    return v, w * Lw, w * Lw + w * w * Lww


def _close(x, y, rtol=RTOL, atol=ATOL):
    return x == y or abs(x - y) <= rtol * max(abs(x), abs(y)) or abs(x - y) <= atol


def _phase(v):
    return math.degrees(math.atan2(v.imag, v.real))


def _explain(L, old, new, item: str) -> str | None:
    """None when the new value of ``item`` (``peaks[2]``, ``disk``, ...) is the
    closer one to the dense solve (see the module docstring), else why not."""
    kind = re.sub(r"\[\d+\]$", "", item)
    if kind in ("gain_crossovers", "phase_crossovers", "peaks", "gain_maxima"):
        i = int(item[item.index("[") + 1:-1])
        o, n = old[kind][i], new[kind][i]
        wo, wn = o["frequency"], n["frequency"]
        if wn is None or wo is None or not (0 < wn < math.inf):
            return f"{item}: no finite frequency to check ({wo}, {wn})"
        vo, vn = dense(L, wo)[0], dense(L, wn)[0]
        if kind == "gain_crossovers":
            if abs(abs(vn) - 1) > abs(abs(vo) - 1) + 1e-15:
                return (f"{item}: |L| - 1 at the new frequency {abs(vn) - 1:.3g}, "
                        f"old {abs(vo) - 1:.3g}")
            if not _close(n["phase_deg"], _phase(vn)):
                return f"{item}: phase {n['phase_deg']} vs dense {_phase(vn)}"
            return None
        if kind == "phase_crossovers":
            so, sn = abs(vo.imag) / abs(vo), abs(vn.imag) / abs(vn)
            if sn > so + 1e-15:
                return f"{item}: |Im L|/|L| at the new frequency {sn:.3g}, old {so:.3g}"
            if not _close(n["magnitude"], abs(vn)):
                return f"{item}: |L| {n['magnitude']} vs dense {abs(vn)}"
            return None
        # a maximum of |L|: d log|L| / d log w = Re(L'/L)
        _, d1o, _ = _ld(L, wo)
        v, d1n, _ = _ld(L, wn)
        go, gn = abs((d1o / vo).real), abs((d1n / v).real)
        if gn > go:
            return f"{item}: d log|L|/d log w at the new frequency {gn:.3g}, old {go:.3g}"
        if not _close(n["magnitude_db"], 20 * math.log10(abs(v))):
            return f"{item}: {n['magnitude_db']} dB vs dense {20 * math.log10(abs(v))}"
        if kind == "peaks" and not _close(n["phase_deg"], _phase(v)):
            return f"{item}: phase {n['phase_deg']} vs dense {_phase(v)}"
        return None
    if kind in ("vector_margin", "disk"):
        if kind == "vector_margin":
            wo, wn = old["vector_margin_frequency"], new["vector_margin_frequency"]
            terms = ((1.0, 1.0),)                 # log |1 + L|
        else:
            wo, wn = old["disk"]["frequency"], new["disk"]["frequency"]
            terms = ((1.0, -1.0), (-1.0, 1.0))    # log |1 - L| - log |1 + L|
        if wn is None or wo is None or not (0 < wn < math.inf):
            return f"{item}: no finite frequency to check ({wo}, {wn})"

        def slope(w):
            v, d1, _ = _ld(L, w)
            return v, abs(sum(c * (b * d1 / (1 + b * v)).real for c, b in terms))

        (_, go), (vn, gn) = slope(wo), slope(wn)
        if gn > go:
            return f"{item}: objective slope at the new frequency {gn:.3g}, old {go:.3g}"
        if kind == "vector_margin" and not _close(new["vector_margin"], abs(1 + vn)):
            return f"{item}: {new['vector_margin']} vs dense {abs(1 + vn)}"
        if kind == "disk" and not _close(new["disk"]["alpha"], 2 * abs(1 + vn) / abs(1 - vn)):
            return f"{item}: alpha {new['disk']['alpha']} vs dense {2 * abs(1 + vn) / abs(1 - vn)}"
        return None
    return f"{item}: not explained"


def _item(path: str) -> str:
    """The refined item a differing path belongs to."""
    m = re.match(r"\.(gain_crossovers|phase_crossovers|peaks|gain_maxima)\[\d+\]", path)
    if m:
        return m.group(0)[1:]
    if path.startswith(".vector_margin"):
        return "vector_margin"
    if path.startswith(".disk"):
        return "disk"
    return path


def check_agreement(system: System, old: list, new: list) -> list[str]:
    """Every unexplained difference between the loops' documents."""
    problems = []
    for k, (o, n) in enumerate(zip(old, new)):
        items = sorted({_item(p) for p in differences(o, n)})
        if not items:
            continue
        L = loop_transfer(system, k + 1, 1)
        for it in items:
            why = _explain(L, o, n, it)
            if why:
                problems.append(f"{system.title} loop {k + 1}: {why}")
    return problems


# ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def reference_tree(tmp_path_factory):
    return export_reference(tmp_path_factory.mktemp("reference_engine"))


def _example_systems(root: Path) -> list[System]:
    out = []
    for h5 in sorted(root.glob("Analysis_Models/T*/Space_Plane_T*.h5")):
        sf = load(h5)
        out += [sf.system(t) for t in sf.titles if t.startswith("Open-Loop System at")]
    return out


def test_example_loops_agree(example_run, reference_tree, tmp_path):
    systems = _example_systems(example_run)
    assert len(systems) == 7
    old = reference_margins(reference_tree, systems, [None] * len(systems), tmp_path)
    problems = []
    for s, o in zip(systems, old):
        new = [m.to_dict() for m in all_loop_margins(s, 1)]
        problems += check_agreement(s, o, new)
    assert not problems, "\n".join(problems)


def dispersed_systems(n: int, first: int = 0):
    """``n`` dispersed T82 open-loop systems of the example's dispersion run and
    its grid size."""
    from flixpy.dispersion.engine import case_systems, load_job

    job = load_job(EXAMPLE / "Dispersions" / "Dispersions_T82.Inp")
    grid = None if job.omega is None else int(job.omega.size)
    return [case_systems(job, k).system(job.system) for k in range(first, first + n)], grid


def test_dispersed_cases_agree(reference_tree, tmp_path):
    systems, grid = dispersed_systems(N_DISPERSED)
    old = reference_margins(reference_tree, systems, [grid] * len(systems), tmp_path)
    w = np.logspace(-3.0, 3.0, grid)
    problems = []
    for s, o in zip(systems, old):
        new = [m.to_dict() for m in all_loop_margins(s, 1, w)]
        problems += check_agreement(s, o, new)
    assert not problems, "\n".join(problems)


def test_the_check_catches_a_wrong_number(reference_tree, tmp_path):
    """The comparison is not vacuous: a crossing moved by 1e-6 is caught."""
    systems, grid = dispersed_systems(1)
    old = reference_margins(reference_tree, systems, [grid], tmp_path)[0]
    new = [m.to_dict() for m in all_loop_margins(systems[0], 1, np.logspace(-3.0, 3.0, grid))]
    new[1]["gain_crossovers"][0]["frequency"] *= 1 + 1e-6
    new[1]["gain_crossovers"][0]["phase_deg"] += 1e-3
    assert check_agreement(systems[0], old, new)
