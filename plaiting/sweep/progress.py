"""Where a sweep's unfinished runs stand, and what the rest of it costs.

``jbox sweep --check`` lists each planned run by what the ledger and the sweep folder hold
(:mod:`plaiting.sweep.ledger`). A run with no entry and no complete file is ``missing``;
this module says more about it from the files a run leaves while it is written, reading
them only, never locking or opening the run file (its writer may be stepping):

- ``RUN.h5.lock`` holds the writer's pid: a live pid means the run is being written now; a
  dead one is a lock a killed writer left (the kernel has released it; it blocks nothing);
- ``RUN.h5.ckpt``: its header's progress (frames flushed) is how far a resume would go on
  from, in simulated seconds of the run's own length;
- ``RUN.h5.partial``: a run file being written, or left by a killed writer; without a
  checkpoint the sweep can resume (the test the sweep itself makes) the run starts again.

:func:`cost_left` prices the runs left at the median wall time of the ledger's finished runs
(each entry's ``wall_s``: the run's own wall clock, so it counts what shared the machine).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

from plaiting.sim.checkpoint import MAGIC, MAX_HEADER, ckpt_path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def writer_pid(run_path: Path) -> int | None:
    """The pid in ``run_path``'s lock file when that process is alive, else None (no lock
    file, or one a killed writer left). Reads only: probing the lock itself could make the
    writer's own ``acquire`` fail at that instant."""
    try:
        text = Path(str(run_path) + ".lock").read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() and _pid_alive(int(text)) else None


def checkpoint_frames(run_path: Path) -> int | None:
    """Frames flushed when ``run_path``'s checkpoint was made (from its header, unverified:
    this is for a listing; a resume verifies the whole file), or None without a readable
    one."""
    try:
        with open(ckpt_path(str(run_path)), "rb") as fh:
            if fh.read(len(MAGIC)) != MAGIC:
                return None
            head = json.loads(fh.readline(MAX_HEADER))
        return int(head["progress"]["frames"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def run_lengths(scenario_toml: str) -> tuple[float, float] | None:
    """(run length, frame interval) in simulated s from a validated scenario's text."""
    from plaiting.scenario_stored import stored_scenario_tables

    try:
        run = stored_scenario_tables(scenario_toml)["run"]
        return float(run["sim_time_s"]), float(run["frame_interval_s"])
    except (KeyError, TypeError, ValueError):
        return None


def in_flight(out_dir: Path, spec, can_resume: Callable[[Path, object], bool],
              now: float | None = None) -> str | None:
    """A phrase on the files an unfinished run (``spec``: its
    :class:`~plaiting.sweep.plan.RunSpec`, with its digests) has left in ``out_dir``, or
    None when it has left none there. E.g. ``'being written (process 4711), resumable from
    20 of 60 s, written 1 min ago'``. A run no process is writing is judged by
    ``can_resume(run_path, spec)``, the sweep's own test
    (:func:`plaiting.sweep.task.resumable`); one being written is not opened."""
    run = Path(out_dir) / f"{spec.name}.h5"
    partial = Path(str(run) + ".partial")
    pid, frames = writer_pid(run), checkpoint_frames(run)
    has_ckpt = os.path.exists(ckpt_path(str(run)))
    if pid is None and not has_ckpt and not partial.exists():
        return None
    parts = [f"being written (process {pid})" if pid else "not being written"]
    lengths = run_lengths(spec.scenario_toml) if spec.scenario_toml else None
    if frames is not None and (pid or can_resume(run, spec)):
        at = f"{frames * lengths[1]:g} of {lengths[0]:g} s" if lengths else f"frame {frames}"
        parts.append(f"resumable from {at}")
    elif pid:
        parts.append("no checkpoint yet")
    elif partial.exists() or has_ckpt:
        parts.append("no checkpoint it can go on from: it starts again")
    if partial.exists():
        age = max(0.0, (time.time() if now is None else now) - partial.stat().st_mtime)
        parts.append(f"written {_ago(age)}")
    return ", ".join(parts)


def annotate(verdicts: list, specs: dict, out_dir: Path,
             can_resume: Callable[[Path, object], bool]) -> list:
    """The verdicts (:class:`plaiting.sweep.ledger.Verdict`) with each missing run's phrase
    extended by :func:`in_flight` (``specs``: {name: RunSpec with digests})."""
    import dataclasses

    out = []
    for v in verdicts:
        more = in_flight(out_dir, specs[v.name], can_resume) if v.state == "missing" else None
        if more:  # "no run file" names the finished file; the phrase says what is there
            v = dataclasses.replace(v, why=f"{v.why.replace('; no run file', '')}; {more}")
        out.append(v)
    return out


def _ago(s: float) -> str:
    return f"{s:.0f} s ago" if s < 90 else f"{s / 60:.0f} min ago" if s < 5400 \
        else f"{s / 3600:.1f} h ago"


def median_wall_s(entries: dict[str, dict]) -> float | None:
    """Median ``wall_s`` (s) over the ledger's complete entries that have one (a run a guard
    stopped ran only part of its length)."""
    import numpy as np

    w = [float(e["wall_s"]) for e in entries.values()
         if e.get("status", "complete") == "complete"
         and isinstance(e.get("wall_s"), (int, float)) and math.isfinite(e["wall_s"])]
    return float(np.median(w)) if w else None


def cost_left(n_left: int, n_running: int, entries: dict[str, dict]) -> str:
    """The listing's closing sentence: the runs left (and how many are being written) and
    their CPU time at the ledger's median wall time per run."""
    if n_left == 0:
        return "nothing left to run"
    med = median_wall_s(entries)
    head = f"{n_left} run{'s' if n_left != 1 else ''} left" + (
        f" ({n_running} being written)" if n_running else "")
    if med is None:
        return head + "; no finished run yet to price them by"
    return (f"{head}: ~{n_left * med / 3600:.1f} core-hours at the ledger's median of "
            f"{med / 60:.0f} min a run (one worker per core)")


__all__ = ["writer_pid", "checkpoint_frames", "run_lengths", "in_flight", "annotate",
           "median_wall_s", "cost_left"]
