"""Scrumple length: how long the folds are when plaited tow lands on the inlet bed.

The plaiting arm's tip crosses the duct (one sweep, width w) in half its period t_p, at
V = 2 w / t_p, while the tow arrives at U, 7.5-15 times faster at the plant
(docs/physics.md §1). The excess length folds up ("scrumples") on the bed, on a scale between
the crimp wavelength and w.

Sweeps are the stretches between turning points of the arm's recorded path (the per-step
series arm_x_m; without it, windows of t_p / 2 from t = 0), and the arm speed is its mean
|dx/dt|. A path with a sine on it (the sweep modulation) turns within every cycle of the
sine; its sweeps are the strokes of the base path (:func:`stroke_turns`), so that a sweep
holds a stroke's tow, as it does without the sine, and folds are not cut at the sine's
turns. For each sweep (laid times between two turning points) the analyser takes the first
frame a settling time after the sweep ends, and the segments of that sweep lying in the inlet
duct, in tow order. Along the tow's arc length it follows the horizontal component t_x of the
tangent of the tow smoothed over about one crimp wavelength (the chord between the segments
half a wavelength either side, so the crimp's own zigzag does not count). A fold is a reversal
of t_x: its sign flips between values beyond +-``threshold`` (hysteresis, so a tow running
near vertical does not count noise). The fold length is the arc length between successive
reversals (mean of the complete folds of a sweep; laid length / (reversals + 1) when a sweep
has only one). As a second estimate, half the dominant wavelength of the spectrum of t_x(s).
The crimp wavelength is read from the crimp rest angles (twice the mean run of one sign).

Per sweep the prediction for comparison: folds x fold length ~ excess length (U / V - 1) w.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from .common import finite_or_none, to_list


@numba.njit(cache=True)
def reversal_kernel(tx, threshold):
    """Indices where a signal's sign reverses, with hysteresis.

    tx (n,) values in [-1, 1]; the state becomes +1 at tx > threshold, -1 at tx < -threshold,
    and is kept in between. Returns the (k,) int64 indices at which the state flips from one
    sign to the other (the first nonzero state is not a flip).
    """
    out = np.empty(tx.shape[0], dtype=np.int64)
    k = 0
    state = 0
    for i in range(tx.shape[0]):
        v = tx[i]
        new = state
        if v > threshold:
            new = 1
        elif v < -threshold:
            new = -1
        if new != state:
            if state != 0:
                out[k] = i
                k += 1
            state = new
    return out[:k]


def reversal_numpy(tx, threshold):
    """Plain numpy version of :func:`reversal_kernel` (same arguments, same result)."""
    tx = np.asarray(tx, dtype=np.float64)
    sign = np.where(tx > threshold, 1, np.where(tx < -threshold, -1, 0))
    idx = np.arange(len(tx))
    last = np.maximum.accumulate(np.where(sign != 0, idx, -1))
    state = np.where(last >= 0, sign[np.maximum(last, 0)], 0)
    flips = np.nonzero((state[1:] != state[:-1]) & (state[:-1] != 0))[0] + 1
    return flips.astype(np.int64)


def crimp_wavelength_m(rest_angle_rad: np.ndarray, segment_length_m: float) -> float:
    """Crimp wavelength (m) from the (S,) joint rest angles: twice the mean run of one sign.

    NaN when the tow has no crimp (all rest angles zero).
    """
    s = np.sign(np.asarray(rest_angle_rad, dtype=np.float64))
    s = s[s != 0]
    if s.size < 2:
        return float("nan")
    flips = np.count_nonzero(s[1:] != s[:-1])
    if flips == 0:
        return float("nan")
    return 2.0 * s.size / (flips + 1) * segment_length_m


def smoothed_tx(position: np.ndarray, half_window: int) -> np.ndarray:
    """Horizontal direction of the chord over +-half_window neighbours, (n,) for (n, 2) points."""
    n = len(position)
    i = np.arange(n)
    lo = np.clip(i - half_window, 0, n - 1)
    hi = np.clip(i + half_window, 0, n - 1)
    d = position[hi] - position[lo]
    norm = np.hypot(d[:, 0], d[:, 1])
    return np.where(norm > 0, d[:, 0] / np.where(norm > 0, norm, 1.0), 0.0)


def fold_lengths(position: np.ndarray, segment_length_m: float, half_window: int,
                 threshold: float = 0.3) -> tuple[np.ndarray, int]:
    """Folds of one contiguous stretch of tow, positions (n, 2) in tow order.

    Returns (lengths (k,) m of the complete folds between successive reversals, number of
    reversals).
    """
    if len(position) < 3:
        return np.zeros(0), 0
    tx = smoothed_tx(position, half_window)
    rev = reversal_kernel(tx, threshold)
    return np.diff(rev) * segment_length_m, int(len(rev))


def spectral_fold_length(position: np.ndarray, segment_length_m: float, half_window: int):
    """Half the dominant wavelength (m) of t_x along arc length; NaN for short stretches."""
    n = len(position)
    if n < 16:
        return float("nan")
    tx = smoothed_tx(position, half_window)
    tx = tx - tx.mean()
    nfft = 1 << int(math.ceil(math.log2(4 * n)))
    p = np.abs(np.fft.rfft(tx * np.hanning(n), nfft)) ** 2
    f = np.fft.rfftfreq(nfft, d=segment_length_m)
    ok = f > 1.0 / (n * segment_length_m)
    if not ok.any():
        return float("nan")
    k = np.argmax(np.where(ok, p, -1.0))
    return 0.5 / f[k]


def contiguous_runs(ids: np.ndarray) -> list[slice]:
    """Slices of runs of consecutive ids in an ascending (n,) id array."""
    if len(ids) == 0:
        return []
    br = np.nonzero(np.diff(ids) != 1)[0] + 1
    edges = np.concatenate([[0], br, [len(ids)]])
    return [slice(int(edges[i]), int(edges[i + 1])) for i in range(len(edges) - 1)]


def sweep_folds(ids: np.ndarray, position: np.ndarray, segment_length_m: float,
                half_window: int, threshold: float = 0.3) -> dict:
    """Fold measures of the tow laid in one sweep: ids (n,) ascending, positions (n, 2)."""
    lengths = []
    n_rev = 0
    laid = 0.0
    spectral = []
    for sl in contiguous_runs(ids):
        p = position[sl]
        fl, nr = fold_lengths(p, segment_length_m, half_window, threshold)
        lengths.extend(fl.tolist())
        n_rev += nr
        laid += len(p) * segment_length_m
        sp = spectral_fold_length(p, segment_length_m, half_window)
        if math.isfinite(sp):
            spectral.append((sp, len(p)))
    if lengths:
        fold = float(np.mean(lengths))
    elif n_rev:
        fold = laid / (n_rev + 1)
    else:
        fold = float("nan")
    sp = (sum(s * n for s, n in spectral) / sum(n for _, n in spectral)) if spectral else math.nan
    return {"n_folds": n_rev, "fold_length_m": fold, "laid_length_m": laid,
            "spectral_length_m": sp, "n_complete": len(lengths)}


def stroke_turns(t_s: np.ndarray, x_m: np.ndarray, modulation_period_s: float,
                 back_fraction: float = 0.25) -> np.ndarray:
    """Indices of the base stroke's turns of a modulated arm path x_m (T,) at times t_s (T,):
    the path averaged over one modulation period (the sine averages out, the stroke stays),
    then a turn wherever the averaged path has come back by more than ``back_fraction`` of
    its range from its last extreme (the index is that extreme's last sample), so that what
    the averaging leaves of the sine (where the walls clip it) turns nothing. Turns come
    within ~0.1 of a stroke of the base path's; where the walls clip the sine over most of a
    stroke (an amplitude near half the sweep's range) within ~0.17."""
    dt = float(np.median(np.diff(t_s))) if len(t_s) > 1 else 0.0
    k = int(round(modulation_period_s / dt)) if dt > 0 else 0
    if k < 2 or len(x_m) <= 2 * k:
        return np.zeros(0, int)
    xs = np.convolve(x_m, np.ones(k) / k, mode="valid")  # xs[i] averages x[i : i + k]
    back = back_fraction * float(np.ptp(xs))
    far = np.nonzero(np.abs(xs - xs[0]) > back)[0]
    if not len(far):
        return np.zeros(0, int)
    # the first direction from the first move beyond ``back`` (a flat or clipped start
    # would otherwise guess it), the extreme so far on that side
    up = bool(xs[far[0]] > xs[0])
    ext = int(np.argmax(xs[:far[0] + 1]) if up else np.argmin(xs[:far[0] + 1]))
    turns = []
    for i in range(far[0], len(xs)):
        if (xs[i] >= xs[ext]) if up else (xs[i] <= xs[ext]):
            ext = i
        elif abs(xs[i] - xs[ext]) > back:
            turns.append(ext)
            up, ext = not up, i
    return np.asarray(turns, int) + k // 2  # the averaged sample's centre in the path


def sweep_windows(t_s: np.ndarray, arm_x_m: np.ndarray, period_s: float | None,
                  t_end_s: float, modulation_period_s: float = 0.0
                  ) -> tuple[np.ndarray, float | None]:
    """Sweep start and end times (k, 2) s and the arm's mean speed (m/s).

    t_s, arm_x_m (T,): the arm's recorded path; its turning points bound the sweeps (the
    partial sweeps before the first and after the last are left out). A path modulated with
    a period of ``modulation_period_s`` (s, 0: none) turns within each modulation cycle; its
    sweeps are bounded by the base stroke's turns (:func:`stroke_turns`), so that a sweep
    holds a stroke's tow as an unmodulated one does. With no usable path, windows
    [k p / 2, (k + 1) p / 2) up to t_end_s and speed None.
    """
    t = np.asarray(t_s, np.float64)
    x = np.asarray(arm_x_m, np.float64)
    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    if len(x) >= 3 and np.ptp(x) > 0:
        d = np.diff(x)
        if modulation_period_s > 0:
            turns = stroke_turns(t, x, modulation_period_s)
        else:
            sign = np.sign(d)
            nz = np.nonzero(sign)[0]
            turns = nz[1:][sign[nz[1:]] != sign[nz[:-1]]]  # first step of each new direction
        edges = t[turns]
        speed = float(np.sum(np.abs(d)) / (t[-1] - t[0])) if t[-1] > t[0] else None
        if len(edges) >= 2:
            return np.stack([edges[:-1], edges[1:]], axis=1), speed
    if not period_s:
        return np.zeros((0, 2)), None
    half = 0.5 * float(period_s)
    n = int(math.floor(t_end_s / half)) if math.isfinite(t_end_s) else 0
    k = np.arange(n, dtype=np.float64)
    return np.stack([k * half, (k + 1) * half], axis=1), None


def summarise_scrumple(per_sweep: list[dict], speed_m_per_s: float, arm_speed_m_per_s: float,
                       width_m: float, crimp_m: float) -> dict:
    """Run summary from the per-sweep dicts of :func:`sweep_folds` (plus ``t_s`` each, and
    ``duration_s`` where known).

    A sweep of which less than a quarter of the tow laid (U x duration) was found settled in
    the box gets a fold count and length of None, not zero.
    """
    for d in per_sweep:
        expect = speed_m_per_s * d.get("duration_s", 0.0)
        if expect > 0 and d["laid_length_m"] < 0.25 * expect:
            d["n_folds"], d["fold_length_m"], d["spectral_length_m"] = None, math.nan, math.nan
    fl = np.array([d["fold_length_m"] for d in per_sweep], dtype=np.float64)
    sp = np.array([d["spectral_length_m"] for d in per_sweep], dtype=np.float64)
    excess = (speed_m_per_s / arm_speed_m_per_s - 1.0) * width_m if arm_speed_m_per_s > 0 else None
    out = {
        "length_m": finite_or_none(np.nanmedian(fl)) if np.isfinite(fl).any() else None,
        "spectral_length_m": finite_or_none(np.nanmedian(sp)) if np.isfinite(sp).any() else None,
        "fold_counts": [None if d["n_folds"] is None else int(d["n_folds"]) for d in per_sweep],
        "sweep_t_s": [float(d["t_s"]) for d in per_sweep],
        "sweep_fold_length_m": to_list(fl),
        "sweep_laid_length_m": [float(d["laid_length_m"]) for d in per_sweep],
        "n_sweeps": len(per_sweep),
        "crimp_wavelength_m": finite_or_none(crimp_m),
        "width_m": float(width_m),
        "excess_length_per_sweep_m": finite_or_none(excess),
        "folds_times_length_m": None,
    }
    if out["length_m"] is not None:
        counts = np.array(out["fold_counts"], dtype=np.float64)  # None -> NaN
        out["folds_times_length_m"] = float(np.nanmean(counts) * out["length_m"])
    else:
        out["reason"] = (
            "no sweep with a fold reversal on the inlet bed"
            if per_sweep else "no complete arm sweep with tow on the inlet bed"
        )
    return out
