"""The seed's statements about the example (Sections 1, 7 and 8), checked on
the seven flight conditions, with the numbers printed (pytest -s shows them).

- slosh near 3 rad/s and the tail-wags-dog zero near 40 rad/s in the pitch
  and yaw responses at the high-q conditions T56, T82, T108;
- pitch and yaw loops stable at all seven conditions;
- the smallest LOX damping that keeps each closed loop stable, checked against
  numpy's eigenvalues (the seed says the LOX mode needs baffles; with the tuned
  design that is a finding, reported in README.md, not a check);
- Max-Q gust: a roll transient of a few degrees, small pitch/yaw dispersions;
- T108: 1 deg pitch and yaw commands give a roll transient that decays.
"""

import numpy as np
import pytest

import flixpy
from flixpy.analysis.margins import loop_margins
from flixpy.analysis.sweep import slosh_damping_boundary
from flixpy.inp import parse_file
from flixpy import datasets as ds

from reference_outputs import closed_loop_response

CONDITIONS = (0, 20, 56, 82, 108, 160, 300)


@pytest.fixture(scope="module")
def example(example_run):
    return example_run


def sf(root, t):
    return flixpy.open_systems(root / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5")


def test_pitch_and_yaw_loops_stable_everywhere(example):
    w = np.logspace(-3, 3, 6000)
    for t in CONDITIONS:
        ol = sf(example, t).system(f"Open-Loop System at T={t} sec")
        for loop, name in ((2, "pitch"), (3, "yaw")):
            m = loop_margins(ol, loop, omega=w)
            print(f"T{t} {name}: PM {m.pm_deg:.1f} deg, GM {m.gm_high_db} / {m.gm_low_db} dB, "
                  f"disk alpha {m.disk.alpha:.2f}")
            assert m.closed_loop_stable, (t, name)
        ev = sf(example, t).system(f"Closed-Loop Simulation System at T={t} sec").eigenvalues()
        assert ev.real.max() < 0, t


@pytest.mark.parametrize("t", [56, 82, 108])
def test_slosh_and_twd_in_pitch_and_yaw(example, t):
    ol = sf(example, t).system(f"Open-Loop System at T={t} sec")
    for loop in (2, 3):
        m = loop_margins(ol, loop, omega=np.logspace(-3, 3, 6000))
        slosh = [p.frequency for p in m.peaks if 2.0 <= p.frequency <= 4.5]
        assert slosh, (t, loop, [p.frequency for p in m.peaks])
    # TWD: the vehicle's pitch rate per pitch deflection of all six engines together, with the
    # gimbal accelerations = s^2 x deflection, has its zero pair near 40 rad/s (the notch of |q/delta|)
    s_ = sf(example, t)
    v = s_.system(next(x for x in s_.titles if x.startswith("Space-Plane Launch Vehicle")))
    n = v.n_states
    cols = list(range(6))                                   # dy-1..6
    b = v.B[:, cols].sum(axis=1)
    acc = v.B[:, 12:18].sum(axis=1)                         # their gimbal-acceleration inputs
    d = v.D[3, cols].sum()          # (q has no direct feedthrough from the accelerations)
    w = np.linspace(30.0, 50.0, 2001)
    qd = np.array([v.C[3] @ np.linalg.solve(1j * x * np.eye(n) - v.A, b - x * x * acc) + d
                   for x in w])
    k = int(np.argmin(np.abs(qd)))
    print(f"T{t}: TWD notch of q/delta at {w[k]:.2f} rad/s")
    assert 36.0 <= w[k] <= 46.0


def _closed_loop_max_real(inp, vehicle, damping, title):
    """Largest real part of the closed loop with the LOX damping set, by numpy's
    eigenvalues of a plain rebuild (independent of the sweep's bisection and of
    its stability decision); eigenvalues at the origin (|l| < 1e-6) left out."""
    from flixpy.analysis.sweep import with_slosh_damping
    from flixpy.runner import Rebuilder

    rb = Rebuilder(inp, until=title)
    cl = rb.build(with_slosh_damping(vehicle, "LOX", damping)).system(title)
    ev = np.linalg.eigvals(cl.A)
    return ev[np.abs(ev) > 1e-6].real.max()


def test_lox_damping_sweep(example):
    """The smallest LOX damping that keeps each closed loop stable (the seed's
    baffle statement is a finding: README.md reports it per condition).  Every
    condition is stable with the baffled damping of its file, and where the
    sweep finds a boundary, numpy's eigenvalues of the rebuilt closed loop
    agree: unstable 2 % below it, stable 2 % above."""
    for t in CONDITIONS:
        inp = example / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.Inp"
        veh = next(d for d in parse_file(inp).datasets if isinstance(d, ds.FlightVehicle))
        lox = next(s for s in veh.slosh if s.name == "LOX")
        title = f"Closed-Loop Simulation System at T={t} sec"
        r = slosh_damping_boundary(inp, veh.title, "LOX", title, 0.0, lox.damping_y)
        print(f"T{t}: baffled LOX zeta {lox.damping_y}: {r.status}, smallest stable damping "
              f"{r.damping}")
        assert r.status != "unstable at hi", t          # stable with the baffles
        assert _closed_loop_max_real(inp, veh, lox.damping_y, title) < 0, t
        if r.status == "boundary":
            assert _closed_loop_max_real(inp, veh, 0.98 * r.damping, title) > 0, t
            assert _closed_loop_max_real(inp, veh, 1.02 * r.damping, title) < 0, t
        else:
            assert _closed_loop_max_real(inp, veh, 0.0, title) < 0, t


def gust_and_commands(example, t, steps, pulses, t_end):
    _, tt, y = closed_loop_response(example, t, steps, pulses, t_end)
    return tt, np.degrees(y)


def test_max_q_gust(example):
    tt, y = gust_and_commands(example, 82, [], [(3, 30.0, 1.0, 5.0)], 40.0)
    roll, pitch, yaw = (np.abs(y[:, i]).max() for i in (0, 2, 4))
    print(f"T82 gust 30 ft/s x 5 s: roll {roll:.2f} deg, pitch {pitch:.2f} deg, yaw {yaw:.2f} deg")
    assert 1.0 <= roll <= 10.0                      # seed: 5 deg
    assert pitch < 2.0 and yaw < 2.0                # seed: small dispersions


def test_t108_roll_transient_decays(example):
    r = np.radians(1.0)
    tt, y = gust_and_commands(example, 108, [(1, r, 1.0), (2, r, 1.0)], [], 60.0)
    roll = np.abs(y[:, 0])
    print(f"T108 1 deg pitch/yaw commands: roll peak {roll.max():.2f} deg, at 60 s {roll[-1]:.3f} deg; "
          f"pitch {y[-1, 2]:.3f}, yaw {y[-1, 4]:.3f} deg")
    assert roll.max() > 0.2 and roll[-1] < 0.2 * roll.max()      # seed: a 2 deg transient that decays
    assert abs(y[-1, 2] - 1.0) < 0.1 and abs(y[-1, 4] - 1.0) < 0.1
