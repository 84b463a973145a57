"""The draws of a dispersion run: each distribution's sample against scipy.stats' own
distribution (Kolmogorov-Smirnov) and its closed-form moments, the vertex enumeration
exactly, and every case's values from the stream the documentation names."""

import math

import numpy as np
import pytest
from scipy import stats

from flixpy import datasets as ds
from flixpy.dispersion.draws import CasePlan, Dispersed
from flixpy.errors import FlixpyError
from flixpy.parameters import Parameter

N = 8000


def line(i, dist, nominal=10.0, **kw):
    spec = ds.DispersedParameter(kind="flight vehicle", title=None, field=f"p{i}",
                                 distribution=dist, line=20 + i, **kw)
    par = Parameter(ds.FlightVehicle, "V", f"p{i}", ((("attr", f"p{i}"),),))
    return Dispersed(par, spec, nominal, i)


@pytest.fixture(scope="module")
def sample():
    lines = [line(0, "uniform", 10.0, low=-0.5, high=1.5),
             line(1, "uniform", 4.0, low=-0.2, high=0.1, relative=True),
             line(2, "normal", -139.0, sigma=0.3, truncation=3.0),
             line(3, "normal", 2.0, sigma=0.05, relative=True),
             line(4, "normal", 1.0, sigma=2.0, truncation=1.5)]
    plan = CasePlan.of(lines, seed=1234, n_draws=N)
    return plan, np.array([plan.values(k) for k in range(N)])


def ks(x, dist):
    return stats.kstest(x, dist.cdf).pvalue


def test_uniform(sample):
    _, v = sample
    d = v[:, 0] - 10.0
    assert d.min() >= -0.5 and d.max() <= 1.5
    assert ks(d, stats.uniform(-0.5, 2.0)) > 1e-3
    assert abs(d.mean() - 0.5) < 4 * (2.0 / math.sqrt(12)) / math.sqrt(N)
    r = v[:, 1] / 4.0 - 1.0                                # relative: nominal * (1 + delta)
    assert r.min() >= -0.2 and r.max() <= 0.1
    assert ks(r, stats.uniform(-0.2, 0.3)) > 1e-3


def test_truncated_normal(sample):
    _, v = sample
    for col, nominal, sigma, T in ((2, -139.0, 0.3, 3.0), (4, 1.0, 2.0, 1.5)):
        d = v[:, col] - nominal
        assert np.abs(d).max() <= T * sigma * (1 + 1e-12)
        assert np.abs(d).max() > 0.97 * T * sigma
        ref = stats.truncnorm(-T, T, scale=sigma)
        assert ks(d, ref) > 1e-3
        # closed form: var = sigma^2 (1 - 2 T phi(T) / (2 Phi(T) - 1))
        var = sigma ** 2 * (1 - 2 * T * stats.norm.pdf(T) / (2 * stats.norm.cdf(T) - 1))
        assert var == pytest.approx(ref.var(), rel=1e-12)
        assert abs(d.mean()) < 4 * math.sqrt(var / N)
        assert d.var() == pytest.approx(var, rel=4 * math.sqrt(2.0 / N))


def test_normal_relative_untruncated(sample):
    _, v = sample
    r = v[:, 3] / 2.0 - 1.0
    assert ks(r, stats.norm(0.0, 0.05)) > 1e-3
    assert np.abs(r).max() > 3 * 0.05                      # not truncated: the tails are there


def test_vertex_enumeration_is_exact():
    """3 vertex lines and a random one, 5 draws: 40 cases; each draw runs at the 8 corners
    (bit i of the corner: vertex line i high), the random value shared by a draw's corners."""
    lines = [line(0, "vertex", 10.0, low=-1.0, high=2.0),
             line(1, "uniform", 3.0, low=-1.0, high=1.0),
             line(2, "vertex", 5.0, low=-0.1, high=0.1, relative=True),
             line(3, "vertex", -2.0, low=-0.5, high=0.25)]
    plan = CasePlan.of(lines, seed=7, n_draws=5)
    assert (plan.corners, plan.n_cases) == (8, 40)
    v = np.array([plan.values(k) for k in range(40)])
    corners = set()
    for k in range(40):
        j, c = plan.split(k)
        assert (j, c) == (k // 8, k % 8)
        expect = (10.0 + (2.0 if c & 1 else -1.0), 5.0 * (1.1 if c & 2 else 0.9),
                  -2.0 + (0.25 if c & 4 else -0.5))
        assert (v[k, 0], v[k, 2], v[k, 3]) == expect
        corners.add((j, v[k, 0], v[k, 2], v[k, 3]))
    assert len(corners) == 40                                      # every corner of every draw
    for j in range(5):
        assert len(set(v[8 * j:8 * j + 8, 1])) == 1                # shared within a draw
    assert len(set(v[::8, 1])) == 5                                # and new in each draw
    only = CasePlan.of([lines[0], lines[2]], seed=0, n_draws=1)
    assert only.n_cases == 4
    assert sorted(tuple(only.values(k)) for k in range(4)) == sorted(
        (a, b) for a in (9.0, 12.0) for b in (4.5, 5.5))


def test_each_case_from_its_own_stream():
    """Case k's value of line p is the documented SeedSequence(seed, spawn_key=(k, p))'s
    first uniform, whatever other cases ran and in what order."""
    lines = [line(0, "uniform", 1.0, low=-1.0, high=3.0), line(5, "uniform", 0.0, low=0.0, high=1.0)]
    plan = CasePlan.of(lines, seed=2024, n_draws=100)
    forward = [plan.values(k) for k in range(100)]
    backward = [plan.values(k) for k in reversed(range(100))][::-1]
    np.testing.assert_array_equal(forward, backward)
    for k in (0, 1, 57, 99):
        u0 = np.random.default_rng(np.random.SeedSequence(2024, spawn_key=(k, 0))).random()
        u5 = np.random.default_rng(np.random.SeedSequence(2024, spawn_key=(k, 5))).random()
        assert plan.values(k)[0] == 1.0 + (-1.0 + 4.0 * u0)
        assert plan.values(k)[1] == 0.0 + u5
    other = CasePlan.of(lines, seed=2025, n_draws=100)
    assert not np.array_equal(other.values(3), plan.values(3))


def test_case_numbers_and_zero_nominals_are_checked():
    plan = CasePlan.of([line(0, "uniform", 1.0, low=-1, high=1)], seed=1, n_draws=3)
    with pytest.raises(FlixpyError, match="case 3: the run has cases 0 to 2"):
        plan.values(3)
    with pytest.raises(FlixpyError, match="relative"):
        CasePlan.of([line(0, "uniform", 0.0, low=-0.1, high=0.1, relative=True)], seed=1, n_draws=3)
