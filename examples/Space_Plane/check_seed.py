#!/usr/bin/env python3
"""Time-domain checks of the seed's Section 8 statements on the Space-Plane closed loops.

Run after ``flixpy run examples/Space_Plane`` (or give the folder that holds the run)::

    python examples/Space_Plane/check_seed.py [FOLDER]

Uses "Closed-Loop Simulation System at T=<n> sec" (inputs 1-3: roll, pitch, yaw attitude commands
in rad; input 4: gust velocity in ft/s, shaped by the built-in gust filter) and
``flixpy.analysis.sim.simulate`` (exact zero-order-hold discretization, dt = 0.01 s).
It prints the numbers next to the seed's statements:

* 8.1, T0: 1 deg steps in roll, pitch and yaw at once; the seed says the response time is about 10 s.
  Printed: peak, overshoot, 5 % and 2 % settling times after the step, value at 20 s.
* 8.2, T82: a 30 ft/s gust pulse of 5 s; the seed: roll transient 5 deg, small pitch/yaw dispersions,
  Nz and Ny almost mirror images of alpha and beta.  Printed: peaks of phi, theta, psi, alpha, beta
  (deg) and the correlation of Nz with alpha and of Ny with beta (-1 = mirror image).
* 8.3, T108: 1 deg pitch and yaw commands, a 30 ft/s 5 s gust at 60 s; the seed: a 2 deg roll
  transient that decays, and about 1 deg of roll from the gust.  Printed: the roll peak before and
  after 60 s, and the roll at 55 s and 100 s.

The script only reports; the seed's vehicle data are unknown, so the numbers are not pass/fail
(exit status 1 only if a closed loop is missing or unstable).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import flixpy
from flixpy.analysis.sim import pulse, simulate, step

HERE = Path(__file__).resolve().parent
R2D = 180.0 / np.pi
PHI, THE, PSI, ALF, BET, NY, NZ = 0, 2, 4, 6, 7, 14, 15      # 0-based output indices
DT = 0.01


def closed_loop(root: Path, t: int):
    h5 = root / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
    if not h5.exists():
        raise SystemExit(f"{h5} missing; run 'flixpy run' on the folder first")
    cl = flixpy.open_systems(h5).system(f"Closed-Loop Simulation System at T={t} sec")
    ev = np.linalg.eigvals(cl.A)
    ev = ev[np.abs(ev) > 1e-6]
    if ev.real.max() >= 0:
        raise SystemExit(f"T{t}: closed loop unstable (max Re {ev.real.max():.4g})")
    return cl


def settling(time, y, final, t0, band):
    """Last time after t0 that |y - final| exceeds band*|final| (time from t0)."""
    out = np.abs(y - final) > band * abs(final)
    idx = np.nonzero(out & (time >= t0))[0]
    return 0.0 if idx.size == 0 else time[idx[-1]] - t0


def t0_case(root):
    cl = closed_loop(root, 0)
    t = np.arange(0.0, 40.0 + DT / 2, DT)
    u = np.zeros((t.size, 4))
    for k in range(3):
        u[:, k] = step(t, 1.0, np.radians(1.0))
    y = simulate(cl, t, u)
    print("8.1  T0 (lift-off): 1 deg steps in roll, pitch and yaw at t = 1 s "
          "(seed: response time about 10 s)")
    res = {}
    for name, k in (("roll", PHI), ("pitch", THE), ("yaw", PSI)):
        d = y[:, k] * R2D
        final = d[-1]
        res[name] = (d.max(), settling(t, d, 1.0, 1.0, 0.05), settling(t, d, 1.0, 1.0, 0.02))
        print(f"     {name:5s}: peak {d.max():5.3f} deg (overshoot {100 * (d.max() - 1):5.1f} %), "
              f"5 % settling {res[name][1]:5.1f} s, 2 % settling {res[name][2]:5.1f} s, "
              f"at 20 s {d[np.searchsorted(t, 21.0)]:5.3f} deg, at 40 s {final:5.3f} deg")
    return res


def t82_case(root):
    cl = closed_loop(root, 82)
    t = np.arange(0.0, 40.0 + DT / 2, DT)
    u = np.zeros((t.size, 4))
    u[:, 3] = pulse(t, 1.0, 5.0, 30.0)
    y = simulate(cl, t, u)
    pk = lambda k, s=R2D: np.abs(y[:, k] * s).max()            # noqa: E731
    print("8.2  T82 (Max-Q): 30 ft/s gust pulse of 5 s at t = 1 s "
          "(seed: roll transient 5 deg, small pitch/yaw dispersions, Nz/Ny mirror alpha/beta)")
    print(f"     peaks: roll {pk(PHI):.2f} deg, pitch {pk(THE):.3f} deg, yaw {pk(PSI):.3f} deg, "
          f"alpha {pk(ALF):.3f} deg, beta {pk(BET):.3f} deg")
    c_nz = np.corrcoef(y[:, NZ], y[:, ALF])[0, 1]
    c_ny = np.corrcoef(y[:, NY], y[:, BET])[0, 1]
    print(f"     Nz peak {pk(NZ, 1):.2f} ft/s^2, Ny peak {pk(NY, 1):.2f} ft/s^2; correlation "
          f"corr(Nz, alpha) = {c_nz:+.3f}, corr(Ny, beta) = {c_ny:+.3f} (-1 = mirror image)")
    gim = [y[:, k] for k in range(18, 30)]
    print(f"     gimbal peaks: pitch {max(np.abs(g).max() for g in gim[:6]) * R2D:.3f} deg, "
          f"yaw {max(np.abs(g).max() for g in gim[6:]) * R2D:.3f} deg")
    return dict(roll=pk(PHI), pitch=pk(THE), yaw=pk(PSI), c_nz=c_nz, c_ny=c_ny)


def t108_case(root):
    cl = closed_loop(root, 108)
    t = np.arange(0.0, 100.0 + DT / 2, DT)
    u = np.zeros((t.size, 4))
    u[:, 1] = step(t, 1.0, np.radians(1.0))
    u[:, 2] = step(t, 1.0, np.radians(1.0))
    u[:, 3] = pulse(t, 60.0, 5.0, 30.0)
    y = simulate(cl, t, u)
    phi = y[:, PHI] * R2D
    pre, post = t < 60.0, t >= 60.0
    at = lambda s: phi[np.searchsorted(t, s)]                 # noqa: E731
    print("8.3  T108: 1 deg pitch and yaw steps at t = 1 s, 30 ft/s 5 s gust at 60 s "
          "(seed: 2 deg roll transient that decays, gust gives about 1 deg roll)")
    print(f"     roll: peak {np.abs(phi[pre]).max():.2f} deg before 60 s, at 55 s {at(55.0):+.3f} deg; "
          f"gust roll peak {np.abs(phi[post] - at(59.99)).max():.2f} deg, at 100 s {phi[-1]:+.3f} deg")
    th, ps = y[:, THE] * R2D, y[:, PSI] * R2D
    print(f"     pitch: peak {th[pre].max():.3f} deg, at 55 s {th[np.searchsorted(t, 55.0)]:.3f} deg; "
          f"yaw: peak {ps[pre].max():.3f} deg, at 55 s {ps[np.searchsorted(t, 55.0)]:.3f} deg")
    return dict(roll_cmd=np.abs(phi[pre]).max(), roll_gust=np.abs(phi[post] - at(59.99)).max())


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    root = Path(argv[0]) if argv else HERE
    t0_case(root)
    t82_case(root)
    t108_case(root)
    return 0


if __name__ == "__main__":
    sys.exit(main())
