"""Compare the stability kinds of every example system before and after a change of spectrum().

Run ``python -m flixpy run examples/Space_Plane`` first, then

    python benchmarks/compare_spectrum_kinds.py --save BEFORE.npz    # on the old code
    python benchmarks/compare_spectrum_kinds.py --compare BEFORE.npz # on the new code

Matrices: the A of every system of every ``examples/Space_Plane/**/*.h5`` and, for each
3-loop open-loop system, each loop's ``L.A`` and ``L.A - L.B @ L.C`` (21 loops).  The
comparison prints how many matrices and eigenvalues were compared, every matrix whose
kinds differ, and the ratio new/old of the radii (a cheaper bound may be larger).
"""

from __future__ import annotations

import argparse
import glob
import sys
import time

import numpy as np

import flixpy
from flixpy.analysis.loops import loop_transfer
from flixpy.spectrum import spectrum


def matrices():
    """(name, matrix) of every system's A and every loop's L.A and L.A - L.B L.C."""
    for path in sorted(glob.glob("examples/Space_Plane/**/*.h5", recursive=True)):
        f = flixpy.open_systems(path)
        for title in f.titles:
            s = f.system(title)
            yield f"{path} :: {title} :: A", np.asarray(s.A, dtype=float)
            if s.n_inputs == 3 and s.n_outputs == 3 and "Open-Loop" in title:
                for loop in (1, 2, 3):
                    L = loop_transfer(s, loop)
                    yield f"{path} :: {title} :: loop {loop} L.A", np.asarray(L.A)
                    yield f"{path} :: {title} :: loop {loop} L.A-BC", np.asarray(L.A - L.B @ L.C)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--save", metavar="FILE")
    g.add_argument("--compare", metavar="FILE")
    args = ap.parse_args(argv)
    names, kinds, radii, lams = [], [], [], []
    t0 = time.perf_counter()
    for name, M in matrices():
        sp = spectrum(M, vectors=False)
        names.append(name)
        kinds.append(sp.kind)
        radii.append(sp.radius)
        lams.append(sp.eigenvalues)
    elapsed = time.perf_counter() - t0
    print(f"{len(names)} matrices, {sum(k.size for k in kinds)} eigenvalues, "
          f"spectrum() total {elapsed:.2f} s", file=sys.stderr)
    if args.save:
        np.savez(args.save, names=np.array(names), kinds=np.array(kinds, dtype=object),
                 radii=np.array(radii, dtype=object), lams=np.array(lams, dtype=object))
        return 0
    old = np.load(args.compare, allow_pickle=True)
    if list(old["names"]) != names:
        print("the set of matrices differs from the saved one")
        return 1
    differ, ratios = 0, []
    for name, k0, k1, r0, r1 in zip(names, old["kinds"], kinds, old["radii"], radii):
        if not np.array_equal(k0, k1):
            differ += 1
            print(f"KINDS DIFFER: {name}: " + ", ".join(
                f"{a}->{b}" for a, b in zip(k0, k1) if a != b))
        with np.errstate(divide="ignore", invalid="ignore"):
            ratios.append(np.where(r0 > 0, r1 / r0, 1.0))
    ratios = np.concatenate(ratios)
    print(f"{len(names)} matrices, {ratios.size} eigenvalues compared; kinds differ in "
          f"{differ} matrices")
    print(f"radius new/old: min {np.nanmin(ratios):.3g}, median {np.nanmedian(ratios):.3g}, "
          f"max {np.nanmax(ratios):.3g}; larger in {int(np.sum(ratios > 1 + 1e-9))}, "
          f"smaller in {int(np.sum(ratios < 1 - 1e-9))}")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
