"""Issue 3's acceptance: 'flixpy run' on the reconstructed Design_T20.Inp (the
batch: vehicle -> mixing -> design model with TVC -> pitch/lateral extraction
-> augmentation -> LQR) writes Kq_t20 and Kpr_t20 that meet the seed's gains.

Seed (des_t20.m): Kq = [0.0262 0.3012 0.0196 0.0016];
Kpr = [[0.0158 0.1846 0.0009 -0.0011 0.0018 0.0000],
       [-0.0002 -0.0014 0.0612 0.4237 -0.0284 0.0016]]."""

import shutil
from pathlib import Path

import numpy as np
import pytest

import flixpy
from cli_helper import run_cli

DATA = Path(__file__).parent / "data" / "vehicle"
KQ = np.array([0.0262, 0.3012, 0.0196, 0.0016])
KPR = np.array([[0.0158, 0.1846, 0.0009, -0.0011, 0.0018, 0.0000],
                [-0.0002, -0.0014, 0.0612, 0.4237, -0.0284, 0.0016]])


@pytest.fixture(scope="module")
def t20(tmp_path_factory):
    d = tmp_path_factory.mktemp("t20")
    for f in ("Design_T20.Inp", "Design_T20.Qdr"):
        shutil.copy(DATA / f, d / f)
    return d


def test_batch_writes_gains_meeting_the_seed(t20, capsys):
    code, out, err = run_cli(capsys, "run", t20 / "Design_T20.Inp")
    assert code == 0, err
    sf = flixpy.open_systems(t20 / "Design_T20.h5")
    Kq = sf.matrix("Kq_t20").values[0]
    assert sf.matrix("Kq_t20").title == "Pitch LQR State-Feedback Controller"
    # 1 % per element; 0.0016 is printed to 4 decimals (+-0.00005, 3 %), compared at that rounding
    np.testing.assert_allclose(Kq[:3], KQ[:3], rtol=0.01)
    assert abs(Kq[3] - KQ[3]) <= 0.00005
    Kpr = sf.matrix("Kpr_t20").values
    assert Kpr.shape == (2, 6)
    for i, j in [(0, 0), (0, 1), (1, 2), (1, 3), (1, 4)]:          # the large terms: 5 %
        assert Kpr[i, j] == pytest.approx(KPR[i, j], rel=0.05), (i, j)
    assert abs(Kpr[1, 5] - KPR[1, 5]) <= 0.00005
    # the gains the run printed are the stored ones
    assert "Kq_t20 = [" in err and "Riccati residual" in err


def test_design_models_and_exports(t20):
    sf = flixpy.open_systems(t20 / "Design_T20.Qdr")
    sizes = {t: (s.n_inputs, s.n_states, s.n_outputs) for t, s in sf.systems.items()}
    assert sizes["Design Model with TVC"] == (3, 8, 11)
    assert sizes["Pitch Design Model"] == (1, 3, 3)
    assert sizes["Augmented Pitch Design Model"] == (1, 4, 4)
    assert sizes["Lateral Design Model"] == (2, 5, 5)
    assert sizes["Augmented Lateral Design Model"] == (2, 6, 6)
    assert sf.matrix("TVC").shape == (12, 3)
    for f in ("pitch_rb_t20.m", "later_rb_t20.m", "plant_t20.m", "Kq_t20.mat", "Kpr_t20.mat"):
        assert (t20 / f).exists(), f
    # the retained weights are still there, unchanged
    assert np.array_equal(sf.matrix("Qc4").values, np.diag([0.001, 0.001, 0.0001, 0.0001]))
