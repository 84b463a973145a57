"""Dispersion analysis: Monte Carlo and vertex cases of a DISPERSION ANALYSIS dataset.

- :mod:`~flixpy.dispersion.draws`: the parameter values of every case, each case from its
  own random stream (``SeedSequence(seed, spawn_key=(draw, line))``);
- :mod:`~flixpy.dispersion.engine`: one case -- the datasets with its values, the in-memory
  rebuild (:class:`flixpy.runner.Rebuilder`), every loop's margins, the requirements;
- :mod:`~flixpy.dispersion.executors`: local worker processes or a Dask cluster behind one
  interface, with lost workers' cases run again;
- :mod:`~flixpy.dispersion.run`: the whole run, streamed to the results file
  (:mod:`flixpy.analysis.dispersion_results`).

The statistics and charts of a results file are analysis
(:mod:`flixpy.analysis.dispersion_stats`, :mod:`flixpy.analysis.dispersion_plots`); the
command is ``flixpy dispersions`` (:mod:`flixpy.cli_dispersions`).  See docs/dispersions.md.
"""

from .engine import Job, load_job, evaluate
from .executors import DaskExecutor, LocalExecutor
from .run import run

__all__ = ["Job", "load_job", "evaluate", "run", "LocalExecutor", "DaskExecutor"]
