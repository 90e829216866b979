"""What the bed tilt goes with: its correlation with the other per-frame quantities of a run.

The tilt of a steady outlet bed rocks frame by frame; the question is what rocks with it. For
each companion series (inner-wall gap, bed level, pull force, nip speed, ...) sampled at the
same frames, :func:`correlation` gives Pearson's r over the frames where both are measured,
with a 95 % interval that respects the frames' own correlation: successive frames are not
independent (the bed's surface renews over a second or two), so the interval is Fisher's
z-interval on an *effective* number of frames,

    N_eff = N / (1 + 2 sum_{k >= 1} rho_x(k) rho_y(k)),

the sum of the product of the two series' autocorrelations over lags up to where either
first drops below zero (Bretherton et al. 1999, eq. 30, truncated as is usual). With
N_eff <= 3 there is no interval. A companion "goes with" the tilt when its interval excludes
zero.

The arm's phase is circular: :func:`phase_correlation` regresses the tilt on the sine and
cosine of the sweep phase 2 pi t / T and gives the multiple correlation R, the amplitude of
the tilt's swing at the sweep period (deg) and the phase lag of its maximum, with the same
effective-N treatment (the interval on R from an F test on N_eff frames, two regressors).

Over several runs (seeds, settings), :func:`pooled_correlation` combines the runs' r on
Fisher's z weighted by N_eff - 3 (the fixed-effect mean), with its 95 % interval and
Cochran's Q test of whether the runs disagree more than their own noise allows;
:func:`combined_p` joins the runs' arm-phase p values by Fisher's method.

Arrays in are (F,) per frame, NaN where a quantity is not measured. Nothing here reads files.
"""

from __future__ import annotations

import math

import numpy as np

Z975 = 1.959963984540054


def _autocorr(x: np.ndarray, max_lag: int) -> np.ndarray:
    """Autocorrelation (max_lag + 1,) of a series with gaps (NaN): each lag over the pairs
    both measured, normalised by the whole series' variance."""
    m = np.isfinite(x)
    xc = np.where(m, x - np.nanmean(x), 0.0)
    var = float(np.sum(xc * xc) / max(np.count_nonzero(m), 1))
    out = np.zeros(max_lag + 1)
    out[0] = 1.0
    if var <= 0:
        return out
    for k in range(1, max_lag + 1):
        both = m[k:] & m[:-k]
        n = np.count_nonzero(both)
        out[k] = float(np.sum(xc[k:] * xc[:-k]) / n / var) if n else 0.0
    return out


def effective_n(x: np.ndarray, y: np.ndarray) -> float:
    """Effective number of independent frames for the correlation of x and y (module
    docstring); x, y (F,) on the same frames, NaN where unmeasured."""
    m = np.isfinite(x) & np.isfinite(y)
    n = int(np.count_nonzero(m))
    if n < 3:
        return float(n)
    max_lag = max(1, len(x) // 4)
    rx, ry = _autocorr(np.where(m, x, np.nan), max_lag), _autocorr(np.where(m, y, np.nan),
                                                                     max_lag)
    s = 0.0
    for k in range(1, max_lag + 1):
        if rx[k] <= 0 or ry[k] <= 0:
            break
        s += rx[k] * ry[k]
    return n / (1.0 + 2.0 * s)


def correlation(x, y) -> dict:
    """Pearson r of x and y (F,) over the frames both are measured, with ``n`` frames,
    ``n_eff`` (:func:`effective_n`) and the 95 % interval ``ci_low``/``ci_high`` (None when
    n_eff <= 3 or a series is constant); ``goes_with``: the interval excludes zero."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    m = np.isfinite(x) & np.isfinite(y)
    n = int(np.count_nonzero(m))
    out = {"r": None, "n": n, "n_eff": None, "ci_low": None, "ci_high": None,
           "goes_with": None}
    if n < 3 or np.std(x[m]) == 0 or np.std(y[m]) == 0:
        return out
    r = float(np.corrcoef(x[m], y[m])[0, 1])
    ne = effective_n(x, y)
    out.update(r=r, n_eff=ne)
    if ne > 3:
        z, h = math.atanh(max(min(r, 1 - 1e-12), -1 + 1e-12)), Z975 / math.sqrt(ne - 3)
        lo, hi = math.tanh(z - h), math.tanh(z + h)
        out.update(ci_low=lo, ci_high=hi, goes_with=bool(lo > 0 or hi < 0))
    return out


def phase_correlation(t_s, tilt_deg, period_s: float) -> dict:
    """The tilt against the arm's sweep phase 2 pi t / period_s: multiple correlation ``R``
    of tilt on (sin, cos) of the phase, the swing's ``amplitude_deg`` and the phase of its
    maximum ``peak_phase`` (0-1, a fraction of the period after t = 0), ``n``, ``n_eff``
    (the smaller of :func:`effective_n` of the tilt with the sine and with the cosine) and
    ``p_value`` of an F test with 2 and
    n_eff - 3 degrees of freedom (None when n_eff <= 3)."""
    from scipy import stats

    t, v = np.asarray(t_s, np.float64), np.asarray(tilt_deg, np.float64)
    m = np.isfinite(t) & np.isfinite(v)
    n = int(np.count_nonzero(m))
    out = {"R": None, "amplitude_deg": None, "peak_phase": None, "n": n, "n_eff": None,
           "p_value": None, "period_s": float(period_s)}
    if n < 4 or not period_s or period_s <= 0 or np.std(v[m]) == 0:
        return out
    ph = 2 * math.pi * t[m] / period_s
    X = np.column_stack([np.ones(n), np.sin(ph), np.cos(ph)])
    coef, *_ = np.linalg.lstsq(X, v[m], rcond=None)
    fit = X @ coef
    ss_tot = float(np.sum((v[m] - v[m].mean()) ** 2))
    r2 = max(0.0, 1.0 - float(np.sum((v[m] - fit) ** 2)) / ss_tot)
    a, b = float(coef[1]), float(coef[2])
    # the regressors are periodic, so they are correlated frame to frame as the tilt is
    vv = np.where(m, v, np.nan)
    ne = min(effective_n(vv, np.sin(2 * math.pi * t / period_s)),
             effective_n(vv, np.cos(2 * math.pi * t / period_s)))
    out.update(R=math.sqrt(r2), amplitude_deg=math.hypot(a, b),
               peak_phase=(math.atan2(a, b) / (2 * math.pi)) % 1.0, n_eff=ne)
    if ne > 3 and r2 < 1:
        f = (r2 / 2) / ((1 - r2) / (ne - 3))
        out["p_value"] = float(stats.f.sf(f, 2, ne - 3))
    return out


def companions(tilt_deg, series: dict[str, np.ndarray]) -> dict[str, dict]:
    """:func:`correlation` of the tilt (F,) with each named companion series (F,)."""
    return {name: correlation(tilt_deg, v) for name, v in series.items()}


def pooled_correlation(results: list[dict]) -> dict:
    """One companion's :func:`correlation` results over runs, pooled (module docstring):
    ``r`` (tanh of the weighted mean z), ``ci_low``/``ci_high``, ``runs`` (those with
    n_eff > 3), ``n_eff`` (their sum), ``q`` and ``p_heterogeneity`` (Cochran's Q with
    runs - 1 degrees of freedom; None for one run) and ``goes_with``."""
    from scipy import stats

    use = [c for c in results if c.get("r") is not None and (c.get("n_eff") or 0) > 3]
    out = {"r": None, "ci_low": None, "ci_high": None, "runs": len(use), "n_eff": None,
           "q": None, "p_heterogeneity": None, "goes_with": None}
    if not use:
        return out
    z = np.array([math.atanh(max(min(c["r"], 1 - 1e-12), -1 + 1e-12)) for c in use])
    w = np.array([c["n_eff"] - 3.0 for c in use])
    zm = float(np.sum(w * z) / np.sum(w))
    h = Z975 / math.sqrt(float(np.sum(w)))
    lo, hi = math.tanh(zm - h), math.tanh(zm + h)
    out.update(r=math.tanh(zm), ci_low=lo, ci_high=hi, n_eff=float(np.sum(w + 3.0)),
               goes_with=bool(lo > 0 or hi < 0))
    if len(use) > 1:
        q = float(np.sum(w * (z - zm) ** 2))
        out.update(q=q, p_heterogeneity=float(stats.chi2.sf(q, len(use) - 1)))
    return out


def combined_p(p_values) -> dict:
    """Fisher's method over independent runs' p values: ``p`` of -2 sum ln p against chi2
    with 2 k degrees of freedom, ``runs`` k (None values are left out)."""
    from scipy import stats

    ps = [max(float(p), 1e-300) for p in p_values if p is not None]
    if not ps:
        return {"p": None, "runs": 0}
    x = -2.0 * float(np.sum(np.log(ps)))
    return {"p": float(stats.chi2.sf(x, 2 * len(ps))), "runs": len(ps)}
