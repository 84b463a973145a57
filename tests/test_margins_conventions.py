"""What the margins say about their own conventions (issue 23, items 2 and 6).

* ``--closure`` on a single-loop system: the system is G across the break,
  closed by ``u = closure * y`` (``L = -closure * G``); without it the system is
  L itself.  Checked on ``G = 4/(s+1)^3`` against python-control's
  ``stability_margins`` of ``G`` and ``-G`` and the closed-loop polynomial
  ``(s+1)^3 -/+ 4`` (numpy roots).
* The phase margin's sign is the direction of the phase change that reaches
  -180 deg: ``L = k/(s+1)^3`` crosses 0 dB at ``w = sqrt(k^(2/3) - 1)`` with
  phase ``-3 atan(w)``, beyond -180 deg (lead needed) for ``k > 8`` and short of
  it (lag) below.
"""

import json
import math

import control
import numpy as np
import pytest

from cli_helper import run_cli
from flixpy.analysis.margins import margins
from flixpy.analysis.requirements import parse_requirements
from flixpy.model import System
from flixpy.systems_file import SystemsFile, save

TITLE = "Open-Loop System at T=1 sec"


def cubic(k, title=TITLE):
    """``k/(s+1)^3`` in state space (python-control's realization)."""
    s = control.ss(control.tf([k], [1, 3, 3, 1]))
    return System(title, s.A, s.B, s.C, s.D, inputs=["TVC"], outputs=["rate gyro"])


def closed_form_crossover(k):
    """Gain crossover of ``k/(s+1)^3``: (w, phase of L in deg)."""
    w = math.sqrt(k ** (2.0 / 3.0) - 1.0)
    return w, -3.0 * math.degrees(math.atan(w))


@pytest.fixture
def siso_file(tmp_path):
    path = tmp_path / "siso.h5"
    save(SystemsFile([cubic(4.0)]), path)
    return path


def margins_json(capsys, path, *extra):
    code, out, err = run_cli(capsys, "margins", path, TITLE, "--json", "--grid", 2000, *extra)
    assert code == 0, err
    (loop,) = json.loads(out)["loops"]
    return loop


def test_explicit_closure_is_honoured_on_a_single_loop_system(capsys, siso_file):
    G = control.tf([4], [1, 3, 3, 1])
    w_c, _ = closed_form_crossover(4.0)
    # --closure -1 (u = -y) and the default (the system is L): L = G
    gm, pm, _, wpc, wgc, _ = control.stability_margins(G)
    for extra in ((), ("--closure", "-1")):
        d = margins_json(capsys, siso_file, *extra)
        assert d["pm_deg"] == pytest.approx(pm, abs=1e-6) and pm == pytest.approx(27.1416, abs=1e-4)
        assert d["pm_frequency"] == pytest.approx(wgc, rel=1e-9)
        assert d["gm_high_db"] == pytest.approx(20 * math.log10(gm), abs=1e-6)
        assert d["gm_high_frequency"] == pytest.approx(wpc, rel=1e-9)
        assert d["closed_loop_stable"] is True
        assert np.all(np.roots(np.polyadd([1, 3, 3, 1], [4])).real < 0)
    # --closure +1 (u = +y): L = -G, closed loop (s+1)^3 - 4 with a root at 4^(1/3) - 1 > 0
    gm, pm, _, wpc, wgc, _ = control.stability_margins(-G)
    d = margins_json(capsys, siso_file, "--closure", "+1")
    assert d["pm_deg"] == pytest.approx(pm, abs=1e-6) and d["pm_frequency"] == pytest.approx(w_c)
    assert d["gm_low_db"] == pytest.approx(20 * math.log10(gm), abs=1e-9) and d["gm_low_frequency"] == 0.0
    assert d["closed_loop_stable"] is False and d["closed_loop_unstable"] == 1
    root = max(np.roots(np.polyadd([1, 3, 3, 1], [-4])).real)
    assert root == pytest.approx(4 ** (1 / 3) - 1)
    assert d["closed_loop_max_real"] == pytest.approx(root, rel=1e-9)
    assert d["closure_sign"] == 1 and d["loop"] == 1


def test_the_output_says_which_convention_it_used(capsys, siso_file):
    d = margins_json(capsys, siso_file)
    assert d["closure_sign"] is None and d["convention"].startswith("the system is the loop transfer L")
    d = margins_json(capsys, siso_file, "--closure", "-1")
    assert "closes with u = -y" in d["convention"] and "L = +G" in d["convention"]
    code, out, _ = run_cli(capsys, "margins", siso_file, TITLE, "--grid", 500)
    assert code == 0 and "the system is the loop transfer L (negative feedback" in out
    code, out, _ = run_cli(capsys, "margins", siso_file, TITLE, "--grid", 500, "--closure", "1")
    assert code == 0 and "loop 1 (TVC) opened, the loop closes with u = +y; margins of L = -G" in out
    assert "other loops" not in out and "loops 1" not in out


@pytest.mark.parametrize("k, direction", [(4.0, "lag"), (10.0, "lead")])
def test_phase_margin_direction_against_closed_form(k, direction):
    w_c, phase = closed_form_crossover(k)
    pm = phase + 180.0                       # -180 < phase < 0 here: PM = phase + 180
    assert (pm > 0) == (direction == "lag") and pm == pytest.approx(
        control.stability_margins(control.tf([k], [1, 3, 3, 1]))[1])
    m = margins(cubic(k))
    (g,) = m.gain_crossovers
    assert g.frequency == pytest.approx(w_c, rel=1e-10)
    assert g.phase_margin_deg == pytest.approx(pm, abs=1e-8)          # the signed number stays
    assert g.phase_margin_direction == direction and m.pm_direction == direction
    d = m.to_dict()
    assert d["pm_direction"] == direction and d["gain_crossovers"][0]["phase_margin_direction"] == direction
    assert d["pm_deg"] == pytest.approx(pm, abs=1e-8)
    table = m.table()
    assert f"{abs(pm):.3f} deg {direction}" in table
    summary = next(line for line in table.splitlines() if "Phase margin" in line)
    assert f"{abs(pm):.3f} deg {direction} at" in summary and f"signed PM {pm:+.3f}" in summary
    assert ("LEAD" in summary) == (direction == "lead")
    # the requirements output shows the direction where it shows the PM
    req = parse_requirements("[default]\nphase_margin = [ { from = 0.0, to = inf, min_deg = 30.0 } ]",
                             "r.toml")
    (c,) = req.check(m)
    assert c.value == pytest.approx(pm, abs=1e-8)
    assert f"worst {abs(pm):.2f} deg {direction} (PM {pm:+.2f})" in c.detail
    assert c.passed is False and f"violated at {abs(pm):.2f} deg {direction}" in c.detail


def test_freq_honours_an_explicit_closure_on_a_single_loop_system(capsys, siso_file):
    w = np.logspace(-3, 3, 50)
    G = 4.0 / (1j * w + 1.0) ** 3
    for extra, want in (((), G), (("--closure", "-1"), G), (("--closure", "+1"), -G)):
        code, out, err = run_cli(capsys, "freq", siso_file, TITLE, "--grid", 50, *extra)
        assert code == 0, err
        data = np.array([row.split(",") for row in out.splitlines()[1:]], dtype=float)
        np.testing.assert_allclose(data[:, 3] + 1j * data[:, 4], want, rtol=1e-9, atol=1e-14)
