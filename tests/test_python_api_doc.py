"""docs/python_api.md runs: its ```python blocks, in order, in one namespace,
from a folder holding a fresh run of the example (as the page says to do)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from reference_outputs import run_example

DOC = Path(__file__).resolve().parents[1] / "docs" / "python_api.md"


def code_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", text, re.MULTILINE | re.DOTALL)


def test_page_has_the_blocks():
    blocks = code_blocks(DOC.read_text())
    assert len(blocks) >= 7
    text = "\n".join(blocks)
    for name in ("all_loop_margins", "loop_margins", "loop_frequency_response", "time_response",
                 "step_info", "slosh_damping_boundary", "bode_plot", "nichols_plot",
                 "nyquist_plot", "to_control", "from_control"):
        assert name + "(" in text, name


def test_python_api_page_runs(tmp_path, monkeypatch, capsys):
    written = run_example(tmp_path / "examples" / "Space_Plane")
    assert len(written) == 14
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "python_api_doc"}
    for k, block in enumerate(code_blocks(DOC.read_text()), start=1):
        try:
            exec(compile(block, f"{DOC.name} block {k}", "exec"), namespace)
        except Exception as exc:       # say which block of the page broke
            pytest.fail(f"{DOC.name}, code block {k} failed: {type(exc).__name__}: {exc}\n{block}")
    out = capsys.readouterr().out
    assert "Open-Loop System at T=82 sec" in out and "Stability margins:" in out
    figures = tmp_path / "examples" / "Space_Plane" / "Analysis_Models" / "T82"
    for png in ("pitch82_bode.png", "pitch82_nichols.png", "pitch82_nyquist.png", "gust82.png"):
        assert (figures / png).read_bytes()[:4] == b"\x89PNG", png
    assert not list(tmp_path.glob("*.png"))           # nothing in the folder it runs from
    # the gust chart is in degrees: no legend entry says radians
    legend = [t.get_text() for ax in namespace["fig_gust"].axes for t in ax.get_legend().get_texts()]
    assert legend and not any("radian" in x for x in legend), legend
    # what the page computes agrees with the analysis commands' engine
    from flixpy.analysis.margins import loop_margins
    pitch = loop_margins(namespace["ol"], 2)
    assert namespace["pitch"].pm_deg == pitch.pm_deg and namespace["info"].settled
