"""Whole runs of a small box: mass balance, the run file read back with plain h5py,
determinism, and runs that are interrupted or killed leave readable files."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import h5py
import numpy as np
import pytest

from plaiting.cli import analyse_file, main
from tests.conftest import digest_run_file


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("run")
    scn = d / "small.toml"
    scn.write_text(SMALL)
    out = d / "run.h5"
    assert main(["run", str(scn), "-o", str(out), "--quiet"]) == 0
    return out


def test_layout_read_back_with_plain_h5py(small_run):
    with h5py.File(small_run, "r") as f:
        # 2: checksums, /tow covers every id; 3: every attribute checksummed, series named
        assert f.attrs["schema_version"] == 3
        assert json.loads(f.attrs["series_names"])[0] == "time_s"
        assert len(f.attrs["attrs_sha256"]) == 64 and len(f.attrs["meta_sha256"]) == 64
        assert f.attrs["status"] == "complete"
        scn = tomllib.loads(f.attrs["scenario_toml"])
        assert scn["jbox"]["width_m"] == 0.15 and scn["solver"]["iterations"] == 10
        assert f.attrs["seed"] == 1
        assert "pymunk" in json.loads(f.attrs["versions"])
        walls = f["geometry/walls"]
        assert set(walls) == {"inlet_inner", "inlet_outer", "bend_inner", "bend_outer",
                              "outlet_inner", "outlet_outer"}
        assert walls["inlet_inner"].shape[1] == 2
        fr = f["frames"]
        nf = fr["time_s"].shape[0]
        assert nf == 8  # 2 s at 0.25 s
        # frames at the steps nearest to each 0.25 s (dt = 0.8 ms)
        np.testing.assert_allclose(fr["time_s"][:], np.arange(1, 9) * 0.25, atol=0.0004 + 1e-12)
        assert fr["start"][0] == 0
        assert fr["start"][-1] + fr["count"][-1] == fr["seg_id"].shape[0]
        assert fr["position_m"].shape == (fr["seg_id"].shape[0], 2)
        assert fr["position_m"].maxshape == (None, 2) and fr["position_m"].chunks is not None
        s, n = fr["start"][-1], fr["count"][-1]
        ids = fr["seg_id"][s : s + n]
        assert np.all(np.diff(ids) > 0)
        tow = f["tow"]
        S = tow["laid_time_s"].shape[0]
        for name in ("arc_length_m", "pulled_time_s", "rest_angle_rad"):
            assert tow[name].shape == (S,)
        assert S == ids.max() + 1  # every id of the last frame indexes the tow arrays
        assert np.isnan(tow["laid_time_s"][S - 1])  # the segment still in the nozzle
        assert np.all(np.isfinite(tow["laid_time_s"][: S - 1]))
        np.testing.assert_allclose(tow["arc_length_m"][:], (np.arange(S) + 0.5) * 0.01)
        ser = f["series"]
        T = ser["time_s"].shape[0]
        assert T == 2500
        for name in ("n_segments", "arm_x_m", "kinetic_energy_J", "pull_force_N"):
            assert ser[name].shape == (T,) and np.all(np.isfinite(ser[name][:]))


def test_mass_balance_to_the_segment(small_run):
    res = analyse_file(str(small_run))
    mb = res["mass_balance"]
    assert mb["lost_m"] == 0 and mb["escaped_segments"] == 0
    # emitted = U x feed time to within one segment
    assert abs(mb["emitted_m"] - 0.5 * 2.0) <= 0.01 + 1e-9
    assert abs(mb["emitted_m"] - mb["in_box_m"] - mb["pulled_m"]) < 1e-9
    st = res["stability"]
    assert st["nan_steps"] == 0 and st["energy_ratio"] < 1
    assert res["run"]["steps"] == 2500 and res["run"]["segment_steps_per_s"] > 0


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "plaiting.cli", *map(str, args)],
                          capture_output=True, text=True, **kw)


def test_same_seed_same_numbers_and_other_seed_differs(small_scenario, tmp_path):
    outs = []
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        out = tmp_path / f"{name}.h5"
        p = _cli("run", small_scenario, "-o", out, "--seed", seed, "--sim-time", 1.0, "--quiet")
        assert p.returncode == 0, p.stderr
        outs.append(digest_run_file(out))
    assert outs[0] == outs[1]
    assert outs[0] != outs[2]


def _start_run(small_scenario, out, *more):
    return subprocess.Popen([sys.executable, "-m", "plaiting.cli", "run", str(small_scenario),
                             "-o", str(out), "--sim-time", "200", "--quiet", *more],
                            stderr=subprocess.PIPE, text=True)


def _wait_for_frames(partial, n=2, timeout=60):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if os.path.exists(partial):
            try:
                with h5py.File(partial, "r", locking=False) as f:
                    if f["frames/time_s"].shape[0] >= n:
                        return
            except (OSError, KeyError):
                pass
        time.sleep(0.2)
    raise AssertionError("no frames written")


def test_ctrl_c_ends_cleanly_with_a_readable_file(small_scenario, tmp_path):
    out = tmp_path / "int.h5"
    log = tmp_path / "int.log"
    proc = _start_run(small_scenario, out, "--log", str(log))
    _wait_for_frames(str(out) + ".partial")
    proc.send_signal(signal.SIGINT)
    proc.wait(timeout=60)
    assert proc.returncode == 130
    # the interrupt line goes to the log file as well as to stderr
    assert re.search(r"ERROR jbox: error: interrupted at t = [\d.]+ s \(", log.read_text())
    with h5py.File(out, "r") as f:
        assert f.attrs["status"] == "interrupted"
        assert f["frames/time_s"].shape[0] >= 2
    assert analyse_file(str(out))["mass_balance"]["lost_m"] == 0


def test_killed_run_keeps_every_flushed_frame(small_scenario, tmp_path):
    out = tmp_path / "kill.h5"
    proc = _start_run(small_scenario, out)
    partial = str(out) + ".partial"
    _wait_for_frames(partial, n=3)
    proc.kill()
    proc.wait(timeout=60)
    assert not out.exists()
    with h5py.File(partial, "r") as f:
        assert f.attrs["status"] == "running"
        assert f["frames/time_s"].shape[0] >= 3
    res = analyse_file(partial)
    assert res["run"]["sim_time_s"] > 0
