"""What a dispersion run shows: pass fractions, order statistics, worst cases, drivers.

Order statistics (Hanson & Beard, J. Spacecraft & Rockets 49(1), 2012;
Wilks 1941): in ``N`` independent cases with ``k`` failures, the
probability ``p`` that a case passes is at least the one-sided
Clopper-Pearson bound

    p_low = B^-1(1 - c; N - k, k + 1)      (zero failures: (1 - c)^(1/N))

with confidence ``c`` (``B^-1`` the inverse regularized incomplete beta
function), and showing ``p`` at confidence ``c`` with at most ``k``
failures needs the smallest ``N`` with ``P(X <= k) <= 1 - c`` for ``X ~
Binomial(N, 1 - p)`` -- ``N >= ln(1 - c) / ln p`` with no failure
(99.865 % at 90 %: 1705 cases).  The same statistics make the ``r``-th
smallest of ``N`` sampled margins a lower bound, at confidence ``c``, on the
margin that a fraction ``p`` of the cases exceeds (a tolerance bound).

The unit of the statistics is the Monte Carlo draw: with vertex parameters a
draw passes when it passes at every corner.  A case that failed to build or
analyse counts as a failure of every requirement.

A margin's driver is the parameter of largest ``|rho|`` (Spearman's rank
correlation over the cases) only when that rho is significant: two-sided
p-value below :data:`DRIVER_ALPHA` divided by the number of parameters (a
Bonferroni correction), so that noise is named in at most 1 % of the runs.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np
from scipy import stats as sps

from .dispersion_results import Results

__all__ = ["cases_needed", "pass_probability_bound", "tolerance_bound", "RequirementStat",
           "MarginStat", "LoopStats", "summarize", "summary_text", "spearman", "WORSE",
           "DRIVER_ALPHA"]

#: Which way a margin column gets worse: -1 smaller is worse, +1 larger is
#: worse (a gain-reduction margin closer to 0 dB, a larger real part),
#: 0 smaller magnitude is worse (phase margin).
WORSE = {"gm_increase_db": -1, "gm_reduction_db": +1, "pm_deg": 0, "delay_margin_s": -1,
         "disk_alpha": -1, "vector_margin": -1, "closed_loop_max_real": +1}
#: The margins the summary reports, with their names for people.
REPORTED = {"gm_increase_db": "GM increase (dB)", "gm_reduction_db": "GM reduction (dB)",
            "pm_deg": "PM (deg)", "delay_margin_s": "delay margin (s)",
            "disk_alpha": "disk margin alpha", "closed_loop_max_real": "closed-loop max Re (1/s)"}
#: A parameter is named a margin's driver only when its Spearman rank correlation with the
#: margin is significant at this level after a Bonferroni correction over the run's
#: parameters: two-sided p-value < DRIVER_ALPHA / (number of parameters).
DRIVER_ALPHA = 0.01


def cases_needed(p: float, c: float, failures: int = 0) -> int:
    """Smallest number of cases showing pass probability ``p`` at confidence
    ``c`` when ``failures`` of them fail (module docstring)."""
    if not (0 < p < 1 and 0 < c < 1) or failures < 0:
        raise ValueError("need 0 < p < 1, 0 < c < 1 and failures >= 0")

    def enough(n):
        return sps.binom.cdf(failures, n, 1.0 - p) <= 1.0 - c

    lo = failures + 1
    if enough(lo):
        return lo
    hi = 2 * lo
    while not enough(hi):
        lo, hi = hi, 2 * hi
    while hi - lo > 1:                       # enough(hi), not enough(lo)
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if enough(mid) else (mid, hi)
    return hi


def pass_probability_bound(n: int, failures: int, c: float) -> float:
    """One-sided lower confidence bound (confidence ``c``) on the pass
    probability after ``failures`` failures in ``n`` cases (Clopper-Pearson)."""
    if n <= 0 or failures >= n:
        return 0.0
    return float(sps.beta.ppf(1.0 - c, n - failures, failures + 1))


def tolerance_bound(values, p: float, c: float, worse: int = -1):
    """A value that a fraction ``p`` of all cases is no worse than, at
    confidence ``c``: the ``r``-th worst of the sampled ``values`` with the
    largest ``r`` for which ``P(at least r of N samples are worse than the
    (1 - p) quantile) >= c``.  ``worse`` as in :data:`WORSE`.  Returns
    ``(value, r)``, or None when there are too few samples (fewer than
    :func:`cases_needed` ``(p, c)``)."""
    v = np.asarray(values, float)
    v = v[np.isfinite(v)] if worse != 0 else np.abs(v[np.isfinite(v)])
    n = v.size
    if n == 0:
        return None
    # P(X >= r), X ~ Binomial(n, 1 - p): samples beyond the quantile
    r = 0
    while r + 1 <= n and sps.binom.sf(r, n, 1.0 - p) >= c:
        r += 1
    if r == 0:
        return None
    order = np.sort(v) if worse <= 0 else np.sort(v)[::-1]
    return float(order[r - 1]), r


@dataclass
class RequirementStat:
    """One requirement on one loop over the draws of a run."""

    key: str
    text: str
    draws: int
    failures: int
    p_low: float                   # lower bound of the pass probability at the confidence
    meets_target: bool
    failing_cases: list = field(default_factory=list)     # case numbers, worst first

    @property
    def fraction(self) -> float:
        return (self.draws - self.failures) / self.draws if self.draws else math.nan


@dataclass
class MarginStat:
    """One margin column on one loop."""

    name: str
    nominal: float
    minimum: float
    median: float
    maximum: float
    worst: float
    worst_case: int | None
    bound: tuple | None            # tolerance_bound at the target, or None
    driver: str | None             # the parameter with the largest |Spearman rho|, if significant
    rho: float | None              # its rho and two-sided p-value (None: no driver)
    p_value: float | None = None
    rhos: dict = field(default_factory=dict)       # parameter -> Spearman rho
    p_values: dict = field(default_factory=dict)   # parameter -> two-sided p-value of its rho
    alpha: float = DRIVER_ALPHA    # the Bonferroni-corrected level a driver's p-value is below

    @property
    def strongest(self) -> str | None:
        """The parameter with the largest |rho|, significant or not (None: no rho)."""
        return max(self.rhos, key=lambda k: abs(self.rhos[k])) if self.rhos else None


@dataclass
class LoopStats:
    loop: int
    name: str
    requirements: list
    margins: list
    all_failures: int = 0          # draws failing any requirement of the loop
    all_p_low: float = 0.0


def _draw_failures(res: Results, rows, col) -> tuple[int, int, list]:
    """(draws, failing draws, failing case numbers) for one loop's rows and
    one requirement column (None: any requirement)."""
    passed = res.passed[rows] if col is None else res.passed[rows, col:col + 1]
    fail_row = np.any(passed == 0, axis=1) | res.failed[rows]
    draws = res.draw[rows]
    failing = np.unique(draws[fail_row])
    return np.unique(draws).size, failing.size, [int(k) for k in res.case[rows][fail_row]]


def summarize(res: Results) -> list[LoopStats]:
    """Per loop: every requirement's statistics and every reported margin's."""
    p, c = float(res.meta["target_probability"]), float(res.meta["target_confidence"])
    out = []
    for i, name in enumerate(res.loops):
        rows = res.rows(i)
        reqs = []
        for j, key in enumerate(res.check_keys):
            if not np.any(res.passed[rows, j] >= 0) and not res.failed[rows].any():
                continue
            text = res.check_text[i][j]
            if not text:
                continue
            n, f, cases = _draw_failures(res, rows, j)
            slack = _slack(res, rows, j)
            order = sorted(cases, key=lambda k: slack.get(k, 0.0))
            plow = pass_probability_bound(n, f, c)
            reqs.append(RequirementStat(key, text, n, f, plow, plow >= p, order))
        ls = LoopStats(i + 1, name, reqs, [])
        if res.check_keys:
            n, f, _ = _draw_failures(res, rows, None)
            ls.all_failures, ls.all_p_low = f, pass_probability_bound(n, f, c)
        nominal_rows = np.flatnonzero(res.nominal["loop"] == i)
        for col, label in REPORTED.items():
            if col not in res.margin_names:
                continue
            j = res.margin_names.index(col)
            v = res.margins[rows, j]
            ok = np.isfinite(v)
            if not ok.any():
                continue
            w = WORSE[col]
            key = v if w < 0 else (-v if w > 0 else np.abs(v))
            key = np.where(ok, key, np.inf)
            at = int(np.argmin(key))
            rhos, pvals = spearman(res.values[rows][ok], v[ok], res.parameters)
            alpha = DRIVER_ALPHA / max(len(res.parameters), 1)
            top = max(rhos, key=lambda k: abs(rhos[k])) if rhos else None
            drv = top if top is not None and pvals[top] < alpha else None
            nom = res.nominal["margins"][nominal_rows, j]
            ls.margins.append(MarginStat(
                col, float(nom[0]) if nom.size else math.nan, float(np.nanmin(v)),
                float(np.nanmedian(v)), float(np.nanmax(v)), float(v[at]), int(res.case[rows][at]),
                tolerance_bound(v, p, c, w), drv, rhos[drv] if drv else None,
                pvals[drv] if drv else None, rhos, pvals, alpha))
        out.append(ls)
    return out


def _slack(res, rows, j) -> dict:
    """Case -> how far its worst value is from the limit (smaller: worse), for ordering."""
    v, lim = res.check_value[rows, j], res.check_limit[rows, j]
    out = {}
    for k, a, b, failed in zip(res.case[rows], v, lim, res.failed[rows]):
        out[int(k)] = -math.inf if failed else (-abs(a - b) if np.isfinite(a - b) else 0.0)
    return out


def spearman(X, y, names) -> tuple[dict, dict]:
    """Spearman's rank correlation of ``y`` with every column of ``X`` and its two-sided
    p-value (:func:`scipy.stats.spearmanr`: the t-approximation, ``t = rho sqrt((n - 2) /
    (1 - rho^2))`` with ``n - 2`` degrees of freedom).  Returns ``(rho, p)``, dicts keyed by
    ``names``; a constant column (or ``y``, or fewer than 3 samples) has neither."""
    rhos, ps = {}, {}
    if y.size < 3 or np.ptp(y) == 0:
        return rhos, ps
    for i, name in enumerate(names):
        x = X[:, i]
        if np.ptp(x) == 0:
            continue
        r = sps.spearmanr(x, y)
        if np.isfinite(r.statistic):
            rhos[name] = float(r.statistic)
            ps[name] = (float(r.pvalue) if np.isfinite(r.pvalue)
                        else 0.0 if abs(r.statistic) == 1.0 else 1.0)
    return rhos, ps


def _pct(x) -> str:
    return "-" if not math.isfinite(x) else f"{100.0 * x:.3f} %"


def _short(name: str) -> str:
    """A parameter's label without the dataset title: ``flight vehicle Xcg``."""
    if "'" in name:
        head, _, rest = name.partition("'")
        _, _, field_ = rest.partition("'")
        return f"{head.strip()} {field_.strip()}"
    return name


def summary_text(res: Results, loop_stats: list[LoopStats] | None = None, worst: int = 3) -> str:
    """The statistics for people (``flixpy dispersions`` prints this): per loop, each
    requirement's pass count and the pass probability it shows at the confidence, each
    margin's spread, bound and driver, and the worst cases with the parameters that were
    farthest out in them."""
    st = summarize(res) if loop_stats is None else loop_stats
    m = res.meta
    p, c = float(m["target_probability"]), float(m["target_confidence"])
    nl = max(len(res.loops), 1)
    done = int(res.done.sum() // nl)
    failed = int(res.failed[res.done].sum() // nl)
    draws = int(np.unique(res.draw[res.done]).size)
    need = cases_needed(p, c)
    conf = f"{100 * c:g} %"
    out = [f"Dispersion analysis '{m['title']}': {m['system']}",
           f"  {done} cases ({draws} draws x {m['n_corners']} vertex corners), seed {m['seed']}, "
           f"{failed} failed to build or analyse",
           f"  target: {100 * p:g} % of cases at {conf} confidence (needs {need} draws "
           f"without a failure; this run has {draws})"]
    grid = str(m.get("grid", "default"))
    if grid != "default":
        out.append(f"  margins on a {grid}-point grid: {m.get('grid_check', '')}")
    if failed:
        msgs: dict = {}                  # the messages alike but for their numbers, together
        for r in np.flatnonzero(res.failed & res.done & (res.loop == 0)):
            key = re.sub(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?", "#", res.error[r])
            msgs.setdefault(key, []).append((int(res.case[r]), res.error[r]))
        for items in msgs.values():
            ks = [k for k, _ in items]
            out.append(f"  failed: {len(ks)} cases ({', '.join(map(str, ks[:5]))}"
                       f"{', ...' if len(ks) > 5 else ''}), e.g. case {ks[0]}: {items[0][1]}")
    if "closed_loop_max_real" in res.margin_names and "closed_loop_max_real_rad_s" in res.margin_names:
        first = res.done & (res.loop == 0)
        re_, w = res.margin("closed_loop_max_real")[first], res.margin("closed_loop_max_real_rad_s")[first]
        unstable = np.isfinite(re_) & (re_ >= 0)
        if unstable.any():
            wu = w[unstable]
            bands = [("below 1 rad/s", wu < 1), ("1 to 10 rad/s", (wu >= 1) & (wu < 10)),
                     ("10 rad/s and above", wu >= 10)]
            out.append(f"  closed loop not stable in {int(unstable.sum())} cases; its least stable "
                       "mode at " + ", ".join(f"{name}: {int(m.sum())}" for name, m in bands))
    if not res.check_keys:
        out.append("  no requirements file: margins only")
    for ls in st:
        out.append("")
        out.append(f"Loop {ls.loop}: {ls.name}")
        for r in ls.requirements:
            shown = "SHOWN" if r.meets_target else "not shown"
            cases = (f"; worst cases {', '.join(map(str, r.failing_cases[:worst]))}"
                     if r.failing_cases else "")
            out.append(f"  {'PASS' if r.failures == 0 else 'FAIL'} {r.draws - r.failures:>5d}/{r.draws:<5d} "
                       f"p >= {_pct(r.p_low):>10s} at {conf}: {shown}  {r.text}{cases}")
        if ls.requirements:
            verdict = "SHOWN" if ls.all_p_low >= p else "NOT SHOWN"
            out.append(f"  all requirements: {ls.all_failures} failing draws, pass probability >= "
                       f"{_pct(ls.all_p_low)} at {conf}: {100 * p:g} % {verdict}")
        if ls.margins:
            out.append(f"  {'margin':<26s} {'nominal':>9s} {'min':>9s} {'median':>9s} {'max':>9s}"
                       f"  {f'bound {100 * p:g} %/{conf}':>22s}  driven most by (Spearman rho, p)")
        for s_ in ls.margins:
            bound = f"{s_.bound[0]:.4g} ({_ordinal(s_.bound[1])} worst)" if s_.bound else "-"
            drv = _driver_text(s_)
            out.append(f"  {REPORTED[s_.name]:<26s} {s_.nominal:9.4g} {s_.minimum:9.4g} "
                       f"{s_.median:9.4g} {s_.maximum:9.4g}  {bound:>22s}  {drv}")
        for k, why in _worst_cases(ls, worst):
            out.append(f"  case {k} ({why}): {_values_text(res, k)}")
    if any(ls.margins for ls in st):
        n_par = len(res.parameters)
        out.append("")
        out.append(f"A driver is named when its rank correlation is significant: two-sided p < "
                   f"{DRIVER_ALPHA:g}/{n_par} = {DRIVER_ALPHA / max(n_par, 1):.2g} (Bonferroni over "
                   f"the {n_par} parameters); 'none' shows the strongest rho, not significant.")
    return "\n".join(out)


def _p_text(x: float) -> str:
    return "p < 1e-300" if x < 1e-300 else f"p {x:.2g}"     # 0: |rho| = 1 (t infinite)


def _driver_text(s: MarginStat) -> str:
    """The driver column: ``Xcg (rho +0.61, p 2e-12)``, or the strongest rho marked as not
    significant, or ``-`` (no rho at all)."""
    if s.driver:
        return f"{_short(s.driver)} (rho {s.rho:+.2f}, {_p_text(s.p_value)})"
    top = s.strongest
    if top is None:
        return "-"
    return f"none (strongest {_short(top)}: rho {s.rhos[top]:+.2f}, {_p_text(s.p_values[top])})"


def _worst_cases(ls: LoopStats, n: int) -> list:
    """(case, why) of the cases to show: those failing the most requirements, else the
    case of the smallest phase margin and of the smallest gain-increase margin."""
    count: dict = {}
    for r in ls.requirements:
        for k in r.failing_cases:
            count[k] = count.get(k, 0) + 1
    if count:
        ks = sorted(count, key=lambda k: (-count[k], k))[:n]
        return [(k, f"fails {count[k]} requirement{'s' if count[k] > 1 else ''}") for k in ks]
    out = []
    for s_ in ls.margins:
        if s_.name in ("pm_deg", "gm_increase_db") and s_.worst_case is not None \
                and s_.worst_case not in [k for k, _ in out]:
            out.append((s_.worst_case, f"worst {REPORTED[s_.name]} {s_.worst:.4g}"))
    return out


def _ordinal(r: int) -> str:
    return {1: "1st", 2: "2nd", 3: "3rd"}.get(r, f"{r}th")


def _values_text(res: Results, k: int, top: int = 4) -> str:
    """The parameters farthest out in case ``k`` (delta over its spread), at most ``top``."""
    rows = np.flatnonzero(res.case == k)
    if not rows.size:
        return "-"
    v = res.values[rows[0]]
    spread = _spreads(res)
    score = []
    for i, (x, nom) in enumerate(zip(v, res.nominal_values)):
        rel = res.relative[i]
        d = (x / nom - 1.0) if rel and nom != 0 else x - nom
        score.append(abs(d) / spread[i] if spread[i] > 0 else 0.0)
    order = sorted(range(len(v)), key=lambda i: -score[i])[:top]
    parts = [f"{_short(res.parameters[i])} = {v[i]:.5g} ({_delta(v[i], res.nominal_values[i])})"
             for i in order]
    more = len(v) - len(order)
    return ", ".join(parts) + (f", and {more} more" if more > 0 else "")


def _spreads(res: Results) -> list:
    out = []
    for i, dist in enumerate(res.distributions):
        if dist == "normal":
            out.append(float(res.sigma[i]))
        else:
            out.append(float(res.high[i] - res.low[i]) / 2.0)
    return out


def _delta(x, nom) -> str:
    if nom != 0:
        return f"{100.0 * (x / nom - 1.0):+.1f} %"
    return f"{x - nom:+.4g}"
