"""``flixpy show``: the damp table (against python-control's ``damp``), the
dominant state of each mode, complex pairs together, matrices in aligned
columns with rounding noise printed as 0."""

import re

import control
import numpy as np
import pytest

from cli_helper import run_cli
from flixpy import System
from flixpy.analysis.damp import damp, damp_table
from flixpy.spectrum import spectrum
from flixpy.cli_show import ZERO_RATIO, matrix_lines
from flixpy.systems_file import SystemsFile, load, save
from reference_outputs import REFERENCE


def _random_stable(n, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
    return System(f"random {n}", A, rng.standard_normal((n, 2)), rng.standard_normal((1, n)),
                  np.zeros((1, 2)))


def example_systems():
    t82 = load(REFERENCE / "Space_Plane_T82.Qdr")
    t20 = load(REFERENCE / "Design_T20.Qdr")
    return [t82.system("Closed-Loop Simulation System at T=82 sec"),
            t82.system("Open-Loop System at T=82 sec"),
            t20.system("Pitch Design Model"),
            System("mass-spring-damper", [[0, 1], [-4, -0.4]], [[0], [1]], [[1, 0]], [[0]]),
            _random_stable(12, 1)]


@pytest.mark.parametrize("system", example_systems(), ids=lambda s: s.title)
def test_damp_agrees_with_python_control(system):
    rows = damp(system)
    wn_c, zeta_c, poles_c = control.damp(control.ss(system.A, system.B, system.C, system.D),
                                         doprint=False)
    assert len(rows) == system.n_states == poles_c.size
    free = list(range(poles_c.size))
    for r in rows:
        k = min(free, key=lambda j: abs(poles_c[j] - r.eigenvalue))
        free.remove(k)
        e = r.eigenvalue
        assert abs(poles_c[k] - e) <= 1e-7 * max(1.0, abs(e))
        if r.kind == "origin":
            assert wn_c[k] <= 1e-6 and r.frequency_rad_s == 0 and r.damping is None
            continue
        assert r.frequency_rad_s == pytest.approx(wn_c[k], rel=1e-7)
        if r.kind == "axis":
            assert r.damping == 0.0 and abs(zeta_c[k]) < 1e-6
        else:
            assert r.damping == pytest.approx(zeta_c[k], rel=1e-6, abs=1e-9)
            assert r.time_constant_s == pytest.approx(1.0 / (zeta_c[k] * wn_c[k]), rel=1e-6)


@pytest.mark.parametrize("system", example_systems(), ids=lambda s: s.title)
def test_rows_sorted_by_frequency_pairs_together_classified_as_everywhere(system):
    rows = damp(system)
    sp = spectrum(system.A)
    wn = [r.frequency_rad_s for r in rows]
    # pairs share one frequency; groups ascend
    i = 0
    last = -1.0
    while i < len(rows):
        e = rows[i].eigenvalue
        if e.imag != 0:
            assert e.imag > 0 and rows[i + 1].eigenvalue == e.conjugate()
            assert rows[i + 1].state == rows[i].state
            i += 2
        else:
            i += 1
        assert wn[i - 1] >= last - 1e-12 * abs(last)
        last = wn[i - 1]
    # the same classification as the verdict everyone prints
    for r in rows:
        j = int(np.argmin(np.abs(sp.eigenvalues - r.eigenvalue)))
        assert sp.kind[j] == r.kind
    assert sum(r.kind == "unstable" for r in rows) == sp.n_unstable
    assert sum(r.kind == "origin" for r in rows) == sp.n_origin


def test_dominant_state_is_the_block_of_the_mode_whatever_the_scaling():
    """Three decoupled blocks: each mode's dominant state lies in its block,
    also when a state is rescaled by 1e6 (participation factors are
    invariant; the largest eigenvector component would move)."""
    A = np.zeros((5, 5))
    A[0, 0] = -0.1                                   # slow lag
    A[1:3, 1:3] = [[0, 1], [-25.0, -0.5]]            # 5 rad/s oscillator
    A[3:5, 3:5] = [[0, 1], [-400.0, -2.0]]           # 20 rad/s oscillator
    states = ["lag state", "osc5 position", "osc5 rate", "osc20 position", "osc20 rate"]
    T = np.diag([1.0, 1e6, 1.0, 1.0, 1e-6])
    for M in (A, T @ A @ np.linalg.inv(T)):
        rows = damp(System("blocks", M, np.ones((5, 1)), np.ones((1, 5)), [[0]],
                           states=states))
        assert [round(r.frequency_rad_s, 9) for r in rows] == [0.1, 5.0, 5.0, 20.0, 20.0]
        assert rows[0].state == "lag state" and rows[0].participation == pytest.approx(1.0)
        assert rows[1].state.startswith("osc5") and rows[3].state.startswith("osc20")
        assert rows[1].participation == pytest.approx(0.5, abs=0.05)
        assert rows[1].damping == pytest.approx(0.05) and rows[3].damping == pytest.approx(0.05)


def test_undamped_and_origin_modes_follow_the_shared_classification():
    A = np.array([[0, 1, 0, 0], [0, 0, 0, 0], [0, 0, 0, 2.0], [0, 0, -2.0, 0]])
    rows = damp(System("axis", A, np.ones((4, 1)), np.ones((1, 4)), [[0]]))
    kinds = sorted(r.kind for r in rows)
    assert kinds == ["axis", "axis", "origin", "origin"]
    for r in rows:
        assert r.time_constant_s == np.inf
        if r.kind == "axis":
            assert r.damping == 0.0 and r.frequency_rad_s == pytest.approx(2.0)
    text = damp_table(rows)
    assert text.count("imaginary axis") == 2 and text.count("origin (neutral)") == 2
    assert re.search(r"^\s*0\s+origin", text.splitlines()[1])          # printed as 0


def test_matrix_noise_prints_as_zero_relative_to_the_matrix():
    lines = matrix_lines([[1.0, 1e-17], [3.0, -4.25]])
    assert [ln.split() for ln in lines] == [["1", "0"], ["3", "-4.25"]]
    assert len({len(ln) for ln in lines}) == 1                       # aligned
    # the rule is relative: a matrix of scale 1e-20 keeps its values
    tiny = matrix_lines(1e-20 * np.array([[1.0, 2.0], [3.0, 4.0]]))
    assert tiny[0].split() == ["1e-20", "2e-20"]
    # just above and below the threshold of the largest entry
    edge = matrix_lines([[100.0, 100.0 * ZERO_RATIO * 1.5, 100.0 * ZERO_RATIO * 0.5]])
    assert edge[0].split()[1] != "0" and edge[0].split()[2] == "0"


def test_columns_are_right_aligned():
    lines = matrix_lines([[1.0, -123.456, 7.0], [-22.5, 0.5, 1e6]])
    ends = [[m.end() for m in re.finditer(r"\S+", ln)] for ln in lines]
    assert ends[0] == ends[1]


def test_show_prints_the_damp_table_and_matrices(capsys, tmp_path):
    s = System("msd", [[0, 1], [-4, -0.4]], [[0], [1]], [[1, 1e-17]], [[1e-17]],
               states=["position (ft)", "velocity (ft/sec)"])
    h5 = tmp_path / "s.h5"
    save(SystemsFile([s]), h5)
    code, out, err = run_cli(capsys, "show", h5, "msd", "--matrices")
    assert code == 0, err
    assert "stability: stable" in out and "eigenvalues: 2" in out
    rows = [ln for ln in out.splitlines() if re.match(r"\s+-0\.2 [+-]1\.98997j", ln)]
    assert len(rows) == 2 and "+1.98997j" in rows[0] and "-1.98997j" in rows[1]
    wn, zeta, tau = rows[0].split()[2:5]
    assert (float(wn), float(zeta), float(tau)) == (2.0, 0.1, 5.0)
    c = out[out.index("C (1 x 2):"):].splitlines()[1]
    assert c.split() == ["1", "0"]       # 1e-17 beside 1: rounding noise
    d = out[out.index("D (1 x 1):"):].splitlines()[1]
    assert d.split() == ["1e-17"]        # ... but the largest entry of its own matrix
