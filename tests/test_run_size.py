"""A run whose file will not fit on its disk is refused before the first step: exit 2, one
line with the estimate and the free space, nothing written. The estimate is checked against
the size of real run files."""

from __future__ import annotations

import os

import pytest

from plaiting.cli import main
from plaiting.sim.run_loop import load_model
from plaiting.sim.run_size import estimate_bytes


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: ")
    return lines[0]


def test_a_run_that_would_fill_the_disk_is_refused_up_front(small_scenario, tmp_path, capsys):
    out = tmp_path / "r.h5"
    argv = ["run", str(small_scenario), "-o", str(out), "--sim-time", "1e5",
            "--set", "run.frame_interval_s=0.0008", "--quiet"]
    assert main(argv) == 2
    line = _one_line(capsys.readouterr().err)
    assert "would not fit" in line and "estimated" in line and "free in" in line, line
    assert "run.frame_interval_s" in line
    assert sorted(os.listdir(tmp_path)) == ["small.toml"]


def test_force_does_not_delete_a_stopped_run_before_refusing(small_scenario, tmp_path, capsys):
    out = tmp_path / "r.h5"
    for s in (".partial", ".ckpt"):
        (tmp_path / f"r.h5{s}").write_bytes(b"kept")
    assert main(["run", str(small_scenario), "-o", str(out), "--sim-time", "1e5", "--force",
                 "--set", "run.frame_interval_s=0.0008", "--quiet"]) == 2
    assert "would not fit" in _one_line(capsys.readouterr().err)
    assert (tmp_path / "r.h5.partial").read_bytes() == (tmp_path / "r.h5.ckpt").read_bytes() \
        == b"kept"


def test_a_small_free_space_refuses_what_a_large_one_allows(small_scenario, small_fs, capsys):
    from tests.conftest import fill_fs

    model = load_model(small_scenario, sim_time_s=0.6)
    need = estimate_bytes(model)
    fill_fs(small_fs, int(0.8 * need))
    argv = ["run", str(small_scenario), "-o", str(small_fs / "r.h5"), "--sim-time", "0.6",
            "--quiet"]
    assert main(argv) == 2
    assert "would not fit" in _one_line(capsys.readouterr().err)
    assert sorted(os.listdir(small_fs)) == ["filler"]
    os.remove(small_fs / "filler")
    assert main(argv) == 0


@pytest.mark.parametrize("sim_time", [0.6, 2.0])
def test_estimate_is_near_the_real_size(small_scenario, tmp_path, sim_time):
    out = tmp_path / "r.h5"
    assert main(["run", str(small_scenario), "-o", str(out), "--sim-time", str(sim_time),
                 "--quiet"]) == 0
    est = estimate_bytes(load_model(small_scenario, sim_time_s=sim_time))
    assert 0.8 < est / os.path.getsize(out) < 1.5, (est, os.path.getsize(out))


def test_estimate_grows_with_frames_and_is_bounded_by_the_box(small_scenario):
    base = estimate_bytes(load_model(small_scenario, sim_time_s=100.0))
    dense = estimate_bytes(load_model(small_scenario, ["run.frame_interval_s=0.05"],
                                      sim_time_s=100.0))
    assert dense > 3 * base  # 5 x the frames (the per-step series stay)
    full = estimate_bytes(load_model(small_scenario, sim_time_s=1000.0))  # full at 67 s
    longer = estimate_bytes(load_model(small_scenario, sim_time_s=10000.0))
    assert longer < 10.5 * full  # the box is full: rows per frame stop growing
