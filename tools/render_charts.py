"""Render the HTML report's charts of the example as PNG files, to look at them.

    python tools/render_charts.py OUT_DIR [--only T82]

The report embeds its charts as SVG; this runs the example in a temporary folder
(tests/reference_outputs.run_example), analyses the trajectory as ``flixpy report``
does, and saves every chart it draws as ``OUT_DIR/<chart title>.png`` (100 dpi) as well.
docs/figures/ holds the ones the chart fixes of issue 21 were judged on.
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="folder for the PNG files")
    ap.add_argument("--only", default=None,
                    help="keep only charts whose title holds this text (e.g. 'T=82')")
    args = ap.parse_args(argv)

    from reference_outputs import run_example

    import flixpy.analysis.report as report

    args.out.mkdir(parents=True, exist_ok=True)
    svg = report._image

    def image(fig):
        title = fig.texts[0].get_text() if fig.texts else fig.axes[0].get_title()
        if args.only is None or args.only in title:
            name = re.sub(r"[^A-Za-z0-9]+", "_", title).strip("_")[:70]
            fig.savefig(args.out / f"{name}.png", dpi=100)
            print(args.out / f"{name}.png")
        return svg(fig)

    report._image = image
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        run_example(root)
        report.analyze_trajectory(root, report.ReportOptions(jobs=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
