"""Bed tilt: the angle of the top surface of the packed tow in the outlet duct.

The outlet duct (x in [a, b], y in [0, outlet_height]) is cut into a grid of square cells.
Each segment is spread over points along its axis and its in-plane area (l t + pi t^2 / 4) is
shared among them, so a cell's packing fraction phi is the tow area in it over the cell area.
The packed column has phi near its bulk value phi_ref: the 80th percentile of the non-empty
cells of the outlet, or of the inlet column on the same grid where that is higher (so an outlet
that holds only the strand running to the puller is not taken for a bed). A loose strand being
pulled off the top, or a few segments lying on the bed, fill a cell only a little: one strand
crossing a cell fills about phi_1 = (capsule area / l) / cell, and a cell counts as packed only
above 1.5 phi_1 as well. Per column of cells the bed surface is the top of the highest cell whose
packing fraction, and that of the cell below it, are at least ``threshold * phi_ref``; within
that cell (or the sparse one above a full one) the surface height is refined by the fraction
of phi_ref the cell holds, so a surface between cell edges is placed between them.

A straight line y = y0 + k x is fitted across the duct to the column heights (least squares,
refitted once without outliers beyond three median absolute deviations), and the tilt is
atan(k) in degrees: positive when the outer wall (x = b) side of the bed is higher, as in
the study group's sketch of the tilted bed. Over a run the per-frame angles give the mean,
spread and drift (degrees per second).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plaiting.geometry import JBoxGeometry

from .common import (
    POINTS_PER_SEGMENT,
    TowShape,
    finite_or_none,
    sample_points,
    series_stats,
    to_list,
)


@numba.njit(cache=True)
def occupancy_kernel(points, weight, x0, dx, nx, y0, dy, ny):
    """Sum of ``weight`` per cell of an (ny, nx) grid with origin (x0, y0), cells dx by dy.

    points (n, 2) m; weight a scalar per point. Points outside the grid are dropped.
    Returns (ny, nx) float64, row j = cells with y in [y0 + j dy, y0 + (j+1) dy).
    """
    out = np.zeros((ny, nx))
    for k in range(points.shape[0]):
        i = int(math.floor((points[k, 0] - x0) / dx))
        j = int(math.floor((points[k, 1] - y0) / dy))
        if 0 <= i < nx and 0 <= j < ny:
            out[j, i] += weight
    return out


def occupancy_numpy(points, weight, x0, dx, nx, y0, dy, ny):
    """Plain numpy version of :func:`occupancy_kernel` (same arguments, same result)."""
    i = np.floor((points[:, 0] - x0) / dx).astype(np.int64)
    j = np.floor((points[:, 1] - y0) / dy).astype(np.int64)
    ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
    out = np.zeros((ny, nx))
    np.add.at(out, (j[ok], i[ok]), weight)
    return out


def default_cell_m(geom: JBoxGeometry, tow: TowShape) -> float:
    """Cell size (m): two segment lengths, four thicknesses, or w / 24, whichever is largest."""
    return max(2.0 * tow.segment_length_m, 4.0 * tow.thickness_m, geom.width_m / 24.0)


def outlet_packing(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m=None):
    """Packing-fraction grid of the outlet duct.

    position (n, 2) m, angle (n,) rad. Returns (phi (ny, nx), x_edges (nx+1,), y_edges
    (ny+1,)); nx cells span the duct width exactly, ny reach the top of the outlet.
    """
    cell = default_cell_m(geom, tow) if cell_m is None else float(cell_m)
    nx = max(2, int(round(geom.width_m / cell)))
    dx = geom.width_m / nx
    dy = cell
    ny = max(1, int(math.ceil(geom.outlet_height_m / dy)))
    pts = sample_points(position, angle, tow.segment_length_m, POINTS_PER_SEGMENT)
    w = tow.area_m2 / POINTS_PER_SEGMENT / (dx * dy)
    phi = occupancy_kernel(pts, w, geom.a, dx, nx, 0.0, dy, ny)
    x_edges = geom.a + dx * np.arange(nx + 1)
    y_edges = dy * np.arange(ny + 1)
    return phi, x_edges, y_edges


def inlet_packing_ref(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m=None) -> float:
    """80th percentile packing fraction of the non-empty inlet cells (grid as the outlet's)."""
    cell = default_cell_m(geom, tow) if cell_m is None else float(cell_m)
    nx = max(2, int(round(geom.width_m / cell)))
    dx = geom.width_m / nx
    ny = max(1, int(math.ceil(geom.inlet_height_m / cell)))
    pts = sample_points(position, angle, tow.segment_length_m, POINTS_PER_SEGMENT)
    phi = occupancy_kernel(pts, tow.area_m2 / POINTS_PER_SEGMENT / (dx * cell), -geom.b, dx, nx,
                           0.0, cell, ny)
    filled = phi[phi > 0]
    return float(np.percentile(filled, 80)) if filled.size >= 4 else float("nan")


def surface_heights(phi: np.ndarray, y_edges: np.ndarray, threshold: float = 0.5,
                    ref_floor: float = 0.0, strand_phi: float = 0.0):
    """Bed surface height (m) per column of a packing grid, NaN where a column is empty.

    phi (ny, nx), y_edges (ny+1,); ref_floor: least bulk packing to scale the threshold by (the
    inlet's, say); strand_phi: packing of one strand crossing a cell (cells need 1.5 times
    that). Returns ((nx,) heights, phi_ref).
    """
    ny, nx = phi.shape
    filled = phi[phi > 0]
    if filled.size < 4:
        return np.full(nx, np.nan), float("nan")
    ref = max(float(np.percentile(filled, 80)), ref_floor if math.isfinite(ref_floor) else 0.0)
    thr = max(threshold * ref, 1.5 * strand_phi)
    dense = phi >= thr
    # a cell counts as packed only when the cell below it is packed too (or it is the bottom)
    packed = dense.copy()
    packed[1:] &= dense[:-1]
    dy = y_edges[1] - y_edges[0]
    out = np.full(nx, np.nan)
    for i in range(nx):
        rows = np.nonzero(packed[:, i])[0]
        if rows.size == 0:
            continue
        k = rows[-1]
        if phi[k, i] < ref or k + 1 >= ny:
            out[i] = y_edges[k] + dy * min(phi[k, i] / ref, 1.0)
        else:
            out[i] = y_edges[k + 1] + dy * min(phi[k + 1, i] / ref, 1.0)
    return out, ref


def fit_line(x: np.ndarray, y: np.ndarray):
    """Least-squares line y = y0 + k x through finite points, refitted once without outliers.

    Returns (k, y0, mask of points used), or (nan, nan, mask) with fewer than 3 points.
    """
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3:
        return float("nan"), float("nan"), ok
    k, y0 = np.polyfit(x[ok], y[ok], 1)
    res = y - (y0 + k * x)
    mad = np.median(np.abs(res[ok] - np.median(res[ok])))
    keep = ok & (np.abs(res) <= max(3.0 * 1.4826 * mad, 1e-12))
    if keep.sum() >= 3 and keep.sum() < ok.sum():
        k, y0 = np.polyfit(x[keep], y[keep], 1)
        ok = keep
    return float(k), float(y0), ok


def bed_tilt_frame(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m=None,
                   threshold: float = 0.5, use_inlet_ref: bool = True) -> dict:
    """Bed surface and tilt of one frame.

    position (n, 2) m, angle (n,) rad of the segments in the box; use_inlet_ref: let the inlet
    column's packing raise phi_ref (see the module docstring). Returns deg (tilt, degrees,
    NaN when fewer than 3 columns hold packed tow), slope (dy/dx), height_m (surface height at
    the duct centre), surface_x_m (nx,), surface_y_m (nx,), phi_ref.
    """
    phi, xe, ye = outlet_packing(position, angle, geom, tow, cell_m)
    floor = inlet_packing_ref(position, angle, geom, tow, cell_m) if use_inlet_ref else 0.0
    strand = tow.area_m2 / tow.segment_length_m / (xe[1] - xe[0])
    h, ref = surface_heights(phi, ye, threshold, floor, strand)
    xc = 0.5 * (xe[1:] + xe[:-1])
    k, y0, _ = fit_line(xc, h)
    xm = geom.a + 0.5 * geom.width_m
    return {
        "deg": math.degrees(math.atan(k)) if math.isfinite(k) else float("nan"),
        "slope": k,
        "height_m": y0 + k * xm if math.isfinite(k) else float("nan"),
        "intercept_m": y0,
        "surface_x_m": xc,
        "surface_y_m": h,
        "phi_ref": ref,
    }


def steady_bed_fraction(t_s: np.ndarray, deg: np.ndarray, fill_end_s: float | None):
    """(frames after the fill with a measured bed / frames after the fill, frames after the
    fill); (None, 0) when the box never filled or no frame follows the fill."""
    if fill_end_s is None:
        return None, 0
    after = np.asarray(t_s) >= fill_end_s
    n = int(np.count_nonzero(after))
    if n == 0:
        return None, 0
    return float(np.count_nonzero(after & np.isfinite(deg))) / n, n


def summarise_bed_tilt(t_s: np.ndarray, deg: np.ndarray, height_m: np.ndarray,
                       fill_end_s: float | None = None) -> dict:
    """Run statistics of the per-frame tilt: t_s, deg, height_m are (F,) arrays (NaN = none);
    fill_end_s: when the box was filled (None: never), for ``fraction_of_steady_frames``."""
    st = series_stats(t_s, deg)
    hs = series_stats(t_s, height_m)
    # the second half of the frames with a bed: past the start-up of the outlet column
    with_bed = np.nonzero(np.isfinite(deg))[0]
    late = with_bed[len(with_bed) // 2:]
    lt = series_stats(np.asarray(t_s)[late], np.asarray(deg)[late])
    frac, n_steady = steady_bed_fraction(t_s, deg, fill_end_s)
    out = {
        "deg_mean": st["mean"],
        "deg_std": st["std"],
        "deg_slope_per_s": st["slope_per_s"],
        "deg_mean_late": lt["mean"],
        "deg_std_late": lt["std"],
        "deg_abs_max": finite_or_none(np.nanmax(np.abs(deg))) if st["n_frames_used"] else None,
        "bed_height_mean_m": hs["mean"],
        "n_frames_used": st["n_frames_used"],
        "fill_end_s": fill_end_s,
        "fraction_of_steady_frames": frac,
        "n_steady_frames": n_steady,
        "deg_series_t": to_list(t_s),
        "deg_series": to_list(deg),
        "height_series_m": to_list(height_m),
    }
    reasons = []
    if st["n_frames_used"] == 0:
        reasons.append("no frame has packed tow in at least 3 columns of the outlet duct")
    elif st["n_frames_used"] < 2:
        reasons.append("only one frame with an outlet bed: no spread or trend")
    elif st["slope_per_s"] is None:
        reasons.append("all bed frames at one time: no trend")
    if reasons:
        out["reason"] = "; ".join(reasons)
    return out
