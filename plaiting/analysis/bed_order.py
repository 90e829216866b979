"""Spatial layer order in the box, lift depth and out-of-sequence lengths at pull-off.

A single strand always leaves in the order it was laid (it is one chain), so the order that can
be out of sequence is the spatial one. In a plug-flowing outlet bed the earliest-laid tow is on
top: laid time increases with depth below the bed surface. Per frame, for the segments in the
outlet duct below the bed surface (the fitted surface line of :mod:`.bed_tilt`; depth measured
along the outlet axis, vertically), the analyser gives Kendall's tau-b between depth and laid
time (``scipy.stats.kendalltau``; +1 in plug order) and the fraction of pairs inverted
(discordant among the pairs untied in both). In the inlet column the latest-laid tow is on top:
the same measures over a horizontal section of the inlet duct, with depth below the inlet's top
of tow, are reported with the sign turned so that +1 is again plug order.

Lift depth: each pulled segment's depth below the bed surface in the last frame in which it was
still in the bed (pulled from the top: about 0; dragged up through overlying tow: > 0). Its
out-of-sequence length: the metres of laid tow between it and the nearest (in arc length) tow
on the bed surface at that frame (within ``surface_band_m`` of the surface line): 0 for a
segment pulled from the surface, otherwise how much tow, in laid order, lies between the
surface and it. The distribution's quantiles and peaks (of a histogram on log-spaced bins) are
set beside the two quanta the study group named: the scrumple (fold) length and the tow laid
per arm sweep, U t_p / 2.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import find_peaks
from scipy.stats import kendalltau

from plaiting.geometry import AS_BUILT, BEND, INLET, OUTLET, JBoxGeometry

from .common import finite_or_none


def _tied_pairs(v: np.ndarray) -> int:
    _, c = np.unique(v, return_counts=True)
    return int((c * (c - 1) // 2).sum())


def order_stats(depth: np.ndarray, laid: np.ndarray) -> tuple[float, float, int]:
    """(tau_b, inverted pair fraction, n) of (n,) depth against (n,) laid time.

    tau_b by scipy; the inverted (discordant) pairs follow from it: with n0 pairs, n1 tied in
    depth, n2 tied in laid time, n3 tied in both, concordant - discordant = tau_b
    sqrt((n0 - n1)(n0 - n2)) and concordant + discordant = n0 - n1 - n2 + n3. NaN when n < 2
    or either is constant."""
    depth = np.asarray(depth, dtype=float)
    laid = np.asarray(laid, dtype=float)
    n = len(depth)
    if n < 2:
        return float("nan"), float("nan"), n
    res = kendalltau(depth, laid)
    tau = float(res.statistic)
    if not math.isfinite(tau):
        return float("nan"), float("nan"), n
    n0 = n * (n - 1) // 2
    n1, n2 = _tied_pairs(depth), _tied_pairs(laid)
    n3 = _tied_pairs(depth + 1j * laid)
    untied = n0 - n1 - n2 + n3
    s = tau * math.sqrt(float(n0 - n1) * float(n0 - n2))
    return tau, float((untied - s) / 2.0 / untied) if untied else float("nan"), n


def inverted_fraction_bruteforce(depth: np.ndarray, laid: np.ndarray) -> float:
    """The inverted pair fraction by the O(n^2) pair sum (for checks)."""
    d = np.sign(np.subtract.outer(depth, depth))
    t = np.sign(np.subtract.outer(laid, laid))
    iu = np.triu_indices(len(depth), 1)
    p = (d * t)[iu]
    return float(np.sum(p < 0) / np.sum(p != 0))


def bed_depths(position: np.ndarray, geom: JBoxGeometry, slope: float,
               intercept_m: float) -> np.ndarray:
    """(n,) depth (m) below the outlet bed surface y = intercept + slope x of each segment
    centre in position (n, 2): NaN outside the outlet duct or above the surface."""
    depth = (intercept_m + slope * position[:, 0]) - position[:, 1]
    ok = (geom.region_of(position, **AS_BUILT) == OUTLET) & (depth >= 0)
    return np.where(ok, depth, np.nan)


def inlet_depths(position: np.ndarray, geom: JBoxGeometry, section_m: float,
                 top_m: float) -> np.ndarray:
    """(n,) depth below the inlet's top of tow ``top_m`` for segments of the inlet duct in the
    horizontal section [top - section, top]; NaN elsewhere."""
    depth = top_m - position[:, 1]
    ok = (geom.region_of(position, **AS_BUILT) == INLET) & (depth >= 0) & (depth <= section_m)
    return np.where(ok, depth, np.nan)


def inlet_column_top(position: np.ndarray, geom: JBoxGeometry, bin_m: float = 0.02,
                     threshold: float = 0.3) -> float:
    """Top of the packed inlet column (m), NaN when the inlet is empty.

    The inlet segments' heights are counted in bins of ``bin_m``; a bin is packed when it holds
    at least ``threshold`` times the 80th percentile of the non-empty bins, and the top is the
    upper edge of the highest packed bin whose lower neighbour is packed too, so the strand
    still falling from the arm (one segment per bin) does not count."""
    y = position[geom.region_of(position, **AS_BUILT) == INLET, 1]
    if y.size < 4:
        return float("nan")
    edges = np.arange(0.0, geom.inlet_height_m + bin_m, bin_m)
    c, _ = np.histogram(y, edges)
    full = c[c > 0]
    dense = c >= max(threshold * np.percentile(full, 80), 2)
    ok = dense.copy()
    ok[1:] &= dense[:-1]
    k = np.nonzero(ok)[0]
    return float(edges[k[-1] + 1]) if k.size else float("nan")


def front_depths(position: np.ndarray, geom: JBoxGeometry, section_m: float,
                 bin_m: float = 0.02, threshold: float = 0.3) -> tuple[np.ndarray, float]:
    """Depth along the tow's path (centreline s) behind the front of the packed tow, for a box
    with no outlet bed (the tow is drawn out of the bend or a low outlet as a strand).

    The front is found like the inlet top: segments of the bend and outlet counted in bins of
    s, the front is the far edge of the last packed bin (with a packed bin before it). In an
    outlet bed this depth is the depth along the outlet axis. Returns ((n,) depth, NaN outside
    [0, section_m] or before the bend; front s in m)."""
    s, _ = geom.centreline_coords(position, **AS_BUILT)
    reg = geom.region_of(position, **AS_BUILT)
    m = (reg == BEND) | (reg == OUTLET)
    if m.sum() < 4:
        return np.full(len(s), np.nan), float("nan")
    edges = np.arange(geom.inlet_height_m, float(np.nanmax(s[m])) + 2 * bin_m, bin_m)
    c, _ = np.histogram(s[m], edges)
    full = c[c > 0]
    dense = c >= max(threshold * np.percentile(full, 80), 2)
    ok = dense.copy()
    ok[1:] &= dense[:-1]
    k = np.nonzero(ok)[0]
    if not k.size:
        return np.full(len(s), np.nan), float("nan")
    front = float(edges[k[-1] + 1])
    depth = front - s
    keep = m & (depth >= 0) & (depth <= section_m)
    return np.where(keep, depth, np.nan), front


class LiftTracker:
    """Per segment, the depth and surface distance of the last frame it was in the bed.

    Feed frames in time order with :meth:`add`; ``depth`` (n_seg,) and ``oos_m`` (n_seg,)
    then hold, per segment id, its last in-bed depth and out-of-sequence length (NaN: never
    seen in the bed).
    """

    def __init__(self, arc_m: np.ndarray, surface_band_m: float) -> None:
        self.arc = np.asarray(arc_m, dtype=float)
        self.band = float(surface_band_m)
        self.depth = np.full(len(self.arc), np.nan)
        self.oos_m = np.full(len(self.arc), np.nan)
        self.t_last = np.full(len(self.arc), np.nan)

    def add(self, t_s: float, seg_id: np.ndarray, depth: np.ndarray) -> None:
        """seg_id (n,) ids of a frame and their bed depths (n,) (NaN: not in the bed)."""
        ok = np.isfinite(depth) & (seg_id < len(self.arc))
        if not ok.any():
            return
        ids, d = seg_id[ok], depth[ok]
        surf = np.sort(self.arc[ids[d <= self.band]])
        a = self.arc[ids]
        if len(surf):
            j = np.searchsorted(surf, a)
            lo = surf[np.clip(j - 1, 0, len(surf) - 1)]
            hi = surf[np.clip(j, 0, len(surf) - 1)]
            oos = np.minimum(np.abs(a - lo), np.abs(a - hi))
        else:
            oos = np.full(len(a), np.nan)
        self.depth[ids] = d
        self.oos_m[ids] = oos
        self.t_last[ids] = t_s


def distribution(values_m: np.ndarray, lo_m: float, n_bins: int = 24) -> dict:
    """Quantiles (m) and histogram peaks of the out-of-sequence lengths above ``lo_m`` (one
    segment: shorter is "in sequence"). Counts are fractional (each length spread over one
    segment). Peaks: local maxima of counts on log-spaced bins
    (scipy find_peaks, prominence >= 2 counts and >= 5 % of the largest bin), by height."""
    v = np.asarray(values_m, dtype=float)
    v = v[np.isfinite(v)]
    n_all = len(v)
    q = {f"p{p}": finite_or_none(np.percentile(v, p)) if n_all else None
         for p in (50, 75, 90, 95, 99)}
    big = v[v > 1.5 * lo_m]  # one segment apart is the next segment: in sequence
    out = {"n": int(n_all), "fraction_in_sequence": (float(1 - len(big) / n_all)
                                                     if n_all else None),
           "quantiles_m": q, "n_out_of_sequence": int(len(big)), "peaks_m": [],
           "edges_m": [], "counts": []}
    if len(big) < 3:
        return out
    edges = np.geomspace(lo_m, max(float(big.max()) * 1.01, 2 * lo_m), n_bins + 1)
    # lengths come in whole segments: spread each over +-lo_m / 2 (its own segment) so that
    # log bins narrower than a segment do not show the quantisation as peaks
    cdf = np.clip((edges[None, :] - (big[:, None] - lo_m / 2)) / lo_m, 0, 1).sum(axis=0)
    counts = np.diff(cdf)
    padded = np.concatenate([[0], counts, [0]])
    pk, props = find_peaks(padded, prominence=max(2.0, 0.05 * counts.max()))
    order = np.argsort(-counts[pk - 1])
    centres = np.sqrt(edges[:-1] * edges[1:])
    out["peaks_m"] = [float(centres[pk[i] - 1]) for i in order]
    out["edges_m"] = edges.tolist()
    out["counts"] = [float(c) for c in counts]
    return out


def quantum_match(values_m: np.ndarray, quantum_m: float | None, lo_m: float,
                  width: float = 0.25) -> dict | None:
    """Share of the out-of-sequence lengths (> lo_m) within +-``width`` of a multiple k Q
    (k = 1..3) of the quantum Q, and the share a log-uniform spread over the same range would
    put there (the no-quantisation reference)."""
    if quantum_m is None or not quantum_m > 0:
        return None
    v = np.asarray(values_m, dtype=float)
    v = v[np.isfinite(v) & (v > 1.5 * lo_m)]
    if len(v) == 0:
        return {"quantum_m": quantum_m, "share_near": None, "share_log_uniform": None}
    near = np.zeros(len(v), bool)
    lo, hi = float(v.min()), float(v.max())
    ref = 0.0
    for k in (1, 2, 3):
        a, b = k * quantum_m * (1 - width), k * quantum_m * (1 + width)
        near |= (v >= a) & (v <= b)
        a2, b2 = max(a, lo), min(b, hi)
        if b2 > a2 and hi > lo:
            ref += math.log(b2 / a2) / math.log(hi / lo)
    return {"quantum_m": float(quantum_m), "share_near": float(near.mean()),
            "share_log_uniform": float(min(ref, 1.0))}


def _mean_std_halves(v: np.ndarray) -> dict:
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"mean": None, "std": None, "halves": None, "n_frames": 0}
    h = len(v) // 2
    halves = [finite_or_none(v[:h].mean()) if h else None, finite_or_none(v[h:].mean())]
    return {"mean": float(v.mean()), "std": float(v.std()), "halves": halves,
            "n_frames": int(len(v))}


NO_BED = "not measured: no frame has an outlet bed"
FRONT = "the order behind the tow's front, measured for want of an outlet bed"
NO_INLET = "not measured: no frame has an inlet section of 20 segments or more"


def summarise_bed_order(rows: np.ndarray, lifts: LiftTracker, pulled_time_s: np.ndarray,
                        segment_length_m: float, scrumple_m: float | None,
                        layer_m: float | None, on_bed: np.ndarray | None = None,
                        laid_time_s: np.ndarray | None = None,
                        own_from_s: float | None = None) -> dict:
    """The run's bed-order keys for ``layer_order``.

    rows (F, 5): per frame t, bed tau, bed inverted fraction, inlet tau, inlet inverted
    fraction (NaN: too few segments); only frames from the first pull-off on count. Spread:
    std over frames and the means of the first and second half of the frames (a time-window
    spread; frames are correlated). ``on_bed`` (F,) bool: whether a frame's order was measured
    in an outlet bed (else behind the tow's front); when no counted frame was, the bed keys
    are None with ``<key>_reason`` and the front's order is in ``front_kendall_tau``
    and ``front_inverted_pair_fraction`` (a short run has no bed to order).

    ``own_from_s`` (a run started from a state at that time, s) with ``laid_time_s`` (n_seg,):
    ``own_tow`` then holds the lift depth and the out-of-sequence lengths again over the
    pulled segments laid at or after it, the tow laid under the run's own settings (a fork's
    first pulls are tow laid before it)."""
    pulled = np.isfinite(np.asarray(pulled_time_s, float))
    on_bed = np.ones(len(rows), bool) if on_bed is None else np.asarray(on_bed, bool)
    if pulled.any():  # the bed's order matters from the first pull-off on
        keep = rows[:, 0] >= float(np.nanmin(np.asarray(pulled_time_s, float)))
        rows, on_bed = rows[keep], on_bed[keep]
    no_bed = not on_bed.any()
    front = None
    if no_bed:  # what was measured is the front's order: kept under its own name
        front = rows[:, 1:3].copy()
        rows = rows.copy()
        rows[:, 1:3] = np.nan
    bt, bi = _mean_std_halves(rows[:, 1]), _mean_std_halves(rows[:, 2])
    it, ii = _mean_std_halves(rows[:, 3]), _mean_std_halves(rows[:, 4])
    out = {
        "bed_kendall_tau": bt["mean"], "inverted_pair_fraction": bi["mean"],
        "inlet_kendall_tau": it["mean"], "inlet_inverted_pair_fraction": ii["mean"],
        "bed_order": {"bed_tau": bt, "bed_inverted": bi, "inlet_tau": it,
                      "inlet_inverted": ii, "series_t": rows[:, 0].tolist(),
                      "bed_tau_series": [finite_or_none(x) for x in rows[:, 1]],
                      "inlet_tau_series": [finite_or_none(x) for x in rows[:, 3]]},
    }
    if no_bed:
        ft, fi = _mean_std_halves(front[:, 0]), _mean_std_halves(front[:, 1])
        out["front_kendall_tau"], out["front_inverted_pair_fraction"] = ft["mean"], fi["mean"]
        out["front_kendall_tau_note"] = FRONT
        out["bed_kendall_tau_reason"] = out["inverted_pair_fraction_reason"] = NO_BED
        out["bed_order"].update({"front_tau": ft, "front_inverted": fi,
                                 "front_tau_series": [finite_or_none(x) for x in front[:, 0]],
                                 "reason": NO_BED})
    elif bt["mean"] is None:
        out["bed_order"]["reason"] = "no frame with an outlet bed of 20 segments or more"
    if it["mean"] is None:
        out["inlet_kendall_tau_reason"] = out["inlet_inverted_pair_fraction_reason"] = NO_INLET
    n = min(len(pulled), len(lifts.depth))
    sel = pulled[:n] & np.isfinite(lifts.depth[:n])
    out.update(_pulled_figures(lifts, sel, segment_length_m, scrumple_m, layer_m))
    if own_from_s is not None and laid_time_s is not None:
        laid = np.asarray(laid_time_s, float)[:n]
        own = sel & (np.nan_to_num(laid, nan=-np.inf) >= own_from_s)
        out["own_tow"] = {"laid_from_s": float(own_from_s),
                          **_pulled_figures(lifts, own, segment_length_m, scrumple_m,
                                            layer_m)}
    return out


def _pulled_figures(lifts: LiftTracker, sel: np.ndarray, segment_length_m: float,
                    scrumple_m: float | None, layer_m: float | None) -> dict:
    """``lift_depth_m`` and ``out_of_sequence_m`` over the segments ``sel`` (n,) marks."""
    n = len(sel)
    d, oos = lifts.depth[:n][sel], lifts.oos_m[:n][sel]
    out = {}
    if len(d):
        edges = np.linspace(0.0, max(float(d.max()), segment_length_m) * 1.0001, 31)
        counts, _ = np.histogram(d, edges)
        out["lift_depth_m"] = {"mean": float(d.mean()), "p50": float(np.median(d)),
                               "p95": float(np.percentile(d, 95)), "max": float(d.max()),
                               "n": int(len(d)),
                               "histogram": {"edges_m": edges.tolist(),
                                             "counts": counts.astype(int).tolist()}}
    else:
        out["lift_depth_m"] = {"mean": None, "p95": None, "max": None, "n": 0,
                               "reason": "no pulled segment was seen in the outlet bed"}
    dist = distribution(oos, segment_length_m)
    dist["quanta"] = {"scrumple": quantum_match(oos, scrumple_m, segment_length_m),
                      "plaiting_layer": quantum_match(oos, layer_m, segment_length_m)}
    out["out_of_sequence_m"] = dist
    return out
