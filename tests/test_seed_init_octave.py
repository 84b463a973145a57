"""The seed's own Matlab script, run in GNU Octave on what flixpy exports.

``tests/data/matlab/init.m`` is Section 7's ``init.m`` (file-name case
adjusted for Linux, see the README beside it).  It is run in the folder where
``flixpy run`` wrote the T82 analysis input's Matlab files; every matrix it
loads must equal the systems file bit for bit.  The binary MAT-file option is
read back by Octave's plain ``load`` and by ``scipy.io.loadmat``.

Skipped when ``octave-cli`` is not installed, failed instead under
``FLIXPY_REQUIRE_OPTIONAL=1`` (``.ci/run`` installs Octave and sets it).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import scipy.io

from cli_helper import run_cli
from conftest import T82_INP
from flixpy.model import Matrix
from flixpy.programs.export import matrix_to_mat
from flixpy.runner import run_file
from flixpy.systems_file import load
from test_export_octave import DUMP, _octave, _read_back
from test_export_octave import octave  # noqa: F401  (autouse: skip, or fail in CI, without octave-cli)

INIT = Path(__file__).parent / "data" / "matlab" / "init.m"

# variables init.m defines from the exported files, and where they come from
SYSTEMS = {
    "v": "Space-Plane Launch Vehicle at T=82 sec (Max-Q), with Slosh and Flex",
    "a": "System of Six TVC Actuators",
    "c": "Flight Control System at T=82 sec",
    "o": "Open-Loop System at T=82 sec",
    "s": "Closed-Loop Simulation System at T=82 sec",
}


@pytest.fixture(scope="module")
def t82(tmp_path_factory):
    d = tmp_path_factory.mktemp("t82")
    shutil.copy(T82_INP, d / T82_INP.name)
    run_file(d / T82_INP.name, log=lambda m: None)
    return d, load(d / "Space_Plane_T82.h5")


def test_seed_init_m_loads_the_exports(t82):
    folder, sf = t82
    shutil.copy(INIT, folder / "init.m")
    (folder / "dump.m").write_text(DUMP)
    lines = ["init"]
    for k in SYSTEMS:
        lines += [f"dump('{X}{k}.out', {X}{k});" for X in "ABCD"]
    lines += ["dump('TVC.out', TVC);", "dump('gains.out', [r2d Km_the Km_q Kl_bet Kn_r]);",
              "fid = fopen('done.out', 'w'); fprintf(fid, 'ok\\n'); fclose(fid);"]
    res = _octave(folder, "\n".join(lines) + "\n")
    assert (folder / "done.out").exists(), f"init.m failed in Octave:\n{res.stdout}\n{res.stderr}"
    for k, title in SYSTEMS.items():
        s = sf.system(title)
        for X in "ABCD":
            got = _read_back(folder / f"{X}{k}.out")
            want = getattr(s, X)
            assert got.shape == want.shape, (title, X)
            assert got.tobytes() == want.tobytes(), (title, X)      # bit-exact
    tvc = _read_back(folder / "TVC.out")
    assert tvc.shape == sf.matrix("TVC").shape
    assert tvc.tobytes() == sf.matrix("TVC").values.tobytes()
    np.testing.assert_array_equal(_read_back(folder / "gains.out"),
                                  [[180 / np.pi, 0.073, 1.1, -1.45, 2.0]])


def test_binary_mat_file_read_by_octave_load_and_loadmat(t82, tmp_path, capsys):
    folder, sf = t82
    out = tmp_path / "bin"
    code, so, err = run_cli(capsys, "export", folder / "Space_Plane_T82.h5", "TVC",
                            "--out-dir", out, "--mat-format", "binary")
    assert code == 0, err
    path = out / "TVC.mat"
    assert so.strip() == str(path)
    want = sf.matrix("TVC").values
    got = scipy.io.loadmat(path)["TVC"]
    assert got.dtype == np.float64 and got.tobytes() == want.tobytes()
    extra = [Matrix("E", "empty", np.zeros((0, 3))), Matrix("Tiny", "extremes",
                                                            [[5e-324, -0.0, 1.7976931348623157e308]])]
    for m in extra:
        (out / f"{m.name}.mat").write_bytes(matrix_to_mat(m))
    (out / "dump.m").write_text(DUMP)
    script = ("load TVC\ndump('TVC.out', TVC);\nload E\ndump('E.out', E);\n"
              "load Tiny\ndump('Tiny.out', Tiny);\n"
              "fid = fopen('done.out', 'w'); fprintf(fid, 'ok\\n'); fclose(fid);\n")
    res = _octave(out, script)                               # plain load, no -ascii
    assert (out / "done.out").exists(), f"octave failed:\n{res.stdout}\n{res.stderr}"
    assert _read_back(out / "TVC.out").tobytes() == want.tobytes()
    assert _read_back(out / "E.out").shape == (0, 3)
    assert _read_back(out / "Tiny.out").tobytes() == extra[1].values.tobytes()
