"""``jbox continuum SCENARIO.toml [--set K=V ...] [--json] [--vtk OUT.vtkhdf] [--figure PNG]``.

One steady solve of the scenario's box with the 2D plastic flow model (docs/continuum.md):
printed as a summary, or as JSON (the keys of :mod:`plaiting.continuum.answers`). ``--vtk``
writes the fields as VTKHDF for ParaView, ``--figure`` a PNG; an existing output needs
``--force``. Bad input is one line on stderr and exit 2.
"""

from __future__ import annotations

import json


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


def _m(x):
    return "none" if x is None else f"{x:.3g} m"


def _s(x):
    return "jams: none" if x is None else f"{x:.4g} s"


def cmd_continuum(args) -> int:
    from plaiting.continuum.answers import summarise
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.outputs import check_new_output
    from plaiting.scenario import load

    for path, flag in ((args.vtk, "--vtk"), (args.figure, "--figure")):
        if path:
            check_new_output(path, [args.scenario], force=args.force, flag=flag)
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
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        print(format_summary(res, args.scenario))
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
    c.set_defaults(func=cmd_continuum)
