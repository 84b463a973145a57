"""flixpy from a notebook (issue 21, "Notebooks and Python"), without Jupyter.

What a notebook cell does: open the example's systems file, look at short
reprs (``repr`` and ``_repr_html_``, what Jupyter shows), build the tables as
pandas DataFrames (margins, damp, dispersion results), and draw into axes
the notebook made itself.  The numbers in the frames are checked against an
independent computation (python-control's frequency response, numpy's
eigenvalues), not against flixpy's own tables."""

import math
import sys

import control
import numpy as np
import pandas as pd          # in the test extra: this runs wherever the tests run
import pytest

import flixpy
import flixpy.analysis as fa

OPEN = "Open-Loop System at T=82 sec"
CLOSED = "Closed-Loop Simulation System at T=82 sec"


@pytest.fixture(scope="module")
def t82(example_run):
    return flixpy.open_systems(example_run / "Analysis_Models/T82/Space_Plane_T82.h5")


@pytest.fixture(scope="module")
def loops(t82):
    return fa.all_loop_margins(t82.system(OPEN), omega=np.logspace(-3, 3, 4000))


# ------------------------------------------------------------------ reprs
def test_short_reprs_say_title_sizes_and_stability(t82):
    ol = t82.system(OPEN)
    text = repr(ol)
    assert len(text) < 200 and OPEN in text
    assert f"{ol.n_states} states, {ol.n_inputs} inputs, {ol.n_outputs} outputs" in text
    # the open loop has unstable poles (numpy's eigenvalues, not flixpy's decision)
    ev = np.linalg.eigvals(ol.A)
    assert (ev.real > 1e-6).any() and "unstable" in text
    html = ol._repr_html_()
    assert html.startswith("<div>") and "<table>" in html and "unstable" in html
    assert all(s.replace("&", "&amp;") in html or s in html for s in ol.inputs[:3])
    assert len(repr(t82)) < 200 and "9 systems" in repr(t82)
    assert "<table>" in t82._repr_html_()
    mx = next(iter(t82.matrices.values()))
    assert len(repr(mx)) < 200 and f"{mx.shape[0]} x {mx.shape[1]}" in repr(mx)
    assert "<table>" in mx._repr_html_()


def test_a_margins_repr_is_its_summary(loops):
    m = loops[1]
    text = repr(m)
    assert len(text) < 300 and "PM" in text and f"{m.pm_deg:.2f}" in text
    assert text.count("\n") == 0
    assert "<table>" in m._repr_html_()


# ------------------------------------------------------------------ frames
def test_margins_to_frame_rows_agree_with_python_control(loops):
    """Each gain-crossover row is where python-control's |L| is 1 and each
    phase-crossover row where its phase is -180 deg (mod 360)."""
    for m in loops:
        df = m.to_frame()
        assert isinstance(df, pd.DataFrame)
        assert len(df) == len(m.gain_crossovers) + len(m.phase_crossovers) + len(m.peaks)
        assert list(df["frequency_rad_s"]) == sorted(df["frequency_rad_s"])
        L = control.ss(m.transfer.A, m.transfer.B, m.transfer.C, m.transfer.D)
        for _, r in df[df["row"] == "gain crossover"].iterrows():
            h = complex(L(1j * r["frequency_rad_s"]))
            assert abs(abs(h) - 1.0) < 1e-6
            pm = (math.degrees(np.angle(h)) + 180.0 + 180.0) % 360.0 - 180.0
            assert r["phase_margin_deg"] == pytest.approx(pm, abs=1e-4)
        for _, r in df[(df["row"] == "phase crossover") & (df["frequency_rad_s"] > 0)].iterrows():
            h = complex(L(1j * r["frequency_rad_s"]))
            assert abs(h.imag) < 1e-6 * abs(h) and h.real < 0
            assert r["gain_margin_db"] == pytest.approx(-20 * math.log10(abs(h)), abs=1e-4)
    summary = fa.margins_summary_frame(loops)
    assert list(summary["loop"]) == [1, 2, 3]
    assert summary["phase_margin_deg"].tolist() == pytest.approx([m.pm_deg for m in loops])


def test_damp_to_frame_agrees_with_numpy(t82):
    cl = t82.system(CLOSED)
    df = fa.damp(cl).to_frame()
    ev = np.linalg.eigvals(cl.A)
    assert len(df) == ev.size
    # natural frequencies of the modes off the origin: |lambda|, as numpy has them
    ours = np.sort(df["frequency_rad_s"][df["location"] != "origin"].to_numpy())
    theirs = np.sort(np.abs(ev))[-ours.size:]
    assert ours == pytest.approx(theirs, rel=1e-6)
    assert set(df.columns) >= {"real", "imag", "location", "frequency_rad_s", "damping",
                               "time_constant_s", "mode_class", "state", "participation"}
    assert "eigenvalues" in repr(fa.damp(cl)) and "<table>" in fa.damp(cl)._repr_html_()


def test_dispersion_results_to_frame(tmp_path):
    from conftest import T82_INP
    from flixpy.analysis.dispersion_results import read_results
    from flixpy.dispersion.engine import load_job
    from flixpy.dispersion.executors import LocalExecutor
    from flixpy.dispersion.run import run

    (tmp_path / "four.Inp").write_text(f"""DISPERSION ANALYSIS ........
Four Cases at T=82 sec
Input File          : {T82_INP}
System to Analyse   : Open-Loop System at T=82 sec
Number of Cases     : 4
Base Seed           : 82
Frequency Points    : 500
flight vehicle  Cm_alfa              : normal 3sigma 20% truncated at 3 sigma
actuator        bandwidth            : uniform -10% +10%
""")
    with LocalExecutor(1) as ex:
        run(load_job(tmp_path / "four.Inp"), tmp_path / "four.h5", ex)
    res = read_results(tmp_path / "four.h5")
    df = res.to_frame()
    assert len(df) == 4 * len(res.loops)
    assert sorted(set(df["case"])) == [0, 1, 2, 3] or sorted(set(df["case"])) == [1, 2, 3, 4]
    assert set(df["loop"]) == set(res.loops)
    # the parameter columns are the drawn values, row for row
    for j, name in enumerate(res.parameters):
        assert df[name].to_numpy() == pytest.approx(res.values[res.done, j])
    assert any(c.endswith("_deg") for c in df.columns) and any(c.endswith("_db") or
                                                               c.endswith("_dB")
                                                               for c in df.columns)
    assert len(repr(res)) < 300


def test_to_frame_without_pandas_says_how_to_install_it(loops, monkeypatch):
    from flixpy.errors import FlixpyError

    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(ImportError, match=r"pip install 'flixpy\[pandas\]'") as info:
        loops[0].to_frame()
    assert isinstance(info.value, FlixpyError)


# ------------------------------------------------------------------ charts
def test_charts_draw_into_the_notebooks_own_axes(t82, loops):
    from matplotlib.figure import Figure

    ol = t82.system(OPEN)
    w, L = fa.loop_frequency_response(ol, "pitch", omega=np.logspace(-2, 2, 800))
    fig = Figure()
    axm, axp, axn, axt = fig.subplots(4, 1)
    lines = fa.bode_plot([("pitch", w, L)], ax=(axm, axp), margins={"pitch": loops[1]})
    assert [ln.axes for ln in lines] == [axm, axp]
    x, y = lines[0].get_data()
    # every drawn point is a sample of |L| in dB (decimated, not recomputed)
    k = np.searchsorted(w, x)
    assert np.allclose(y, 20 * np.log10(np.abs(L[k])))
    (ln,) = fa.nichols_plot([("pitch", w, L)], ax=axn)
    assert ln.axes is axn
    t, yt, _u = fa.time_response(t82.system(CLOSED), 5.0, steps=[(2, np.radians(1.0), 0.5)])
    (tl,) = fa.time_plot(t, [("pitch", yt[:, 1])], ax=axt)
    (nl,) = fa.nyquist_plot([("pitch", w, L)], ax=Figure().subplots())
    assert nl.get_gid() == "curve"
    assert tl.axes is axt and len(fig.axes) == 4          # no figure or axes of its own
    with pytest.raises(flixpy.FlixpyError, match="draws into 2 axes"):
        fa.bode_plot([("pitch", w, L)], ax=axm)


# ------------------------------------------------------------------ the API
def test_flixpy_analysis_exports_only_its_api():
    import types

    public = {n for n, v in vars(fa).items() if not n.startswith("_")
              and not isinstance(v, types.ModuleType)}
    assert public <= set(fa.__all__), sorted(public - set(fa.__all__))
    assert "np" not in vars(fa) and "annotations" not in vars(fa)
    for name in fa.__all__:
        assert hasattr(fa, name), name
