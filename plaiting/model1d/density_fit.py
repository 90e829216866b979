"""The 1D model's density law refitted on a DEM run: the inlet column's density against the
stress it carries.

The 1D model needs rho(p) (:mod:`plaiting.model1d.density`). A J-box run measures rho along
the inlet column (the tow mass per slab, :mod:`plaiting.analysis.density`, averaged over a
window of frames); the stress that goes with it follows from the balance of the tow above each
cut, with the model's own Janssen closure on the walls (lateral ratio K, wall friction mu_w):

    d sigma / dz = rho(z) g - (2 K mu_w / w) sigma,   sigma = 0 at the column's top,

z the depth below the column's top (where its density first reaches half that of its lower
half: the strand still falling from the feed above it carries little mass). Over a slab of
constant rho this integrates exactly (sigma relaxes to rho g lambda_J, lambda_J = w / (2 K
mu_w)). The pairs (sigma, rho) of the slabs wholly inside the column are fitted by least
squares with the saturating law rho = rho_loose + (rho_dense - rho_loose) (1 - exp(-sigma /
p_c)), and the law the scenario would use today (its [model1d] keys or the tow's defaults) is
scored on the same pairs.

A compressible web (``tow.web = "compressible"``) reads its own load: each segment's
thickness is the law t_0 (1 + p / p_0)^(-1/3) of the most it has carried (with the set), so
``web_Pa`` per slab, the web law inverted on the slab's mean thickness, is a second,
independent reading of the column's stress from the contacts themselves (it leans high where
the set keeps an earlier, larger load).

    python -m plaiting.model1d.density_fit RUN.h5 --from 150 [--to 180] [--json]
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from plaiting.cli_help import Parser
from plaiting.errors import InputError
from plaiting.model1d.density import DensityLaw

G = STANDARD_GRAVITY_M_PER_S2


def janssen_stress(depth_edges_m: np.ndarray, rho_kg_per_m3: np.ndarray, K: float,
                   wall_friction: float, width_m: float, g: float = G) -> np.ndarray:
    """Axial stress (Pa) at the lower edge of each slab, (K,), for slab edges (K+1,) in
    depth below the column's top (from 0, increasing) and the slabs' densities (K,)."""
    a = 2.0 * K * wall_friction / width_m
    dz = np.diff(np.asarray(depth_edges_m, float))
    rho = np.asarray(rho_kg_per_m3, float)
    out = np.empty(len(rho))
    s = 0.0
    for i, (d, r) in enumerate(zip(dz, rho, strict=True)):
        if a > 0:
            e = math.exp(-a * d)
            s = s * e + r * g / a * (1.0 - e)
        else:  # hydrostatic
            s += r * g * d
        out[i] = s
    return out


def fit_saturating(p_Pa: np.ndarray, rho_kg_per_m3: np.ndarray,
                   rho_max_kg_per_m3: float = np.inf) -> dict:
    """Least-squares fit of the saturating law to pairs (n,); returns its three parameters,
    the rms residual (kg/m^3) and ``at_bound`` (rho_dense on ``rho_max_kg_per_m3``, the
    densest the tow can pack: the pairs rise without showing their saturation). Needs
    n >= 3 with some spread in p."""
    from scipy.optimize import curve_fit

    p = np.asarray(p_Pa, float)
    r = np.asarray(rho_kg_per_m3, float)
    if len(p) < 3 or np.ptp(p) <= 0:
        raise ValueError("need at least 3 slabs at different stresses")

    def law(x, r0, r1, pc):
        return DensityLaw("saturating", r0, r1, pc)(x)

    top = float(rho_max_kg_per_m3)
    guess = [float(r.min()), min(float(r.max()), top * (1 - 1e-6)), float(np.median(p))]
    popt, _ = curve_fit(law, p, r, p0=guess, bounds=([0.0, 0.0, 1e-3], [top, top, np.inf]),
                        maxfev=20000)
    res = law(p, *popt) - r
    return {"rho_loose_kg_per_m3": float(popt[0]), "rho_dense_kg_per_m3": float(popt[1]),
            "compaction_stress_Pa": float(popt[2]),
            "rms_kg_per_m3": float(np.sqrt(np.mean(res**2))),
            "at_bound": bool(np.isfinite(top) and popt[1] >= top * (1 - 1e-3))}


def column_top_s(edges_m: np.ndarray, rho_kg_per_m3: np.ndarray) -> float:
    """Where the packed column starts (m of s from the inlet's top): the first crossing of
    half the density of the column's lower half, between slab centres. The highest segment
    would be the strand still falling from the feed, which carries little mass."""
    rho = np.asarray(rho_kg_per_m3, float)
    mid = 0.5 * (edges_m[1:] + edges_m[:-1])
    half = 0.5 * float(np.median(rho[len(rho) // 2:]))
    above = np.flatnonzero(rho >= half)
    if half <= 0 or not len(above):
        return float(edges_m[-1])
    j = int(above[0])
    if j == 0:
        return float(edges_m[0])
    r0, r1 = rho[j - 1], rho[j]
    return float(mid[j - 1] + (half - r0) / (r1 - r0) * (mid[j] - mid[j - 1]))


def _web_pressure(scn, depth_m: float, thickness_m: np.ndarray) -> np.ndarray:
    """The run's web law (from its validated scenario ``scn``) inverted (Pa) on mean
    thicknesses (k,); NaN for a rigid run."""
    from plaiting.sim.model import tow_web

    law = tow_web(scn.tow, depth_m, scn.solver.dt_s)
    if law is None:
        return np.full(len(thickness_m), np.nan)
    return law.pressure_for(np.clip(np.asarray(thickness_m, float), 1e-12,
                                    law.loose_thickness_m))


def column_fit(path: str, t_from_s: float, t_to_s: float | None = None,
               slab_m: float | None = None) -> dict:
    """Refit the density law on run ``path`` over frames t_from_s <= t <= t_to_s.

    Returns a dict: ``depth_m``, ``rho_kg_per_m3``, ``sigma_Pa``, ``web_Pa`` per slab (lists,
    slabs wholly below the column's top and above the bend), ``column_top_m`` (above the
    bend centre: where the density first reaches half the lower column's), ``fit`` (the
    saturating law's parameters and rms), ``current`` (the law the scenario gives, with its
    rms on the same slabs), ``rho_max_kg_per_m3`` (the fit's bound on rho_dense: the chain
    packed without voids at its thinnest), ``K``, ``wall_friction``, ``frames``."""
    from dem.io.reader import RunFileError, open_run, resolve
    from dem.io.runfile import read_frame
    from plaiting.analysis.common import TowShape
    from plaiting.analysis.density import mass_along_centreline
    from plaiting.geometry import AS_BUILT, JBoxGeometry
    from plaiting.model1d.params import params_from_scenario
    from plaiting.scenario import validate
    from plaiting.scenario_stored import stored_tables

    path = resolve(path)
    try:
        f = open_run(path)
    except RunFileError as exc:
        raise InputError(f"{path} is not a readable jbox run file ({exc.what})", "RUN",
                         exc.fix) from None
    with f:
        if "width_m" not in f["geometry"].attrs:
            raise InputError(f"{path} has no J-box", "RUN", "give a J-box run file")
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        tow = TowShape.from_attrs(f["tow"].attrs)
        scn = validate(stored_tables(f.attrs), "run file scenario")
        prm = params_from_scenario(scn, path)
        times = f["frames/time_s"][:]
        t_to = math.inf if t_to_s is None else t_to_s
        idx = [i for i in range(len(times)) if t_from_s - 1e-9 <= times[i] <= t_to + 1e-9]
        if not idx:
            raise InputError(f"no frame of {path} between {t_from_s:g} and {t_to:g} s",
                             "--from/--to", "give a window inside the run's frames")
        h = geom.inlet_height_m
        ds = slab_m or max(geom.width_m / 5.0, 4.0 * tow.segment_length_m)
        edges = np.arange(0.0, h + 1e-12, ds)  # s from the inlet's top down to the bend
        mass = np.zeros(len(edges) - 1)
        tsum, tn = np.zeros(len(edges) - 1), np.zeros(len(edges) - 1)
        for i in idx:
            fr = read_frame(f, i)
            pos, ang = fr["position_m"], fr["angle_rad"]
            mass += mass_along_centreline(pos, ang, geom, tow, edges)  # edges end at h
            sc, _ = geom.centreline_coords(pos, **AS_BUILT)
            okc = np.isfinite(sc) & (sc < h)
            k = np.clip(np.searchsorted(edges, sc[okc]) - 1, 0, len(tn) - 1)
            np.add.at(tsum, k, fr["thickness_m"][okc])
            np.add.at(tn, k, 1.0)
    rho = mass / len(idx) / (geom.width_m * ds * geom.depth_m)
    s_top = column_top_s(edges, rho)
    top = h - s_top  # the column's top, above the bend centre
    j0 = max(int(np.searchsorted(edges, s_top, side="right")) - 1, 0)  # holds the top
    first = j0 + 2  # slabs wholly inside the column, one slab of margin below the top
    if len(rho) - first < 3:
        raise InputError(f"the inlet column of {path} is under three slabs deep",
                         "--from", "use frames where the inlet holds a column")
    # stress at every edge from the top down, the partial slab at the top included
    z_edges = np.concatenate([[0.0], edges[j0 + 1:] - s_top])
    sig_edges = np.concatenate([[0.0], janssen_stress(z_edges, rho[j0:], prm.K,
                                                      prm.wall_friction, geom.width_m)])
    k = first - j0  # slab ``first`` lies between edges k and k + 1 of sig_edges
    sig_mid = 0.5 * (sig_edges[k:-1] + sig_edges[k + 1:])
    z_mid = 0.5 * (edges[first:-1] + edges[first + 1:]) - s_top
    r = rho[first:]
    web = _web_pressure(scn, geom.depth_m, np.divide(tsum, tn, out=np.full_like(tsum, np.nan),
                                                where=tn > 0)[first:])
    law = prm.density
    cur = law(sig_mid)
    out = {
        "run": path, "frames": len(idx), "t_from_s": float(times[idx[0]]),
        "t_to_s": float(times[idx[-1]]), "column_top_m": top, "slab_m": ds,
        "K": prm.K, "wall_friction": prm.wall_friction,
        "depth_m": z_mid.tolist(), "rho_kg_per_m3": r.tolist(), "sigma_Pa": sig_mid.tolist(),
        "web_Pa": [None if not np.isfinite(v) else float(v) for v in web],
        "current": {**law.as_dict(),
                    "rms_kg_per_m3": float(np.sqrt(np.mean((cur - r) ** 2)))},
        "web": scn.tow.web,
    }
    # the densest the chain can pack: no voids at its thinnest (the web's floor)
    floor = scn.tow.web_min_thickness_m if scn.tow.web == "compressible" else \
        scn.tow.thickness_m
    out["rho_max_kg_per_m3"] = tow.segment_mass_kg / tow.segment_length_m / (
        floor * geom.depth_m)
    try:
        out["fit"] = fit_saturating(sig_mid, r, out["rho_max_kg_per_m3"])
    except (ValueError, RuntimeError) as exc:
        out["fit"] = {"reason": str(exc)}
    return out


def _print(res: dict) -> None:
    print(f"{res['run']}: {res['frames']} frames, {res['t_from_s']:g}-{res['t_to_s']:g} s, "
          f"{res['web']} web; inlet column top {res['column_top_m']:.3f} m, K {res['K']:g}, "
          f"mu_w {res['wall_friction']:g}")
    print(" depth (m)   rho (kg/m3)   sigma (Pa)   web reads (Pa)")
    for z, r, s, w in zip(res["depth_m"], res["rho_kg_per_m3"], res["sigma_Pa"],
                          res["web_Pa"], strict=True):
        print(f"  {z:7.3f}    {r:8.1f}     {s:8.1f}     " + ("-" if w is None else f"{w:8.1f}"))
    c, f = res["current"], res["fit"]
    print(f"law the scenario gives: {c['rho_loose_kg_per_m3']:.4g} -> "
          f"{c['rho_dense_kg_per_m3']:.4g} kg/m3 over {c['compaction_stress_Pa']:.4g} Pa, "
          f"rms {c['rms_kg_per_m3']:.1f} kg/m3 on these slabs")
    if "reason" in f:
        print(f"refit: none ({f['reason']})")
    else:
        print(f"refit: {f['rho_loose_kg_per_m3']:.4g} -> {f['rho_dense_kg_per_m3']:.4g} kg/m3 "
              f"over {f['compaction_stress_Pa']:.4g} Pa, rms {f['rms_kg_per_m3']:.1f} kg/m3 "
              "(set with --set model1d.rho_loose_kg_per_m3=... rho_dense_kg_per_m3=... "
              "compaction_stress_Pa=...)")
        if f["at_bound"]:
            print(f"  rho_dense sits on the densest packing ({res['rho_max_kg_per_m3']:.4g} "
                  "kg/m3, no voids at the thinnest tow): the column's stresses do not reach "
                  "its saturation, so p_c is an extrapolation")


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.model1d.density_fit",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="J-box run file")
    ap.add_argument("--from", dest="t_from", type=float, required=True,
                    help="first frame time (s)")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="last frame time (s)")
    ap.add_argument("--slab", type=float, default=None, help="slab length (m); default w / 5")
    ap.add_argument("--json", action="store_true", help="print JSON")
    a = ap.parse_args(argv)
    try:
        res = column_fit(a.run, a.t_from, a.t_to, a.slab)
    except InputError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    if a.json:
        print(json.dumps(res, indent=1))
    else:
        _print(res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
