"""Tilt statistics of one run and over seeds: the numbers behind the sweep report.

Per run (:func:`tilt_stats`), from the bed-tilt series (deg per frame, NaN where no outlet
bed is measured): mean tilt (signed; + when the outer-wall side is higher), mean |tilt|,
within-run spread (std), largest |tilt|, the fraction of measured frames with
|tilt| > threshold (frames are equally spaced, so this is the fraction of time), and the sim
time of the first exceedance (None when the tilt never exceeds it: a censored time).

The frames of one run are correlated (the bed's surface renews over a second or two), so the
standard error of its mean tilt is taken from block means (:func:`block_mean_se`): the
measured frames are cut into blocks of ``block_s`` seconds (5 s by default, more than twice
the 2 s beyond which the per-frame tilt of a steady bed is uncorrelated), each block is
averaged, and the standard error is the std of the block means over the square root of their
number, with a 95 % interval from Student's t on n_blocks - 1 degrees of freedom. The mean is
*beyond the noise* when that interval, widened by the estimator's bias on a level bed
(``level_bias_deg`` +- ``level_bias_se_deg``, measured on beds of known tilt:
docs/tilt_estimator.md), excludes zero: then the sign of the mean tilt is measured, not noise.

Over seeds (:func:`mean_ci`): mean, std and a 95 % confidence interval of the mean from the
t-distribution (n - 1 degrees of freedom; no interval for n < 2). Which parameter moves tilt
most (:func:`effects`): for each parameter the range (max - min) of the per-value means of
a statistic, pooled over the other parameters' values.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

DEFAULT_THRESHOLD_DEG = 5.0
DEFAULT_BLOCK_S = 5.0
STAT_LABELS = {
    "abs_mean_deg": "mean |tilt| (deg)",
    "mean_deg": "mean tilt (deg)",
    "std_deg": "within-run std of tilt (deg)",
    "frac_beyond": "fraction of time |tilt| > threshold",
    "first_exceed_s": "time to first exceedance (s)",
    "n_frames": "frames with an outlet bed",
}


def t975(df: int) -> float:
    """Two-sided 95 % quantile of Student's t with ``df`` degrees of freedom (scipy)."""
    if df < 1:
        return math.nan
    from scipy.stats import t

    return float(t.ppf(0.975, df))


def float_array(x) -> np.ndarray:
    """A list with None for missing values as a float array (NaN where missing)."""
    return np.array([math.nan if v is None else float(v) for v in x], dtype=np.float64)


def block_mean_se(t_s, v, block_s: float = DEFAULT_BLOCK_S) -> dict:
    """Standard error of the mean of a correlated series from block means.

    t_s, v: (F,) arrays (NaN where unmeasured). Blocks of ``block_s`` seconds from the first
    finite sample; a block counts when at least half its frames are measured (the frame
    interval is the median spacing of the measured frames). Returns n_blocks, block_s,
    block_t_s (the counted blocks' centre times),
    se (std of the block means / sqrt(n_blocks); None for fewer than 2 blocks), ci_low,
    ci_high (mean of the block means +- t975(n_blocks - 1) se) and block_means.
    """
    t, x = float_array(t_s), float_array(v)
    n = min(len(t), len(x))
    t, x = t[:n], x[:n]
    ok = np.isfinite(t) & np.isfinite(x)
    out = {"n_blocks": 0, "block_s": float(block_s), "se": None, "ci_low": None,
           "ci_high": None, "block_means": [], "block_t_s": []}
    if ok.sum() < 2 or not block_s > 0:
        return out
    tt, xx = t[ok], x[ok]
    dt = float(np.median(np.diff(tt))) if len(tt) > 1 else block_s
    per_block = max(1.0, block_s / dt) if dt > 0 else 1.0
    k = np.floor((tt - tt[0]) / block_s + 1e-9).astype(np.int64)
    kept = [b for b in np.unique(k) if np.count_nonzero(k == b) >= 0.5 * per_block]
    means = [float(xx[k == b].mean()) for b in kept]
    out["n_blocks"] = len(means)
    out["block_means"] = means
    out["block_t_s"] = [float(tt[0] + block_s * (b + 0.5)) for b in kept]
    if len(means) >= 2:
        m = float(np.mean(means))
        se = float(np.std(means, ddof=1) / math.sqrt(len(means)))
        h = t975(len(means) - 1) * se
        out.update(se=se, ci_low=m - h, ci_high=m + h)
    return out


def beyond_noise(mean_deg, se_deg, n_blocks: int, level_bias_deg: float = 0.0,
                 level_bias_se_deg: float = 0.0):
    """Whether a run's mean tilt is outside its noise: 1.0 when the 95 % interval of the mean,
    corrected by the estimator's bias on a level bed and widened by that bias's own standard
    error, excludes zero; 0.0 when it does not; None without a standard error."""
    if mean_deg is None or se_deg is None or n_blocks < 2:
        return None
    se = math.hypot(se_deg, level_bias_se_deg)
    return 1.0 if abs(mean_deg - level_bias_deg) > t975(n_blocks - 1) * se else 0.0


def tilt_stats(t_s, deg, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
               block_s: float = DEFAULT_BLOCK_S, level_bias_deg: float = 0.0,
               level_bias_se_deg: float = 0.0) -> dict:
    """Tilt statistics of one run; ``t_s``, ``deg`` (F,) with None / NaN where unmeasured.

    Every value is a float or None (None: no frame with a bed, or never exceeded). Beside
    the statistics above: se_block_deg, n_blocks, block_s, mean_ci_low / mean_ci_high (95 %,
    from block means), beyond_noise (see :func:`beyond_noise`; the level-bed bias of the
    estimator that made ``deg`` is the caller's to hand in), lag1 (the correlation of
    consecutive measured frames) and block_std_2s_deg (the std of 2 s means: the spread a
    2 s time window leaves).
    """
    t, d = float_array(t_s), float_array(deg)
    n = min(len(t), len(d))
    t, d = t[:n], d[:n]
    ok = np.isfinite(d) & np.isfinite(t)
    out = {"threshold_deg": float(threshold_deg), "n_frames": float(ok.sum()),
           "bed_from_s": None, "mean_deg": None, "abs_mean_deg": None, "std_deg": None,
           "abs_max_deg": None, "frac_beyond": None, "first_exceed_s": None,
           "exceeded": None, "se_block_deg": None, "n_blocks": 0.0, "block_s": float(block_s),
           "mean_ci_low": None, "mean_ci_high": None, "beyond_noise": None, "lag1": None,
           "block_std_2s_deg": None}
    if not ok.any():
        return out
    tb, db = t[ok], d[ok]
    beyond = np.abs(db) > threshold_deg
    out.update(
        bed_from_s=float(tb[0]),
        mean_deg=float(db.mean()),
        abs_mean_deg=float(np.abs(db).mean()),
        std_deg=float(db.std(ddof=1)) if len(db) > 1 else None,
        abs_max_deg=float(np.abs(db).max()),
        frac_beyond=float(beyond.mean()),
        first_exceed_s=float(tb[np.argmax(beyond)]) if beyond.any() else None,
        exceeded=1.0 if beyond.any() else 0.0,
    )
    b = block_mean_se(t, d, block_s)
    if b["se"] is not None:
        # the interval is centred on the mean of the frames (equal to the block means' mean
        # when every block is full)
        h = t975(b["n_blocks"] - 1) * b["se"]
        out.update(se_block_deg=b["se"], mean_ci_low=out["mean_deg"] - h,
                   mean_ci_high=out["mean_deg"] + h)
    out["n_blocks"] = float(b["n_blocks"])
    if len(db) > 2 and db.std() > 0:
        x = db - db.mean()
        out["lag1"] = float(np.sum(x[:-1] * x[1:]) / np.sum(x * x))
    w2 = block_mean_se(t, d, 2.0)["block_means"]
    if len(w2) > 1:
        out["block_std_2s_deg"] = float(np.std(w2, ddof=1))
    out["beyond_noise"] = beyond_noise(out["mean_deg"], out["se_block_deg"], b["n_blocks"],
                                       level_bias_deg, level_bias_se_deg)
    return out


def rows_regression(rows, xk: str, yk: str) -> dict:
    """One figure of a set of runs against another, one point a run: ``rows`` dicts holding
    ``xk`` and ``yk`` (None where a run lacks one). Returns n, Pearson r, p (its t test on
    n - 2 dof), the least-squares slope and its SE; None for all but n with fewer than
    three points or a side that does not vary."""
    from scipy import stats

    pts = [(r.get(xk), r.get(yk)) for r in rows]
    pts = [(x, y) for x, y in pts if x is not None and y is not None]
    out = {"n": len(pts), "r": None, "p": None, "slope": None, "slope_se": None}
    if len(pts) < 3:
        return out
    x, y = np.array(pts, float).T
    if np.ptp(x) <= 1e-12 * np.abs(x).max() or np.ptp(y) <= 1e-12 * np.abs(y).max():
        return out
    res = stats.linregress(x, y)
    out.update(r=float(res.rvalue), p=float(res.pvalue), slope=float(res.slope),
               slope_se=float(res.stderr))
    return out


def mean_ci(values) -> dict:
    """Mean over the finite values, their std, and a 95 % t interval of the mean."""
    v = float_array(values)
    v = v[np.isfinite(v)]
    n = len(v)
    out = {"n": n, "mean": None, "std": None, "ci_low": None, "ci_high": None,
           "half_width": None}
    if n == 0:
        return out
    out["mean"] = float(v.mean())
    if n > 1:
        s = float(v.std(ddof=1))
        h = t975(n - 1) * s / math.sqrt(n)
        out.update(std=s, half_width=h, ci_low=out["mean"] - h, ci_high=out["mean"] + h)
    return out


def group_stats(runs: list[dict], key: str, stats: tuple[str, ...] = tuple(STAT_LABELS)
                ) -> list[dict]:
    """Per value of parameter ``key``: mean_ci of each tilt statistic over the runs with it.

    ``runs``: dicts with 'params' (key -> value) and 'tilt' (a :func:`tilt_stats` dict).
    Time to first exceedance is averaged over the runs that exceeded (``n_exceeded`` of
    ``n_runs``); the others are censored at their run's end.
    """
    by = defaultdict(list)
    for r in runs:
        by[r["params"].get(key)].append(r)
    out = []
    for value in sorted(by, key=_sort_key):
        rs = by[value]
        g = {"value": value, "n_runs": len(rs),
             "n_with_bed": sum(1 for r in rs if r["tilt"]["mean_deg"] is not None),
             "n_exceeded": sum(1 for r in rs if r["tilt"]["exceeded"])}
        for s in stats:
            g[s] = mean_ci([r["tilt"][s] for r in rs])
        out.append(g)
    return out


def _sort_key(v):
    return (0, float(v), "") if isinstance(v, int | float) else (1, 0.0, str(v))


def effects(groups_by_key: dict[str, list[dict]], stat: str = "abs_mean_deg") -> list[dict]:
    """Range of the per-value means of ``stat`` for each parameter, largest first."""
    out = []
    for key, groups in groups_by_key.items():
        means = [(g["value"], g[stat]["mean"]) for g in groups if g[stat]["mean"] is not None]
        if len(means) < 2:
            out.append({"parameter": key, "range": None, "low_value": None, "high_value": None,
                        "n_values": len(means)})
            continue
        lo = min(means, key=lambda m: m[1])
        hi = max(means, key=lambda m: m[1])
        # does the range exceed the intervals? (a rough check: sum of the two half widths)
        hw = [g[stat]["half_width"] for g in groups if g["value"] in (lo[0], hi[0])]
        sig = None if any(h is None for h in hw) else bool(hi[1] - lo[1] > sum(hw))
        out.append({"parameter": key, "range": hi[1] - lo[1], "low_value": lo[0],
                    "low_mean": lo[1], "high_value": hi[0], "high_mean": hi[1],
                    "n_values": len(means), "beyond_ci": sig})
    out.sort(key=lambda e: -1 if e["range"] is None else -e["range"])
    out.sort(key=lambda e: e["range"] is None)
    return out


__all__ = ["DEFAULT_THRESHOLD_DEG", "DEFAULT_BLOCK_S", "STAT_LABELS", "tilt_stats",
           "block_mean_se", "beyond_noise", "mean_ci", "rows_regression", "group_stats",
           "effects", "t975"]
