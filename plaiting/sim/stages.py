"""The stages of one outer step of a run, and the state they share.

One outer step of ``dt`` (:func:`advance`): the arm feeds (releases segments, drives the
nozzle), the controllers read the outlet bed and trim the nip speed, the puller shortens its
rope and removes what reached the nip, the world advances ``substeps`` pymunk steps (then the
plastic hinges yield and a compressible web takes its load), the step's energy is judged by
the guards and its scalars are buffered. On the frame trigger a frame is written
(:mod:`plaiting.sim.frame_write`); on a frame step that is also a checkpoint step, a
checkpoint is saved and the loop goes on from its restored copy, so a resumed run and an
unbroken one take the same steps.

:class:`LoopState` holds what the stages share (the scene, the writer, the guards, the
buffered series, the triggers); :func:`make_loop_state` builds it so that a resumed or forked
run fires its triggers where the unbroken one does. The run's opening and closing, signals
and errors are :mod:`plaiting.sim.run_loop`'s; :class:`plaiting.sim.simulation.Simulation`
drives the same stages one step at a time.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from dem.guards import GuardState
from dem.heap import refreeze
from dem.io.diskspace import ensure_free
from dem.io.runfile import RunFileWriter
from dem.triggers import AfterPeriod, EveryInterval, EverySteps
from plaiting.scenario_stored import stored_text
from plaiting.sim import checkpoint, state
from plaiting.sim.frame_write import write_frame
from plaiting.sim.model import Model
from plaiting.sim.scene import Scene, plastic_step, web_step

PULLER_CHECK_S = 0.1  # how often the puller looks at the outlet column before it starts


SERIES_NAMES = ("time_s", "n_segments", "arm_x_m", "kinetic_energy_J", "pull_force_N",
                "emitted_m", "pulled_m")  # the per-step columns of /series, in this order


@dataclass
class LoopState:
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


def _feed(lp: LoopState, step: int, t: float) -> None:
    """Feed: the arm releases segments and drives the nozzle; it stops after the feed time."""
    feeder, model = lp.scene.feeder, lp.scene.model
    if feeder is None:
        return
    if step >= model.feed_steps and not feeder.stopped:
        feeder.stop()
    feeder.update(t, lp.dt)


def _control(lp: LoopState, step: int, t: float) -> None:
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


def _pull(lp: LoopState, t: float) -> None:
    """Pull: the puller shortens its rope and removes what reached the nip (its pull time
    recorded); it waits while the segment in the feed nozzle is its next one."""
    scene = lp.scene
    puller, feeder = scene.puller, scene.feeder
    if puller is None:
        return
    puller.blocked_by = feeder.current if feeder is not None else None
    for k in puller.update(t, lp.dt):
        scene.record.pulled_time_s[k] = t


def _step(lp: LoopState, step: int) -> int:
    """Step: the world advances one outer step (its substeps), then the plastic hinges
    yield and the compressible web takes its load; returns the new step index."""
    lp.scene.world.step()
    step += 1
    if lp.scene.hinges is not None:
        plastic_step(lp.scene, step * lp.dt, lp.dt)
    if lp.scene.web is not None:
        web_step(lp.scene, step)
    return step


def _energy(lp: LoopState) -> tuple[float, int]:
    """Energy: the kinetic energy of the tow (J) and its number of segments."""
    chain = lp.scene.model.chain
    sv2, sw2 = lp.scene.world.velocities_sum_sq()
    ke = 0.5 * chain.segment_mass_kg * sv2 + 0.5 * chain.segment_moment_kg_m2 * sw2
    return ke, lp.scene.world.n_segments()


def _guards(lp: LoopState, step: int, ke: float, n_seg: int) -> None:
    """Guards: the step's energy against what the segments in the world can bring."""
    lp.guards.check_step(step, ke, n_seg * lp.e_seg + 1e-12)


def _series(lp: LoopState, step: int, ke: float, n_seg: int) -> None:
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


def _frames(lp: LoopState, step: int) -> bool:
    """Frames: on the frame trigger, write a frame (with the tow records and the buffered
    series) and let the guards check it; returns whether a frame was written."""
    if not lp.frame_due(step):
        return False
    write_frame(lp.scene, lp.writer, lp.guards, lp.series, step, lp.recorder)
    return True


def _checkpoints(lp: LoopState, step: int) -> None:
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
                    wall_before_s: float, recorder=None) -> LoopState:
    """The loop's shared state for stepping ``scene`` from ``start_step`` (its triggers start
    after that step, so a resumed or forked run fires where the unbroken one does)."""
    model = scene.model
    dt = model.solver.dt_s
    n_steps = model.n_steps
    return LoopState(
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


def advance(lp: LoopState, step: int, monitor=None) -> int:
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


def write_last_frame(lp: LoopState, step: int) -> None:
    """The frame a stopped run ends with (not judged by the guards)."""
    write_frame(lp.scene, lp.writer, lp.guards, lp.series, step, lp.recorder, check=False)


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


__all__ = ["LoopState", "SERIES_NAMES", "advance", "make_loop_state", "states_dir",
           "write_last_frame"]
