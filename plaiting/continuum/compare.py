"""The continuum solve beside the DEM on the same box: velocity profiles, flux asymmetry and
inner-wall contact, as numbers.

Both sides are sampled on the same sections, in the scenario's coordinates (bend centre at
the origin):

- across the outlet at a height y (x from the inner wall a to the outer b), the vertical
  mass flux rho v_y: the continuum's P2 field (:func:`plaiting.continuum.answers.section`),
  the DEM's coarse-grained field (:func:`plaiting.analysis.fields.sample`, bilinear);
- across the bend at an angle phi from its entry (phi = 90 degrees: the bottom), the mass
  flux along the flow (the tangential component).

Profiles are compared as shares of their own total, q(r) / Q (per metre across the duct):
the DEM's bulk density and the continuum's constant density differ, and its throughput
over a short window differs from the feed, so the shape, not the scale, is the model's
answer. Each comparison gives both flux asymmetries, their difference, and the rms and
largest difference of the normalised profiles (in units of the mean, 1 / w). Where the DEM
run stored contacts, :func:`dem_wall_contact` gives the DEM's own inner-wall contact: per
station along the wall, the share of frames with a contact, and the mean normal stress
(wall force / (station length c), Pa).
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.analysis.fields import sample
from plaiting.geometry import JBoxGeometry

N_SECTION = 41  # points across a section


def _asym(r: np.ndarray, q: np.ndarray) -> float:
    mid = 0.5 * (r[0] + r[-1])
    inner = np.trapezoid(np.where(r <= mid, q, 0.0), r)
    outer = np.trapezoid(np.where(r >= mid, q, 0.0), r)
    tot = np.trapezoid(q, r)
    return float((outer - inner) / tot) if tot else math.nan


def _points(geom: JBoxGeometry, kind: str, where: float, n: int):
    """Points (2, n) across a section and the unit flow direction there (2,)."""
    d = 1e-6 * geom.width_m
    r = np.linspace(geom.a + d, geom.b - d, n)
    if kind == "outlet":
        return r, np.stack([r, np.full(n, where)]), np.array([0.0, 1.0])
    th = math.pi + where
    return r, np.stack([r * math.cos(th), r * math.sin(th)]), np.array(
        [-math.sin(th), math.cos(th)])


def dem_section(fields: dict, geom: JBoxGeometry, kind: str, where: float,
                n: int = N_SECTION) -> dict:
    """The DEM's section ``kind`` ('outlet': at height ``where`` m; 'bend': at angle
    ``where`` rad from the entry): r (n,) m, rho (n,) kg/m^3, speed along the flow (n,) m/s,
    mass flux (n,) kg/m^2/s, flux asymmetry."""
    r, pts, e = _points(geom, kind, where, n)
    rho, v = sample(fields, pts.T)
    un = v @ e
    q = rho * un
    return {"r_m": r, "density_kg_per_m3": rho, "speed_m_per_s": un, "mass_flux": q,
            "flux_asymmetry": _asym(r, q)}


def continuum_section(cp, sol, kind: str, where: float, n: int = N_SECTION) -> dict:
    """The continuum's section, as :func:`dem_section` (same keys)."""
    from plaiting.continuum.answers import section

    r, un, rho, _ = section(cp, sol, kind, where, n)
    q = rho * un
    return {"r_m": r, "density_kg_per_m3": rho, "speed_m_per_s": un, "mass_flux": q,
            "flux_asymmetry": _asym(r, q)}


def profile_difference(dem: dict, cont: dict) -> dict:
    """Normalised profiles q / mean(q) of both, and their rms and largest difference."""
    def norm(s):
        r, q = s["r_m"], s["mass_flux"]
        mean = np.trapezoid(q, r) / (r[-1] - r[0])
        return q / mean if mean else np.full_like(q, np.nan)

    qd, qc = norm(dem), norm(cont)
    diff = qc - np.interp(cont["r_m"], dem["r_m"], qd)
    return {"r_m": cont["r_m"].tolist(), "dem_normalised": qd.tolist(),
            "continuum_normalised": qc.tolist(),
            "rms_difference": float(np.sqrt(np.mean(diff ** 2))),
            "max_difference": float(np.max(np.abs(diff))),
            "dem_flux_asymmetry": dem["flux_asymmetry"],
            "continuum_flux_asymmetry": cont["flux_asymmetry"],
            "asymmetry_difference": cont["flux_asymmetry"] - dem["flux_asymmetry"],
            "dem_mean_speed_m_per_s": float(np.mean(dem["speed_m_per_s"])),
            "continuum_mean_speed_m_per_s": float(np.mean(cont["speed_m_per_s"]))}


def compare(cp, sol, fields: dict, geom: JBoxGeometry, outlet_height_m: float,
            bend_angles_deg=(45.0, 90.0, 135.0)) -> dict:
    """The continuum solve (cp, sol) beside a DEM fields result on ``geom``: the outlet at
    ``outlet_height_m`` and the bend at each angle (:func:`profile_difference` each)."""
    out = {"outlet": profile_difference(
        dem_section(fields, geom, "outlet", outlet_height_m),
        continuum_section(cp, sol, "outlet", outlet_height_m))}
    out["outlet"]["height_m"] = outlet_height_m
    for ang in bend_angles_deg:
        ph = math.radians(ang)
        d = profile_difference(dem_section(fields, geom, "bend", ph),
                               continuum_section(cp, sol, "bend", ph))
        d["angle_deg"] = ang
        out[f"bend_{ang:g}"] = d
    return out


def dem_wall_contact(path: str, part: str = "bend_inner", t_from: float = -math.inf,
                     t_to: float = math.inf, n_stations: int = 18,
                     top_m: float | None = None) -> dict:
    """The DEM's contact on one wall part (from a run with contacts): per station (equal
    angles round the bend, or equal heights up a straight wall to ``top_m``, default its
    top: give the bed's height for the outlet), the share of
    frames in [t_from, t_to] with at least one contact and the mean normal stress (Pa).
    Returns stations' positions (deg or m), shares, stresses, and ``contact_fraction``: the
    mean share (the continuum's 1 - gap_fraction)."""
    import h5py

    from plaiting.analysis.process import _Frames, _wall_parts
    from plaiting.analysis.stress import force_on_b

    with h5py.File(path, "r") as f:
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        names = _wall_parts(f)
        ids = [i for i, n in names.items() if n == part]
        if not ids or "contacts" not in f:
            return {"reason": f"no wall part {part!r} or no contacts in the run"}
        pid = -1 - ids[0]
        frames = _Frames(f)
        bend = part.startswith("bend")
        top = top_m if top_m is not None else (
            geom.outlet_height_m if part.startswith("outlet") else geom.inlet_height_m)
        edges = np.linspace(0.0, 180.0 if bend else top, n_stations + 1)
        length = np.diff(edges) * (math.pi / 180.0 * geom.a if bend else 1.0)
        hit = np.zeros(n_stations)
        fn_sum = np.zeros(n_stations)
        nfr = 0
        for k in range(frames.n):
            if not t_from <= frames.time[k] <= t_to:
                continue
            c = frames.contacts(k)
            if c is None:
                continue
            a, b = np.asarray(c["a"]), np.asarray(c["b"])
            force, _ = force_on_b(c["normal"], c["force_N"])
            nrm = np.asarray(c["normal"], float).reshape(-1, 2)
            pt = np.asarray(c["point_m"], float).reshape(-1, 2)
            m = (a == pid) | (b == pid)
            # normal component of the contact force, compression positive either way round
            fn = np.abs(np.sum(force[m] * nrm[m], axis=1))
            if bend:
                pos = np.degrees(np.arctan2(pt[m, 1], pt[m, 0]) + math.pi)
                pos = np.where(pos > 180.0 + 1e-9, pos - 360.0, pos)
            else:
                pos = pt[m, 1]
            st = np.clip(np.searchsorted(edges, pos) - 1, 0, n_stations - 1)
            hit += np.bincount(st, minlength=n_stations) > 0
            fn_sum += np.bincount(st, weights=fn, minlength=n_stations)
            nfr += 1
        if nfr == 0:
            return {"reason": "no frames with contacts in the window"}
        share = hit / nfr
        return {"part": part, "station_edges": edges.tolist(),
                "contact_share": share.tolist(),
                "normal_stress_Pa": (fn_sum / nfr / (length * geom.depth_m)).tolist(),
                "contact_fraction": float(np.mean(share)), "n_frames": nfr}
