"""The continuum model's regime map: its answers over the plant's ranges of the four levers.

The levers (:data:`LEVERS`) and how each is set on the scenario:

- ``width_m`` w (m): ``jbox.width_m``, with the depth c = DEPTH_PER_WIDTH w (the plant's
  c : w) and the inner radius a = w / (b/a - 1) at the scenario's own b/a, so that w scales
  the box's cross-section and bend and nothing else;
- ``b_over_a``: the bend's outer over inner radius, ``jbox.inner_radius_m`` = w / (b/a - 1);
- ``inlet_height_m`` h (m): ``jbox.inlet_height_m``;
- ``wall_friction`` mu_w: ``jbox.wall_friction``;
- ``outlet_bed_m`` (optional, the pull-off's lever): the bed surface's height above the bend
  centre, ``continuum.outlet_bed_m``; left out (None), the domain's own (the 1D model's
  steady bed, or the puller's start height where the 1D model jams), so that w and mu_w then
  also move the bed. A level-controlled pull-off holds the bed where its target is.

The plant's ranges (:data:`PLANT_RANGES`): w 0.3-0.7 m, b/a 2-5, h 2-4 m, mu_w 0.05-0.4, and
the bed 0.15-1 m (0.3-2 w).
:func:`star` varies one lever at a time about the scenario's own values (each lever's line
through the base point), :func:`grid` every combination of the levers given; each point is
one incompressible solve (:func:`point`) and gives the flux asymmetry, the tilt rate under a
uniform pull-off, the inner-wall gaps, the yielded fraction, the inlet top load, whether
Picard converged and its CPU seconds. :func:`figure` draws a star map as one panel per
answer, each lever on its own normalised axis. ``jbox continuum SCENARIO.toml --map``
(:mod:`plaiting.continuum.cli`) runs and prints it.
"""

from __future__ import annotations

import itertools
import math
import time

from plaiting.errors import InputError

LEVERS = ("width_m", "b_over_a", "inlet_height_m", "wall_friction")
OPTIONAL_LEVERS = ("outlet_bed_m",)
PLANT_RANGES = {
    "width_m": (0.3, 0.4, 0.5, 0.6, 0.7),
    "b_over_a": (2.0, 3.0, 3.5, 4.0, 5.0),
    "inlet_height_m": (2.0, 2.5, 3.0, 3.5, 4.0),
    "wall_friction": (0.05, 0.1, 0.2, 0.3, 0.4),
    "outlet_bed_m": (0.15, 0.2, 0.3, 0.4, 0.5, 0.75, 1.0),  # 0.3-2 w at the plant's w
}
DEPTH_PER_WIDTH = 2.0  # c = 2 w, the plant's c : w
ANSWERS = ("flux_asymmetry", "tilt_rate_deg_per_s", "surface_flux_asymmetry",
           "bend_gap_fraction", "outlet_gap_fraction", "yielded_fraction",
           "inlet_top_load_Pa")


def base_point(scn) -> dict:
    """The scenario's own lever values (SI units)."""
    j = scn.jbox
    w = float(j.width_m)
    return {"width_m": w, "b_over_a": (j.inner_radius_m + w) / j.inner_radius_m,
            "inlet_height_m": float(j.inlet_height_m), "wall_friction": float(j.wall_friction),
            "outlet_bed_m": scn.continuum.outlet_bed_m if scn.continuum else None}


def overrides(pt: dict) -> list[str]:
    """``--set`` strings that put the scenario at lever values ``pt`` (all four levers)."""
    missing = [k for k in LEVERS if k not in pt]
    if missing:
        raise InputError(f"map point lacks {', '.join(missing)}", "continuum map",
                         f"give all of {', '.join(LEVERS)}")
    w, ratio = float(pt["width_m"]), float(pt["b_over_a"])
    if ratio <= 1.0:
        raise InputError(f"invalid b_over_a {ratio:g}: the outer radius must exceed the "
                         "inner", "continuum map", "use b/a > 1")
    out = [f"jbox.width_m={w!r}", f"jbox.depth_m={DEPTH_PER_WIDTH * w!r}",
           f"jbox.inner_radius_m={w / (ratio - 1.0)!r}",
           f"jbox.inlet_height_m={float(pt['inlet_height_m'])!r}",
           f"jbox.wall_friction={float(pt['wall_friction'])!r}"]
    if pt.get("outlet_bed_m") is not None:
        out.append(f"continuum.outlet_bed_m={float(pt['outlet_bed_m'])!r}")
    return out


def point(scenario: str, pt: dict, sets: list[str] = ()) -> dict:
    """One incompressible solve at lever values ``pt``; ``sets`` further ``--set`` strings
    (applied first, the levers after). Returns the levers and :data:`ANSWERS`, with
    ``converged``, ``picard_iterations`` and ``cpu_s`` (process time of the solve)."""
    from plaiting.continuum.answers import summarise
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    scn = load(scenario, [*sets, "continuum.compressible=false", *overrides(pt)])
    t0 = time.process_time()
    cp = params_from_scenario(scn, scenario)
    sol = solve(cp)
    res = summarise(cp, sol)
    c = res["inner_wall_contact"]
    return {**{k: float(pt[k]) for k in LEVERS},
            "outlet_bed_m": res["domain"]["outlet_bed_m"],
            "bed_set": pt.get("outlet_bed_m") is not None,
            "flux_asymmetry": res["flux_asymmetry"],
            "tilt_rate_deg_per_s": res["tilt_rate_deg_per_s"],
            "surface_flux_asymmetry": res["tilt"]["surface_flux_asymmetry"],
            "bend_gap_fraction": c["bend_inner"]["gap_fraction"],
            "outlet_gap_fraction": c["outlet_inner"]["gap_fraction"],
            "yielded_fraction": res["yielded_fraction"],
            "inlet_top_load_Pa": res["inlet_top_load_Pa"],
            "profile_height_m": res["velocity_profile_outlet"]["height_m"],
            "converged": bool(res["solver"]["converged"]),
            "picard_iterations": res["solver"]["picard_iterations"],
            "cpu_s": time.process_time() - t0}


def star_points(base: dict, ranges: dict) -> list[dict]:
    """The base point, then each lever over its range with the others at the base (a value
    equal to the base's is not repeated)."""
    pts = [dict(base)]
    for k, vals in ranges.items():
        if k not in LEVERS + OPTIONAL_LEVERS:
            raise InputError(f"unknown map lever {k!r}", "continuum map",
                             f"use one of {', '.join(LEVERS + OPTIONAL_LEVERS)}")
        for v in vals:
            if base.get(k) is None or not math.isclose(float(v), base[k], rel_tol=1e-9):
                pts.append({**base, k: float(v)})
    return pts


def grid_points(base: dict, ranges: dict) -> list[dict]:
    """Every combination of the levers in ``ranges``, the others at the base."""
    keys = list(ranges)
    return [{**base, **dict(zip(keys, combo, strict=True))}
            for combo in itertools.product(*(ranges[k] for k in keys))]


def run(scenario: str, pts: list[dict], sets: list[str] = (), log=None) -> list[dict]:
    """:func:`point` at each of ``pts``; ``log(row)`` after each."""
    rows = []
    for pt in pts:
        row = point(scenario, pt, sets)
        rows.append(row)
        if log:
            log(row)
    return rows


def star(scenario: str, ranges: dict | None = None, sets: list[str] = (), log=None) -> dict:
    """The star map about the scenario's own levers (module docstring): {'base': levers,
    'ranges': the ranges, 'rows': one dict per point (the base first)}."""
    from plaiting.scenario import load

    ranges = PLANT_RANGES if ranges is None else ranges
    base = base_point(load(scenario, list(sets)))
    return {"base": base, "ranges": {k: list(v) for k, v in ranges.items()},
            "rows": run(scenario, star_points(base, ranges), sets, log)}


def lines(result: dict) -> dict[str, list[dict]]:
    """Rows of a star map per lever (its line through the base, sorted by that lever)."""
    base, rows = result["base"], result["rows"]
    out = {}
    for k in result["ranges"]:
        on = [r for r in rows
              if all(math.isclose(r[o], base[o], rel_tol=1e-9) for o in LEVERS if o != k)
              and (k == "outlet_bed_m" or r["bed_set"] == (base.get("outlet_bed_m") is not None))]
        out[k] = sorted(on, key=lambda r: r[k])
    return out


def table(result: dict) -> str:
    """A markdown table of a map's rows."""
    head = ("| w m | b/a | h m | mu_w | bed m | flux asym | tilt deg/s | surface asym | "
            "bend gap | outlet gap | yielded | inlet load Pa | conv | CPU s |")
    out = [head, "|" + "---|" * 14]
    for r in result["rows"]:
        out.append(
            f"| {r['width_m']:g} | {r['b_over_a']:g} | {r['inlet_height_m']:g} | "
            f"{r['wall_friction']:g} | {r['outlet_bed_m']:.3g}{'' if r['bed_set'] else ' (1D)'} | "
            f"{r['flux_asymmetry']:+.3f} | "
            f"{r['tilt_rate_deg_per_s']:+.3f} | {r['surface_flux_asymmetry']:+.3f} | "
            f"{100 * r['bend_gap_fraction']:.0f} % | {100 * r['outlet_gap_fraction']:.0f} % | "
            f"{r['yielded_fraction']:.2f} | {r['inlet_top_load_Pa']:.0f} | "
            f"{'yes' if r['converged'] else 'no'} | {r['cpu_s']:.1f} |")
    return "\n".join(out)


def figure(result: dict, path: str, title: str = "") -> None:
    """A star map as PNG: flux asymmetry, tilt rate and inner-wall gaps against each lever,
    the lever's range mapped to [0, 1] (labels give the values), and every point's flux
    asymmetry and tilt rate against its bed height in duct widths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    per = lines(result)
    panels = (("flux_asymmetry", "flux asymmetry (outer - inner) / total", 1.0),
              ("tilt_rate_deg_per_s", "tilt rate (deg/s; > 0 outer side rises)", 1.0),
              ("bend_gap_fraction", "bend inner-wall gap (% of arc)", 100.0),
              ("outlet_gap_fraction", "outlet inner-wall gap (% of wall)", 100.0))
    fig, axs = plt.subplots(1, 5, figsize=(16, 3.4))
    labels = {"width_m": "w", "b_over_a": "b/a", "inlet_height_m": "h",
              "wall_friction": "mu_w", "outlet_bed_m": "bed"}
    for ax, (key, ylab, scale) in zip(axs[:4], panels, strict=True):
        for lever, rows in per.items():
            xs = [r[lever] for r in rows]
            if len(xs) < 2:
                continue
            lo, hi = min(xs), max(xs)
            u = [(x - lo) / (hi - lo) for x in xs]
            ax.plot(u, [scale * r[key] for r in rows], "o-", ms=3,
                    label=f"{labels[lever]} {lo:g}-{hi:g}")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_xlabel("lever, low to high end of its range")
        ax.set_ylabel(ylab, fontsize=8)
    axs[0].legend(fontsize=7)
    # every point against the bed's height in duct widths: the lever the others act through
    rows = result["rows"]
    hw = [r["outlet_bed_m"] / r["width_m"] for r in rows]
    axs[4].plot(hw, [r["flux_asymmetry"] for r in rows], "o", ms=4, label="flux asymmetry")
    axs[4].plot(hw, [r["tilt_rate_deg_per_s"] for r in rows], "s", ms=3, mfc="none",
                label="tilt rate (deg/s)")
    axs[4].axhline(0.0, color="k", lw=0.5)
    axs[4].set_xlabel("bed height / w (all points)")
    axs[4].legend(fontsize=7)
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
