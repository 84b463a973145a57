#!/usr/bin/env python3
"""Loop-at-a-time stability margins of the Space-Plane flight control design, against the targets.

Run after ``flixpy run examples/Space_Plane`` (or give the folder that holds the run)::

    python examples/Space_Plane/check_margins.py [FOLDER] [--grid N] [--json OUT.json]

For every flight condition and each loop (roll, pitch, yaw; the other two loops closed through +I3,
as in the seed's Figure 7.1/7.2) it computes the margins of "Open-Loop System at T=<n> sec" with
``flixpy.analysis.margins.loop_margins`` (negative-feedback convention) and the closed-loop modes
of "Closed-Loop Simulation System at T=<n> sec", and prints one row per loop:

* PM: the smallest |phase margin| of the rigid-body / slosh gain crossovers (below 8 rad/s),
  'lead' when that crossing sits beyond -180 deg (PM < 0: extra phase lead reaches -180 deg);
* GM high: the smallest gain-increase margin (dB) below 8 rad/s;
* GM low: the gain-reduction margin closest to 0 dB (conditionally stable loops), '-' if none;
* flex: the worst flex-mode peak margin (peak |L| in dB, negative = gain-stabilized; a phase-
  stabilized first pitch bending mode is reported as 'P<deg>' = its worst crossing's distance
  from -180 deg);
* slosh: each slosh-band (1-8 rad/s) peak: 'G<dB>' = peak |L| (gain-stabilized when <= -6 dB), else
  'P<deg>' = its phase distance from -180 deg (phase-stabilized when >= 30 deg);
* disk: the balanced disk margin alpha (and its gain interval +-dB).

Targets (exit status 1 if any is missed):

* closed loop: max real part <= -0.005 1/s (eigenvalues at the origin excluded: altitude and
  cross-range are not controlled) and every flex mode's closed-loop damping >= 0.003;
* every gain crossover below 8 rad/s: |PM| >= 30 deg; every phase crossover below 8 rad/s:
  gain-increase margin >= 6 dB or gain-reduction margin <= -6 dB;
* flex modes (above 8 rad/s): peak |L| <= -6 dB, except the first pitch bending mode, which may be
  phase-stabilized: every crossing of it then has |PM| >= 30 deg and every phase crossover has
  |GM| >= 6 dB;
* slosh modes (peaks at 1-8 rad/s): peak |L| <= -6 dB, or the peak's phase >= 30 deg from -180 deg
  (and the crossover rules above);
* disk margin alpha >= 0.4 (``--disk-min`` changes it).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

import flixpy
from flixpy.analysis.freq import default_grid
from flixpy.analysis.margins import loop_margins

HERE = Path(__file__).resolve().parent
CONDITIONS = [0, 20, 56, 82, 108, 160, 300]
FLEX = (12.6, 21.4, 30.5, 47.0, 62.0)      # rad/s, the five flex modes (SEED)
W_RIGID = 8.0                              # rad/s: below = rigid body and slosh, above = flex
FLEX1_BAND = (10.0, 16.0)                  # first bending mode: may be phase-stabilized in pitch
LOOPS = ("roll", "pitch", "yaw")


def closed_loop_modes(cl):
    ev = np.linalg.eigvals(cl.A)
    ev = ev[np.abs(ev) > 1e-6]
    max_re = float(ev.real.max())
    flex_z = []
    for wf in FLEX:
        cand = ev[(ev.imag > 0) & (np.abs(np.abs(ev) - wf) < 0.15 * wf)]
        k = np.argmin(np.abs(np.abs(cand) - wf))
        flex_z.append(float(-cand[k].real / abs(cand[k])))
    return max_re, flex_z


def judge(m, loop):
    """Row of results and the list of missed targets for one loop."""
    miss = []
    rb_gx = [g for g in m.gain_crossovers if g.frequency < W_RIGID]
    rb_px = [p for p in m.phase_crossovers if p.frequency is not None and p.frequency < W_RIGID]
    worst = min(rb_gx, key=lambda g: abs(g.phase_margin_deg), default=None)
    pm = None if worst is None else abs(worst.phase_margin_deg)
    pm_lead = worst is not None and worst.phase_margin_direction == "lead"
    gmh = min((p.gain_margin_db for p in rb_px if p.kind == "gain increase"), default=None)
    gml = max((p.gain_margin_db for p in rb_px if p.kind == "gain reduction"), default=None)
    for g in rb_gx:
        if abs(g.phase_margin_deg) < 30:
            miss.append(f"PM {g.phase_margin_deg:.1f} deg at {g.frequency:.3g} rad/s")
    for p in rb_px:
        if abs(p.gain_margin_db) < 6:
            miss.append(f"GM {p.gain_margin_db:.2f} dB at {p.frequency:.3g} rad/s")
    # flex: peaks above 8 rad/s, and every crossing above 8 rad/s
    fl_gx = [g for g in m.gain_crossovers if g.frequency >= W_RIGID]
    fl_px = [p for p in m.phase_crossovers if p.frequency is not None and p.frequency >= W_RIGID]
    worst_flex, phase_flex1 = None, None
    for g in fl_gx:
        in1 = loop == "pitch" and FLEX1_BAND[0] <= g.frequency <= FLEX1_BAND[1]
        if in1:
            phase_flex1 = min(abs(g.phase_margin_deg), phase_flex1 or 1e9)
            if abs(g.phase_margin_deg) < 30:
                miss.append(f"flex-1 crossing PM {g.phase_margin_deg:.1f} deg at {g.frequency:.3g}")
        else:
            miss.append(f"gain crossover above {W_RIGID:g} rad/s at {g.frequency:.3g} rad/s "
                        f"(flex band not gain-stabilized)")
    for p in fl_px:
        if abs(p.gain_margin_db) < 6:
            miss.append(f"flex GM {p.gain_margin_db:.2f} dB at {p.frequency:.3g} rad/s")
    for k in m.peaks:
        if k.frequency < W_RIGID or k.mode_damping is None or k.mode_damping > 0.1:
            continue
        in1 = loop == "pitch" and FLEX1_BAND[0] <= k.frequency <= FLEX1_BAND[1]
        if in1 and k.magnitude_db > 0:
            continue                        # phase-stabilized first bending mode: crossings judged
        worst_flex = k.magnitude_db if worst_flex is None else max(worst_flex, k.magnitude_db)
        if k.magnitude_db > -6:
            miss.append(f"flex peak {k.magnitude_db:.2f} dB at {k.frequency:.3g} rad/s")
    slosh = []
    for k in m.peaks:
        if 1.0 <= k.frequency < W_RIGID and k.mode_damping is not None and k.mode_damping <= 0.1:
            pdist = abs((k.phase_deg + 360.0) % 360.0 - 180.0)     # distance from -180 deg
            if k.magnitude_db <= -6:
                slosh.append(("G", k.magnitude_db))
            else:
                slosh.append(("P", pdist))
                if pdist < 30:
                    miss.append(f"slosh peak {k.magnitude_db:.2f} dB, {pdist:.1f} deg from -180 "
                                f"at {k.frequency:.3g} rad/s")
    alpha = m.disk.alpha if m.disk else 0.0
    return dict(pm=pm, pm_lead=pm_lead, gm_high=gmh, gm_low=gml, flex_peak_db=worst_flex, flex1_phase=phase_flex1,
                slosh=slosh, disk=alpha,
                disk_db=(m.disk.gain_high_db if m.disk else None)), miss


def fmt(v, spec, none="-"):
    return none if v is None else format(v, spec)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", default=str(HERE))
    ap.add_argument("--grid", type=int, default=44000)
    ap.add_argument("--disk-min", type=float, default=0.4)
    ap.add_argument("--json")
    ap.add_argument("--markdown", action="store_true", help="also print the table in Markdown")
    a = ap.parse_args(argv)
    root = Path(a.folder)
    omega = default_grid() if a.grid == 44000 else np.logspace(-3, 3, a.grid)
    allmiss, out, md = [], {}, []
    print(f"{'case':>5} {'loop':>5} | {'PM deg':>9} {'GMhi dB':>8} {'GMlo dB':>8} | {'flex dB':>8} "
          f"{'slosh':>16} | {'disk a':>6} {'(+-dB)':>7} | closed loop")
    for t in CONDITIONS:
        h5 = root / "Analysis_Models" / f"T{t}" / f"Space_Plane_T{t}.h5"
        if not h5.exists():
            print(f"T{t}: {h5} missing; run 'flixpy run' on the folder first")
            return 1
        sf = flixpy.open_systems(h5)
        ol = sf.system(f"Open-Loop System at T={t} sec")
        max_re, flex_z = closed_loop_modes(sf.system(f"Closed-Loop Simulation System at T={t} sec"))
        cmiss = []
        if max_re > -0.005:
            cmiss.append(f"closed-loop max Re {max_re:.4g} > -0.005")
        if min(flex_z) < 0.003:
            cmiss.append(f"flex closed-loop damping {min(flex_z):.4f} < 0.003")
        out[t] = dict(max_re=max_re, flex_zeta=flex_z, loops={})
        for i, lp in enumerate(LOOPS):
            m = loop_margins(ol, lp, omega=omega)
            row, miss = judge(m, lp)
            if row["disk"] < a.disk_min:
                miss.append(f"disk margin {row['disk']:.3f} < {a.disk_min}")
            out[t]["loops"][lp] = dict(row, missed=miss)
            fl = (fmt(row["flex_peak_db"], ".1f") +
                  (f" P{row['flex1_phase']:.0f}" if row["flex1_phase"] is not None else ""))
            sl = " ".join(f"{k}{v:.0f}" for k, v in row["slosh"]) or "-"
            cl = (f"maxRe {max_re:.4f}, flex zeta>={min(flex_z):.4f}" if i == 0 else "")
            pm = fmt(row["pm"], ".1f") + (" lead" if row["pm_lead"] else "")
            print(f"{'T' + str(t):>5} {lp:>5} | {pm:>9} {fmt(row['gm_high'], '8.1f'):>8} "
                  f"{fmt(row['gm_low'], '8.1f'):>8} | {fl:>8} {sl:>16} | {row['disk']:6.3f} "
                  f"{fmt(row['disk_db'], '7.1f'):>7} | {cl}")
            md.append(f"| T{t} | {lp} | {pm} | {fmt(row['gm_high'], '.1f')} | "
                      f"{fmt(row['gm_low'], '.1f')} | {fl} | {sl} | {row['disk']:.2f} (±{fmt(row['disk_db'], '.1f')} dB) | "
                      f"{f'{max_re:.4f} / {min(flex_z):.4f}' if i == 0 else ''} |")
            allmiss += [f"T{t} {lp}: {s}" for s in miss]
        allmiss += [f"T{t}: {s}" for s in cmiss]
    if a.markdown:
        print("\n| case | loop | PM deg | GM high dB | GM low dB | flex peak dB (P: flex-1 phase) | slosh | disk α | max Re / min flex ζ |")
        print("|---|---|---|---|---|---|---|---|---|")
        print("\n".join(md))
    if a.json:
        Path(a.json).write_text(json.dumps(out, indent=1, default=float))
    if allmiss:
        print("\nTARGETS MISSED:")
        for s in allmiss:
            print("  " + s)
        return 1
    print("\nall targets met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
