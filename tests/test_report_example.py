"""The report of the example: its numbers are those of ``flixpy margins`` on
the same grid for all 21 loops (the charts are decimated, the numbers are
not), the page does not depend on the number of processes, every
simulation is long enough for the attitude responses to settle, and each
loop gets small multiples instead of a seven-curve overlay."""

import json
import re

import numpy as np
import pytest

import flixpy
from cli_helper import run_cli
from flixpy.analysis.report import ReportOptions, simulation_length, _output_panels
from flixpy.analysis.sim import settling_bound, simulate, step, time_grid

TIMES = (0, 20, 56, 82, 108, 160, 300)


@pytest.fixture(scope="module")
def example(example_run):
    return example_run


@pytest.fixture(scope="module")
def page(example, tmp_path_factory):
    """The report at the default grid (44 000 frequencies), in processes."""
    from flixpy.cli import main

    out = tmp_path_factory.mktemp("report") / "report.html"
    with pytest.raises(SystemExit) as info:
        main(["report", str(example), "--out", str(out)])
    assert info.value.code in (0, None)
    return out.read_text()


def section(page, t):
    start = page.index(f"<h2 id='c-T-{t}-sec'>")
    end = page.find("<h2", start + 5)
    return page[start:end if end > 0 else len(page)]


def cells(row):
    import html
    return [html.unescape(re.sub(r"<[^>]+>", "", c)).strip()
            for c in re.findall(r"<td[^>]*>(.*?)</td>", row)]


def at(v, w, spec=".2f"):
    return "–" if v is None else f"{format(v, spec)} @ {w:.4g}"


def test_report_numbers_are_the_margins_commands_on_all_21_loops(example, page, capsys):
    checked = 0
    for t in TIMES:
        h5 = example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
        code, out, err = run_cli(capsys, "margins", h5, f"Open-Loop System at T={t} sec", "--json")
        assert code == 0, err
        loops = json.loads(out)["loops"]
        table = section(page, t)
        table = table[table.index("<table class='margins'>"):]
        table = table[:table.index("</table>")]
        rows = [cells(r) for r in re.findall(r"<tr><td class='l'>.*?</tr>", table)]
        assert [r[0] for r in rows] == ["roll", "pitch", "yaw"]
        for r, m in zip(rows, loops):
            assert r[1] == m["loop_name"]
            assert r[2] == at(m["gm_high_db"], m["gm_high_frequency"])
            assert r[3] == at(m["gm_low_db"], m["gm_low_frequency"])
            pm = m["pm_deg"]                      # size and direction, as margins --json says
            assert r[4] == ("–" if pm is None else
                            f"{abs(pm):.1f} deg" + ("" if m["pm_direction"] == "none"
                                                     else f" {m['pm_direction']}")
                            + f" @ {m['pm_frequency']:.4g}")
            assert r[5] == ("–" if m["delay_margin"] is None else f"{m['delay_margin']:.3g}")
            assert r[7] == f"{len(m['gain_crossovers'])} / {len(m['phase_crossovers'])}"
            assert r[8].split()[0].lower() == m["closed_loop_verdict"]
            checked += 1
    assert checked == 21


def test_the_page_does_not_depend_on_the_number_of_processes(example, capsys, tmp_path):
    import shutil

    folder = tmp_path / "three"                      # three conditions, out of file order
    for t in (300, 0, 82):
        h5 = example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
        (folder / f"T{t}").mkdir(parents=True)
        shutil.copy(h5, folder / f"T{t}" / h5.name)
    pages = []
    for jobs in ("1", "2"):
        out = tmp_path / f"r{jobs}.html"
        code, so, err = run_cli(capsys, "report", folder, "--out", out, "--grid", 1500,
                                "--t-end", 20, "--jobs", jobs)
        assert code == 0, err
        assert ("in 2 processes" in err) == (jobs == "2")
        pages.append(out.read_bytes())
    assert pages[0] == pages[1]


def test_every_simulation_settles(example, page):
    """Per condition: the length the report chose; the simulated attitudes at
    and after the settling bound are within 2 % of the steady state
    -C A^-1 B a + D a (a linear solve, not the modal expansion the bound
    uses); the page says the length and why."""
    opt = ReportOptions()
    for t in TIMES:
        cl = flixpy.open_systems(example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
                                 ).system(f"Closed-Loop Simulation System at T={t} sec")
        t_end, why = simulation_length(cl, opt)
        assert opt.t_end_min <= t_end <= opt.t_end_max and "settle" in why
        a = np.zeros(cl.n_inputs)
        cmd = [j for j, s in enumerate(cl.inputs) if "Command" in s]
        a[cmd] = np.radians(1.0)
        need = 1.0 + max(settling_bound(cl, a, _output_panels(cl)[0]))    # the step is at 1 s
        assert f"by t = {need:.1f} s" in why and 1.1 * need <= t_end + 1e-9
        tt = time_grid(t_end, 0.01)
        u = np.zeros((tt.size, cl.n_inputs))
        for j in cmd:
            u[:, j] = step(tt, 1.0, np.radians(1.0))
        att = _output_panels(cl)[0]
        y = simulate(cl, tt, u)[:, att]
        y_ss = (cl.D @ a - cl.C @ np.linalg.solve(cl.A, cl.B @ a))[att]
        after = tt >= need - 1e-9
        err = np.abs(y[after] - y_ss) / np.abs(y_ss)
        assert err.max() <= 0.02, (t, err.max())
        # and the bound is not loose: within twice the last time outside the band
        # (the modes partly cancel: T108 roll 93.7 s against 57.6 s)
        outside = np.abs(y - y_ss) > 0.02 * np.abs(y_ss)
        last = max(tt[np.flatnonzero(outside[:, k])[-1]] for k in range(len(att)))
        assert need <= 2.0 * last + 10.0, (t, need, last)
        assert f"0&ndash;{t_end:g} s" in section(page, t)
    # the case of the issue: T108 yaw is not settled at 30 s, it is at the chosen length
    cl = flixpy.open_systems(example / "Analysis_Models" / "T108" / "Space_Plane_T108.h5"
                             ).system("Closed-Loop Simulation System at T=108 sec")
    assert simulation_length(cl, opt)[0] > 30.0


def test_each_loop_has_small_multiples(example, page):
    imgs = re.findall(r'<img alt="([^"]*)" src="data:image/svg\+xml;base64,', page)
    assert [a for a in imgs if "every condition" in a] == [
        f"{n} loop Nichols charts, every condition" for n in ("roll", "pitch", "yaw")]
    assert len(imgs) == 3 + 4 * len(TIMES)


def test_small_multiples_one_panel_per_condition():
    from flixpy.analysis.plots import nichols_small_multiples

    w = np.logspace(-2, 2, 2000)
    s = 1j * w
    curves = [(f"T={t} sec", w, (1 + k / 7) * 4 * (s + 1) / ((s * s - 1) * (0.05 * s + 1)))
              for k, t in enumerate(TIMES)]
    fig = nichols_small_multiples(curves, title="pitch loop")
    assert len(fig.axes) == 7
    for ax, (label, _w, _h) in zip(fig.axes, curves):
        assert [ln.get_gid() for ln in ax.get_lines()].count("curve") == 1
        assert ax.get_title().startswith(label)
        assert ax.get_xlim() == (-360.0, 0.0)
    assert len({ax.get_ylim() for ax in fig.axes}) == 1          # the same axes everywhere
