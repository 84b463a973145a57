"""``flixpy freq``: the frequency response across one opened loop."""

from __future__ import annotations

import csv
import sys

import click
import numpy as np

from .cli_common import (LOOP_HINT, PLOT_SUFFIXES, SYSTEMS, TITLE, OutputFile, check_output,
                         closure_given, csv_text, frequency_grid, grid, log, write_output)
from .errors import FlixpyError

__all__ = ["freq"]


def _phase(h):
    """Unwrapped phase (deg), continuous along the grid from its first point."""
    return np.degrees(np.unwrap(np.angle(h)))


def _freq_csv(f, w, h, db, ph):
    wr = csv.writer(f, lineterminator="\n")
    wr.writerow(["omega_rad_s", "magnitude_dB", "phase_deg", "real", "imag"])
    for row in zip(w, db, ph, h.real, h.imag):
        wr.writerow([f"{v:.10g}" for v in row])


def _write_freq(path, w, h, meta):
    from .analysis.plots import magnitude_db
    from .io_hdf5 import hdf5_image

    db, ph = magnitude_db(h), _phase(h)
    if path.suffix.lower() == ".csv":
        write_output(path, csv_text(lambda f: _freq_csv(f, w, h, db, ph)))
    else:
        def fill(f):
            for k, v in (("omega_rad_s", w), ("magnitude_dB", db), ("phase_deg", ph),
                         ("response", h)):
                f.create_dataset(k, data=v)
            for k, v in meta.items():
                f.attrs[k] = v
        write_output(path, hdf5_image(fill))


def _negate(G, sign):
    from .model import System
    return System(title=G.title, A=G.A, B=G.B, C=-sign * G.C, D=-sign * G.D,
                  inputs=G.inputs, states=G.states, outputs=G.outputs)


_PLOT = OutputFile(PLOT_SUFFIXES, "plot")


@click.command()
@SYSTEMS
@TITLE
@click.option("--loop", "-l", metavar="LOOP", help="Loop to open: 1-based number, roll/pitch/yaw or input label.")
@frequency_grid
@click.option("--out", "-o", type=OutputFile((".csv", ".h5"), "frequency-response"),
              help="Write .csv or .h5.")
@click.option("--plot", type=_PLOT, help="Bode diagram (.png/.pdf/.svg).")
@click.option("--nichols", type=_PLOT, help="Nichols chart (.png/.pdf/.svg).")
@click.option("--nyquist", type=_PLOT, help="Nyquist diagram (.png/.pdf/.svg).")
@click.option("--raw", is_flag=True, help="Write G across the break instead of L = -closure*G.")
@click.option("--hz", is_flag=True, help="Charts: frequencies in Hz (files stay in rad/s).")
@click.option("--ngrid", is_flag=True, help="Nichols chart: closed-loop gain and phase contours.")
@click.option("--phase", type=click.Choice(["auto", "unwrap", "wrap"]), default="auto",
              show_default=True,
              help="Bode phase: continuous, wrapped into [-360, 0), or auto (wrapped when it spans > 720 deg).")
def freq(systems, title, loop, n_grid, wmin, wmax, closure, out, plot, nichols, nyquist, raw,
         hz, ngrid, phase):
    """Frequency response across one opened loop, the other loops closed.

    SYSTEMS is a systems file (.h5 or .Qdr) and TITLE a system in it:
    normally an "Open-Loop System at ..." with the loops broken at the TVC
    input.  --loop opens one loop (1-based number, roll/pitch/yaw or an
    input label); the other loops are closed with u = CLOSURE * y (Flixan:
    +1, the flight control system carries the minus signs).  Without
    --loop the system must be SISO and is taken as the loop transfer L
    itself, or with --closure as G across the loop break (as --loop 1).

    The response written is the loop transfer in the negative-feedback
    convention, L = -CLOSURE * G (critical point -180 deg, 0 dB, the one the
    margins command analyses); --raw writes G itself.  CSV columns:
    omega_rad_s, magnitude_dB, phase_deg (unwrapped), real, imag.  Without
    --out the CSV goes to stdout.  --plot writes a Bode diagram, --nichols a
    Nichols chart (frequency marks along the curve; --ngrid adds closed-loop
    contours), --nyquist a Nyquist diagram, each with the margins marked
    and labelled (.png, .pdf or .svg).  --hz puts the charts' frequencies in
    Hz (the files stay in rad/s); --phase chooses the Bode phase branch.
    """
    from .analysis.loops import loop_index, loop_response
    from .systems_file import load

    w = grid(n_grid, wmin, wmax)
    sys_ = load(systems).system(title)
    for p in (out, plot, nichols, nyquist):
        if p is not None:
            check_output(p)
    lp = loop.strip() if loop else None      # a number or a label: analysis.loops.loop_index
    if lp is None and sys_.n_inputs == 1 and sys_.n_outputs == 1 and closure_given():
        lp = "1"                             # an explicit --closure: the system is G, not L
    if lp is None and (sys_.n_inputs != 1 or sys_.n_outputs != 1):
        raise FlixpyError(f"system '{sys_.title}' has {sys_.n_inputs} inputs and "
                          f"{sys_.n_outputs} outputs: choose the loop to open{LOOP_HINT}")
    if lp is not None:
        loop_index(sys_, lp)
    log(f"freq: '{sys_.title}'" + (f", loop {lp} open" if lp is not None else "")
        + f", {w.size} frequencies {wmin:g}..{wmax:g} rad/s")
    L, h = loop_response(sys_, lp, closure, w, raw=raw)
    label = L.inputs[0] if lp is not None else sys_.title
    meta = {"system": sys_.title, "transfer": L.title, "loop": str(lp) if lp is not None else "",
            "closure_sign": closure,
            "convention": ("the system is L" if lp is None
                           else "G (raw)" if raw else "L = -closure_sign * G")}
    if out is None:
        from .analysis.plots import magnitude_db
        _freq_csv(sys.stdout, w, h, magnitude_db(h), _phase(h))
    else:
        _write_freq(out, w, h, meta)
        from .analysis.plots import magnitude_db
        k = int(np.argmax(np.abs(h)))
        click.echo(f"{out}: {w.size} frequencies of '{L.title}' "
                   f"(peak {float(magnitude_db(h[k])):.2f} dB at {w[k]:.4g} rad/s)")
    if plot is not None or nichols is not None or nyquist is not None:
        from .analysis import plots
        from .analysis.margins import margins
        ms = {label: margins(L if not raw else _negate(L, closure), w)}
        hn = h if not raw else -closure * h          # the charts show L (critical point -1)
        if plot is not None:
            plots.bode_plot([(label, w, h)], plot, title=f"Bode: {L.title}",
                            margins=ms if not raw else None, hz=hz, phase=phase)
            click.echo(f"{plot}: Bode diagram")
        if nichols is not None:
            plots.nichols_plot([(label, w, hn)], nichols, title=f"Nichols: {sys_.title}",
                               margins=ms, hz=hz, ngrid=ngrid)
            click.echo(f"{nichols}: Nichols chart")
        if nyquist is not None:
            plots.nyquist_plot([(label, w, hn)], nyquist, title=f"Nyquist: {sys_.title}",
                               margins=ms)
            click.echo(f"{nyquist}: Nyquist diagram")
