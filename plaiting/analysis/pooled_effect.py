"""One effect measured at several seeds, each with its own time noise, pooled into one.

A variant sweep gives, at each seed i, a paired difference d_i (setting - baseline) with a
variance v_i from the two runs' block standard errors (their time noise) and the degrees of
freedom of those SEs (blocks - 1 of each run). Over k seeds:

- **Fixed effect**: the inverse-variance mean sum(w d) / sum(w), w = 1 / v, with Cochran's
  Q = sum(w (d - mean)^2) against chi2 on k - 1 degrees of freedom: do the seeds differ by
  more than their time noise allows?
- **Random effects** (DerSimonian-Laird): the seed-to-seed variance of the effect itself,
  tau^2 = max(0, (Q - (k - 1)) / (sum w - sum w^2 / sum w)), added to every v_i; the mean
  weights by 1 / (v_i + tau^2) and its SE is 1 / sqrt(sum of those weights). This is the
  estimate reported: where the seeds agree within their noise (tau^2 = 0) it is the fixed
  effect; where they disagree it widens towards the spread over seeds.
- The 95 % interval is the mean +- t975(dof) SE. Where tau^2 = 0 the noise is the block SEs',
  dof = the sum of their degrees of freedom (few blocks per run give a wide t); where
  tau^2 > 0 the spread over seeds is the noise and dof = k - 1 (as the t over seeds).

Coverage of the 95 % interval, simulated (1 000 draws each, per-seed time noise 0.3-1 with
its variance estimated on 10 degrees of freedom, a true seed-to-seed spread tau of the
effect): at tau = 0, 0.95-0.96 for 1, 2, 3 and 8 seeds; at tau = 0.3 (about half the time
noise), 0.92-0.94; at tau = 1 (larger than the time noise), 0.71 / 0.86 / 0.91 / 0.94 for 1 /
2 / 3 / 8 seeds. One seed cannot see a seed-to-seed spread, and two see it poorly: there the
t over seeds is the check.

It rests on the block SEs being the noise of the difference (the tilt's SE ladder over block
lengths checks their length, docs/tilt_estimator.md) and on the seeds being independent.
Forks of one state are not quite that: over the minute after the fork they share a slow
trajectory (:mod:`plaiting.analysis.shared_trajectory`), which each run's block SE counts but
a difference over the same window cancels. So on forks this interval is conservative, and the
spread among runs about setting + seed (``shared_trajectory.among_runs``) is the sharper
noise once there are enough runs. The model-free check beside it is the t interval of the
d_i over seeds (:func:`plaiting.analysis.tilt_stats.mean_ci`), which needs many seeds to be
narrow.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.analysis.tilt_companions import Z975
from plaiting.analysis.tilt_stats import t975


def pooled_effect(d, var, dof) -> dict:
    """Pool per-seed effects (module docstring).

    d, var, dof: (k,) sequences: the effect at each seed, its variance (> 0) and the degrees
    of freedom of that variance. Seeds with a missing or non-positive variance are left out.
    Returns n (seeds used), mean, se, ci_low, ci_high, dof, tau (sqrt of tau^2, the effect's
    own seed-to-seed spread), q and p_heterogeneity (None for one seed), fixed_mean and
    se_per_seed (se * sqrt(n): the SE one seed adds, for sizing a sweep); None where
    nothing is measured.
    """
    from scipy import stats

    rows = [(float(a), float(b), float(c)) for a, b, c in zip(d, var, dof, strict=True)
            if a is not None and b is not None and c is not None
            and math.isfinite(a) and math.isfinite(b) and b > 0]
    out = {"n": len(rows), "mean": None, "se": None, "ci_low": None, "ci_high": None,
           "dof": None, "tau": None, "q": None, "p_heterogeneity": None, "fixed_mean": None,
           "se_per_seed": None}
    if not rows:
        return out
    x, v, f = (np.array(c) for c in zip(*rows, strict=True))
    k = len(x)
    w = 1.0 / v
    fixed = float(np.sum(w * x) / np.sum(w))
    tau2 = 0.0
    if k > 1:
        q = float(np.sum(w * (x - fixed) ** 2))
        c = float(np.sum(w) - np.sum(w ** 2) / np.sum(w))
        tau2 = max(0.0, (q - (k - 1)) / c) if c > 0 else 0.0
        out.update(q=q, p_heterogeneity=float(stats.chi2.sf(q, k - 1)))
    ws = 1.0 / (v + tau2)
    mean = float(np.sum(ws * x) / np.sum(ws))
    se = 1.0 / math.sqrt(float(np.sum(ws)))
    df = int(k - 1) if tau2 > 0 else int(round(float(np.sum(f))))
    h = t975(df) * se if df >= 1 else math.nan
    out.update(mean=mean, se=se, dof=df, tau=math.sqrt(tau2), fixed_mean=fixed,
               se_per_seed=se * math.sqrt(k))
    if math.isfinite(h):
        out.update(ci_low=mean - h, ci_high=mean + h)
    return out


def seeds_for(se_per_seed: float | None, half_width: float, have: int = 1) -> int | None:
    """Seeds a 95 % half-width of ``half_width`` needs at ``se_per_seed`` (normal quantile;
    at least ``have``); None when unknown."""
    if se_per_seed is None or not se_per_seed > 0 or not half_width > 0:
        return None
    return max(int(have), math.ceil((Z975 * se_per_seed / half_width) ** 2))
