"""HTML report: self-contained page, a table per condition, embedded images.

Also home of :func:`three_axis_models`, the small analysis models the other
analysis tests use (they do not depend on the vehicle program).
"""

import base64
import re

import numpy as np
import pytest

from flixpy import System
from flixpy.analysis.report import ReportOptions, find_conditions, write_report
from flixpy.systems_file import SystemsFile, save

AXES = ("Roll", "Pitch", "Yaw")


def three_axis_models(time=20, a=(1.0, 2.0, 1.5), b=(2.0, 3.0, 2.5), kp=(2.0, 1.5, 1.8),
                      kd=(1.0, 0.8, 0.9), tau=0.05, gust=(0.0, 0.02, 0.03)):
    """Open-loop and closed-loop systems of three decoupled aero-unstable axes.

    Per axis: theta'' = a theta + b delta (+ gust), actuator lag
    delta' = (u - delta)/tau, flight control y = -(kp (theta - cmd) + kd q)
    (the minus signs are in the flight control, the loops close with u = +y,
    as Flixan's open-loop systems do).  States per axis: theta, q, delta.
    """
    n = 9
    A = np.zeros((n, n))
    B = np.zeros((n, 3))
    C = np.zeros((3, n))
    Bg = np.zeros((n, 1))
    for i in range(3):
        k = 3 * i
        A[k, k + 1] = 1.0
        A[k + 1, k] = a[i]
        A[k + 1, k + 2] = b[i]
        A[k + 2, k + 2] = -1.0 / tau
        B[k + 2, i] = 1.0 / tau
        C[i, k], C[i, k + 1] = -kp[i], -kd[i]
        Bg[k + 1, 0] = gust[i]
    states = [f"{ax} {w}" for ax in AXES for w in ("Attitude (rad)", "Rate (rad/sec)",
                                                     "Gimbal (rad)")]
    ol = System(f"Open-Loop System at T={time} sec", A, B, C, np.zeros((3, 3)),
                inputs=[f"{ax} TVC Demand from Flight Control" for ax in AXES],
                states=states,
                outputs=[f"{ax} Flight Control Output" for ax in AXES])
    # closed loop u = +y, commands enter the attitude error: y += kp cmd
    Acl = A + B @ C
    Bcmd = B * np.array(kp)
    outs, Ccl = [], []
    sym = {"Roll": "phi", "Pitch": "thet", "Yaw": "psi"}
    for i, ax in enumerate(AXES):
        k = 3 * i
        outs += [f"{ax} Attitude ({sym[ax]}) (radians)", f"{ax} Rate (rad/sec)"]
        Ccl += [np.eye(n)[k], np.eye(n)[k + 1]]
    outs += ["Angle of attack, alfa, (radian)", "Engine #1 Pitch Deflection dy-1 (rad)"]
    Ccl += [np.eye(n)[3] * 0.5, np.eye(n)[5]]
    cl = System(f"Closed-Loop Simulation System at T={time} sec", Acl, np.hstack([Bcmd, Bg]),
                np.array(Ccl), np.zeros((len(outs), 4)),
                inputs=[f"{ax} Attitude Command (rad)" for ax in AXES]
                + ["Wind-Gust Velocity Disturbance (ft/sec)"],
                states=states, outputs=outs)
    return ol, cl


def write_models(path, time=20, **kw):
    ol, cl = three_axis_models(time, **kw)
    save(SystemsFile([ol, cl]), path)
    return path


@pytest.fixture
def trajectory(tmp_path):
    folder = tmp_path / "Analysis_Models"
    write_models(folder / "T82" / "Model_T82.h5", 82, kp=(2.2, 1.4, 1.9))
    write_models(folder / "T20" / "Model_T20.h5", 20)
    return folder


FAST = ReportOptions(omega=np.logspace(-3, 3, 1500), t_end=10.0, dt=0.02)


def test_models_are_stable_and_unstable_open_loop():
    ol, cl = three_axis_models()
    assert np.max(np.linalg.eigvals(ol.A).real) > 0            # aero-unstable
    assert np.max(np.linalg.eigvals(ol.A + ol.B @ ol.C).real) < 0
    assert np.max(cl.eigenvalues().real) < 0


def test_find_conditions_sorted_by_time(trajectory):
    conds = find_conditions(trajectory)
    assert [c.name for c in conds] == ["T=20 sec", "T=82 sec"]
    assert all(c.open_loop is not None and c.closed_loop is not None for c in conds)


def test_report_is_self_contained_with_tables_and_images(trajectory, tmp_path):
    out = write_report(trajectory, tmp_path / "out" / "report.html", FAST)
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", page, re.IGNORECASE)
    assert "http://" not in page and "https://" not in page
    # one margins table per condition, one mode table per condition, one trajectory table
    assert page.count("<table class='margins'>") == 2
    assert page.count("<table class='modes'>") == 2
    assert page.count("<table class='trajectory'>") == 1
    for name in ("T=20 sec", "T=82 sec"):
        assert f">{name}</h2>" in page
    for loop in ("roll", "pitch", "yaw"):
        assert f"<td class='l'>{loop}</td>" in page
    imgs = re.findall(r"src=\"data:image/svg\+xml;base64,([A-Za-z0-9+/=]+)\"", page)
    # per condition: nichols, bode, step, gust; plus 3 per-loop charts across conditions
    assert len(imgs) == 2 * 4 + 3
    for b in imgs:
        svg = base64.b64decode(b)
        assert svg.startswith(b"<?xml") and b"<svg" in svg[:2000] and b"<text" in svg
        assert not re.search(rb"""(href|src)\s*=\s*["']https?:|url\(\s*['"]?https?:""", svg)
    assert "UNSTABLE" not in page
    traj = page[page.index("<table class='trajectory'>"):]
    traj = traj[:traj.index("</table>")]
    assert traj.count("<tr>") == 3 and traj.count("stable") == 2
    # the damping ratio has no unit; the frequency beside it has
    assert "&zeta; (rad/s)" not in page and "&zeta; (at &omega;, rad/s)" in traj


def test_report_margins_match_margins_engine(trajectory, tmp_path):
    from flixpy.analysis.margins import loop_margins

    page = write_report(trajectory, tmp_path / "r.html", FAST).read_text()
    ol, _ = three_axis_models(20)
    m = loop_margins(ol, "pitch", +1, FAST.omega)
    assert m.gm_low_db is not None and m.gm_low_db < 0          # conditionally stable
    assert f"{m.gm_low_db:.2f} @ {m.gm_low_frequency:.4g}" in page


def test_report_with_only_a_closed_loop(tmp_path):
    _, cl = three_axis_models(0)
    save(SystemsFile([cl]), tmp_path / "T0.h5")
    page = write_report(tmp_path, tmp_path / "r.html", FAST).read_text()
    assert "no open-loop system" in page and "<table class='modes'>" in page


def test_report_of_empty_folder_is_an_error(tmp_path):
    from flixpy import FlixpyError

    with pytest.raises(FlixpyError, match="no systems titled"):
        write_report(tmp_path, tmp_path / "r.html", FAST)


def test_the_page_is_written_beside_the_inputs_not_into_the_current_folder(tmp_path,
                                                                            monkeypatch, capsys):
    """'flixpy report FOLDER' wrote report.html into the current folder."""
    from cli_helper import run_cli
    folder = tmp_path / "models"
    write_models(folder / "T20.h5")
    here = tmp_path / "elsewhere"
    here.mkdir()
    monkeypatch.chdir(here)
    code, so, err = run_cli(capsys, "report", folder, "--grid", 300, "--t-end", 3)
    assert code == 0, err
    assert (folder / "report.html").is_file() and list(here.iterdir()) == []
    assert so.strip().endswith("report.html")


def test_report_cells_say_the_phase_margin_direction():
    # issue 23 item 6: a negative PM is extra LEAD; the report's cells say so, not a bare -35.0
    from flixpy.analysis.report import _pm_at
    assert _pm_at(-35.04, 4.233) == "35.0 deg lead @ 4.233"
    assert _pm_at(27.14, 1.0) == "27.1 deg lag @ 1"
    assert _pm_at(None, 1.0) == "&ndash;"
