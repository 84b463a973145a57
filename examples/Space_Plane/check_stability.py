#!/usr/bin/env python3
"""Closed-loop stability of the Space-Plane analysis models, and the LOX-baffle check.

Run after ``flixpy run examples/Space_Plane``::

    python examples/Space_Plane/check_stability.py

For each flight condition it prints, for "Closed-Loop Simulation System at T=<n> sec":
the least-damped closed-loop mode (frequency rad/s, damping ratio), the largest real part,
and then the same for a copy of the analysis input in which the LOX slosh damping is lowered
from the baffled value to an unbaffled 0.001 (the copy is written to a scratch folder and run
with flixpy.runner.run_file; the repository is not touched).

Exit status 0 when every baffled closed loop is strictly stable and at least one unbaffled
case is unstable (the seed's "baffles will be required inside the LOX tank"), 1 otherwise.
"""

from __future__ import annotations

import re
import sys
import tempfile
from pathlib import Path

import numpy as np

import flixpy
from flixpy.runner import run_file

HERE = Path(__file__).resolve().parent
CONDITIONS = [0, 20, 56, 82, 108, 160, 300]
UNBAFFLED = 0.001
_LOX = re.compile(r"^(LOX Slosh Mass .*?:\s+)([^,]+),\s*([^,]+),\s*([^,]+),\s*([^,]+),(.*)$")


def modes(system):
    ev = np.linalg.eigvals(system.A)
    w = np.abs(ev)
    zeta = np.where(w > 0, -ev.real / np.where(w > 0, w, 1.0), 1.0)
    return ev, w, zeta


def summary(system):
    """(w, zeta of the least-damped oscillatory mode, max real part, the LOX-band mode)."""
    ev, w, zeta = modes(system)
    osc = ev.imag > 1e-6
    k = np.argmin(np.where(osc, zeta, np.inf))
    return w[k], zeta[k], ev.real.max()


def lox_mode(system, w_lo=0.5, w_hi=6.0):
    """Least-damped oscillatory mode in the slosh band (0.5-6 rad/s)."""
    ev, w, zeta = modes(system)
    sel = (ev.imag > 1e-6) & (w > w_lo) & (w < w_hi)
    k = np.argmin(np.where(sel, zeta, np.inf))
    return w[k], zeta[k], ev[k].real


def unbaffled_copy(inp: Path, folder: Path, damping: float) -> Path:
    out = []
    for line in inp.read_text().splitlines():
        m = _LOX.match(line)
        if m:
            line = f"{m.group(1)}{m.group(2)}, {m.group(3)}, {m.group(4)}, {damping}, {m.group(6).strip()}"
        out.append(line)
    dst = folder / inp.name
    dst.write_text("\n".join(out) + "\n")
    return dst


def main() -> int:
    ok_baffled, any_unstable = True, False
    print(f"{'case':>5} | {'baffled: least-damped mode':>32} {'max Re':>9} |"
          f" {'LOX zeta=0.001: slosh-band mode':>34} {'max Re':>9}")
    with tempfile.TemporaryDirectory(prefix="space_plane_lox_") as tmp:
        for t in CONDITIONS:
            inp = HERE / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.Inp"
            h5 = inp.with_suffix(".h5")
            if not h5.exists():
                print(f"T{t}: {h5} missing; run 'flixpy run examples/Space_Plane' first")
                return 1
            title = f"Closed-Loop Simulation System at T={t} sec"
            cl = flixpy.open_systems(h5).system(title)
            w, z, mr = summary(cl)
            ok_baffled &= mr < 0
            d = Path(tmp) / f"T{t}"
            d.mkdir()
            res = run_file(unbaffled_copy(inp, d, UNBAFFLED), log=lambda m: None)
            cu = res.systems.system(title)
            wu, zu, _ = lox_mode(cu)
            mru = modes(cu)[0].real.max()
            any_unstable |= mru >= 0
            print(f"{'T' + str(t):>5} | w={w:8.3f} rad/s zeta={z:8.5f}   {mr:9.5f} |"
                  f" w={wu:6.3f} rad/s zeta={zu:9.5f} {'UNSTABLE' if mru >= 0 else 'stable  '} {mru:9.5f}")
    print("baffled closed loops all strictly stable:", ok_baffled)
    print("unbaffled LOX (zeta=0.001) unstable in at least one case:", any_unstable)
    return 0 if ok_baffled and any_unstable else 1


if __name__ == "__main__":
    sys.exit(main())
