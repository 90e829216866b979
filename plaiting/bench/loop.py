"""Benchmark: the full run loop against bare ``space.step`` on the same packed scene.

For each size N, a plant-width J-box (w = 0.5 m) is built with N segments already placed in
rows in the inlet (a packed pile, about 4 200 contacts per 2 000 segments) and the arm
feeding on top. Two identical scenes are built: one is stepped with nothing but the world's
step (``World.step``: pymunk's ``space.step``, same dt and iterations), the other by the run
loop itself (arm, puller, per-step series, guards, frames to an HDF5 file at the scenario's
frame interval, checkpoints at its checkpoint interval). The figures are
segment-steps per second of each and their ratio, and the cost per step against N. These
are figures to read, not a test: run ``jbox bench`` on the machine in question.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from importlib import resources

from dem.guards import GuardLimits
from plaiting.scenario import load
from plaiting.sim.model import compile_model, stability_limits
from plaiting.sim.run_loop import execute
from plaiting.sim.scene import build_scene

BBTREE_MAX = 5000
DEFAULT = str(resources.files(__package__) / "scene.toml")  # the default scenario, shipped


def _packed_scene(n: int, steps: int, broad_phase: str = "spatial_hash", extra=()):
    """A model and a scene holding ``n`` segments in rows (serpentine within each row);
    ``extra``: more overrides of the bench scene (e.g. a compressible web)."""
    width, a = 0.5, 0.2
    scn0 = load(DEFAULT)
    ell, t = scn0.tow.segment_length_m, scn0.tow.thickness_m
    per_row = int((width - 2 * t) / ell)
    rows = math.ceil(n / per_row)
    height = rows * t * 1.05 + 0.2
    dt = scn0.solver.dt_s
    overrides = [
        f"jbox.width_m={width}", f"jbox.inner_radius_m={a}",
        f"jbox.inlet_height_m={height:.3f}", "jbox.outlet_height_m=0.5",
        "emitter.drop_height_m=0.0", f"run.sim_time_s={steps * dt!r}",
        "puller.start_outlet_height_m=0.3",
        f"solver.broad_phase=\"{broad_phase}\"", *extra,
    ]
    scn = load(DEFAULT, overrides)
    # a tall bench box has a longer fall than the default's: keep dt under its tunnelling
    # limit (both loops use the same dt; the table reports it)
    limit = stability_limits(scn)["tunnel_h_s"]
    if dt > limit:
        dt = 0.9 * limit
        overrides += [f"solver.dt_s={dt!r}", f"run.sim_time_s={steps * dt!r}"]
        scn = load(DEFAULT, overrides)
    model = compile_model(scn)
    scene = build_scene(model)
    w = scene.world
    b = a + width
    x0 = -b + t + 0.5 * ell
    for i in range(n):
        r, c = divmod(i, per_row)
        col = c if r % 2 == 0 else per_row - 1 - c
        ang = 0.0 if r % 2 == 0 else math.pi
        w.add_segment(i, (x0 + col * ell, (r + 0.5) * t * 1.05), ang, (0.0, 0.0))
        if i:
            w.join(i, 0.0)  # rows joined end to end: one continuous tow
        scene.record.laid_time_s.append(0.0)
        scene.record.pulled_time_s.append(float("nan"))
    scene.feeder.first_id = n
    scene.feeder.released = n
    return model, scene


def _bare(n: int, steps: int, broad_phase: str) -> float:
    _, scene = _packed_scene(n, steps, broad_phase)
    w = scene.world
    t0 = time.perf_counter()
    for _ in range(steps):
        w.step()
    return time.perf_counter() - t0


def measure(n: int, steps: int) -> dict:
    """Segment-steps/s of bare stepping (both broad phases) and of the full loop at ``n``."""
    bare = _bare(n, steps, "spatial_hash")
    # the BB tree is many times slower on packed piles: compared up to BBTREE_MAX segments
    bare_tree = _bare(n, steps, "bbtree") if n <= BBTREE_MAX else None
    model2, scene2 = _packed_scene(n, steps)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        # the placed pile and the fed tow are separate chains with consecutive ids: the
        # joint-stretch guard would read the gap between them as a torn joint
        execute(model2, os.path.join(d, "bench.h5"), scene=scene2,
                guard_limits=GuardLimits(joint_stretch=math.inf))
        full = time.perf_counter() - t0
    return {
        "segments": n,
        "steps": steps,
        "dt_s": model2.solver.dt_s,
        "bare_segment_steps_per_s": n * steps / bare,
        "full_segment_steps_per_s": n * steps / full,
        "full_over_bare": bare / full,
        "bare_bbtree_segment_steps_per_s": n * steps / bare_tree if bare_tree else None,
        "bare_ms_per_step": 1e3 * bare / steps,
        "full_ms_per_step": 1e3 * full / steps,
    }


def run_bench(sizes: list[int], steps: int) -> dict:
    rows = [measure(n, steps) for n in sizes]
    return {"rows": rows, "dt_s": load(DEFAULT).solver.dt_s,
            "iterations": load(DEFAULT).solver.iterations}


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.3g}"


def format_bench(res: dict) -> str:
    lines = [f"default dt = {res['dt_s']} s, {res['iterations']} iterations",
             f"{'segments':>9} {'dt_s':>9} {'bare seg-steps/s':>17} {'full seg-steps/s':>17} "
             f"{'full/bare':>9} {'ms/step':>8} {'bbtree seg-steps/s':>19}"]
    for r in res["rows"]:
        lines.append(f"{r['segments']:>9} {r['dt_s']:>9.2e} "
                     f"{r['bare_segment_steps_per_s']:>17.3g} "
                     f"{r['full_segment_steps_per_s']:>17.3g} {r['full_over_bare']:>9.3f} "
                     f"{r['full_ms_per_step']:>8.2f} "
                     f"{_fmt(r['bare_bbtree_segment_steps_per_s']):>19}")
    return "\n".join(lines)
