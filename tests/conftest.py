"""Shared fixtures and helpers: tiny scenarios written inline, the analysers' test box, a
small hand-made run file, and a digest of a run file's contents. Test files import helpers
only from here, never from one another."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

SMALL = textwrap.dedent(
    """
    # a small, fast box: fills a little in 2 s
    [jbox]
    width_m = 0.15
    inlet_height_m = 0.3
    inner_radius_m = 0.05
    outlet_height_m = 0.2
    wall_friction = 0.3

    [tow]
    segment_length_m = 0.01
    thickness_m = 0.004
    crimp_wavelength_m = 0.04
    crimp_amplitude_m = 0.003
    bending_stiffness = 2e-4
    linear_density_kg_per_m = 0.33
    friction = 0.5

    [emitter]
    speed_m_per_min = 30.0
    period_s = 2.0
    drop_height_m = 0.02

    [puller]
    speed_m_per_min = 30.0
    start_outlet_height_m = 0.0

    [solver]
    dt_s = 0.0008

    [run]
    sim_time_s = 2.0
    frame_interval_s = 0.25
    """
)


@pytest.fixture
def small_scenario(tmp_path: Path) -> Path:
    p = tmp_path / "small.toml"
    p.write_text(SMALL)
    return p


# the small box, threaded and level-controlled, so the grip, the rope and the controller's
# integral are part of a run's state
SMALL_LEVEL = SMALL.replace("start_outlet_height_m = 0.0", 'start = "threaded"') + """
[level_control]
target_height_m = 0.02
fill_ratio = 0.5
sample_period_s = 0.25
"""


def write_scenario(tmp_path: Path, text: str, name: str = "s.toml") -> Path:
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


# --- the analysers' test box ----------------------------------------------------------------

def analysis_geometry():
    """The J-box the analyser tests build their frames in: a = 0.2 m, w = 0.4 m, inlet 1 m,
    outlet 0.8 m, depth 0.8 m."""
    from plaiting.geometry import JBoxGeometry

    return JBoxGeometry(inner_radius_m=0.2, width_m=0.4, inlet_height_m=1.0,
                        outlet_height_m=0.8, depth_m=0.8)


def analysis_tow(segment_mass_kg: float = 0.001):
    """1 cm segments, 5 mm thick."""
    from plaiting.analysis.common import TowShape

    return TowShape(segment_length_m=0.01, thickness_m=0.005, segment_mass_kg=segment_mass_kg)


# --- run files ---------------------------------------------------------------------------------

def digest_run_file(path) -> str:
    """sha256 over every dataset (name and bytes) and the stored scenario of a run file."""
    h = hashlib.sha256()
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Dataset):
                h.update(name.encode())
                h.update(np.ascontiguousarray(obj[()]).tobytes())
        f.visititems(visit)
        h.update(f.attrs["scenario_toml"].encode())
    return h.hexdigest()


FAKE_L = 0.01  # segment length of the hand-made run file, m
FAKE_FRAMES = 4


def fake_chain(f: int):
    """Frame f: a wavy chain of 12 + f segments hanging in the inlet; id 3 gone from frame 2."""
    n = 12 + f
    ids = np.arange(n)
    ang = -np.pi / 2 + 0.3 * np.sin(ids + f)
    # centres placed so consecutive segments meet end to end
    ends = np.cumsum(np.c_[np.cos(ang), np.sin(ang)] * FAKE_L, axis=0)
    pos = np.array([-0.15, 0.4]) + ends - 0.5 * FAKE_L * np.c_[np.cos(ang), np.sin(ang)]
    keep = ids != 3 if f >= 2 else ids >= 0
    return ids[keep], pos[keep], ang[keep], n


def write_fake_run(path: str, close: bool = True) -> str:
    """A small run file written by hand (FAKE_FRAMES frames of :func:`fake_chain`, a bend of
    two arcs, the run loop's series); ``close=False`` leaves it open, as a killed run."""
    from dem.io.runfile import RunFileWriter, WallPolyline
    from plaiting.sim.run_loop import SERIES_NAMES

    th = np.linspace(np.pi, 2 * np.pi, 16)
    walls = [
        WallPolyline("outer", 0, np.c_[0.2 * np.cos(th), 0.2 * np.sin(th)]),
        WallPolyline("inner", 1, np.c_[0.1 * np.cos(th), 0.1 * np.sin(th)]),
    ]
    w = RunFileWriter(
        path,
        scenario_toml="",
        seed=3,
        versions={},
        geometry_attrs={
            "width_m": 0.1,
            "inner_radius_m": 0.1,
            "outer_radius_m": 0.2,
            "inlet_height_m": 0.5,
        },
        walls=walls,
        tow_attrs={"segment_length_m": FAKE_L, "thickness_m": 0.003},
        series_names=SERIES_NAMES,
    )
    for f in range(FAKE_FRAMES):
        ids, pos, ang, n = fake_chain(f)
        w.write_tow(np.arange(n) * 0.25, np.arange(n) * FAKE_L, np.full(n, np.nan), np.zeros(n))
        w.write_frame(
            0.1 * f,
            100 * f,
            ids,
            pos,
            ang,
            np.zeros((len(ids), 2)),
            {"joint_gap_max_m": 1e-5 * (f + 1), "overlap_max_m": 2e-5 * f},
        )
        t = 0.1 * f + 0.001 * np.arange(100)
        w.append_series({k: t if k == "time_s" else np.sin(t) for k in SERIES_NAMES})
        w.flush()
    if close:
        w.close("complete")
    return path


def as_schema(f: h5py.File, schema: int) -> None:
    """Turn an open schema 3 run file into what the schema 2 (or 1) writer wrote: no
    attrs_sha256 and no promise attributes; meta_sha256 over the fixed attributes (none in
    schema 1)."""
    from dem.io.digests import meta_digest

    for k in ("attrs_sha256", "series_names", "with_contacts", "tables"):
        if k in f.attrs:
            del f.attrs[k]
    f.attrs["schema_version"] = schema
    if schema >= 2:
        f.attrs["meta_sha256"] = meta_digest(f)
    else:
        del f.attrs["meta_sha256"]


def reseal(f: h5py.File) -> None:
    """Rewrite an open run file's digests after an edit (what a careful forger would do)."""
    from dem.io.digests import attrs_digest, meta_digest

    f.attrs["meta_sha256"] = meta_digest(f)
    if "attrs_sha256" in f.attrs:
        f.attrs["attrs_sha256"] = attrs_digest(f)


def kill_loop(argv, check, n: int, seed: int, duration_s: float) -> list[str]:
    """Start ``jbox ARGV`` ``n`` times and SIGKILL it at a random moment of its run
    (uniform over 1.1 x ``duration_s``), calling ``check(i)`` after each; returns notes."""
    import random

    rng = random.Random(seed)
    notes = []
    for i in range(n):
        delay = rng.uniform(0.0, 1.1 * duration_s)
        p = subprocess.Popen([sys.executable, "-m", "plaiting.cli", *argv],
                             env={**os.environ, "PYTHONPATH": os.getcwd()},
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(delay)
        p.kill()
        p.wait(timeout=120)
        notes.append(f"kill {i} at {delay:.2f} s: rc {p.returncode}")
        check(i)
    return notes


def kill_after_first_checkpoint(out, *run_args: str, env: dict | None = None,
                                timeout_s: float = 60.0) -> None:
    """Start ``jbox run *run_args -o out`` in a subprocess and SIGKILL it as soon as
    ``out.ckpt`` exists (or after ``timeout_s``); the caller checks what was left."""
    proc = subprocess.Popen([sys.executable, "-m", "plaiting.cli", "run", *map(str, run_args),
                             "-o", str(out)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ck = str(out) + ".ckpt"
    t0 = time.time()
    while not os.path.exists(ck) and time.time() - t0 < timeout_s:
        time.sleep(0.005)
    proc.kill()
    proc.communicate()


# --- a small file system to fill -------------------------------------------------------------

SMALL_FS_MB = 8


@pytest.fixture
def small_fs(tmp_path):
    """An 8 MB tmpfs at ``tmp_path / "fs"`` (skipped where mounting is not allowed)."""
    mnt = tmp_path / "fs"
    mnt.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={SMALL_FS_MB}m", "tmpfs",
                            str(mnt)], capture_output=True, timeout=20)
    except (OSError, subprocess.TimeoutExpired):
        pytest.skip("cannot run mount here")
    if r.returncode != 0:
        pytest.skip("mounting a tmpfs is not allowed here")
    try:
        yield mnt
    finally:
        subprocess.run(["umount", "-l", str(mnt)], capture_output=True, timeout=20)


def fill_fs(mnt, free: int):
    """Fill the file system at ``mnt`` up to ``free`` bytes left; returns the filler file."""
    st = os.statvfs(mnt)
    have = st.f_bavail * st.f_frsize
    filler = mnt / "filler"
    with open(filler, "wb") as fh:
        fh.write(b"\0" * max(0, have - free))
    return filler
