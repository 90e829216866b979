"""How long two forks of one packed state stay alike: their decorrelation time per quantity.

Two runs start from the same state with different seeds (:mod:`plaiting.sim.state`): at first
they are one trajectory; the seed's small difference (the feed's jitter) grows until the two
are as different as two independent samples of the steady box. For a quantity x sampled on
a common clock (the bed tilt per frame, the level per controller sample, the pull force per
step averaged into bins), with d(t) = x_a(t) - x_b(t):

- the independent level is sqrt(2) * sigma, sigma the pooled standard deviation of x over the
  second half of both runs (what two unrelated samples differ by, RMS);
- D(t) is the RMS of d over a centred window of ``window_s``;
- the decorrelation time is the first t (after the state) at which D(t) reaches
  ``fraction`` (0.5) of the independent level. It is ``None`` when D stays below that, with
  the run length as a lower bound.

A fork that is still within its estimator's noise of the other is not yet a new sample, so
the forks of one state count as independent seeds only past this time.
"""

from __future__ import annotations

import numpy as np


def decorrelation_time(t_s: np.ndarray, x_a: np.ndarray, x_b: np.ndarray, t0_s: float,
                       window_s: float = 2.0, fraction: float = 0.5) -> dict:
    """Decorrelation of two series on the common times ``t_s`` (F,) s; NaN = no reading.

    Returns ``time_s`` (after ``t0_s``; None if not reached), ``independent_rms`` (sqrt 2
    sigma), ``rms_series`` (D(t), (F,)), ``lower_bound_s`` (the span compared)."""
    t = np.asarray(t_s, dtype=float)
    a = np.asarray(x_a, dtype=float)
    b = np.asarray(x_b, dtype=float)
    d = a - b
    half = t >= t[0] + 0.5 * (t[-1] - t[0]) if len(t) else np.zeros(0, bool)
    pooled = np.concatenate([a[half], b[half]])
    pooled = pooled[np.isfinite(pooled)]
    sigma = float(np.std(pooled, ddof=1)) if pooled.size > 2 else float("nan")
    level = np.sqrt(2.0) * sigma
    rms = np.full(len(t), np.nan)
    for i, ti in enumerate(t):
        w = (np.abs(t - ti) <= 0.5 * window_s) & np.isfinite(d)
        if w.any():
            rms[i] = float(np.sqrt(np.mean(d[w] ** 2)))
    hit = np.nonzero(np.isfinite(rms) & (rms >= fraction * level))[0]
    return {
        "time_s": float(t[hit[0]] - t0_s) if hit.size and np.isfinite(level) else None,
        "independent_rms": level,
        "rms_series": rms,
        "lower_bound_s": float(t[-1] - t0_s) if len(t) else 0.0,
    }


def binned(t_s: np.ndarray, x: np.ndarray, edges_s: np.ndarray) -> np.ndarray:
    """Mean of ``x`` (N,) in each bin of ``edges_s`` (B+1,): a per-step series (the pull
    force) on a frame clock; NaN where a bin holds no sample. Returns (B,)."""
    t = np.asarray(t_s, dtype=float)
    x = np.asarray(x, dtype=float)
    k = np.searchsorted(edges_s, t, side="right") - 1
    ok = (k >= 0) & (k < len(edges_s) - 1) & np.isfinite(x)
    s = np.bincount(k[ok], weights=x[ok], minlength=len(edges_s) - 1)
    n = np.bincount(k[ok], minlength=len(edges_s) - 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, s / np.maximum(n, 1), np.nan)
