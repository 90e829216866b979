"""Benchmark: what the compressible web costs per simulated second, and where.

The scene is the bench's packed pile (:func:`plaiting.bench.loop._packed_scene`: ``n``
segments placed in rows in a plant-width inlet, settling under their own weight, so every
segment has contacts and the lower rows carry the pile). It is stepped twice from the same
start, once with rigid capsules and once with ``tow.web = "compressible"``, by the engine
step and (web only) the web's update on its interval, each part timed on its own:

- engine: ``World.step`` (pymunk, its substeps);
- contacts: ``World.contacts()``, the read-out of the last step's arbiters;
- update: the law on every segment (:meth:`dem.web.WebState.update`: pressures, low pass,
  set, which moved);
- push: the new radii into the engine (``World.set_radii``, one call per moved segment).

Figures are CPU seconds per simulated second (``time.process_time``, so another process on
the machine slows the wall clock, not these) and the web's share over the rigid run. A
figure to read, not a test:

    python -m plaiting.bench.web [--segments 500 2000] [--sim-time 0.4]
"""

from __future__ import annotations

import time

import numpy as np

from plaiting.bench.loop import _packed_scene
from plaiting.cli_help import Parser

WEB = ('tow.web="compressible"', "tow.web_min_thickness_m=0.0015", "tow.web_p0_Pa=300.0",
       "tow.web_set_kept=0.8", "tow.web_smoothing_s=0.02", "tow.web_update_interval_s=0.004")


def measure(n: int, sim_time_s: float, web: bool) -> dict:
    """CPU seconds per simulated second of each part for a pile of ``n`` segments."""
    # both runs take the step the web's thinnest tow needs (its tunnelling limit)
    probe, _ = _packed_scene(n, 1, extra=WEB)
    same = (f"solver.dt_s={probe.solver.dt_s!r}",)
    steps = max(1, round(sim_time_s / probe.solver.dt_s))
    model, scene = _packed_scene(n, steps, extra=same + (WEB if web else ()))
    w, state = scene.world, scene.web
    dt = model.solver.dt_s
    every = max(1, round(state.law.interval_s / dt)) if state is not None else 0
    cost = {"engine": 0.0, "contacts": 0.0, "update": 0.0, "push": 0.0}
    pushed = updates = 0
    clock = time.process_time
    for k in range(1, steps + 1):
        t0 = clock()
        w.step()
        cost["engine"] += clock() - t0
        if state is None or k % every:
            continue
        t0 = clock()
        con = w.contacts()
        t1 = clock()
        moved, thick = state.update(w.id_bound(), con)
        t2 = clock()
        w.set_radii(moved, 0.5 * thick)
        cost["contacts"] += t1 - t0
        cost["update"] += t2 - t1
        cost["push"] += clock() - t2
        pushed += len(moved)
        updates += 1
    sim = steps * dt
    out = {"segments": n, "web": web, "steps": steps, "sim_time_s": sim,
           **{f"{k}_cpu_s_per_sim_s": v / sim for k, v in cost.items()},
           "total_cpu_s_per_sim_s": sum(cost.values()) / sim,
           "updates": updates, "pushed_per_update": pushed / updates if updates else 0.0}
    if state is not None:
        t = state.thickness_of(np.arange(n))
        out.update({"thickness_min_m": float(t.min()), "thickness_mean_m": float(t.mean())})
    return out


def format_rows(rows: list[dict]) -> str:
    head = (f"{'segments':>8} {'web':>5} {'engine':>8} {'contacts':>9} {'update':>8} "
            f"{'push':>8} {'total':>8} {'x rigid':>8} {'pushed/upd':>10}")
    lines = ["CPU s per simulated s", head]
    rigid = {r["segments"]: r["total_cpu_s_per_sim_s"] for r in rows if not r["web"]}
    for r in rows:
        ratio = r["total_cpu_s_per_sim_s"] / rigid[r["segments"]] if r["segments"] in rigid \
            else float("nan")
        lines.append(
            f"{r['segments']:>8} {'on' if r['web'] else 'off':>5} "
            f"{r['engine_cpu_s_per_sim_s']:>8.3f} {r['contacts_cpu_s_per_sim_s']:>9.3f} "
            f"{r['update_cpu_s_per_sim_s']:>8.3f} {r['push_cpu_s_per_sim_s']:>8.3f} "
            f"{r['total_cpu_s_per_sim_s']:>8.3f} {ratio:>8.3f} {r['pushed_per_update']:>10.1f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--segments", type=int, nargs="+", default=[500, 2000])
    ap.add_argument("--sim-time", type=float, default=0.4, help="simulated seconds per run")
    a = ap.parse_args(argv)
    rows = [measure(n, a.sim_time, web) for n in a.segments for web in (False, True)]
    print(format_rows(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
