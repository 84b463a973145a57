"""Design to requirements: ``flixpy tune`` (docs/tuning.md).

The modules, bottom up:

* :mod:`~flixpy.tuning.filters`: filter shapes (low-pass, notch, lead-lag)
  read from and written to a block's coefficients;
* :mod:`~flixpy.tuning.params`: free parameters -- a tunable number of the
  datasets of an input file (wiring gains, filter parameters; found and set
  through :mod:`flixpy.parameters`), its bounds, and how a candidate design
  replaces them;
* :mod:`~flixpy.tuning.spec`: the tune file (TOML): free parameters, bounds,
  time-domain goals, search options;
* :mod:`~flixpy.tuning.goals`: slacks of every requirement item and the cost;
* :mod:`~flixpy.tuning.problem`: one condition -- a design in, its margins,
  slacks and cost out, through :class:`flixpy.runner.Rebuilder`;
* :mod:`~flixpy.tuning.optimize`: the bounded derivative-free search from
  several starts;
* :mod:`~flixpy.tuning.rewrite`: the tuned numbers written into the input
  text, nothing else changed;
* :mod:`~flixpy.tuning.tune`: tuning each condition in parallel processes, or
  one schedule shared by several against the worst of them.
"""

from .problem import Condition, Evaluation
from .spec import TuneSpec, load_tune
from .tune import TuneResult, tune_each, tune_shared, write_designs

__all__ = ["Condition", "Evaluation", "TuneSpec", "load_tune", "TuneResult", "tune_each",
           "tune_shared", "write_designs"]
