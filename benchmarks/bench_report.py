"""Benchmark: ``flixpy report examples/Space_Plane`` now against the code before
the report was made fast, side by side in one run.

Run from the repository root (a git checkout: the old code is taken from its
history)::

    python benchmarks/bench_report.py [--runs 3] [--before REV]

The example is run once (``flixpy run``) in a temporary copy; then, interleaved
run by run, each in a fresh subprocess on the same systems files:

* **before**: the report of commit ``REV`` (default :data:`BEFORE`, the main
  branch the report work started from: one process, every frequency drawn,
  ``tight_layout``, 30 s simulations), exported with ``git archive`` into a
  temporary folder and imported from there;
* **now**: this checkout's report (conditions in one process per CPU);
* **now, --jobs 1**: the same in one process (what the decimation and the
  cheaper layout give alone).

For each, the wall time and the CPU time of all its processes (user + system,
``getrusage(RUSAGE_CHILDREN)``): on a loaded machine the wall time mostly
measures the load, the CPU time much less.

Prints the load average before and after (the machine may be shared), the
median wall time of each, the ratios, PASS/FAIL for the issue's target
(``now`` <= 6 s), and whether the margins tables of the two pages are
identical (they come from the same margins code on the same full grid; the
drawing is what changed).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from old_tree import export_package  # noqa: E402  (tests/old_tree.py)
EXAMPLE = ROOT / "examples" / "Space_Plane"
#: main when the report work began (issue 12's report-speed item)
BEFORE = "32404bd"
TARGET_S = 6.0


def _export(rev: str, dest: Path) -> Path:
    """The package of commit ``rev``, importable from ``dest``."""
    return export_package(rev, dest)


def _report(tree: Path, folder: Path, out: Path, *extra) -> float:
    code = (f"import sys; sys.path.insert(0, {str(tree)!r}); from flixpy.cli import main; "
            f"main(['report', {str(folder)!r}, '-o', {str(out)!r}" +
            "".join(f", {e!r}" for e in extra) + "])")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], env=env, cwd=str(folder.parent),
                          stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    dt = time.perf_counter() - t
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"report of {tree} failed ({proc.returncode}):\n{proc.stderr[-2000:]}")
    return dt, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def _margins_tables(page: str) -> list[str]:
    return re.findall(r"<table class='margins'>.*?</table>", page, re.DOTALL)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="runs of each (default 3)")
    ap.add_argument("--before", default=BEFORE, help=f"the old commit (default {BEFORE})")
    args = ap.parse_args(argv)
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        folder = tmp / "Space_Plane"
        shutil.copytree(EXAMPLE, folder, ignore=shutil.ignore_patterns("*.h5", "*.Qdr", "*.m",
                                                                       "*.mat", "reference"))
        for p in EXAMPLE.rglob("*.retained.Qdr"):
            shutil.copy(p, folder / p.relative_to(EXAMPLE))
        subprocess.run([sys.executable, "-c", f"import sys; sys.path.insert(0, {str(ROOT)!r}); "
                        f"from flixpy.cli import main; main(['run', '-q', {str(folder)!r}])"],
                       check=True, stdout=subprocess.DEVNULL)
        old = _export(args.before, tmp / "before")
        runs = {"before": [], "now": [], "now, --jobs 1": []}
        cpu = {n: [] for n in runs}
        for k in range(args.runs):
            for name, tree, out, extra in (("before", old, "before.html", ()),
                                           ("now", ROOT, "now.html", ()),
                                           ("now, --jobs 1", ROOT, "now1.html", ("--jobs", "1"))):
                wall, used = _report(tree, folder, tmp / out, *extra)
                runs[name].append(wall)
                cpu[name].append(used)
            print(f"run {k + 1}: " + ", ".join(f"{n} {v[-1]:.2f} s" for n, v in runs.items()),
                  file=sys.stderr)
        same = (_margins_tables((tmp / "before.html").read_text())
                == _margins_tables((tmp / "now.html").read_text())
                == _margins_tables((tmp / "now1.html").read_text()))
        sizes = {n: (tmp / f).stat().st_size // 1024 for n, f in
                 (("before", "before.html"), ("now", "now.html"))}
    load1 = os.getloadavg()
    med = {n: statistics.median(v) for n, v in runs.items()}
    print(f"flixpy report examples/Space_Plane, {args.runs} runs each, interleaved, "
          f"{os.cpu_count()} CPUs")
    print(f"load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}; "
          f"after: {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    for n, v in runs.items():
        print(f"  {n:15s} median {med[n]:6.2f} s   (runs: {', '.join(f'{x:.2f}' for x in v)}; "
              f"CPU of all its processes, median {statistics.median(cpu[n]):.2f} s)")
    print(f"  ratio before / now          {med['before'] / med['now']:.2f}x")
    print(f"  ratio before / now, 1 job   {med['before'] / med['now, --jobs 1']:.2f}x")
    print(f"  page size: before {sizes['before']} kB, now {sizes['now']} kB")
    print(f"  margins tables identical (before, now, now with 1 job): {same}")
    print(f"  target now <= {TARGET_S:g} s: {'PASS' if med['now'] <= TARGET_S else 'FAIL'}"
          + ("" if load0[0] < 1.0 else " (the machine was loaded: measure again on a quiet one)"))
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
