"""A full disk stops a run cleanly: exit 1 and one line, every flushed frame still reads, no
stray temporaries, and ``jbox resume`` finishes the run once there is room again.

Needs a small tmpfs (the ``small_fs`` fixture of conftest: ``mount -t tmpfs``, so root or a
user namespace); skipped where mounting is not allowed.
"""

from __future__ import annotations

import os
import subprocess
import sys

import h5py
import pytest

from dem.io.reader import open_run
from dem.io.runfile import read_frame
from tests.conftest import fill_fs

# room for part of the run below: its file (~1.1 MB), a commit's journal (~1.1 MB: the
# partly filled chunks it rewrites) and its checkpoints
FREE_BYTES = 2_500_000  # stops after a few frames: 2.3 MB stops at the first, 2.7 MB never


def _jbox(*args, cwd=None):
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    return subprocess.run([sys.executable, "-m", "plaiting.cli", *args], capture_output=True,
                          text=True, timeout=300, env=env, cwd=cwd)


def test_full_disk_stops_cleanly_and_resumes(small_scenario, small_fs):
    filler = fill_fs(small_fs, FREE_BYTES)
    out = small_fs / "r.h5"
    r = _jbox("run", str(small_scenario), "-o", str(out), "--sim-time", "6",
              "--set", "run.checkpoint_interval_s=0.5", "--quiet")
    assert r.returncode == 1, r.stderr[-2000:]
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr[-2000:]
    assert "disk" in lines[0] and "jbox resume" in lines[0]
    names = sorted(os.listdir(small_fs))
    assert not [n for n in names if n.endswith((".tmp", ".lock"))], names
    assert "r.h5.ckpt" in names
    with open_run(str(out)) as f:  # whole, checksums verified
        n = f["frames/time_s"].shape[0]
        assert n >= 2
        for i in range(n):
            fr = read_frame(f, i)
            assert len(fr["seg_id"]) > 0
        assert f.attrs["status"] != "complete"
    filler.unlink()
    r = _jbox("resume", str(out), "--quiet")
    assert r.returncode == 0, r.stderr[-2000:]
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"
        assert f["frames/time_s"][-1] == pytest.approx(6.0, abs=1e-3)
    assert sorted(os.listdir(small_fs)) == ["r.h5"]
