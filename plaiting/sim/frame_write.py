"""What a run writes at a frame: poses, solver health, contacts, tow records, series.

:func:`write_frame` takes the world's snapshot, measures the solver's health on it (the widest
joint gap, the contact overlaps against each pair's thickness now, segments escaped through a
wall or spilled over the top), checks that the disk can take the write, writes the frame, the
per-segment tow records and the buffered series to the run file and flushes it, logs the frame
to a live recording, and, unless told not to, lets the guards judge it. What is flushed at a
frame is whole on disk whatever stops the run after it.
"""

from __future__ import annotations

import json
import os

import numpy as np

from dem.chain import joint_gaps
from dem.guards import GuardState
from dem.io.diskspace import ensure_free
from dem.io.runfile import RunFileWriter
from dem.wall_load import frame_wall_load
from dem.web import contact_overlap_fractions
from plaiting.sim.scene import Scene


def frame_stats(scene: Scene, snap: dict) -> tuple[dict, dict, tuple, tuple]:
    """Solver health of one frame and the contacts; returns (stats, contacts, (escaped,
    overflowed), (max, p99) overlap over the thickness of each contact's pair now)."""
    m = scene.model
    w = scene.world
    ell = m.chain.segment_length_m
    gaps = joint_gaps(snap["seg_id"], snap["position_m"], snap["angle_rad"], ell)
    con = w.contacts()
    depth = np.maximum(con["depth_m"], 0.0)
    escaped = overflow = 0
    if m.geometry is not None and len(snap["seg_id"]):
        through, spilled = m.geometry.outside_kinds(snap["position_m"])
        overflow = int(np.count_nonzero(spilled))
        escaped = int(np.count_nonzero(through))
    stats = {
        "joint_gap_max_m": float(gaps.max()) if gaps.size else 0.0,
        "overlap_p99_m": float(np.quantile(depth, 0.99)) if depth.size else 0.0,
        "overlap_max_m": float(depth.max()) if depth.size else 0.0,
        "n_contacts": float(depth.size),
    }
    thick = 2 * m.chain.radius_m
    fractions = (stats["overlap_max_m"] / thick, stats["overlap_p99_m"] / thick)
    if scene.web is not None and depth.size:  # judged against each pair's thickness now
        frac = contact_overlap_fractions(depth, con["a"], con["b"], scene.web.thickness_of)
        fractions = (float(frac.max()), float(np.quantile(frac, 0.99)))
    return stats, con, (escaped, overflow), fractions


def tow_arrays(scene: Scene) -> dict:
    """The per-segment records for every id in the world: the segment still in the feed
    nozzle is in the frames too (laid_time_s NaN: not laid yet)."""
    c = scene.model.chain
    n = len(scene.record.laid_time_s)
    feeder = scene.feeder
    if feeder is not None and feeder.current is not None:
        n = max(n, feeder.current + 1)
    return scene.record.arrays(c.segment_length_m, scene.model.crimp, n, scene.hinges)


def write_frame(scene: Scene, writer: RunFileWriter, guards: GuardState, series: dict,
                 step: int, recorder, check: bool = True) -> None:
    m = scene.model
    snap = scene.world.snapshot()
    stats, con, escaped, overlap = frame_stats(scene, snap)
    ell = m.chain.segment_length_m
    t = step * m.solver.dt_s
    contacts = None
    if m.run.contacts:
        contacts = {k: con[k] for k in ("a", "b", "point_m", "normal", "force_N")}
    tow = tow_arrays(scene)
    ensure_free(os.path.dirname(os.path.abspath(writer.tmp_path)), writer.bytes_bound(
        len(snap["seg_id"]), len(series["time_s"]), len(tow["laid_time_s"]),
        len(contacts["a"]) if contacts else 0), "the next frame")
    load = None
    if "wall_load_N" in writer.frames:
        load = frame_wall_load(con, writer.frames["wall_load_N"].shape[1])
    writer.write_frame(t, step, snap["seg_id"], snap["position_m"], snap["angle_rad"],
                       snap["velocity_m_per_s"], stats, contacts,
                       thickness_m=scene.web.thickness_of(snap["seg_id"])
                       if scene.web is not None else None, wall_load_N=load)
    writer.write_tow(**tow)
    writer.append_series(series)
    writer.f.attrs["guards"] = json.dumps(guards.summary())
    writer.flush()
    if recorder is not None:
        recorder.log_frame(t, step, snap, scene, series=series, stats=stats)
    for v in series.values():
        v.clear()
    if not check:
        return
    guards.check_frame(step, stats["joint_gap_max_m"] / ell, overlap[0], overlap[1],
                       escaped[0], overflow=escaped[1])


__all__ = ["frame_stats", "tow_arrays", "write_frame"]
