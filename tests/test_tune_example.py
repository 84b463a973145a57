"""The example, finished: every loop of all seven conditions meets the shipped
requirements (and the classical rules of requirements_classical.toml), judged
by ``flixpy margins --require`` on a fresh run; the tuner's slacks agree with
that checker on every loop (a slack is negative exactly when the check FAILs,
and the worst item is the value the checker reports); and the cost orders
designs as the search needs: every stable design before every unstable one."""

import math

import numpy as np
import pytest

from conftest import EXAMPLES
from flixpy.analysis.margins import loop_margins
from flixpy.analysis.requirements import load_requirements
from flixpy.tuning.goals import BARRIER, cost, margin_slacks, softmin


CONDITIONS = (0, 20, 56, 82, 108, 160, 300)


@pytest.fixture(scope="module")
def example(example_run):
    return example_run


@pytest.mark.parametrize("requirements", ["requirements.toml", "requirements_classical.toml"])
def test_the_example_meets_its_requirements_on_all_21_loops(example, requirements, capsys):
    from cli_helper import run_cli

    passed = 0
    for t in CONDITIONS:
        h5 = example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
        code, out, err = run_cli(capsys, "margins", h5, f"Open-Loop System at T={t} sec",
                                 "--require", EXAMPLES / requirements)
        assert code == 0, out[-2000:] + err
        assert out.rstrip().endswith("all 3 loops PASS")
        passed += out.count(": PASS (")
    assert passed == 21


@pytest.mark.parametrize("requirements", ["requirements.toml", "requirements_classical.toml"])
def test_slacks_agree_with_the_requirements_checker_on_all_21_loops(example, requirements):
    import flixpy

    req = load_requirements(EXAMPLES / requirements)
    seen = 0
    for t in CONDITIONS:
        sf = flixpy.open_systems(example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5")
        ol = sf.system(f"Open-Loop System at T={t} sec")
        for loop in ("roll", "pitch", "yaw"):
            m = loop_margins(ol, loop)
            table = req.for_loop(f"T={t} sec", [loop, m.loop_name, str(m.loop)])
            slacks = margin_slacks(m, table, f"T={t} sec", loop)
            for c in req.check(m):
                mine = [s for s in slacks if s.key == c.key]
                if c.key == "closed_loop_max_real":        # a hard constraint, not a slack
                    assert c.passed == m.closed_loop_stable
                    continue
                if not mine:
                    assert c.passed and c.value is None, (t, loop, c.key)
                    continue
                worst = min(mine, key=lambda s: s.slack)
                assert c.passed == (worst.slack >= 0), (t, loop, c.key, c.detail, worst)
                if c.key.startswith(("gain_margin", "phase_margin", "disk", "gain_stabilized")):
                    assert worst.value == pytest.approx(c.value, abs=1e-9), (t, loop, c.key)
            seen += 1
    assert seen == 21


def test_softmin_bounds_the_minimum():
    s = np.array([0.3, -0.2, 0.05, 1.0])
    for tau in (0.01, 0.05, 0.2):
        v = softmin(s, tau)
        assert s.min() - tau * math.log(s.size) <= v <= s.min()
    assert softmin(s, 1e-4) == pytest.approx(-0.2, abs=1e-3)


def test_every_stable_design_costs_less_than_every_unstable_one():
    from flixpy.tuning.goals import Slack

    awful = [Slack("", "", "goal", "", 0.0, 1.0, -1e6)]             # floored in the cost
    assert cost(awful, True, -0.01, 0.05) < BARRIER <= cost([], False, 0.0, 0.05)
    assert cost([], False, 0.01, 0.05) < cost([], False, 0.5, 0.05)  # less unstable is better
