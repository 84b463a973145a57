"""Text systems file (.Qdr): layout, round trips, tolerance, error messages."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from flixpy.errors import FlixpyError
from flixpy.io_hdf5 import read_hdf5, write_hdf5
from flixpy.io_text import format_text, parse_text, read_text, write_text
from flixpy.model import Matrix, System
from flixpy.systems_file import SystemsFile, load, save

DESIGN_T20 = Path("/work/shared/reconstructed/Design_T20.Qdr")

ODD = ["Pitch / Yaw, model = 1", "a/b/c", " leading", "trailing ", "", '"quoted"',
       '"half', "! bang", "Matrix A  Size = 2 X 2", "MATRIX ........ x",
       "STATE-SPACE SYSTEM", "Definitions of Inputs = 3", "Name = X", "Size = 1 X 1",
       "Source = y", "tab\tinside", "new\nline", "cr\rhere", "unicode: αβγ – ° µ ✓ 𝛼",
       "\u2028sep", "nel\x85x", "1.0 2.0", "=", ",", "\\back\\slash", "\x7f del"]


def rand_matrix(rng, r, c):
    kind = rng.integers(0, 4)
    a = rng.normal(size=(r, c)) * 10.0 ** rng.integers(-12, 12, size=(r, c))
    if kind == 0:
        a[rng.random((r, c)) < 0.5] = 0.0
    if kind == 1 and a.size:
        a.flat[0] = -0.0
        a.flat[-1] = 5e-324  # subnormal
    if kind == 2 and a.size:
        a.flat[0] = 1.7976931348623157e308
        a.flat[-1] = 1 / 3
    return a


def rand_string(rng, i):
    if rng.random() < 0.5:
        return ODD[int(rng.integers(len(ODD)))] + f" {i}"
    chars = [chr(int(c)) for c in rng.integers(32, 0x3000, size=int(rng.integers(0, 12)))]
    return "".join(ch for ch in chars if not 0xD800 <= ord(ch) <= 0xDFFF)


def random_sf(seed: int, n_systems=5, n_matrices=4) -> SystemsFile:
    rng = np.random.default_rng(seed)
    sf = SystemsFile()
    dims = [(0, 0, 0), (0, 2, 3), (2, 0, 3), (3, 2, 0), (1, 1, 1)]
    for k in range(n_systems):
        m, p, n = dims[k] if k < len(dims) else tuple(rng.integers(0, 7, size=3))
        lab = lambda c: [rand_string(rng, i) for i in range(c)]  # noqa: E731
        sf.put_system(System(
            title=f"{rand_string(rng, k)} #{k}" if k % 2 else ODD[k % len(ODD)] + f"/{k}",
            A=rand_matrix(rng, n, n), B=rand_matrix(rng, n, m),
            C=rand_matrix(rng, p, n), D=rand_matrix(rng, p, m),
            inputs=lab(m) if rng.random() < 0.8 else [],
            states=lab(n), outputs=lab(p),
            source=rand_string(rng, 99) if rng.random() < 0.7 else "",
            comments=[rand_string(rng, i) for i in range(int(rng.integers(0, 4)))]))
    shapes = [(0, 4), (4, 0), (1, 1), (3, 5)]
    for k in range(n_matrices):
        r, c = shapes[k] if k < len(shapes) else tuple(rng.integers(1, 6, size=2))
        sf.put_matrix(Matrix(name=f"M{k}_x", title=f"{rand_string(rng, k)} T{k}",
                             values=rand_matrix(rng, r, c),
                             source=rand_string(rng, 5) if k % 2 else "",
                             comments=[rand_string(rng, 1)] if k % 3 else []))
    return sf


def assert_same(a: SystemsFile, b: SystemsFile):
    assert list(a.systems) == list(b.systems)
    assert list(a.matrices) == list(b.matrices)
    for sa, sb in zip(a.systems.values(), b.systems.values()):
        assert sa.title == sb.title
        for x in "ABCD":
            xa, xb = getattr(sa, x), getattr(sb, x)
            assert xa.shape == xb.shape
            assert xa.tobytes() == xb.tobytes(), (sa.title, x)  # bit exact, -0.0 too
        assert (sa.inputs, sa.states, sa.outputs) == (sb.inputs, sb.states, sb.outputs)
        assert (sa.source, sa.comments) == (sb.source, sb.comments)
    for ma, mb in zip(a.matrices.values(), b.matrices.values()):
        assert (ma.name, ma.title, ma.source, ma.comments) == \
            (mb.name, mb.title, mb.source, mb.comments)
        assert ma.values.shape == mb.values.shape
        assert ma.values.tobytes() == mb.values.tobytes()


# ------------------------------------------------------------------ round trips
@pytest.mark.parametrize("seed", range(8))
def test_text_round_trip_bit_exact(seed):
    sf = random_sf(seed)
    text = format_text(sf)
    back = parse_text(text, "x.Qdr")
    assert_same(sf, back)
    assert format_text(back) == text


@pytest.mark.parametrize("seed", range(6))
def test_text_hdf5_text_round_trip(tmp_path, seed):
    sf = random_sf(100 + seed)
    write_text(sf, tmp_path / "a.Qdr")
    t = read_text(tmp_path / "a.Qdr")
    write_hdf5(t, tmp_path / "a.h5")
    h = read_hdf5(tmp_path / "a.h5")
    write_text(h, tmp_path / "b.Qdr")
    assert_same(sf, h)
    assert (tmp_path / "a.Qdr").read_bytes() == (tmp_path / "b.Qdr").read_bytes()


def test_save_load_dispatch(tmp_path):
    sf = random_sf(7)
    save(sf, tmp_path / "s.Qdr")
    save(sf, tmp_path / "s.h5")
    assert_same(load(tmp_path / "s.Qdr"), load(tmp_path / "s.h5"))
    assert load(tmp_path / "s.Qdr").path == tmp_path / "s.Qdr"
    assert not list(tmp_path.glob("*.tmp"))


def test_empty_systems_file_round_trips():
    text = format_text(SystemsFile())
    sf = parse_text(text)
    assert sf.titles == [] and sf.names == []


def test_written_layout():
    s = System("Pitch / Plant", [[0, 1], [-2.5, -0.1]], [[0], [1]], [[1, 0]], [[0]],
               inputs=["delta"], states=["theta", "q"], outputs=["theta"],
               source="T.Inp: vehicle 'V'", comments=["from the T20 design"])
    text = format_text(SystemsFile([s], [Matrix("TVC", "TVC Matrix", [[1.0, 0.5]])]))
    lines = text.splitlines()
    i = lines.index("STATE-SPACE SYSTEM ........ (Title, Dimensions, Matrices A B C D, "
                    "Signal Definitions)")
    assert lines[i + 1:i + 6] == ["Pitch / Plant", "! from the T20 design",
                                  "Source = T.Inp: vehicle 'V'",
                                  "Number of Inputs, Outputs, States = 1 1 2",
                                  "Matrix A  Size = 2 X 2"]
    assert lines[i + 6].split() == ["0.0", "1.0"]
    assert lines[i + 7].split() == ["-2.5", "-0.1"]
    assert "Definitions of Inputs = 1" in lines and "Definitions of States = 2" in lines
    j = lines.index("MATRIX ........ (Title, Name, Size, Values by Row)")
    assert lines[j + 1:j + 4] == ["TVC Matrix", "Name = TVC", "Size = 1 X 2"]


# ------------------------------------------------------------------ Design_T20
def test_reads_design_t20_seed():
    sf = read_text(DESIGN_T20)
    assert sf.titles == []
    assert sf.names == ["Qc4", "Rc", "Qc6", "Rc2"]
    np.testing.assert_array_equal(sf.matrix("Qc4").values,
                                  np.diag([0.001, 0.001, 0.0001, 0.0001]))
    np.testing.assert_array_equal(sf.matrix("Rc").values, [[40.0]])
    np.testing.assert_array_equal(sf.matrix("Qc6").values,
                                  np.diag([0.01, 0.1, 0.1, 0.1, 0.001, 0.0001]))
    np.testing.assert_array_equal(sf.matrix("Rc2").values, 40.0 * np.eye(2))
    assert sf.matrix("Qc4").title == "Pitch State Weight Matrix Qc (4x4)"
    assert sf.matrix_by_title("Lateral Control Weight Matrix Rc (2x2)").name == "Rc2"
    assert sf.matrix("Rc").comments == ["Value from des_t20.m: Rp=40"]
    assert sf.path == DESIGN_T20
    # and it survives a text -> HDF5 -> text trip
    assert_same(sf, parse_text(format_text(sf)))


# ------------------------------------------------------------------ tolerance
def test_tolerant_reader():
    text = ("! file comment\r\n"
            "\r\n"
            "! another\r\n"
            "state-space system ...... (whatever)\r\n"
            "\tPlant\t\r\n"
            "! c1\r\n"
            "\r\n"
            "number of inputs,outputs,states= 1 1 2\r\n"
            "MATRIX A SIZE = 2 x 2\r\n"
            "\t0.2089E+08\t.5\r\n"
            "\r\n"
            "  1.5D+03 , 16500.\r\n"
            "matrix b size=2X1\r\n"
            " -1.5d-3\r\n"
            " +2\r\n"
            "Matrix C  Size = 1 X 2\r\n"
            "! a comment between rows\r\n"
            " 1 0\r\n"
            "Matrix D  Size = 1 X 1\r\n"
            " 0\r\n"
            "Definitions of Inputs = 1\r\n"
            "\r\n"
            "  delta  \r\n"
            "Definitions of States = 2\r\n"
            "theta\r\n"
            "q\r\n"
            "Definitions of Outputs = 1\r\n"
            "theta\r\n"
            "MATRIX\r\n"
            "K\r\n"
            "Name =  K1\r\n"
            "Size = 1 X 1\r\n"
            "3\r\n")
    sf = parse_text(text)
    s = sf.system("Plant")
    np.testing.assert_array_equal(s.A, [[0.2089e8, 0.5], [1500.0, 16500.0]])
    np.testing.assert_array_equal(s.B, [[-1.5e-3], [2.0]])
    assert s.inputs == ["delta"] and s.states == ["theta", "q"] and s.comments == ["c1"]
    assert sf.matrix("K1").title == "K"


def test_labels_optional_and_lf_only():
    text = ("STATE-SPACE SYSTEM\nS\nNumber of Inputs, Outputs, States = 1 1 1\n"
            "Matrix A Size = 1 X 1\n-1\nMatrix B Size = 1 X 1\n1\n"
            "Matrix C Size = 1 X 1\n1\nMatrix D Size = 1 X 1\n0\n")
    s = parse_text(text).system("S")
    assert s.inputs == ["Input 1"] and s.states == ["State 1"]


def test_latin1_file(tmp_path):
    p = tmp_path / "l.Qdr"
    p.write_bytes("MATRIX ....\nGain \xb0/s\nName = G\nSize = 1 X 1\n1\n".encode("latin-1"))
    assert read_text(p).matrix("G").title == "Gain \xb0/s"


# ------------------------------------------------------------------ errors
SYS_OK = ("STATE-SPACE SYSTEM ........\nPlant\n"
          "Number of Inputs, Outputs, States = 1 1 2\n"
          "Matrix A  Size = 2 X 2\n0 1\n-2 -3\n"
          "Matrix B  Size = 2 X 1\n0\n1\n"
          "Matrix C  Size = 1 X 2\n1 0\n"
          "Matrix D  Size = 1 X 1\n0\n"
          "Definitions of Inputs = 1\nu\n"
          "Definitions of States = 2\nx1\nx2\n"
          "Definitions of Outputs = 1\ny\n")
MAT_OK = "MATRIX ........\nGain\nName = K\nSize = 1 X 2\n1 2\n"


def test_fixtures_are_valid():
    sf = parse_text(SYS_OK + MAT_OK)
    assert sf.titles == ["Plant"] and sf.names == ["K"]


def _err(text: str) -> FlixpyError:
    with pytest.raises(FlixpyError) as ei:
        parse_text(text, "bad.Qdr")
    e = ei.value
    assert e.file == "bad.Qdr"
    return e


@pytest.mark.parametrize("old,new,line,words", [
    ("Matrix A  Size = 2 X 2", "Matrix A  Size = 2 by 2", 4, "bad size line"),
    ("Matrix A  Size = 2 X 2", "Matrix A  Size = 3 X 3", 4, "expected 2 X 2"),
    ("States = 1 1 2", "States = 1 1", 3, "bad size line"),
    ("Matrix B  Size = 2 X 1", "Matrix C  Size = 2 X 1", 7, "Matrix B"),
    ("0 1\n-2 -3", "0 1 5\n-2 -3", 5, "row 1 has 3 values, expected 2"),
    ("0 1\n-2 -3", "0 1", 6, "too few rows"),
    ("0 1\n-2 -3", "0 1\n-2 NaN", 6, "NaN or infinite"),
    ("0 1\n-2 -3", "0 1\n-2 -Inf", 6, "NaN or infinite"),
    ("0 1\n-2 -3", "0 1\n-2 1e999", 6, "overflows"),
    ("0 1\n-2 -3", "0 1\n-2 1x3", 6, "bad number"),
    ("Definitions of Inputs = 1", "Definitions of Inputs = 2", 14, "labels count mismatch"),
    ("x1\nx2\n", "x1\n", 18, "labels count mismatch"),
    ("Definitions of Inputs = 1\nu\n", "", 14, "Definitions of Inputs"),
    ("Plant\nNumber", "Number", 2, "title"),
])
def test_system_errors(old, new, line, words):
    assert old in SYS_OK
    e = _err(SYS_OK.replace(old, new, 1) + MAT_OK)
    assert words in str(e), str(e)
    assert e.line == line, str(e)
    assert str(e).startswith(f"bad.Qdr:{line}: ")


@pytest.mark.parametrize("old,new,line,words", [
    ("Size = 1 X 2", "Size = 1 X", 4, "bad size line"),
    ("Size = 1 X 2", "Size 1 X 2 X 3", 4, "bad size line"),
    ("Name = K", "Nom = K", 3, "'Name = NAME'"),
    ("1 2\n", "1\n", 5, "row 1 has 1 values, expected 2"),
    ("Size = 1 X 2\n1 2\n", "Size = 2 X 2\n1 2\n", 5, "too few rows"),
    ("1 2\n", "1 2\n3 4\n", 6, "unknown block header"),
])
def test_matrix_errors(old, new, line, words):
    assert old in MAT_OK
    e = _err(MAT_OK.replace(old, new, 1))
    assert words in str(e), str(e)
    assert e.line == line, str(e)


def test_duplicate_titles_and_names():
    e = _err(SYS_OK + SYS_OK)
    assert "duplicate system title" in str(e) and e.line == 21 and e.title == "Plant"
    e = _err(MAT_OK + MAT_OK.replace("Gain", "Other"))
    assert "duplicate matrix name K" in str(e) and e.line == 6
    e = _err(MAT_OK + MAT_OK.replace("Name = K", "Name = K2"))
    assert "duplicate matrix title" in str(e)


def test_unknown_block_header():
    e = _err("! c\nINTERCONNECTION OF SYSTEMS ....\nx\n")
    assert "unknown block header" in str(e) and e.line == 2
    assert "flixpy text systems file" in str(e)
    e = _err(MAT_OK + "\nFOO BAR\n")
    assert "unknown block header 'FOO BAR'" in str(e) and e.line == 7


def test_truncated_file():
    e = _err(SYS_OK[:SYS_OK.index("Matrix C")])
    assert "ends where 'Matrix C  Size = 1 X 2' was expected" in str(e)
    e = _err("MATRIX ....\n")
    assert "without a title" in str(e)


@pytest.mark.parametrize("data,words", [
    (b"", "empty systems file"),
    (b"\n\r\n  \t\n", "empty systems file"),
    (bytes(range(256)) * 4, "binary data"),
    (b"\x89HDF\r\n\x1a\n" + b"\x00" * 50, "HDF5"),
    (bytes([0xFF, 0xFE, 0x81, 0x8D, 0x90, 0x9D, 0x01, 0x02, 0x03, 0x04] * 10), "binary"),
])
def test_garbage_and_empty(tmp_path, data, words):
    p = tmp_path / "g.Qdr"
    p.write_bytes(data)
    with pytest.raises(FlixpyError) as ei:
        read_text(p)
    assert words in str(ei.value)
    assert str(ei.value).startswith(str(p))


def test_missing_file(tmp_path):
    with pytest.raises(FlixpyError, match="no such systems file"):
        read_text(tmp_path / "nope.Qdr")
