"""What one continuum solve of the box answers: the keys of ``jbox continuum --json``.

- ``velocity_profile_outlet``: across the outlet at ``height_m`` (x from the inner wall a to
  the outer b), the vertical velocity (m/s) and the mass flux per area rho v (kg/m^2/s);
- ``flux_asymmetry``: (outer-half minus inner-half mass flux) / total at that height;
- ``tilt_rate_deg_per_s``: the bed surface under a uniform pull-off. The surface rises at
  v(x) - V where v arrives (at the surface, y = bed) and V = Q / (w rho) leaves, uniform; the
  least-squares slope of that rate across the duct, in degrees per second, with
  :mod:`plaiting.analysis.bed_tilt`'s sign (positive: the outer-wall side (x = b) rises);
- ``inner_wall_contact``: on the inner bend wall (angle from the bend entry, 0-180 degrees)
  and the inner outlet wall (height), where the normal stress would pull (sigma_n < 0: the
  tow leaves the wall, the predicted gap), as intervals and as a fraction of the wall;
- ``wall_forces``: per wall part, normal_N (the integral of sigma_n over the wall, times the
  depth c; tensile parts counted negative) and shear_N (the friction force actually applied,
  mu_w sigma_n^+ |u_t| / sqrt(u_t^2 + delta^2)), as the 1D model gives them;
- ``yielded_fraction`` (area where |tau| >= 0.99 sigma_0) and ``yield_boundaries``: the
  yielded share of each cross-section along the centreline, the highest inlet section with
  at least ``SECTION_YIELDED`` of it yielded (where the inlet's plug turns plastic) and the
  outlet height above which no section is (where the outlet returns to rigid motion);
- ``radial_displacement``: radius at the bend's bottom (and exit) of the streamline that
  entered the bend at radius r (equal mass flux between it and the inner wall), beside the
  incompressible block's sqrt((a + b) r - a b) and kappa, the least-squares factor of the
  shift on the block's (both as :mod:`plaiting.analysis.bend`);
- ``stored_mass_kg`` (c times the integral of rho over the domain) and ``residence_time_s``
  (stored mass / lambda_l U: the mean transit time of a steady flow) beside the 1D model's;
- ``inlet_top_load_Pa`` (mean normal stress the feed must push with, > 0: the column's own
  weight does not drive this flow), ``mass_flux``: in at the top, out at the surface and
  through the profile section (kg/s, over the depth c), ``solver``: mesh, eps, iterations.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.continuum.material import YIELD_LEVEL
from plaiting.continuum.mesh import jbox_counts
from plaiting.continuum.params import ContinuumParams
from plaiting.continuum.problem import Solution
from plaiting.geometry import WALL_PARTS, JBoxGeometry

SECTION_YIELDED = 0.5  # a cross-section counts as plastic when half of it is yielded
N_PROFILE = 81  # points across a section
INSET = 1e-6  # relative inset of probe points from the walls


def geometry(cp: ContinuumParams) -> JBoxGeometry:
    m = cp.m1d
    return JBoxGeometry(m.width_m, m.inner_radius_m, m.inlet_height_m, m.outlet_height_m,
                        m.depth_m)


def probe(sol: Solution, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(u (2, n) m/s, p (n,) Pa) at points (2, n) inside the mesh."""
    P = sol.basis_u.probes(pts)
    val = P @ sol.u
    n = pts.shape[1]
    # probes of a vector basis stack the components: first all x, then all y
    u = np.stack([val[:n], val[n:]]) if len(val) == 2 * n else val.reshape(2, n)
    p = sol.basis_p.probes(pts) @ sol.p
    return u, p


def section(cp: ContinuumParams, sol: Solution, kind: str, where: float, n: int = N_PROFILE):
    """Points across a section and the velocity there. kind 'outlet' (at height where),
    'inlet' (at height where), 'bend' (at angle where, radians from the entry); returns
    (r or q coordinate (n,) m from the bend centre, normal velocity along the flow (n,),
    rho (n,), points (2, n))."""
    a, b = cp.m1d.a, cp.m1d.b
    d = INSET * (b - a)
    r = np.linspace(a + d, b - d, n)
    if kind == "bend":  # the outer arc is a polygon of chords: stay inside it
        nb = jbox_counts(b - a, a, cp.fill_m, cp.bed_m, cp.cell_m)[2]
        r = np.linspace(a + d, b * math.cos(0.5 * math.pi / nb) - d, n)
    if kind == "outlet":
        pts = np.stack([r, np.full(n, where)])
        u, p = probe(sol, pts)
        un = u[1]
    elif kind == "inlet":
        pts = np.stack([-r, np.full(n, where)])
        u, p = probe(sol, pts)
        un = -u[1]
    else:  # bend: theta = pi + where, flow along +theta
        th = math.pi + where
        pts = np.stack([r * math.cos(th), r * math.sin(th)])
        u, p = probe(sol, pts)
        un = -u[0] * math.sin(th) + u[1] * math.cos(th)
    return r, un, sol.density_at(pts, p), pts


def _cumflux(r, f):
    out = np.zeros_like(r)
    out[1:] = np.cumsum(0.5 * (f[1:] + f[:-1]) * np.diff(r))
    return out


def outlet_profile(cp: ContinuumParams, sol: Solution) -> tuple[dict, float]:
    r, v, rho, _ = section(cp, sol, "outlet", cp.profile_height_m)
    mf = rho * v
    mid = 0.5 * (cp.m1d.a + cp.m1d.b)
    q_in = np.trapezoid(np.where(r <= mid, mf, 0.0), r)
    q_out = np.trapezoid(np.where(r >= mid, mf, 0.0), r)
    total = np.trapezoid(mf, r)
    asym = float((q_out - q_in) / total) if total else math.nan
    prof = {"height_m": cp.profile_height_m, "x_m": r.tolist(),
            "vy_m_per_s": v.tolist(), "mass_flux_kg_per_m2_s": mf.tolist()}
    return prof, asym


def tilt_rate(cp: ContinuumParams, sol: Solution) -> dict:
    """The bed surface's tilt rate under a uniform pull-off (module docstring)."""
    top = cp.bed_m * (1.0 - 1e-9)
    r, v, rho, _ = section(cp, sol, "outlet", top)
    w = cp.m1d.width_m
    V = np.trapezoid(v, r) / (r[-1] - r[0])
    rise = v - V
    k = np.polyfit(r, rise, 1)[0]  # d(slope)/dt, 1/s
    q_mid = 0.5 * (cp.m1d.a + cp.m1d.b)
    inner = np.trapezoid(np.where(r <= q_mid, v, 0.0), r)
    outer = np.trapezoid(np.where(r >= q_mid, v, 0.0), r)
    return {"tilt_rate_deg_per_s": float(math.degrees(k)),
            "surface_flux_asymmetry": float((outer - inner) / (inner + outer)),
            "pull_off_speed_m_per_s": float(V),
            "surface_rise_m_per_s": {"x_m": r.tolist(), "rate": rise.tolist()},
            "outer_minus_inner_rise_m_per_s": float(k * w)}


def _intervals(s: np.ndarray, mask: np.ndarray) -> list[list[float]]:
    """Runs of True in mask along sorted positions s, as [from, to] pairs."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = s[i]
        if not m and start is not None:
            out.append([float(start), float(s[i - 1])])
            start = None
    if start is not None:
        out.append([float(start), float(s[-1])])
    return out


def walls(cp: ContinuumParams, sol: Solution) -> tuple[dict, dict, dict]:
    """(wall_forces, inner_wall_contact, wall profiles)."""
    c = cp.m1d.depth_m
    mu = cp.m1d.wall_friction
    delta = sol.problem.slip_regularisation * sol.problem.velocity_scale_m_per_s
    forces, prof = {}, {}
    for name in WALL_PARTS:
        x, sig, _, ut, dx = sol.wall_stress(name)
        shear = mu * np.maximum(sig, 0.0) * np.abs(ut) / np.sqrt(ut * ut + delta ** 2)
        forces[name] = {"normal_N": float(c * np.sum(sig * dx)),
                        "shear_N": float(c * np.sum(shear * dx)),
                        "tensile_N": float(c * np.sum(np.minimum(sig, 0.0) * dx))}
        xs, ys = x[0].ravel(), x[1].ravel()
        if name.startswith("bend"):
            pos = np.degrees(np.arctan2(ys, xs) + math.pi)  # 0 at the entry, 180 at the exit
            pos = np.where(pos > 180.0 + 1e-9, pos - 360.0, pos)
        else:
            pos = ys
        order = np.argsort(pos)
        prof[name] = {"position": pos[order], "sigma_n_Pa": sig.ravel()[order],
                      "dx": dx.ravel()[order]}
    contact = {}
    total_gap = 0.0
    total_len = 0.0
    for name, unit in (("bend_inner", "deg"), ("outlet_inner", "m")):
        pr = prof[name]
        gap = pr["sigma_n_Pa"] < 0.0
        length = float(np.sum(pr["dx"]))
        gap_len = float(np.sum(pr["dx"][gap]))
        total_gap += gap_len
        total_len += length
        contact[name] = {f"gap_intervals_{unit}": _intervals(pr["position"], gap),
                         "gap_length_m": gap_len, "gap_fraction": gap_len / length,
                         "min_sigma_n_Pa": float(pr["sigma_n_Pa"].min())}
    contact["gap_length_m"] = total_gap
    contact["gap_fraction"] = total_gap / total_len if total_len else 0.0
    return forces, contact, prof


def yields(cp: ContinuumParams, sol: Solution) -> tuple[float, dict]:
    geom = geometry(cp)
    mesh = sol.basis_u.mesh
    yq = sol.yielded()
    dx = sol.solver.cells.dx
    cell_area = dx.sum(axis=1)
    cell_y = (yq * dx).sum(axis=1)
    frac = float(cell_y.sum() / cell_area.sum())
    cen = mesh.p[:, mesh.t].mean(axis=1)
    s, _ = geom.centreline_coords(cen.T, tol_m=1e-6)
    h = cp.m1d.inlet_height_m
    rc = cp.m1d.a + 0.5 * cp.m1d.width_m
    # sections: the mesh's rows of cells (cells with equal s up to rounding)
    key = np.round(s / (1e-3 * cp.cell_m)).astype(np.int64)
    uniq, inv = np.unique(key, return_inverse=True)
    sec_s = np.bincount(inv, weights=s * cell_area) / np.bincount(inv, weights=cell_area)
    sec_f = np.bincount(inv, weights=cell_y) / np.bincount(inv, weights=cell_area)
    order = np.argsort(sec_s)
    sec_s, sec_f = sec_s[order], sec_f[order]
    plastic = sec_f >= SECTION_YIELDED
    inlet = sec_s < h
    outlet = sec_s > h + math.pi * rc
    inlet_from = None
    if np.any(plastic & inlet):
        inlet_from = float(h - sec_s[plastic & inlet].min())  # height above the bend centre
    outlet_rigid = None
    if np.any(outlet):
        up = plastic & outlet
        outlet_rigid = float(sec_s[up].max() - h - math.pi * rc) if np.any(up) else 0.0
    bend = ~inlet & ~outlet
    return frac, {
        "section_yielded_threshold": SECTION_YIELDED,
        "yield_level": YIELD_LEVEL,
        "inlet_plastic_below_m": inlet_from,
        "outlet_rigid_above_m": outlet_rigid,
        "bend_yielded_fraction": float(np.sum(cell_y[_in(s, h, h + math.pi * rc)])
                                       / np.sum(cell_area[_in(s, h, h + math.pi * rc)])),
        "bend_sections_plastic": float(np.mean(plastic[bend])) if np.any(bend) else None,
        "sections": {"s_m": sec_s.tolist(), "yielded_fraction": sec_f.tolist()},
    }


def _in(s, lo, hi):
    return (s >= lo) & (s <= hi)


def radial_displacement(cp: ContinuumParams, sol: Solution, n: int = 11) -> dict:
    """Streamline radius at the bend bottom and exit against the radius at entry."""
    a, b = cp.m1d.a, cp.m1d.b
    r_e, v_e, rho_e, _ = section(cp, sol, "bend", 1e-9, 401)
    F_e = _cumflux(r_e, rho_e * v_e)
    out = {}
    r0 = np.linspace(a, b, n)[1:-1]
    f0 = np.interp(r0, r_e, F_e) / F_e[-1]
    pred = np.sqrt((a + b) * r0 - a * b)
    for label, ang in (("bottom", 0.5 * math.pi), ("exit", math.pi - 1e-9)):
        r, v, rho, _ = section(cp, sol, "bend", ang, 401)
        F = _cumflux(r, rho * v)
        F = F / F[-1]
        out[label] = np.interp(f0, F, r)
    shift_p = pred - r0
    kappa = float(np.sum((out["bottom"] - r0) * shift_p) / np.sum(shift_p ** 2))
    return {"entry_radius_m": r0.tolist(), "bottom_radius_m": out["bottom"].tolist(),
            "exit_radius_m": out["exit"].tolist(), "incompressible_block_m": pred.tolist(),
            "kappa": kappa}


def mass(cp: ContinuumParams, sol: Solution) -> dict:
    c = cp.m1d.depth_m
    rho = sol.density()
    dx = sol.solver.cells.dx
    stored = float(c * np.sum(rho * dx))
    w = cp.m1d.width_m
    q_feed = cp.m1d.mass_flow_kg_per_s
    fluxes = {}
    for label, kind, where in (("inlet_top", "inlet", cp.fill_m * (1 - 1e-9)),
                               ("inlet_mid", "inlet", 0.5 * cp.fill_m),
                               ("bend_bottom", "bend", 0.5 * math.pi),
                               ("outlet_profile", "outlet", cp.profile_height_m),
                               ("outlet_surface", "outlet", cp.bed_m * (1 - 1e-9))):
        r, v, rho_s, _ = section(cp, sol, kind, where, 401)
        fluxes[label] = float(c * np.trapezoid(rho_s * v, r))
    err = max(abs(v - q_feed) for v in fluxes.values()) / q_feed
    st = cp.steady1d
    return {
        "stored_mass_kg": stored,
        "residence_time_s": stored / q_feed,
        "model1d": {"stored_mass_kg": float(st.stored_mass_kg),
                    "residence_time_s": st.residence_time_s},
        "mass_flux_kg_per_s": dict(fluxes, feed=q_feed),
        "mass_conservation_error": float(err),
        "area_m2": float(np.sum(dx)),
        "width_m": w,
    }


def inlet_top_load(cp: ContinuumParams, sol: Solution) -> float:
    """Mean normal stress (Pa) on the inlet top: the reaction of the imposed feed."""
    r, _, _, pts = section(cp, sol, "inlet", cp.fill_m * (1 - 1e-6), 201)
    _, p = probe(sol, pts)
    return float(np.mean(p))


def summarise(cp: ContinuumParams, sol: Solution) -> dict:
    """Everything ``jbox continuum --json`` prints (module docstring)."""
    prof, asym = outlet_profile(cp, sol)
    tilt = tilt_rate(cp, sol)
    forces, contact, _ = walls(cp, sol)
    yfrac, ybounds = yields(cp, sol)
    ms = mass(cp, sol)
    m = cp.m1d
    hist = sol.history
    return {
        "velocity_profile_outlet": prof,
        "flux_asymmetry": asym,
        "tilt_rate_deg_per_s": tilt["tilt_rate_deg_per_s"],
        "tilt": tilt,
        "inner_wall_contact": contact,
        "wall_forces": forces,
        "yielded_fraction": yfrac,
        "yield_boundaries": ybounds,
        "radial_displacement": radial_displacement(cp, sol),
        "stored_mass_kg": ms["stored_mass_kg"],
        "residence_time_s": ms["residence_time_s"],
        "model1d": ms["model1d"],
        "mass_flux_kg_per_s": ms["mass_flux_kg_per_s"],
        "mass_conservation_error": ms["mass_conservation_error"],
        "inlet_top_load_Pa": inlet_top_load(cp, sol),
        "domain": {"inlet_fill_m": cp.fill_m, "outlet_bed_m": cp.bed_m,
                   "area_m2": ms["area_m2"]},
        "material": {"law": cp.yield_law, "describe": cp.law.describe(),
                     "cohesion_Pa": cp.law.cohesion_Pa,
                     "internal_friction": cp.law.internal_friction,
                     "plastic_viscosity_Pa_s": cp.law.plastic_viscosity_Pa_s,
                     "compressible": cp.compressible,
                     "density_source": cp.density_source if cp.compressible else "constant",
                     "density": m.density.as_dict() if cp.compressible else
                     {"law": "constant", "rho_kg_per_m3": cp.rho_const_kg_per_m3},
                     "inflow_speed_m_per_s": cp.inflow_speed_m_per_s,
                     "wall_friction": m.wall_friction},
        "solver": {"cells": int(sol.basis_u.mesh.t.shape[1]),
                   "unknowns": int(sol.basis_u.N + sol.basis_p.N),
                   "cell_size_m": cp.cell_m, "eps_per_s": sol.eps,
                   "regularisation": cp.regularisation,
                   "picard_iterations": len(hist), "converged": sol.converged,
                   "last_change": hist[-1]["change"] if hist else None,
                   "solve_s": sol.solve_s},
    }
