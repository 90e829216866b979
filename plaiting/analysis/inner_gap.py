"""Inner-wall gap: where along the inner wall of the bend and the outlet the tow has let go.

The inner wall runs from the foot of the inlet's inner wall (x = -a, y = 0) round the bend
(r = a, theta from -pi to 0) and up the outlet's inner wall (x = +a) to the bed surface. It is
cut into stations of equal length along the wall (u, metres from the foot of the inlet). At a
station the clearance is the distance from the wall to the nearest tow surface in the duct's
cross-section there: min(r) - a - t/2 in the bend, min(x) - a - t/2 in the outlet, over
points spread along the segments' axes. A station is in contact when its clearance is at most
``contact_tol_m`` (one tow thickness by default: sampling along the axis misses the end caps
and a packing is rough on that scale), in a gap when tow fills at least ``min_fill`` (10 %)
of the station's cross-section but stays further away, and empty otherwise (the bend not filled
yet, a stray segment, the outlet above the bed); empty stations count towards neither.

Per frame: the fraction of the bend's inner wall in a gap, the same for the outlet wall below
the bed and for both together, the largest clearance over gap stations (``max_m``, the gap's
width normal to the wall, as the study group sketched it) and the longest run of adjacent gap
stations along the wall (``longest_m``).

A run in which no frame has an outlet bed has no inner gap to report: the tow has not packed
through the bend, so the clearance from the inner wall is the box still filling (the first
tow lies against the outer wall), not tow that let go. Its run values are None, the per-frame
series too, with the ``reason``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plaiting.geometry import JBoxGeometry

from .common import POINTS_PER_SEGMENT, TowShape, sample_points, series_stats, to_list


@numba.njit(cache=True)
def clearance_kernel(points, a, b, ds, n_bend, n_out, radius, reach):
    """Smallest clearance (m) between the inner wall and tow per wall station.

    points (n, 2) m on segment axes; a, b the inner and outer radius (m); ds station length
    (m); n_bend stations round the bend (u = a (theta + pi)), then n_out up the outlet wall
    (u = pi a + y); radius the capsule radius (m); reach: points up to this far inside the
    wall still count (overlaps). Returns ((n_bend + n_out,) float64 clearance, +inf where no
    tow; (n_bend + n_out,) int64 number of points in each station's cross-section).
    """
    out = np.full(n_bend + n_out, np.inf)
    count = np.zeros(n_bend + n_out, dtype=np.int64)
    for k in range(points.shape[0]):
        x = points[k, 0]
        y = points[k, 1]
        if y < 0.0:
            r = math.sqrt(x * x + y * y)
            if r < a - reach or r > b:
                continue
            u = a * (math.atan2(y, x) + math.pi)
            i = int(math.floor(u / ds))
            if i < 0 or i >= n_bend:
                continue
            c = r - a - radius
        else:
            if x < a - reach or x > b:
                continue
            i = int(math.floor(y / ds))
            if i < 0 or i >= n_out:
                continue
            i += n_bend
            c = x - a - radius
        count[i] += 1
        if c < out[i]:
            out[i] = c
    return out, count


def clearance_numpy(points, a, b, ds, n_bend, n_out, radius, reach):
    """Plain numpy version of :func:`clearance_kernel` (same arguments, same result)."""
    x = points[:, 0]
    y = points[:, 1]
    out = np.full(n_bend + n_out, np.inf)
    count = np.zeros(n_bend + n_out, dtype=np.int64)
    r = np.hypot(x, y)
    bend = (y < 0) & (r >= a - reach) & (r <= b)
    u = a * (np.arctan2(y, x) + math.pi)
    ib = np.floor(u / ds).astype(np.int64)
    bend &= (ib >= 0) & (ib < n_bend)
    np.minimum.at(out, ib[bend], (r - a - radius)[bend])
    outl = (y >= 0) & (x >= a - reach) & (x <= b)
    io = np.floor(y / ds).astype(np.int64)
    outl &= (io >= 0) & (io < n_out)
    np.minimum.at(out, io[outl] + n_bend, (x - a - radius)[outl])
    np.add.at(count, ib[bend], 1)
    np.add.at(count, io[outl] + n_bend, 1)
    return out, count


def longest_run(flags: np.ndarray) -> int:
    """Length of the longest run of True in a (n,) boolean array."""
    if not flags.any():
        return 0
    d = np.diff(np.concatenate([[0], flags.astype(np.int8), [0]]))
    starts = np.nonzero(d == 1)[0]
    ends = np.nonzero(d == -1)[0]
    return int((ends - starts).max())


def inner_gap_frame(position, angle, geom: JBoxGeometry, tow: TowShape, bed_height_m: float,
                    station_m: float | None = None, contact_tol_m: float | None = None,
                    min_fill: float = 0.1) -> dict:
    """Gap along the inner wall in one frame.

    position (n, 2) m, angle (n,) rad; bed_height_m: top of the outlet bed at the inner wall
    (m; NaN or <= 0 leaves the outlet part out); min_fill: least tow area fraction of a
    station's cross-section for the station to count as filled. Returns fraction_of_bend,
    fraction_of_outlet, fraction_of_wall (NaN where that part is mostly empty), max_m,
    longest_m, and per-station u_m (K,), clearance_m (K,) (inf where empty).
    """
    ds = max(tow.segment_length_m, 2.0 * tow.thickness_m) if station_m is None else station_m
    tol = tow.thickness_m if contact_tol_m is None else contact_tol_m
    a = geom.a
    n_bend = max(1, int(round(math.pi * a / ds)))
    ds_b = math.pi * a / n_bend
    top = bed_height_m if (bed_height_m is not None and math.isfinite(bed_height_m)) else 0.0
    top = min(max(top, 0.0), geom.outlet_height_m)
    n_out = int(math.floor(top / ds_b))
    pts = sample_points(position, angle, tow.segment_length_m, POINTS_PER_SEGMENT)
    c, cnt = clearance_kernel(pts, a, geom.b, ds_b, n_bend, n_out, tow.radius_m,
                              tow.thickness_m)
    # tow area in each station's cross-section against the area of the cross-section
    fill = cnt * (tow.area_m2 / POINTS_PER_SEGMENT) / (ds_b * geom.width_m)
    present = np.isfinite(c) & (fill >= min_fill)
    c = np.where(present, c, np.inf)
    gap = present & (c > tol)

    def frac(sl):
        p = present[sl].sum()
        n = present[sl].size
        return gap[sl].sum() / p if n and p >= 0.5 * n else float("nan")

    fb = frac(slice(0, n_bend))
    fo = frac(slice(n_bend, None))
    fw = frac(slice(None))
    return {
        "fraction_of_bend": fb,
        "fraction_of_outlet": fo,
        "fraction_of_wall": fw,
        "max_m": float(c[gap].max()) if gap.any() else (0.0 if present.any() else float("nan")),
        "longest_m": longest_run(gap) * ds_b if present.any() else float("nan"),
        "u_m": (np.arange(n_bend + n_out) + 0.5) * ds_b,
        "clearance_m": c,
    }


NO_BED = ("not measured: no frame has an outlet bed, so the tow has not packed through the "
          "bend and a clearance from its inner wall is the box filling, not a gap")


def summarise_inner_gap(t_s, fraction_of_bend, fraction_of_outlet, max_m, longest_m,
                        bed_frames=None) -> dict:
    """Run statistics of the per-frame gap measures, all (F,) arrays (NaN = not measured).

    ``bed_frames`` (F,) bool: the frames with an outlet bed; when given and none has one,
    nothing is measured (see the module docstring)."""
    if bed_frames is not None and not np.any(bed_frames):
        nan = np.full(len(np.asarray(t_s)), np.nan)
        fraction_of_bend = fraction_of_outlet = max_m = longest_m = nan
    fb = series_stats(t_s, fraction_of_bend)
    fo = series_stats(t_s, fraction_of_outlet)
    mx = series_stats(t_s, max_m)
    lg = series_stats(t_s, longest_m)
    out = {
        "fraction_of_bend": fb["mean"],
        "fraction_of_bend_std": fb["std"],
        "fraction_of_outlet": fo["mean"],
        "max_m": float(np.nanmax(max_m)) if mx["n_frames_used"] else None,
        "max_m_mean": mx["mean"],
        "longest_m_mean": lg["mean"],
        "n_frames_used": fb["n_frames_used"],
        "series_t": to_list(t_s),
        "fraction_of_bend_series": to_list(fraction_of_bend),
        "fraction_of_outlet_series": to_list(fraction_of_outlet),
        "max_m_series": to_list(max_m),
    }
    reasons = []
    if bed_frames is not None and not np.any(bed_frames):
        out["reason"] = NO_BED
        return out
    if fb["n_frames_used"] == 0:
        reasons.append("no frame with tow along at least half the bend's inner wall")
    if fo["n_frames_used"] == 0:
        reasons.append("no frame with an outlet bed along the inner wall")
    if reasons:
        out["reason"] = "; ".join(reasons)
    return out
