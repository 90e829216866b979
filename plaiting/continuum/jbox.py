"""The J-box as a continuum problem: domain, loads and boundaries, then one steady solve.

Domain (:func:`plaiting.continuum.mesh.jbox`): the inlet column from its top (y = fill) down,
the half-annulus bend a <= r <= b, the outlet up to the bed surface (y = bed), in the
scenario's own coordinates (origin at the bend centre, inlet at x < 0). Loads and boundaries:

- gravity, rho g downward: rho constant, the 1D law's rho(p) of the solve's p, or the known
  field rho(p_1D(s)) (``continuum.density = "model1d"``: the 1D model's pressure at the
  point's centreline coordinate s, :func:`pressure_1d`; a one-way coupling: the 1D model
  sets the density, the continuum the flow);
- inlet top: the feed, a plug entering at V_in = lambda_l U / (rho w c) (mass flux
  lambda_l U per depth c; compressible, rho is the density the top is at, lagged one
  iteration, so the mass flow stays lambda_l U whatever the load there), no sideways
  velocity; its normal stress is what the column above
  would have to add to drive the flow (``inlet_top_load_Pa``: <= 0 means the column's own
  weight is enough, > 0 that the box would need a push it has not got);
- the six walls: no penetration (penalty) and regularised Coulomb friction mu_w; a wall only
  pushes, so friction acts on sigma_n^+ and a normal stress that would pull (sigma_n < 0) is
  reported as the predicted gap (:mod:`plaiting.continuum.answers`), not enforced;
- the outlet bed surface: traction-free. The pull-off removes there whatever reaches it; the
  uniform pull-off V = Q / w is compared with the velocity arriving at the surface to give
  the tilt rate (answers).
"""

from __future__ import annotations

import numpy as np

from plaiting.continuum.mesh import jbox as jbox_mesh
from plaiting.continuum.params import ContinuumParams, G
from plaiting.continuum.problem import Problem, Solution, Wall
from plaiting.continuum.stokes import ANDERSON_DEPTH, Solver
from plaiting.geometry import WALL_PARTS, JBoxGeometry


def pressure_1d(cp: ContinuumParams, pts: np.ndarray) -> np.ndarray:
    """The 1D model's steady pressure p_1D(s) (Pa, (n,)) at points (2, n) m of the domain.

    s is the centreline coordinate of :meth:`plaiting.geometry.JBoxGeometry.centreline_coords`
    (the 1D model's own s: inlet h - y, bend h + r_c (theta + pi), outlet h + pi r_c + y), so
    a cross-section carries one pressure. Where the 1D push is spent (p <= 0: beyond its bed,
    or past its jam in the bend) the tow carries no load: p = 0, the loose density.
    """
    m = cp.m1d
    geo = JBoxGeometry(m.width_m, m.inner_radius_m, m.inlet_height_m, m.outlet_height_m,
                       m.depth_m)
    s, _ = geo.centreline_coords(np.asarray(pts, float).T, tol_m=1e-9 * m.width_m + 1e-12)
    if np.any(np.isnan(s)):
        raise ValueError("pressure_1d: a point lies outside the box")
    push = cp.steady1d.push
    s = np.maximum(s, push.s0_m)  # the column's top is p = 0 (points on it: round-off)
    return np.maximum(np.asarray(push.p(s), float), 0.0)


def density_1d(cp: ContinuumParams):
    """The known density field rho(p_1D(s)) (points (2, n) m -> (n,) kg/m^3)."""
    def field(pts):
        return np.asarray(cp.m1d.density(pressure_1d(cp, pts)), float)

    return field


def problem(cp: ContinuumParams) -> Problem:
    """The :class:`~plaiting.continuum.problem.Problem` of the box (module docstring)."""
    m = cp.m1d
    mesh = jbox_mesh(m.width_m, m.inner_radius_m, cp.fill_m, cp.bed_m, cp.cell_m)
    v_in = cp.inflow_speed_m_per_s

    def feed(x):
        return np.stack([np.zeros(x.shape[1:]), np.full(x.shape[1:], -v_in)])

    walls = {name: Wall(m.wall_friction) for name in WALL_PARTS}
    return Problem(
        mesh=mesh, law=cp.law, body_m_per_s2=(0.0, -m.gravity_m_per_s2 if m.gravity_m_per_s2
                                              else -G),
        density=cp.density, dirichlet={"inlet_top": ((0, 1), feed)}, walls=walls,
        compressible=cp.compressible, gauge=None, rate_scale_per_s=v_in / m.width_m,
        velocity_scale_m_per_s=v_in, slip_regularisation=cp.slip_regularisation,
        fixed_mass_inflow=True, density_field=density_1d(cp) if cp.fixed_density else None)


def solve(cp: ContinuumParams, log=None) -> Solution:
    """One steady solve of the box, continued in eps down to ``cp.eps_per_s``."""
    relax = 0.7 if cp.law.pressure_dependent else 1.0
    # compressible: plain Picard on (u, p), the density under-relaxed on its own (Anderson
    # mixing of the three together stalls at a density change of 2-6e-2)
    # (a known density field: no density state, the incompressible iteration)
    anderson = 0 if cp.compressible and not cp.fixed_density else ANDERSON_DEPTH
    return Solver(problem(cp)).solve(cp.eps_per_s, tol=cp.picard_tolerance,
                                     max_iter=cp.max_iterations, relax=relax, log=log,
                                     anderson=anderson)
