"""The wheel and its metadata (issue 21, "Any OS, packaging"): the licence
file and ``py.typed`` are in the wheel, the metadata names the licence,
authors, project URLs and classifiers, and the Python floor is one the code
runs on (``tomllib`` is Python 3.11+).

The wheel is built by ``pip wheel --no-deps`` from a copy of the source (a
build in place would leave ``build/`` in the checkout), so this runs in CI
like any test; without pip's build back end it fails there (it is not
optional)."""

import shutil
import subprocess
import sys
import tomllib
import zipfile
from email.parser import Parser

import pytest

from conftest import ROOT

SOURCES = ["pyproject.toml", "README.md", "LICENSE", "flixpy", "grammar"]


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    src = tmp_path_factory.mktemp("source")
    for name in SOURCES:
        if (ROOT / name).is_dir():
            shutil.copytree(ROOT / name, src / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy(ROOT / name, src / name)
    out = tmp_path_factory.mktemp("wheel")
    r = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(out),
                        str(src)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    (whl,) = out.glob("flixpy-*.whl")
    return zipfile.ZipFile(whl)


def test_the_wheel_holds_the_licence_and_py_typed(wheel):
    names = wheel.namelist()
    assert "flixpy/py.typed" in names
    licences = [n for n in names if n.split("/")[-1] == "LICENSE" and ".dist-info/" in n]
    assert len(licences) == 1
    text = wheel.read(licences[0]).decode()
    assert text.startswith("BSD 3-Clause License")
    assert text == (ROOT / "LICENSE").read_text()
    assert "flixpy/grammar/batch.lark" in names


def test_the_metadata_names_licence_authors_urls_and_classifiers(wheel):
    (meta,) = [n for n in wheel.namelist() if n.endswith(".dist-info/METADATA")]
    msg = Parser().parsestr(wheel.read(meta).decode())
    assert msg["License"] == "BSD-3-Clause"
    assert msg["Author"] or msg["Author-email"]
    urls = dict(u.split(", ", 1) for u in msg.get_all("Project-URL"))
    assert {"Homepage", "Source", "Issues", "Documentation"} <= set(urls)
    classifiers = msg.get_all("Classifier")
    assert "License :: OSI Approved :: BSD License" in classifiers
    assert "Typing :: Typed" in classifiers
    assert msg["Requires-Python"] == ">=3.11"


def test_the_python_floor_is_one_whose_standard_library_the_code_uses():
    """flixpy reads TOML with the standard library's ``tomllib`` (3.11+) and
    depends on no ``tomli``: the floor must be 3.11."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["requires-python"] == ">=3.11"
    assert not any(d.startswith("tomli") for d in project["dependencies"])
    classifiers = project["classifiers"]
    assert not any(c.endswith(":: 3.10") for c in classifiers)
