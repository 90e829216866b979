"""Kept curvature: does tow that went round the bend keep the bend's curvature?

The study group's suggestion: a block of tow that has been round the bend has acquired its
curvature, and left alone it curls on in a continuation of the J. In the chain, the shape a
piece of tow returns to when unloaded is set by its springs' rest angles: for the elastic tow
they are the crimp's (which averages to no curvature over a wavelength), for the plastic tow
they are the crimp plus the set (``/tow/rest_angle_rad`` holds the current rest angles).

For the segments in a region (the outlet, the bend) the kept curvature is the mean rest angle
per link over the joints whose two segments are both in the region, over the link length:
kappa_kept = -mean(rest) / l (1/m). The minus sign and the id order are pymunk's spring
convention (rest = angle_{i-1} - angle_i, :func:`dem.hinges.relative_angles`) and the chain's
(ids rise against the direction of travel); the same formula on the actual relative angles of
the segments in the bend gives the bend's own curvature kappa_bend there, so the ratio
kappa_kept(outlet) / kappa_bend is sign-safe: 1 keeps all of the bend's curvature, 0 none.
The bend's centreline curvature 2 / (a + b) is reported beside it.
"""

from __future__ import annotations

import math

import numpy as np

from dem.hinges import relative_angles
from plaiting.geometry import AS_BUILT, BEND, OUTLET, JBoxGeometry


def mean_curvature(seg_id: np.ndarray, angle: np.ndarray, in_region: np.ndarray,
                   ell: float, per_joint: np.ndarray | None = None) -> tuple[float, int]:
    """(-mean over joints in the region of per_joint (default: the relative angles) / l, count).

    seg_id (n,) ascending, angle (n,), in_region (n,) bool; per_joint (max id + 1,) indexed
    by joint id (the rest angles)."""
    ids, rel = relative_angles(seg_id, angle)
    if len(ids) == 0:
        return math.nan, 0
    pos = np.searchsorted(seg_id, ids)
    both = in_region[pos] & in_region[pos - 1]
    if not np.any(both):
        return math.nan, 0
    vals = rel[both] if per_joint is None else per_joint[ids[both]]
    return float(-np.mean(vals) / ell), int(np.count_nonzero(both))


def kept_curvature(frame: dict, rest_angle_rad: np.ndarray, geom: JBoxGeometry,
                   ell: float) -> dict:
    """Kept and actual curvature in the bend and the outlet of one frame (see module doc)."""
    seg, pos, ang = frame["seg_id"], frame["position_m"], frame["angle_rad"]
    reg = geom.region_of(pos, **AS_BUILT)
    rest = np.asarray(rest_angle_rad, float)
    keep = seg < len(rest)
    seg, pos, ang, reg = seg[keep], pos[keep], ang[keep], reg[keep]
    k_bend, n_bend = mean_curvature(seg, ang, reg == BEND, ell)
    k_kept_bend, _ = mean_curvature(seg, ang, reg == BEND, ell, rest)
    k_kept_out, n_out = mean_curvature(seg, ang, reg == OUTLET, ell, rest)
    k_out, _ = mean_curvature(seg, ang, reg == OUTLET, ell)
    ratio = k_kept_out / k_bend if np.isfinite(k_bend) and k_bend != 0 else math.nan
    return {
        "bend_curvature_per_m": k_bend, "bend_joints": n_bend,
        "kept_in_bend_per_m": k_kept_bend,
        "outlet_curvature_per_m": k_out,
        "kept_in_outlet_per_m": k_kept_out, "outlet_joints": n_out,
        "kept_over_bend": ratio,
        "centreline_curvature_per_m": 2.0 / (geom.a + geom.b),
    }
