"""Checkpoints: a run that is killed or interrupted can be continued (``jbox resume``).

Every ``[run] checkpoint_interval_s`` of simulated time, right after a frame is written and
flushed, the whole scene (the pymunk space with every body and joint, the feeder, the puller,
the controller, the per-segment records, the random generators) is pickled together with the
loop's state (step, guards, wall time so far) and the run file's dataset lengths, and written
atomically to ``RUN.h5.ckpt``. A restored pymunk space matches the saved one but then drifts
from the run that was never saved (its contact cache is not all restored), while two restores
of one checkpoint agree bit for bit. So the run itself continues from the restored copy:
an uninterrupted run and one resumed from any of its checkpoints produce the same numbers,
*at the same checkpoint_interval_s* (the interval decides where the run restarts from a
copy, so it is part of the trajectory; the run file records it).
A complete run deletes its checkpoint.

File layout: a first line ``JBOXCKPT 2``, a second line of JSON (the run's identity, its
progress, and the length and SHA-256 of the pickle), then the pickle. The identity is the
scenario's digest (of the stored, validated TOML), the seed, the run file's schema and the
package versions.
Pickle runs code while it loads, so nothing is unpickled before the header has matched the
run file the checkpoint lies beside and the pickle's hash has matched the header: a garbage,
truncated or foreign file is a :class:`CheckpointError` (exit 2), never a load. The header
also records the run's progress (its step, the frames flushed and the digest of their
index): a checkpoint is resumed only into a run file that holds those very frames, so a
same-scenario checkpoint of a sibling run that got further is refused.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import pickle
from dataclasses import dataclass

from dem.guards import GuardState
from dem.io.atomic import remove_temporaries, write_bytes_atomic
from dem.io.digests import frames_digest
from dem.io.diskspace import ensure_free
from dem.io.framed import FramedError, frame, read_framed
from plaiting.sim.scene import Scene

VERSION = 2
MAGIC = b"JBOXCKPT 2\n"
MAX_HEADER = 1 << 16
VERSION_KEYS = ("jbox", "pymunk", "numpy", "python")  # what the pickle depends on


class CheckpointError(Exception):
    """A checkpoint that must not be resumed from; :meth:`line` is the one-line error."""

    def __init__(self, path: str, what: str, fix: str = "run the scenario again with --force"
                 ) -> None:
        self.path, self.what, self.fix = path, what, fix
        super().__init__(self.line())

    def line(self) -> str:
        return f"error: unusable checkpoint: {self.what} ({self.path}): {self.fix}"


@dataclass
class Checkpoint:
    scene: Scene
    step: int
    guards: GuardState
    wall_s: float
    counts: dict
    version: int = VERSION


def ckpt_path(run_path: str) -> str:
    return run_path + ".ckpt"


def identity(attrs) -> dict:
    """The identity of the run whose file has these root attributes."""
    def text(v):
        return v.decode() if isinstance(v, bytes) else str(v)

    try:
        versions = json.loads(text(attrs.get("versions", "{}")))
    except ValueError:
        versions = {}
    return {
        "scenario_sha256": hashlib.sha256(text(attrs.get("scenario_toml", "")).encode()
                                          ).hexdigest(),
        "seed": text(attrs.get("seed", "")),
        "schema_version": text(attrs.get("schema_version", "")),
        "versions": {k: str(versions.get(k, "")) for k in VERSION_KEYS},
    }


def progress(f, ck: Checkpoint) -> dict:
    """How far the run file ``f`` was when ``ck`` was made: its step, the frames flushed
    and the digest of their index (what resume requires of the file it continues)."""
    n = int(ck.counts["frames"])
    return {"step": int(ck.step), "frames": n, "frames_sha256": frames_digest(f, n)}


# modules that moved since checkpoints and packed states were first written: their pickles
# name the old homes (a state shipped with the package is one)
MOVED = {f"plaiting.{m}": f"plaiting.sim.{m}" for m in (
    "emitter", "puller", "controller", "level", "model", "scene", "checkpoint", "state",
    "run_loop", "simulation", "run_size")}
MOVED["dem.io.space"] = "dem.io.diskspace"
# the tilt feedback's module was named for a controller (its PILaw is still found there)
MOVED["plaiting.controller"] = MOVED["plaiting.sim.controller"] = "plaiting.sim.tilt_feedback"


class _Unpickler(pickle.Unpickler):
    def find_class(self, module, name):
        return super().find_class(MOVED.get(module, module), name)


def loads(blob: bytes):
    """Unpickle a checkpoint's bytes (only ever bytes whose hash matched their header: a
    pickle runs code), reading classes from where they live now (:data:`MOVED`)."""
    return _Unpickler(io.BytesIO(blob)).load()


def save(run_path: str, ck: Checkpoint, attrs, run_file=None) -> Checkpoint:
    """Write ``ck`` atomically beside the run file whose root attributes are ``attrs``;
    returns the restored copy the run must continue from. ``run_file``: the open run file,
    whose frames the header's progress records (:func:`progress`). A full disk raises
    :class:`dem.io.diskspace.DiskFullError` before anything is written; any failure leaves the
    previous checkpoint in place and no temporary behind."""
    blob = pickle.dumps(ck, protocol=pickle.HIGHEST_PROTOCOL)
    data = frame(MAGIC, {"identity": identity(attrs), **(
        {"progress": progress(run_file, ck)} if run_file is not None else {})}, blob)
    ensure_free(os.path.dirname(os.path.abspath(run_path)), len(data), "a checkpoint")
    write_bytes_atomic(ckpt_path(run_path), data)
    return loads(blob)


def read_header(run_path: str) -> tuple[dict, bytes]:
    """The checkpoint's header and its (verified) pickle bytes; CheckpointError if unusable."""
    path = ckpt_path(run_path)
    try:
        return read_framed(path, MAGIC, MAX_HEADER,
                           lambda head: isinstance(head.get("identity"), dict))
    except FramedError as exc:
        what, fix = {
            "unreadable": (f"cannot read it ({exc.detail})", "check the file"),
            "magic": ("not a jbox checkpoint of this version (garbage, empty, or written by "
                      "another jbox)", None),
            "header": ("its header is damaged", None),
            "damaged": ("truncated or damaged (length or checksum differs)", None),
        }[exc.kind]
        raise (CheckpointError(path, what, fix) if fix else CheckpointError(path, what)
               ) from None


def check_identity(run_path: str, f, current_versions: dict | None = None) -> None:
    """Refuse a checkpoint that is not of the run in the open run file ``f``, or that this
    installation cannot load (other package versions)."""
    head, _ = read_header(run_path)
    want, have = identity(f.attrs), head["identity"]
    path = ckpt_path(run_path)
    for key in ("scenario_sha256", "seed", "schema_version"):
        if have.get(key) != want[key]:
            raise CheckpointError(path, f"it belongs to another run ({key} differs from "
                                  f"{run_path}'s)", "resume each run only with its own "
                                  "checkpoint, or run it again with --force")
    if have.get("versions") != want["versions"]:
        raise CheckpointError(path, "it belongs to another run (written by other package "
                              "versions than the run file)", "run it again with --force")
    check_progress(run_path, f, head)
    if current_versions is not None:
        now = {k: str(current_versions.get(k, "")) for k in VERSION_KEYS}
        diff = [k for k in VERSION_KEYS if now[k] != want["versions"][k]]
        if diff:
            k = diff[0]
            raise CheckpointError(path, f"written with {k} {want['versions'][k]}, this is "
                                  f"{k} {now[k]}", f"resume with {k} {want['versions'][k]}, "
                                  "or run it again with --force")


def check_progress(run_path: str, f, head: dict) -> None:
    """Refuse a checkpoint that was not made from the frames the run file ``f`` holds: one
    that is ahead of it (a sibling run's, further on), or made after other frames."""
    path = ckpt_path(run_path)
    prog = head.get("progress")
    fix = "resume each run only with its own checkpoint, or run it again with --force"
    if not isinstance(prog, dict) or not isinstance(prog.get("frames"), int):
        raise CheckpointError(path, "it does not record which frames it was made after "
                              "(an earlier jbox wrote it)", "run it again with --force")
    n, have = prog["frames"], f["frames/time_s"].shape[0]
    if have < n:
        raise CheckpointError(path, f"it is ahead of the run file (made after frame {n}, at "
                              f"step {prog.get('step')}; the file holds {have} frames)", fix)
    if frames_digest(f, n) != prog.get("frames_sha256"):
        raise CheckpointError(path, f"the {n} frames it was made after are not the run "
                              "file's", fix)


def load(run_path: str) -> Checkpoint:
    """Unpickle the checkpoint (call :func:`check_identity` first: pickle runs code)."""
    _, blob = read_header(run_path)
    try:
        ck = loads(blob)
    except Exception as exc:  # a hash-valid pickle that fails: another build's classes
        raise CheckpointError(ckpt_path(run_path), f"cannot be loaded "
                              f"({exc.__class__.__name__})") from None
    if getattr(ck, "version", None) != VERSION:
        raise CheckpointError(ckpt_path(run_path), "from another checkpoint version")
    return ck


def remove(run_path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.remove(ckpt_path(run_path))
    remove_temporaries(ckpt_path(run_path))  # a killed writer's
