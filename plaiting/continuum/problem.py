"""What one steady solve of the plastic flow is given and what it gives back.

:class:`Problem` holds the inputs of a solve in SI units: the triangle mesh with named
boundaries (:mod:`plaiting.continuum.mesh`), the plastic law
(:mod:`plaiting.continuum.material`), the body acceleration, the density law rho(p) or a
known density field rho(x), the Dirichlet velocities and the walls (:class:`Wall`: Coulomb
friction or no-slip, fixed or moving), the pressure gauge and the scales that start the eps
continuation and regularise the wall slip. :class:`Solution` holds the converged velocity
(P2) and pressure (P1) dofs with the history of the iteration that reached them, and reads
the fields a solve answers with from them: |D'|, p, the effective viscosity, where the tow
has yielded, the density, and the stress and slip on a wall. It evaluates those through its
:class:`~plaiting.continuum.stokes.Solver`, whose arrays at the quadrature points it shares;
the solve itself is :mod:`plaiting.continuum.stokes`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from skfem import Basis

from plaiting.continuum.material import PlasticLaw


@dataclass(frozen=True)
class Wall:
    """A wall boundary: friction mu_w (None: no-slip), wall velocity (x (2, n) -> (2, n));
    the velocity's tangential part drives the tow (Couette's moving cylinder)."""

    friction: float | None
    velocity: Callable | None = None


@dataclass
class Problem:
    """One steady solve's inputs (SI units).

    mesh: skfem MeshTri with named boundaries; law: the plastic law; body_m_per_s2: (bx, by);
    density: rho(p) (kg/m^3, a callable of p in Pa, arrays in and out); compressible: use
    rho(p) in mass conservation (else rho(p) only weighs the tow); dirichlet: boundary name
    -> (components (0 = x, 1 = y), x (2, n) -> values (2, n)); walls: boundary name -> Wall;
    gauge: None, or a boundary name on which the mean p is set to 0 (needed when no
    boundary is traction-free); rate_scale_per_s: the problem's strain rate (U / w), eps_0;
    velocity_scale_m_per_s: U, for the slip regularisation delta = SLIP_REG U;
    fixed_mass_inflow: compressible, the Dirichlet values are those of tow at rho(0) and the
    mass flux rho u they carry is kept: the speed there is scaled by rho(0) / rho(p), p from
    the previous iterate (a feed enters at a given mass flow, its speed set by the density
    it arrives at; with the speed imposed instead, a loaded top would take in more mass);
    density_field: None, or a known density (points (2, n) m -> (n,) kg/m^3) used instead
    of rho(p) in gravity and, with compressible, in div(rho u) = 0 (interpolated at the
    pressure nodes, P1).
    """

    mesh: object
    law: PlasticLaw
    body_m_per_s2: tuple[float, float]
    density: Callable
    dirichlet: dict = field(default_factory=dict)
    walls: dict = field(default_factory=dict)
    compressible: bool = False
    gauge: str | None = None
    rate_scale_per_s: float = 1.0
    velocity_scale_m_per_s: float = 1.0
    slip_regularisation: float = 1e-3
    fixed_mass_inflow: bool = False
    density_field: Callable | None = None


@dataclass
class Solution:
    """The converged fields and how they were reached.

    solver: the :class:`~plaiting.continuum.stokes.Solver` that reached it, which the fields
    below are read through; u: velocity dofs (basis_u.N,), p: pressure dofs (basis_p.N,);
    eps: the final regularisation (1/s); history: one row per Picard iteration (eps, change,
    wall time); converged: every level met the tolerance; solve_s: wall time.
    """

    problem: Problem
    solver: object  # the stokes.Solver (not imported here: that module imports this one)
    basis_u: Basis
    basis_p: Basis
    u: np.ndarray
    p: np.ndarray
    eps: float
    history: list
    converged: bool
    solve_s: float

    # -- fields at the cells' quadrature points (cells x points) ---------------------------
    def rate(self) -> np.ndarray:
        """|D'| (1/s)."""
        return self.solver.cell_rate(self.u)

    def p_at(self) -> np.ndarray:
        return self.solver.cell_p(self.p)

    def viscosity(self) -> np.ndarray:
        return self.problem.law.viscosity(self.rate(), self.eps, self.p_at())

    def yielded(self) -> np.ndarray:
        return self.problem.law.yielded(self.rate(), self.eps, self.p_at())

    def density(self) -> np.ndarray:
        """rho (kg/m^3) at the cells' quadrature points (cells x points)."""
        if self.solver.rho_fixed is not None:
            return self.solver.cell_p(self.solver.rho_fixed)
        return np.asarray(self.problem.density(np.maximum(self.p_at(), 0.0)), float) * \
            np.ones(self.solver.cells.dx.shape)

    def density_at(self, pts: np.ndarray, p: np.ndarray) -> np.ndarray:
        """rho (kg/m^3, (n,)) at points (2, n) where the pressure is p (n,) Pa."""
        if self.solver.rho_fixed is not None:
            return self.basis_p.probes(pts) @ self.solver.rho_fixed
        return np.asarray(self.problem.density(np.maximum(p, 0.0)), float) * np.ones(len(p))

    def density_nodes(self) -> np.ndarray:
        """rho (kg/m^3) at the pressure (P1) nodes, (basis_p.N,)."""
        if self.solver.rho_fixed is not None:
            return self.solver.rho_fixed
        return np.asarray(self.problem.density(np.maximum(self.p, 0.0)), float) * \
            np.ones(len(self.p))

    def wall_stress(self, name: str):
        """(x (2, nf, nq), sigma_n, tau_nt, u_t, dx) on wall ``name`` (see Solver.wall_state)."""
        f = self.solver.walls[name]
        sig, tau, ut, _ = self.solver.wall_state(name, self.u, self.p, self.eps)
        return f.x, sig, tau, ut, f.dx
