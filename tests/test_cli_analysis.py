"""The analysis commands: freq, margins, sim, sweep, report (in-process)."""

import csv
import io
import json
import shutil

import h5py
import numpy as np
import pytest

from cli_helper import run_cli
from conftest import T82_INP
from flixpy.analysis.loops import loop_transfer
from flixpy.analysis.sim import simulate, step, pulse
from test_report import three_axis_models, write_models

OL = "Open-Loop System at T=20 sec"
CL = "Closed-Loop Simulation System at T=20 sec"


@pytest.fixture
def models(tmp_path):
    return write_models(tmp_path / "Model_T20.h5", 20)


@pytest.mark.parametrize("cmd", ["freq", "margins", "sim", "sweep", "report"])
def test_help(capsys, cmd):
    code, out, err = run_cli(capsys, cmd, "--help")
    assert code == 0 and f"Usage: flixpy {cmd}" in out


def read_csv(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], np.array(rows[1:], dtype=float)


def test_freq_csv_matches_loop_transfer(capsys, models, tmp_path):
    out = tmp_path / "pitch.csv"
    code, so, err = run_cli(capsys, "freq", models, OL, "--loop", "pitch", "--grid", 300,
                            "--out", out)
    assert code == 0 and str(out) in so and "300 frequencies" in err
    head, data = read_csv(out.read_text())
    assert head == ["omega_rad_s", "magnitude_dB", "phase_deg", "real", "imag"]
    assert data.shape == (300, 5)
    w = data[:, 0]
    np.testing.assert_allclose(w, np.logspace(-3, 3, 300), rtol=1e-9)
    ol, _ = three_axis_models()
    L = loop_transfer(ol, 2, +1)
    s = 1j * w[:, None, None]
    # B as a stack of matrices: numpy < 2 reads a 2-D right-hand side of a 3-D solve as vectors
    X = np.linalg.solve(s * np.eye(L.n_states) - L.A, np.broadcast_to(L.B, (w.size, *L.B.shape)))
    h = (L.C @ X + L.D)[:, 0, 0]
    np.testing.assert_allclose(data[:, 3] + 1j * data[:, 4], h, rtol=1e-8)
    np.testing.assert_allclose(data[:, 1], 20 * np.log10(np.abs(h)), rtol=1e-8, atol=1e-8)
    assert np.all(np.abs(np.diff(data[:, 2])) < 90)                   # unwrapped phase
    np.testing.assert_allclose(np.exp(1j * np.radians(data[:, 2])), h / np.abs(h), atol=1e-8)


def test_freq_stdout_raw_h5_and_plots(capsys, models, tmp_path):
    code, so, _ = run_cli(capsys, "freq", models, OL, "--loop", "2", "--grid", 50)
    head, lcurve = read_csv(so)
    assert code == 0 and lcurve.shape == (50, 5)
    code, so, _ = run_cli(capsys, "freq", models, OL, "--loop", "2", "--grid", 50, "--raw")
    _, g = read_csv(so)
    np.testing.assert_allclose(g[:, 3:], -lcurve[:, 3:], rtol=1e-8, atol=1e-12)
    h5, png, svg = tmp_path / "f.h5", tmp_path / "b.png", tmp_path / "n.svg"
    code, so, err = run_cli(capsys, "freq", models, OL, "-l", "yaw", "--grid", 400,
                            "--wmin", 0.01, "--wmax", 100, "--out", h5, "--plot", png,
                            "--nichols", svg)
    assert code == 0, err
    with h5py.File(h5) as f:
        assert f["omega_rad_s"].shape == (400,) and f["response"].dtype.kind == "c"
        assert f["omega_rad_s"][0] == pytest.approx(0.01)
        assert f.attrs["closure_sign"] == 1
    assert png.read_bytes()[:4] == b"\x89PNG" and b"<svg" in svg.read_bytes()[:3000]


def test_freq_siso_and_errors(capsys, models, tmp_path):
    from flixpy.systems_file import SystemsFile, save
    from flixpy import System

    siso = tmp_path / "siso.h5"
    save(SystemsFile([System("lag", [[-1.0]], [[1.0]], [[1.0]], [[0.0]])]), siso)
    code, so, _ = run_cli(capsys, "freq", siso, "lag", "--grid", 10, "--wmin", 1, "--wmax", 10)
    _, d = read_csv(so)
    np.testing.assert_allclose(d[:, 3] + 1j * d[:, 4], 1 / (1j * d[:, 0] + 1))
    code, so, err = run_cli(capsys, "freq", models, OL, "--grid", 10)
    assert code == 1 and so == "" and "--loop" in err and len(err.strip().splitlines()) == 1
    code, _, err = run_cli(capsys, "freq", models, OL, "--loop", "bank", "--grid", 10)
    assert code == 1 and "no loop named 'bank'" in err
    code, _, err = run_cli(capsys, "freq", models, "Open Loop", "--loop", 1)
    assert code == 1 and "no system titled" in err
    # bad option values are usage errors (exit 2), whatever the file holds
    code, _, err = run_cli(capsys, "freq", models, OL, "--loop", 1, "--out", tmp_path / "x.txt")
    assert code == 2 and "use .csv or .h5" in err
    code, _, err = run_cli(capsys, "freq", models, OL, "--loop", 1, "--closure", "2")
    assert code == 2 and "+1 or -1" in err


def test_margins_table_and_json(capsys, models):
    from flixpy.analysis.margins import loop_margins

    code, so, err = run_cli(capsys, "margins", models, OL, "--grid", 2000)
    assert code == 0 and so.count("Stability margins:") == 3 and "Phase margin" in so
    code, so, _ = run_cli(capsys, "margins", models, OL, "--all-loops", "--json", "--grid", 2000)
    doc = json.loads(so)
    assert doc["system"] == OL and [m["loop"] for m in doc["loops"]] == [1, 2, 3]
    ol, _ = three_axis_models()
    ref = loop_margins(ol, 2, +1, np.logspace(-3, 3, 2000))
    assert doc["loops"][1]["pm_deg"] == pytest.approx(ref.pm_deg)
    assert doc["loops"][1]["gm_low_db"] == pytest.approx(ref.gm_low_db)
    code, so, _ = run_cli(capsys, "margins", models, OL, "--loop", "pitch", "--json", "--grid", 500)
    assert [m["loop_name"] for m in json.loads(so)["loops"]] == ["Pitch TVC Demand from Flight Control"]
    code, _, err = run_cli(capsys, "margins", models, OL, "--loop", 1, "--all-loops")
    assert code == 2 and "not both" in err


def test_sim_steps_in_degrees(capsys, models, tmp_path):
    out = tmp_path / "s.csv"
    code, so, err = run_cli(capsys, "sim", models, CL, "--deg", "--step", "2=1@1",
                            "--step", "Yaw Attitude Command=1", "--t-end", 10, "--dt", 0.05,
                            "--outputs", "1,3,5", "--out", out)
    assert code == 0, err
    assert "0.0174533 on input 2" in err
    head, data = read_csv(out.read_text())
    assert head == ["time_s", "Roll Attitude (phi) (radians)", "Pitch Attitude (thet) (radians)",
                    "Yaw Attitude (psi) (radians)"]
    _, cl = three_axis_models()
    t = np.arange(201) * 0.05
    u = np.zeros((t.size, 4))
    u[:, 1] = step(t, 1.0, np.radians(1))
    u[:, 2] = step(t, 0.0, np.radians(1))
    y = simulate(cl, t, u)
    np.testing.assert_allclose(data[:, 0], t, atol=1e-12)
    np.testing.assert_allclose(data[:, 1:], y[:, [0, 2, 4]], rtol=1e-8, atol=1e-14)
    # PD control of an aero-unstable axis: static gain b kp / (b kp - a) = 1.8 (pitch)
    assert data[-1, 2] == pytest.approx(1.8 * np.radians(1), rel=0.02)
    assert "peak" in so and "Pitch Attitude" in so


def test_sim_gust_pulse_stdout_h5_plot(capsys, models, tmp_path):
    code, so, err = run_cli(capsys, "sim", models, CL, "--pulse", "4=30@1:5", "--t-end", 12,
                            "--dt", 0.1, "--outputs", "Pitch Attitude", "--deg-out")
    assert code == 0, err
    head, data = read_csv(so)
    assert head == ["time_s", "Pitch Attitude (thet) (deg)"]
    _, cl = three_axis_models()
    t = np.arange(121) * 0.1
    u = np.zeros((t.size, 4))
    u[:, 3] = pulse(t, 1.0, 5.0, 30.0)
    np.testing.assert_allclose(data[:, 1], np.degrees(simulate(cl, t, u)[:, 2]), rtol=1e-8, atol=1e-12)
    h5, png = tmp_path / "g.h5", tmp_path / "g.png"
    code, so, err = run_cli(capsys, "sim", models, CL, "--pulse", "Wind-Gust=30@1:5",
                            "--t-end", 5, "--out", h5, "--plot", png, "--method", "foh")
    assert code == 0, err
    with h5py.File(h5) as f:
        assert f["outputs"].shape == (501, cl.n_outputs) and f.attrs["method"] == "foh"
    assert png.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("args,msg", [
    (("--step", "9=1"), "input 9 does not exist"),
    (("--step", "Pitch Atitude Comand=1"), "did you mean"),
    (("--outputs", "Yaw Atitude"), "did you mean"),
])
def test_sim_bad_requests(capsys, models, args, msg):
    """Names the system does not have: exit 1, one line."""
    code, so, err = run_cli(capsys, "sim", models, CL, "--t-end", 1, *args)
    assert code == 1 and so == "" and msg in err and err.startswith("flixpy: error:")
    assert len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("args,msg", [
    (("--step", "2"), "INPUT=AMPLITUDE"),
    (("--step", "2=abc"), "is not a number"),
    (("--pulse", "4=30@1"), "INPUT=AMPLITUDE@START:DURATION"),
    (("--pulse", "4=30@1:0"), "duration must be positive"),
    (("--dt", "0"), "positive"),
])
def test_sim_malformed_options_are_usage_errors(capsys, models, args, msg):
    """Malformed option values: click's usage error (exit 2), before the file is read."""
    code, so, err = run_cli(capsys, "sim", models, CL, "--t-end", 1, *args)
    assert code == 2 and so == "" and msg in err
    assert f"Invalid value for '{args[0]}'" in err and "Traceback" not in err


def test_report_command(capsys, tmp_path):
    write_models(tmp_path / "A" / "T20" / "M20.h5", 20)
    write_models(tmp_path / "A" / "T56" / "M56.h5", 56)
    out = tmp_path / "r.html"
    code, so, err = run_cli(capsys, "report", tmp_path / "A", "--out", out, "--grid", 800,
                            "--t-end", 5, "--dt", 0.05)
    assert code == 0, err
    assert so.strip() == str(out) and "2 flight conditions" in err
    page = out.read_text()
    assert "T=20 sec" in page and "T=56 sec" in page and "https://" not in page


def test_sweep_errors(capsys, tmp_path):
    inp = tmp_path / T82_INP.name
    shutil.copy(T82_INP, inp)
    code, _, err = run_cli(capsys, "sweep", inp, "--slosh", "LOX", "--damping", "0.05")
    assert code == 2 and "LO:HI" in err
    code, _, err = run_cli(capsys, "sweep", inp, "--slosh", "LOX", "--damping", "0.05:0.01")
    assert code == 2 and "lo < hi" in err


@pytest.fixture
def t82_h5(tmp_path):
    """The T82 example built by the runner."""
    from flixpy.runner import run_file

    inp = tmp_path / T82_INP.name
    shutil.copy(T82_INP, inp)
    run_file(inp, log=lambda m: None)
    return inp


def test_t82_example_end_to_end(capsys, t82_h5, tmp_path):
    h5 = t82_h5.with_suffix(".h5")
    ol, cl = "Open-Loop System at T=82 sec", "Closed-Loop Simulation System at T=82 sec"
    code, so, err = run_cli(capsys, "freq", h5, ol, "--loop", "pitch", "--grid", 500,
                            "--out", tmp_path / "p.csv", "--nichols", tmp_path / "p.png")
    assert code == 0, err
    code, so, err = run_cli(capsys, "margins", h5, ol, "--json", "--grid", 500)
    assert code == 0, err
    assert [m["loop"] for m in json.loads(so)["loops"]] == [1, 2, 3]
    code, so, err = run_cli(capsys, "sim", h5, cl, "--deg", "--step", "2=1", "--pulse", "4=30@1:5",
                            "--t-end", 2, "--outputs", "1,3,5")
    assert code == 0, err
    code, so, err = run_cli(capsys, "sweep", t82_h5, "--slosh", "LOX", "--damping", "0.001:0.05",
                            "--rtol", "0.05")
    assert code == 0, err
    assert so.startswith(str(t82_h5)) and "LOX" in so
    code, so, err = run_cli(capsys, "report", tmp_path, "--out", tmp_path / "r.html",
                            "--grid", 500, "--t-end", 3)
    assert code == 0, err
    assert "T=82 sec" in (tmp_path / "r.html").read_text()


def test_sim_stepinfo_summary_and_json(capsys, models, tmp_path):
    import control
    from flixpy.analysis.stepinfo import step_info

    args = ("sim", models, CL, "--deg", "--step", "2=1", "--t-end", 20, "--dt", 0.01,
            "--outputs", "1,3,5")
    code, so, err = run_cli(capsys, *args, "--json")
    assert code == 0, err
    doc = json.loads(so)
    _, cl = three_axis_models()
    assert doc["steps"] == [{"input": 2, "label": cl.inputs[1], "amplitude": np.radians(1),
                             "start": 0.0}]
    assert [o["index"] for o in doc["outputs"]] == [1, 3, 5]
    pitch = doc["outputs"][1]["stepinfo"]
    t = np.arange(2001) * 0.01
    u = np.zeros((t.size, 4))
    u[:, 1] = np.radians(1)
    y = simulate(cl, t, u)[:, 2]
    ref = control.step_info(y, t)            # python-control, same samples
    assert pitch["overshoot"] == pytest.approx(ref["Overshoot"], rel=1e-9)
    assert pitch["peak"] == pytest.approx(ref["Peak"], rel=1e-9)
    assert pitch["peak_time"] == pytest.approx(ref["PeakTime"], abs=1e-9)
    assert abs(pitch["rise_time"] - ref["RiseTime"]) <= 0.01 + 1e-12
    assert 0 <= ref["SettlingTime"] - pitch["settling_time"] <= 0.01 + 1e-12
    assert pitch["settled"] is True
    assert doc["outputs"][0]["stepinfo"]["rise_time"] is None     # roll: not commanded
    # the table: same figures, columns named
    code, so, err = run_cli(capsys, *args, "--out", tmp_path / "s.csv", "--settling-band", 0.05)
    assert code == 0, err
    head = so.splitlines()[1]
    assert "rise (s)" in head and "settle (s)" in head and "overshoot %" in head
    line = next(x for x in so.splitlines() if x.startswith("Pitch Attitude"))
    s5 = step_info(t, y, settling_threshold=0.05)
    assert f"{s5.settling_time:10.4g}" in line and f"{s5.overshoot:11.4g}" in line
    code, _, err = run_cli(capsys, *args, "--settling-band", 1.5)
    assert code == 2


def test_sim_plot_of_thirty_outputs_grouped_by_unit(capsys, tmp_path, monkeypatch):
    """The T82 closed loop (30 outputs): panels by unit, units on the y axes."""
    from flixpy.analysis.plots import label_unit
    from flixpy.systems_file import SystemsFile, load, save
    from reference_outputs import REFERENCE

    title = "Closed-Loop Simulation System at T=82 sec"
    cl = load(REFERENCE / "Space_Plane_T82.Qdr").system(title)
    assert cl.n_outputs == 30
    h5 = tmp_path / "cl.h5"
    save(SystemsFile([cl]), h5)
    png = tmp_path / "s.png"
    import flixpy.analysis.plots as plots
    figs, real = [], plots.time_plot
    monkeypatch.setattr(plots, "time_plot", lambda *a, **k: figs.append(real(*a, **k)) or figs[-1])
    code, so, err = run_cli(capsys, "sim", h5, title, "--deg", "--step", "2=1", "--t-end", 2,
                            "--deg-out", "--plot", png)
    assert code == 0, err
    assert png.read_bytes()[:4] == b"\x89PNG"
    (fig,) = figs
    counts = [len([ln for ln in ax.get_lines() if ln.get_gid() == "series"]) for ax in fig.axes]
    assert sum(counts) == 30 and max(counts) <= 6 and len(fig.axes) >= 5
    units = [label_unit(lab) for lab in cl.outputs]
    for ax in fig.axes:
        unit = ax.get_ylabel()
        assert unit in {"deg", "deg/s", "ft", "ft/s", "ft/s²"}, unit
        n = len([ln for ln in ax.get_lines() if ln.get_gid() == "series"])
        assert n <= units.count(unit.replace("deg", "rad")) + units.count(unit)
    # the six engine pitch deflections share one panel
    legends = [[t.get_text() for t in ax.get_legend().get_texts()] for ax in fig.axes]
    assert any(sum("Pitch Deflection" in x for x in lg) == 6 for lg in legends)


def test_freq_nyquist_hz_ngrid(capsys, models, tmp_path, monkeypatch):
    import flixpy.analysis.plots as plots
    made = {}
    for name in ("bode_plot", "nichols_plot", "nyquist_plot"):
        real = getattr(plots, name)
        monkeypatch.setattr(plots, name, lambda *a, _r=real, _n=name, **k:
                            made.setdefault(_n, _r(*a, **k)))
    ny, bo, ni = tmp_path / "ny.png", tmp_path / "b.svg", tmp_path / "n.pdf"
    code, so, err = run_cli(capsys, "freq", models, OL, "--loop", "pitch", "--grid", 400,
                            "--out", tmp_path / "f.csv", "--nyquist", ny, "--plot", bo,
                            "--nichols", ni, "--hz", "--ngrid")
    assert code == 0, err
    assert f"{ny}: Nyquist diagram" in so and ny.read_bytes()[:4] == b"\x89PNG"
    assert made["bode_plot"].axes[1].get_xlabel() == "Frequency (Hz)"
    assert any(c.get_gid() == "ngrid" for c in made["nichols_plot"].axes[0].collections)
    marks = [t for t in made["nichols_plot"].axes[0].texts if t.get_gid() == "freqmark label"]
    assert marks and all(t.get_text().endswith("Hz") for t in marks)
    assert [ln.get_gid() for ln in made["nyquist_plot"].axes[0].get_lines()].count("curve") == 1
    # margins are marked on the Bode diagram without --nichols too
    assert any(t.get_text().strip().startswith("PM") for t in made["bode_plot"].axes[0].texts)
    code, _, err = run_cli(capsys, "freq", models, OL, "--loop", 1, "--nyquist", tmp_path / "x.jpg")
    assert code == 2 and "use .png or .pdf or .svg" in err
    code, _, err = run_cli(capsys, "freq", models, OL, "--loop", 1, "--phase", "spiral")
    assert code == 2
