"""``flixpy margins``: every stability margin of one loop or of every loop."""

from __future__ import annotations

import json
import sys
import click

from .cli_common import (LOOP_HINT, SYSTEMS, TITLE, closure_given, frequency_grid, grid, log,
                         require_option)
from .errors import FlixpyError

__all__ = ["margins"]


@click.command()
@SYSTEMS
@TITLE
@click.option("--loop", "-l", "loops", multiple=True, metavar="LOOP",
              help="Loop to open (repeatable).")
@click.option("--all-loops", is_flag=True, help="Every loop, one at a time.")
@click.option("--json", "as_json", is_flag=True, help="JSON on stdout instead of tables.")
@frequency_grid
@require_option("Requirements file (TOML): PASS/FAIL, exit 1 on a FAIL.")
def margins(systems, title, loops, all_loops, as_json, n_grid, wmin, wmax, closure, require):
    """Every stability margin of one loop or of every loop.

    SYSTEMS is a systems file and TITLE a system in it.  --loop (repeatable)
    opens one loop at a time (1-based number, roll/pitch/yaw or an input
    label) with the other loops closed by u = CLOSURE * y; --all-loops (the
    default for a square multi-loop system) analyses each loop in turn.  A
    SISO system without --loop or --closure is taken as the negative-feedback
    loop transfer L itself; with --closure it is G across the loop break,
    closed by u = CLOSURE * y (L = -CLOSURE * G), as with --loop 1.  Each
    table (and each loop's "convention" in the JSON) says which was used.

    Prints a table per loop (gain crossovers with phase margins, each the
    size and direction, lag or lead, of the phase change that reaches
    -180 deg; phase crossovers with gain-increase and gain-reduction margins, resonance
    peaks, disk and vector margins, closed-loop stability), or with --json
    one JSON document: {"system": TITLE, "loops": [...]}.  The search covers
    the whole frequency axis (w = 0 and w = inf included); the grid sets the
    base resolution.

    --require FILE judges every loop against a requirements file (TOML, see
    docs/analysis.md; the example ships examples/Space_Plane/requirements.toml)
    and prints PASS/FAIL per loop and per requirement (with --json: a
    "requirements" list per loop); the exit status is 1 if any requirement
    fails.
    """
    from .analysis.margins import loop_margins
    from .analysis.margins import margins as siso_margins
    from .systems_file import load

    if loops and all_loops:
        raise click.UsageError("give either --loop or --all-loops, not both")
    w = grid(n_grid, wmin, wmax)
    req = None
    if require is not None:
        from .analysis.requirements import load_requirements
        req = load_requirements(require)
    sys_ = load(systems).system(title)
    square = sys_.n_inputs == sys_.n_outputs
    if loops:
        todo = list(loops)
    elif all_loops or (square and sys_.n_inputs > 1):
        if not square:
            raise FlixpyError(f"system '{sys_.title}' has {sys_.n_inputs} inputs and "
                              f"{sys_.n_outputs} outputs: --all-loops needs one input and "
                              "one output per loop")
        todo = list(range(1, sys_.n_inputs + 1))
    elif sys_.n_inputs != 1 or sys_.n_outputs != 1:
        raise FlixpyError(f"system '{sys_.title}' has {sys_.n_inputs} inputs and "
                          f"{sys_.n_outputs} outputs: choose the loops{LOOP_HINT}")
    elif closure_given():
        todo = [1]               # an explicit --closure: the system is G across the break
    else:
        todo = [None]            # the documented default: the system is L itself
    results = []
    for lp in todo:
        log(f"margins: '{sys_.title}'" + (f", loop {lp}" if lp is not None else "")
            + f", {w.size} frequencies")
        if lp is None:
            results.append(siso_margins(sys_, w))
        else:
            results.append(loop_margins(sys_, lp, closure, w))
    checks = [req.check(m) for m in results] if req is not None else None
    if as_json:
        loops_out = [m.to_dict() for m in results]
        if checks is not None:
            for d, cs in zip(loops_out, checks):
                d["requirements"] = [c.to_dict() for c in cs]
        click.echo(json.dumps({"system": sys_.title, "loops": loops_out},
                              indent=1, allow_nan=False))
    else:
        click.echo("\n\n".join(m.table() for m in results))
    if checks is not None:
        from .analysis.requirements import checks_text
        labels = [f"{cs[0].condition} {cs[0].loop}" if cs else m.title
                  for m, cs in zip(results, checks)]
        if not as_json:
            click.echo("")
            click.echo(checks_text(req, list(zip(labels, checks))))
        failed = sum(any(not c.passed for c in cs) for cs in checks)
        if failed:
            log(f"margins: {failed} of {len(checks)} loops FAIL the requirements of {require}")
            sys.exit(1)
