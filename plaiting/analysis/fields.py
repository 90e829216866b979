"""The DEM's flow fields, coarse-grained: bulk density, velocity (and where the run stored
contacts, none here yet: the stress) on a grid over the box, averaged over a steady window.

Coarse-graining (as granular-physics codes do, e.g. Goldhirsch 2010; Weinhart et al. 2012):
each segment i of mass m_i at x_i (its centre) with velocity v_i is spread by a Gaussian
kernel phi(r) = exp(-r^2 / (2 W^2)) / (2 pi W^2 (1 - exp(-R^2 / (2 W^2)))), cut at
R = 3 W and renormalised so each segment's kernel integrates to exactly 1. On every grid
node x:

    rho(x) = sum_i m_i phi(x - x_i) / c                (bulk density, kg/m^3; c the depth)
    j(x)   = sum_i m_i v_i phi(x - x_i) / c            (momentum density)
    v(x)   = <j> / <rho>                               (mass-weighted mean velocity)

with < > the average over the window's frames. Width W: ``DEFAULT_WIDTH_CELLS`` segment
lengths (2 l = 2 cm in the scaled box, 0.13 w: wide enough to smooth single segments, narrow
enough to resolve the duct), grid spacing W / 2. Mass conserved: the grid sum of rho times
the cell area times c equals the segments' mass, to the kernel's discrete sampling (checked:
``mass_error``, tolerance MASS_TOL = 1 %; the grid reaches R beyond the box). The window:
frames after the fill (level control's fill end, else the first pull-off), else the last
20 % of the run.

The stress (the contact part sum over contacts f_ij (x) r_ij phi along the branch) needs
the run's contact forces (``[outputs] contacts = true``); a run without them gives velocity
and density only, with a ``stress_reason``.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from plaiting.geometry import JBoxGeometry

DEFAULT_WIDTH_CELLS = 2.0  # kernel width W in segment lengths
CUT = 3.0  # kernel cut at R = CUT W
MASS_TOL = 0.01


@numba.njit(cache=True)
def gaussian_cg_kernel(pos, vel, mass, x0, y0, dx, nx, ny, width, cut):
    """Coarse-grain points onto an (ny, nx) node grid (x0 + i dx, y0 + j dx).

    pos (n, 2) m, vel (n, 2) m/s, mass (n,) kg. Returns (rho_area (ny, nx) kg/m^2,
    momentum (ny, nx, 2) kg/(m s)); each point's truncated kernel is normalised to 1.
    """
    rho = np.zeros((ny, nx))
    mom = np.zeros((ny, nx, 2))
    R = cut * width
    inv2w2 = 1.0 / (2.0 * width * width)
    norm = 1.0 / (2.0 * math.pi * width * width * (1.0 - math.exp(-R * R * inv2w2)))
    span = int(math.ceil(R / dx))
    for k in range(pos.shape[0]):
        px, py = pos[k, 0], pos[k, 1]
        ci = int(round((px - x0) / dx))
        cj = int(round((py - y0) / dx))
        for j in range(cj - span, cj + span + 1):
            if j < 0 or j >= ny:
                continue
            gy = y0 + j * dx - py
            for i in range(ci - span, ci + span + 1):
                if i < 0 or i >= nx:
                    continue
                gx = x0 + i * dx - px
                r2 = gx * gx + gy * gy
                if r2 > R * R:
                    continue
                wgt = mass[k] * norm * math.exp(-r2 * inv2w2)
                rho[j, i] += wgt
                mom[j, i, 0] += wgt * vel[k, 0]
                mom[j, i, 1] += wgt * vel[k, 1]
    return rho, mom


class FieldAccumulator:
    """Averages coarse-grained fields over the frames handed to :meth:`add`."""

    def __init__(self, geom: JBoxGeometry, segment_length_m: float, segment_mass_kg: float,
                 width_m: float | None = None):
        self.geom = geom
        self.width = width_m or DEFAULT_WIDTH_CELLS * segment_length_m
        self.dx = 0.5 * self.width
        R = CUT * self.width
        b = geom.b
        top = max(geom.inlet_height_m, geom.outlet_height_m)
        self.x0, self.y0 = -b - R, -b - R
        self.nx = int(math.ceil((2 * (b + R)) / self.dx)) + 1
        self.ny = int(math.ceil((top + b + 2 * R) / self.dx)) + 1
        self.m = segment_mass_kg
        self.rho = np.zeros((self.ny, self.nx))
        self.mom = np.zeros((self.ny, self.nx, 2))
        self.n = 0
        self.mass_err = 0.0
        self.t0 = self.t1 = math.nan

    def add(self, t: float, pos: np.ndarray, vel: np.ndarray) -> None:
        if not len(pos):
            return
        mass = np.full(len(pos), self.m)
        rho, mom = gaussian_cg_kernel(np.ascontiguousarray(pos, np.float64),
                                      np.ascontiguousarray(vel, np.float64), mass, self.x0,
                                      self.y0, self.dx, self.nx, self.ny, self.width, CUT)
        total = mass.sum()
        self.mass_err = max(self.mass_err, abs(rho.sum() * self.dx ** 2 - total) / total)
        self.rho += rho
        self.mom += mom
        self.n += 1
        self.t0 = t if self.n == 1 else self.t0
        self.t1 = t

    def result(self) -> dict:
        if self.n == 0:
            return {"reason": "no frames in the steady window", "density_kg_per_m3": None}
        c = self.geom.depth_m
        rho = self.rho / self.n
        with np.errstate(invalid="ignore", divide="ignore"):
            v = np.where(rho[..., None] > 0, self.mom / self.n / rho[..., None], np.nan)
        xs = self.x0 + self.dx * np.arange(self.nx)
        ys = self.y0 + self.dx * np.arange(self.ny)
        return {
            "kernel": "gaussian", "width_m": self.width, "cut_m": CUT * self.width,
            "grid_spacing_m": self.dx, "x_m": xs, "y_m": ys,
            "density_kg_per_m3": rho / c, "velocity_m_per_s": v,
            "n_frames": self.n, "window_s": [self.t0, self.t1],
            "mass_error": self.mass_err, "mass_tolerance": MASS_TOL,
            "stress_reason": "the run recorded no contacts: velocity and density only",
        }


def sample(res: dict, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(density (n,), velocity (n, 2)) of a fields result at points (n, 2), bilinear."""
    xs, ys = np.asarray(res["x_m"]), np.asarray(res["y_m"])
    rho, v = np.asarray(res["density_kg_per_m3"]), np.asarray(res["velocity_m_per_s"])
    dx = xs[1] - xs[0]
    fi = (pts[:, 0] - xs[0]) / dx
    fj = (pts[:, 1] - ys[0]) / dx
    i = np.clip(np.floor(fi).astype(int), 0, len(xs) - 2)
    j = np.clip(np.floor(fj).astype(int), 0, len(ys) - 2)
    a, b = fi - i, fj - j

    def bil(F):
        return ((1 - a) * (1 - b) * F[j, i].T + a * (1 - b) * F[j, i + 1].T
                + (1 - a) * b * F[j + 1, i].T + a * b * F[j + 1, i + 1].T).T

    return bil(rho), bil(np.nan_to_num(v))


def outlet_profile(res: dict, geom: JBoxGeometry, height_m: float, n: int = 31) -> dict:
    """The DEM's outlet profile at ``height_m``: x, density, vertical velocity, mass flux, and
    the flux asymmetry (outer half minus inner half over total), as the continuum's."""
    x = np.linspace(geom.a, geom.b, n)
    rho, v = sample(res, np.stack([x, np.full(n, height_m)], axis=1))
    mf = rho * v[:, 1]
    mid = 0.5 * (geom.a + geom.b)
    q_in = np.trapezoid(np.where(x <= mid, mf, 0.0), x)
    q_out = np.trapezoid(np.where(x >= mid, mf, 0.0), x)
    tot = np.trapezoid(mf, x)
    return {"height_m": height_m, "x_m": x.tolist(), "density_kg_per_m3": rho.tolist(),
            "vy_m_per_s": v[:, 1].tolist(), "mass_flux_kg_per_m2_s": mf.tolist(),
            "flux_asymmetry": float((q_out - q_in) / tot) if tot else None,
            "mass_flux_kg_per_s": float(tot * geom.depth_m)}
