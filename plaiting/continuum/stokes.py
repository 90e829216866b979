"""The solver core: a steady, inertia-free flow of a regularised plastic material (FEM).

Unknowns: velocity u (Taylor-Hood P2, vector) and the mean compressive stress p (P1), on a
triangle mesh (:mod:`plaiting.continuum.mesh`) whose boundary facets carry names. Equations
(the force balance with inertia neglected and the flow law, docs/continuum.md "Model"):

    -div(2 lambda D'(u)) + grad p = rho b          (b the body acceleration: gravity)
    div u = 0                                      (incompressible)
    div u + u . grad(ln rho(p)) = 0                (compressible: div(rho u) = 0, rho(p) lagged)
    div u + u . grad(ln rho(x)) = 0                (a known density field rho(x): linear)

weak form: sum over cells of 2 lambda D'(u):D'(v) - p div v = rho b . v, -q (div u + ...) = 0,
plus boundary terms:

- Dirichlet velocity components on named boundaries (inflow, moving or no-slip walls);
- walls that hold the normal velocity at zero by a penalty kappa (u.n)(v.n) with
  kappa = PENALTY lambda_rigid / h, lambda_rigid = mu_p + sigma_0 / (2 eps) the largest
  viscosity the law gives there (weighing the local, yielded viscosity instead lets a
  sheared wall layer leak a few per cent of the flux through the wall), and regularised
  Coulomb friction on the tangential velocity: the wall's traction on the tow is
  -mu_w sigma_n^+ u_t / sqrt(u_t^2 + delta^2), a Robin term
  beta (u.t)(v.t) with beta lagged (sigma_n^+ = max(sigma_n, 0): a wall only pushes);
  friction None is a no-slip wall (the same penalty on u.t);
- everything else traction-free (the outlet bed surface).

Nonlinearity: Picard on the effective viscosity lambda(|D'|, p), the wall friction
coefficient beta and, compressible, rho(p): each iteration assembles and solves the linear
saddle-point system with the coefficients of the previous iterate (direct sparse solve,
SuperLU). With a known density field rho(x) (``Problem.density_field``: the density of the
1D model's pressure) the density is no unknown: gravity and the continuity rows carry the
fixed rho(x), and the iteration is the incompressible one's. Compressible with rho(p) of the
solve's own p, the density is a state of its own at the pressure nodes, started at
the densest tow and under-relaxed toward rho(p) apart from the velocity (rho(p) of the 1D law
changes over a few Pa, far less than the pressure of a nearly rigid zone is determined to).
Continuation in eps: from eps_0 = the problem's strain-rate scale (nearly
Newtonian, one solve converges) down by EPS_STEP per level to the target eps, each level
started from the last. Picard rather than Newton because it is robust from any start for the
regularised Bingham law (each step minimises a convex quadratic), needs no derivative of the
regularisation and of the lagged friction, and the continuation keeps its iteration count
per level small; its convergence is linear, which the ladder in docs/continuum.md measures.
Each Picard step is mixed with the past ones (Anderson mixing, depth ANDERSON_DEPTH),
restarted at each eps level.

Here: the :class:`Solver` (assembly of the saddle-point system, the linear solve, the Picard
iteration with its continuation) and the Anderson mixing. A solve's inputs and its result
are :mod:`plaiting.continuum.problem`; the shape functions' arrays at the quadrature points
that each iteration weighs are :mod:`plaiting.continuum.quadrature`.
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu
from skfem import Basis, ElementTriP1, ElementTriP2, ElementVector

from plaiting.continuum.problem import Problem, Solution
from plaiting.continuum.quadrature import _at, _Cells, _Facets

PENALTY = 1e4  # wall normal penalty kappa = PENALTY * lambda / h
EPS_STEP = 10.0  # eps continuation: each level eps / 10
LEVEL_ITER = 12  # Picard iterations at most on a level before the last
ANDERSON_DEPTH = 5  # Anderson mixing of the Picard map: past iterates kept
DENSITY_RELAX = 0.15  # compressible: under-relaxation of the lagged density (0.3 stalls at 1e-2)
PIVOT = 0.1  # SuperLU partial-pivoting threshold: 1.0 fills the factors 3-5 times slower
PERMC = "COLAMD"  # SuperLU column ordering: the fastest here (MMD orderings 10-300 x slower)


class Solver:
    """Assembles and solves one :class:`Problem`: the shape functions' arrays are built once,
    each Picard iteration only weighs them with the new coefficients (numpy) and factorises."""

    def __init__(self, prob: Problem):
        self.prob = prob
        m = prob.mesh
        self.bu = Basis(m, ElementVector(ElementTriP2()), intorder=4)
        self.bp = self.bu.with_element(ElementTriP1())
        self.nu, self.np_ = self.bu.N, self.bp.N
        self.cells = _Cells(self.bu, self.bp)
        self.walls = {name: _Facets(m, m.boundaries[name], self.bu.elem) for name in prob.walls}
        c = self.cells
        nb, npb = c.edofs.shape[0], c.pdofs.shape[0]
        # sparsity of the viscous block (e, i, j) and of the pressure block (e, k, j)
        self.K_rows = np.broadcast_to(c.edofs.T[:, :, None], (c.edofs.shape[1], nb, nb)).ravel()
        self.K_cols = np.broadcast_to(c.edofs.T[:, None, :], (c.edofs.shape[1], nb, nb)).ravel()
        self.B_rows = np.broadcast_to(c.pdofs.T[:, :, None],
                                      (c.edofs.shape[1], npb, nb)).ravel()
        self.B_cols = np.broadcast_to(c.edofs.T[:, None, :],
                                      (c.edofs.shape[1], npb, nb)).ravel()
        self.B0 = np.einsum("keq,jeq,eq->ekj", c.psi, c.div, c.dx).ravel()
        # Dirichlet dofs and values
        fixed, x0 = [], np.zeros(self.nu)
        for name, (comps, fn) in prob.dirichlet.items():
            dofs = self.bu.get_dofs(name)
            for comp in comps:
                idx = dofs.all([f"u^{comp + 1}"])
                vals = np.asarray(fn(self.bu.doflocs[:, idx]))
                x0[idx] = vals[comp]
                fixed.append(idx)
        self.fixed_u = np.unique(np.concatenate(fixed)) if fixed else np.zeros(0, int)
        self.x0 = x0
        self.p_at_fixed = None  # (n_fixed, np_) P1 interpolation of p at the fixed dofs
        if prob.compressible and prob.fixed_mass_inflow and len(self.fixed_u):
            self.p_at_fixed = self.bp.probes(self.bu.doflocs[:, self.fixed_u])
        self.pin = None
        if prob.gauge is not None:  # pin one pressure dof; the mean is set after each solve
            gf = _Facets(m, m.boundaries[prob.gauge], self.bu.elem)
            self.pin = int(np.unique(gf.pdofs)[0])
            wts = np.zeros(self.np_)
            np.add.at(wts, gf.pdofs, np.einsum("kfq,fq->kf", gf.psi, gf.dx))
            self.gauge_weights = wts / wts.sum()
        self.delta = prob.slip_regularisation * prob.velocity_scale_m_per_s
        self.fixed_all = np.concatenate([self.fixed_u] + (
            [np.array([self.nu + self.pin])] if self.pin is not None else []))
        self.is_fixed = np.zeros(self.nu + self.np_, bool)
        self.is_fixed[self.fixed_all] = True
        # P1 shape functions' gradients at the cells' quadrature points (np_b, 2, nel, nq)
        self.pgrad = np.stack([np.asarray(self.bp.basis[k][0].grad)
                               for k in range(len(self.bp.basis))])
        # a known density field at the pressure nodes (kg/m^3, (np_,)), or None
        self.rho_fixed = None
        if prob.density_field is not None:
            self.rho_fixed = np.asarray(prob.density_field(self.bp.doflocs), float).copy()
            if not (np.all(np.isfinite(self.rho_fixed)) and np.all(self.rho_fixed > 0)):
                raise ValueError("the density field must be finite and positive")
            self.rho_ref = float(prob.density(0.0))

    # -- fields of an iterate ---------------------------------------------------------------
    def cell_rate(self, u):
        c = self.cells
        return np.hypot(_at(u, c.edofs, c.a), _at(u, c.edofs, c.b))

    def cell_p(self, p):
        c = self.cells
        return np.einsum("ke,keq->eq", p[c.pdofs], c.psi)

    def wall_state(self, name: str, u, p, eps):
        """(sigma_n, tau_nt, u_t, eta) at the facet quadrature points of wall ``name``:
        sigma_n the compressive normal stress (> 0: the wall pushes), tau_nt the tow's shear
        traction along t = (-n_y, n_x), u_t the slip velocity (relative to a moving wall)."""
        f = self.walls[name]
        a, b = _at(u, f.edofs, f.a), _at(u, f.edofs, f.b)
        pf = np.einsum("ke,keq->eq", p[f.pdofs], f.psi)
        eta = self.prob.law.viscosity(np.hypot(a, b), eps, pf)
        nx, ny = f.n
        dnn = a * (nx * nx - ny * ny) + 2.0 * b * nx * ny
        dnt = -2.0 * a * nx * ny + b * (nx * nx - ny * ny)
        sigma_n = pf - 2.0 * eta * dnn
        ut = np.einsum("ie,ieq->eq", u[f.edofs], f.vt)
        wall = self.prob.walls[name]
        if wall.velocity is not None:
            ut = ut - np.einsum("ceq,ceq->eq", np.asarray(wall.velocity(f.x)), f.t)
        return sigma_n, 2.0 * eta * dnt, ut, eta

    # -- one linear solve ---------------------------------------------------------------------
    def linear_solve(self, u, p, eps, rho_nodes=None, newton_density=None):
        """The next Picard iterate from (u, p) (None: the first, Newtonian at eps).
        rho_nodes (basis_p.N,) kg/m^3: the lagged density at the pressure nodes
        (compressible); None: rho(p) of this iterate. newton_density (basis_p.N,) 1/Pa:
        d ln rho / dp at the nodes, to linearise ln rho(p) about p in the continuity rows
        (a Newton step in the density; tried on the box and diverging there, docs/continuum.md)
        instead of lagging it; None: lagged."""
        prob, c, law = self.prob, self.cells, self.prob.law
        if u is None:
            pq = np.zeros(c.dx.shape)
            eta = np.full(c.dx.shape, float(law.viscosity(0.0, eps, 0.0)))
        else:
            pq = self.cell_p(p)
            eta = law.viscosity(self.cell_rate(u), eps, pq)
        if rho_nodes is not None:
            rho = self.cell_p(rho_nodes)
        else:
            rho = np.asarray(prob.density(np.maximum(pq, 0.0)), float) * np.ones(c.dx.shape)
        w = 4.0 * eta * c.dx
        Kd = (np.einsum("ieq,jeq,eq->eij", c.a, c.a, w)
              + np.einsum("ieq,jeq,eq->eij", c.b, c.b, w)).ravel()
        bx, by = prob.body_m_per_s2
        f = np.zeros(self.nu)
        np.add.at(f, c.edofs, np.einsum("iceq,c,eq->ie", c.val, np.array([bx, by]), rho * c.dx))
        rows, cols, data = [self.K_rows], [self.K_cols], [Kd]
        for name, wall in prob.walls.items():
            fa = self.walls[name]
            if u is None:
                eta_f = np.full(fa.dx.shape, float(law.viscosity(0.0, eps, 0.0)))
                sig, ut = np.zeros(fa.dx.shape), np.zeros(fa.dx.shape)
            else:
                sig, _, ut, eta_f = self.wall_state(name, u, p, eps)
            if u is not None:  # the penalty weighs the rigid (largest) viscosity at the wall
                eta_f = law.viscosity(0.0, eps, np.einsum("ke,keq->eq", p[fa.pdofs], fa.psi))
            kn = PENALTY * eta_f / fa.h
            if wall.friction is None:
                kt = kn
            else:
                kt = wall.friction * np.maximum(sig, 0.0) / np.sqrt(ut * ut + self.delta ** 2)
            Wd = (np.einsum("ifq,jfq,fq->fij", fa.vn, fa.vn, kn * fa.dx)
                  + np.einsum("ifq,jfq,fq->fij", fa.vt, fa.vt, kt * fa.dx)).ravel()
            nbf = fa.edofs.shape[0]
            nf = fa.edofs.shape[1]
            rows.append(np.broadcast_to(fa.edofs.T[:, :, None], (nf, nbf, nbf)).ravel())
            cols.append(np.broadcast_to(fa.edofs.T[:, None, :], (nf, nbf, nbf)).ravel())
            data.append(Wd)
            if wall.velocity is not None:
                uwt = np.einsum("cfq,cfq->fq", np.asarray(wall.velocity(fa.x)), fa.t)
                np.add.at(f, fa.edofs, np.einsum("ifq,fq->if", fa.vt, kt * uwt * fa.dx))
        # pressure blocks: -B^T (velocity rows) and -B (continuity rows)
        Bd = self.B0
        if prob.compressible and self.rho_fixed is not None:
            # a known field: q div(rho u) / rho_ref in full, rho P1; its rows sum to the
            # boundary's mass flux exactly (rho_ref = rho at the feed keeps the scale of B)
            rr = self.rho_fixed / self.rho_ref
            rq = self.cell_p(rr)
            gr = np.asarray(self.bp.interpolate(rr).grad)  # (2, nel, nq)
            dr = c.div * rq[None] + np.einsum("iceq,ceq->ieq", c.val, gr)
            Bc = np.einsum("keq,jeq,eq->ekj", c.psi, dr, c.dx).ravel()
        elif prob.compressible and (u is not None or rho_nodes is not None):
            lr = np.log(rho_nodes if rho_nodes is not None else
                        np.asarray(prob.density(np.maximum(p, 0.0)), float))
            # grad ln rho at the quadrature points: P1 gradient, constant per cell
            glr = np.asarray(self.bp.interpolate(lr).grad)  # (2, nel, nq)
            vg = np.einsum("iceq,ceq->ieq", c.val, glr)
            Bc = Bd + np.einsum("keq,jeq,eq->ekj", c.psi, vg, c.dx).ravel()
        else:
            Bc = Bd
        nu = self.nu
        rows += [self.B_cols, self.B_rows + nu]
        cols += [self.B_rows + nu, self.B_cols]
        data += [-Bd, -Bc]
        newton_rhs = None
        if newton_density is not None and u is not None:
            # d ln rho / dp at the nodes: ln rho(p) ~ ln rho(p_k) + s (p - p_k) in u.grad ln rho
            s_n = newton_density
            uq = _at(u, c.edofs, c.val)  # (2, nel, nq)
            adv = np.einsum("ceq,jceq->jeq", uq, self.pgrad)  # u_k . grad psi_j
            Cd = np.einsum("keq,jeq,eq->ekj", c.psi, adv, c.dx) * s_n[c.pdofs.T][:, None, :]
            Cr = np.broadcast_to(c.pdofs.T[:, :, None], Cd.shape).ravel() + nu
            Cc = np.broadcast_to(c.pdofs.T[:, None, :], Cd.shape).ravel() + nu
            rows.append(Cr)
            cols.append(Cc)
            data.append(-Cd.ravel())
            newton_rhs = -sp.csr_matrix((Cd.ravel(), (Cr - nu, Cc - nu)),
                                        shape=(self.np_, self.np_)) @ p
        rows, cols, data = np.concatenate(rows), np.concatenate(cols), np.concatenate(data)
        keep = ~self.is_fixed[rows]
        N = nu + self.np_
        fx = self.fixed_all
        rows = np.concatenate([rows[keep], fx])
        cols = np.concatenate([cols[keep], fx])
        data = np.concatenate([data[keep], np.ones(len(fx))])
        A = sp.csc_matrix((data, (rows, cols)), shape=(N, N))
        rhs = np.concatenate([f, np.zeros(self.np_) if newton_rhs is None else newton_rhs])
        rhs[self.fixed_u] = self.x0[self.fixed_u]
        if self.p_at_fixed is not None and (u is not None or rho_nodes is not None):
            rho_in = (self.p_at_fixed @ rho_nodes if rho_nodes is not None else
                      np.asarray(prob.density(np.maximum(self.p_at_fixed @ p, 0.0)), float))
            rhs[self.fixed_u] *= float(prob.density(0.0)) / rho_in
        if self.pin is not None:
            rhs[nu + self.pin] = 0.0
        x = splu(A, permc_spec=PERMC, diag_pivot_thresh=PIVOT).solve(rhs)
        u_new, p_new = x[:nu], x[nu:]
        if self.pin is not None:
            p_new = p_new - float(self.gauge_weights @ p_new)
        return u_new, p_new

    def solve(self, eps_target: float, tol: float = 1e-4, max_iter: int = 60,
              relax: float = 1.0, eps_step: float = EPS_STEP, log=None,
              anderson: int = ANDERSON_DEPTH, density_relax: float = DENSITY_RELAX
              ) -> Solution:
        """Picard with continuation in eps (module docstring); ``log(row)`` per iteration.
        Levels before the last stop at 10 tol (they only start the next). The Picard map is
        accelerated by Anderson mixing of depth ``anderson`` (0: plain Picard, damped by
        ``relax``), restarted at each eps level. Compressible, the density is a state of its
        own at the pressure nodes, lagged and under-relaxed by ``density_relax``:
        rho <- rho + density_relax (rho(p) - rho); an iteration's change is the larger of
        the velocity's and the density's relative change (|rho(p) - rho| / |rho(p)|)."""
        t0 = time.perf_counter()
        eps0 = max(self.prob.rate_scale_per_s, eps_target)
        levels = [eps0]
        while levels[-1] > eps_target * (1 + 1e-9):
            levels.append(max(levels[-1] / eps_step, eps_target))
        u = p = rho = None
        history, ok = [], True
        comp = self.prob.compressible and self.rho_fixed is None  # rho(p) iterated
        if comp:  # start from the densest tow (p -> inf): incompressible
            rho = np.asarray(self.prob.density(np.full(self.np_, np.inf)), float)
        elif self.rho_fixed is not None:  # known: every iterate carries it
            rho = self.rho_fixed
        nu = self.nu
        dens = self.prob.density
        for k, eps in enumerate(levels):
            last = k == len(levels) - 1
            level_tol = tol if last else 10.0 * tol
            mix = _Anderson(anderson, relax)
            for it in range(max_iter if last else min(max_iter, LEVEL_ITER)):
                un, pn = self.linear_solve(u, p, eps, rho)
                d_rho = 0.0
                if u is None:
                    change = math.inf
                else:
                    change = float(np.linalg.norm(un - u) / max(np.linalg.norm(un), 1e-300))
                    x = mix.step(np.concatenate([u, p]), np.concatenate([un, pn]),
                                 nu, self.prob.velocity_scale_m_per_s)
                    un, pn = x[:nu], x[nu:]
                u, p = un, pn
                if comp:
                    target = np.asarray(dens(np.maximum(p, 0.0)), float) * np.ones(self.np_)
                    d_rho = float(np.linalg.norm(target - rho) / np.linalg.norm(target))
                    rho = rho + density_relax * (target - rho)
                    change = max(change, d_rho)
                row = {"level": k, "eps_per_s": eps, "iteration": it, "change": change,
                       "density_change": d_rho, "wall_s": time.perf_counter() - t0}
                history.append(row)
                if log:
                    log(row)
                if change < level_tol:
                    break
            else:
                ok = ok and not last
        return Solution(self.prob, self, self.bu, self.bp, u, p, levels[-1], history, ok,
                        time.perf_counter() - t0)


class _Anderson:
    """Anderson mixing of a fixed-point map x -> g(x) (Walker and Ni 2011), depth m; the
    velocity and pressure parts are scaled to comparable size for the least squares."""

    def __init__(self, m: int, relax: float):
        self.m, self.relax = m, relax
        self.dX, self.dF, self.prev = [], [], None

    def step(self, x, gx, nu, v_scale):
        f = gx - x
        scale = np.ones_like(x)
        scale[:nu] = 1.0 / max(v_scale, 1e-300)
        ps = np.max(np.abs(gx[nu:])) if len(gx) > nu else 1.0
        scale[nu:] = 1.0 / max(ps, 1e-300)
        fs = f * scale
        out = x + self.relax * f
        if self.m > 0 and self.prev is not None:
            x0, f0 = self.prev
            self.dX.append(x - x0)
            self.dF.append(fs - f0)
            if len(self.dX) > self.m:
                self.dX.pop(0)
                self.dF.pop(0)
            F = np.stack(self.dF, axis=1)
            gamma, *_ = np.linalg.lstsq(F, fs, rcond=None)
            X = np.stack(self.dX, axis=1)
            cand = out - (X + self.relax * (F / scale[:, None])) @ gamma
            if np.all(np.isfinite(cand)):
                out = cand
        self.prev = (x, fs)
        return out
