"""The run loop: fixed steps, updaters between them, writers on triggers, guards throughout.

One outer step of ``dt``: the arm feeds (releases segments, drives the nozzle), the puller
shortens its rope and removes what reached the nip, the world advances ``substeps`` pymunk
steps, and the per-step scalars are buffered. Every ``frame_interval_s`` a frame is taken
(poses via pymunk.batch, contacts when asked for or for the overlap guard), the guards check
it, the run file gets the frame, the tow records and the buffered series, and is flushed.
Ctrl-C or SIGTERM ends the run cleanly: the file is closed as 'interrupted' under its final
name. A tripped guard closes it as 'failed', keeping every frame written. Before each frame
and checkpoint the free disk space is checked against what the write can take
(:mod:`dem.io.diskspace`): a full disk stops the run as 'failed' with every flushed frame whole
and its last checkpoint in place, and :class:`DiskFull` (exit 1) says to free space and
resume. A run holds its output's writer lock (:mod:`dem.io.lock`) from start to close.

"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import threading
import time
from dataclasses import dataclass, replace

import numpy as np

from dem.chain import joint_gaps
from dem.guards import GuardLimits, GuardState, Remedies, StabilityError
from dem.heap import frozen_heap, refreeze
from dem.io.diskspace import DiskFullError, ensure_free, is_disk_full
from dem.io.lock import writer_lock
from dem.io.runfile import RunFileWriter, WallPolyline
from dem.triggers import AfterPeriod, EveryInterval, EverySteps
from dem.wall_load import frame_wall_load
from dem.web import contact_overlap_fractions
from plaiting.geometry import WALL_PARTS
from plaiting.provenance import versions
from plaiting.runlog import RunMonitor
from plaiting.scenario import stored_text, to_toml
from plaiting.sim import checkpoint, state
from plaiting.sim.model import Model
from plaiting.sim.scene import Scene, build_scene, plastic_step, web_step

PULLER_CHECK_S = 0.1  # how often the puller looks at the outlet column before it starts


SERIES_NAMES = ("time_s", "n_segments", "arm_x_m", "kinetic_energy_J", "pull_force_N",
                "emitted_m", "pulled_m")  # the per-step columns of /series, in this order
REMEDIES = Remedies(  # what a tripped guard tells the user, in scenario keys
    solver="use a smaller solver.dt_s, more solver.substeps or more solver.iterations",
    escaped="make the walls thicker (jbox.wall_thickness_m) or the step shorter",
    overflow="the box overfilled: pull off faster (puller.speed_m_per_min), start pulling "
             "earlier (puller.start_outlet_height_m) or feed less (run.feed_time_s)",
)


class DiskFull(Exception):
    """The disk filled during a run (exit 1); the run file and checkpoint are whole."""

    def __init__(self, out_path: str, t_s: float, detail: str, resumable: bool) -> None:
        self.out_path, self.t_s, self.detail, self.resumable = out_path, t_s, detail, resumable
        super().__init__(self.line())

    def line(self) -> str:
        then = (f"free space, then continue with 'jbox resume {self.out_path}'"
                if self.resumable else "free space and run it again with --force (no "
                "checkpoint yet)")
        return (f"error: {self.detail} ({self.out_path}, t = {self.t_s:.2f} s): every frame "
                f"written so far is kept; {then}")


@dataclass
class RunResult:
    path: str
    status: str
    steps: int
    sim_time_s: float
    wall_s: float
    stop_reason: str = ""


def current_versions() -> dict:
    """The package versions a checkpoint depends on, as this installation has them."""
    return versions()


def _frame_stats(scene: Scene, snap: dict) -> tuple[dict, dict, tuple, tuple]:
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


def execute(
    model: Model,
    out_path: str,
    *,
    progress: bool = False,
    recorder=None,
    scene: Scene | None = None,
    guard_limits: GuardLimits | None = None,
    status_every_s: float = 30.0,
) -> RunResult:
    """Run ``model`` to ``out_path`` (written as ``out_path.partial`` until closed): the one
    entry point of a run (the CLI, sweeps, validation and benchmarks call it).

    ``scene``: a scene already built from ``model`` (benchmarks pre-fill one); default: built
    here. ``progress``: a progress bar on stderr; ``status_every_s``: wall seconds between
    status lines on the ``jbox`` logger (0: none).
    """
    with writer_lock(out_path):
        return _execute(model, out_path, progress=progress, recorder=recorder, scene=scene,
                        guard_limits=guard_limits, status_every_s=status_every_s)


def _execute(model, out_path, *, progress, recorder, scene, guard_limits, status_every_s
             ) -> RunResult:
    writer, scene, start_step, _ = open_run(model, out_path, scene)
    guards = GuardState(replace(guard_limits or GuardLimits(), remedies=REMEDIES))
    return _loop(scene, writer, guards, start_step, 0.0, progress=progress,
                 recorder=recorder, status_every_s=status_every_s)


def open_run(model: Model, out_path: str, scene: Scene | None = None):
    """The scene of a new run of ``model`` and its run file (``out_path.partial``, under the
    caller's writer lock): built empty, or from ``run.start_state`` (its run length then
    counted from the state's time). Returns ``(writer, scene, start_step, model)``."""
    start_step, run_attrs = 0, {}
    if scene is None and model.run.start_state:
        # a packed start: the state's scene with this model's definitions (plaiting.sim.state)
        path = state.resolve(model.run.start_state)
        scene, start_step, head = state.load_scene(path, model, versions())
        model = scene.model  # its run length counted from the state's time
        run_attrs = {"start_state": model.run.start_state, "start_time_s": head["time_s"],
                     "start_step": start_step, "start_state_sha256": state.file_sha256(path),
                     "start_state_seed": head["seed"]}
    scene = scene if scene is not None else build_scene(model)
    chain = model.chain
    walls = [WallPolyline(p, i, scene.walls_face[p]) for i, p in enumerate(WALL_PARTS)
             if p in scene.walls_face]
    checkpoint.remove(out_path)  # a stale checkpoint of an earlier run of this name
    _room_to_start(out_path, False)
    writer = RunFileWriter(
        out_path,
        scenario_toml=to_toml(model.scenario),
        seed=model.run.seed,
        versions=versions(),
        geometry_attrs=model.geometry.attrs() if model.geometry else {},
        walls=walls,
        tow_attrs={
            "segment_length_m": chain.segment_length_m,
            "thickness_m": 2 * chain.radius_m,
            "segment_mass_kg": chain.segment_mass_kg,
            "linear_density_kg_per_m": chain.linear_density_kg_per_m,
            "bending_stiffness": chain.bending_stiffness_N_m2,
            "tow_model": model.tow_model,
            "crimp_stiffness_N_m_per_rad": model.crimp_stiffness_N_m_per_rad,
            **_web_attrs(model),
        },
        with_contacts=model.run.contacts,
        with_thickness=model.web is not None,
        series_names=SERIES_NAMES,
        # resumed equals unbroken only at the same interval (see plaiting.sim.checkpoint)
        run_attrs={"checkpoint_interval_s": model.run.checkpoint_interval_s,
                   **run_attrs},
    )
    return writer, scene, start_step, model


def _web_attrs(model: Model) -> dict:
    """/tow attrs of a compressible web (none for rigid capsules, whose files are as
    before): its law's parameters; thickness_m is then the loose thickness."""
    w = model.web
    if w is None:
        return {}
    return {"web": "compressible", "web_min_thickness_m": w.min_thickness_m,
            "web_p0_Pa": w.p0_Pa, "web_set_kept": w.set_kept,
            "web_smoothing_s": w.smoothing_s, "web_update_interval_s": w.interval_s}


def resume(out_path: str, *, progress: bool = False, status_every_s: float = 30.0
           ) -> RunResult:
    """Continue the run of ``out_path`` from its last checkpoint (``out_path.ckpt``).

    The run file (final name if it was interrupted, ``.partial`` if it was killed) is cut
    back to the checkpoint and the loop goes on from there to the scenario's end.
    """
    with writer_lock(out_path):
        return _resume(out_path, progress=progress, status_every_s=status_every_s)


def _resume(out_path: str, *, progress: bool, status_every_s: float) -> RunResult:
    ck = checkpoint.load(out_path)
    if os.path.exists(out_path) and not os.path.exists(out_path + ".partial"):
        os.replace(out_path, out_path + ".partial")  # write under the temporary name again
    _room_to_start(out_path, True)
    writer = RunFileWriter.reopen(out_path, ck.counts)
    return _loop(ck.scene, writer, ck.guards, ck.step, ck.wall_s, progress=progress,
                 recorder=None, status_every_s=status_every_s)


@dataclass
class _LoopState:
    """What the stages of one run share: the scene (replaced by its restored copy at each
    checkpoint), the writer, the guards, the buffered series and the triggers."""

    scene: Scene
    writer: RunFileWriter
    guards: GuardState
    series: dict
    recorder: object
    n_steps: int
    dt: float
    e_seg: float  # J: the kinetic energy one new segment may bring (energy guard budget)
    puller_due: EverySteps
    level_due: AfterPeriod | None  # the level controller's sampling
    tilt_due: AfterPeriod | None  # the tilt controller's sampling
    frame_due: EveryInterval
    ckpt_due: EveryInterval | None
    wall_before_s: float
    t_wall0: float


def _feed(lp: _LoopState, step: int, t: float) -> None:
    """Feed: the arm releases segments and drives the nozzle; it stops after the feed time."""
    feeder, model = lp.scene.feeder, lp.scene.model
    if feeder is None:
        return
    if step >= model.feed_steps and not feeder.stopped:
        feeder.stop()
    feeder.update(t, lp.dt)


def _control(lp: _LoopState, step: int, t: float) -> None:
    """Control: before pull-off the puller looks at the outlet column (every
    ``PULLER_CHECK_S``); once pulling, the level and tilt controllers trim the nip speed."""
    scene = lp.scene
    puller = scene.puller
    if puller is None:
        return
    if puller.started_at is None and lp.puller_due(step):
        puller.maybe_start(t, scene.world.snapshot())
    if puller.started_at is not None:
        _trim_nip(scene, t, lp.level_due is not None and lp.level_due(step),
                  lp.tilt_due is not None and lp.tilt_due(step))


def _pull(lp: _LoopState, t: float) -> None:
    """Pull: the puller shortens its rope and removes what reached the nip (its pull time
    recorded); it waits while the segment in the feed nozzle is its next one."""
    scene = lp.scene
    puller, feeder = scene.puller, scene.feeder
    if puller is None:
        return
    puller.blocked_by = feeder.current if feeder is not None else None
    for k in puller.update(t, lp.dt):
        scene.record.pulled_time_s[k] = t


def _step(lp: _LoopState, step: int) -> int:
    """Step: the world advances one outer step (its substeps), then the plastic hinges
    yield and the compressible web takes its load; returns the new step index."""
    lp.scene.world.step()
    step += 1
    if lp.scene.hinges is not None:
        plastic_step(lp.scene, step * lp.dt, lp.dt)
    if lp.scene.web is not None:
        web_step(lp.scene, step)
    return step


def _energy(lp: _LoopState) -> tuple[float, int]:
    """Energy: the kinetic energy of the tow (J) and its number of segments."""
    chain = lp.scene.model.chain
    sv2, sw2 = lp.scene.world.velocities_sum_sq()
    ke = 0.5 * chain.segment_mass_kg * sv2 + 0.5 * chain.segment_moment_kg_m2 * sw2
    return ke, lp.scene.world.n_segments()


def _guards(lp: _LoopState, step: int, ke: float, n_seg: int) -> None:
    """Guards: the step's energy against what the segments in the world can bring."""
    lp.guards.check_step(step, ke, n_seg * lp.e_seg + 1e-12)


def _series(lp: _LoopState, step: int, ke: float, n_seg: int) -> None:
    """Series: buffer the step's scalars (the columns of ``SERIES_NAMES``)."""
    scene, series = lp.scene, lp.series
    model = scene.model
    feeder, puller = scene.feeder, scene.puller
    ell = model.chain.segment_length_m
    t = step * lp.dt
    series["time_s"].append(t)
    series["n_segments"].append(n_seg)
    series["arm_x_m"].append(model.arm.x(t) if model.arm else math.nan)
    series["kinetic_energy_J"].append(ke)
    series["pull_force_N"].append(puller.force_N() if puller else 0.0)
    series["emitted_m"].append(feeder.released * ell if feeder else 0.0)
    series["pulled_m"].append(len(puller.pulled) * ell if puller else 0.0)


def _frames(lp: _LoopState, step: int) -> bool:
    """Frames: on the frame trigger, write a frame (with the tow records and the buffered
    series) and let the guards check it; returns whether a frame was written."""
    if not lp.frame_due(step):
        return False
    _write_frame(lp.scene, lp.writer, lp.guards, lp.series, step, lp.recorder)
    return True


def _checkpoints(lp: _LoopState, step: int) -> None:
    """Checkpoints: on a frame step that is also a checkpoint step (never the last), save
    one and go on from the restored copy, so resumed and unbroken runs agree."""
    if lp.ckpt_due is None or not lp.ckpt_due(step) or step >= lp.n_steps:
        return
    wall = lp.wall_before_s + time.perf_counter() - lp.t_wall0
    ck = checkpoint.save(lp.writer.path, checkpoint.Checkpoint(
        lp.scene, step, lp.guards, wall, lp.writer.counts()), lp.writer.f.attrs,
        run_file=lp.writer.f)
    lp.scene, lp.guards = ck.scene, ck.guards
    refreeze()  # the old scene's objects freed, the restored copy's out of the collector's walk
    if lp.scene.model.run.keep_states:
        _keep_state(lp.writer, step * lp.dt)


def states_dir(run_path: str) -> str:
    """Where a run with ``run.keep_states`` keeps its states: ``RUN.h5.states/``."""
    return run_path + ".states"


def _keep_state(writer: RunFileWriter, t_s: float) -> None:
    """The checkpoint just written (at ``t_s``), kept as a packed state: the very bytes the
    run goes on from, so a run started from it continues as this one does."""
    _, blob = checkpoint.read_header(writer.path)
    folder = states_dir(writer.path)
    os.makedirs(folder, exist_ok=True)
    attrs = writer.f.attrs
    text = stored_text(attrs)
    vers = json.loads(attrs.get("versions", "{}"))
    ensure_free(folder, len(blob), "a kept state")
    state.write(os.path.join(folder, f"t{t_s:010.3f}{state.SUFFIX}"), blob, text,
                made_by=f"{vers.get('command', 'jbox run')} (kept at t = {t_s:g} s)",
                versions=vers)


def _segment_energy_J(model: Model) -> float:
    """The most energy one new segment brings (J): it leaves the nozzle at the highest arm
    and puller speed, and its crimp spring releases from straight."""
    chain = model.chain
    v_src = model.max_speed_m_per_s + 3 * model.jitter_m_per_s
    v_src2 = v_src**2 + (max(model.puller.speed_m_per_s, model.puller.max_speed_m_per_s)**2
                         if model.puller else 0.0)
    # each segment leaves the nozzle straight: its crimp spring then releases up to this much
    rest_max = float(np.max(np.abs(model.crimp.rest_angles(np.arange(1, 64))))) \
        if model.crimp else 0.0
    k_max = model.crimp.max_stiffness_N_m_per_rad() if hasattr(
        model.crimp, "max_stiffness_N_m_per_rad") else chain.joint_stiffness_N_m_per_rad
    return 0.5 * chain.segment_mass_kg * v_src2 + 0.5 * k_max * rest_max**2


def make_loop_state(scene: Scene, writer: RunFileWriter, guards: GuardState, start_step: int,
                    wall_before_s: float, recorder=None) -> _LoopState:
    """The loop's shared state for stepping ``scene`` from ``start_step`` (its triggers start
    after that step, so a resumed or forked run fires where the unbroken one does)."""
    model = scene.model
    dt = model.solver.dt_s
    n_steps = model.n_steps
    return _LoopState(
        scene, writer, guards, {k: [] for k in SERIES_NAMES}, recorder, n_steps, dt,
        _segment_energy_J(model),
        puller_due=EverySteps(max(1, int(round(PULLER_CHECK_S / dt)))),
        # a resumed controller waits from its last reading, as the unbroken one does
        level_due=(AfterPeriod(scene.level.sample_period_s, dt, scene.level.next_sample_s)
                   if scene.level is not None else None),
        tilt_due=(AfterPeriod(scene.controller.sample_period_s, dt,
                              scene.controller.next_sample_s)
                  if scene.controller is not None else None),
        frame_due=EveryInterval(model.run.frame_interval_s, dt, n_steps, start_step),
        ckpt_due=(EveryInterval(model.run.checkpoint_interval_s, dt, -1, start_step)
                  if model.run.checkpoint_interval_s > 0 else None),
        wall_before_s=wall_before_s, t_wall0=time.perf_counter())


def advance(lp: _LoopState, step: int, monitor=None) -> int:
    """One outer step from ``step``: the stages feed, control, pull, step, energy, guards,
    series, frames, checkpoints. Returns the new step index."""
    t = step * lp.dt
    _feed(lp, step, t)
    _control(lp, step, t)
    _pull(lp, t)
    step = _step(lp, step)
    ke, n_seg = _energy(lp)
    _guards(lp, step, ke, n_seg)
    _series(lp, step, ke, n_seg)
    if _frames(lp, step):
        _checkpoints(lp, step)
        if monitor is not None:
            monitor.update(step, n_seg, lp.guards.summary())
    elif monitor is not None and monitor.due(step):  # status lines follow wall time
        monitor.update(step, n_seg, lp.guards.summary())
    return step


def write_last_frame(lp: _LoopState, step: int) -> None:
    """The frame a stopped run ends with (not judged by the guards)."""
    _write_frame(lp.scene, lp.writer, lp.guards, lp.series, step, lp.recorder, check=False)


def close_run(lp: _LoopState, step: int, status: str, reason: str, disk_full=None) -> float:
    """Write what a run's end writes (buffered series, tow records, controller tables,
    guards, wall time, steps) and close the file as ``status``; returns the wall time (s).
    With ``disk_full`` the file keeps only what was flushed."""
    writer = lp.writer
    wall = lp.wall_before_s + time.perf_counter() - lp.t_wall0
    if disk_full is not None:
        # keep to what was flushed (a frame's worth of steps since is dropped: resume redoes
        # them); a write that failed half-way (the space check beaten by another writer)
        # is cut back to the last flush, which needs no new space
        if not isinstance(disk_full, DiskFullError):
            with contextlib.suppress(Exception):
                writer.cut(writer.flushed)
        writer.f.attrs["wall_s"] = wall
    else:
        if lp.series["time_s"]:
            writer.append_series(lp.series)
        writer.write_tow(**_tow_arrays(lp.scene))
        if lp.scene.controller is not None:
            writer.write_table("controller", lp.scene.controller.log)
        if lp.scene.level is not None:
            writer.write_table("level_control", lp.scene.level.log)
            writer.f["level_control"].attrs.update(lp.scene.level.attrs())
        writer.f.attrs["guards"] = json.dumps(lp.guards.summary())
        writer.f.attrs["wall_s"] = wall
        writer.f.attrs["steps"] = step
    try:
        writer.close(status, reason)
    except OSError as exc:
        if disk_full is None or not is_disk_full(exc):
            raise
    return wall


def _loop(scene: Scene, writer: RunFileWriter, guards: GuardState, start_step: int,
          wall_before_s: float, *, progress: bool, recorder, status_every_s: float = 30.0
          ) -> RunResult:
    """Steps ``start_step`` .. n_steps of ``scene``'s model, writing to ``writer``
    (:func:`advance` per step, :func:`close_run` at the end)."""
    dt = scene.model.solver.dt_s
    out_path = writer.path
    lp = make_loop_state(scene, writer, guards, start_step, wall_before_s, recorder)
    n_steps = lp.n_steps
    status, reason = "complete", ""
    disk_full = None
    step = start_step
    monitor = RunMonitor(n_steps, dt, start_step, bar=progress, status_every_s=status_every_s,
                         guard_limits=guards.limits)
    # Ctrl-C / SIGTERM set a flag; the loop stops at the next step boundary, so the state
    # written last is whole (no half-done release or removal)
    stop = {"signal": None}

    def _on_signal(signum, frame):
        stop["signal"] = signum

    old = {}
    if threading.current_thread() is threading.main_thread():  # signals only there
        old = {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with frozen_heap():  # the scene's objects out of the cyclic collector's walk
            while step < n_steps:
                if stop["signal"] is not None:
                    raise KeyboardInterrupt
                step = advance(lp, step, monitor)
    except KeyboardInterrupt:
        status, reason = "interrupted", f"interrupted at step {step}"
        try:
            _write_frame(lp.scene, writer, lp.guards, lp.series, step, recorder, check=False)
        except OSError as exc:
            if not is_disk_full(exc):
                raise
            disk_full = exc  # the interrupt stands; the frames flushed before it are kept
    except StabilityError as exc:
        status, reason = "failed", exc.line()
        raise
    except OSError as exc:
        if not is_disk_full(exc):
            raise
        status, reason, disk_full = "failed", f"disk full at step {step}", exc
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
        monitor.close()
        if recorder is not None:
            recorder.close()
        wall = close_run(lp, step, status, reason, disk_full)
        if status == "complete":
            checkpoint.remove(out_path)
    if disk_full is not None:
        raise DiskFull(out_path, writer.flushed_time_s, disk_full.strerror or str(disk_full),
                       os.path.exists(checkpoint.ckpt_path(out_path)))
    return RunResult(out_path, status, step, step * dt, wall, reason)


def _room_to_start(out_path: str, resumable: bool) -> None:
    """DiskFull before a file is made or reopened: HDF5 cannot recover from running out."""
    try:
        ensure_free(os.path.dirname(os.path.abspath(out_path)), 0, "starting the run file")
    except DiskFullError as exc:
        raise DiskFull(out_path, 0.0, exc.strerror, resumable) from None


def _tow_arrays(scene: Scene) -> dict:
    """The per-segment records for every id in the world: the segment still in the feed
    nozzle is in the frames too (laid_time_s NaN: not laid yet)."""
    c = scene.model.chain
    n = len(scene.record.laid_time_s)
    feeder = scene.feeder
    if feeder is not None and feeder.current is not None:
        n = max(n, feeder.current + 1)
    return scene.record.arrays(c.segment_length_m, scene.model.crimp, n, scene.hinges)


def _write_frame(scene: Scene, writer: RunFileWriter, guards: GuardState, series: dict,
                 step: int, recorder, check: bool = True) -> None:
    m = scene.model
    snap = scene.world.snapshot()
    stats, con, escaped, overlap = _frame_stats(scene, snap)
    ell = m.chain.segment_length_m
    t = step * m.solver.dt_s
    contacts = None
    if m.run.contacts:
        contacts = {k: con[k] for k in ("a", "b", "point_m", "normal", "force_N")}
    tow = _tow_arrays(scene)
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


def _trim_nip(scene: Scene, time_s: float, level_due: bool, tilt_due: bool) -> None:
    """The sensors over the outlet bed set the nip speed: the level controller its base
    (U x its ratio; the scenario's V without one), the tilt controller a ratio on top.
    ``level_due``, ``tilt_due``: whether each samples now (their triggers fired)."""
    level, tilt = scene.level, scene.controller
    if not (level_due or tilt_due):
        return
    bed = _bed_reading(scene)
    if level_due:
        level.sample(time_s, bed["height_m"])
    if tilt_due:
        tilt.sample(time_s, bed["deg"])
    base = level.speed_m_per_s if level is not None else scene.model.puller.speed_m_per_s
    scene.puller.speed = base * (tilt.law.ratio if tilt is not None else 1.0)


def _bed_reading(scene: Scene) -> dict:
    """The true outlet bed now, as a sensor over it sees it: ``deg`` (tilt, NaN without a
    bed) and ``height_m`` (surface height at the duct centre)."""
    from plaiting.analysis.bed_tilt import bed_tilt_frame
    from plaiting.analysis.common import TowShape

    snap = scene.world.snapshot()
    c = scene.model.chain
    tow = TowShape(c.segment_length_m, 2 * c.radius_m, c.segment_mass_kg)
    return bed_tilt_frame(snap["position_m"], snap["angle_rad"], scene.model.geometry, tow)


def load_model(scenario: str | os.PathLike, set=None, *, seed: int | None = None,  # noqa: A002
               sim_time_s: float | None = None):
    """Load, override, validate and compile a J-box scenario; returns the Model.

    The one loader of a run: ``jbox run``, ``plaiting.run`` and ``plaiting.Simulation`` refuse
    the same things (a scenario without [tow] or [emitter], a validation case's section a run
    would ignore, a start state of another box or tow) with the same one-line InputError."""
    from plaiting.errors import InputError
    from plaiting.scenario import load, overrides_from
    from plaiting.sim.model import compile_model

    ov = overrides_from(set)
    if seed is not None:
        ov.append(f"run.seed={int(seed)}")
    if sim_time_s is not None:
        ov.append(f"run.sim_time_s={float(sim_time_s)!r}")
    scn = load(scenario, ov)
    if scn.tow is None or scn.emitter is None:
        raise InputError("a run needs [tow] and [emitter] sections", str(scenario),
                         "add them, or use 'jbox validate' for validation scenes")
    unused = sorted(scn.model_extra or {})  # a validation case's table: a run ignores it
    if unused:
        used = [k for k in type(scn).model_fields if getattr(scn, k) is not None]
        raise InputError(f"section [{unused[0]}] is not used by a J-box run", str(scenario),
                         f"remove it (a run uses {', '.join(used)})")
    model = compile_model(scn)
    state.check_start(model, versions())
    return model


def run_file(scenario: str | os.PathLike, out: str | os.PathLike, set=None, *,  # noqa: A002
             seed: int | None = None, sim_time_s: float | None = None, force: bool = False,
             progress: bool = False) -> RunResult:
    """Run ``scenario`` to the run file ``out``; returns a :class:`plaiting.sim.run_loop.RunResult`
    (path, status, steps, sim_time_s, wall_s, stop_reason).

    ``set``: overrides, ``{"section.key": value}``; ``seed``, ``sim_time_s``: shorthands for
    ``run.seed`` and ``run.sim_time_s``; ``force``: overwrite ``out``; ``progress``: a bar.
    """
    from plaiting.errors import InputError
    from plaiting.outputs import check_new_output

    model = load_model(scenario, set, seed=seed, sim_time_s=sim_time_s)
    out = os.fspath(out)
    # what --force never overrides: an input, a directory, a device, FIFO or socket
    check_new_output(out, [scenario], force=True, flag="out", run_file=True)
    from plaiting.sim.run_size import check_fits

    check_fits(model, out, f"out {out}")
    if os.path.exists(out) and not force:
        raise InputError("output exists", out, "choose another name or pass force=True")
    if os.path.exists(out + ".partial"):
        os.remove(out + ".partial")  # a stale partial of an earlier, killed run
    return execute(model, out, progress=progress)


__all__ = ["RunResult", "execute", "resume", "load_model", "run_file"]
