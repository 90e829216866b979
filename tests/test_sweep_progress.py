"""What ``jbox sweep --check`` says of a run's files while it is unfinished, and the price
of the rest (plaiting.sweep.progress)."""

from __future__ import annotations

import os
import subprocess
import sys
from types import SimpleNamespace

from plaiting.sweep.progress import cost_left, in_flight, median_wall_s, writer_pid
from plaiting.sweep.task import resumable

R = SimpleNamespace(name="r", scenario_toml="", scenario_sha256="", seed=1)


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_a_killed_writers_lock_and_partial_mean_a_fresh_start(tmp_path):
    run = tmp_path / "r.h5"
    (tmp_path / "r.h5.lock").write_text(f"{_dead_pid()}\n")
    (tmp_path / "r.h5.partial").write_bytes(b"x")
    assert writer_pid(run) is None
    said = in_flight(tmp_path, R, resumable,
                     now=os.path.getmtime(tmp_path / "r.h5.partial") + 600)
    assert said == ("not being written, no checkpoint it can go on from: it starts again, "
                    "written 10 min ago")


def test_a_live_writer_without_checkpoint(tmp_path):
    (tmp_path / "r.h5.lock").write_text(f"{os.getpid()}\n")
    (tmp_path / "r.h5.partial").write_bytes(b"x")
    assert writer_pid(tmp_path / "r.h5") == os.getpid()
    assert in_flight(tmp_path, R, resumable).startswith(
        f"being written (process {os.getpid()}), no checkpoint yet, written ")


def test_a_checkpoint_the_sweep_cannot_resume_means_a_fresh_start(tmp_path):
    """A damaged header, and a sound header beside a partial that is no run file: both are
    what the sweep's own resumable test refuses, so the run starts again."""
    (tmp_path / "r.h5.ckpt").write_bytes(b"garbage\n{}\n")
    assert in_flight(tmp_path, R, resumable) == \
        "not being written, no checkpoint it can go on from: it starts again"
    from plaiting.sim.checkpoint import MAGIC

    (tmp_path / "r.h5.ckpt").write_bytes(MAGIC + b'{"progress": {"frames": 4}}\n')
    (tmp_path / "r.h5.partial").write_bytes(b"not hdf5")
    assert in_flight(tmp_path, R, resumable).startswith(
        "not being written, no checkpoint it can go on from: it starts again, written ")
    assert in_flight(tmp_path, SimpleNamespace(name="nothing", scenario_toml=""),
                     resumable) is None


def test_cost_left_at_the_median_wall_time():
    entries = {"a": {"wall_s": 3000.0}, "b": {"wall_s": 3180.0}, "c": {"wall_s": 9000.0},
               "d": {"wall_s": float("nan")}, "e": {}}
    assert median_wall_s(entries) == 3180.0
    assert cost_left(5, 2, entries) == ("5 runs left (2 being written): ~4.4 core-hours at "
                                        "the ledger's median of 53 min a run (one worker "
                                        "per core)")
    assert cost_left(0, 0, entries) == "nothing left to run"
    assert cost_left(1, 0, {}) == "1 run left; no finished run yet to price them by"
