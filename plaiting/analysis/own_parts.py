"""What goes with the tilt beyond what forks of one state share: the runs' own parts.

Runs forked from one state follow one course for a while (their tilts, levels and nip speeds
move together), so a companion's frame-by-frame r with the tilt, pooled over such runs,
counts that shared course once per run. Each run's own part, its series less the mean over
the runs at each frame, drops the course; what links remain between the own parts belong to
each run (:func:`own_links`), and so do the leads and lags between them
(:func:`own_lead_lag`).

Series are given per run as ``(t_s, values)`` pairs (s; None or NaN where unmeasured); a
companion a run did not record is None in its list. Runs are put on the frames every run of
the set has (:func:`plaiting.analysis.shared_trajectory.common_clock`).
"""

from __future__ import annotations

import numpy as np

from .lead_lag import lead_lag
from .shared_trajectory import common_clock
from .tilt_companions import companions, pooled_correlation


def _have(comps: list) -> tuple[int, ...]:
    return tuple(i for i, c in enumerate(comps) if c is not None)


def own_parts(tilts: list[tuple], comps: list[tuple | None], _clock: dict | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The tilt and one companion of the runs that record it (two or more), on one clock,
    each less its mean over those runs at each frame: (tilt, companion), each (runs, F), and
    the clock's times (F,) s; None where fewer than two runs have it. ``_clock``: a cache of
    the tilt on the clock per set of runs (several companions share it)."""
    have = _have(comps)
    if len(have) < 2:
        return None
    cache = {} if _clock is None else _clock
    if have not in cache:
        cache[have] = common_clock([tilts[i] for i in have])
    t, T = cache[have]
    _, C = common_clock([comps[i] for i in have])
    if not T.size or C.shape != T.shape:
        return None
    return T - np.nanmean(T, axis=0), C - np.nanmean(C, axis=0), np.asarray(t, float)


def on_uniform_clock(t: np.ndarray, *series: np.ndarray) -> tuple[float, list[np.ndarray]]:
    """(step s, each (runs, F) series on the uniform clock of the frames' smallest step from
    t[0], NaN at frames the clock lacks): lags counted in frames are then lags in time. A
    clock whose times do not fall on that grid gives step 0 (no lags)."""
    if len(t) < 2:
        return 0.0, list(series)
    dt = float(np.min(np.diff(t)))
    k = np.rint((t - t[0]) / dt).astype(int) if dt > 0 else np.zeros(len(t), int)
    if dt <= 0 or np.max(np.abs(t - t[0] - k * dt)) > 1e-6 * max(dt, 1.0):
        return 0.0, list(series)
    out = []
    for X in series:
        Y = np.full((X.shape[0], int(k[-1]) + 1), np.nan)
        Y[:, k] = X
        out.append(Y)
    return dt, out


def own_links(tilts: list[tuple], comps: dict[str, list[tuple | None]]) -> dict:
    """Each companion's r with the tilt on the runs' own parts, per run
    (:func:`plaiting.analysis.tilt_companions.companions`) and pooled over the runs on
    Fisher's z (:func:`~plaiting.analysis.tilt_companions.pooled_correlation`)."""
    clock: dict = {}
    out = {}
    for n, per_run in comps.items():
        own = own_parts(tilts, per_run, clock)
        if own is not None:
            out[n] = pooled_correlation([companions(t, {n: c})[n] for t, c in zip(
                own[0], own[1], strict=True)])
    return out


def own_lead_lag(tilts: list[tuple], comps: dict[str, list[tuple | None]], max_lag_s: float
                 ) -> dict:
    """Each companion against the tilt at lags up to ``max_lag_s`` on the runs' own parts
    (:func:`plaiting.analysis.lead_lag.lead_lag`; positive lag: the companion leads the
    tilt), on the uniform clock of the frames (none where the frames are not uniform)."""
    clock: dict = {}
    out = {}
    for n, per_run in comps.items():
        own = own_parts(tilts, per_run, clock)
        if own is None:
            continue
        frame_s, (tilt, comp) = on_uniform_clock(own[2], own[0], own[1])
        if frame_s > 0:
            out[n] = lead_lag(list(zip(comp, tilt, strict=True)),
                              int(round(max_lag_s / frame_s)), frame_s)
    return out


__all__ = ["own_parts", "on_uniform_clock", "own_links", "own_lead_lag"]
