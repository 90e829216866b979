"""Coarse-grained stress from contact forces, and the force on each wall part.

Stress (Love-Weber average). Over a region of area A, the 2D stress (tension positive) is

    sigma_ij = -(1 / A) sum_contacts f_i d_j

with f the force on b by a and d the branch vector from a's centre to b's (a wall's "centre"
is the contact point, so for a wall contact d runs from the contact point to the segment or
back). Each contact is counted in the grid cell holding its contact point. The model is the
(x, y) plane of a box of depth c, its forces are totals over the depth, so dividing by c
gives stress in Pa per unit depth. From sigma, the in-plane mean pressure and shear:

    p = -(sigma_11 + sigma_22) / 2,  tau_1 = (sigma_11 - sigma_22) / 2,  tau_2 = sigma_12,
    tau = sqrt(tau_1^2 + tau_2^2)

p is the mean pressure (compression positive) and tau the shear that drives plastic flow; where
tau / p is highest is where the tow is nearest yield (the candidate plastic zones at the bend
entry and exit). Cells partly outside the box use only their area inside it. Only contacts
count: tension carried along the tow by its joints is not in the contact list and not here.
The same sums binned along the centreline s (slabs of area w ds) give p(s) and tau(s).

Contacts only push: where a file's forces point against its normals (in sum over a frame) they
are taken as the forces on a and negated (``force_on_b``); the result says so.

Wall forces. A contact with a < 0 or b < 0 touches wall part -1 - id. The force on the wall,
its component along the contact normal (compression positive) and along the tangent
t = rot90(n_into_wall), summed per part, are reported as normal_N and shear_N.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from dem.wall_load import wall_forces  # noqa: F401 (the analysers' name for it)
from plaiting.geometry import AS_BUILT, JBoxGeometry


@numba.njit(cache=True)
def stress_kernel(u, v, fd, u0, du, nu, v0, dv, nv):
    """Sum of contact tensors f_i d_j per cell of an (nv, nu) grid.

    u, v (C,) cell coordinates of each contact (m); fd (C, 4) rows (fx dx, fx dy, fy dx,
    fy dy) in N m. Returns (sums (nv, nu, 4), counts (nv, nu)).
    """
    sums = np.zeros((nv, nu, 4))
    counts = np.zeros((nv, nu), dtype=np.int64)
    for k in range(u.shape[0]):
        i = int(math.floor((u[k] - u0) / du))
        j = int(math.floor((v[k] - v0) / dv))
        if 0 <= i < nu and 0 <= j < nv:
            for c in range(4):
                sums[j, i, c] += fd[k, c]
            counts[j, i] += 1
    return sums, counts


def stress_numpy(u, v, fd, u0, du, nu, v0, dv, nv):
    """Plain numpy version of :func:`stress_kernel` (same arguments, same result)."""
    i = np.floor((u - u0) / du).astype(np.int64)
    j = np.floor((v - v0) / dv).astype(np.int64)
    ok = (i >= 0) & (i < nu) & (j >= 0) & (j < nv)
    sums = np.zeros((nv, nu, 4))
    counts = np.zeros((nv, nu), dtype=np.int64)
    for c in range(4):
        np.add.at(sums[:, :, c], (j[ok], i[ok]), fd[ok, c])
    np.add.at(counts, (j[ok], i[ok]), 1)
    return sums, counts


def branch_tensors(a, b, point, force, seg_id, position):
    """Per-contact f_i d_j (C, 4) and the contact points (C, 2).

    a, b (C,) ids (< 0 for walls); point (C, 2) m; force (C, 2) N on b by a; seg_id (n,)
    ascending ids of the frame's segments and position (n, 2) their centres. Contacts whose
    segment is not in the frame (or wall-wall pairs) are dropped.
    """
    a = np.asarray(a, np.int64)
    b = np.asarray(b, np.int64)
    point = np.asarray(point, np.float64).reshape(-1, 2)
    force = np.asarray(force, np.float64).reshape(-1, 2)
    seg_id = np.asarray(seg_id, np.int64)

    def centre(ids):
        if len(seg_id) == 0:
            return point.copy(), np.zeros(len(ids), dtype=bool)
        k = np.clip(np.searchsorted(seg_id, ids), 0, len(seg_id) - 1)
        found = (ids >= 0) & (seg_id[k] == ids)
        return np.where(found[:, None], position[k], point), found

    ca, fa = centre(a)
    cb, fb = centre(b)
    ok = (fa | (a < 0)) & (fb | (b < 0)) & ~((a < 0) & (b < 0))
    d = (cb - ca)[ok]
    f = force[ok]
    fd = np.stack([f[:, 0] * d[:, 0], f[:, 0] * d[:, 1], f[:, 1] * d[:, 0], f[:, 1] * d[:, 1]],
                  axis=1)
    return fd, point[ok]


def stress_invariants(sums: np.ndarray, area_m2: np.ndarray, depth_m: float):
    """p and tau (Pa) from summed tensors (..., 4) over areas (...) m^2; NaN where area is 0."""
    area = np.where(area_m2 > 0, area_m2, np.nan)
    sig = -sums / (area[..., None] * depth_m)
    sxx, sxy, syx, syy = sig[..., 0], sig[..., 1], sig[..., 2], sig[..., 3]
    p = -0.5 * (sxx + syy)
    t1 = 0.5 * (sxx - syy)
    t2 = 0.5 * (sxy + syx)
    return p, np.hypot(t1, t2), t1, t2


def force_on_b(normal: np.ndarray, force: np.ndarray) -> tuple[np.ndarray, bool]:
    """Contact forces (C, 2) as the force on b by a, and whether they had to be flipped.

    Contacts only push, so the force on b by a has a positive component along the normal
    (from a to b) in sum. Where a file's forces point against its normals in sum, they are the
    forces on a, and are returned negated.
    """
    n = np.asarray(normal, np.float64).reshape(-1, 2)
    f = np.asarray(force, np.float64).reshape(-1, 2)
    flipped = bool(np.sum(f * n) < 0)
    return (-f if flipped else f), flipped


def box_area_fraction(geom: JBoxGeometry, x_edges, y_edges, n_sub: int = 8) -> np.ndarray:
    """Fraction (ny, nx) of each grid cell inside the box, by n_sub^2 sample points per cell."""
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    f = (np.arange(n_sub) + 0.5) / n_sub
    xs = (x_edges[:-1, None] + np.diff(x_edges)[:, None] * f[None, :]).reshape(-1)
    ys = (y_edges[:-1, None] + np.diff(y_edges)[:, None] * f[None, :]).reshape(-1)
    gx, gy = np.meshgrid(xs, ys)
    inside = geom.region_of(np.stack([gx.ravel(), gy.ravel()], axis=1), **AS_BUILT) >= 0
    return inside.reshape(ny, n_sub, nx, n_sub).mean(axis=(1, 3))


class StressAccumulator:
    """Sums contact tensors over frames on an (x, y) grid and along the centreline."""

    def __init__(self, geom: JBoxGeometry, cell_m: float | None = None, ds_m: float | None = None):
        self.geom = geom
        cell = geom.width_m / 8.0 if cell_m is None else cell_m
        top = max(geom.inlet_height_m, geom.outlet_height_m)
        nx = int(math.ceil(2 * geom.b / cell))
        ny = int(math.ceil((top + geom.b) / cell))
        self.x_edges = -geom.b + cell * np.arange(nx + 1)
        self.y_edges = -geom.b + cell * np.arange(ny + 1)
        self.cell = cell
        self.area = box_area_fraction(geom, self.x_edges, self.y_edges) * cell * cell
        self.ds = geom.width_m / 4.0 if ds_m is None else ds_m
        self.ns = int(math.ceil(geom.centreline_length_m / self.ds))
        self.sums = np.zeros((ny, nx, 4))
        self.counts = np.zeros((ny, nx), dtype=np.int64)
        self.s_sums = np.zeros((1, self.ns, 4))
        self.n_frames = 0

    def add(self, fd: np.ndarray, point: np.ndarray) -> None:
        """Add one frame's per-contact tensors (C, 4) at contact points (C, 2)."""
        g = self.geom
        nx, ny = len(self.x_edges) - 1, len(self.y_edges) - 1
        s, c = stress_kernel(point[:, 0].copy(), point[:, 1].copy(), fd, self.x_edges[0],
                             self.cell, nx, self.y_edges[0], self.cell, ny)
        self.sums += s
        self.counts += c
        sc, _ = g.centreline_coords(point, **AS_BUILT)
        ok = np.isfinite(sc)
        s2, _ = stress_kernel(sc[ok], np.zeros(ok.sum()), fd[ok], 0.0, self.ds, self.ns,
                              -1.0, 2.0, 1)
        self.s_sums += s2
        self.n_frames += 1

    def result(self) -> dict:
        """Time-averaged p and tau (Pa) on the grid and along s, with where tau is largest."""
        if self.n_frames == 0:
            return {"p_Pa": None, "tau_Pa": None, "reason": "run recorded no contacts"}
        g = self.geom
        mean = self.sums / self.n_frames
        p, tau, _, _ = stress_invariants(mean, self.area, g.depth_m)
        valid = (self.counts > 0) & (self.area > 0.25 * self.cell**2)
        p = np.where(valid, p, np.nan)
        tau = np.where(valid, tau, np.nan)
        area_s = np.full(self.ns, g.width_m * self.ds)
        ps, taus, _, _ = stress_invariants(self.s_sums[0] / self.n_frames, area_s, g.depth_m)
        out = {
            "x_edges_m": self.x_edges.tolist(),
            "y_edges_m": self.y_edges.tolist(),
            "p_Pa": _grid_list(p),
            "tau_Pa": _grid_list(tau),
            "s_m": ((np.arange(self.ns) + 0.5) * self.ds).tolist(),
            "p_s_Pa": _grid_list(ps),
            "tau_s_Pa": _grid_list(taus),
            "n_frames": int(self.n_frames),
            "depth_m": g.depth_m,
        }
        if np.isfinite(tau).any():
            j, i = np.unravel_index(np.nanargmax(tau), tau.shape)
            xc = 0.5 * (self.x_edges[i] + self.x_edges[i + 1])
            yc = 0.5 * (self.y_edges[j] + self.y_edges[j + 1])
            out.update({"tau_max_Pa": float(tau[j, i]), "tau_max_xy_m": [float(xc), float(yc)]})
            with np.errstate(invalid="ignore", divide="ignore"):
                ratio = np.where(p > 0, tau / p, np.nan)
            if np.isfinite(ratio).any():
                j, i = np.unravel_index(np.nanargmax(ratio), ratio.shape)
                out["tau_over_p_max"] = float(ratio[j, i])
                out["tau_over_p_max_xy_m"] = [
                    float(0.5 * (self.x_edges[i] + self.x_edges[i + 1])),
                    float(0.5 * (self.y_edges[j] + self.y_edges[j + 1])),
                ]
        else:
            out["tau_max_Pa"] = None
            out["reason"] = "no contact inside the box"
        return out


def _grid_list(a: np.ndarray):
    return [
        [v if math.isfinite(v) else None for v in row] for row in np.asarray(a).tolist()
    ] if np.ndim(a) == 2 else [v if math.isfinite(v) else None for v in np.asarray(a).tolist()]
