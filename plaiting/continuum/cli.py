"""``jbox continuum SCENARIO.toml [--set K=V ...] [--json] [--vtk OUT.vtkhdf] [--figure PNG]``.

One steady solve of the scenario's box with the 2D plastic flow model (docs/continuum.md):
printed as a summary, or as JSON (the keys of :mod:`plaiting.continuum.answers`). ``--vtk``
writes the fields as VTKHDF for ParaView, ``--figure`` a PNG; an existing output needs
``--force``. Bad input is one line on stderr and exit 2. Three other modes:

- ``--map [--map-axis LEVER=V1,V2,...]``: the regime map about the scenario
  (:mod:`plaiting.continuum.regime_map`), a markdown table (or JSON), ``--figure`` its PNG;
- ``--calibrate RUN.h5`` (a run with contacts) ``[--dem RUN2.h5 --dem-from S]``: sigma_0,
  c_0 and mu_i from the DEM's stress where it flows (:mod:`plaiting.continuum.calibrate`);
- ``--dem RUN.h5 [--dem-from S] [--dem-contacts RUN3.h5]``: the solve beside the DEM's
  coarse-grained flow (:mod:`plaiting.continuum.compare`).
"""

from __future__ import annotations

import json
import math


def format_summary(res: dict, scenario: str) -> str:
    c = res["inner_wall_contact"]
    m1 = res["model1d"]
    sv = res["solver"]
    lines = [
        f"continuum model of {scenario}: {res['material']['describe']}, "
        f"{'compressible' if res['material']['compressible'] else 'incompressible'}, "
        f"mu_w {res['material']['wall_friction']:g}",
        f"  domain: inlet column to {res['domain']['inlet_fill_m']:.3g} m, outlet bed to "
        f"{res['domain']['outlet_bed_m']:.3g} m",
        f"  flux asymmetry (outer - inner) / total at "
        f"{res['velocity_profile_outlet']['height_m']:.3g} m: {res['flux_asymmetry']:+.4f}",
        f"  tilt rate under uniform pull-off: {res['tilt_rate_deg_per_s']:+.4g} deg/s "
        "(positive: the outer-wall side rises)",
        f"  inner-wall gap: {100 * c['bend_inner']['gap_fraction']:.1f} % of the bend's inner "
        f"wall, {100 * c['outlet_inner']['gap_fraction']:.1f} % of the outlet's "
        f"({c['gap_length_m']:.3g} m)",
        f"  yielded: {100 * res['yielded_fraction']:.1f} % of the area; inlet plastic below "
        f"{_m(res['yield_boundaries']['inlet_plastic_below_m'])}, outlet rigid above "
        f"{_m(res['yield_boundaries']['outlet_rigid_above_m'])}",
        f"  radial shift round the bend: kappa {res['radial_displacement']['kappa']:.3f} "
        "(1: incompressible block)",
        f"  stored mass {res['stored_mass_kg']:.4g} kg, residence time "
        f"{res['residence_time_s']:.4g} s (1D model: {m1['stored_mass_kg']:.4g} kg, "
        f"{_s(m1['residence_time_s'])})",
        f"  inlet top load {res['inlet_top_load_Pa']:.4g} Pa (> 0: the column's weight does "
        "not drive this flow), mass conservation error "
        f"{res['mass_conservation_error']:.2e}",
        "  wall forces (N, normal / shear): " + ", ".join(
            f"{k} {v['normal_N']:.3g} / {v['shear_N']:.3g}"
            for k, v in res["wall_forces"].items()),
        f"  solver: {sv['cells']} cells, eps {sv['eps_per_s']:.3g} 1/s, "
        f"{sv['picard_iterations']} Picard iterations "
        f"({'converged' if sv['converged'] else 'NOT converged'}), {sv['solve_s']:.1f} s",
    ]
    return "\n".join(lines)


def _beside_dem(args, cp, sol) -> dict:
    from plaiting.continuum.answers import geometry
    from plaiting.continuum.calibrate import velocity_fields
    from plaiting.continuum.compare import compare, dem_wall_contact
    from plaiting.jsonsafe import json_safe as clean

    t0 = args.dem_from if args.dem_from is not None else -math.inf
    fld = velocity_fields(args.dem, t0)
    out = compare(cp, sol, fld, geometry(cp), cp.profile_height_m)
    out["window_s"], out["n_frames"] = fld["window_s"], fld["n_frames"]
    if args.dem_contacts:
        out["wall_contact"] = {
            "bend_inner": dem_wall_contact(args.dem_contacts, "bend_inner"),
            "outlet_inner": dem_wall_contact(args.dem_contacts, "outlet_inner", n_stations=6,
                                             top_m=cp.bed_m)}
    return clean(out)


def format_dem(d: dict) -> str:
    lines = [f"beside the DEM ({d['n_frames']} frames, {d['window_s'][0]:g}-"
             f"{d['window_s'][1]:g} s), mass flux q / mean(q) across the duct:"]
    for k, v in d.items():
        if not isinstance(v, dict) or "rms_difference" not in v:
            continue
        where = f"outlet at {v['height_m']:.3g} m" if k == "outlet" else \
            f"bend at {v['angle_deg']:g} deg"
        lines.append(f"  {where}: flux asymmetry DEM {v['dem_flux_asymmetry']:+.3f}, "
                     f"continuum {v['continuum_flux_asymmetry']:+.3f}; profile rms difference "
                     f"{v['rms_difference']:.3f}, max {v['max_difference']:.3f}; mean speed DEM "
                     f"{v['dem_mean_speed_m_per_s']:.3g}, continuum "
                     f"{v['continuum_mean_speed_m_per_s']:.3g} m/s")
    for part, c in d.get("wall_contact", {}).items():
        if "contact_fraction" in c:
            lines.append(f"  DEM {part}: in contact {100 * c['contact_fraction']:.0f} % of "
                         f"station-frames ({c['n_frames']} frames)")
    return "\n".join(lines)


def _m(x):
    return "none" if x is None else f"{x:.3g} m"


def _s(x):
    return "jams: none" if x is None else f"{x:.4g} s"


def _map_ranges(items) -> dict | None:
    from plaiting.errors import InputError

    if not items:
        return None
    out = {}
    for it in items:
        key, _, vals = it.partition("=")
        try:
            out[key.strip()] = tuple(float(v) for v in vals.split(","))
        except ValueError:
            raise InputError(f"invalid --map-axis {it!r}", "jbox continuum",
                             "write LEVER=V1,V2,... with numbers, e.g. wall_friction=0.1,0.3"
                             ) from None
    return out


def cmd_map(args) -> int:
    from plaiting.continuum import regime_map as rm

    def log(row):
        if not args.json:
            print(f"  w {row['width_m']:g} b/a {row['b_over_a']:g} h {row['inlet_height_m']:g} "
                  f"mu_w {row['wall_friction']:g}: asym {row['flux_asymmetry']:+.3f}, tilt "
                  f"{row['tilt_rate_deg_per_s']:+.3f} deg/s ({row['cpu_s']:.1f} s)", flush=True)

    res = rm.star(args.scenario, _map_ranges(args.map_axis), list(args.set or []), log)
    if args.figure:
        rm.figure(res, args.figure, title=f"continuum regime map about {args.scenario}")
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(rm.table(res))
        if args.figure:
            print(f"wrote {args.figure}")
    return 0


def cmd_calibrate(args) -> int:
    from plaiting.continuum.calibrate import calibrate
    from plaiting.jsonsafe import json_safe as clean

    res = calibrate(args.calibrate, velocity_run=args.dem, velocity_from=args.dem_from)
    res.pop("grid")
    fit = res["fit"]
    if args.json:
        print(json.dumps(clean(res), indent=2))
        return 0
    halves = [h.get("internal_friction", math.nan) for h in res["halves"]]
    print(f"calibration from {args.calibrate}: stress over {res['stress_frames']} frames "
          f"{res['stress_window_s'][0]:g}-{res['stress_window_s'][1]:g} s, flow over "
          f"{res['velocity_frames']} frames; {res['cells_yielded']} of "
          f"{res['cells_filled_loaded']} loaded cells yielded (|D'| >= "
          f"{res['rate_factor']:g} x {res['rate_scale_per_s']:.3g} 1/s)")
    print(f"  |tau| = c_0 + mu_i p: c_0 {fit['cohesion_Pa']:.4g} +/- {fit['cohesion_se_Pa']:.2g} "
          f"Pa, mu_i {fit['internal_friction']:.3f} +/- {fit['internal_friction_se']:.3f} "
          f"(halves {', '.join(f'{h:.3f}' for h in halves)}), residual sd "
          f"{fit['residual_sd_Pa']:.3g} Pa, p {fit['p_range_Pa'][0]:.3g}-"
          f"{fit['p_range_Pa'][1]:.3g} Pa")
    print(f"  constant law: sigma_0 {fit['sigma0_Pa']:.4g} +/- {fit['sigma0_se_Pa']:.2g} Pa; "
          f"mean tau / p: yielded {res['tau_over_p_yielded_mean']:.3f}, the rest "
          f"{res['tau_over_p_rigid_mean']:.3f}")
    print(f"  use: --set continuum.yield_law=pressure --set "
          f"continuum.cohesion_Pa={max(fit['cohesion_Pa'], 0.0):.4g} --set "
          f"continuum.internal_friction={max(fit['internal_friction'], 0.0):.4g}")
    return 0


def cmd_continuum(args) -> int:
    from plaiting.continuum.answers import summarise
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.errors import InputError
    from plaiting.outputs import check_new_output
    from plaiting.scenario import load

    for path, flag in ((args.vtk, "--vtk"), (args.figure, "--figure")):
        if path:
            check_new_output(path, [args.scenario], force=args.force, flag=flag)
    if args.map and (args.calibrate or args.dem or args.vtk):
        raise InputError("--map runs many solves and writes only a table and a figure",
                         "jbox continuum", "leave out --calibrate, --dem and --vtk with --map")
    if args.map:
        return cmd_map(args)
    if args.calibrate:
        return cmd_calibrate(args)
    scn = load(args.scenario, list(args.set or []))
    cp = params_from_scenario(scn, args.scenario)
    sol = solve(cp)
    res = summarise(cp, sol)
    if args.vtk:
        from plaiting.continuum.output import write_vtkhdf

        write_vtkhdf(sol, args.vtk)
    if args.figure:
        from plaiting.continuum.output import figure

        figure(cp, sol, res, args.figure, title=f"continuum model: {args.scenario}")
    if args.dem:
        res["dem"] = _beside_dem(args, cp, sol)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_summary(res, args.scenario))
        if args.dem:
            print(format_dem(res["dem"]))
        for path in (args.vtk, args.figure):
            if path:
                print(f"wrote {path}")
    return 0


def add_continuum_parser(subparsers) -> None:
    """Register ``continuum`` on the ``jbox`` subparsers (called from plaiting.cli)."""
    c = subparsers.add_parser(
        "continuum", help="steady 2D plastic flow model of the box (FEM)",
        description="Steady 2D rigid-plastic (regularised) flow of the tow through the box "
        "(docs/continuum.md): outlet velocity profile, flux asymmetry and tilt rate, "
        "inner-wall gap, wall forces, yielded region, radial shift round the bend, stored "
        "mass and residence time beside the 1D model's.")
    c.add_argument("scenario", help="scenario TOML file (needs [jbox], [tow], [emitter])")
    c.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override a scenario value (repeatable), e.g. "
                   "continuum.compressible=true")
    c.add_argument("--json", action="store_true", help="print JSON")
    c.add_argument("--vtk", metavar="OUT.vtkhdf", help="write the fields as VTKHDF")
    c.add_argument("--figure", metavar="PNG", help="write a figure of the fields")
    c.add_argument("--force", action="store_true", help="overwrite existing outputs")
    c.add_argument("--map", action="store_true", help="the regime map about the scenario "
                   "over the plant's ranges, one lever at a time (--figure: its PNG)")
    c.add_argument("--map-axis", action="append", metavar="LEVER=V1,V2,...",
                   help="a lever and its values for --map (width_m, b_over_a, "
                   "inlet_height_m, wall_friction); repeatable; default the plant's ranges")
    c.add_argument("--calibrate", metavar="RUN.h5", help="fit sigma_0, c_0 and mu_i to the "
                   "stress of a DEM run with contacts where it flows (no solve)")
    c.add_argument("--dem", metavar="RUN.h5", help="compare with this DEM run's flow (or, "
                   "with --calibrate, take the flow from it)")
    c.add_argument("--dem-from", type=float, metavar="S", help="DEM frames from this time")
    c.add_argument("--dem-contacts", metavar="RUN.h5", help="a DEM run with contacts for the "
                   "DEM's inner-wall contact (with --dem)")
    c.set_defaults(func=cmd_continuum)
