"""The 1D model's closures measured in DEM runs, and its predictions beside the DEM's.

``python -m plaiting.model1d.calibrate RUN.h5 [--janssen JANSSEN.json ...]``

From a J-box run recorded with contacts (``--set outputs.contacts=true``), over its late
frames (the last 20 %, as ``jbox analyse``'s stress):

- the inlet column's axial stress p(y) from the balance of the tow above each cut (weight of
  the inlet tow above the cut minus the walls' upward shear on it, over w), the inlet walls'
  normal stress from their contact forces binned by height, and their ratio K (middle of the
  column, 25-90 % of its depth); the mobilised friction shear / (mu_w normal);
- the bend walls' normal forces against the 1D model's at the run's own inlet column height and
  K: the inner-wall ratio K_i that reproduces the inner bend wall's force, and the outer bend
  wall's force then predicted (an independent check of the radial balance).

A run without contacts but with the walls' load per frame (``/frames/wall_load_N``, every run
file made now) gives the same comparison from the walls' totals: K is then the value that
makes the 1D inlet walls' total normal force the DEM's (``inlet.method`` says which), the
mobilised friction the inlet walls' total shear over mu_w times their normal, and there is no
inlet profile.

From ``jbox validate janssen --json`` output: the slot's base stress and wall shear from the
1D inlet equation with the case's K and mobilised mu_w, beside the DEM's.
"""

from __future__ import annotations

import json
import math

import h5py
import numpy as np
from scipy.optimize import brentq

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.io.runfile import read_contacts, read_frame, read_wall_load
from plaiting.analysis.run_metrics import all_metrics
from plaiting.cli_help import Parser
from plaiting.geometry import WALL_PARTS, JBoxGeometry
from plaiting.model1d.density import DensityLaw
from plaiting.model1d.equations import wall_stresses
from plaiting.model1d.params import params_from_scenario
from plaiting.model1d.report import wall_forces
from plaiting.model1d.solve import push, steady
from plaiting.scenario import validate
from plaiting.scenario_stored import stored_tables

G = STANDARD_GRAVITY_M_PER_S2
LATE = 0.2


def _on_walls(c: dict, parts: list[int]):
    """(point (m, 2), force on the wall (m, 2), normal into the wall (m, 2)) for contacts
    touching the given wall part indices."""
    pts, fs, ns = [], [], []
    force = np.asarray(c["force_N"], float)
    normal = np.asarray(c["normal"], float)
    sign = 1.0 if np.sum(force * normal) >= 0 else -1.0  # as analysis.stress.force_on_b
    force = sign * force
    for wall_is_b, ids in ((True, c["b"]), (False, c["a"])):
        ids = np.asarray(ids)
        m = np.isin(-1 - ids, parts) & (ids < 0)
        pts.append(np.asarray(c["point_m"])[m])
        fs.append(force[m] if wall_is_b else -force[m])
        ns.append(normal[m] if wall_is_b else -normal[m])
    return np.concatenate(pts), np.concatenate(fs), np.concatenate(ns)


def inlet_stress(f: h5py.File, geom: JBoxGeometry, fill_m: float, mu_w: float,
                 dz_m: float = 0.02) -> dict:
    """p(y), wall normal stress(y) (Pa), K and mobilised friction in the inlet column."""
    ell = float(f["tow"].attrs["segment_length_m"])
    m_seg = float(f["tow"].attrs["segment_mass_kg"])
    w, c_depth = geom.width_m, geom.depth_m
    idx = {name: int(f["geometry/walls"][name].attrs["part_index"]) for name in WALL_PARTS}
    parts = [idx["inlet_inner"], idx["inlet_outer"]]
    nf = f["frames/time_s"].shape[0]
    late = range(int(nf * (1 - LATE)), nf)
    cuts = np.arange(fill_m - dz_m, 0.5 * dz_m, -dz_m)
    sv = np.zeros(len(cuts))
    sh = np.zeros(len(cuts))
    tau = np.zeros(len(cuts))
    n_used = 0
    for k in late:
        if f["contacts/count"][k] == 0:
            continue
        fr = read_frame(f, k)
        pos = fr["position_m"]
        x, y = pos[:, 0], pos[:, 1]
        inlet = (x >= -geom.b - ell) & (x <= -geom.a + ell) & (y > 0) & (y < fill_m + 0.5 * ell)
        pt, fw, nw = _on_walls(read_contacts(f, k), parts)
        on_tow_y = -fw[:, 1]  # the wall's vertical force on the tow (upward +)
        fn = np.abs(np.sum(fw * nw, axis=1))
        for i, yc in enumerate(cuts):
            weight = np.count_nonzero(inlet & (y > yc)) * m_seg * G
            shear = float(np.sum(on_tow_y[pt[:, 1] > yc]))
            sv[i] += (weight - shear) / w
            band = np.abs(pt[:, 1] - yc) < 0.5 * dz_m
            sh[i] += float(np.sum(fn[band])) / (2 * dz_m)
            tau[i] += float(np.sum(on_tow_y[band])) / (2 * dz_m)
        n_used += 1
    if n_used == 0:
        return {"reason": "no late frame with contacts"}
    sv, sh, tau = sv / n_used / c_depth, sh / n_used / c_depth, tau / n_used / c_depth
    z = fill_m - cuts
    mid = (z >= 0.25 * fill_m) & (z <= 0.9 * fill_m)
    return {
        "y_m": cuts.tolist(), "p_Pa": sv.tolist(), "wall_normal_Pa": sh.tolist(),
        "K": float(np.sum(sh[mid]) / np.sum(sv[mid])) if mid.any() else math.nan,
        "mobilised_friction": float(np.sum(tau[mid]) / (mu_w * np.sum(sh[mid])))
        if mu_w > 0 and mid.any() else math.nan,
        "n_frames": n_used,
    }


INLET_WALLS = ("inlet_inner", "inlet_outer")


def _inlet_k_from_walls(prm, dem_walls: dict, mu_w: float) -> dict:
    """K that makes the 1D model's inlet walls' total normal force (N) the DEM's, and the
    DEM's mobilised friction there (total shear / (mu_w total normal)); NaN K when no K in
    [1e-3, 5] reaches it."""
    want = sum(dem_walls[p]["normal_N"] for p in INLET_WALLS)
    shear = sum(abs(dem_walls[p]["shear_N"]) for p in INLET_WALLS)

    def gap(k):
        st = steady(prm.with_(K=k), n=401)
        mw = wall_forces(st, wall_stresses(st.prm, st.s_m, st.p_Pa))
        return sum(mw[p]["normal_N"] for p in INLET_WALLS) - want

    lo, hi = 1e-3, 5.0
    k = brentq(gap, lo, hi) if gap(lo) < 0 < gap(hi) else math.nan
    return {"K": k, "mobilised_friction": shear / (mu_w * want) if mu_w > 0 and want > 0
            else math.nan}


def compare_run(path: str) -> dict:
    """Measured closures and 1D wall forces beside the DEM's (module docstring)."""
    with h5py.File(path, "r") as f:
        loads = read_wall_load(f)
        if "contacts" not in f and loads is None:
            return {"reason": "run recorded no contacts and no wall loads: rerun with --set "
                    "outputs.contacts=true"}
        scn = validate(stored_tables(f.attrs), path)
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        with_contacts = "contacts" in f
        want = {"density_profile", "bed_tilt", "residence"} | ({"stress"} if with_contacts
                                                               else set())
        metrics = all_metrics(f, want)
        from plaiting.model1d.beside import _inlet_fill_m

        fill = _inlet_fill_m(metrics["density_profile"])
        prm = params_from_scenario(scn, path)
        if with_contacts:
            ins = inlet_stress(f, geom, fill, prm.wall_friction)
            dem_walls = {w["name"]: w for w in metrics["stress"]["walls"]}
        else:
            nf = f["frames/time_s"].shape[0]
            late = slice(int(nf * (1 - LATE)), nf)
            dem_walls = {name: {"normal_N": float(np.nanmean(v[late, 0])),
                                "shear_N": float(np.nanmean(v[late, 1]))}
                         for name, v in loads.items()}
            ins = {"n_frames": nf - late.start, "method": "inlet walls' total normal load",
                   "y_m": None, "p_Pa": None, "wall_normal_Pa": None}
    dp = metrics["density_profile"]
    s_d, rho_d = np.asarray(dp["s_m"]), np.asarray(dp["kg_per_m3"])
    # the DEM's own density: its mean over the filled inlet and bend, as a constant law
    filled = (s_d > prm.inlet_height_m - fill) & (s_d < prm.inlet_height_m + prm.bend_length_m)
    rho_mean = float(np.mean(rho_d[filled]))
    law = DensityLaw("constant", rho_mean, rho_mean, 1.0)
    if not with_contacts:  # K from the inlet walls' total normal force
        ins.update(_inlet_k_from_walls(prm.with_(inlet_fill_m=fill, density=law), dem_walls,
                                       prm.wall_friction))
    K = ins["K"]
    if not math.isfinite(K):
        return {"run": path, "reason": "no K in 0.001-5 gives the DEM's inlet walls' load",
                "inlet": {k: ins[k] for k in ("K", "mobilised_friction", "n_frames", "method")
                          if k in ins}, "dem_walls": dem_walls}
    base = prm.with_(K=min(max(K, 1e-3), 5.0), inlet_fill_m=fill, density=law)

    def model_walls(k_inner):
        st = steady(base.with_(K_inner=k_inner), n=401)
        return wall_forces(st, wall_stresses(st.prm, st.s_m, st.p_Pa))

    inner_dem = dem_walls["bend_inner"]["normal_N"]

    def gap(ki):
        return model_walls(ki)["bend_inner"]["normal_N"] - inner_dem

    k_i = brentq(gap, 0.0, 5.0) if gap(0.0) < 0 < gap(5.0) else (0.0 if gap(0.0) >= 0
                                                                  else math.nan)
    rows = {}
    for ki_name, ki in (("K_i=0", 0.0), ("K_i=K", base.K), ("K_i fitted", k_i)):
        if not math.isfinite(ki):
            continue
        mw = model_walls(ki)
        rows[ki_name] = {p: {"normal_N": mw[p]["normal_N"], "shear_N": mw[p]["shear_N"]}
                         for p in mw}
    ps = push(base)
    return {
        "run": path, "dem_inlet_fill_m": fill, "dem_mean_density_kg_per_m3": rho_mean,
        "inlet": {k: ins[k] for k in ("K", "mobilised_friction", "n_frames", "method")
                  if k in ins},
        "inlet_profile": {k: ins[k] for k in ("y_m", "p_Pa", "wall_normal_Pa")},
        "bend_inner_stress_ratio_fitted": k_i,
        "dem_walls": {p: {"normal_N": dem_walls[p]["normal_N"], "shear_N": dem_walls[p]
                          ["shear_N"]} for p in dem_walls},
        "model_walls": rows,
        "model_p_bend_entry_Pa": float(ps.p(prm.inlet_height_m)[0]),
        "model_max_outlet_bed_m": ps.max_outlet_bed_m,
        "dem_outlet_bed_m": (metrics.get("bed_tilt") or {}).get("bed_height_mean_m"),
    }


def compare_janssen(row: dict) -> dict:
    """The 1D inlet equation on a ``jbox validate janssen --json`` row: base stress and wall
    shear with the case's measured K and mobilised friction, beside the DEM's."""
    d = row["details"]
    w, H = d["width_m"], d["fill_height_settled_m"]
    rho_g = d["rho_g_N_per_m2"]  # 2D: N/m^2 of the plane (per box depth)
    mu_eff = d["wall_friction"] * d["mobilised_friction"]
    lam = w / (2 * mu_eff * d["K"])
    base_stress = rho_g * lam * -math.expm1(-H / lam)  # N/m (2D)
    base_N = base_stress * w
    shear_N = d["weight_N"] - base_N
    # the K whose saturation length gives the DEM's base force (the force balance's K)
    want = d["base_N"] / w

    def gap(k):
        lk = w / (2 * mu_eff * k)
        return rho_g * lk * -math.expm1(-H / lk) - want

    k_base = brentq(gap, 1e-3, 50.0) if gap(1e-3) > 0 > gap(50.0) else math.nan
    return {"mu_w": d["wall_friction"], "K": d["K"], "mobilised": d["mobilised_friction"],
            "K_from_base_force": k_base,
            "lambda_m": lam, "model_base_N": base_N, "dem_base_N": d["base_N"],
            "base_rel_error": base_N / d["base_N"] - 1, "model_wall_shear_N": shear_N,
            "dem_wall_shear_N": d["wall_shear_N"],
            "shear_rel_error": shear_N / d["wall_shear_N"] - 1}


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.model1d.calibrate",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("run", nargs="?", help="J-box run file (with contacts, or the walls' "
                    "load every run file now records)")
    ap.add_argument("--janssen", nargs="*", default=[], help="jbox validate janssen --json files")
    args = ap.parse_args(argv)
    out = {}
    if args.run:
        out["run"] = compare_run(args.run)
    out["janssen"] = [compare_janssen(json.load(open(p))[0]) for p in args.janssen]
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
