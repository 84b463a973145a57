"""The seeded mutation fuzzer over the example inputs, a few hundred mutants
(``tools/fuzz_inputs.py`` runs thousands): every mutant of the example's and
the test data's ``.Inp`` files either runs (exit 0, every matrix finite) or
fails with exactly one ``flixpy: error:`` line naming the file and the line;
never an internal error, a traceback, a warning or a hang.

The oracle itself is tested first: it must call the outcomes it exists to
catch findings."""

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fuzz_inputs", ROOT / "tools" / "fuzz_inputs.py")
fuzz = sys.modules.setdefault("fuzz_inputs", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(fuzz)

SEED = 13
COUNT = 400
TIMEOUT = 30.0     # seconds per mutant; a run of the largest file takes about 0.3 s


@pytest.mark.parametrize("err, kind", [
    ("flixpy: internal error: LinAlgError: SVD did not converge (set FLIXPY_DEBUG=1 ...)\n", "internal"),
    ("Traceback (most recent call last):\n  File ...\nKeyError: 'x'\n", "traceback"),
    ("flixpy: error: line 2: expected the dataset title\n", "unlocated"),
    ("flixpy: error: X.Inp: unknown dataset header 'A'\n", "unlocated"),
    ("flixpy: error: X.Inp:3: a\nflixpy: error: X.Inp:4: b\n", "lines"),
    ("flixpy: error: X.Inp:3: found 'a\u2028b'\n", "lines"),
    ("flixpy: 1 of 1 input files failed\n", "lines"),
    (" ** On entry to DLASCL parameter number  4 had an illegal value\nflixpy: error: X.Inp:3: a\n", "noise"),
    ("x.py:3: RuntimeWarning: overflow encountered\nflixpy: error: X.Inp:3: a\n", "noise"),
    ("flixpy: error: X.Inp:3: flight vehicle 'V': a\n", "error"),
    ("flixpy: error: X.Inp: the file holds no datasets (it is empty or has only comments)\n", "error"),
])
def test_the_oracle_calls_findings_findings(tmp_path, err, kind):
    assert fuzz.classify(1, err, "X.Inp", tmp_path).kind == kind


def test_the_oracle_refuses_exit_0_without_finite_outputs(tmp_path):
    assert fuzz.classify(0, "", "X.Inp", tmp_path).kind == "nonfinite"      # nothing written
    # unless the run said the file has nothing to run (only a dispersion analysis)
    said = "X.Inp: nothing to run (no batch and no dataset that makes a system: dispersion)\n"
    assert fuzz.classify(0, said, "X.Inp", tmp_path).kind == "ok"
    assert fuzz.classify(0, said.replace("X.Inp", "Y.Inp"), "X.Inp", tmp_path).kind == "nonfinite"
    assert fuzz.classify(2, "", "X.Inp", tmp_path).kind == "exit"


def test_mutants_are_seeded():
    a = [(m.source, m.data) for m in fuzz.mutants(SEED, 20)]
    b = [(m.source, m.data) for m in fuzz.mutants(SEED, 20)]
    assert a == b
    assert len({d for _, d in a}) == 20                                   # and all different
    assert all(d != src.read_bytes() for src, d in a)


def test_mutants_of_the_examples():
    outcomes = {m.index: (m, fuzz.run_mutant(m, TIMEOUT)) for m in fuzz.mutants(SEED, COUNT)}
    counts = Counter(o.kind for _, o in outcomes.values())
    findings = [f"{o.kind}: {m.describe()}\n    {o.detail}" for m, o in outcomes.values()
                if o.kind in fuzz.FINDINGS]
    assert not findings, f"{dict(counts)}\n" + "\n".join(findings)
    assert counts["ok"] >= COUNT // 10 and counts["error"] >= COUNT // 2, dict(counts)


def test_line_patterns_take_linear_time():
    # a pattern whose neighbouring parts match the same text (\\s*#?\\s*, \\d+\\.?\\d*, \\d+.*:)
    # took 0.2-0.5 s on a 4000-character line that fails it, quadratic in the length
    from flixpy.limits import MAX_LINE_LENGTH
    starts = ["", "A", "3", "TF. Block ", "TF. Block # 1", "MODE", "MODE # 1", "Via Matrix",
              "Gyro No 1", "TVC Engine No: 1", "Acceleromet No 1", "LQR Control Des", "Order of Numer",
              "System Input 1 to Subsystem 1, Input 1, Gain=", "BATCH MODE INSTRUCTIONS ", "Definitions of"]
    slow = fuzz.scan_patterns(MAX_LINE_LENGTH, threshold=0.2, starts=starts)
    assert not slow, slow
