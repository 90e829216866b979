"""Benchmark: steady pull-off of a packed box, from a shipped state (``jbox bench --scene``).

A scene name is a shipped packed state (:mod:`plaiting.sim.state`); the bench runs the scenario
stored in that state (the one that wrote it), started from it, for ``sim_time_s`` of
simulated time into a temporary run file, with the given ``--set`` overrides (a solver rung,
say). It times the whole loop and the engine's share of it (``World.step``: pymunk's
collision and solver work over all substeps; the rest is the run loop in Python: feed,
puller, controllers, series, frames, guards, checkpoints). It then reads the run's own
``stability`` and the outlet bed back from the file.

Figures (``--json`` keys):

- ``sim_s_per_wall_hour``: simulated seconds per wall hour on this machine, one process;
- ``sim_s_per_cpu_hour``: the same per hour of this process's CPU time (on a shared machine
  the fair figure: wall time also counts what else runs);
- ``engine_fraction``: the share of wall time spent in ``World.step``;
- ``segments``: segments in the box at the start (the state's) and at the end;
- ``bend_zone_residence_s``: the time the tow takes through the bend at the feed speed,
  stored bend length / U (segments in the bend at the end x link length / U);
- ``bed_fraction_of_frames``: frames with a measured outlet bed (after the fill, which a
  steady state has behind it);
- ``stability``: worst joint stretch (fraction of a link), overlap p99 and worst overlap
  (fractions of the thickness) over the frames after the first ``skip_s`` (0.5 s), with the
  depth goals and whether they are met.

Figures to read on the machine in question, not a test: the wall time depends on the
machine and on what else it runs.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import time

import numpy as np

from dem.web import WebState
from dem.world import World
from plaiting.provenance import versions
from plaiting.sim import state

SCENE_ALIASES = {"plant_regime": "plant_regime_settled"}  # a scenario's name for its state
DEPTH_GOALS = {"max_joint_stretch": 0.02, "overlap_p99_fraction": 0.05,
               "max_overlap_fraction": 0.20}  # link / thickness fractions (docs/states.md)


def _frame_stability(f, after_s: float) -> dict:
    """Worst joint stretch (fraction of a link), overlap p99 and worst overlap (fractions of
    the thickness) over the frames at ``t >= after_s``: a rung is judged on its own steps,
    not on what it inherited from the state's solver."""
    fr = f["frames"]
    t = fr["time_s"][:]
    keep = t >= after_s - 1e-9
    if not keep.any():
        keep = t == t.max()
    thick = float(f["tow"].attrs["thickness_m"])
    ell = float(f["tow"].attrs["segment_length_m"])
    out = {"max_joint_stretch": float(np.max(fr["joint_gap_max_m"][:][keep])) / ell,
           "overlap_p99_fraction": float(np.max(fr["overlap_p99_m"][:][keep])) / thick,
           "max_overlap_fraction": float(np.max(fr["overlap_max_m"][:][keep])) / thick}
    if f["tow"].attrs.get("web") == "compressible":
        # overlaps against each pair's thickness now: the guards' figures (the whole run;
        # the frames' metres over the loose t_0 would understate them)
        g = json.loads(f.attrs.get("guards", "{}"))
        for k in ("overlap_p99_fraction", "max_overlap_fraction"):
            if g.get(k) is not None:
                out[k] = float(g[k])
    return out


@contextlib.contextmanager
def _timed_parts():
    """Wall seconds spent in each part of the loop while the block runs, by wrapping the
    callables (restored on exit): ``engine`` (World.step), ``contacts`` (World.contacts),
    ``web_update`` (WebState.update), ``web_push`` (World.set_radii), ``plastic`` (the
    stages' plastic_step)."""
    from plaiting.sim import stages

    targets = {"engine": (World, "step"), "contacts": (World, "contacts"),
               "web_update": (WebState, "update"), "web_push": (World, "set_radii"),
               "plastic": (stages, "plastic_step")}
    spent = dict.fromkeys(targets, 0.0)
    saved = {k: getattr(owner, name) for k, (owner, name) in targets.items()}

    def wrap(key, fn):
        def timed(*a, **kw):
            t = time.perf_counter()
            try:
                return fn(*a, **kw)
            finally:
                spent[key] += time.perf_counter() - t
        return timed

    for k, (owner, name) in targets.items():
        setattr(owner, name, wrap(k, saved[k]))
    try:
        yield spent
    finally:
        for k, (owner, name) in targets.items():
            setattr(owner, name, saved[k])


def bench_scene(scene: str, sim_time_s: float = 2.0, overrides: list[str] | None = None,
                keep: str | None = None, skip_s: float = 0.5) -> dict:
    """Run the shipped state ``scene`` for ``sim_time_s`` (s) and return the figures.

    ``keep``: also keep the run file at this path (else a temporary file); ``skip_s``: the
    first seconds after the state, left out of the stability figures (the state was made at
    its own solver: a rung settles its inherited overlaps first)."""
    from plaiting.analysis.process import process_metrics
    from plaiting.geometry import AS_BUILT
    from plaiting.scenario import apply_overrides, validate
    from plaiting.sim.model import compile_model
    from plaiting.sim.run_loop import execute

    if scene in SCENE_ALIASES:
        scene = SCENE_ALIASES[scene]
    path = state.resolve(scene)
    head, _ = state.read_header(path)
    from plaiting.scenario_stored import stored_scenario_tables

    raw = stored_scenario_tables(head["scenario_toml"])
    raw["run"]["start_state"] = scene
    raw["run"]["keep_states"] = False
    raw["run"]["sim_time_s"] = float(sim_time_s)
    raw = apply_overrides(raw, list(overrides or []), where="--set")
    model = compile_model(validate(raw, f"bench scene {scene}"))
    state.check_start(model, versions())

    with tempfile.TemporaryDirectory() as tmp:
        out = keep or os.path.join(tmp, "bench.h5")
        with _timed_parts() as parts:
            t0, c0 = time.perf_counter(), time.process_time()
            res = execute(model, out)
            wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        from dem.io.reader import open_run

        with open_run(out) as f:
            stab = _frame_stability(f, float(head["time_s"]) + skip_s)
            bed = process_metrics(f, {"bed_tilt"}).get("bed_tilt", {})
            from dem.io.runfile import read_frame
            from plaiting.geometry import JBoxGeometry

            geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
            last = read_frame(f, len(f["frames/time_s"]) - 1)
            n_end = int(len(last["seg_id"]))
            in_bend = int(np.count_nonzero(geom.region_of(last["position_m"], **AS_BUILT) == 1))
    ell = model.chain.segment_length_m
    u = model.feed_speed_m_per_s
    sim = res.sim_time_s - float(head["time_s"])
    stab_out = {k: stab.get(k) for k in DEPTH_GOALS}
    return {
        "scene": scene,
        "start_time_s": float(head["time_s"]),
        "sim_time_s": sim,
        "wall_s": wall,
        "sim_s_per_wall_hour": 3600.0 * sim / wall if wall > 0 else None,
        "cpu_s": cpu,
        # CPU time: the fair figure on a shared machine (wall time counts the others' work)
        "sim_s_per_cpu_hour": 3600.0 * sim / cpu if cpu > 0 else None,
        "engine_fraction": parts["engine"] / wall if wall > 0 else None,
        # the rest of the loop by part, shares of the wall time (zero where the scene has
        # no such part): contacts read out of the engine (the web's load, the guards), the
        # web's law, its radii pushed into the engine, the plastic set's update
        "part_fractions": {k: v / wall if wall > 0 else None for k, v in parts.items()
                           if k != "engine"},
        "web": model.web is not None, "plastic": model.plastic is not None,
        "steps_per_s": (res.steps - state.start_step(head, model.solver.dt_s)) / wall,
        "solver": f"{model.solver.substeps} x {model.solver.iterations}, dt "
                  f"{model.solver.dt_s * 1e3:g} ms",
        "segments": {"start": int(head["segments"]), "end": n_end},
        "bend_zone_residence_s": in_bend * ell / u if u > 0 else None,
        "bed_fraction_of_frames": bed.get("fraction_of_steady_frames"),
        "stability": stab_out,
        "depth_goals": DEPTH_GOALS,
        "depth_goals_met": all(stab_out[k] is not None and stab_out[k] <= v
                               for k, v in DEPTH_GOALS.items()),
        "status": res.status,
    }


def format_scene_bench(r: dict) -> str:
    s = r["stability"]
    return "\n".join([
        f"scene {r['scene']} from t = {r['start_time_s']:g} s, solver {r['solver']}",
        f"  {r['sim_time_s']:.2f} s simulated in {r['wall_s']:.1f} s wall: "
        f"{r['sim_s_per_wall_hour']:.0f} s per wall hour ({r['sim_s_per_cpu_hour']:.0f} per CPU "
        f"hour), {r['steps_per_s']:.1f} steps/s, "
        f"engine {100 * r['engine_fraction']:.0f} % of the wall time",
        "  the rest by part: " + ", ".join(
            f"{k} {100 * v:.1f} %" for k, v in r["part_fractions"].items() if v)
        + f" of the wall time ({'compressible' if r['web'] else 'rigid'} web, "
        f"{'plastic' if r['plastic'] else 'elastic'} tow)",
        f"  segments {r['segments']['start']} -> {r['segments']['end']}, bend-zone "
        f"residence {r['bend_zone_residence_s']:.1f} s",
        f"  stability: joints {100 * s['max_joint_stretch']:.1f} % of a link, overlap p99 "
        f"{100 * s['overlap_p99_fraction']:.1f} %, worst {100 * s['max_overlap_fraction']:.1f}"
        f" % of the thickness (goals 2 / 5 / 20 %: "
        f"{'met' if r['depth_goals_met'] else 'missed'})",
    ])


def ladder(scene: str, rungs: list[str], sim_time_s: float, overrides: list[str] | None = None
           ) -> list[dict]:
    """The same steady scene at each solver rung ``"SxI"`` (substeps x iterations)."""
    rows = []
    for rung in rungs:
        sub, it = (int(v) for v in rung.lower().split("x"))
        rows.append(bench_scene(scene, sim_time_s, [*(overrides or []),
                                                    f"solver.substeps={sub}",
                                                    f"solver.iterations={it}"]))
    return rows


def format_ladder(rows: list[dict]) -> str:
    """A markdown table of a ladder (cost relative to the first rung)."""
    base = rows[0]["cpu_s"] / rows[0]["sim_time_s"]
    out = ["| solver | joints max (% link) | overlap p99 (% t) | worst (% t) | goals | "
           "sim s / wall h | CPU cost |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        s = r["stability"]
        out.append(f"| {r['solver']} | {100 * s['max_joint_stretch']:.1f} | "
                   f"{100 * s['overlap_p99_fraction']:.1f} | "
                   f"{100 * s['max_overlap_fraction']:.1f} | "
                   f"{'met' if r['depth_goals_met'] else 'missed'} | "
                   f"{r['sim_s_per_wall_hour']:.0f} | "
                   f"{(r['cpu_s'] / r['sim_time_s']) / base:.2f} |")
    return "\n".join(out)


def main(argv=None) -> int:
    """``python -m plaiting.bench.steady SCENE --ladder 4x3 6x3 ... [--sim-time S]``."""
    import json

    from plaiting.cli_help import Parser

    ap = Parser(prog="python -m plaiting.bench.steady",
                description="solver ladder of a steady scene")
    ap.add_argument("scene", help="shipped state name or .jbxstate path")
    ap.add_argument("--ladder", nargs="+", required=True, metavar="SxI")
    ap.add_argument("--sim-time", type=float, default=3.0)
    ap.add_argument("--set", action="append", default=[])
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    rows = ladder(a.scene, a.ladder, a.sim_time, a.set)
    print(json.dumps(rows, indent=2) if a.json else format_ladder(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
