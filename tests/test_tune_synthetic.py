"""flixpy tune on a loop whose best design is known: a gain and a lead-lag on a
double integrator, L(s) = K (s/z + 1)/(s/p + 1) / s^2, tuned for the largest
phase margin with z in [1, 8] and p in [2, 10].

Closed form: the phase of L is -180 deg plus the lead's phase, whose largest
value asin((p - z)/(p + z)) is reached at w = sqrt(z p); it grows with p/z, so
the best design has z = 1, p = 10 and the crossover at sqrt(10) rad/s, i.e.
K = z^1.5 p^0.5 = sqrt(10), PM = asin(9/11) = 54.90 deg.  A brute-force search
with python-control's margins over a grid of (K, z, p) confirms it
independently, and the phase margin of every start's result is measured with
python-control too.
"""

import math
from pathlib import Path

import control
import numpy as np
import pytest

from flixpy.tuning import load_tune, tune_each, tune_shared

DATA = Path(__file__).resolve().parent / "data" / "tune"
TUNE = DATA / "lead_double_integrator.toml"
K_BEST, Z_BEST, P_BEST = math.sqrt(10.0), 1.0, 10.0
PM_BEST = math.degrees(math.asin(9.0 / 11.0))


def pm_control(K, z, p) -> float:
    """Phase margin (deg) of K (s/z+1)/(s/p+1)/s^2 by python-control."""
    L = control.tf([K / z, K], [1.0 / p, 1.0, 0.0, 0.0])
    _gm, pm, _wcg, _wcp = control.margin(L)
    return float(pm)


def test_the_known_optimum_is_the_brute_force_one():
    best = max(((pm_control(K, z, p), K, z, p)
                for K in np.geomspace(1.0, 10.0, 41)
                for z in np.linspace(1.0, 8.0, 8)
                for p in np.linspace(2.0, 10.0, 9)), key=lambda r: r[0])
    pm, K, z, p = best
    assert (z, p) == (Z_BEST, P_BEST)
    assert K == pytest.approx(K_BEST, rel=0.03)                 # the K grid's spacing is 6 %
    assert PM_BEST - 0.1 <= pm <= PM_BEST + 1e-9
    assert pm_control(K_BEST, Z_BEST, P_BEST) == pytest.approx(PM_BEST, abs=1e-4)


@pytest.mark.parametrize("method", ["cobyqa", "cobyla", "nelder-mead"])
def test_tune_finds_the_optimum_from_several_starts(method):
    spec = load_tune(TUNE)
    spec.options.method = method
    spec.options.starts = 4
    spec.options.max_evaluations = 200
    (r,) = tune_each(spec.inputs, spec, spec.requirements, jobs=1, quiet=True, log=lambda m: None)
    c_params = r.names
    assert c_params == ["K", "Lead-Lag zero", "Lead-Lag pole"]
    for start in r.search.starts:                              # every start on its own
        from flixpy.tuning.problem import Condition
        cond = Condition(spec.inputs[0], spec, None)
        K, z, p = (q.from_unit(u) for q, u in zip(cond.params, start.u))
        assert z == pytest.approx(Z_BEST, abs=2e-3) and p == pytest.approx(P_BEST, abs=2e-2)
        # PM is flat in K (0.006 deg lower 2.5 % away from K_BEST): COBYLA's tol 1e-3 stops
        # anywhere in that valley, decided by the last bits of the objective (the margins
        # engine of issue 24 agrees with the old one to 1e-15 here and cobyla ended at
        # K = 3.08), so K within 3 % and the PM within 0.05 deg below
        assert -K == pytest.approx(K_BEST, rel=0.03)
        assert pm_control(-K, z, p) == pytest.approx(PM_BEST, abs=0.05)
    # the design written (rounded to 4 digits) and its margin as the tuner reports it
    K, z, p = r.x_after
    assert pm_control(-K, z, p) == pytest.approx(PM_BEST, abs=0.05)
    (g,) = [s for s in r.after.slacks if s.key.startswith("phase_margin")]
    assert g.value == pytest.approx(pm_control(-K, z, p), abs=1e-6)
    assert r.after.margins[0].pm_deg == pytest.approx(g.value)


def worst_pm(K, z, p):
    """The smaller phase margin of the two loops of the shared schedule:
    K lead/s^2 and K lead/(2 s^2), by python-control."""
    return min(pm_control(K, z, p), pm_control(K / 2.0, z, p))


def test_shared_schedule_maximizes_the_worst_condition():
    spec = load_tune(TUNE)
    spec.options.starts = 2
    spec.options.max_evaluations = 200
    paths = [DATA / "lead_double_integrator.Inp", DATA / "lead_double_integrator_half.Inp"]
    results = tune_shared(paths, spec, spec.requirements, jobs=1, quiet=True, log=lambda m: None)
    assert len(results) == 2 and results[0].x_after == results[1].x_after
    K, z, p = results[0].x_after
    # independent: brute force over K (z, p at their best bounds) with python-control;
    # the lead's phase is symmetric in log w about sqrt(10), so the best K puts the two
    # crossovers w1 * w2 = 10 apart
    Ks = np.geomspace(2.0, 8.0, 601)
    k_best = Ks[int(np.argmax([worst_pm(k, 1.0, 10.0) for k in Ks]))]
    assert (z, p) == (pytest.approx(1.0, abs=2e-3), pytest.approx(10.0, abs=2e-2))
    assert -K == pytest.approx(k_best, rel=0.01)
    assert worst_pm(-K, z, p) == pytest.approx(worst_pm(k_best, 1.0, 10.0), abs=0.05)
    assert worst_pm(k_best, 1.0, 10.0) < PM_BEST - 1.0           # sharing costs margin
    for r in results:                                            # each condition's own report
        (g,) = [s for s in r.after.slacks if s.key.startswith("phase_margin")]
        half = "half" in r.path.name
        assert g.value == pytest.approx(pm_control(-K / (2.0 if half else 1.0), z, p), abs=1e-6)
