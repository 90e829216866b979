"""Whether a level-controlled run holds its bed at V = U: the steady state of pull-off.

A box is steady when the tow pulled off equals the tow fed (V = U on average) while the
outlet bed stays at its target: then nothing accumulates anywhere. Level control only holds
the outlet bed; while the nip runs slower than the feed, the excess goes into the inlet
column, which rises until its head pushes the bed up enough that the controller speeds the
nip to U. So "holding the level" and "V = U" are two tests, made over the last ``window_s``
seconds of the controller's readings (``/level_control``: time_s, level_m,
nip_speed_m_per_s, one row per reading):

- ``nip_ratio_mean``: mean V / U, with its standard error from 5 s block means
  (``nip_ratio_se``); ``v_equals_u``: |mean - 1| <= ``V_TOL`` (3 %);
- ``level_mean_m`` against ``target_m`` (``level_error_m``), the readings' spread
  (``level_std_m``) and the share of readings within ``LEVEL_TOL_M`` (1 cm) of the target;
  ``level_held``: |mean level - target| <= LEVEL_TOL_M;
- ``stored_drift_m_per_s``: the rate the tow in the box grows (fed minus pulled, from the
  run's series), 0 at a steady state;
- ``nip_ratio_windows``: V / U over consecutive ``RATIO_WINDOW_S`` (15 s) windows from the
  first reading to the end, from the tow in the box: 1 - (its change) / (U x the window).
  A box still settling after its fill stores or gives back tow for a minute or more, which
  one 60 s mean can straddle; the windows show the swing.

Arrays in are (n,); nothing here reads files (:func:`level_hold` takes the table's columns).
"""

from __future__ import annotations

import numpy as np

from .tilt_stats import block_mean_se

V_TOL = 0.03  # |V / U - 1| for V = U
LEVEL_TOL_M = 0.01  # |level - target| for a held level
WINDOW_S = 60.0
BLOCK_S = 5.0
RATIO_WINDOW_S = 15.0


def level_hold(t_s, level_m, nip_m_per_s, feed_m_per_s: float, target_m: float,
               window_s: float = WINDOW_S, series_t_s=None, stored_m=None) -> dict:
    """The level-hold figures (module docstring) over the last ``window_s`` s of the
    readings ``t_s``, ``level_m``, ``nip_m_per_s`` (n,); ``series_t_s``, ``stored_m`` (m,):
    the run's time and tow in the box (fed - pulled), for the drift (optional)."""
    t = np.asarray(t_s, np.float64)
    lv = np.asarray(level_m, np.float64)
    v = np.asarray(nip_m_per_s, np.float64)
    out = {"window_s": float(window_s), "from_s": None, "to_s": None, "n_readings": 0,
           "nip_ratio_mean": None, "nip_ratio_se": None, "v_equals_u": None,
           "level_mean_m": None, "level_error_m": None, "level_std_m": None,
           "within_tolerance_fraction": None, "level_held": None, "target_m": float(target_m),
           "stored_drift_m_per_s": None, "v_tolerance": V_TOL, "level_tolerance_m": LEVEL_TOL_M}
    if not len(t) or feed_m_per_s <= 0:
        return out
    t_end = float(t[-1])
    m = t >= t_end - window_s - 1e-9
    out.update(from_s=float(t[m][0]), to_s=t_end, n_readings=int(m.sum()))
    if t_end - float(t[0]) < window_s - 1e-9:
        out["note"] = f"the readings span {t_end - float(t[0]):.1f} s, less than the window"
    ratio = v[m] / feed_m_per_s
    b = block_mean_se(t[m], ratio, BLOCK_S)
    means = b.get("block_means") or []
    rm = float(np.mean(means)) if means else float(np.mean(ratio))
    out.update(nip_ratio_mean=rm, nip_ratio_se=b.get("se"), v_equals_u=bool(abs(rm - 1.0)
                                                                              <= V_TOL))
    lm = float(np.mean(lv[m]))
    out.update(level_mean_m=lm, level_error_m=lm - target_m,
               level_std_m=float(np.std(lv[m], ddof=1)) if m.sum() > 1 else None,
               within_tolerance_fraction=float(np.mean(np.abs(lv[m] - target_m)
                                                       <= LEVEL_TOL_M)),
               level_held=bool(abs(lm - target_m) <= LEVEL_TOL_M))
    if series_t_s is not None and stored_m is not None and len(series_t_s) > 1:
        ts, sm = np.asarray(series_t_s, np.float64), np.asarray(stored_m, np.float64)
        w = ts >= out["from_s"]
        if w.sum() > 1 and np.ptp(ts[w]) > 0:
            out["stored_drift_m_per_s"] = float(np.polyfit(ts[w], sm[w], 1)[0])
        out["nip_ratio_windows"] = ratio_windows(ts, sm, feed_m_per_s, float(t[0]))
    return out


def ratio_windows(series_t_s, stored_m, feed_m_per_s: float, from_s: float,
                  window_s: float = RATIO_WINDOW_S) -> list[dict]:
    """V / U over consecutive windows of ``window_s`` from ``from_s`` (s) to the series' end,
    from the tow in the box ``stored_m`` (m) at times ``series_t_s`` (s), both (m,): each
    ``{"from_s", "to_s", "nip_ratio"}``, the last window as long as the series allows (at
    least half a window)."""
    ts, sm = np.asarray(series_t_s, np.float64), np.asarray(stored_m, np.float64)
    out = []
    a = from_s
    while feed_m_per_s > 0 and len(ts) and a + 0.5 * window_s <= ts[-1] + 1e-9:
        b = min(a + window_s, float(ts[-1]))
        i, j = np.searchsorted(ts, [a - 1e-9, b + 1e-9])
        j -= 1
        if j > i and ts[j] > ts[i]:
            dt = ts[j] - ts[i]
            out.append({"from_s": float(ts[i]), "to_s": float(ts[j]),
                        "nip_ratio": float(1.0 - (sm[j] - sm[i]) / (feed_m_per_s * dt))})
        a += window_s
    return out


__all__ = ["level_hold", "ratio_windows", "V_TOL", "LEVEL_TOL_M", "WINDOW_S"]
