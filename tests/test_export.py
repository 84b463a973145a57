"""Matlab export: m-file text, ASCII matrix files, the CONVERT dataset runner."""

from __future__ import annotations

import re

import numpy as np
import pytest

from flixpy.datasets import MatlabConversion
from flixpy.errors import FlixpyError
from flixpy.model import Matrix, System
from flixpy.programs.export import (check_matlab_identifier, export, matrix_filename,
                                    matrix_to_ascii, system_to_mfile)
from flixpy.systems_file import SystemsFile


def plant(n=3, m=2, p=2, seed=0, title="Pitch Design Model"):
    rng = np.random.default_rng(seed)
    return System(title, rng.normal(size=(n, n)) * 1e3, rng.normal(size=(n, m)),
                  rng.normal(size=(p, n)), rng.normal(size=(p, m)) * 1e-7,
                  inputs=[f"in {i}" for i in range(m)], states=[f"st {i}" for i in range(n)],
                  outputs=[f"out {i}" for i in range(p)], source="T20.Inp: vehicle",
                  comments=["line one"])


def parse_mfile(text: str) -> dict[str, np.ndarray]:
    """A tiny reader for the m-files the exporter writes."""
    lines = text.splitlines()
    assert re.fullmatch(r"function \[A,B,C,D\] = [A-Za-z]\w*", lines[0])
    out, i = {}, 1
    while i < len(lines):
        s = lines[i]
        m = re.fullmatch(r"([ABCD]) = zeros\((\d+),(\d+)\);", s)
        if m:
            out[m.group(1)] = np.zeros((int(m.group(2)), int(m.group(3))))
        elif re.fullmatch(r"[ABCD] = \[", s):
            name, rows, cur = s[0], [], []
            i += 1
            while lines[i] != "];":
                t = lines[i].strip()
                cont = t.endswith("...")
                cur += [float(x) for x in t.removesuffix("...").split()]
                if not cont:
                    rows.append(cur)
                    cur = []
                i += 1
            out[name] = np.array(rows)
        elif s.startswith("inputs = "):       # the labels and the ss of 'sys = NAME'
            break
        else:
            assert s.startswith("%") or s == "end", s
        i += 1
    assert lines[-1] == "end"
    return out


def test_mfile_text_parses_back_exactly():
    s = plant(n=4, m=9, p=3)
    s.A[0, 0] = -0.0
    s.A[1, 1] = 5e-324
    s.A[2, 2] = 1.7976931348623157e308
    text = system_to_mfile(s, "pitch_rb_t20.m")
    assert text.startswith("function [A,B,C,D] = pitch_rb_t20\n% Pitch Design Model\n")
    got = parse_mfile(text)
    for x in "ABCD":
        assert got[x].shape == getattr(s, x).shape
        assert got[x].tobytes() == getattr(s, x).tobytes()
    assert "% Inputs  (9):" in text and "%   1  in 0" in text and "%   9  in 8" in text
    assert "% States  (4):" in text and "% Outputs (3):" in text
    assert "% Source: T20.Inp: vehicle" in text and "% line one" in text


def test_mfile_empty_matrices():
    s = System("static", np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), [[1.0, 2.0]])
    text = system_to_mfile(s, "gain")
    assert "A = zeros(0,0);" in text and "B = zeros(0,2);" in text
    assert "C = zeros(1,0);" in text
    assert parse_mfile(text)["D"].tolist() == [[1.0, 2.0]]


def test_mfile_comments_are_safe():
    s = System("title\nwith newline %{", [[1.0]], [[1.0]], [[1.0]], [[0.0]],
               inputs=["a\rb"], states=["%{"], outputs=["}%"])
    text = system_to_mfile(s, "x.m")
    for line in text.splitlines():
        assert line.strip() != "%{" and line.strip() != "%}"
    parse_mfile(text)


@pytest.mark.parametrize("name", ["1abc.m", "_x.m", "a-b.m", "a b.m", "end.m", "x.txt",
                                  "a" * 64 + ".m", "", "é.m"])
def test_bad_mfile_names(name):
    with pytest.raises(FlixpyError):
        system_to_mfile(plant(), name)


def test_identifier_rule():
    assert check_matlab_identifier("Kq_t20", "x") == "Kq_t20"
    assert check_matlab_identifier("a" * 63, "x")
    for bad in ("", "9a", "a.b", "for", "a$"):
        with pytest.raises(FlixpyError):
            check_matlab_identifier(bad, "x")


def test_matrix_ascii_exact():
    rng = np.random.default_rng(3)
    v = rng.normal(size=(3, 4)) * 10.0 ** rng.integers(-300, 300, size=(3, 4))
    v[0, 0] = -0.0
    text = matrix_to_ascii(Matrix("K", "Gain", v))
    rows = text.splitlines()
    assert len(rows) == 3
    back = np.array([[float(x) for x in r.split()] for r in rows])
    assert back.tobytes() == v.tobytes()
    assert rows[0].startswith("   -0.0000000000000000e+00")


def test_matrix_ascii_empty_refused():
    with pytest.raises(FlixpyError, match="empty"):
        matrix_to_ascii(Matrix("E", "empty", np.zeros((0, 3))))


def test_matrix_filename():
    assert matrix_filename("TVC") == "TVC.mat"
    with pytest.raises(FlixpyError):
        matrix_filename("bad name")


def _sf():
    return SystemsFile([plant(title="Pitch Design Model")],
                       [Matrix("Kq_t20", "Pitch LQR State-Feedback Controller",
                               [[1.5, -2.0, 3e-9]]),
                        Matrix("TVC", "TVC Matrix", np.eye(2))])


def test_export_system(tmp_path):
    ds = MatlabConversion(title="Pitch Design Model", file="T20.Inp", line=195,
                          what="System", filename="pitch_rb_t20.m")
    paths = export(ds, _sf(), tmp_path)
    assert paths == [tmp_path / "pitch_rb_t20.m"]
    got = parse_mfile(paths[0].read_text())
    np.testing.assert_array_equal(got["A"], _sf().system("Pitch Design Model").A)
    assert not list(tmp_path.glob("*.tmp"))


def test_export_matrix(tmp_path):
    ds = MatlabConversion(title="Pitch LQR State-Feedback Controller", file="T20.Inp",
                          line=200, what="Matrix", matrix_name="Kq_t20")
    paths = export(ds, _sf(), tmp_path / "out")
    assert paths == [tmp_path / "out" / "Kq_t20.mat"]
    back = np.loadtxt(paths[0], ndmin=2)
    np.testing.assert_array_equal(back, [[1.5, -2.0, 3e-9]])


def test_export_overwrites_atomically(tmp_path):
    ds = MatlabConversion(title="TVC Matrix", what="Matrix", matrix_name="TVC")
    (tmp_path / "TVC.mat").write_text("old")
    export(ds, _sf(), tmp_path)
    assert np.loadtxt(tmp_path / "TVC.mat").tolist() == [[1.0, 0.0], [0.0, 1.0]]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TVC.mat"]


def test_export_unknown_system_is_located(tmp_path):
    ds = MatlabConversion(title="Pitch Design Modle", file="T20.Inp", line=195,
                          what="System", filename="p.m")
    with pytest.raises(FlixpyError) as ei:
        export(ds, _sf(), tmp_path)
    e = ei.value
    assert (e.file, e.line, e.kind, e.title) == ("T20.Inp", 195, "Matlab conversion",
                                                 "Pitch Design Modle")
    assert "no system titled 'Pitch Design Modle'" in str(e)
    assert "did you mean 'Pitch Design Model'" in str(e)
    assert str(e).startswith("T20.Inp:195: Matlab conversion 'Pitch Design Modle': ")
    assert not list(tmp_path.iterdir())


def test_export_unknown_matrix_and_bad_names_are_located(tmp_path):
    for ds in (MatlabConversion(title="x", file="f.Inp", line=7, what="Matrix",
                                matrix_name="Kq"),
               MatlabConversion(title="Pitch Design Model", file="f.Inp", line=7,
                                what="System", filename="2bad.m"),
               MatlabConversion(title="Pitch Design Model", file="f.Inp", line=7,
                                what="System", filename=""),
               MatlabConversion(title="x", file="f.Inp", line=7, what="Vector")):
        with pytest.raises(FlixpyError) as ei:
            export(ds, _sf(), tmp_path)
        assert ei.value.file == "f.Inp" and ei.value.line == 7


def test_export_files_make_content_without_writing(tmp_path):
    from flixpy.programs.export import export_files

    sf = SystemsFile([plant()], [Matrix("TVC", "TVC Matrix", np.arange(6.0).reshape(2, 3))])
    d = MatlabConversion(title="Pitch Design Model", what="System", filename="pitch_rb_t20.m")
    ((path, data),) = export_files(d, sf, tmp_path / "out")
    assert path == tmp_path / "out" / "pitch_rb_t20.m" and not (tmp_path / "out").exists()
    assert data == system_to_mfile(sf.system("Pitch Design Model"), "pitch_rb_t20.m").encode()
    m = MatlabConversion(title="TVC Matrix", what="Matrix", matrix_name="TVC")
    ((path, data),) = export_files(m, sf, tmp_path)
    assert path.name == "TVC.mat" and data == matrix_to_ascii(sf.matrix("TVC")).encode()
    with pytest.raises(FlixpyError, match="'ascii' or 'binary'"):
        export_files(m, sf, tmp_path, mat_format="v7.3")


def test_binary_mat_file(tmp_path):
    import scipy.io
    from flixpy.programs.export import matrix_to_mat

    rng = np.random.default_rng(5)
    mat = Matrix("Kpr_t20", "Lateral LQR Gains", rng.normal(size=(2, 6)) * 1e-5)
    data = matrix_to_mat(mat)
    assert data == matrix_to_mat(mat)                       # no time stamp: reproducible
    assert data.startswith(b"MATLAB 5.0 MAT-file") and data[126:128] == b"IM"   # little endian
    sf = SystemsFile([], [mat])
    paths = export(MatlabConversion(title=mat.title, what="Matrix", matrix_name="Kpr_t20"),
                   sf, tmp_path, mat_format="binary")
    assert paths == [tmp_path / "Kpr_t20.mat"] and paths[0].read_bytes() == data
    got = scipy.io.loadmat(paths[0])
    assert [k for k in got if not k.startswith("__")] == ["Kpr_t20"]
    assert got["Kpr_t20"].tobytes() == mat.values.tobytes()
    with pytest.raises(FlixpyError, match="not a valid Matlab name"):
        matrix_to_mat(Matrix("2x", "bad", [[1.0]]))


# ------------------------------------------------- m-file names stay in the output folder (issue 23 item 7)
def _t20_run_folder(tmp_path, mfile):
    """A folder holding the T20 design input (its first m-file name replaced
    by ``mfile``) and the outputs of a run of the original; (input, line of
    the name, snapshot of the folder's files)."""
    import shutil

    from conftest import T20_SEED
    from flixpy.runner import run_file

    folder = tmp_path / "work"
    folder.mkdir()
    inp = folder / "Design_T20.Inp"
    text = T20_SEED.read_text()
    inp.write_text(text)
    shutil.copy(T20_SEED.with_suffix(".Qdr"), folder / "Design_T20.Qdr")
    run_file(inp, log=lambda m: None)
    lines = text.split("\n")
    line = lines.index("pitch_rb_t20.m") + 1
    lines[line - 1] = mfile
    inp.write_text("\n".join(lines))
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    return inp, line, before


@pytest.mark.parametrize("mfile,why", [
    ("../startup.m", "contains '..'"),
    ("sub/../../startup.m", "contains '..'"),
    ("{outside}/startup.m", "is an absolute path"),
])
def test_mfile_name_outside_the_output_folder_is_refused_at_its_line(capsys, tmp_path, mfile, why):
    from cli_helper import run_cli

    outside = tmp_path / "home"
    outside.mkdir()
    mfile = mfile.format(outside=outside)
    inp, line, before = _t20_run_folder(tmp_path, mfile)
    code, out, err = run_cli(capsys, "run", inp)
    assert code == 1, err
    assert (f"flixpy: error: Design_T20.Inp:{line}: Matlab conversion 'Pitch Design Model': "
            f"m-file name '{mfile}' {why}") in err, err
    assert "Traceback" not in err and "internal error" not in err
    assert not (tmp_path / "startup.m").exists() and list(outside.iterdir()) == []
    assert {p.name: p.read_bytes() for p in inp.parent.iterdir()} == before


@pytest.mark.parametrize("link", ["folder", "file"])
def test_mfile_name_through_a_symlink_out_of_the_folder_is_refused(capsys, tmp_path, link):
    from cli_helper import run_cli

    outside = tmp_path / "home"
    outside.mkdir()
    (outside / "startup.m").write_text("% the user's own\n")
    mfile = "lnk/startup.m" if link == "folder" else "mine.m"
    inp, line, before = _t20_run_folder(tmp_path, mfile)
    if link == "folder":
        (inp.parent / "lnk").symlink_to(outside)
    else:
        (inp.parent / "mine.m").symlink_to(outside / "startup.m")
    code, out, err = run_cli(capsys, "run", inp)
    assert code == 1, err
    assert (f"flixpy: error: Design_T20.Inp:{line}: Matlab conversion 'Pitch Design Model': "
            f"m-file name '{mfile}' resolves outside the output folder") in err, err
    assert (outside / "startup.m").read_text() == "% the user's own\n"
    assert sorted(p.name for p in outside.iterdir()) == ["startup.m"]
    assert {p.name: p.read_bytes() for p in inp.parent.iterdir() if not p.is_symlink()} == before


def test_mfile_in_a_subfolder_of_the_output_folder_is_still_written(tmp_path):
    ds = MatlabConversion(title="Pitch Design Model", file="T20.Inp", line=195,
                          what="System", filename="sub/pitch_rb_t20.m", filename_line=197)
    assert export(ds, _sf(), tmp_path) == [tmp_path / "sub" / "pitch_rb_t20.m"]


@pytest.mark.parametrize("name", ["../x.m", "/tmp/x.m", "a/../../x.m"])
def test_export_refuses_a_name_outside_the_folder_at_the_name_line(tmp_path, name):
    out = tmp_path / "out"
    out.mkdir()
    ds = MatlabConversion(title="Pitch Design Model", file="T20.Inp", line=195,
                          what="System", filename=name, filename_line=197)
    with pytest.raises(FlixpyError) as ei:
        export(ds, _sf(), out)
    e = ei.value
    assert (e.file, e.line, e.kind, e.title) == ("T20.Inp", 197, "Matlab conversion",
                                                 "Pitch Design Model")
    assert list(tmp_path.rglob("x.m")) == []


def test_matrix_file_that_is_a_symlink_out_of_the_folder_is_refused(tmp_path):
    outside = tmp_path / "home"
    outside.mkdir()
    (outside / "secret").write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / "TVC.mat").symlink_to(outside / "secret")
    ds = MatlabConversion(title="TVC Matrix", file="f.Inp", line=7, what="Matrix",
                          matrix_name="TVC", what_line=9)
    with pytest.raises(FlixpyError, match="matrix file 'TVC.mat' resolves outside") as ei:
        export(ds, _sf(), out)
    assert ei.value.line == 9
    assert (outside / "secret").read_text() == "keep"


def test_matrix_conversion_file_name_outside_the_folder_is_refused_at_parse():
    from flixpy.inp import parse_text

    text = ("CONVERT TO MATLAB FORMAT ........\nGains\nMatrix Kq\n../../Kq.mat\n")
    with pytest.raises(FlixpyError) as ei:
        parse_text(text, "f.Inp")
    assert str(ei.value) == ("f.Inp:4: Matlab conversion 'Gains': file name '../../Kq.mat' "
                             "contains '..': expected a file name inside the output folder")


@pytest.mark.parametrize("mfile,why", [
    ("startup.M", "expected an m-file name ending in .m, found 'startup.M'"),
    ("2startup.m", "m-file name '2startup' is not a valid Matlab name"),
    ("../startup.M", "m-file name '../startup.M' contains '..'"),
])
def test_mfile_name_that_is_not_a_matlab_function_name_is_refused_at_its_line(capsys, tmp_path,
                                                                              mfile, why):
    """An upper-case '.M' passed the parser (which compared in lower case) and was refused
    by the exporter as "must end in .m" at the dataset's first line, not at the name's;
    a name Matlab cannot call was refused at the dataset's line too."""
    from cli_helper import run_cli

    inp, line, before = _t20_run_folder(tmp_path, mfile)
    code, out, err = run_cli(capsys, "run", inp)
    assert code == 1, err
    assert f"flixpy: error: Design_T20.Inp:{line}: Matlab conversion 'Pitch Design Model': " \
           f"{why}" in err, err
    assert "Traceback" not in err and "internal error" not in err
    assert {p.name: p.read_bytes() for p in inp.parent.iterdir()} == before
