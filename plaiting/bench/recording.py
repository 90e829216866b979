"""What a recording costs: recorder time per frame and file size per frame, for N segments.

A synthetic tow of N segments folded into layers (a few ids removed, laid times spread over
the run) is logged frame after frame through :class:`plaiting.recording.recorder.Recorder`, with the
bed/tilt/nip/feed overlays and the per-frame solver stats, then the file is closed; per-step
series are sent in bulk alongside. Prints, per N: milliseconds per frame (log_frame only, and
including close), bytes per frame, and bytes per simulated minute at a given frame interval.

    python -m plaiting.bench.recording [N ...] [--frames F] [--frame-interval-s DT]
"""

from __future__ import annotations

import os
import tempfile
import time

import numpy as np

from plaiting.cli_help import Parser
from plaiting.recording.recorder import Recorder

L = 0.01
T = 0.003


def _tow(n: int, f: int, rng: np.random.Generator):
    """A folded tow of n segments (layers of 20), jittered per frame f; ids 5 and n//2 gone."""
    i = np.arange(n)
    layer, k = np.divmod(i, 20)
    x = np.where(layer % 2 == 0, k, 19 - k) * L * 0.98 - 0.1
    y = 0.2 + layer * T
    ang = np.where(layer % 2 == 0, 0.0, np.pi) + 0.05 * np.sin(i + f)
    pos = np.c_[x, y] + rng.normal(0, 1e-4, (n, 2))
    keep = (i != 5) & (i != n // 2)
    return i[keep], pos[keep], ang[keep]


def bench(n: int, frames: int = 200, frame_interval_s: float = 0.05, steps_per_frame: int = 50):
    """Record ``frames`` frames of ``n`` segments; returns a dict of the measured figures."""
    rng = np.random.default_rng(0)
    walls = {"outer": np.c_[np.linspace(-0.2, 0.2, 64), -np.ones(64) * 0.2]}
    geometry = {"width_m": 0.1, "inner_radius_m": 0.1, "inlet_height_m": 0.5}
    laid = np.linspace(0.0, frames * frame_interval_s, n)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "bench.rrd")
        rec = Recorder(
            path,
            geometry,
            walls,
            L,
            T,
            laid_time_span_s=frames * frame_interval_s,
            layer_period_s=1.0,
        )
        data = [_tow(n, f, rng) for f in range(min(frames, 8))]
        bed = np.c_[np.linspace(0.1, 0.2, 24), 0.05 + 0.01 * np.linspace(0, 1, 24)]
        extras = {
            "arm_x_m": -0.15,
            "feed_point": (-0.15, 0.45),
            "nip_point": (0.15, 0.45),
            "bed_points": bed,
            "tilt_line": bed[[0, -1]],
            "gap_segments": [np.c_[np.linspace(0, 0.05, 10), np.linspace(-0.1, -0.09, 10)]],
        }
        t_frames = 0.0
        t_series = 0.0
        for f in range(frames):
            ids, pos, ang = data[f % len(data)]
            t0 = time.perf_counter()
            rec.log_frame(
                f * frame_interval_s,
                f * steps_per_frame,
                ids,
                pos,
                ang,
                laid,
                extras,
                {"joint_gap_max_m": 1e-5, "overlap_max_m": 2e-5},
            )
            t1 = time.perf_counter()
            t = (f * steps_per_frame + np.arange(steps_per_frame)) * (
                frame_interval_s / steps_per_frame
            )
            rec.log_series(
                {
                    "time_s": t,
                    "step": f * steps_per_frame + np.arange(steps_per_frame),
                    "kinetic_energy_J": np.sin(t),
                    "pull_force_N": np.cos(t),
                    "n_segments": np.full(steps_per_frame, n),
                }
            )
            t_frames += t1 - t0
            t_series += time.perf_counter() - t1
        t0 = time.perf_counter()
        rec.close()
        t_close = time.perf_counter() - t0
        size = os.path.getsize(path)
    per_frame = size / frames
    return {
        "n_segments": n,
        "frames": frames,
        "ms_per_frame": 1e3 * t_frames / frames,
        "ms_per_frame_series": 1e3 * t_series / frames,
        "ms_per_frame_all": 1e3 * (t_frames + t_series + t_close) / frames,
        "bytes_per_frame": per_frame,
        "mb_per_sim_minute": per_frame * (60.0 / frame_interval_s) / 1e6,
    }


def main(argv=None) -> None:
    p = Parser(description=__doc__.splitlines()[0])
    p.add_argument("n", nargs="*", type=int, default=[500, 2000, 8000])
    p.add_argument("--frames", type=int, default=200)
    p.add_argument("--frame-interval-s", type=float, default=0.05)
    a = p.parse_args(argv)
    print(
        f"{'N':>7} {'ms/frame':>9} {'series ms':>9} {'all ms':>8} {'kB/frame':>9} "
        f"{'MB/sim-min':>10}  (frame every {a.frame_interval_s} s, {a.frames} frames)"
    )
    for n in a.n:
        r = bench(n, a.frames, a.frame_interval_s)
        print(
            f"{n:>7} {r['ms_per_frame']:>9.3f} {r['ms_per_frame_series']:>9.3f} "
            f"{r['ms_per_frame_all']:>8.3f} {r['bytes_per_frame'] / 1e3:>9.1f} "
            f"{r['mb_per_sim_minute']:>10.1f}"
        )


if __name__ == "__main__":
    main()
