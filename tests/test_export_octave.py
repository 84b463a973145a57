"""Matlab export read back by GNU Octave (skipped when octave-cli is absent,
failed instead under ``FLIXPY_REQUIRE_OPTIONAL=1`` as in CI).

Octave calls each exported m-function ``[A,B,C,D] = name;`` and loads each
exported matrix with the seed's own command form ``load NAME -ascii``, then
writes every value back with ``%.17g``; the values must agree with the
systems file to a relative 1e-12 (in practice they are bit exact).
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from conftest import require_optional
from flixpy.datasets import MatlabConversion
from flixpy.model import Matrix, System
from flixpy.programs.export import export
from flixpy.systems_file import SystemsFile

OCTAVE = shutil.which("octave-cli")


@pytest.fixture(autouse=True)
def octave():
    """octave-cli, or a skip (a failure under FLIXPY_REQUIRE_OPTIONAL=1, as in CI)."""
    return require_optional(OCTAVE, "octave-cli", "Debian package 'octave'; .ci/run installs it")

RTOL = 1e-12


def _systems(rng):
    def sysm(title, n, m, p, scale=1.0):
        return System(title, rng.normal(size=(n, n)) * scale, rng.normal(size=(n, m)),
                      rng.normal(size=(p, n)), rng.normal(size=(p, m)) * 1e-9,
                      inputs=[f"Input {i + 1} δ (deg) / {title}" for i in range(m)],
                      states=[f"State % {i + 1}" for i in range(n)],
                      outputs=[f"Output {i + 1}, 'quoted'" for i in range(p)],
                      comments=["Made for the Octave check", "%{ not a block comment"])
    out = [
        ("pitch_rb_t20", sysm("Pitch Design Model / T20", 3, 1, 3)),
        ("vehicle", sysm("Vehicle, Max-Q = 82 s", 12, 9, 10, scale=1e4)),
        ("open_lp_T82", sysm("Open Loop", 5, 2, 2, scale=1e-6)),
        ("static_gain", System("Static", np.zeros((0, 0)), np.zeros((0, 3)),
                               np.zeros((2, 0)), rng.normal(size=(2, 3)))),
        ("no_inputs", System("Free", rng.normal(size=(2, 2)), np.zeros((2, 0)),
                             rng.normal(size=(1, 2)), np.zeros((1, 0)))),
    ]
    extreme = sysm("Extremes", 2, 2, 2)
    extreme.A[:] = [[-0.0, 5e-324], [1.7976931348623157e308, 1 / 3]]
    out.append(("extremes", extreme))
    return out


def _matrices(rng):
    return [Matrix("TVC", "TVC Matrix", rng.normal(size=(6, 4))),
            Matrix("Kq_t20", "Pitch LQR State-Feedback Controller", rng.normal(size=(1, 4))),
            Matrix("Kpr_t20", "Lateral LQR Gains", rng.normal(size=(2, 6)) * 1e-5),
            Matrix("One", "scalar", [[np.pi]])]


def _read_back(path: Path) -> np.ndarray:
    tok = path.read_text().split()
    r, c = int(tok[0]), int(tok[1])
    vals = np.array([float(x) for x in tok[2:]])
    assert vals.size == r * c, path
    return vals.reshape((c, r)).T  # written column-major


def _octave(cwd: Path, script: str) -> subprocess.CompletedProcess:
    (cwd / "flixpy_check.m").write_text(script)
    return subprocess.run([OCTAVE, "--no-gui", "--norc", "--quiet", "--no-window-system",
                           "--eval", "flixpy_check"], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


DUMP = """
function dump(fname, X)
  f = fopen(fname, 'w');
  fprintf(f, '%d %d\\n', size(X, 1), size(X, 2));
  fprintf(f, '%.17g\\n', X(:));
  fclose(f);
end
"""


def test_octave_reads_exports(tmp_path):
    rng = np.random.default_rng(2024)
    systems = _systems(rng)
    matrices = _matrices(rng)
    sf = SystemsFile([s for _, s in systems], matrices)
    out = tmp_path / "export"
    for fname, s in systems:
        export(MatlabConversion(title=s.title, what="System", filename=fname + ".m"), sf, out)
    for m in matrices:
        export(MatlabConversion(title=m.title, what="Matrix", matrix_name=m.name), sf, out)
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [f + ".m" for f, _ in systems] + [m.name + ".mat" for m in matrices])

    (out / "dump.m").write_text(DUMP)
    lines = []
    for fname, _ in systems:
        lines.append(f"[A,B,C,D] = {fname};")
        lines += [f"dump('{fname}_{x}.out', {x});" for x in "ABCD"]
    for m in matrices:
        lines.append(f"load {m.name} -ascii")          # the seed's command form
        lines.append(f"dump('{m.name}.out', {m.name});")
    lines.append("fid = fopen('done.out', 'w'); fprintf(fid, 'ok\\n'); fclose(fid);")
    res = _octave(out, "\n".join(lines) + "\n")
    assert (out / "done.out").exists(), f"octave failed:\n{res.stdout}\n{res.stderr}"

    for fname, s in systems:
        for x in "ABCD":
            want = getattr(s, x)
            got = _read_back(out / f"{fname}_{x}.out")
            assert got.shape == want.shape, (fname, x)
            np.testing.assert_allclose(got, want, rtol=RTOL, atol=0, err_msg=f"{fname} {x}")
            assert got.tobytes() == want.tobytes(), (fname, x)  # exact in practice
    for m in matrices:
        got = _read_back(out / f"{m.name}.out")
        assert got.shape == m.shape
        np.testing.assert_allclose(got, m.values, rtol=RTOL, atol=0, err_msg=m.name)


def test_octave_load_name_lookup(tmp_path):
    """Record Octave's lookup for ``load NAME -ascii``: ``NAME`` first, then
    ``NAME.mat`` -- so ``NAME.mat`` (what Matlab needs) works in Octave too."""
    (tmp_path / "dump.m").write_text(DUMP)
    (tmp_path / "P.mat").write_text("1 2\n")
    (tmp_path / "Q").write_text("3 4\n")
    (tmp_path / "Q.mat").write_text("5 6\n")
    res = _octave(tmp_path, "load P -ascii\ndump('P.out', P);\n"
                            "load Q -ascii\ndump('Q.out', Q);\n")
    assert (tmp_path / "Q.out").exists(), res.stderr
    assert _read_back(tmp_path / "P.out").tolist() == [[1.0, 2.0]]   # found P.mat
    assert _read_back(tmp_path / "Q.out").tolist() == [[3.0, 4.0]]   # exact name wins
