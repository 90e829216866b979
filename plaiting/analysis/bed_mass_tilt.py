"""Bed tilt from the tow each column of the outlet holds: the occupancy-weighted mass surface.

The grid estimator of :mod:`plaiting.analysis.bed_tilt` places the surface of each column at
the top of its highest packed cell. A bed a few centimetres tall is only two or three cells
deep and its top is a tangle of loops, so that choice flips between cells when the tow moves
by a fraction of a cell: measured on beds of known tilt built from a run's own chain
(:mod:`plaiting.analysis.tilt_beds`; docs/tilt_estimator.md) the grid estimator's angle changes
by several degrees when the same bed is moved up by 7 mm. This estimator replaces each
choice by a sum, so a small move of the tow makes a small change of the angle:

- the outlet's columns are those of the grid estimator (nx = round(w / cell) across the
  duct), cut into fine bins ``cell / FINE`` tall; ``window`` is the packing fraction of a
  cell-tall window centred on each bin (tow area over window area, as the grid's phi);
- a bin counts as bed with a weight g that rises linearly from 0, where the window holds
  no more than 1.5 strands crossing it (the strand to the puller, a loop lying loose), to 1,
  where it holds half the bulk packing phi_ref of the grid estimator;
- each column is weighted by how full it is at the reference depth ``y_ref`` (one cell),
  w_i = min(window_i(y_ref) / phi_b, 1), phi_b the bed's packing there (each column's window
  weighted by itself, so the columns that hold the bed set it); columns under a tenth full
  are left out. A column next to a wall the bed has left (the gap at the inner wall) counts a
  little, and more as it fills, instead of being in or out;
- the column's height is ``y_ref`` plus the tow area it holds above that depth, bin by bin
  weighted by g, over the bed's packing phi_s and the column width: h_i = y_ref +
  sum_(y > y_ref) phi_bin g dy / phi_s, the height its tow would reach packed at phi_s.
  phi_s is the mean packing of the bed above y_ref (the g-weighted packing of the bins, the
  columns weighted by w_i): the top of a bed is looser than its base, and heights scaled by
  the base's packing would read only about 85 % of a tilt;
- the line y = y0 + k x is fitted by least squares with the weights w_i.

The tilt is atan(k) in degrees, + when the outer wall (x = b) side is higher, as the grid
estimator's. A steady bed is not a plane but a dome, lower at both walls, and the column
at the inner wall is often in the gap there: a straight line through a dome with one end
column missing leans towards the missing side, so a line fit's angle then follows which
columns are measured as much as the tilt. The same columns are
therefore also fitted with a dome term, y = y0 + k (x - x_mid) + c (x - x_mid)^2 (weighted as
above, 4 columns at least): ``deg_domed`` = atan(k) is the tilt of the bed's mid-line through
the duct centre, ``dome_m`` = -c (w / 2)^2 how far the walls stand below the centre.

No angle (NaN) when fewer than 3 columns count, or when the bed at the reference depth is
looser than half phi_ref (an outlet holding only the strand, or a bed under one cell).
Its bias and noise, measured on beds of known tilt, are in docs/tilt_estimator.md (made by
``jbox tilt-noise``): a third or less of the grid estimator's noise; within a degree of the
truth on level and 5 degree beds, and reading 80-100 % of larger tilts.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import JBoxGeometry

from .bed_tilt import default_cell_m, inlet_packing_ref, occupancy_kernel, outlet_packing
from .common import POINTS_PER_SEGMENT, TowShape, sample_points

FINE = 10  # fine bins per cell height
MIN_WEIGHT = 0.1  # columns less full than this at the reference depth are left out
STRANDS = 1.5  # a window holding up to this many crossing strands is not bed
HALF = 0.5  # a window holding this fraction of phi_ref is bed in full


def bulk_packing_ref(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m=None) -> float:
    """phi_ref of the grid estimator: the 80th percentile of the non-empty outlet cells, or
    of the inlet column's where that is higher (NaN with fewer than 4 non-empty cells)."""
    phi, _, _ = outlet_packing(position, angle, geom, tow, cell_m)
    filled = phi[phi > 0]
    if filled.size < 4:
        return float("nan")
    floor = inlet_packing_ref(position, angle, geom, tow, cell_m)
    return max(float(np.percentile(filled, 80)), floor if math.isfinite(floor) else 0.0)


def column_windows(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m: float):
    """Fine-binned packing of the outlet's columns and its cell-tall running window.

    Returns (phi_bin (ny, nx): each fine bin's tow area over a cell's area, so a column's
    packing summed over the FINE bins of a cell is that cell's phi; window (ny, nx): phi of
    the cell-tall window centred on each bin; y_centre (ny,) m; x_centre (nx,) m).
    """
    nx = max(2, int(round(geom.width_m / cell_m)))
    dx = geom.width_m / nx
    dyf = cell_m / FINE
    ny = int(math.ceil(geom.outlet_height_m / dyf))
    half = FINE // 2
    pts = sample_points(position, angle, tow.segment_length_m, POINTS_PER_SEGMENT)
    w = tow.area_m2 / POINTS_PER_SEGMENT / (dx * cell_m)
    # bins from half a window below the floor, so every window centred in the duct is whole
    phi = occupancy_kernel(pts, w, geom.a, dx, nx, -half * dyf, dyf, ny + FINE)
    c = np.vstack([np.zeros((1, nx)), np.cumsum(phi, axis=0)])
    window = (c[FINE:] - c[:-FINE])[:ny]
    phi_bin = phi[half: half + ny]
    y_c = dyf * (np.arange(ny) + 0.5)
    x_c = geom.a + dx * (np.arange(nx) + 0.5)
    return phi_bin, window, y_c, x_c


def mass_surface(phi_bin, window, y_c, cell_m: float, phi_ref: float, strand_phi: float,
                 y_ref_m: float | None = None):
    """Column heights and fit weights of the mass surface (see the module docstring).

    phi_bin, window (ny, nx), y_c (ny,) m as :func:`column_windows` returns them; phi_ref the
    grid estimator's bulk packing; strand_phi the packing of one strand crossing a cell.
    Returns (heights (nx,) m, weights (nx,), phi_s); heights NaN and weights 0 where no bed.
    """
    nx = window.shape[1]
    y_ref = cell_m if y_ref_m is None else float(y_ref_m)
    none = (np.full(nx, np.nan), np.zeros(nx), float("nan"))
    if not (math.isfinite(phi_ref) and phi_ref > 0):
        return none
    lo = STRANDS * strand_phi
    hi = max(HALF * phi_ref, 1.01 * lo)
    g = np.clip((window - lo) / (hi - lo), 0.0, 1.0)
    j = int(np.searchsorted(y_c, y_ref))
    if j >= len(y_c):
        return none
    occ = window[j]
    if occ.sum() <= 0:
        return none
    phi_b = float(np.sum(occ * occ) / np.sum(occ))
    if phi_b < hi:
        return none
    wt = np.clip(occ / phi_b, 0.0, 1.0)
    wt[wt < MIN_WEIGHT] = 0.0
    area = (phi_bin[j:] * g[j:]).sum(axis=0) * FINE  # per column: sum of phi g over bins
    bins = g[j:].sum(axis=0)
    phi_s = float(np.sum(area * wt) / np.sum(bins * wt)) if np.sum(bins * wt) > 0 else phi_b
    h = y_ref + area * (cell_m / FINE) / phi_s
    h[wt == 0] = np.nan
    return h, wt, phi_s


def weighted_line(x: np.ndarray, y: np.ndarray, w: np.ndarray):
    """Weighted least-squares line y = y0 + k x over the points with w > 0 and finite y.

    Returns (k, y0), NaN with fewer than 3 such points.
    """
    ok = (w > 0) & np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 3:
        return float("nan"), float("nan")
    # polyfit's weights multiply the residuals: sqrt(w) weights their squares by w
    k, y0 = np.polyfit(x[ok], y[ok], 1, w=np.sqrt(w[ok]))
    return float(k), float(y0)


def weighted_dome(x: np.ndarray, y: np.ndarray, w: np.ndarray, x_mid: float):
    """Weighted least-squares y = y0 + k (x - x_mid) + c (x - x_mid)^2 over the points with
    w > 0 and finite y. Returns (k, c, y0), NaN with fewer than 4 such points."""
    ok = (w > 0) & np.isfinite(y) & np.isfinite(x)
    if ok.sum() < 4:
        return float("nan"), float("nan"), float("nan")
    c, k, y0 = np.polyfit(x[ok] - x_mid, y[ok], 2, w=np.sqrt(w[ok]))
    return float(k), float(c), float(y0)


def mass_tilt_frame(position, angle, geom: JBoxGeometry, tow: TowShape, cell_m=None) -> dict:
    """Mass-surface tilt of one frame.

    position (n, 2) m, angle (n,) rad of the segments in the box. Returns deg (tilt, degrees,
    NaN when no bed), slope, height_m (at the duct centre), intercept_m, surface_x_m (nx,),
    surface_y_m (nx,), weight (nx,), phi_s, phi_ref; deg_domed and dome_m of the fit with a
    dome term (module docstring).
    """
    cell = default_cell_m(geom, tow) if cell_m is None else float(cell_m)
    ref = bulk_packing_ref(position, angle, geom, tow, cell)
    phi_bin, window, y_c, x_c = column_windows(position, angle, geom, tow, cell)
    strand = tow.area_m2 / tow.segment_length_m / (x_c[1] - x_c[0])
    h, wt, phi_s = mass_surface(phi_bin, window, y_c, cell, ref, strand)
    k, y0 = weighted_line(x_c, h, wt)
    xm = geom.a + 0.5 * geom.width_m
    ok = math.isfinite(k)
    kd, c, _ = weighted_dome(x_c, h, wt, xm)
    return {
        "deg_domed": math.degrees(math.atan(kd)) if math.isfinite(kd) else float("nan"),
        "dome_m": -c * (0.5 * geom.width_m) ** 2,
        "deg": math.degrees(math.atan(k)) if ok else float("nan"),
        "slope": k,
        "height_m": y0 + k * xm if ok else float("nan"),
        "intercept_m": y0,
        "surface_x_m": x_c,
        "surface_y_m": h,
        "weight": wt,
        "phi_s": phi_s,
        "phi_ref": ref,
    }


# The estimators' tilt on a level bed, (mean, its standard error) in degrees: 31 cut beds at
# 0 degrees built from the 117 steady frames of the level-held running-point run (jbox
# tilt-noise; docs/tilt_estimator.md). beyond_noise widens a run's interval by them.
LEVEL_BIAS_DEG = {"grid": (0.17, 0.43), "mass": (0.33, 0.25), "mass_domed": (0.58, 0.29)}


def summarise_mass_tilt(t_s, grid_deg, mass_deg, domed_deg, height_m, dome_m,
                        fill_end_s: float | None) -> dict:
    """The mass-surface series of a run and the tilt statistics of its steady part.

    t_s and the per-frame values are (F,) arrays (NaN where no bed). Returns mass_deg_mean,
    mass_deg_std, mass_deg_domed_mean, mass_deg_domed_std, dome_mean_m, their series, and
    ``steady``: for each estimator (grid, mass, mass_domed) the statistics of
    :func:`plaiting.analysis.tilt_stats.tilt_stats` over the frames from the fill on (all
    frames when the box never filled), standard error from 5 s block means, beyond_noise
    with the estimator's level-bed bias (:data:`LEVEL_BIAS_DEG`).
    """
    from .common import series_stats, to_list
    from .tilt_stats import tilt_stats

    t = np.asarray(t_s, dtype=np.float64)
    m, d = series_stats(t, mass_deg), series_stats(t, domed_deg)
    dm = series_stats(t, dome_m)
    after = t >= fill_end_s if fill_end_s is not None else np.ones(len(t), bool)
    steady = {"from_s": float(fill_end_s) if fill_end_s is not None else None}
    for name, v in (("grid", grid_deg), ("mass", mass_deg), ("mass_domed", domed_deg)):
        b, b_se = LEVEL_BIAS_DEG[name]
        steady[name] = tilt_stats(t[after], np.asarray(v, dtype=np.float64)[after],
                                  level_bias_deg=b, level_bias_se_deg=b_se)
        steady[name]["level_bias_deg"], steady[name]["level_bias_se_deg"] = b, b_se
    return {
        "mass_deg_mean": m["mean"], "mass_deg_std": m["std"],
        "mass_deg_domed_mean": d["mean"], "mass_deg_domed_std": d["std"],
        "dome_mean_m": dm["mean"],
        "steady": steady,
        "mass_deg_series": to_list(mass_deg),
        "mass_deg_domed_series": to_list(domed_deg),
        "mass_height_series_m": to_list(height_m),
        "dome_series_m": to_list(dome_m),
    }


__all__ = ["LEVEL_BIAS_DEG", "summarise_mass_tilt", "mass_tilt_frame", "mass_surface",
           "column_windows", "weighted_line", "weighted_dome", "bulk_packing_ref"]
