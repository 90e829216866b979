"""Layer order: is the tow pulled off in the order it was laid?

Over the segments pulled off so far, laid order is tow order (segment id, increasing laid time)
and pulled order is increasing pulled time (ties, segments pulled in the same step, kept in id
order). Three measures:

- Kendall's tau-b between laid time and pulled time: 1 when pulled in laid order, -1 reversed.
  Computed in O(n log n) by scipy's ``kendalltau`` (Knight's algorithm), checked against the
  O(n^2) pair sum.
- The fraction out of sequence: 1 - (longest increasing subsequence of ids in pulled order) / n,
  the smallest share of pulls that must be taken out for the rest to be in order (a block
  pulled early counts its own length, not the stretch it jumped).
- Offsets: out-of-sequence pulls that are consecutive both in pulled order and in id form one
  dislocation; its offset is the arc length between where it sits on the tow and where the
  in-sequence pulling had got to (arc of the block's first segment minus arc of the last
  in-sequence pull before it, minus one segment; positive = pulled early from further along
  the tow, negative = left behind). Their distribution shows whether dislocations come in
  scrumple-length (~10 cm) or plaiting-layer (~2.5 m at plant scale) quanta
  (docs/towline.md, "Results").
"""

from __future__ import annotations

import math

import numba
import numpy as np
from scipy.stats import kendalltau

from .common import finite_or_none, null_result


def kendall_tau(x: np.ndarray, y: np.ndarray) -> float:
    """Kendall's tau-b of two (n,) arrays in O(n log n) (``scipy.stats.kendalltau``); NaN when
    n < 2 or one is constant."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if len(x) < 2:
        return float("nan")
    return float(kendalltau(x, y).statistic)


def kendall_tau_bruteforce(x: np.ndarray, y: np.ndarray) -> float:
    """Kendall's tau-b by the O(n^2) sum over pairs (plain numpy; for checks)."""
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    n = len(x)
    iu = np.triu_indices(n, 1)
    sx = np.sign(x[:, None] - x[None, :])[iu]
    sy = np.sign(y[:, None] - y[None, :])[iu]
    n0 = len(sx)
    den = math.sqrt(float(n0 - np.sum(sx == 0)) * float(n0 - np.sum(sy == 0)))
    return float(np.sum(sx * sy) / den) if den else float("nan")


@numba.njit(cache=True)
def lis_kernel(v):
    """Mask (n,) of one longest strictly increasing subsequence of v (n,) int64 (patience)."""
    n = v.shape[0]
    tails = np.empty(n, dtype=np.int64)  # index into v of the tail of each pile
    prev = np.full(n, -1, dtype=np.int64)
    m = 0
    for i in range(n):
        lo = 0
        hi = m
        while lo < hi:
            mid = (lo + hi) // 2
            if v[tails[mid]] < v[i]:
                lo = mid + 1
            else:
                hi = mid
        if lo > 0:
            prev[i] = tails[lo - 1]
        tails[lo] = i
        if lo == m:
            m += 1
    mask = np.zeros(n, dtype=np.bool_)
    if m == 0:
        return mask
    k = tails[m - 1]
    while k >= 0:
        mask[k] = True
        k = prev[k]
    return mask


def lis_length_numpy(v: np.ndarray) -> int:
    """Length of the longest strictly increasing subsequence by O(n^2) dynamic programming."""
    v = np.asarray(v)
    n = len(v)
    if n == 0:
        return 0
    best = np.ones(n, dtype=np.int64)
    for i in range(1, n):
        smaller = v[:i] < v[i]
        if smaller.any():
            best[i] = best[:i][smaller].max() + 1
    return int(best.max())


def dislocations(pulled_ids: np.ndarray, in_seq: np.ndarray, arc_m: np.ndarray,
                 segment_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Offsets and lengths (m) of blocks pulled out of sequence.

    pulled_ids (n,) ids in pulled order; in_seq (n,) mask of the in-sequence pulls; arc_m the
    (S,) arc length of every segment. Returns ((k,) signed offsets, (k,) block lengths).
    """
    offsets = []
    lengths = []
    n = len(pulled_ids)
    last_in = -1
    i = 0
    first_in = int(np.argmax(in_seq)) if in_seq.any() else -1
    while i < n:
        if in_seq[i]:
            last_in = i
            i += 1
            continue
        j = i + 1
        while j < n and not in_seq[j] and pulled_ids[j] == pulled_ids[j - 1] + 1:
            j += 1
        start = arc_m[pulled_ids[i]]
        if last_in >= 0:
            off = start - arc_m[pulled_ids[last_in]] - segment_length_m
        elif first_in >= 0:
            off = start - arc_m[pulled_ids[first_in]] + segment_length_m
        else:
            off = float("nan")
        offsets.append(off)
        lengths.append((j - i) * segment_length_m)
        i = j
    return np.array(offsets, dtype=np.float64), np.array(lengths, dtype=np.float64)


def log_histogram(values: np.ndarray, lo: float, n_bins: int = 30) -> dict:
    """Histogram of |values| on log-spaced bins from lo to the largest value (edges, counts)."""
    v = np.abs(values[np.isfinite(values)])
    v = v[v > 0]
    if v.size == 0:
        return {"edges_m": [], "counts": []}
    hi = max(float(v.max()) * 1.01, lo * 2.0)
    edges = np.geomspace(lo, hi, n_bins + 1)
    counts, _ = np.histogram(np.clip(v, lo, None), edges)
    return {"edges_m": edges.tolist(), "counts": counts.astype(int).tolist()}


def layer_order(laid_time_s: np.ndarray, pulled_time_s: np.ndarray, arc_length_m: np.ndarray,
                segment_length_m: float, max_listed: int = 2000) -> dict:
    """Layer-order measures of a run from its (S,) per-segment tow arrays.

    pulled_time_s is NaN for segments still in the box; they are left out.
    """
    laid = np.asarray(laid_time_s, dtype=np.float64)
    pulled = np.asarray(pulled_time_s, dtype=np.float64)
    arc = np.asarray(arc_length_m, dtype=np.float64)
    ids = np.nonzero(np.isfinite(pulled))[0]
    keys = ("kendall_tau", "out_of_sequence_fraction", "n_pulled", "n_dislocations")
    if len(ids) < 2:
        r = null_result(f"only {len(ids)} segment(s) pulled off: order needs two", keys)
        r["n_pulled"] = int(len(ids))
        return r
    order = ids[np.lexsort((ids, pulled[ids]))]
    tau = kendall_tau(laid[ids], pulled[ids])
    in_seq = lis_kernel(order.astype(np.int64))
    n = len(order)
    offs, lens = dislocations(order, in_seq, arc, segment_length_m)
    out = {
        "kendall_tau": finite_or_none(tau),
        "out_of_sequence_fraction": float(1.0 - in_seq.sum() / n),
        "n_pulled": int(n),
        "n_out_of_sequence": int(n - in_seq.sum()),
        "n_dislocations": int(len(offs)),
        "offsets_m": [finite_or_none(v) for v in offs[:max_listed]],
        "block_lengths_m": [float(v) for v in lens[:max_listed]],
        "offsets_listed": int(min(len(offs), max_listed)),
        "offset_abs_median_m": finite_or_none(np.median(np.abs(offs))) if len(offs) else None,
        "offset_histogram": log_histogram(offs, segment_length_m),
    }
    if out["kendall_tau"] is None:
        out["reason"] = "pulled times all equal: tau undefined"
    return out
