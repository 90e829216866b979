"""The continuum solver against closed forms and the 1D model (``jbox validate continuum``).

Each check builds its own small problem with the solver core and returns its errors, each
with its tolerance (stated here, used by the validation case and the tests):

- Bingham plane Poiseuille: channel -h <= y <= h driven by a body force G (= -dp/dx),
  no-slip walls, plug |y| <= y0 = tau0 / G, u(y) = G (h^2 - y^2) / (2 mu_p)
  - tau0 (h - |y|) / mu_p outside it (u(y0) inside). Errors: max |u - u_exact| / max u
  (tolerance PROFILE_TOL) and |plug half-width - y0| / h, the half-width being the rigid
  (unyielded) area over twice the channel's length (PLUG_TOL);
- Bingham cylindrical Couette: annulus a <= r <= b, inner cylinder turning at Omega, outer
  fixed; tau(r) = T / (2 pi r^2) per length, yielded for r < r_y = sqrt(T / (2 pi tau0)), and
  Omega mu_p / tau0 = r_y^2 / (2 a^2) - 1/2 - ln(r_y / a) fixes r_y for the chosen Omega.
  Errors: |r_y(T measured in the sheared band) - r_y| / (b - a) and |r_y(rigid area =
  pi (b^2 - r_y^2)) - r_y| / (b - a) (YIELD_RADIUS_TOL);
- Janssen: a straight duct of width w, 4 lambda_J tall, fed as a plug at the top and drawn
  as a plug at the bottom, Coulomb walls mu_w, sigma_0 above the wall shear (rho g w): the
  column slides as a plug whose stress is isotropic (K = 1), so the section mean of p must
  follow the 1D model's Janssen closed form rho g lambda (1 - exp(-z / lambda)), lambda =
  w / (2 mu_w) (:func:`plaiting.model1d.solve.janssen_inlet_Pa` with K = 1). Error: max over
  depths of |p - p_J| / (rho g lambda) (JANSSEN_TOL); the continuum's own K at the wall is
  reported;
- mass conservation in the box: the mass flux through five sections from the inlet top to
  the bed surface against lambda_l U (MASS_TOL), incompressible, compressible with rho(p) of
  the solve's p, and compressible with the density of the 1D model's pressure (model1d);
- the known density field with a constant density law is the incompressible solve, an
  independent check of the variable-density terms (they vanish for a constant rho) and of
  the field's use in gravity and the feed (:func:`constant_density_identity`): one linear
  solve from the same iterate gives the same u and p to the system's round-off
  (IDENTITY_LINEAR_TOL, relative to the largest value: the penalised, nearly rigid saddle
  point system turns a 1e-15 change into 1e-6), the whole Picard solve to its own tolerance
  (IDENTITY_SOLVE_TOL, the Picard tolerance: the iterations amplify that round-off).

``resolution`` scales every mesh (1 = the default cells; the ladder's rungs 0.5-2).
"""

from __future__ import annotations

import math
import time

import numpy as np

from plaiting.continuum.material import PlasticLaw
from plaiting.continuum.mesh import annulus, rectangle
from plaiting.continuum.problem import Problem, Wall
from plaiting.continuum.stokes import Solver

PROFILE_TOL = 0.01
PLUG_TOL = 0.04  # about half a row of cells of the default mesh (2 h / 32 = 0.0625 h)
YIELD_RADIUS_TOL = 0.03
JANSSEN_TOL = 0.02
MASS_TOL = 0.01
# one linear solve: the system's round-off (on the validation box a 1e-15 relative change of
# a constant density alone moves p by 1.3e-6 of its largest value)
IDENTITY_LINEAR_TOL = 1e-5
IDENTITY_SOLVE_TOL = 1e-4  # the whole Picard solve: the Picard tolerance


def _const(rho: float):
    return lambda p: np.full(np.shape(p), rho, dtype=float)


def _zero(x):
    return np.zeros_like(x)


def poiseuille(resolution: float = 1.0, regularisation: float = 1e-4) -> dict:
    """Bingham plane Poiseuille (module docstring): h = 1, G = 1, tau0 = 0.3, mu_p = 1."""
    h, G, tau0, mu = 1.0, 1.0, 0.3, 1.0
    y0 = tau0 / G
    umax = G * (h * h - y0 * y0) / (2 * mu) - tau0 * (h - y0) / mu
    ny = max(4, int(round(32 * resolution)))
    mesh = rectangle(0.0, 0.25, -h, h, 1, ny)
    prob = Problem(mesh, PlasticLaw(tau0, 0.0, mu), (G, 0.0), _const(1.0),
                   dirichlet={"bottom": ((0, 1), _zero), "top": ((0, 1), _zero),
                              "left": ((1,), _zero), "right": ((1,), _zero)},
                   rate_scale_per_s=umax / h, velocity_scale_m_per_s=umax)
    t0 = time.perf_counter()
    sol = Solver(prob).solve(regularisation * umax / h, tol=1e-5, max_iter=300)
    y = np.linspace(-h, h, 401)
    P = sol.basis_u.probes(np.stack([np.full_like(y, 0.125), y]))
    u = (P @ sol.u)[: len(y)]
    exact = np.where(np.abs(y) <= y0, umax,
                     G * (h * h - y * y) / (2 * mu) - tau0 * (h - np.abs(y)) / mu)
    dx = sol.solver.cells.dx
    plug = float(np.sum(dx[~sol.yielded()])) / (2 * 0.25)  # rigid area / (2 L)
    return {"profile_error": float(np.max(np.abs(u - exact)) / umax),
            "plug_half_width": plug, "plug_half_width_exact": y0,
            "plug_error": abs(plug - y0) / h, "converged": sol.converged,
            "iterations": len(sol.history), "wall_s": time.perf_counter() - t0,
            "cells": int(mesh.t.shape[1])}


def couette_yield_radius(a: float, omega: float, mu: float, tau0: float) -> float:
    """r_y solving Omega mu / tau0 = r_y^2 / (2 a^2) - 1/2 - ln(r_y / a) (r_y > a)."""
    from scipy.optimize import brentq

    def f(r):
        return r * r / (2 * a * a) - 0.5 - math.log(r / a) - omega * mu / tau0

    return float(brentq(f, a * (1 + 1e-12), 100 * a))


def couette(resolution: float = 1.0, regularisation: float = 3e-3) -> dict:
    """Bingham Couette (module docstring): a = 1, b = 2, tau0 = 1, mu_p = 1, r_y = 1.4.
    The torque per length is T = 2 pi r^2 |tau| averaged over the quadrature points of the
    sheared band a < r < (a + r_y) / 2 (constant there in the exact solution)."""
    a, b, tau0, mu = 1.0, 2.0, 1.0, 1.0
    ry = 1.4
    omega = tau0 / mu * (ry * ry / (2 * a * a) - 0.5 - math.log(ry / a))
    nr = max(4, int(round(12 * resolution)))
    nth = max(24, int(round(64 * resolution)))
    mesh = annulus(a, b, nr, nth)

    def turning(x):
        return np.stack([-omega * x[1], omega * x[0]])

    prob = Problem(mesh, PlasticLaw(tau0, 0.0, mu), (0.0, 0.0), _const(1.0),
                   dirichlet={"inner": ((0, 1), turning), "outer": ((0, 1), _zero)},
                   gauge="outer", rate_scale_per_s=omega, velocity_scale_m_per_s=omega * a)
    t0 = time.perf_counter()
    sol = Solver(prob).solve(regularisation * omega, tol=1e-5, max_iter=150)
    xq = np.asarray(sol.basis_u.global_coordinates().value)
    rq = np.hypot(xq[0], xq[1])
    tau = 2.0 * sol.viscosity() * sol.rate()
    band = rq < 0.5 * (a + ry)
    T = float(np.sum((2 * math.pi * rq * rq * tau * sol.solver.cells.dx)[band])
              / np.sum(sol.solver.cells.dx[band]))
    ry_T = math.sqrt(T / (2 * math.pi * tau0))
    rigid = float(np.sum(sol.solver.cells.dx[~sol.yielded()]))  # pi (b^2 - r_y^2) exact
    ry_edge = math.sqrt(max(b * b - rigid / math.pi, 0.0))
    return {"yield_radius_exact": ry, "yield_radius_from_torque": ry_T,
            "yield_radius_from_yielded_region": ry_edge,
            "torque_error": abs(ry_T - ry) / (b - a),
            "edge_error": abs(ry_edge - ry) / (b - a), "torque_per_length": T,
            "converged": sol.converged, "iterations": len(sol.history),
            "wall_s": time.perf_counter() - t0, "cells": int(mesh.t.shape[1])}


def janssen(resolution: float = 1.0, regularisation: float = 1e-3, mu_w: float = 0.15,
            width: float = 0.15, rho: float = 200.0, g: float = 9.81) -> dict:
    """Straight inlet with wall friction against the 1D model's Janssen column (K = 1)."""
    from plaiting.model1d.solve import janssen_inlet_Pa

    lam = width / (2 * mu_w)
    H = 4 * lam
    nx = max(4, int(round(8 * resolution)))
    ny = int(round(H / (width / nx) / 2))  # cells twice as tall as wide: a plug
    mesh = rectangle(0.0, width, 0.0, H, nx, ny)
    V = 0.01

    def plug(x):
        return np.stack([np.zeros(x.shape[1:]), np.full(x.shape[1:], -V)])

    law = PlasticLaw(rho * g * width, 0.0, 0.0)  # above the wall shear rho g w / 2
    prob = Problem(mesh, law, (0.0, -g), _const(rho),
                   dirichlet={"top": ((0, 1), plug), "bottom": ((0, 1), plug)},
                   walls={"left": Wall(mu_w), "right": Wall(mu_w)}, gauge="top",
                   rate_scale_per_s=V / width, velocity_scale_m_per_s=V)
    t0 = time.perf_counter()
    sol = Solver(prob).solve(regularisation * V / width, tol=1e-5, max_iter=200)

    class _P:  # the 1D closed form's inputs
        density = type("D", (), {"rho_loose_kg_per_m3": rho})()
        janssen_length_m = lam
        gravity_m_per_s2 = g

    zs = np.linspace(0.1, 0.75, 8) * H  # away from the plug ends
    xs = np.linspace(0.0, width, 41)[1:-1]
    errs = []
    scale = rho * g * lam
    for z in zs:
        pts = np.stack([xs, np.full_like(xs, H - z)])
        p = sol.basis_p.probes(pts) @ sol.p
        errs.append(abs(float(np.mean(p)) - janssen_inlet_Pa(_P, z)) / scale)
    x, sig, _, _, _ = sol.wall_stress("left")
    mid = (x[1] > 0.25 * H) & (x[1] < 0.75 * H)
    pw = sol.basis_p.probes(np.stack([np.full(mid.sum(), 0.5 * width), x[1][mid]])) @ sol.p
    K = float(np.mean(sig[mid] / pw))
    return {"janssen_error": float(max(errs)), "lateral_stress_ratio_K": K,
            "janssen_length_m": lam, "converged": sol.converged,
            "iterations": len(sol.history), "wall_s": time.perf_counter() - t0,
            "cells": int(mesh.t.shape[1])}


def mass_conservation(scn, resolution: float = 1.0) -> dict:
    """The box's mass fluxes against the feed, incompressible and compressible."""
    from plaiting.continuum.answers import mass
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario

    out = {}
    t0 = time.perf_counter()
    cp0 = params_from_scenario(scn)
    for label, comp, src in (("incompressible", False, "solved"),
                             ("compressible", True, "solved"), ("model1d", True, "model1d")):
        cp = cp0.with_(compressible=comp, density_source=src, cell_m=cp0.cell_m / resolution,
                       regularisation=max(cp0.regularisation, 1e-2))
        sol = solve(cp)
        ms = mass(cp, sol)
        out[label] = {"error": ms["mass_conservation_error"],
                      "fluxes_kg_per_s": ms["mass_flux_kg_per_s"],
                      "converged": sol.converged}
    out["error"] = max(v["error"] for v in out.values() if isinstance(v, dict))
    out["wall_s"] = time.perf_counter() - t0
    return out


def constant_density_identity(scn, resolution: float = 1.0) -> dict:
    """The box with the 1D model's density law made constant (its loose density), solved
    incompressible and with the known density field (``density = "model1d"``): the largest
    difference of u and of p over their largest values, for one linear solve from the
    incompressible solution (``linear_error``, IDENTITY_LINEAR_TOL) and for the whole solve
    (``solve_error``, IDENTITY_SOLVE_TOL); ``error``: the larger of the two over its
    tolerance."""
    from dataclasses import replace

    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.model1d.density import DensityLaw

    t0 = time.perf_counter()
    cp0 = params_from_scenario(scn)
    r = cp0.m1d.density.rho_loose_kg_per_m3
    m1d = replace(cp0.m1d, density=DensityLaw("constant", r, r, 1.0))
    base = cp0.with_(m1d=m1d, rho_const_kg_per_m3=r, cell_m=cp0.cell_m / resolution,
                     regularisation=max(cp0.regularisation, 1e-2))
    inc = solve(base.with_(compressible=False))
    fix = solve(base.with_(compressible=True, density_source="model1d"))

    def diff(u1, p1, u2, p2):
        return max(float(np.max(np.abs(u2 - u1)) / np.max(np.abs(u1))),
                   float(np.max(np.abs(p2 - p1)) / np.max(np.abs(p1))))

    ua, pa = inc.solver.linear_solve(inc.u, inc.p, inc.eps)
    ub, pb = fix.solver.linear_solve(inc.u, inc.p, inc.eps, fix.solver.rho_fixed)
    lin = diff(ua, pa, ub, pb)
    whole = diff(inc.u, inc.p, fix.u, fix.p)
    return {"error": max(lin / IDENTITY_LINEAR_TOL, whole / IDENTITY_SOLVE_TOL),
            "linear_error": lin, "solve_error": whole,
            "iterations": [len(inc.history), len(fix.history)],
            "converged": inc.converged and fix.converged, "wall_s": time.perf_counter() - t0}


def all_checks(scn, resolution: float = 1.0) -> dict:
    """Every check, with its errors normalised by its tolerance (``ratios``: <= 1 passes)."""
    po = poiseuille(resolution)
    co = couette(resolution)
    ja = janssen(resolution)
    ma = mass_conservation(scn, resolution)
    ident = constant_density_identity(scn, resolution)
    ratios = {
        "poiseuille_profile": po["profile_error"] / PROFILE_TOL,
        "poiseuille_plug": po["plug_error"] / PLUG_TOL,
        "couette_torque": co["torque_error"] / YIELD_RADIUS_TOL,
        "couette_edge": co["edge_error"] / YIELD_RADIUS_TOL,
        "janssen": ja["janssen_error"] / JANSSEN_TOL,
        "mass_incompressible": ma["incompressible"]["error"] / MASS_TOL,
        # the compressible Picard iteration does not converge on the box (known miss,
        # docs/continuum.md): its fluxes are those of the last iterate
        "mass_compressible": ma["compressible"]["error"] / MASS_TOL,
        "mass_model1d": ma["model1d"]["error"] / MASS_TOL,
        "constant_density_identity": ident["error"],
    }
    return {"poiseuille": po, "couette": co, "janssen": ja, "mass": ma,
            "constant_density_identity": ident, "ratios": ratios,
            "tolerances": {"profile": PROFILE_TOL, "plug": PLUG_TOL,
                           "yield_radius": YIELD_RADIUS_TOL, "janssen": JANSSEN_TOL,
                           "mass": MASS_TOL, "identity_linear": IDENTITY_LINEAR_TOL,
                           "identity_solve": IDENTITY_SOLVE_TOL}}
