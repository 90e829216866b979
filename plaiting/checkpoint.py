"""Checkpoints: a run that is killed or interrupted can be continued (``jbox resume``).

Every ``[run] checkpoint_interval_s`` of simulated time, right after a frame is written and
flushed, the whole scene (the pymunk space with every body and joint, the feeder, the puller,
the controller, the per-segment records, the random generators) is pickled together with the
loop's state (step, guards, wall time so far) and the run file's dataset lengths, and written
atomically to ``RUN.h5.ckpt``. A restored pymunk space matches the saved one but then drifts
from the run that was never saved (its contact cache is not all restored), while two restores
of one checkpoint agree bit for bit. So the run itself continues from the restored copy:
an uninterrupted run and one resumed from any of its checkpoints produce the same numbers.
A complete run deletes its checkpoint.
"""

from __future__ import annotations

import os
import pickle
from dataclasses import dataclass

from dem.guards import GuardState
from plaiting.scene import Scene

VERSION = 1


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


def save(run_path: str, ck: Checkpoint) -> Checkpoint:
    """Write ``ck`` atomically; returns the restored copy the run must continue from."""
    blob = pickle.dumps(ck, protocol=pickle.HIGHEST_PROTOCOL)
    tmp = ckpt_path(run_path) + ".tmp"
    with open(tmp, "wb") as fh:
        fh.write(blob)
    os.replace(tmp, ckpt_path(run_path))
    return pickle.loads(blob)


def load(run_path: str) -> Checkpoint:
    with open(ckpt_path(run_path), "rb") as fh:
        ck = pickle.load(fh)
    if getattr(ck, "version", None) != VERSION:
        raise ValueError("checkpoint from another version")
    return ck


def remove(run_path: str) -> None:
    try:
        os.remove(ckpt_path(run_path))
    except FileNotFoundError:
        pass
