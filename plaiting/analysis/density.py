"""Bulk density along the box: tow mass per volume against distance along the centreline.

The centreline coordinate s (see common.py) runs from the top of the inlet (s = 0) down the
inlet, round the bend along its centre arc, and up the outlet. A slab between s and s + ds
spans the duct's width w in every part, so its volume is w ds c with c the box depth, and its
bulk density is the tow mass in it over that volume:

    rho(s) = m_seg * (segments' share in the slab) / (w ds c)     [kg / m^3]

Each segment's mass is shared among points along its axis, so a segment across a slab edge
counts on both sides. Averaging over the last frames of a run smooths the profile. At plant scale
the bulk density at the bottom of the J is about 400 kg/m^3 (docs/physics.md §1).
"""

from __future__ import annotations

import numpy as np

from plaiting.geometry import AS_BUILT, INLET, JBoxGeometry

from .common import POINTS_PER_SEGMENT, TowShape, sample_points


def default_ds_m(geom: JBoxGeometry, tow: TowShape) -> float:
    """Slab length (m): w / 5, but at least four segment lengths."""
    return max(geom.width_m / 5.0, 4.0 * tow.segment_length_m)


def centreline_edges(geom: JBoxGeometry, ds_m: float) -> np.ndarray:
    """Slab edges (K+1,) in s from 0 to the end of the outlet, K = ceil(length / ds)."""
    n = max(1, int(np.ceil(geom.centreline_length_m / ds_m)))
    return np.linspace(0.0, n * ds_m, n + 1)


def mass_along_centreline(position, angle, geom: JBoxGeometry, tow: TowShape,
                          edges: np.ndarray) -> np.ndarray:
    """Tow mass (kg) per slab, (K,) for slab edges (K+1,); position (n, 2), angle (n,)."""
    pts = sample_points(position, angle, tow.segment_length_m, POINTS_PER_SEGMENT)
    s, _ = geom.centreline_coords(pts, **AS_BUILT)
    s = s[np.isfinite(s)]
    counts, _ = np.histogram(s, edges)
    return counts * (tow.segment_mass_kg / POINTS_PER_SEGMENT)


def density_profile(mass_kg: np.ndarray, edges: np.ndarray, geom: JBoxGeometry) -> np.ndarray:
    """Bulk density (kg/m^3) per slab from slab masses (K,) and edges (K+1,)."""
    ds = np.diff(edges)
    return mass_kg / (geom.width_m * ds * geom.depth_m)


def part_boundaries(geom: JBoxGeometry) -> dict:
    """Centreline distance (m) where the bend starts and where the outlet starts."""
    return {
        "bend_start_s_m": geom.inlet_height_m,
        "outlet_start_s_m": geom.inlet_height_m + geom.bend_length_m,
        "end_s_m": geom.centreline_length_m,
    }


def inlet_top_of_tow(position, geom: JBoxGeometry) -> float:
    """Highest segment centre (m) in the inlet duct, NaN when it is empty; position (n, 2)."""
    reg = geom.region_of(np.asarray(position, np.float64).reshape(-1, 2), **AS_BUILT)
    y = np.asarray(position)[reg == INLET, 1]
    return float(y.max()) if y.size else float("nan")


def summarise_density(mass_sum_kg: np.ndarray, n_frames: int, edges: np.ndarray,
                      geom: JBoxGeometry, t_from_s: float, t_to_s: float) -> dict:
    """Run result from slab masses summed over n_frames frames between t_from_s and t_to_s."""
    if n_frames == 0:
        return {"s_m": None, "kg_per_m3": None, "reason": "no frame with tow in the box"}
    rho = density_profile(mass_sum_kg / n_frames, edges, geom)
    centres = 0.5 * (edges[1:] + edges[:-1])
    out = {
        "s_m": centres.tolist(),
        "kg_per_m3": rho.tolist(),
        "ds_m": float(edges[1] - edges[0]),
        "n_frames": int(n_frames),
        "t_from_s": float(t_from_s),
        "t_to_s": float(t_to_s),
        "max_kg_per_m3": float(rho.max()),
        "depth_m": geom.depth_m,
    }
    out.update(part_boundaries(geom))
    out["bottom_kg_per_m3"] = float(rho[bottom_slab(edges, geom)])
    return out


def bottom_slab(edges: np.ndarray, geom: JBoxGeometry) -> int:
    """Index of the slab (edges (K+1,)) at the bottom of the J: the middle of the bend."""
    mid = geom.inlet_height_m + 0.5 * geom.bend_length_m
    return min(int(np.searchsorted(edges, mid)) - 1, len(edges) - 2)
