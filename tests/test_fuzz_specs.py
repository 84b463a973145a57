"""The seeded mutation fuzzer over the spec files, a few dozen mutants
(``tools/fuzz_specs.py`` runs thousands): every mutant of a dispersion file,
a requirements file or a tune file, run through the commands that read it,
exits 0, exits 1 with the requirement verdicts (a design that misses one), or
fails with exactly one ``flixpy: error:`` line naming the file (for a
dispersion file, its line); never an internal error, a traceback, a warning,
a failed dispersion case recorded with a Python exception's name, or a
write into the example.

The oracle is tested first: it must call the outcomes it exists to catch
findings."""

import importlib.util
import sys
from collections import Counter
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fuzz_specs", ROOT / "tools" / "fuzz_specs.py")
fuzz = sys.modules.setdefault("fuzz_specs", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(fuzz)

SEED = 7
COUNT = 30          # ten of each kind; a mutant takes 0.1 to 3 s
TIMEOUT = 60.0


def _mutant(kind):
    return next(m for m in fuzz.mutants(SEED, 3) if m.kind == kind)


@pytest.mark.parametrize("kind, out, err, outcome", [
    ("dispersion", "", "flixpy: internal error: MemoryError: (set FLIXPY_DEBUG=1 ...)\n", "internal"),
    ("dispersion", "", "Traceback (most recent call last):\n  File ...\n", "traceback"),
    ("dispersion", "", "flixpy: error: D.Inp: dispersion 'x': Iyy: expected a number\n", "unlocated"),
    ("dispersion", "", "flixpy: error: D.Inp:12: dispersion 'x': Iyy: expected a number\n", "error"),
    ("dispersion", "", "flixpy: error: other.Inp:3: expected a dataset header\n", "error"),
    ("dispersion", "", "x.py:3: RuntimeWarning: overflow\nflixpy: error: D.Inp:3: a\n", "noise"),
    ("dispersion", "  PASS  ...\n  FAIL  ...\n", "", "fail"),
    ("dispersion", "", "", "lines"),                         # exit 1 with nothing said
    ("requirements", "", "flixpy: error: D.Inp: [default] gain_margin[0]: missing to\n", "error"),
    ("requirements", "", "flixpy: error: [[free]] #7: a filter parameter needs 'field'\n", "unlocated"),
    ("tune", "", "flixpy: error: D.Inp: a\nflixpy: error: D.Inp: b\n", "lines"),
])
def test_the_oracle_calls_findings_findings(tmp_path, kind, out, err, outcome):
    m = _mutant(kind)
    assert fuzz.classify(1, out, err, m, tmp_path / "D.Inp").kind == outcome


def test_the_oracle_reads_the_failed_cases(tmp_path):
    import h5py

    m = _mutant("dispersion")
    with h5py.File(tmp_path / "out.h5", "w") as f:
        f.create_dataset("cases/error", data=["", "ZeroDivisionError: float division by zero"],
                         dtype=h5py.string_dtype())
    assert fuzz.classify(0, "", "", m, tmp_path / "D.Inp", tmp_path / "out.h5").kind == "case-internal"
    with h5py.File(tmp_path / "out.h5", "w") as f:
        f.create_dataset("cases/error", data=["flight vehicle 'V': Iyy = -3 must be positive"],
                         dtype=h5py.string_dtype())
    assert fuzz.classify(0, "", "", m, tmp_path / "D.Inp", tmp_path / "out.h5").kind == "ok"
    assert fuzz.classify(2, "", "", m, tmp_path / "D.Inp").kind == "exit"


def test_mutants_are_seeded():
    a = [(m.kind, m.source, m.data, m.command) for m in fuzz.mutants(SEED, 30)]
    assert a == [(m.kind, m.source, m.data, m.command) for m in fuzz.mutants(SEED, 30)]
    assert Counter(k for k, *_ in a) == {k: 10 for k in fuzz.KINDS}
    assert len({d for _, _, d, _ in a}) == 30


def test_mutants_of_the_spec_files(tmp_path_factory):
    ex = fuzz.prepare(tmp_path_factory.mktemp("fuzz_specs"))
    before = fuzz.snapshot(ex)
    outcomes = {m.index: (m, fuzz.run_mutant(m, ex, TIMEOUT)) for m in fuzz.mutants(SEED, COUNT)}
    counts = Counter(o.kind for _, o in outcomes.values())
    findings = [f"{o.kind}: {m.describe()}\n    {o.detail}" for m, o in outcomes.values()
                if o.kind in fuzz.FINDINGS]
    assert not findings, f"{dict(counts)}\n" + "\n".join(findings)
    assert counts["error"] >= COUNT // 3 and counts["ok"] + counts["fail"] >= COUNT // 10, dict(counts)
    assert fuzz.snapshot(ex) == before                  # no command wrote into the example
