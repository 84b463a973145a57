"""The seed's figures and the report, made from the example as CI artifacts.

Written to test-artifacts/ (or $FLIXPY_ARTIFACTS): the Bode and Nichols
charts of Figures 7.1-7.6 (pitch and yaw loops at T56/T82/T108 and at T0/T300),
the simulations of Figures 8.3-8.5, and the HTML report of all seven
conditions.  The tests check that each file is a valid image/HTML document
holding the expected series."""

import os
import re
from pathlib import Path

import numpy as np
import pytest

import flixpy
from flixpy.analysis.plots import bode_plot, nichols_plot, time_plot
from flixpy.analysis.loops import loop_response
from flixpy.analysis.sim import label_in_degrees

from cli_helper import run_cli
from reference_outputs import closed_loop_response, run_example

ARTIFACTS = Path(os.environ.get("FLIXPY_ARTIFACTS", Path(__file__).resolve().parents[1] / "test-artifacts"))
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def example(tmp_path_factory):
    root = tmp_path_factory.mktemp("example")
    run_example(root)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    return root


def systems(root, t):
    return flixpy.open_systems(root / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5")


def curves_of(fig):
    return [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "curve"]


@pytest.mark.parametrize("axis,figs", [("pitch", ("7.1", "7.2", "7.3")), ("yaw", ("7.4", "7.5", "7.6"))])
def test_loop_figures(example, axis, figs):
    w = np.logspace(-3, 3, 8000)
    high, low = {}, {}
    for t, group in [(56, high), (82, high), (108, high), (0, low), (300, low)]:
        ol = systems(example, t).system(f"Open-Loop System at T={t} sec")
        _, h = loop_response(ol, axis, +1, w)
        group[f"T={t} sec"] = (f"T={t} sec", w, h)
    bode = bode_plot(list(high.values()), ARTIFACTS / f"fig{figs[0]}_{axis}_bode.png",
                     title=f"{axis} loop, T56 T82 T108")
    nich = nichols_plot(list(high.values()), ARTIFACTS / f"fig{figs[1]}_{axis}_nichols.png",
                        title=f"{axis} stability, T56 T82 T108")
    lowq = nichols_plot(list(low.values()), ARTIFACTS / f"fig{figs[2]}_{axis}_nichols_lowq.png",
                        title=f"{axis} stability, T0 and T300")
    for f, n in ((bode, 3), (nich, 3), (lowq, 2)):
        assert len(curves_of(f)) == n
    for name in (f"fig{figs[0]}_{axis}_bode.png", f"fig{figs[1]}_{axis}_nichols.png",
                 f"fig{figs[2]}_{axis}_nichols_lowq.png"):
        data = (ARTIFACTS / name).read_bytes()
        assert data.startswith(PNG) and len(data) > 10_000


@pytest.mark.parametrize("fig,t,steps,pulses,t_end", [
    ("8.3", 0, [(0, np.radians(1), 1.0), (1, np.radians(1), 1.0), (2, np.radians(1), 1.0)], [], 30.0),
    ("8.4", 82, [], [(3, 30.0, 1.0, 5.0)], 30.0),
    ("8.5", 108, [(1, np.radians(1), 1.0), (2, np.radians(1), 1.0)], [(3, 30.0, 60.0, 5.0)], 100.0),
])
def test_simulation_figures(example, fig, t, steps, pulses, t_end):
    cl, tt, y = closed_loop_response(example, t, steps, pulses, t_end)
    picks = [0, 2, 4, 6, 7, 18, 24]          # phi theta psi alpha beta dy-1 dz-1
    series = {label_in_degrees(cl.outputs[i]): np.degrees(y[:, i]) for i in picks}
    names = list(series)
    f = time_plot(tt, series, ARTIFACTS / f"fig{fig}_T{t}.png", title=f"Figure {fig} (T={t} sec)",
                  panels=[names[:3], names[3:5], names[5:]])
    assert [len([l for l in ax.get_lines() if l.get_gid() == "series"]) for ax in f.axes] == [3, 2, 2]
    assert (ARTIFACTS / f"fig{fig}_T{t}.png").read_bytes().startswith(PNG)
    assert np.all(np.isfinite(y)) and np.max(np.abs(np.degrees(y[:, :5]))) < 90


def test_report(example, capsys):
    out = ARTIFACTS / "report.html"
    code, stdout, err = run_cli(capsys, "report", example, "--out", out, "--grid", "4000")
    assert code == 0, err
    html = out.read_text()
    for t in (0, 20, 56, 82, 108, 160, 300):
        assert f">T={t} sec<" in html or f"T={t} sec</h2>" in html, t
    assert len(re.findall(r'src="data:image/svg\+xml;base64,', html)) >= 7 * 4
    assert not re.search(r'(src|href)="https?://', html)          # viewable offline
    assert html.count("<table") >= 8
