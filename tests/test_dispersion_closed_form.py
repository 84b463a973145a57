"""A dispersion whose effect is known in closed form, case by case, through the command.

The loop is a system of transfer functions, ``G = -K / (s + 1)^3``; closed with +1 (Flixan's
convention) the negative-feedback loop transfer is ``L = K / (s + 1)^3``: its phase is
-180 deg at ``w = sqrt(3)`` where ``|L| = K / 8``, so the gain margin is ``20 log10(8 / K)``
dB, and its gain crossover is at ``w_c = sqrt(K^(2/3) - 1)`` with phase margin
``180 - 3 atan(w_c)`` deg.  The gain K is dispersed uniformly: the gain margin of every case
must move by exactly the drawn change of K in dB, and the phase margin follow its formula.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from flixpy.analysis.dispersion_results import read_results
from flixpy.analysis.dispersion_stats import summarize
from flixpy.cli import main

LOOP = """SYSTEM OF TRANSFER FUNCTIONS ...
Loop of Three Lags
! G = -K / (s+1)^3, K = 2
Continuous
TF. Block # 1 1/(s+1)^3                    Order of Numer, Denom=  0  3
Numer  0.0  0.0  0.0  1.0
Denom  1.0  3.0  3.0  1.0
Block #, from Input #, Gain
  1  1  -2.0   Kloop  the loop gain, -K
Outpt #, from Block #, Gain
  1  1  1.0
"""
DISPERSION = """DISPERSION ANALYSIS ........
Loop Gain Dispersion
Input File          : loop.Inp
System to Analyse   : Loop of Three Lags
Number of Cases     : {n}
Base Seed           : 11
Frequency Points    : 2000
transfer functions  gain Kloop : uniform -40% +40%
"""


def gm_db(K):
    return 20 * math.log10(8.0 / K)


def pm_deg(K):
    return 180.0 - 3 * math.degrees(math.atan(math.sqrt(K ** (2 / 3) - 1)))


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    d = tmp_path_factory.mktemp("closed_form")
    (d / "loop.Inp").write_text(LOOP)
    (d / "gain.Inp").write_text(DISPERSION.format(n=60))
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(d / "gain.Inp"), "--workers", "2", "--quiet"])
    assert e.value.code == 0
    return d, read_results(d / "gain_results.h5")


def test_the_gain_margin_moves_by_the_drawn_gain_case_by_case(run):
    _, res = run
    assert res.n_cases == 60 and res.done.all() and not res.failed.any()
    K = -res.values[:, 0]
    assert K.min() >= 2.0 * 0.6 and K.max() <= 2.0 * 1.4 and np.ptp(K) > 0.8
    nominal_gm = res.nominal["margins"][0, res.margin_names.index("gm_increase_db")]
    assert nominal_gm == pytest.approx(gm_db(2.0), abs=1e-9)
    gm = res.margin("gm_increase_db")
    drawn_db = 20 * np.log10(K / 2.0)
    np.testing.assert_allclose(gm, nominal_gm - drawn_db, rtol=0, atol=1e-9)
    np.testing.assert_allclose(res.margin("pm_deg"), [pm_deg(k) for k in K], rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.margin("gm_increase_rad_s"), math.sqrt(3), rtol=1e-10)


def test_the_statistics_see_the_gain_drive_the_margin(run):
    _, res = run
    (ls,) = summarize(res)
    gm = next(s for s in ls.margins if s.name == "gm_increase_db")
    # the line's value is the wiring gain -K: the margin rises with it, monotonically
    assert gm.driver.endswith("gain Kloop") and gm.rho == pytest.approx(1.0, abs=1e-12)
    K = -res.values[:, 0]
    assert gm.worst == pytest.approx(gm_db(K.max()), abs=1e-9)
    assert gm.worst_case == int(np.argmax(K))
    assert gm.bound is None                        # 60 cases are too few for 99.865 % at 90 %


def test_the_command_writes_charts_and_prints_the_statement(run, tmp_path, capsys):
    d, _ = run
    assert (d / "gain_loop1.png").stat().st_size > 10_000
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(d / "gain.Inp"), "--workers", "1", "--cases", "8", "--no-plots",
              "--out", str(tmp_path / "r.h5")])
    assert e.value.code == 0
    out, err = capsys.readouterr()
    assert "8 cases (8 draws x 1 vertex corners), seed 11, 0 failed" in out
    assert "needs 1705 draws without a failure" in out
    gm = next(line for line in out.splitlines() if line.strip().startswith("GM increase (dB)"))
    assert gm.split()[3] == f"{gm_db(2.0):.4g}"                     # the nominal, in the table
    assert gm.endswith("transfer functions gain Kloop (rho +1.00, p < 1e-300)")   # rho 1: t infinite
    assert "dispersions: 8/8 cases (100 %)" in err and "cases/s" in err
    assert not list(tmp_path.glob("*.png"))


def test_case_k_is_row_k(run, tmp_path, capsys):
    """--case K rebuilds case K alone: its systems file holds the loop with case K's gain,
    and its margins are row K's to the last bit."""
    from flixpy.analysis.margins import loop_margins
    from flixpy.systems_file import load

    d, res = run
    k = 17
    out = tmp_path / "case.h5"
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(d / "gain.Inp"), "--case", str(k), "--systems", str(out)])
    assert e.value.code in (0, None)
    text = capsys.readouterr().out
    assert f"Case {k} of 'Loop Gain Dispersion'" in text
    assert f"gain Kloop = {res.values[k, 0]:.8g}" in text
    G = load(out).system("Loop of Three Lags")
    assert G.D[0, 0] == 0 and G.C @ np.linalg.solve(-G.A, G.B) == pytest.approx(res.values[k, 0])
    m = loop_margins(G, 1, +1, omega=np.logspace(-3, 3, 2000))
    assert m.gm_high_db == res.margin("gm_increase_db")[k]
    assert m.pm_deg == res.margin("pm_deg")[k]


REQUIREMENTS = """title = "closed-form loop"
[default]
gain_margin = [ { from = 0.0, to = inf, increase_db = 12.0, reduction_db = 6.0 } ]
phase_margin = [ { from = 0.0, to = inf, min_deg = 80.0 } ]
"""


def test_requirements_pass_and_fail_as_the_closed_form_says(run, tmp_path, capsys):
    """GM = 20 log10(8/K) >= 12 dB exactly when K <= 8 / 10^0.6; PM >= 80 deg exactly when
    180 - 3 atan(sqrt(K^(2/3) - 1)) >= 80: every case's PASS/FAIL is the closed form's, the
    pass counts give the Clopper-Pearson bound, a FAIL makes the exit status 1, and the
    chart draws the 12 dB requirement line."""
    from scipy import stats

    from flixpy.analysis.dispersion_plots import loop_figure

    d, _ = run
    (tmp_path / "req.toml").write_text(REQUIREMENTS)
    out = tmp_path / "r.h5"
    with pytest.raises(SystemExit) as e:
        main(["dispersions", str(d / "gain.Inp"), "--workers", "1", "--require",
              str(tmp_path / "req.toml"), "--out", str(out), "--plots", str(tmp_path), "-q"])
    assert e.value.code == 1
    res = read_results(out)
    K = -res.values[:, 0]
    gm_ok = K <= 8.0 / 10 ** 0.6
    pm_ok = np.array([pm_deg(k) >= 80.0 for k in K])
    assert 0 < gm_ok.sum() < K.size and 0 < pm_ok.sum() < K.size
    keys = res.check_keys
    np.testing.assert_array_equal(res.passed[:, keys.index("gain_margin[0]")], gm_ok.astype(int))
    np.testing.assert_array_equal(res.passed[:, keys.index("phase_margin[0]")], pm_ok.astype(int))
    (ls,) = summarize(res)
    r = next(r for r in ls.requirements if r.key == "gain_margin[0]")
    assert (r.draws, r.failures) == (60, int((~gm_ok).sum()))
    assert r.p_low == pytest.approx(stats.beta.ppf(0.1, 60 - r.failures, r.failures + 1), rel=1e-12)
    assert ls.all_failures == int((~(gm_ok & pm_ok)).sum())
    text = capsys.readouterr().out
    assert f"FAIL {int(gm_ok.sum()):>5d}/60" in text
    fig = loop_figure(res, 0)
    gm_ax = fig.axes[0]
    req = [l for l in gm_ax.get_lines() if l.get_gid() == "requirement"]
    assert [l.get_xdata()[0] for l in req] == [12.0]
    assert (tmp_path / "gain_loop1.png").exists()


def test_the_report_has_a_section_for_the_results(tmp_path):
    """flixpy report on a folder with a systems file and a dispersion results file: the
    condition's page as before (the results file is not taken for a systems file) and a
    dispersion section with the statistics and the loop's chart."""
    loop = LOOP.replace("Loop of Three Lags", "Open-Loop System at T=1 sec")
    (tmp_path / "loop.Inp").write_text(loop)
    (tmp_path / "gain.Inp").write_text(DISPERSION.format(n=12).replace(
        "Loop of Three Lags", "Open-Loop System at T=1 sec"))
    for argv in (["run", "-q", str(tmp_path / "loop.Inp")],
                 ["dispersions", str(tmp_path / "gain.Inp"), "-w", "1", "-q", "--no-plots"],
                 ["report", str(tmp_path), "-o", str(tmp_path / "report.html")]):
        with pytest.raises(SystemExit) as e:
            main(argv)
        assert e.value.code == 0, argv
    page = (tmp_path / "report.html").read_text()
    assert "<h2 id='dispersions'>Dispersion analyses</h2>" in page
    assert "Dispersion analysis &#x27;Loop Gain Dispersion&#x27;" in page
    assert "transfer functions gain Kloop (rho +1.00, p &lt; 1e-300)" in page    # drivers with p
    assert page.count("data:image/svg+xml;base64,") >= 2   # the condition's charts and ours
    assert "alt='Roll TVC" not in page and "src='data:image/svg+xml;base64," in page     # ours
