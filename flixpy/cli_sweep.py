"""``flixpy sweep``: the smallest slosh damping that keeps the closed loop stable."""

from __future__ import annotations

import json
import math
from pathlib import Path

import click

from .cli_common import log

__all__ = ["sweep", "DampingRange"]


class DampingRange(click.ParamType):
    """``LO:HI`` with ``0 <= LO < HI``, both finite."""

    name = "LO:HI"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        lo, colon, hi = str(value).partition(":")
        if not colon:
            self.fail(f"'{value}': expected LO:HI, e.g. 0.001:0.05", param, ctx)
        try:
            a, b = float(lo), float(hi)
        except ValueError:
            self.fail(f"'{value}': LO and HI must be numbers, e.g. 0.001:0.05", param, ctx)
        if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
            self.fail(f"'{value}': the damping range must satisfy 0 <= lo < hi", param, ctx)
        return a, b


@click.command()
@click.argument("inputs", nargs=-1, required=True,
                type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--dataset", "-d", metavar="VEHICLE_TITLE", help="Flight-vehicle dataset (default: the only one).")
@click.option("--slosh", required=True, metavar="NAME", help="Slosh mode, e.g. LOX.")
@click.option("--damping", required=True, type=DampingRange(),
              help="Damping range, e.g. 0.001:0.05.")
@click.option("--closed-loop", metavar="TITLE", help="Closed-loop system (default: the 'Closed-Loop ...' one).")
@click.option("--rtol", type=click.FloatRange(0.0, 1.0, min_open=True, max_open=True),
              default=1e-3, show_default=True, help="Relative width of the final bracket.")
@click.option("--json", "as_json", is_flag=True, help="JSON on stdout.")
def sweep(inputs, dataset, slosh, damping, closed_loop, rtol, as_json):
    """Smallest slosh damping that keeps the closed loop stable.

    For each input file (one per flight condition) the flight-vehicle
    dataset (--dataset TITLE, default the only one) is rebuilt with the
    damping ratio of slosh mode --slosh (e.g. LOX; both y and z) set to a
    trial value, the rest of the batch (mixing, plant, open and closed
    loops) is rebuilt in memory, and the damping range LO:HI is bisected for
    the stability boundary: every closed-loop eigenvalue not at the origin
    must have a negative real part (the stability decision that margins,
    report and show use).  Nothing is written to disk.

    Prints one line per input file: the smallest stable damping (or that
    the loop is stable over the whole range, or unstable at HI), the
    nominal damping of the file and whether the nominal is stable.
    """
    from .analysis.sweep import slosh_damping_boundary
    from .transaction import check_regular_file

    for inp in inputs:
        check_regular_file(inp)                 # /dev/zero never ends, a FIFO blocks
    lo, hi = damping
    results = []
    for inp in inputs:
        log(f"sweep: {inp}: {slosh} damping {lo:g}..{hi:g}")
        r = slosh_damping_boundary(inp, dataset, slosh, closed_loop, lo, hi, rtol=rtol, log=log)
        results.append(r)
        if not as_json:
            nominal = {True: "stable", False: "unstable", None: "not evaluated"}[r.nominal_stable]
            if r.status == "boundary":
                what = f"smallest stable damping {r.damping:.6g} (unstable at {r.bracket[0]:.6g})"
            elif r.status == "stable at lo":
                what = f"stable over the whole range: damping {r.damping:.6g} is enough"
            else:
                what = f"unstable even at damping {hi:g}"
            click.echo(f"{inp}: {r.vehicle}: {r.slosh} {what}; nominal {r.nominal_damping:g}"
                       + (f" ({nominal})" if r.nominal_stable is not None else ""))
    if as_json:
        click.echo(json.dumps([r.to_dict() for r in results], indent=1))
