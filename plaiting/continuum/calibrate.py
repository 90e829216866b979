"""The plastic law calibrated on the DEM: sigma_0 (and c_0, mu_i) from the contact stress
where the tow flows.

A rigid-plastic material has |tau| <= sigma_0(p) everywhere and |tau| = sigma_0(p) where it
deforms. So the yield law is read off the DEM's coarse-grained stress in the cells that are
being sheared:

1. the stress: the contact (Love-Weber) stress of :mod:`plaiting.analysis.stress`, p (mean
   compressive stress) and |tau| = sqrt(((s_xx - s_yy) / 2)^2 + s_xy^2) (Pa, per unit depth),
   the continuum's own invariants (:mod:`plaiting.continuum.material`), averaged over the
   run's frames on a grid of cells (default w / 8);
2. the flow: the coarse-grained velocity of :mod:`plaiting.analysis.fields` (Gaussian kernel,
   2 segment lengths) over the same frames, or over a longer run of the same box
   (``velocity_run``: the mean flow of a steady box is better resolved by many frames than
   by the stress fork's few), its deviatoric rate |D'| = sqrt(D'_xx^2 + D'_xy^2) by centred
   differences, averaged into the stress cells;
3. yielded cells: filled (bulk density >= FILL_FRACTION of the median of the box's cells),
   loaded (p > 0), shearing at |D'| >= ``rate_factor`` V_in / w, V_in = lambda_l U /
   (rho w c) the feed's plug speed at the mean bulk density (the continuum's rate scale);
4. the fit (:func:`fit_yield`): ordinary least squares |tau| = c_0 + mu_i p over the yielded
   cells, with the standard errors of the coefficients from the residuals, and the constant
   law's sigma_0 = the mean |tau| there with its standard error. Cells are not independent
   (the velocity kernel spans about one cell), so the module also gives the spread between
   the two halves of the frames (``halves``), the honest error bar of a short fork.
"""

from __future__ import annotations

import math

import h5py
import numpy as np

from plaiting.analysis.common import TowShape
from plaiting.analysis.fields import FieldAccumulator
from plaiting.analysis.process import _Frames, _scenario
from plaiting.analysis.stress import StressAccumulator, branch_tensors, force_on_b
from plaiting.errors import InputError
from plaiting.geometry import AS_BUILT, JBoxGeometry

FILL_FRACTION = 0.5  # a cell is filled where its bulk density is half the box's median
RATE_FACTOR = 1.0  # yielded where |D'| >= RATE_FACTOR V_in / w
MIN_CELLS = 5  # fewer yielded cells than this: no fit


def fit_yield(p_Pa: np.ndarray, tau_Pa: np.ndarray) -> dict:
    """Least squares |tau| = c_0 + mu_i p and the constant sigma_0 = mean |tau|.

    p_Pa, tau_Pa: (n,) the yielded cells' mean compressive stress and |tau| (Pa). Returns
    cohesion_Pa, internal_friction and their standard errors (from the residuals, n - 2
    degrees of freedom), sigma0_Pa (mean |tau|) and its standard error, the residual sd and
    n. Fewer than MIN_CELLS cells, or no spread in p: a ValueError.
    """
    p = np.asarray(p_Pa, float).ravel()
    t = np.asarray(tau_Pa, float).ravel()
    ok = np.isfinite(p) & np.isfinite(t)
    p, t = p[ok], t[ok]
    n = len(p)
    if n < MIN_CELLS:
        raise ValueError(f"{n} yielded cells: at least {MIN_CELLS} are needed for a fit")
    sxx = float(np.sum((p - p.mean()) ** 2))
    if sxx <= 0.0:
        raise ValueError("the yielded cells all have the same p: no slope to fit")
    mu = float(np.sum((p - p.mean()) * (t - t.mean())) / sxx)
    c0 = float(t.mean() - mu * p.mean())
    res = t - (c0 + mu * p)
    s2 = float(np.sum(res ** 2) / (n - 2)) if n > 2 else math.nan
    se_mu = math.sqrt(s2 / sxx)
    se_c0 = math.sqrt(s2 * (1.0 / n + p.mean() ** 2 / sxx))
    return {"cohesion_Pa": c0, "cohesion_se_Pa": se_c0,
            "internal_friction": mu, "internal_friction_se": se_mu,
            "sigma0_Pa": float(t.mean()), "sigma0_se_Pa": float(t.std(ddof=1) / math.sqrt(n)),
            "residual_sd_Pa": math.sqrt(s2), "n_cells": n,
            "p_range_Pa": [float(p.min()), float(p.max())]}


def rate_field(vel: np.ndarray, dx_m: float) -> np.ndarray:
    """|D'| (1/s) of a velocity grid vel (ny, nx, 2) m/s with spacing dx_m (centred
    differences; NaN where a neighbour is NaN)."""
    ux, uy = vel[..., 0], vel[..., 1]
    dux_dy, dux_dx = np.gradient(ux, dx_m)
    duy_dy, duy_dx = np.gradient(uy, dx_m)
    return np.hypot(0.5 * (dux_dx - duy_dy), 0.5 * (dux_dy + duy_dx))


def _bin_mean(xs, ys, vals, x_edges, y_edges):
    """Mean of node values (ny_n, nx_n) in the cells of (x_edges, y_edges); NaN ignored."""
    X, Y = np.meshgrid(xs, ys)
    i = np.floor((X - x_edges[0]) / (x_edges[1] - x_edges[0])).astype(int)
    j = np.floor((Y - y_edges[0]) / (y_edges[1] - y_edges[0])).astype(int)
    nx, ny = len(x_edges) - 1, len(y_edges) - 1
    ok = (i >= 0) & (i < nx) & (j >= 0) & (j < ny) & np.isfinite(vals)
    s = np.zeros((ny, nx))
    c = np.zeros((ny, nx))
    np.add.at(s, (j[ok], i[ok]), vals[ok])
    np.add.at(c, (j[ok], i[ok]), 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(c > 0, s / c, np.nan)


def _open(path: str) -> h5py.File:
    try:
        f = h5py.File(path, "r")
    except OSError as e:
        raise InputError(f"cannot read the run file {path} ({e})", "calibration",
                         "give a run file written by jbox run") from None
    if "geometry" not in f or "frames" not in f:
        f.close()
        raise InputError(f"{path} is not a J-box run (no /geometry or /frames)",
                         "calibration", "give a run file written by jbox run")
    return f


def velocity_fields(path: str, t_from: float, t_to: float = math.inf) -> dict:
    """The DEM's coarse-grained density and velocity (fields.py) over frames in
    [t_from, t_to] of the run at ``path`` (opened read-only)."""
    with _open(path) as f:
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        tow = TowShape.from_attrs(f["tow"].attrs)
        frames = _Frames(f)
        acc = FieldAccumulator(geom, tow.segment_length_m, tow.segment_mass_kg)
        for k in range(frames.n):
            if not t_from <= frames.time[k] <= t_to:
                continue
            fr = frames.read(k, velocity=True)
            inside = geom.region_of(fr["position"], **AS_BUILT) >= 0
            acc.add(fr["t"], fr["position"][inside], fr["velocity"][inside])
        return acc.result()


def stress_frames(path: str, t_from: float, t_to: float = math.inf,
                  cell_m: float | None = None) -> tuple[list[StressAccumulator], dict]:
    """Contact stress of the run at ``path`` over frames in [t_from, t_to], as two
    accumulators (first and second half of those frames) and the run's facts (geometry,
    feed mass flow kg/s, frame times)."""
    with _open(path) as f:
        if "contacts" not in f:
            raise InputError(f"{path} stored no contacts", "calibration",
                             "run it with --set outputs.contacts=true")
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        tow = TowShape.from_attrs(f["tow"].attrs)
        sc = _scenario(f)
        frames = _Frames(f)
        ks = [k for k in range(frames.n) if t_from <= frames.time[k] <= t_to]
        if not ks:
            raise InputError(f"no frames of {path} in [{t_from:g}, {t_to:g}] s", "calibration",
                             "choose a window inside the run")
        halves = [StressAccumulator(geom, cell_m), StressAccumulator(geom, cell_m)]
        for n, k in enumerate(ks):
            fr = frames.read(k, velocity=False)
            c = frames.contacts(k)
            if c is None:
                continue
            force, _ = force_on_b(c["normal"], c["force_N"])
            fd, pt = branch_tensors(c["a"], c["b"], c["point_m"], force, fr["seg_id"],
                                    fr["position"])
            halves[0 if n < len(ks) / 2 else 1].add(fd, pt)
        lam = float(sc.get("tow", {}).get("linear_density_kg_per_m", tow.segment_mass_kg
                                          / tow.segment_length_m))
        U = float(sc.get("emitter", {}).get("speed_m_per_min", math.nan)) / 60.0
        facts = {"geometry": geom, "mass_flow_kg_per_s": lam * U,
                 "window_s": [float(frames.time[ks[0]]), float(frames.time[ks[-1]])],
                 "n_frames": len(ks)}
        return halves, facts


def _invariants(acc_list: list[StressAccumulator]):
    """(p, tau) grids (ny, nx) Pa of the summed accumulators."""
    from plaiting.analysis.stress import stress_invariants

    sums = sum(a.sums for a in acc_list)
    n = sum(a.n_frames for a in acc_list)
    counts = sum(a.counts for a in acc_list)
    a0 = acc_list[0]
    p, tau, _, _ = stress_invariants(sums / max(n, 1), a0.area, a0.geom.depth_m)
    valid = (counts > 0) & (a0.area > 0.25 * a0.cell ** 2)
    return np.where(valid, p, np.nan), np.where(valid, tau, np.nan)


def calibrate(stress_run: str, t_from: float = -math.inf, t_to: float = math.inf,
              velocity_run: str | None = None, velocity_from: float | None = None,
              rate_factor: float = RATE_FACTOR, cell_m: float | None = None) -> dict:
    """sigma_0, c_0 and mu_i from the DEM (module docstring). ``stress_run``: a run with
    contacts; its frames in [t_from, t_to] give the stress; ``velocity_run`` (default the
    same run and window) and ``velocity_from`` (s) the flow. Returns the fit over all frames
    (:func:`fit_yield`'s keys), the fits of the two halves, the cells used, and the grids."""
    halves, facts = stress_frames(stress_run, t_from, t_to, cell_m)
    geom = facts["geometry"]
    if velocity_run is None:
        fld = velocity_fields(stress_run, t_from, t_to)
    else:
        fld = velocity_fields(velocity_run, velocity_from if velocity_from is not None
                              else t_from)
    if fld.get("density_kg_per_m3") is None:
        raise InputError("no frames for the velocity field", "calibration",
                         "choose a window inside the run")
    xs, ys = np.asarray(fld["x_m"]), np.asarray(fld["y_m"])
    rho = np.asarray(fld["density_kg_per_m3"])
    rate_n = rate_field(np.asarray(fld["velocity_m_per_s"]), fld["grid_spacing_m"])
    X, Y = np.meshgrid(xs, ys)
    inside = (geom.region_of(np.stack([X.ravel(), Y.ravel()], 1), **AS_BUILT) >= 0
              ).reshape(X.shape)
    a0 = halves[0]
    rate = _bin_mean(xs, ys, np.where(inside, rate_n, np.nan), a0.x_edges, a0.y_edges)
    rho_c = _bin_mean(xs, ys, np.where(inside, rho, np.nan), a0.x_edges, a0.y_edges)
    p, tau = _invariants(halves)
    filled_ref = np.nanmedian(np.where(rho_c > 0, rho_c, np.nan))
    filled = rho_c >= FILL_FRACTION * filled_ref
    rho_mean = float(np.nanmean(np.where(filled, rho_c, np.nan)))
    v_in = facts["mass_flow_kg_per_s"] / (rho_mean * geom.width_m * geom.depth_m)
    rate_scale = v_in / geom.width_m
    base = filled & (p > 0) & np.isfinite(tau) & np.isfinite(rate)
    use = base & (rate >= rate_factor * rate_scale)
    fit = fit_yield(p[use], tau[use])
    half_fits = []
    for h in halves:
        ph, th = _invariants([h])
        try:
            half_fits.append(fit_yield(ph[use], th[use]))
        except ValueError as e:
            half_fits.append({"reason": str(e)})
    xc = 0.5 * (a0.x_edges[1:] + a0.x_edges[:-1])
    yc = 0.5 * (a0.y_edges[1:] + a0.y_edges[:-1])
    return {
        "fit": fit, "halves": half_fits,
        "rate_scale_per_s": rate_scale, "rate_factor": rate_factor,
        "feed_speed_m_per_s": v_in, "mean_density_kg_per_m3": rho_mean,
        "cells_filled_loaded": int(base.sum()), "cells_yielded": int(use.sum()),
        "tau_over_p_rigid_mean": float(np.nanmean((tau / p)[base & ~use])),
        "tau_over_p_yielded_mean": float(np.nanmean((tau / p)[use])),
        "stress_window_s": facts["window_s"], "stress_frames": facts["n_frames"],
        "velocity_window_s": [float(v) for v in fld["window_s"]],
        "velocity_frames": int(fld["n_frames"]),
        "cell_m": float(a0.cell),
        "grid": {"x_m": xc, "y_m": yc, "p_Pa": p, "tau_Pa": tau, "rate_per_s": rate,
                 "density_kg_per_m3": rho_c, "yielded": use, "used": base},
    }
