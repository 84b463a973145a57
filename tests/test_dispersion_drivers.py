"""The drivers of the dispersion statistics: Spearman's rho with its p-value, and a driver
named only when significant after a Bonferroni correction over the parameters.

The p-values are checked against an independent computation (ranks, Pearson's correlation
of the ranks, Student's t with n - 2 degrees of freedom), and the rule on seeded synthetic
results files: a margin made of noise names no driver (at most the family-wise error rate
of the correction over many seeds), a margin that a parameter drives names it.
"""

import numpy as np
import pytest
from scipy import stats

from flixpy.analysis.dispersion_results import ResultsWriter, read_results
from flixpy.analysis.dispersion_stats import DRIVER_ALPHA, spearman, summarize, summary_text
from flixpy.dispersion.engine import MARGIN_COLUMNS, CaseResult

N_PARAMETERS = 24


def independent_spearman(x, y):
    """rho as Pearson's r of the (mid-)ranks, p two-sided from t = r sqrt((n-2)/(1-r^2))."""
    rx, ry = stats.rankdata(x), stats.rankdata(y)
    rx, ry = rx - rx.mean(), ry - ry.mean()
    r = float(rx @ ry / np.sqrt((rx @ rx) * (ry @ ry)))
    n = len(x)
    t = r * np.sqrt((n - 2) / (1.0 - r * r))
    return r, float(2.0 * stats.t.sf(abs(t), n - 2))


@pytest.mark.parametrize("n,seed", [(5, 1), (40, 2), (200, 3), (1705, 4)])
def test_rho_and_p_are_the_rank_correlation_and_its_t_test(n, seed):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4))
    X[:, 3] = np.round(X[:, 3])                       # ties
    y = 0.3 * X[:, 0] - 0.1 * X[:, 1] + rng.normal(size=n)
    names = [f"p{i}" for i in range(4)]
    rhos, ps = spearman(X, y, names)
    for i, name in enumerate(names):
        r, p = independent_spearman(X[:, i], y)
        assert rhos[name] == pytest.approx(r, abs=1e-12)
        assert ps[name] == pytest.approx(p, rel=1e-9, abs=1e-300)


def write_results(path, values, margin, names=None):
    """A results file of one loop: the cases' parameter values and one margin (PM)."""
    n, m = values.shape
    names = names or [f"flight vehicle 'V' x{i}" for i in range(m)]
    cols = [c[0] for c in MARGIN_COLUMNS]
    meta = dict(source="s.Inp", title="synthetic", input="i.Inp", system="Open-Loop System",
                closure=1, condition="", seed=0, n_draws=n, n_corners=1, n_cases=n,
                target_probability=0.99865, target_confidence=0.9, requirements="",
                requirements_text="", dispersion_text="", grid="default", flixpy_version="test")
    params = [dict(name=nm, nominal=0.0, distribution="uniform", relative=False, low=-1.0,
                   high=1.0, sigma=None, truncation=None, line=10 + i) for i, nm in enumerate(names)]
    import h5py

    def row(v, pm):
        t = np.full((1, len(cols)), np.nan)
        t[0, cols.index("pm_deg")] = pm
        return t

    with h5py.File(path, "w") as f:
        w = ResultsWriter(f, meta, params, ["Pitch"], cols, [c[1] for c in MARGIN_COLUMNS], [],
                          [[]], n)
        w.write(CaseResult(-1, np.zeros(m), row(None, 40.0), [{}]), -1, -1, nominal=True)
        for k in range(n):
            w.write(CaseResult(k, values[k], row(None, margin[k]), [{}]), k, 0)
        w.finish()
    return read_results(path)


def pm_stat(res):
    (ls,) = summarize(res)
    return next(s for s in ls.margins if s.name == "pm_deg")


def test_a_margin_of_noise_names_no_driver_and_a_driven_one_names_its_driver(tmp_path):
    rng = np.random.default_rng(20261222)
    n = 200
    X = rng.uniform(-1, 1, size=(n, N_PARAMETERS))
    noise = 40.0 + rng.normal(size=n)
    res = write_results(tmp_path / "noise.h5", X, noise)
    s = pm_stat(res)
    assert s.driver is None and s.rho is None and s.p_value is None
    top = s.strongest
    assert s.p_values[top] >= DRIVER_ALPHA / N_PARAMETERS
    # the noise's strongest correlation is what the old rule named
    assert abs(s.rhos[top]) == max(abs(r) for r in s.rhos.values()) > 0.1
    text = summary_text(res)
    short = "flight vehicle " + top.rsplit("'", 1)[1].strip()
    assert f"none (strongest {short}: rho {s.rhos[top]:+.2f}, p {s.p_values[top]:.2g})" in text
    assert f"p < 0.01/{N_PARAMETERS}" in text

    driven = noise + 2.0 * X[:, 7]                      # parameter 7 drives the margin
    s = pm_stat(write_results(tmp_path / "driven.h5", X, driven))
    r, p = independent_spearman(X[:, 7], driven)
    assert s.driver.endswith("x7") and s.rho == pytest.approx(r, abs=1e-12)
    assert s.p_value == pytest.approx(p, rel=1e-9) and p < 1e-20
    assert f"flight vehicle x7 (rho {r:+.2f}, p {p:.2g})" in summary_text(read_results(tmp_path / "driven.h5"))


def test_forty_cases_do_not_make_a_driver_of_a_chance_correlation():
    """The issue's case: 40 cases, 25 parameters, rho -0.42 (p about 0.007 before the
    correction) is not significant over 25 parameters; over many seeds of pure noise a
    driver is named in about DRIVER_ALPHA of them (the family-wise rate), where the rule
    without a test named one in every seed."""
    r, p = independent_spearman(*_with_rho(-0.42, 40))
    assert 0.001 < p < 0.01                                       # "significant" alone
    assert p > DRIVER_ALPHA / 25
    named = 0
    seeds = 400
    for seed in range(seeds):
        rng = np.random.default_rng(seed)
        X = rng.uniform(-1, 1, size=(40, 25))
        _, ps = spearman(X, rng.normal(size=40), [f"x{i}" for i in range(25)])
        named += min(ps.values()) < DRIVER_ALPHA / 25
    assert named <= 0.03 * seeds                 # binomial(400, <=0.01): P(> 12) < 1e-3


def _with_rho(rho, n):
    """Two samples of size n whose Spearman rho is ``rho`` to two decimals."""
    rng = np.random.default_rng(7)
    x = rng.normal(size=n)
    for _ in range(10000):
        y = rho * x + np.sqrt(1 - rho ** 2) * rng.normal(size=n)
        if round(stats.spearmanr(x, y).statistic, 2) == rho:
            return x, y
    raise AssertionError("no sample with that rho")
