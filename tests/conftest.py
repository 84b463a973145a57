"""Shared fixtures: paths of the bundled example and a scratch copy of it;
:func:`require_optional` for tests that need an optional tool."""

import os
import shutil
from pathlib import Path

import pytest

#: Set by .ci/run: a test whose optional tool (GNU Octave, Dask) is missing
#: FAILS instead of being skipped, so CI never passes without running it.
REQUIRE_OPTIONAL = os.environ.get("FLIXPY_REQUIRE_OPTIONAL", "") not in ("", "0")


def require_optional(found, what: str, how: str):
    """Skip the calling test when an optional tool is missing (``found`` is
    falsy), or fail it when ``FLIXPY_REQUIRE_OPTIONAL=1``; return ``found``.

    ``what`` names the tool (``"octave-cli"``), ``how`` how to install it.
    """
    if found:
        return found
    message = f"{what} is not installed ({how})"
    if REQUIRE_OPTIONAL:
        pytest.fail(f"{message}; FLIXPY_REQUIRE_OPTIONAL is set, so this test must run",
                    pytrace=False)
    pytest.skip(message)

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "Space_Plane"
T20_DIR = EXAMPLES / "System_Design" / "T20"
T82_DIR = EXAMPLES / "Analysis_Models" / "T82"
T20_INP = T20_DIR / "Design_T20.Inp"
T82_INP = T82_DIR / "Space_Plane_T82.Inp"
# The reconstructions of the seed's two printed files, pinned for the parser
# tests (the example files above evolve with the example).
PINNED = Path(__file__).resolve().parent / "data" / "vehicle"
T20_SEED = PINNED / "Design_T20.Inp"
T82_SEED = PINNED / "Space_Plane_T82.Inp"


@pytest.fixture(scope="session")
def example_run(tmp_path_factory):
    """The whole example run once (every .Inp of a copy, tests/reference_outputs.py) for
    the tests that read its systems files; they write their own outputs elsewhere."""
    from reference_outputs import run_example

    root = tmp_path_factory.mktemp("example_run")
    run_example(root)
    return root


@pytest.fixture
def t20_copy(tmp_path):
    """A scratch copy of the T20 design input with its weights in the systems
    file a run rewrites (Design_T20.Qdr, as a Flixan user keeps them; the
    example keeps them in Design_T20.retained.Qdr, which runs never write)."""
    shutil.copy(T20_DIR / "Design_T20.Inp", tmp_path / "Design_T20.Inp")
    shutil.copy(T20_DIR / "Design_T20.retained.Qdr", tmp_path / "Design_T20.Qdr")
    return tmp_path / "Design_T20.Inp"


@pytest.fixture
def t82_copy(tmp_path):
    shutil.copy(T82_INP, tmp_path / T82_INP.name)
    return tmp_path / T82_INP.name
