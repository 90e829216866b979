"""Bend displacement: does tow move outwards as it turns the bend?

The study group's estimate: if the tow were an incompressible block that switches from plug
flow down the inlet to rigid rotation in the bend, area conservation would carry material from
radius r at the bend entry out to

    r' = sqrt((a + b) r - a b)

(largest shift at r = (a + b) / 2). A compressible tow can instead compact at the inner wall and
turn more nearly circumferentially. Every segment is a tracer: between consecutive frames the
analyser finds where its centre crosses into the bend (y = 0 going down, x < 0: radius |x|), the
bottom of the bend (x = 0, y < 0: radius |y|) and the bend exit (y = 0 going up, x > 0: radius
x), interpolating linearly between the two frames. For tracers seen at entry and at the bottom
it reports radius later against radius at entry beside the prediction, binned across the duct,
and kappa, the least-squares factor of the measured radial shift on the predicted one (1: the
incompressible block; 0: purely circumferential motion).
"""

from __future__ import annotations

import numba
import numpy as np

from plaiting.geometry import JBoxGeometry

from .common import finite_or_none, null_result, to_list

ENTRY, BOTTOM, EXIT = 0, 1, 2


@numba.njit(cache=True)
def crossing_kernel(prev_ids, prev_pos, cur_ids, cur_pos):
    """Bend crossings of segments present in two consecutive frames.

    prev_ids (n,), cur_ids (m,) ascending int ids; prev_pos (n, 2), cur_pos (m, 2) m.
    Returns (ids (k,), kind (k,) ENTRY / BOTTOM / EXIT, radius (k,) m, frac (k,) position of
    the crossing between the frames in [0, 1]).
    """
    n = prev_ids.shape[0]
    m = cur_ids.shape[0]
    cap = min(n, m)
    ids = np.empty(cap, dtype=np.int64)
    kind = np.empty(cap, dtype=np.int64)
    rad = np.empty(cap)
    frac = np.empty(cap)
    k = 0
    i = 0
    j = 0
    while i < n and j < m:
        if prev_ids[i] < cur_ids[j]:
            i += 1
            continue
        if prev_ids[i] > cur_ids[j]:
            j += 1
            continue
        px, py = prev_pos[i, 0], prev_pos[i, 1]
        cx, cy = cur_pos[j, 0], cur_pos[j, 1]
        kd = -1
        if py >= 0.0 and cy < 0.0 and px < 0.0 and cx < 0.0:
            f = py / (py - cy)
            r = -(px + f * (cx - px))
            kd = ENTRY
        elif px < 0.0 and cx >= 0.0 and py < 0.0 and cy < 0.0:
            f = -px / (cx - px)
            r = -(py + f * (cy - py))
            kd = BOTTOM
        elif py < 0.0 and cy >= 0.0 and px > 0.0 and cx > 0.0:
            f = -py / (cy - py)
            r = px + f * (cx - px)
            kd = EXIT
        if kd >= 0 and k < cap:
            ids[k] = prev_ids[i]
            kind[k] = kd
            rad[k] = r
            frac[k] = f
            k += 1
        i += 1
        j += 1
    return ids[:k], kind[:k], rad[:k], frac[:k]


def crossing_numpy(prev_ids, prev_pos, cur_ids, cur_pos):
    """Plain numpy version of :func:`crossing_kernel` (same arguments, same result)."""
    common, ia, ib = np.intersect1d(prev_ids, cur_ids, assume_unique=True, return_indices=True)
    px, py = prev_pos[ia, 0], prev_pos[ia, 1]
    cx, cy = cur_pos[ib, 0], cur_pos[ib, 1]
    with np.errstate(invalid="ignore", divide="ignore"):
        f_e = py / (py - cy)
        f_b = -px / (cx - px)
        f_x = -py / (cy - py)
    entry = (py >= 0) & (cy < 0) & (px < 0) & (cx < 0)
    bottom = ~entry & (px < 0) & (cx >= 0) & (py < 0) & (cy < 0)
    exit_ = ~entry & ~bottom & (py < 0) & (cy >= 0) & (px > 0) & (cx > 0)
    kind = np.where(entry, ENTRY, np.where(bottom, BOTTOM, np.where(exit_, EXIT, -1)))
    frac = np.where(entry, f_e, np.where(bottom, f_b, f_x))
    rad = np.where(entry, -(px + f_e * (cx - px)),
                   np.where(bottom, -(py + f_b * (cy - py)), px + f_x * (cx - px)))
    ok = kind >= 0
    return common[ok].astype(np.int64), kind[ok].astype(np.int64), rad[ok], frac[ok]


def incompressible_radius(r: np.ndarray, a: float, b: float) -> np.ndarray:
    """Radius (m) that material entering the bend at r (m) reaches if the tow is incompressible."""
    return np.sqrt((a + b) * np.asarray(r, np.float64) - a * b)


class BendTracer:
    """Collects the first entry, bottom and exit radius (m) and time (s) of each segment id."""

    def __init__(self) -> None:
        self.r = np.full((0, 3), np.nan)
        self.t = np.full((0, 3), np.nan)
        self._prev = None

    def _grow(self, n: int) -> None:
        if n > len(self.r):
            k = max(n, 2 * len(self.r))
            r = np.full((k, 3), np.nan)
            t = np.full((k, 3), np.nan)
            r[: len(self.r)] = self.r
            t[: len(self.t)] = self.t
            self.r, self.t = r, t

    def add(self, t_s: float, seg_id: np.ndarray, position: np.ndarray) -> None:
        """Feed frames in time order: ids (n,) ascending, positions (n, 2) m."""
        ids = np.asarray(seg_id, np.int64)
        pos = np.ascontiguousarray(position, dtype=np.float64)
        if self._prev is not None and len(ids):
            t0, pid, ppos = self._prev
            eid, kind, rad, frac = crossing_kernel(pid, ppos, ids, pos)
            if len(eid):
                self._grow(int(eid.max()) + 1)
                fresh = np.isnan(self.r[eid, kind])
                self.r[eid[fresh], kind[fresh]] = rad[fresh]
                self.t[eid[fresh], kind[fresh]] = t0 + frac[fresh] * (t_s - t0)
        self._prev = (t_s, ids, pos)


def bend_displacement(r_entry: np.ndarray, r_later: np.ndarray, geom: JBoxGeometry,
                      n_bins: int = 5, r_exit: np.ndarray | None = None,
                      max_listed: int = 2000) -> dict:
    """Compare radius later (m) with radius at entry (m), (n,) arrays of matched tracers."""
    a, b = geom.a, geom.b
    ok = np.isfinite(r_entry) & np.isfinite(r_later)
    ok &= (r_entry >= a) & (r_entry <= b)
    keys = ("kappa", "n_tracers")
    if ok.sum() < 2:
        out = null_result(f"{int(ok.sum())} tracer(s) reached the bottom of the bend", keys)
        out["n_tracers"] = int(ok.sum())
        return out
    r0, r1 = r_entry[ok], r_later[ok]
    pred = incompressible_radius(r0, a, b)
    dp, dm = pred - r0, r1 - r0
    den = float(np.sum(dp * dp))
    edges = np.linspace(a, b, n_bins + 1)
    idx = np.clip(np.digitize(r0, edges) - 1, 0, n_bins - 1)
    counts = np.bincount(idx, minlength=n_bins)
    with np.errstate(invalid="ignore"):
        mean_later = np.bincount(idx, r1, n_bins) / counts
    centres = 0.5 * (edges[1:] + edges[:-1])
    out = {
        "kappa": finite_or_none(np.sum(dm * dp) / den) if den > 0 else None,
        "n_tracers": int(ok.sum()),
        "mean_shift_m": float(np.mean(dm)),
        "predicted_mean_shift_m": float(np.mean(dp)),
        "rms_from_prediction_m": float(np.sqrt(np.mean((r1 - pred) ** 2))),
        "rms_from_no_shift_m": float(np.sqrt(np.mean(dm**2))),
        "bin_r_entry_m": centres.tolist(),
        "bin_r_later_m": to_list(mean_later),
        "bin_predicted_m": incompressible_radius(centres, a, b).tolist(),
        "bin_counts": counts.astype(int).tolist(),
        "r_entry_m": r0[:max_listed].tolist(),
        "r_later_m": r1[:max_listed].tolist(),
    }
    if r_exit is not None:
        re = r_exit[ok]
        fin = np.isfinite(re)
        out["n_exited"] = int(fin.sum())
        out["mean_exit_shift_m"] = float(np.mean(re[fin] - r0[fin])) if fin.any() else None
    if out["kappa"] is None:
        out["reason"] = "predicted shift is zero for every tracer (all at the walls)"
    return out
