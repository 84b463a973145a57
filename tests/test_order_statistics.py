"""Order statistics of a Monte Carlo verdict, against hand values and published tables.

- zero failures: N >= ln(1 - c) / ln p; 99.865 % at 90 % -> 1705 cases, 99.7 % at 90 % -> 767
  (docs, signoff practice);
- Wilks' sample sizes (Wilks 1941; the nuclear-safety "95/95" tables, e.g. Guba, Makai & Pal,
  Reliab. Eng. Syst. Safety 80 (2003)): one-sided 95 %/95 % with 0, 1, 2 failures allowed ->
  59, 93, 124 runs; 90 %/90 % -> 22, 38, 52;
- the Clopper-Pearson lower bound checked against a bisection on the binomial sum written
  out here with math.comb (an independent computation).
"""

import math

import numpy as np
import pytest

from flixpy.analysis.dispersion_stats import cases_needed, pass_probability_bound, tolerance_bound


def test_zero_failures_hand_values():
    assert cases_needed(0.99865, 0.90) == 1705
    assert cases_needed(0.997, 0.90) == 767
    for p, c in ((0.99865, 0.90), (0.997, 0.90), (0.99, 0.95), (0.9, 0.5)):
        assert cases_needed(p, c) == math.ceil(math.log(1 - c) / math.log(p))


@pytest.mark.parametrize("p,c,k,n", [
    (0.95, 0.95, 0, 59), (0.95, 0.95, 1, 93), (0.95, 0.95, 2, 124),
    (0.90, 0.90, 0, 22), (0.90, 0.90, 1, 38), (0.90, 0.90, 2, 52),
])
def test_wilks_tables(p, c, k, n):
    assert cases_needed(p, c, k) == n


def binomial_tail(n, k, q):
    """P(X <= k), X ~ Binomial(n, q), summed term by term."""
    return sum(math.comb(n, i) * q ** i * (1 - q) ** (n - i) for i in range(k + 1))


def lower_bound_by_bisection(n, k, c):
    """The smallest p with P(at most k failures | failure probability 1 - p) >= 1 - c."""
    lo, hi = 0.0, 1.0
    for _ in range(200):
        mid = (lo + hi) / 2
        if binomial_tail(n, k, 1 - mid) >= 1 - c:
            hi = mid
        else:
            lo = mid
    return hi


@pytest.mark.parametrize("n,k,c", [(1705, 0, 0.9), (1705, 1, 0.9), (1705, 3, 0.95), (100, 2, 0.9),
                                   (59, 0, 0.95), (40, 5, 0.5)])
def test_clopper_pearson_bound(n, k, c):
    assert pass_probability_bound(n, k, c) == pytest.approx(lower_bound_by_bisection(n, k, c),
                                                            rel=1e-9)


def test_zero_failure_bound_is_closed_form():
    assert pass_probability_bound(1705, 0, 0.9) == pytest.approx(0.1 ** (1 / 1705), rel=1e-13)
    assert pass_probability_bound(1705, 0, 0.9) >= 0.99865 > pass_probability_bound(1704, 0, 0.9)
    assert pass_probability_bound(10, 10, 0.9) == 0.0


def test_tolerance_bound():
    """The minimum of 59 samples bounds the 5 % quantile at 95 % (Wilks); with 93 samples
    the 2nd smallest does; 58 samples are too few.  Larger-is-worse takes the largest."""
    rng = np.random.default_rng(0)
    x = rng.normal(size=93)
    assert tolerance_bound(x[:59], 0.95, 0.95) == (float(x[:59].min()), 1)
    assert tolerance_bound(x, 0.95, 0.95) == (float(np.sort(x)[1]), 2)
    assert tolerance_bound(x[:58], 0.95, 0.95) is None
    assert tolerance_bound(x, 0.95, 0.95, worse=+1) == (float(np.sort(x)[-2]), 2)
    assert tolerance_bound(x, 0.95, 0.95, worse=0)[0] == float(np.sort(np.abs(x))[1])
