"""Batch execution: order, retained matrices, single datasets, several files."""

import numpy as np
import scipy.linalg

import flixpy
from flixpy.runner import run_file
from flixpy.systems_file import SystemsFile, save
from flixpy.model import Matrix

from cli_helper import run_cli

# A double integrator x1' = x2, x2' = u built from two 1/s blocks, augmented
# nothing, LQR with Q = I, R = 1: the closed form is K = [1, sqrt(3)].
NO_BATCH = """\
SYSTEM OF TRANSFER FUNCTIONS ...
Double Integrator
Continuous
TF. Block # 1 (1/s) Order of Numer, Denom= 0 1
Numer 0.0 1.0
Denom 1.0 0.0
TF. Block # 2 (1/s) Order of Numer, Denom= 0 1
Numer 0.0 1.0
Denom 1.0 0.0
Block #, from Input #, Gain
 2 1 1.0
Block #, from Block #, Gain
 1 2 1.0
Outpt #, from Block #, Gain
 1 1 1.0
 2 2 1.0
CREATE A NEW SYSTEM FROM AN OLD SYSTEM... (Titles of the New and Old Systems)
Plant
Double Integrator
TRUNCATE OR REORDER THE SYSTEM INPUTS, STATES, AND OUTPUTS
Extract Outputs: 1 2
LINEAR QUADRATIC REGULATOR STATE-FEEDBACK CONTROL DESIGN
Double Integrator LQR
Plant Model Used to Design the Control System from: Plant
Criteria Optimization Output is Matrix C
State Penalty Weight (Qc) is Matrix: Q2 State Weight
Control Penalty Weight (Rc) is Matrix: R1 Control Weight
Continuous LQR Solution Using Laub Method
LQR State-Feedback Control Gain Matrix K2 Double Integrator Gain
CONVERT TO MATLAB FORMAT ........ (Title, System/Matrix, m-filename)
Plant
System
plant.m
"""

WEIGHTS = """\
MATRIX ........ (Title, Name, Size, Values by Row)
State Weight
Name = Q2
Size = 2 X 2
1 0
0 1
MATRIX ........ (Title, Name, Size, Values by Row)
Control Weight
Name = R1
Size = 1 X 1
1
MATRIX ........ (Title, Name, Size, Values by Row)
Scratch
Name = S
Size = 1 X 1
5
"""


def write(tmp_path, name, text, weights=True):
    p = tmp_path / name
    p.write_text(text)
    if weights:
        p.with_suffix(".Qdr").write_text(WEIGHTS)
    return p


def test_no_batch_runs_all_datasets_in_order(tmp_path):
    p = write(tmp_path, "di.Inp", NO_BATCH)
    r = run_file(p, log=lambda m: None)
    K = r.systems.matrix("K2").values
    assert np.allclose(K, [[1.0, np.sqrt(3.0)]], rtol=1e-12)
    # an independent check of the realized plant: P from the Riccati equation
    s = r.systems.system("Plant")
    P = scipy.linalg.solve_continuous_are(s.A, s.B, s.C.T @ s.C, np.eye(1))
    assert np.allclose(K, s.B.T @ P)
    assert (tmp_path / "plant.m").exists()
    assert r.systems.matrix("S").values[0, 0] == 5.0      # no batch: the file is updated, not rebuilt


def test_batch_keeps_only_retained_matrices(tmp_path):
    batch = ("BATCH MODE INSTRUCTIONS\nB\nRetain Matrix : State Weight\nRetain Matrix : Control Weight\n"
             "Transf-Function : Double Integrator\nSystem Modificat : Plant\nLQR Control Des : Double Integrator LQR\n")
    p = write(tmp_path, "b.Inp", batch + NO_BATCH)
    for _ in range(2):
        r = run_file(p, log=lambda m: None)
        assert set(r.systems.names) == {"Q2", "R1", "K2"}     # S dropped, weights kept
        assert set(r.systems.titles) == {"Double Integrator", "Plant"}
    assert not (tmp_path / "plant.m").exists()              # the batch has no To Matlab step


def test_single_dataset(tmp_path):
    p = write(tmp_path, "d.Inp", NO_BATCH)
    r = run_file(p, dataset="Double Integrator", log=lambda m: None)
    assert r.systems.titles == ["Double Integrator"] and "K2" not in r.systems.names


def test_several_files_and_a_failure(tmp_path, capsys):
    a = write(tmp_path, "a.Inp", NO_BATCH)
    bad = write(tmp_path, "bad.Inp", NO_BATCH.replace("Extract Outputs: 1 2", "Extract Outputs: 1 9"))
    c = write(tmp_path, "c.Inp", NO_BATCH)
    code, out, err = run_cli(capsys, "run", tmp_path)
    assert code == 1
    assert "a.Inp" in out and "c.Inp" in out and "bad.Inp" not in out
    assert "bad.Inp:" in err and "1 of 3 input files failed" in err
    assert a.with_suffix(".h5").exists() and c.with_suffix(".h5").exists()
    assert not bad.with_suffix(".h5").exists()


def test_systems_option_writes_only_that_file(tmp_path):
    p = write(tmp_path, "e.Inp", NO_BATCH, weights=False)
    target = tmp_path / "out" / "sys.h5"
    sf = SystemsFile(matrices=[Matrix("Q2", "State Weight", np.eye(2)), Matrix("R1", "Control Weight", [[1.0]])])
    save(sf, target)
    run_file(p, systems=target, log=lambda m: None)
    assert not p.with_suffix(".h5").exists() and not p.with_suffix(".Qdr").exists()
    assert "K2" in flixpy.open_systems(target).names
