"""Beds of known tilt, built from a frame's own folded chain, to measure a tilt estimator.

A bed tilt estimator is judged on beds whose tilt is known. Three kinds are built here, all
in the box's frame (see :mod:`plaiting.analysis.common`), as (position (n, 2) m, angle (n,)
rad) arrays of segments that :func:`plaiting.analysis.bed_tilt.bed_tilt_frame` reads:

- a **cut bed** (:func:`cut_bed`): the tow of the outlet side of a frame (every segment whose
  centre lies above the outlet, x in [a, b], the outlet duct and the bend beneath it) is
  lifted by ``lift_m`` and everything whose centre lies above the plane y = h + tan(alpha)
  (x - x_mid) is taken away. The surface is that plane, so the true tilt is alpha exactly;
  the interior is the run's own folded, compacted chain, but the surface is smoother than a
  free one (rough only on the scale of one segment: the ends of the cut segments);
- a **sheared bed** (:func:`shear_bed`): the same outlet side mapped by the shear
  y -> y + tan(alpha) (x - x_mid). A least-squares line through the sheared surface has the
  slope of the unsheared one plus tan(alpha) exactly, so the estimator's change of angle is
  known (atan(k0 + tan alpha) - atan(k0)) on the run's real, rough free surface, though its
  absolute tilt is not;
- a **folded stack** (:func:`folded_stack`): a synthetic plaited bed for the tests (no run
  file needed): a chain laid in passes across the duct, each pass folded in a zig-zag of a
  given fold length, the passes stacked parallel to a line of known tilt, so the free top is
  as rough as the folds.

A shear changes segment lengths by up to a factor sqrt(1 + tan^2 alpha) along the slope;
the estimators spread each segment over its nominal length, which at 15 degrees misplaces a
segment's end points by under 2 mm: far below a grid cell.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import JBoxGeometry

from .common import TowShape


def outlet_side(position: np.ndarray, geom: JBoxGeometry) -> np.ndarray:
    """(n,) bool: segments whose centre lies above the outlet's floor span, a <= x <= b
    (the outlet duct and the part of the bend under it, whose tow carries the bed)."""
    x = np.asarray(position, dtype=np.float64)[:, 0]
    return (x >= geom.a) & (x <= geom.b)


def shear_bed(position, angle, geom: JBoxGeometry, deg: float):
    """The frame with its outlet side sheared by y += tan(deg) (x - x_mid).

    position (n, 2) m, angle (n,) rad; deg the added tilt (degrees, + raises the outer wall).
    Returns (position, angle), new arrays; segments off the outlet side are unchanged.
    """
    pos = np.array(position, dtype=np.float64, copy=True).reshape(-1, 2)
    ang = np.array(angle, dtype=np.float64, copy=True).reshape(-1)
    s = math.tan(math.radians(deg))
    m = outlet_side(pos, geom)
    xm = geom.a + 0.5 * geom.width_m
    pos[m, 1] += s * (pos[m, 0] - xm)
    # the axis direction (cos, sin) maps to (cos, sin + s cos)
    c, sn = np.cos(ang[m]), np.sin(ang[m])
    ang[m] = np.arctan2(sn + s * c, c)
    return pos, ang


def cut_plane_m(x: np.ndarray, geom: JBoxGeometry, deg: float, height_m: float) -> np.ndarray:
    """Height (m) of the cut plane y = height_m + tan(deg) (x - x_mid) at x (m)."""
    xm = geom.a + 0.5 * geom.width_m
    return height_m + math.tan(math.radians(deg)) * (np.asarray(x, dtype=np.float64) - xm)


def cut_bed(position, angle, geom: JBoxGeometry, deg: float, height_m: float,
            lift_m: float = 0.0):
    """The frame's outlet side lifted by ``lift_m`` and cut flat at ``deg`` degrees.

    Segments of the outlet side whose centre lies above the plane :func:`cut_plane_m`
    (``height_m`` at the duct centre) are removed. Returns (position, angle), new arrays.
    Whether the plane lies inside packed tow everywhere is for the caller to check
    (:func:`cut_is_inside`): where the lifted bed is lower than the plane its own surface
    stays.
    """
    pos = np.array(position, dtype=np.float64, copy=True).reshape(-1, 2)
    ang = np.array(angle, dtype=np.float64, copy=True).reshape(-1)
    m = outlet_side(pos, geom)
    pos[m, 1] += lift_m
    above = m & (pos[:, 1] > cut_plane_m(pos[:, 0], geom, deg, height_m))
    return pos[~above], ang[~above]


def cut_is_inside(surface_x_m, surface_y_m, geom: JBoxGeometry, deg: float, height_m: float,
                  margin_m: float) -> bool:
    """True when a bed's measured surface (x, y of its columns, m) is at least ``margin_m``
    above the cut plane in every column: cutting it there leaves the plane as its surface."""
    x = np.asarray(surface_x_m, dtype=np.float64)
    y = np.asarray(surface_y_m, dtype=np.float64)
    if not np.all(np.isfinite(y)):
        return False
    return bool(np.all(y - cut_plane_m(x, geom, deg, height_m) >= margin_m))


def folded_stack(geom: JBoxGeometry, tow: TowShape, deg: float, height_m: float,
                 fold_m: float = 0.025, seed: int = 0, clearance_m: float | None = None):
    """A synthetic plaited bed of known tilt: passes of zig-zag folds stacked under a line.

    Each pass runs across the duct (alternately left and right) as a chain of segments
    whose path zig-zags up and down with a fold length ``fold_m`` (m, along x) and an
    amplitude of a quarter of it; the passes are stacked ``fold_m / 4 + thickness`` apart,
    parallel to y = tan(deg) (x - x_mid), until the fold tips reach ``height_m`` at the duct
    centre. Each pass is shifted along x by a random fraction of a fold (``seed``), so the
    top surface is rough on the fold scale, as a plaited bed is. ``clearance_m`` (default:
    one thickness) keeps the chain off the walls. Returns (position (n, 2), angle (n,)).
    """
    rng = np.random.default_rng(seed)
    seg, t = tow.segment_length_m, tow.thickness_m
    clear = t if clearance_m is None else float(clearance_m)
    amp = 0.25 * fold_m
    gap = amp + t
    slope = math.tan(math.radians(deg))
    xm = geom.a + 0.5 * geom.width_m
    x0, x1 = geom.a + clear, geom.b - clear
    pos_l, ang_l = [], []
    k = 0
    while True:
        # the centre line of this pass and the zig-zag about it
        base = t / 2 + amp + k * gap
        if base + amp > height_m:
            break
        phase = rng.uniform(0.0, fold_m)
        u = np.linspace(0.0, 1.0, 4000)
        x = x0 + (x1 - x0) * u
        tri = 2.0 * np.abs(((x - x0 + phase) / fold_m) % 1.0 - 0.5) * 2.0 - 1.0  # in [-1, 1]
        y = base + amp * tri + slope * (x - xm)
        if k % 2:
            x, y = x[::-1], y[::-1]
        # walk the path in steps of one segment length
        arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x), np.diff(y)))])
        ends = np.arange(0.0, arc[-1], seg)
        ex, ey = np.interp(ends, arc, x), np.interp(ends, arc, y)
        pos_l.append(np.stack([0.5 * (ex[1:] + ex[:-1]), 0.5 * (ey[1:] + ey[:-1])], axis=1))
        ang_l.append(np.arctan2(np.diff(ey), np.diff(ex)))
        k += 1
    if not pos_l:
        return np.zeros((0, 2)), np.zeros(0)
    return np.concatenate(pos_l), np.concatenate(ang_l)


__all__ = ["outlet_side", "shear_bed", "cut_plane_m", "cut_bed", "cut_is_inside",
           "folded_stack"]
