"""HDF5 systems file: layout, round trips, error messages."""

from __future__ import annotations

import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from flixpy.errors import FlixpyError
from flixpy.io_hdf5 import HDF5_FORMAT, HDF5_FORMAT_VERSION, read_hdf5, write_hdf5
from flixpy.io_text import format_text, parse_text
from flixpy.model import Matrix, System
from flixpy.systems_file import SystemsFile

sys.path.insert(0, str(Path(__file__).parent))
from test_io_text import assert_same, random_sf  # noqa: E402


@pytest.mark.parametrize("seed", range(8))
def test_hdf5_round_trip_bit_exact(tmp_path, seed):
    sf = random_sf(200 + seed)
    write_hdf5(sf, tmp_path / "a.h5")
    back = read_hdf5(tmp_path / "a.h5")
    assert_same(sf, back)
    assert back.path == tmp_path / "a.h5"
    # HDF5 -> text -> HDF5 -> compare
    write_hdf5(parse_text(format_text(back)), tmp_path / "b.h5")
    assert_same(sf, read_hdf5(tmp_path / "b.h5"))


def test_layout(tmp_path):
    s = System("a/b: plant", np.eye(2), np.ones((2, 1)), np.ones((1, 2)), [[0.0]],
               inputs=["u"], states=["x1", "x2"], outputs=["y"], source="src",
               comments=["c1", "c2"])
    z = System("zero", np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((3, 0)), np.ones((3, 2)))
    m = Matrix("TVC", "TVC / mixing", np.arange(6.0).reshape(2, 3))
    e = Matrix("E", "empty", np.zeros((0, 4)))
    write_hdf5(SystemsFile([s, z], [m, e]), tmp_path / "l.h5")
    with h5py.File(tmp_path / "l.h5", "r") as f:
        assert f.attrs["format"] == HDF5_FORMAT
        assert int(f.attrs["version"]) == HDF5_FORMAT_VERSION
        assert sorted(f["systems"]) == ["0", "1"] and sorted(f["matrices"]) == ["0", "1"]
        g = f["systems/0"]
        assert g.attrs["title"] == "a/b: plant" and g.attrs["source"] == "src"
        assert g["A"].dtype == np.float64 and g["A"].shape == (2, 2)
        assert list(g["states"].asstr()[()]) == ["x1", "x2"]
        assert list(g["comments"].asstr()[()]) == ["c1", "c2"]
        assert f["systems/1/C"].shape == (3, 0)
        assert f["matrices/0"].attrs["name"] == "TVC"
        assert f["matrices/1/values"].shape == (0, 4)
    back = read_hdf5(tmp_path / "l.h5")
    assert back.titles == ["a/b: plant", "zero"] and back.names == ["TVC", "E"]
    assert back.system("zero").n_states == 0 and back.system("zero").n_inputs == 2


def test_order_is_index_order_not_lexical(tmp_path):
    sf = SystemsFile(matrices=[Matrix(f"M{i}", f"T{i}", [[float(i)]]) for i in range(12)])
    write_hdf5(sf, tmp_path / "o.h5")
    assert read_hdf5(tmp_path / "o.h5").names == [f"M{i}" for i in range(12)]


def test_not_hdf5(tmp_path):
    p = tmp_path / "t.h5"
    p.write_text("MATRIX ....\nG\nName = G\nSize = 1 X 1\n1\n")
    with pytest.raises(FlixpyError, match="not an HDF5 file") as ei:
        read_hdf5(p)
    assert ei.value.file == str(p)


def test_missing_file(tmp_path):
    with pytest.raises(FlixpyError, match="no such systems file"):
        read_hdf5(tmp_path / "none.h5")


def test_foreign_hdf5(tmp_path):
    p = tmp_path / "f.h5"
    with h5py.File(p, "w") as f:
        f["x"] = [1, 2, 3]
    with pytest.raises(FlixpyError) as info:
        read_hdf5(p)
    assert str(info.value) == (f"{p}: not a readable flixpy systems file: another program's "
                               "HDF5 file (its root has no 'format' attribute 'flixpy systems file')")
    assert info.value.foreign


def _good(tmp_path):
    p = tmp_path / "g.h5"
    s = System("S", np.eye(2), np.ones((2, 1)), np.ones((1, 2)), [[0.0]])
    write_hdf5(SystemsFile([s], [Matrix("K", "Gain", [[1.0, 2.0]])]), p)
    return p


@pytest.mark.parametrize("damage,words", [
    (lambda f: f.__delitem__("systems"), "missing group /systems"),
    (lambda f: f.__delitem__("matrices"), "missing group /matrices"),
    (lambda f: f["systems/0"].__delitem__("B"), "/systems/0: missing dataset 'B'"),
    (lambda f: f["systems/0"].__delitem__("states"), "/systems/0: missing dataset 'states'"),
    (lambda f: f["systems/0"].attrs.__delitem__("title"), "/systems/0: missing attribute 'title'"),
    (lambda f: f["matrices/0"].attrs.__delitem__("name"), "/matrices/0: missing attribute 'name'"),
    (lambda f: f["matrices/0"].__delitem__("values"), "/matrices/0: missing dataset 'values'"),
    (lambda f: f.attrs.__delitem__("version"), "version"),
    (lambda f: f.attrs.__setitem__("version", 99), "newer"),
    (lambda f: f["systems"].move("0", "first"), "must be indices"),
    (lambda f: (f["systems/0"].__delitem__("A"),
                f["systems/0"].create_dataset("A", data=np.ones((3, 3)))), "/systems/0"),
    (lambda f: (f["systems/0"].__delitem__("A"),
                f["systems/0"].create_dataset("A", data=np.ones(4))), "2-D float64"),
    (lambda f: (f["systems/0"].__delitem__("A"),
                f["systems/0"].create_dataset("A", data=np.array([[1.0, np.nan], [0, 1]]))),
     "NaN"),
])
def test_damaged(tmp_path, damage, words):
    p = _good(tmp_path)
    with h5py.File(p, "a") as f:
        damage(f)
    with pytest.raises(FlixpyError) as ei:
        read_hdf5(p)
    assert words in str(ei.value), str(ei.value)
    assert str(ei.value).startswith(str(p))


def test_nul_in_string_is_refused(tmp_path):
    sf = SystemsFile(matrices=[Matrix("K", "bad\x00title", [[1.0]])])
    with pytest.raises(FlixpyError, match="NUL"):
        write_hdf5(sf, tmp_path / "n.h5")


def test_image_opens_in_the_hdf5_library_that_wrote_it():
    """The bytes of ``hdf5_image`` open in h5py itself, checksums verified.

    With h5py 3.8 to 3.15 at least (HDF5 1.12/1.14; 3.15 is the lowest pyproject.toml
    allows, .ci/run tests it) the image of a file still open carried a stale
    superblock checksum: every systems file flixpy wrote was unreadable
    ("incorrect metadata checksum").  h5py's own reader, not flixpy's, says so."""
    import io

    from flixpy.io_hdf5 import hdf5_image

    def fill(f):
        f.attrs["what"] = "test"
        f.create_dataset("a", data=np.arange(6.0).reshape(2, 3), chunks=(2, 3), fletcher32=True)

    data = hdf5_image(fill)
    assert data[:8] == b"\x89HDF\r\n\x1a\n"
    with h5py.File(io.BytesIO(data), "r") as f:
        assert f.attrs["what"] == "test"
        assert np.array_equal(f["a"][()], np.arange(6.0).reshape(2, 3))


def test_same_content_same_bytes_a_second_later():
    """Two writes of the same content are byte-identical, whenever made.

    h5py 3.10 to 3.14 (HDF5 1.14) stamp the groups' object headers with the
    time of creation, so a rerun changed every .h5 file (the fault-injection
    tests compare a rerun's outputs byte for byte); h5py 3.15, the lowest
    pyproject.toml allows, does not."""
    import time

    from flixpy.io_hdf5 import hdf5_bytes

    sf = random_sf(7)
    first = hdf5_bytes(sf)
    time.sleep(1.1)                        # HDF5 object times have a resolution of 1 s
    assert hdf5_bytes(sf) == first
