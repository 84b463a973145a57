"""A test that needs an optional tool skips where it is missing, and fails
instead under ``FLIXPY_REQUIRE_OPTIONAL=1``, which ``.ci/run`` sets."""

import os
import subprocess
import sys
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def _pytest(tmp_path, env_value):
    test = tmp_path / "test_needs_a_tool.py"
    test.write_text(f"import sys\nsys.path.insert(0, {str(TESTS)!r})\n"
                    "from conftest import require_optional\n\n"
                    "def test_it():\n"
                    "    require_optional(None, 'no-such-tool', 'from nowhere')\n")
    env = {k: v for k, v in os.environ.items() if k != "FLIXPY_REQUIRE_OPTIONAL"}
    if env_value is not None:
        env["FLIXPY_REQUIRE_OPTIONAL"] = env_value
    return subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "--rootdir", str(tmp_path), str(test)],
                          capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120)


def test_missing_tool_skips_by_default(tmp_path):
    r = _pytest(tmp_path, None)
    assert r.returncode == 0 and "1 skipped" in r.stdout, r.stdout


def test_missing_tool_fails_when_required(tmp_path):
    r = _pytest(tmp_path, "1")
    assert r.returncode == 1 and "1 failed" in r.stdout, r.stdout
    assert "no-such-tool is not installed" in r.stdout


def test_ci_requires_the_optional_tools():
    ci = (TESTS.parent / ".ci" / "run").read_text()
    assert "export FLIXPY_REQUIRE_OPTIONAL=1" in ci
    assert "FLIXPY_REQUIRE_OPTIONAL=1" in (TESTS.parent / "README.md").read_text()
