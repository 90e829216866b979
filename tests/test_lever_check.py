"""The lever check: a cheaper scene's figures against the full scene's, each with its band."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from plaiting.report.lever_check import TOLERANCES, Z975, compare, side, verdict


def _fig(mean, se):
    return {"mean": mean, "se": se, "n_blocks": 6}


def test_verdict_agrees_differs_and_unresolved_by_the_interval_against_the_band():
    """|d| + 1.96 s inside the band agrees, |d| - 1.96 s outside differs, else unresolved
    with the time factor that would shrink the interval into the band."""
    full = {"mean": 0.0, "se": 0.1, "n": 1}
    near = verdict(full, {"mean": 0.5, "se": 0.1, "n": 1}, 1.5, "abs")
    assert near["verdict"] == "agrees" and near["diff"] == pytest.approx(0.5)
    assert near["one_run"]
    far = verdict(full, {"mean": 3.0, "se": 0.1, "n": 1}, 1.5, "abs")
    assert far["verdict"] == "differs"
    mid = verdict(full, {"mean": 1.0, "se": 0.5, "n": 1}, 1.5, "abs")
    assert mid["verdict"] == "unresolved"
    s = mid["se"]
    assert s == pytest.approx((0.1 ** 2 + 0.5 ** 2) ** 0.5)
    # shrinking s by sqrt(more_time) puts the interval's edge exactly on the band
    assert 1.0 + Z975 * s / mid["more_time"] ** 0.5 == pytest.approx(1.5)
    # a relative band scales with the full scene's value
    rel = verdict({"mean": 10.0, "se": 0.01, "n": 1}, {"mean": 11.2, "se": 0.01, "n": 1},
                  0.1, "rel")
    assert rel["band"] == pytest.approx(1.0) and rel["verdict"] == "differs"
    assert verdict(full, {"mean": None, "se": None, "n": 0}, 1.5, "abs")["verdict"] == \
        "unmeasured"


def test_several_runs_pool_by_their_spread_not_their_time_noise():
    """Two seeds a side: the SE is the spread of the run means over sqrt(n), however small
    each run's own block SE."""
    runs = [{"figures": {k: _fig(m, 0.001) for k in TOLERANCES}} for m in (1.0, 3.0)]
    s = side(runs)["tilt_mass_deg"]
    assert s["n"] == 2 and s["mean"] == pytest.approx(2.0)
    assert s["se"] == pytest.approx(2 ** 0.5 / 2 ** 0.5)


def test_compare_stands_only_when_every_figure_agrees():
    same = [{"figures": {k: _fig(1.0, 0.001) for k in TOLERANCES}}]
    assert compare(same, same)["stands_for_full"]
    other = [{"figures": {**{k: _fig(1.0, 0.001) for k in TOLERANCES},
                          "bend_gap": _fig(1.5, 0.001)}}]
    res = compare(same, other)
    assert not res["stands_for_full"] and res["figures"]["bend_gap"]["verdict"] == "differs"


def test_lever_check_of_run_files_and_its_one_line_errors(tmp_path):
    """On two real (small, level-controlled) runs of different seeds: every figure is
    measured; a window without '@', or outside the run, is a one-line error, exit 2."""
    from conftest import SMALL_LEVEL, write_scenario

    from plaiting.sim.run_loop import execute, load_model

    scn = write_scenario(tmp_path, SMALL_LEVEL)
    runs = []
    for seed in (1, 2):
        out = str(tmp_path / f"r{seed}.h5")
        execute(load_model(scn, sim_time_s=12.0, seed=seed), out)
        runs.append(out)
    cmd = [sys.executable, "-m", "plaiting.report.lever_check"]
    r = subprocess.run(cmd + ["--full", f"{runs[0]}@0:12", "--cheap", f"{runs[1]}@0:12",
                              "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    res = json.loads(r.stdout)
    assert set(res["figures"]) == set(TOLERANCES)
    # a 12 s run of the small box has no outlet bed yet: what needs one is unmeasured
    assert set(res["unmeasured"]) <= {"tilt_mass_deg", "tilt_grid_deg", "level_m",
                                      "outlet_gap", "bend_gap"}, res["unmeasured"]
    for name in ("pull_force_N", "stored_m", "nip_ratio", "bottom_kg_per_m3", "bend_outer_N"):
        assert res["figures"][name]["full"]["mean"] is not None, name
    assert res["full"][0]["cost"]["sim_s_per_wall_h"] > 0
    for bad, what in ((runs[0], "has no window"), (f"{runs[0]}@30:40", "frames in"),
                      (f"{runs[0]}@5", "is not a window")):
        r = subprocess.run(cmd + ["--full", bad, "--cheap", f"{runs[1]}@0:12"],
                           capture_output=True, text=True)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and what in r.stderr, r.stderr


def test_the_walls_load_is_recorded_per_frame_and_balances_the_contacts(tmp_path):
    """/frames/wall_load_N holds each part's normal and shear load at the frame's step: the
    same as dem.wall_load over that step's contacts, recorded with the run (a run with
    contacts), and zero on parts no tow touches; frame_series carries it."""
    import h5py
    import numpy as np
    from conftest import SMALL_LEVEL, write_scenario

    from dem.io.runfile import read_contacts, read_wall_load
    from dem.wall_load import frame_wall_load
    from plaiting.sim.run_loop import execute, load_model
    from plaiting.sweep.entry import frame_series

    scn = write_scenario(tmp_path, SMALL_LEVEL + "\n[outputs]\ncontacts = true\n")
    out = str(tmp_path / "r.h5")
    execute(load_model(scn, sim_time_s=4.0), out)
    with h5py.File(out, "r") as f:
        load = read_wall_load(f)
        n = f["frames/time_s"].shape[0]
        assert set(load) == {ds for ds in f["geometry/walls"]}
        parts = {name: int(ds.attrs["part_index"]) for name, ds in f["geometry/walls"].items()}
        k = n - 1
        c = read_contacts(f, k)
        want = frame_wall_load({"a": c["a"], "b": c["b"], "normal": c["normal"],
                                "force_N": c["force_N"]}, max(parts.values()) + 1)
        for name, i in parts.items():
            assert load[name].shape == (n, 2)
            # the file's contacts are float32: agreement to their precision
            np.testing.assert_allclose(load[name][k], want[i], rtol=1e-4, atol=1e-5)
        touched = [name for name in parts if abs(load[name][k, 0]) > 1e-9]
        assert touched, "some wall carries the tow"
        fs = frame_series(f)
    assert len(fs["bend_outer_normal_N"]) == n
