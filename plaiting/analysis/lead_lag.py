"""Which leads: the tilt's correlation with a companion series at lags, pooled over runs.

A correlation at one frame says that two series move together, not which moves first. Where
one drives the other with a delay (a faster nip lifting more tow off one side, or a level
controller answering the bed's height a few seconds on), the correlation peaks away from
lag 0, and its sign on each side says which way each link runs. :func:`lagged_correlation`
correlates x at frame k with y at frame k + lag (positive lag: x leads y), with the
effective-N interval of :func:`~.tilt_companions.correlation` over the pairs that exist at
that lag. :func:`lead_lag` pools it over runs for every lag up to ``max_lag`` frames (Fisher's
z weighted by N_eff - 3, :func:`~.tilt_companions.pooled_correlation`).

The pooled interval at each lag is as honest as its N_eff: runs forked from one state share
part of their course, so pass each run's own part (its series less the mean over the runs at
each frame) where they do; those own parts sum to zero over the runs, so R runs' pooled
N_eff is about R / (R - 1) too large (5 % at 21 runs). The lags are not independent tests: a
peak is read with its neighbours, and a link one way at short lags can sit beside the other
way's at longer ones.
Arrays in are (F,) per frame, NaN where a quantity is not measured.
"""

from __future__ import annotations

import numpy as np

from .tilt_companions import correlation, pooled_correlation


def lagged_correlation(x, y, lag: int) -> dict:
    """:func:`~.tilt_companions.correlation` of x[k] with y[k + lag] over the frames both
    have (x, y (F,) on the same frames; ``lag`` > 0: x leads y by that many frames), with
    ``lag`` itself."""
    x, y = np.asarray(x, np.float64), np.asarray(y, np.float64)
    if abs(lag) >= len(x):
        return {**correlation(np.zeros(0), np.zeros(0)), "lag": int(lag)}
    if lag > 0:
        a, b = x[:-lag], y[lag:]
    elif lag < 0:
        a, b = x[-lag:], y[:lag]
    else:
        a, b = x, y
    return {**correlation(a, b), "lag": int(lag)}


def lead_lag(pairs: list[tuple[np.ndarray, np.ndarray]], max_lag: int,
             frame_s: float) -> dict:
    """Over runs, x against y at every lag -max_lag..max_lag frames (positive: x leads).

    pairs: one (x, y) per run, each (F,) on that run's frames; frame_s: the frame interval
    (s). Returns ``lag_s`` (L,), and per lag the pooled ``r``, ``ci_low``, ``ci_high``,
    ``n_eff`` and ``goes_with`` (lists of L), and ``runs``; ``x_leads`` and ``y_leads``: the
    lag (s) of the largest |r| on each side of 0 that goes with (None where none does)."""
    lags = list(range(-int(max_lag), int(max_lag) + 1))
    cols = {k: [] for k in ("r", "ci_low", "ci_high", "n_eff", "goes_with")}
    runs = 0
    for lag in lags:
        p = pooled_correlation([lagged_correlation(x, y, lag) for x, y in pairs])
        runs = max(runs, p["runs"])
        for k in cols:
            cols[k].append(p[k])
    lag_s = [lag * float(frame_s) for lag in lags]

    def strongest(side) -> float | None:
        best = [(abs(cols["r"][i]), lag_s[i]) for i, lag in enumerate(lags)
                if side(lag) and cols["goes_with"][i]]
        return max(best)[1] if best else None

    return {"lag_s": lag_s, **cols, "runs": runs,
            "x_leads": strongest(lambda lag: lag > 0),
            "y_leads": strongest(lambda lag: lag < 0)}


__all__ = ["lagged_correlation", "lead_lag"]
