"""Recordings, read back with Rerun's own tools: the `rerun rrd verify` CLI and its chunk reader."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
import rerun as rr

from dem.io.h5open import _lookup3
from dem.io.runfile import RunFileWriter, read_frame
from plaiting.recording import blueprint as bp
from plaiting.recording.overlays import gap_outlines
from plaiting.recording.recorder import Recorder, tow_polyline
from plaiting.recording.replay import (
    analysis_series,
    record_from_runfile,
    rerun_executable,
    view,
)
from plaiting.sim.stages import SERIES_NAMES
from tests.conftest import FAKE_FRAMES, FAKE_L, fake_chain, write_fake_run

L = FAKE_L  # segment length, m
N_FRAMES = FAKE_FRAMES


def _chunks(rrd: str):
    """Rerun's reader: every chunk of the recording (not the blueprint) in the file."""
    return list(rr.chunk.RrdReader(rrd).stream())


def _column(chunks, entity: str, name: str):
    """Rows of one component column of ``entity`` over its temporal chunks, sorted by sim_time."""
    rows = []
    for c in chunks:
        if c.entity_path != "/" + entity or c.is_static:
            continue
        rb = c.to_record_batch()
        if name not in rb.schema.names:
            continue
        t_ns = rb.column("sim_time").cast("int64").to_pylist()
        rows += zip(t_ns, rb.column(name).to_pylist(), strict=True)
    return sorted(rows, key=lambda r: r[0])


def _expected_runs(seg_id, pos, ang):
    """Independent reference: tow polylines (y up) per run of consecutive ids."""
    runs, cur = [], []
    for k, i in enumerate(seg_id):
        u = np.array([np.cos(ang[k]), np.sin(ang[k])]) * L / 2
        tail, head = pos[k] - u, pos[k] + u
        if cur and i == seg_id[k - 1] + 1:
            cur[-1] = (cur[-1] + tail) / 2
        else:
            if cur:
                runs.append(np.array(cur))
            cur = [tail]
        cur.append(head)
    runs.append(np.array(cur))
    return runs


def _merge_strips(strips):
    """Join strips that continue one another (a colour-band break shares its joint point)."""
    runs = []
    for s in strips:
        s = np.asarray(s, dtype=np.float64)
        if runs and np.allclose(runs[-1][-1], s[0], atol=1e-7):
            runs[-1] = np.vstack([runs[-1], s[1:]])
        else:
            runs.append(s)
    return runs


def test_recording_read_back_matches_run_file(tmp_path):
    h5 = write_fake_run(str(tmp_path / "run.h5"))
    analysis = {
        "bed_tilt": {
            "deg_mean": 2.0,
            "deg_series_t": [0.0, 0.1, 0.3],
            "deg_series": [0.0, 1.5, 3.0],
        }
    }
    rrd = str(tmp_path / "run.rrd")
    info = record_from_runfile(h5, rrd, analysis)
    assert info["n_frames"] == N_FRAMES and info["status"] == "complete"

    # rerun's CLI accepts the file
    exe = rerun_executable()
    assert exe, "the rerun executable of rerun-sdk is not installed"
    out = subprocess.run([exe, "rrd", "verify", rrd], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr

    chunks = _chunks(rrd)
    paths = {c.entity_path for c in chunks}
    expected = {
        "/box/tow",
        "/box/walls/outer",
        "/box/walls/inner",
        "/box/arm",
        "/series/stability/joint_gap_max_m",
        "/series/stability/overlap_max_m",
        "/series/dynamics/kinetic_energy_J",
        "/series/dynamics/pull_force_N",
        "/series/inventory/n_segments",
        "/series/tilt_gap/bed_tilt_deg",
    }
    assert expected <= paths
    assert {"/" + p for p in info["entity_paths"]} <= paths

    # one tow row per frame, at the frame times (sim_time is a duration in ns)
    tow = _column(chunks, bp.TOW, "LineStrips2D:strips")
    with h5py.File(h5) as f:
        assert [t for t, _ in tow] == [round(t * 1e9) for t in f["frames/time_s"][()]]
        frame = read_frame(f, 3)
        gaps = f["frames/joint_gap_max_m"][()]
        walls = f["geometry/walls/outer"][()]
    runs = _merge_strips(tow[3][1])
    want = _expected_runs(frame["seg_id"], frame["position_m"], frame["angle_rad"])
    assert len(runs) == len(want) == 2  # id 3 removed: the strip breaks there
    for got, ref in zip(runs, want, strict=True):
        np.testing.assert_allclose(got * [1, -1], ref, atol=2e-6)

    # the walls are static, the stability guard series equal the frames' stats
    wall = [c for c in chunks if c.entity_path == "/box/walls/outer" and c.is_static]
    strip = wall[0].to_record_batch().column("LineStrips2D:strips").to_pylist()[0][0]
    np.testing.assert_allclose(np.array(strip) * [1, -1], walls, atol=1e-6)
    gap = _column(chunks, "series/stability/joint_gap_max_m", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for _, v in gap], gaps)
    tilt = _column(chunks, "series/tilt_gap/bed_tilt_deg", "Scalars:scalars")
    assert [v[0] for _, v in tilt] == [0.0, 1.5, 3.0]
    # the default blueprint travels with the recording
    assert rr.chunk.RrdReader(rrd).blueprints()


def test_stored_analysis_beside_the_run_file_and_none(tmp_path):
    from plaiting.analysis.stored import write_analysis

    h5 = write_fake_run(str(tmp_path / "run.h5"))
    info = record_from_runfile(h5, str(tmp_path / "a.rrd"))
    assert info["analysis_series"] == []
    write_analysis(h5, {"inner_gap": {"max_m_series_t": [0, 1], "max_m_series": [0.0, 0.01]}})
    info = record_from_runfile(h5, str(tmp_path / "b.rrd"))
    assert info["analysis_series"] == ["inner_gap_max_m"]
    assert "/series/tilt_gap/inner_gap_max_m" in {c.entity_path for c in _chunks(info["rrd_path"])}


def test_killed_run_partial_file(tmp_path):
    # a run killed while writing leaves <name>.partial with status 'running'
    script = textwrap.dedent(f"""
        import os, sys
        sys.path.insert(0, {os.path.dirname(__file__)!r})
        import conftest as t
        t.write_fake_run({str(tmp_path / "run.h5")!r}, close=False)
        os._exit(9)
    """)
    subprocess.run([sys.executable, "-c", script], check=False, timeout=60)
    assert os.path.exists(tmp_path / "run.h5.partial")
    info = record_from_runfile(str(tmp_path / "run.h5"), str(tmp_path / "run.rrd"))
    assert info["status"] == "running"
    assert info["n_frames"] == N_FRAMES
    assert len(_column(_chunks(info["rrd_path"]), bp.TOW, "LineStrips2D:strips")) == N_FRAMES


def test_lookup3_matches_hdf5_superblock_checksum(tmp_path):
    with h5py.File(tmp_path / "x.h5", "w", libver="latest"):
        pass
    head = (tmp_path / "x.h5").read_bytes()[:48]
    assert _lookup3(head[:44]).to_bytes(4, "little") == head[44:48]


def test_online_overlays_are_cleared_when_absent(tmp_path):
    rrd = str(tmp_path / "on.rrd")
    ids, pos, ang, n = fake_chain(0)
    with Recorder(
        rrd,
        {"inlet_height_m": 0.5, "width_m": 0.1},
        {"outer": np.array([[0, 0], [1, 0]])},
        L,
        0.003,
        laid_time_span_s=10.0,
        layer_period_s=1.0,
    ) as rec:
        extras = {
            "arm_x_m": -0.15,
            "feed_point": [-0.15, 0.45],
            "nip_point": [0.15, 0.3],
            "bed_points": [[-0.2, 0.1], [-0.15, 0.11], [-0.1, 0.12]],
            "tilt_line": [[-0.2, 0.1], [-0.1, 0.12]],
            "gap_segments": [np.array([[0.1, 0.0], [0.12, -0.05], [0.1, -0.1]])],
        }
        rec.log_frame(0.0, 0, ids, pos, ang, np.arange(n) * 0.5, extras, {"overlap_max_m": 1e-4})
        rec.log_frame(0.1, 10, ids, pos, ang, np.arange(n) * 0.5, {}, {"joint_gap_max_m": 1e-5})
        rec.log_series(
            {
                "time_s": np.arange(5.0),
                "step": np.arange(5),
                "bed_tilt_deg": np.ones(5),
                "pull_force_N": np.array([1, np.nan, 2, 3, 4.0]),
            }
        )
    chunks = _chunks(rrd)
    paths = {c.entity_path for c in chunks}
    for p in (bp.ARM, bp.FEED_POINT, bp.NIP, bp.BED_SURFACE, bp.TILT_LINE, bp.INNER_GAP):
        assert "/" + p in paths
    assert [t for t, _ in _column(chunks, bp.TILT_LINE, "LineStrips2D:strips")] == [0]
    cleared = _column(chunks, bp.TILT_LINE, "Clear:is_recursive")
    assert cleared == [(100_000_000, [False])]  # absent from frame 2: cleared there
    force = _column(chunks, "series/dynamics/pull_force_N", "Scalars:scalars")
    assert len(force) == 4  # the NaN row is skipped
    joint = _column(chunks, "series/stability/joint_gap_max_m", "Scalars:scalars")
    assert [v for _, v in joint] == [[1e-5]]  # NaN at frame 1 skipped


def test_tow_polyline_breaks_at_gaps_and_bands():
    ids = np.array([0, 1, 2, 4, 5])
    pos = np.c_[np.arange(5) * L, np.zeros(5)]
    ang = np.zeros(5)
    pts, off, first = tow_polyline(ids, pos, ang, L, band=np.array([0, 0, 1, 1, 1]))
    assert list(first) == [0, 2, 3] and list(np.diff(off)) == [3, 2, 3]
    assert len(pts) == len(ids) + len(first)


def test_view_without_display_prints_how(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    h5 = write_fake_run(str(tmp_path / "run.h5"))
    rrd = view(h5)
    assert rrd == str(tmp_path / "run.rrd") and os.path.exists(rrd)
    out = capsys.readouterr().out
    assert f"rerun {rrd}" in out
    assert f"frames to {os.path.abspath(rrd)}" in out  # says where it wrote the recording
    view(h5)
    assert f"using the recording {os.path.abspath(rrd)}" in capsys.readouterr().out


@pytest.mark.parametrize("n", [0, 1])
def test_tiny_frames(tmp_path, n):
    with Recorder(str(tmp_path / "t.rrd"), {}, {}, L, 0.003) as rec:
        rec.log_frame(0.0, 0, np.arange(n), np.zeros((n, 2)), np.zeros(n), np.zeros(n))
    assert os.path.getsize(tmp_path / "t.rrd") > 0


def test_analysis_series_names_follow_the_analyse_json():
    analysis = {
        "bed_tilt": {
            "deg_mean": 1.0,
            "deg_series_t": [0, 1],
            "deg_series": [1, 2],
            "height_series_m": [0.1, 0.2],
        },
        "inner_gap": {
            "series_t": [0, 1, 2],
            "max_m_series": [0, 1, 2],
            "fraction_of_bend_series": [0.1, 0.2, None],
        },
        "run": {"steps": 10},
    }
    got = analysis_series(analysis)
    assert sorted(got) == [
        "bed_tilt_deg",
        "bed_tilt_height_m",
        "inner_gap_fraction_of_bend",
        "inner_gap_max_m",
    ]
    assert np.isnan(got["inner_gap_fraction_of_bend"][1][2])


def test_gap_outline_follows_the_inner_wall():
    a = 0.1
    u = (np.arange(8) + 0.5) * (np.pi * a / 8)
    c = np.array([np.inf, 0, 0.02, 0.02, 0, 0, 0.01, np.inf])
    outlines = gap_outlines(u, c, a, contact_tol_m=0.003)
    assert [len(o) for o in outlines] == [5, 3]
    r = np.hypot(*outlines[0].T)
    np.testing.assert_allclose(sorted(r)[:3], a)  # wall points on r = a (closed: one twice)
    np.testing.assert_allclose(sorted(r)[3:], a + 0.02)
    assert (outlines[0][:, 1] < 0).all()  # in the bend, below y = 0


def test_record_with_computed_overlays(tmp_path):
    pytest.importorskip("plaiting.analysis.bed_tilt")
    pytest.importorskip("plaiting.analysis.inner_gap")
    geometry = {
        "width_m": 0.1,
        "inner_radius_m": 0.1,
        "outer_radius_m": 0.2,
        "inlet_height_m": 0.5,
        "outlet_height_m": 0.5,
        "depth_m": 0.1,
    }
    xy = [(x, y) for x in np.arange(0.105, 0.2, 0.01) for y in np.arange(0.0015, 0.04, 0.003)]
    xy += [
        (r * np.cos(t), r * np.sin(t))
        for t in np.linspace(-3.1, -0.05, 60)
        for r in np.arange(0.115, 0.2, 0.003)
    ]
    pos = np.array(xy)
    w = RunFileWriter(
        str(tmp_path / "bed.h5"),
        scenario_toml="",
        seed=0,
        versions={},
        geometry_attrs=geometry,
        walls=[],
        tow_attrs={"segment_length_m": L, "thickness_m": 0.003, "segment_mass_kg": 1e-4},
        series_names=SERIES_NAMES,
    )
    n = len(pos)
    w.write_tow(np.zeros(n), np.zeros(n), np.full(n, np.nan), np.zeros(n))
    w.write_frame(0.0, 0, np.arange(n), pos, np.zeros(n), np.zeros((n, 2)), {})
    w.close("complete")
    info = record_from_runfile(str(tmp_path / "bed.h5"), str(tmp_path / "bed.rrd"), overlays=True)
    paths = {c.entity_path for c in _chunks(info["rrd_path"])}
    assert {"/" + bp.BED_SURFACE, "/" + bp.TILT_LINE, "/" + bp.INNER_GAP} <= paths


def test_jbox_run_records_while_running(tmp_path):
    cli = pytest.importorskip("plaiting.cli")
    run = pytest.importorskip("plaiting.sim.run_loop")
    from plaiting.recording.online import make_recorder

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    args = argparse.Namespace(
        scenario=os.path.join(root, "scenarios", "scaled_box.toml"), set=[], seed=None, sim_time=1.0
    )
    model = cli._load_model(args)
    rrd = str(tmp_path / "run.rrd")
    inner = make_recorder(rrd, model)

    res = run.execute(model, str(tmp_path / "run.h5"), recorder=inner)
    chunks = _chunks(rrd)
    paths = {c.entity_path for c in chunks}
    assert {
        "/box/tow",
        "/box/arm/feed_point",
        "/box/puller/nip",
        "/series/stability/joint_gap_max_m",
        "/series/dynamics/pull_force_N",
    } <= paths
    with h5py.File(res.path) as f:
        n_frames = len(f["frames/time_s"])
    assert len(_column(chunks, bp.TOW, "LineStrips2D:strips")) == n_frames
