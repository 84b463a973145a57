"""A system's m-file as a named state-space object, and systems as MAT-files,
read back by GNU Octave's control package and scipy (issue 21, "Matlab and Octave").

``sys = NAME;`` (one output) builds ``ss(A, B, C, D, 'StateName', ...,
'InputName', ..., 'OutputName', ...)``; Octave (its ``control`` package,
which the m-file loads itself) writes back the matrices of ``ssdata(sys)``
and the names of ``sys.InputName`` etc.: they must equal the systems file's
matrices bit for bit and its labels.  ``[A,B,C,D] = NAME;`` still gives the
matrices (the seed's ``init.m``: tests/test_seed_init_octave.py).

With ``--mat-format binary`` a system is also a MAT-file holding one struct
(matrices, title, names), read by Octave's ``load`` and ``scipy.io.loadmat``.

Skipped without octave-cli or its control package; failed instead under
``FLIXPY_REQUIRE_OPTIONAL=1`` (``.ci/run`` installs both)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest
import scipy.io

from cli_helper import run_cli
from conftest import T82_INP, require_optional
from flixpy.datasets import MatlabConversion
from flixpy.model import System
from flixpy.programs.export import _comment, export
from flixpy.runner import run_file
from flixpy.systems_file import SystemsFile, load
from test_export_octave import DUMP, OCTAVE, _octave, _read_back, _systems

NAMES = """
function names(fname, c)
  f = fopen(fname, 'w');
  for k = 1:numel(c)
    fprintf(f, '%s\\n', c{k});
  end
  fclose(f);
end
"""


def _has_control() -> bool:
    if not OCTAVE:
        return False
    r = subprocess.run([OCTAVE, "--no-gui", "--norc", "--quiet", "--eval",
                        "pkg load control; disp(exist('ss'))"], capture_output=True, text=True,
                       timeout=120)
    return r.returncode == 0 and r.stdout.strip() in ("2", "5")


@pytest.fixture(scope="module", autouse=True)
def octave_control():
    require_optional(OCTAVE, "octave-cli", "Debian package 'octave'; .ci/run installs it")
    return require_optional(_has_control(), "Octave's control package",
                            "Debian package 'octave-control'; .ci/run installs it")


@pytest.fixture(scope="module")
def t82(tmp_path_factory):
    d = tmp_path_factory.mktemp("t82ss")
    shutil.copy(T82_INP, d / T82_INP.name)
    run_file(d / T82_INP.name, log=lambda m: None)
    return d, load(d / "Space_Plane_T82.h5")


def _check_ss(folder, pairs):
    """``pairs``: (function name, System).  Octave builds ``sys = NAME`` and
    writes its matrices and names; compare with the systems."""
    (folder / "dump.m").write_text(DUMP)
    (folder / "names.m").write_text(NAMES)
    lines = []
    for fname, _ in pairs:
        lines += [f"sys = {fname};", "assert(isa(sys, 'ss'));", "[a, b, c, d] = ssdata(sys);"]
        lines += [f"dump('{fname}_{x}.out', {x.lower()});" for x in "ABCD"]
        lines += [f"names('{fname}_{w}.out', sys.{w}Name);" for w in ("Input", "State", "Output")]
        lines += [f"[A, B, C, D] = {fname};", f"dump('{fname}_A4.out', A);"]
    lines.append("fid = fopen('done.out', 'w'); fprintf(fid, 'ok\\n'); fclose(fid);")
    res = _octave(folder, "\n".join(lines) + "\n")
    assert (folder / "done.out").exists(), f"octave failed:\n{res.stdout}\n{res.stderr}"
    for fname, s in pairs:
        for x in "ABCD":
            got, want = _read_back(folder / f"{fname}_{x}.out"), getattr(s, x)
            assert got.shape == want.shape and got.tobytes() == want.tobytes(), (fname, x)
        assert _read_back(folder / f"{fname}_A4.out").tobytes() == s.A.tobytes()
        for w, labels in (("Input", s.inputs), ("State", s.states), ("Output", s.outputs)):
            got = (folder / f"{fname}_{w}.out").read_text().splitlines()
            assert got == [_comment(x) for x in labels], (fname, w)


def test_octave_builds_the_named_ss_of_every_example_system(t82):
    folder, sf = t82
    mfiles = {p.stem for p in folder.glob("*.m")}
    pairs = []
    for p in sorted(folder.glob("*.m")):            # line 2 of each m-file: % <title>
        title = p.read_text().splitlines()[1][2:]
        pairs.append((p.stem, sf.system(title)))
    assert len(pairs) == len(mfiles) >= 5
    _check_ss(folder, pairs)


def test_octave_builds_ss_of_odd_systems(tmp_path):
    """Quotes, percent signs and non-ASCII in labels, a static gain (no
    states) and a system without inputs."""
    rng = np.random.default_rng(21)
    systems = [(f, s) for f, s in _systems(rng) if f != "extremes"]
    sf = SystemsFile([s for _, s in systems])
    out = tmp_path / "odd"
    for fname, s in systems:
        export(MatlabConversion(title=s.title, what="System", filename=fname + ".m"), sf, out)
    _check_ss(out, systems)


def test_without_ss_one_output_says_what_to_do(tmp_path):
    """Octave without the control package on its path: ``sys = NAME`` fails
    with a message naming the package and the [A,B,C,D] form."""
    s = System("P", [[-1.0]], [[1.0]], [[1.0]], [[0.0]])
    export(MatlabConversion(title="P", what="System", filename="p1.m"), SystemsFile([s]),
           tmp_path)
    # where ss is missing: which() finds nothing and pkg cannot load the package
    (tmp_path / "which.m").write_text("function r = which(n)\n  r = '';\nend\n")
    (tmp_path / "pkg.m").write_text("function pkg(varargin)\n  error('no packages');\nend\n")
    res = _octave(tmp_path, "try\n  sys = p1;\ncatch e\n  disp(e.message);\nend\n"
                  "[A, B, C, D] = p1; disp(A);\n")
    assert "needs ss" in res.stdout and "pkg install -forge control" in res.stdout
    assert "[A,B,C,D] = p1 gives the matrices" in res.stdout
    assert res.stdout.strip().endswith("-1")


def test_systems_as_mat_files_read_by_octave_and_scipy(t82, tmp_path, capsys):
    folder, sf = t82
    title = "Open-Loop System at T=82 sec"
    out = tmp_path / "bin"
    code, so, _err = run_cli(capsys, "export", folder / "Space_Plane_T82.h5", title,
                             "--out-dir", out, "--mat-format", "binary")
    assert code == 0
    name = "Open_Loop_System_at_T_82_sec"
    assert sorted(p.name for p in out.iterdir()) == [name + ".m", name + ".mat"]
    s = sf.system(title)
    got = scipy.io.loadmat(out / f"{name}.mat", squeeze_me=False)[name][0, 0]
    for x in "ABCD":
        assert got[x].shape == getattr(s, x).shape and np.array_equal(got[x], getattr(s, x))
    assert str(got["title"][0]) == title
    for w, labels in (("Input", s.inputs), ("State", s.states), ("Output", s.outputs)):
        assert [str(c[0][0]) for c in got[f"{w}Name"]] == [_comment(x) for x in labels]
    (out / "dump.m").write_text(DUMP)
    (out / "names.m").write_text(NAMES)
    res = _octave(out, f"load('{name}.mat');\nS = {name};\n"
                  "dump('A.out', S.A); dump('D.out', S.D); names('in.out', S.InputName);\n"
                  "fid = fopen('title.out', 'w'); fprintf(fid, '%s', S.title); fclose(fid);\n")
    assert (out / "A.out").exists(), res.stderr
    assert _read_back(out / "A.out").tobytes() == s.A.tobytes()
    assert _read_back(out / "D.out").tobytes() == s.D.tobytes()
    assert (out / "in.out").read_text().splitlines() == [_comment(x) for x in s.inputs]
    assert (out / "title.out").read_text() == title
