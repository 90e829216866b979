"""A run from start to close: its file opened, its steps driven, its end written whatever ends it.

:func:`execute` opens a run (built empty or from ``run.start_state``) and steps it to the
scenario's end by the stages of :mod:`plaiting.sim.stages` (feed, control, pull, step,
energy, guards, series, frames, checkpoints); :func:`resume` goes on from a run's last
checkpoint. Ctrl-C or SIGTERM ends the run cleanly at the next step boundary: the file is
closed as 'interrupted' under its final name. A tripped guard closes it as 'failed', keeping
every frame written. Before each frame and checkpoint the free disk space is checked against
what the write can take (:mod:`dem.io.diskspace`): a full disk stops the run as 'failed' with
every flushed frame whole and its last checkpoint in place, and :class:`DiskFull` (exit 1)
says to free space and resume. A run holds its output's writer lock (:mod:`dem.io.lock`)
from start to close. :func:`load_model` is the one loader of a run's scenario.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import threading
import time
from dataclasses import dataclass, replace

from dem.guards import GuardLimits, GuardState, Remedies, StabilityError
from dem.heap import frozen_heap
from dem.io.diskspace import DiskFullError, ensure_free, is_disk_full
from dem.io.lock import writer_lock
from dem.io.runfile import RunFileWriter, WallPolyline
from plaiting.geometry import WALL_PARTS
from plaiting.provenance import versions
from plaiting.runlog import RunMonitor
from plaiting.scenario_stored import to_toml
from plaiting.sim import checkpoint, state
from plaiting.sim.frame_write import tow_arrays, write_frame
from plaiting.sim.model import Model
from plaiting.sim.scene import Scene, build_scene
from plaiting.sim.stages import SERIES_NAMES, LoopState, advance, make_loop_state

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



def close_run(lp: LoopState, step: int, status: str, reason: str, disk_full=None) -> float:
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
        writer.write_tow(**tow_arrays(lp.scene))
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
            write_frame(lp.scene, writer, lp.guards, lp.series, step, recorder, check=False)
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
