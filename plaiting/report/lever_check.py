"""Whether a cheaper scene stands for the full one: each steady-box figure with its tolerance.

A lever that makes steady pull-off cheaper (coarser links, a cheaper solver, a zonal scene)
is only worth using if the box it runs is the same box where it matters to the tilt answer.
This compares runs of the full scene with runs of the cheap one, each over its own steady
window (``RUN.h5@T0:T1``; the windows may differ, since a cheaper scene may fill or settle at
other times), figure by figure:

==================  ===============================================  ==================
figure              per frame                                        tolerance
==================  ===============================================  ==================
tilt_mass_deg       bed tilt, mass surface (deg, + outer side high)  1.5 deg
tilt_grid_deg       bed tilt, column grid                            1.5 deg
level_m             the bed's height at the duct centre (m)          0.01 m
nip_ratio           nip speed / feed speed V / U                     0.03
outlet_gap          outlet inner wall's share in a gap               0.10
bend_gap            bend inner wall's share in a gap                 0.10
pull_force_N        pull force, mean over the frame's interval (N)   15 %
stored_m            tow in the box, fed - pulled (m)                 10 %
bottom_kg_per_m3    bulk density at the bottom of the J (kg/m^3)     10 %
bend_inner_N        normal load on the bend's inner wall (N)         15 %
bend_outer_N        normal load on the bend's outer wall (N)         15 %
==================  ===============================================  ==================

The tolerances are the product's: 1.5 deg is the change in the mean tilt the sweeps are built
to tell; 1 cm and 3 % are level control's own bands (``analysis.level_hold``); a tenth of a
wall for the gaps; the relative ones are what the 1D model and the residence time can bear.
The bend walls' loads need run files that record them (``/frames/wall_load_N``); without,
they are ``unmeasured`` and left out of the verdict.

Each run's figure is the mean of 5 s block means over its window, with the blocks' standard
error (time noise). Several runs on one side (seeds) are pooled by the mean of their means,
with the standard error from their spread (over seeds, which holds the time noise too); one
run on a side has only its time noise, and the result says so (``one_run``). With the
difference d = cheap - full and its standard error s (the sides' in quadrature):

- ``agrees``: the 95 % interval of d lies inside +- tolerance (|d| + 1.96 s <= tol);
- ``differs``: it lies outside (|d| - 1.96 s > tol);
- ``unresolved``: neither; ``more_time`` is then the factor of simulated time (or seeds) by
  which s must shrink as 1/sqrt(time) for the interval to fit inside the band, when |d| < tol.

The cheap scene stands for the full one when every measured figure agrees. Cost: simulated
seconds per wall hour and segments of each run (the run file's wall time covers the whole
run).

    python -m plaiting.report.lever_check --full A.h5@180:240 [B.h5@...] \
        --cheap C.h5@260:320 [...] [--json]
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from plaiting.analysis.tilt_stats import block_mean_se
from plaiting.cli_help import Parser
from plaiting.errors import InputError
from plaiting.jsonsafe import json_safe
from plaiting.report.run_windows import parse_run_window

Z975 = 1.959963984540054
BLOCK_S = 5.0
# figure -> (tolerance, "abs" or "rel", unit for printing)
TOLERANCES = {
    "tilt_mass_deg": (1.5, "abs", "deg"),
    "tilt_grid_deg": (1.5, "abs", "deg"),
    "level_m": (0.01, "abs", "m"),
    "nip_ratio": (0.03, "abs", ""),
    "outlet_gap": (0.10, "abs", ""),
    "bend_gap": (0.10, "abs", ""),
    "pull_force_N": (0.15, "rel", "N"),
    "stored_m": (0.10, "rel", "m"),
    "bottom_kg_per_m3": (0.10, "rel", "kg/m^3"),
    "bend_inner_N": (0.15, "rel", "N"),
    "bend_outer_N": (0.15, "rel", "N"),
}
DENSITY_EVERY = 4  # bottom density from every 4th frame of the window (a full read per frame)


def _block(t: np.ndarray, v: np.ndarray) -> dict:
    """Mean of the block means and their SE over a series (F,) with NaN gaps."""
    b = block_mean_se(t, v, BLOCK_S)
    means = b.get("block_means") or []
    if not len(means):
        return {"mean": None, "se": None, "n_blocks": 0}
    return {"mean": float(np.mean(means)), "se": b.get("se"), "n_blocks": len(means)}


def _bottom_density(f, idx: np.ndarray) -> np.ndarray:
    """Bulk density (kg/m^3) at the bottom of the J in frames ``idx`` (every DENSITY_EVERY-th
    is read; NaN between)."""
    from dem.io.runfile import read_frame
    from plaiting.analysis.common import TowShape
    from plaiting.analysis.density import (
        bottom_slab,
        centreline_edges,
        default_ds_m,
        density_profile,
        mass_along_centreline,
    )
    from plaiting.geometry import JBoxGeometry

    geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
    tow = TowShape.from_attrs(f["tow"].attrs)
    edges = centreline_edges(geom, default_ds_m(geom, tow))
    j = bottom_slab(edges, geom)
    out = np.full(len(idx), np.nan)
    for n, i in enumerate(idx):
        if n % DENSITY_EVERY == 0:
            fr = read_frame(f, int(i))
            m = mass_along_centreline(fr["position_m"], fr["angle_rad"], geom, tow, edges)
            out[n] = density_profile(m, edges, geom)[j]
    return out


def run_figures(path: str, t0: float, t1: float) -> dict:
    """Every figure of TOLERANCES for one run file over t0 <= t <= t1 (each a dict: mean, se,
    n_blocks), with the run's cost (``sim_s_per_wall_h``, ``segments_mean``)."""
    from dem.io.reader import RunFileError, open_run
    from plaiting.analysis.tilt_stats import float_array
    from plaiting.metrics import metrics_of
    from plaiting.scenario_stored import stored_tables
    from plaiting.sweep.entry import frame_series, step_at_frames

    try:
        f = open_run(path)
    except RunFileError as exc:
        raise InputError(f"{path} is not a readable jbox run file ({exc.what})", path,
                         exc.fix) from None
    with f:
        if "width_m" not in f["geometry"].attrs:
            raise InputError(f"{path} has no J-box", path, "give a J-box run file")
        t_fr = f["frames/time_s"][:].astype(np.float64)
        win = (t_fr >= t0 - 1e-9) & (t_fr <= t1 + 1e-9)
        if win.sum() < 2 * BLOCK_S:
            raise InputError(f"{path} has {int(win.sum())} frames in {t0:g}-{t1:g} s", path,
                             "give a window of at least two 5 s blocks inside the run")
        met = metrics_of(f, ["bed_tilt", "inner_gap"])
        fs = frame_series(f)
        scn = stored_tables(f.attrs)
        feed = float(scn.get("emitter", {}).get("speed_m_per_min", 0.0)) / 60.0
        s = f["series"]
        ts = s["time_s"][:]
        stored = s["emitted_m"][:].astype(np.float64) - s["pulled_m"][:].astype(np.float64)
        k = step_at_frames(ts, t_fr)
        series = {
            "tilt_mass_deg": float_array(met["bed_tilt"]["mass_deg_series"]),
            "tilt_grid_deg": float_array(met["bed_tilt"]["deg_series"]),
            "level_m": float_array(met["bed_tilt"]["mass_height_series_m"]),
            "nip_ratio": (float_array(fs["nip_speed_m_per_s"]) / feed
                          if feed > 0 and "nip_speed_m_per_s" in fs else None),
            "outlet_gap": float_array(met["inner_gap"]["fraction_of_outlet_series"]),
            "bend_gap": float_array(met["inner_gap"]["fraction_of_bend_series"]),
            "pull_force_N": (float_array(fs["pull_force_N"]) if "pull_force_N" in fs
                             else None),
            "stored_m": stored[k],
            "bend_inner_N": (float_array(fs["bend_inner_normal_N"])
                             if "bend_inner_normal_N" in fs else None),
            "bend_outer_N": (float_array(fs["bend_outer_normal_N"])
                             if "bend_outer_normal_N" in fs else None),
        }
        idx = np.flatnonzero(win)
        bottom = _bottom_density(f, idx)
        wall_s = float(f.attrs.get("wall_s", math.nan))
        start = float(f.attrs.get("start_time_s", 0.0))
        t_end = float(ts[-1]) if len(ts) else math.nan
        seg = float(np.mean(s["n_segments"][:][k][win])) if "n_segments" in s else math.nan
    t = t_fr[win]
    out = {}
    for name, v in series.items():
        out[name] = _block(t, v[win]) if v is not None and len(v) == len(t_fr) else \
            {"mean": None, "se": None, "n_blocks": 0}
    out["bottom_kg_per_m3"] = _block(t, bottom)
    cost = {"sim_s_per_wall_h": 3600.0 * (t_end - start) / wall_s
            if wall_s > 0 else None, "segments_mean": seg}
    return {"run": path, "from_s": float(t[0]), "to_s": float(t[-1]), "figures": out,
            "cost": cost}


def side(runs: list[dict]) -> dict:
    """Per figure over the runs of one side: mean, se and n (module docstring)."""
    out = {}
    for name in TOLERANCES:
        vals = [r["figures"][name] for r in runs if r["figures"][name]["mean"] is not None]
        if not vals:
            out[name] = {"mean": None, "se": None, "n": 0}
        elif len(vals) == 1:
            out[name] = {"mean": vals[0]["mean"], "se": vals[0]["se"], "n": 1}
        else:
            m = np.array([v["mean"] for v in vals])
            out[name] = {"mean": float(m.mean()), "se": float(m.std(ddof=1) / math.sqrt(len(m))),
                         "n": len(m)}
    return out


def verdict(full: dict, cheap: dict, tol: float, kind: str) -> dict:
    """The difference cheap - full of one figure, its SE, the band and the verdict."""
    if full["mean"] is None or cheap["mean"] is None or full["se"] is None \
            or cheap["se"] is None:
        return {"diff": None, "se": None, "band": None, "verdict": "unmeasured"}
    band = tol * abs(full["mean"]) if kind == "rel" else tol
    d = cheap["mean"] - full["mean"]
    se = math.hypot(full["se"], cheap["se"])
    if abs(d) + Z975 * se <= band:
        v = "agrees"
    elif abs(d) - Z975 * se > band:
        v = "differs"
    else:
        v = "unresolved"
    out = {"diff": d, "se": se, "band": band, "verdict": v,
           "one_run": full["n"] == 1 or cheap["n"] == 1}
    if v == "unresolved" and abs(d) < band and se > 0:
        out["more_time"] = ((Z975 * se) / (band - abs(d))) ** 2
    return out


def compare(full_runs: list[dict], cheap_runs: list[dict]) -> dict:
    """The lever check of the runs' figures (:func:`run_figures` of each)."""
    f, c = side(full_runs), side(cheap_runs)
    rows = {name: {"full": f[name], "cheap": c[name], "tolerance": tol, "kind": kind,
                   **verdict(f[name], c[name], tol, kind)}
            for name, (tol, kind, _) in TOLERANCES.items()}
    measured = [r for r in rows.values() if r["verdict"] != "unmeasured"]
    stands = bool(measured) and all(r["verdict"] == "agrees" for r in measured)
    return {"full": full_runs, "cheap": cheap_runs, "figures": rows, "stands_for_full": stands,
            "unmeasured": [k for k, r in rows.items() if r["verdict"] == "unmeasured"]}


def _g(x, fmt="{:.4g}") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) \
        else fmt.format(x)


def markdown(res: dict) -> str:
    lines = ["| run | side | window (s) | sim s per wall h | segments |", "|---|---|---|---|---|"]
    for sname in ("full", "cheap"):
        for r in res[sname]:
            lines.append(f"| {r['run']} | {sname} | {r['from_s']:g}-{r['to_s']:g} | "
                         f"{_g(r['cost']['sim_s_per_wall_h'], '{:.0f}')} | "
                         f"{_g(r['cost']['segments_mean'], '{:.0f}')} |")
    lines += ["", "| figure | full | cheap | cheap - full | band | verdict |",
              "|---|---|---|---|---|---|"]
    for name, r in res["figures"].items():
        unit = TOLERANCES[name][2]
        more = "" if not r.get("more_time") else (
            f" (x{r['more_time']:.1f} the time)" if r["more_time"] < 100 else
            " (over x100 the time)")
        one = ", one run a side" if r.get("one_run") else ""
        lines.append(
            f"| {name} | {_g(r['full']['mean'])} ± {_g(r['full']['se'], '{:.2g}')} | "
            f"{_g(r['cheap']['mean'])} ± {_g(r['cheap']['se'], '{:.2g}')} | "
            f"{_g(r['diff'], '{:+.3g}')} ± {_g(r['se'], '{:.2g}')} | "
            f"± {_g(r['band'], '{:.3g}')} {unit} | {r['verdict']}{more}{one} |")
    lines += ["", "The cheap scene stands for the full one (every measured figure agrees)."
              if res["stands_for_full"] else "The cheap scene does not yet stand for the full "
              "one: not every measured figure agrees."]
    if res["unmeasured"]:
        lines.append("Not measured on these runs: " + ", ".join(res["unmeasured"]) + ".")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.lever_check",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("--full", nargs="+", required=True, metavar="RUN@T0:T1",
                    help="runs of the full scene, each with its steady window (s)")
    ap.add_argument("--cheap", nargs="+", required=True, metavar="RUN@T0:T1",
                    help="runs of the cheaper scene, each with its steady window (s)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    try:
        full = [parse_run_window(x, "--full") for x in a.full]
        cheap = [parse_run_window(x, "--cheap") for x in a.cheap]
        res = compare([run_figures(*r) for r in full], [run_figures(*r) for r in cheap])
    except InputError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    print(json.dumps(json_safe(res), indent=1) if a.json else markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
