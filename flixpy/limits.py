"""What an input file may ask for: the largest system and the largest magnitude.

Both are checked where a value enters (the parser, or a program before it
allocates), so that a value no model can mean is refused at its line instead
of exhausting memory or overflowing later.  ``docs/input_format.md``
("Limits") gives the reasons for the numbers.

- :func:`max_signals`: the most inputs, states or outputs one system may
  have, and so the largest index, count or size (``Via Matrix +I<n>``, a
  wiring index, a block count) an input file may give.  Default
  :data:`DEFAULT_MAX_SIGNALS`; set the environment variable
  ``FLIXPY_MAX_SIGNALS`` to change it.
- :data:`MAX_MAGNITUDE`: the largest magnitude of a physical value or gain.
- :data:`MAX_TOML_BYTES`: the largest requirements or tune file.
"""

from __future__ import annotations

import os

from .errors import FlixpyError

__all__ = ["DEFAULT_MAX_SIGNALS", "MAX_SIGNALS_VARIABLE", "MAX_MAGNITUDE", "MAX_DIGITS", "MAX_LINE_LENGTH",
           "MAX_CASES", "MAX_FREQUENCIES", "MAX_TOML_BYTES", "MAX_TOML_DEPTH",
           "max_signals", "check_size"]

#: The default of :func:`max_signals`.  A dense n-by-n matrix of doubles takes
#: 8 n^2 bytes: 200 MB at 5000, and a program holds a few of them.  The
#: space-plane example's largest system has 91 states.
DEFAULT_MAX_SIGNALS = 5000

#: The environment variable that overrides :data:`DEFAULT_MAX_SIGNALS`.
MAX_SIGNALS_VARIABLE = "FLIXPY_MAX_SIGNALS"

#: The largest magnitude of a physical value (vehicle, modal data, actuator)
#: or a gain.  No quantity of a launch-vehicle model in slug, ft, s, lb comes
#: near it (the Earth's mass is 4.1e23 slug); the products of up to five
#: such values that the vehicle equations form (q-bar S c-bar^2 Cm_q) stay
#: below 1e150, so the model -- and its square, which the analysis forms --
#: stay finite.  What a division by a tiny value makes overflow, the programs
#: catch where they form it.
MAX_MAGNITUDE = 1e30

#: The longest line of an input file: fifty times the longest of the example
#: (about 200 characters), and short enough that reading a line stays cheap.
MAX_LINE_LENGTH = 10000

#: A whole number (count, index, order) has at most this many digits: more
#: is beyond any size limit, and Python refuses to convert more than 4300.
MAX_DIGITS = 18

#: The most cases one dispersion run may have (Monte Carlo draws times vertex
#: corners): ten million is some 8 days of the T82 example on two cores and
#: 30 million rows of the results file; the run lists its case numbers and
#: the results file sizes its tables by the count before the first case.
MAX_CASES = 10_000_000

#: The most points of a frequency grid (``--grid``, a dispersion file's
#: ``Frequency Points``, a tune file's ``grid_points``): 23 times the default
#: 44000; one response of the example's 91-state system on it takes minutes
#: and every loop holds a few arrays of it.
MAX_FREQUENCIES = 1_000_000


#: The largest TOML file (requirements, tune file): 4 MiB, some 1000 times the
#: example's (about 4 kB each); more is no file a person writes, and reading
#: stops there (``/dev/urandom`` or a file that grows never ends).
MAX_TOML_BYTES = 4 * 1024 * 1024

#: The deepest nesting of arrays and inline tables in a TOML file: the
#: example's files nest 2 deep; Python's TOML reader recurses once per level
#: and runs out of stack near 1000.
MAX_TOML_DEPTH = 100


def max_signals() -> int:
    """The most inputs, states or outputs one system may have
    (``FLIXPY_MAX_SIGNALS``, default :data:`DEFAULT_MAX_SIGNALS`)."""
    text = os.environ.get(MAX_SIGNALS_VARIABLE, "").strip()
    if not text:
        return DEFAULT_MAX_SIGNALS
    if not text.isascii() or not text.isdigit() or len(text) > MAX_DIGITS or int(text) < 1:
        raise FlixpyError(f"{MAX_SIGNALS_VARIABLE}={text[:40]!r}: expected a whole number >= 1")
    return int(text)


def check_size(n: int, what: str, line: int | None = None) -> int:
    """``n`` when it is at most :func:`max_signals`; else a :class:`FlixpyError`
    at ``line``: "``what`` ``n`` is beyond the limit ..." (``what`` e.g.
    ``"System Input"``)."""
    limit = max_signals()
    if n > limit:
        raise FlixpyError(f"{what} {n} is beyond the limit of {limit} inputs, states or "
                          f"outputs of one system (set {MAX_SIGNALS_VARIABLE} to allow more)",
                          line=line)
    return n
