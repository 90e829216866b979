"""Packed states: the full state of a run at a checkpoint, to start other runs from.

A box in the plant's regime takes an hour of one core to fill from empty; every run and seed
that starts from empty pays that hour again. A packed state is the whole scene of a run at
one of its checkpoints (every body and joint with its velocity and rest angle, the plastic
set, the arm's phase through the time, the puller's grip and rope, the level and tilt
controllers' integrals and next readings, the random streams), written once and started
from as often as wanted (``[run] start_state``).

Exactness. A run goes on from the restored copy of its own checkpoints (see
:mod:`plaiting.sim.checkpoint`), and a state holds the very bytes it was restored from, so a
run started from a state with the same scenario and seed continues bit for bit as the run
that wrote it did. With another seed it forks: the new seed reseeds the feed's jitter stream
(the only random input after the start: 2 % of U of lateral flutter at the nozzle) and the
tilt sensor's noise stream, from the state's time on; everything else is the state's, and
the forks part as the packed tow amplifies that difference.

What comes from the state, and what from the new scenario. The state gives the bodies,
joints, set, grip, controller integrals and the time t0 (the new run's steps continue from
t0 / dt, so arm phase and laid times stay on one clock). The scenario gives every definition:
solver (iterations, substeps, slop; the same dt or one that divides t0), nip speed and its
limits, controller gains and targets, the run length (``run.sim_time_s`` is simulated
*after* t0), frames and checkpoints. A state is refused (one line, exit 2) when the new
scenario's box or tow differs from the state's (``[jbox]``, ``[tow]``), when the parts
differ (emitter, puller), or when this installation's pymunk is another version (the space
pickles by version). The compressible web's law is the one part of ``[tow]`` a fork may
change: a rigid state's capsules start as the loose web (``tow.thickness_m`` = t_0, which
must match) and thin under their load from t0 on; a compressible state's thicknesses and
sets go on under the new law; a compressible state is refused for a rigid tow (its thinned
segments would stay thin). Likewise the plastic set (``tow.model`` and its yield keys): an
elastic state forks into a plastic tow, every hinge starting unyielded at its crimp's rest
angle; a plastic state's set goes on under new yield torques; a plastic state is refused for
an elastic tow (its hinges' set would be forgotten).

File layout (``.jbxstate``): a first line ``JBOXSTATE 1``, a line of JSON (the header:
time, step, dt, seed, segments, the ``[jbox]`` and ``[tow]`` tables it was made with, the
source run's scenario text and digest, versions, the command that made it, and the length
and SHA-256 of the payload), then the payload: the checkpoint's pickle, lzma-compressed.
Nothing is unpickled before the header and the payload's hash have checked out.
"""

from __future__ import annotations

import contextlib
import hashlib
import lzma
import os
from dataclasses import replace
from importlib import resources
from pathlib import Path

import numpy as np

from dem.io.atomic import write_bytes_atomic
from dem.io.framed import FramedError, frame, read_framed
from dem.web import WebState
from plaiting.errors import InputError
from plaiting.scenario import state_is_path
from plaiting.scenario_stored import (
    first_difference,
    section_defaults,
    stored_scenario_tables,
    to_toml,
)
from plaiting.sim import checkpoint

MAGIC = b"JBOXSTATE 1\n"
SUFFIX = ".jbxstate"
MAX_HEADER = 1 << 20
SHIPPED = "plaiting.states"  # package holding the shipped states, by name
# [tow] keys of the compressible web's law: a fork may switch a rigid state's web to
# compressible, or change the law of a compressible one; everything else in [tow] must match
WEB_LAW_KEYS = frozenset({"web", "web_min_thickness_m", "web_p0_Pa", "web_set_kept",
                          "web_smoothing_s", "web_update_interval_s"})
# [tow] keys of the plastic set: an elastic state may fork into a plastic tow (its hinges start
# unyielded), a plastic one may change its yields; a plastic state cannot fork elastic
PLASTIC_KEYS = frozenset({"model", "crimp_yield_torque_N_m", "bend_yield_torque_N_m",
                          "plastic_relaxation_s"})
FORK_STREAM = 7  # salt of a fork's reseeded streams (distinct from the run's own 1 and 2)


# -- where a state lives ----------------------------------------------------------------------
def shipped_names() -> list[str]:
    """Names of the states shipped with the package (``run.start_state = "<name>"``)."""
    return sorted(p.name[: -len(SUFFIX)] for p in resources.files(SHIPPED).iterdir()
                  if p.name.endswith(SUFFIX))


def resolve(value: str, base_dir: Path | None = None) -> str:
    """The file of ``run.start_state``: a shipped state's name, or a path (relative to
    ``base_dir``, else the working folder). InputError when it names nothing."""
    if "\0" in value:
        raise InputError("a NUL byte in the start state's name", "run.start_state",
                         "give a shipped state's name or a .jbxstate path")
    if not state_is_path(value):
        p = resources.files(SHIPPED) / (value + SUFFIX)
        if not p.is_file():
            raise InputError(f"no shipped state named {value!r}", "run.start_state",
                             f"use one of {shipped_names()} or a path to a {SUFFIX} file")
        return str(p)
    p = Path(value)
    if not p.is_absolute() and base_dir is not None:
        p = base_dir / p
    if not p.is_file():
        raise InputError("start state file not found", f"run.start_state = {str(p)!r}",
                         "check the path, or make one with 'jbox state RUN.h5 -o FILE'")
    return str(p.resolve())


# -- writing --------------------------------------------------------------------------------
def _scenario_tables(toml_text: str) -> dict:
    return stored_scenario_tables(toml_text)


def write(out_path: str, ckpt_blob: bytes, scenario_toml: str, *, made_by: str = "",
          versions: dict | None = None) -> dict:
    """Write a state file from a checkpoint's verified pickle bytes and the scenario text
    of the run that wrote it (atomically: a temporary name, then rename). Returns the
    header."""
    ck = checkpoint.loads(ckpt_blob)  # our own checkpoint: already checked by its reader
    scene = ck.scene
    model = scene.model
    tables = _scenario_tables(scenario_toml)
    payload = lzma.compress(ckpt_blob, preset=6)
    head = {
        "format": 1,
        "time_s": ck.step * model.solver.dt_s,
        "step": ck.step,
        "dt_s": model.solver.dt_s,
        "seed": model.run.seed,
        "segments": int(scene.world.n_segments()),
        "jbox": tables.get("jbox", {}),
        "tow": tables.get("tow", {}),
        "parts": _parts(scene),
        "scenario_toml": scenario_toml,
        "scenario_sha256": hashlib.sha256(scenario_toml.encode()).hexdigest(),
        "versions": {k: str((versions or {}).get(k, "")) for k in checkpoint.VERSION_KEYS},
        "made_by": made_by,
        "nbytes": len(payload),
        "sha256": hashlib.sha256(payload).hexdigest(),
    }
    data = frame(MAGIC, head, payload)
    write_bytes_atomic(out_path, data)
    return head


def _parts(scene) -> dict:
    return {"emitter": scene.feeder is not None, "puller": scene.puller is not None,
            "plastic": scene.hinges is not None}


# -- reading --------------------------------------------------------------------------------
def read_header(path: str) -> tuple[dict, bytes]:
    """The header and the verified (still compressed) payload; InputError if unusable."""
    where = f"run.start_state = {path!r}"
    try:
        return read_framed(path, MAGIC, MAX_HEADER, lambda head: head.get("format") == 1)
    except FramedError as exc:
        what, fix = {
            "unreadable": (f"cannot read the start state ({exc.detail})", "check the file"),
            "magic": ("not a jbox state file of this version",
                      f"give a {SUFFIX} file written by 'jbox state'"),
            "header": ("the start state's header is damaged", "write the state again"),
            "damaged": ("the start state is truncated or damaged (length or checksum "
                        "differs)", "write the state again"),
        }[exc.kind]
        raise InputError(what, where, fix) from None


def file_sha256(path: str) -> str:
    """SHA-256 of a state file (recorded in the run files started from it)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check_compatible(head: dict, model, path: str, current_versions: dict) -> None:
    """Refuse (InputError) a state that was made for another box or tow, other parts, or
    another pymunk; a dt that does not land on the state's time."""
    where = f"run.start_state = {path!r}"
    tables = _scenario_tables(_model_toml(model))
    for section in ("jbox", "tow"):
        have, want = head.get(section, {}), tables.get(section, {})
        if section == "tow":  # the web's law and the set may change at a fork (below)
            have, want = ({k: v for k, v in t.items() if k not in WEB_LAW_KEYS | PLASTIC_KEYS}
                          for t in (have, want))
        key = first_difference(have, want, section_defaults(section))
        if key is not None:
            was, now = head.get(section, {}).get(key), tables.get(section, {}).get(key)
            raise InputError(f"the start state was made for another {section} ({section}."
                             f"{key} = {was!r} in the state, {now!r} here)", where,
                             f"use a state made with this [{section}], or run from empty "
                             "(remove run.start_state)")
    was_web = head.get("tow", {}).get("web", "rigid")
    if was_web == "compressible" and model.web is None:
        raise InputError("the start state's web is compressible (its segments are thinned "
                         "under load), this tow is rigid", where, "set tow.web = "
                         "\"compressible\", or start from a state made with a rigid web")
    if head.get("parts", {}).get("plastic") and model.plastic is None:
        raise InputError("the start state's tow is plastic (its hinges keep a set), this tow "
                         "is elastic", where, "set tow.model = \"plastic\", or start from a "
                         "state made with an elastic tow")
    # the other parts must match (an elastic state may fork plastic: checked above)
    parts = {k: v for k, v in head.get("parts", {}).items() if k != "plastic"}
    want_parts = {"emitter": model.arm is not None and model.chain is not None,
                  "puller": model.puller is not None and model.chain is not None}
    key = first_difference(parts, want_parts)
    if key is not None:
        raise InputError(f"the start state has {'a' if head['parts'].get(key) else 'no'} "
                         f"{key}, this scenario {'has' if want_parts[key] else 'has none'}",
                         where, "enable the same parts as the run that wrote the state")
    have_v = head.get("versions", {}).get("pymunk", "")
    now_v = str(current_versions.get("pymunk", ""))
    if have_v != now_v:
        raise InputError(f"the start state was written with pymunk {have_v}, this is "
                         f"pymunk {now_v}", where, f"install pymunk {have_v}, or make the "
                         "state again with this installation")
    start_step(head, model.solver.dt_s, path)


def start_step(head: dict, dt_s: float, path: str = "") -> int:
    """The step the new run starts after: t0 / dt, which must be a whole number of steps."""
    t0 = float(head["time_s"])
    k = round(t0 / dt_s)
    if abs(k * dt_s - t0) > 1e-9 * max(1.0, t0):
        raise InputError(f"solver.dt_s = {dt_s!r} does not divide the start state's time "
                         f"{t0:g} s", f"run.start_state = {path!r}",
                         f"use dt_s = {head['dt_s']!r} (the state's) or one that divides "
                         f"{t0:g} s")
    return k


def _model_toml(model) -> str:
    return to_toml(model.scenario)


# -- starting a run from a state --------------------------------------------------------------
def load_scene(path: str, model, current_versions: dict):
    """The scene a run of ``model`` starts from, and the step it starts after.

    Returns ``(scene, start_step, head)``; the model's run length and feed time are
    counted from the state's time (``model.n_steps`` and ``feed_steps`` shifted)."""
    head, payload = read_header(path)
    check_compatible(head, model, path, current_versions)
    try:
        ck = checkpoint.loads(lzma.decompress(payload))
    except Exception as exc:  # a hash-valid payload that fails: another build's classes
        raise InputError(f"the start state cannot be loaded ({exc.__class__.__name__})",
                         f"run.start_state = {path!r}", "make the state again with this "
                         "installation") from None
    k0 = start_step(head, model.solver.dt_s, path)
    old = ck.scene.model
    t0 = k0 * model.solver.dt_s
    arm = model.arm
    if arm is not None and old.arm is not None:
        # the arm goes on from where it is: the phase that puts this path's sweep at the
        # state's sweep position at t0 (a variant may change the period)
        if arm.period_s == old.arm.period_s:
            arm = replace(arm, phase=old.arm.phase)  # exactly: a same-seed run goes on
        else:
            u0 = t0 / old.arm.period_s + old.arm.phase
            arm = replace(arm, phase=(u0 - t0 / arm.period_s) % 1.0)
    # the tow laid so far keeps its crimp (its phase came from the state's seed)
    model = replace(model, arm=arm, crimp=old.crimp, n_steps=k0 + model.n_steps,
                    feed_steps=k0 + model.feed_steps)
    scene = _apply(ck.scene, model, k0, same_seed=int(head["seed"]) == model.run.seed)
    return scene, k0, head


def _apply(scene, model, k0: int, same_seed: bool):
    """Give the state's scene the new model's definitions, keeping its state."""
    from plaiting.sim.level import make_level_controller
    from plaiting.sim.tilt_feedback import make_controller

    t0 = k0 * model.solver.dt_s
    seed = model.run.seed
    scene.model = model
    scene.world.set_solver(model.solver)
    f = scene.feeder
    if f is not None:
        f.path, f.speed, f.jitter = model.arm, model.feed_speed_m_per_s, model.jitter_m_per_s
        if not same_seed:
            f.rng = np.random.default_rng([seed, 1, FORK_STREAM, k0])
    p = scene.puller
    level = tilt = None
    if p is not None:
        pm = model.puller
        p.max_force, p.min_segments, p.land_speed = (pm.max_force_N, pm.min_segments,
                                                     pm.land_speed_m_per_s)
        p.start_height = pm.start_height_m
        if not np.array_equal(p.nip, np.asarray(pm.nip_m, dtype=float)):
            p.move_nip(pm.nip_m)  # a fork that moves the nip (puller.nip_offset_m)
        if model.level is not None:
            level = make_level_controller(model.level, model.feed_speed_m_per_s,
                                          model.geometry.width_m)
            old = scene.level
            if old is not None:  # the controller's state: its integral, fill, next reading
                level.law.integral, level.law.ratio = old.law.integral, old.law.ratio
                level.fill_end_s, level.speed_m_per_s = old.fill_end_s, old.speed_m_per_s
                level.next_sample_s = old.next_sample_s
            else:
                level.next_sample_s = t0
        if model.tilt_feedback is not None:
            tilt = make_controller(model.tilt_feedback, pm.speed_m_per_s, seed)
            old = scene.controller
            if old is not None:
                tilt.law.integral, tilt.law.ratio = old.law.integral, old.law.ratio
                tilt.next_sample_s = old.next_sample_s
                tilt.rng = old.rng if same_seed else np.random.default_rng(
                    [seed, 2, FORK_STREAM, k0])
            else:
                tilt.next_sample_s = t0
        # the nip as the loop would set it at its next reading: base x the tilt trim
        base = level.speed_m_per_s if level is not None else pm.speed_m_per_s
        p.speed = base * (tilt.law.ratio if tilt is not None else 1.0)
    scene.level, scene.controller = level, tilt
    if model.web is not None:  # a rigid state's capsules start as the loose web (t_0)
        if getattr(scene, "web", None) is None:
            scene.web = WebState(model.web, model.chain.segment_length_m)
        else:  # the thicknesses and sets go on under the new law
            scene.web.law = model.web
    if model.plastic is not None:  # an elastic state's hinges start unyielded
        pd = model.plastic
        if scene.hinges is None:
            scene.hinges = pd.state(model.crimp, model.chain)
        else:  # the set goes on under the new yields
            h = scene.hinges
            h.yield_crease, h.yield_soft, h.relaxation_s = (
                float(pd.yield_crease_N_m), float(pd.yield_soft_N_m), float(pd.relaxation_s))
    return scene




def check_start(model, current_versions: dict) -> str | None:
    """Before a run touches its output: the start state of ``model`` exists, is whole and
    fits this box, tow and installation (InputError otherwise); returns its path."""
    value = model.run.start_state
    if not value:
        return None
    path = resolve(value)
    head, _ = read_header(path)
    check_compatible(head, model, path, current_versions)
    return path


def kept_states(run_path: str) -> dict[float, str]:
    """The states a run kept (``run.keep_states``), by time (s)."""
    folder = run_path + ".states"
    out = {}
    with contextlib.suppress(FileNotFoundError):
        for name in os.listdir(folder):
            if name.startswith("t") and name.endswith(SUFFIX):
                with contextlib.suppress(ValueError):
                    out[float(name[1: -len(SUFFIX)])] = os.path.join(folder, name)
    return dict(sorted(out.items()))


def _check_own_checkpoint(run: str) -> None:
    """A checkpoint beside its run file (``run`` or ``run.partial``) is that run's, made
    after the frames the file holds (as ``jbox resume`` checks); one with no run file
    beside it is taken as it is (its header's own checksum still holds)."""
    from dem.io.reader import open_run

    for path in (run + ".partial", run):
        if os.path.exists(path):
            with open_run(path) as f:
                checkpoint.check_identity(run, f)
            return


def export(src: str, out_path: str, at_s: float | None, current_versions: dict,
           made_by: str) -> dict:
    """``jbox state``: write the state of run ``src`` at ``at_s`` (s; default: the latest
    there is) to ``out_path``. ``src`` is a run file (its kept states, or the checkpoint of
    an interrupted or killed run) or a checkpoint file itself. Returns the header."""
    ck_file = src if src.endswith(".ckpt") else checkpoint.ckpt_path(src)
    have: dict[float, tuple[str, str]] = {
        t: ("state", p) for t, p in kept_states(src).items()}
    ck_head = None
    if os.path.exists(ck_file):
        run = ck_file[: -len(".ckpt")]
        _check_own_checkpoint(run)  # before unpickling: a pickle runs code
        ck_head, blob = checkpoint.read_header(run)
        ck = checkpoint.load(run)
        t_ck = ck.step * ck.scene.model.solver.dt_s
        have[t_ck] = ("ckpt", ck_file)
    if not have:
        raise InputError("no state to write: the run kept none and has no checkpoint", src,
                         "run it with run.keep_states = true (or interrupt it after its first "
                         "checkpoint)")
    times = sorted(have)
    if at_s is None:
        t = times[-1]
    else:
        near = [t for t in times if abs(t - at_s) < 1e-6]
        if not near:
            shown = ", ".join(f"{t:g}" for t in times[-12:])
            raise InputError(f"no state at t = {at_s:g} s", f"--at {at_s:g}",
                             f"the run has states at t = {shown} s")
        t = near[0]
    kind, path = have[t]
    if kind == "state":
        head, _ = read_header(path)
        with open(path, "rb") as fi:
            write_bytes_atomic(out_path, fi.read())
        return head
    text = to_toml(ck.scene.model.scenario)
    return write(out_path, blob, text, made_by=made_by,
                 versions=ck_head["identity"].get("versions", current_versions))
