"""What HDF5 filters cost a run file: size and run wall time with and without checksums and
compression, on the same run.

    python -m plaiting.bench.filters [--scenario scenarios/scaled_box.toml] [--sim-time 20]
        [--repeats 2] [--from-run RUN.h5]

The scenario is run once; then its frames, series and tow records are written again into a
fresh run file under each configuration (the same numbers, frame by frame, with a flush
after each as a run does), and the file size and the time spent writing are reported (best
and worst of ``--repeats``). ``--from-run RUN.h5`` replays an existing run file instead of
running the scenario (e.g. a plant-regime run's frames of ~7 600 segments). Timing only the
writes keeps the physics, which costs far more and varies more, out of the comparison. Run
files use Fletcher-32 alone (:data:`dem.io.runfile.FILTERS`): see docs/cli.md (Run file) for
the figures and why compression was left off.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time

from plaiting.cli_help import Parser

CONFIGS = {
    "none": {},
    "fletcher32 (the run files')": {"fletcher32": True},
    "fletcher32 + shuffle + gzip 4": {"fletcher32": True, "shuffle": True,
                                      "compression": "gzip", "compression_opts": 4},
    "fletcher32 + shuffle + lzf": {"fletcher32": True, "shuffle": True, "compression": "lzf"},
}


def _replay(src: str, out: str) -> float:
    """Write ``src``'s frames into a new run file at ``out`` as a run would; seconds spent."""
    import h5py
    import numpy as np

    from dem.io.runfile import FRAME_STATS, RunFileWriter, read_frame

    with h5py.File(src, "r") as f:
        series = {k: f["series"][k][:] for k in f["series"]}
        tow = {k: f["tow"][k][:] for k in f["tow"]}
        frames = [read_frame(f, i) for i in range(f["frames/time_s"].shape[0])]
        stats = [{k: float(f["frames"][k][i]) for k in FRAME_STATS} for i in range(len(frames))]
        steps = f["frames/step"][:]
    t0 = time.perf_counter()
    w = RunFileWriter(out, scenario_toml="", seed=1, versions={}, geometry_attrs={}, walls=[],
                      tow_attrs={}, series_names=tuple(series))
    done = 0
    for i, fr in enumerate(frames):
        n_ids = int(fr["seg_id"].max()) + 1 if len(fr["seg_id"]) else 0
        w.write_frame(fr["time_s"], int(steps[i]), fr["seg_id"], fr["position_m"],
                      fr["angle_rad"], fr["velocity_m_per_s"], stats[i])
        w.write_tow(**{k: v[:n_ids] for k, v in tow.items()})
        upto = int(np.searchsorted(series["time_s"], fr["time_s"], side="right"))
        w.append_series({k: v[done:upto] for k, v in series.items()})
        done = upto
        w.flush()
    w.close("complete")
    return time.perf_counter() - t0


def measure(scenario: str, sim_time_s: float, repeats: int,
            from_run: str | None = None) -> list[dict]:
    from dem.io import runfile

    saved = dict(runfile.FILTERS)
    rows = []
    try:
        with tempfile.TemporaryDirectory() as d:
            src = from_run or os.path.join(d, "src.h5")
            if from_run is None:
                from plaiting.scenario import load
                from plaiting.sim.model import compile_model
                from plaiting.sim.run_loop import execute

                execute(compile_model(load(scenario, [f"run.sim_time_s={sim_time_s}",
                                                      "run.checkpoint_interval_s=0"])), src)
            for name, filters in CONFIGS.items():
                runfile.FILTERS.clear()
                runfile.FILTERS.update(filters)
                walls, size = [], 0
                for i in range(repeats):
                    out = os.path.join(d, f"r{i}.h5")
                    walls.append(_replay(src, out))
                    size = os.path.getsize(out)
                    os.remove(out)
                rows.append({"filters": name, "bytes": size, "wall_min_s": min(walls),
                             "wall_max_s": max(walls)})
    finally:
        runfile.FILTERS.clear()
        runfile.FILTERS.update(saved)
    return rows


def main() -> None:
    ap = Parser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="scenarios/scaled_box.toml")
    ap.add_argument("--sim-time", type=float, default=20.0)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--from-run", default=None,
                    help="replay this run file's frames instead of running the scenario")
    a = ap.parse_args()
    if a.from_run is not None:
        from dem.io.reader import RunFileError, open_run

        try:
            open_run(a.from_run).close()
        except RunFileError as exc:
            print(exc.line(), file=sys.stderr)
            sys.exit(2)
    rows = measure(a.scenario, a.sim_time, a.repeats, a.from_run)
    base = rows[0]
    print(f"{a.from_run}: its frames replayed" if a.from_run else
          f"{a.scenario}, {a.sim_time:g} s simulated", f"{a.repeats} repeats each", sep=", ")
    print("| filters | file size | vs none | time writing (min-max) |\n|---|---|---|---|")
    for r in rows:
        print(f"| {r['filters']} | {r['bytes'] / 1e6:.2f} MB | "
              f"{100 * r['bytes'] / base['bytes']:.0f} % | "
              f"{r['wall_min_s']:.2f}-{r['wall_max_s']:.2f} s |")


if __name__ == "__main__":
    main()
