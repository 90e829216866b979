"""A complete run file is never written again: ``analyse --store`` writes beside it
(``RUN.h5.analysis.json``, a temporary name renamed), so a kill or a full disk leaves the run
file bit for bit as it was; a stored analysis carries what it analysed and is ignored once the
run file no longer matches it (a resume, a re-run); an old file's in-file ``/analysis`` still
analyses.

The many-kill loop (30 SIGKILLs at random moments) is behind the ``faults`` marker; the
default run kills twice.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from plaiting.analysis.run_metrics import stored_metrics
from plaiting.analysis.stored import analysis_path, read_stored
from plaiting.cli import main
from tests.conftest import as_schema, fill_fs, kill_loop


def _sha(p) -> str:
    return hashlib.sha256(open(p, "rb").read()).hexdigest()


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: ")
    return lines[0]


def _numbers(d: dict) -> dict:
    d = dict(d)
    d.pop("analysis_info", None)
    return d


def _env():
    return {**os.environ, "PYTHONPATH": os.getcwd()}


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run stopped by SIGINT after its first checkpoint: status 'interrupted', resumable."""
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("stored")
    (d / "small.toml").write_text(SMALL)
    out = d / "r.h5"
    p = subprocess.Popen([sys.executable, "-m", "plaiting.cli", "run", str(d / "small.toml"),
                          "-o", str(out), "--quiet", "--set", "run.checkpoint_interval_s=0.5"],
                         env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not os.path.exists(f"{out}.ckpt") and time.time() - t0 < 120:
        time.sleep(0.005)
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 130, err[-2000:]
    with h5py.File(out) as f:
        assert f.attrs["status"] == "interrupted"
    return out


def _copy_run(src, d):
    for suffix in ("", ".ckpt"):
        if os.path.exists(f"{src}{suffix}"):
            shutil.copyfile(f"{src}{suffix}", d / f"r.h5{suffix}")
    return d / "r.h5"


def test_store_never_writes_the_run_file(interrupted, tmp_path, capsys):
    run = _copy_run(interrupted, tmp_path)
    before = _sha(run)
    assert main(["analyse", str(run), "--store", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert _sha(run) == before
    doc = read_stored(run)
    assert doc is not None and doc["analysed"]["status"] == "interrupted"
    assert _numbers(doc["metrics"]) == _numbers(printed)
    with h5py.File(run) as f:
        assert "analysis" not in f
        assert doc["analysed"]["n_frames"] == f["frames/time_s"].shape[0]
    assert sorted(os.listdir(tmp_path)) == ["r.h5", "r.h5.analysis.json", "r.h5.ckpt"]


def test_stale_analysis_after_resume_is_not_reported(interrupted, tmp_path, capsys):
    """The issue's case: analyse --store an interrupted run, resume it to the end, report."""
    run = _copy_run(interrupted, tmp_path)
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    capsys.readouterr()
    old = read_stored(run)["metrics"]
    assert old["run"]["status"] == "interrupted"
    assert main(["resume", str(run), "--quiet"]) == 0
    assert stored_metrics(run, ["bed_tilt"]) is None  # no longer what the file holds
    rep = tmp_path / "rep"
    assert main(["report", str(run), "-o", str(rep), "--quiet"]) == 0
    nums = json.loads((rep / "report.json").read_text())
    with h5py.File(run) as f:
        assert nums["metrics"]["run"]["status"] == f.attrs["status"] == "complete"
        assert nums["metrics"]["run"]["steps"] == int(f.attrs["steps"]) == 2500
    assert "Status complete: 2 s simulated" in (rep / "index.html").read_text()
    # storing again replaces the stale one, and that one is used
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    assert stored_metrics(run, ["bed_tilt"])["run"]["status"] == "complete"


def test_a_stored_analysis_of_another_file_is_ignored(interrupted, tmp_path, capsys):
    run = _copy_run(interrupted, tmp_path)
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    assert stored_metrics(run, []) is not None
    doc = read_stored(run)
    for key, value in (("steps", 1), ("frames_sha256", "0" * 64), ("status", "complete"),
                       ("meta_sha256", "")):
        edited = {**doc, "analysed": {**doc["analysed"], key: value}}
        with open(analysis_path(run), "w") as fh:
            json.dump(edited, fh)
        assert stored_metrics(run, []) is None, key
    for text in ("", "{not json", json.dumps({"format": "other"})):
        with open(analysis_path(run), "w") as fh:
            fh.write(text)
        assert stored_metrics(run, []) is None
        assert main(["report", str(run), "-o", str(tmp_path / f"rep{len(text)}"), "-q"]) == 0


def _old_style_analysis(path, metrics: dict) -> None:
    """An /analysis group inside the run file, as earlier versions wrote it."""
    with h5py.File(path, "a") as f:
        g = f.create_group("analysis")
        g.attrs["metrics_json"] = json.dumps({k: v for k, v in metrics.items()
                                              if not isinstance(v, list)}, default=str)
        g.create_dataset("metrics_json", data=json.dumps(metrics))
        g.require_group("bed_tilt").create_dataset("deg_series", data=np.zeros(3))


def test_old_file_with_an_in_file_analysis_still_analyses(interrupted, tmp_path, capsys):
    run = _copy_run(interrupted, tmp_path)
    assert main(["analyse", str(run), "--json"]) == 0
    want = _numbers(json.loads(capsys.readouterr().out))
    with h5py.File(run, "r+") as f:
        as_schema(f, 2)
    fake = {**want, "run": {**want["run"], "status": "complete", "steps": 99999}}
    _old_style_analysis(run, fake)
    assert main(["analyse", str(run), "--json"]) == 0
    assert _numbers(json.loads(capsys.readouterr().out)) == want
    assert stored_metrics(run, []) is None  # it says nothing of what it analysed: not used
    rep = tmp_path / "rep"
    assert main(["report", str(run), "-o", str(rep), "-q"]) == 0
    assert json.loads((rep / "report.json").read_text())["metrics"]["run"]["steps"] != 99999
    before = _sha(run)
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    assert _sha(run) == before and stored_metrics(run, [])["run"] == want["run"]


def test_store_refuses_an_unfinished_run_and_a_special_destination(interrupted, tmp_path,
                                                                   capsys):
    run = _copy_run(interrupted, tmp_path)
    os.rename(run, f"{run}.partial")
    assert main(["analyse", f"{run}.partial", "--store"]) == 2
    assert "unfinished run" in _one_line(capsys.readouterr().err)
    os.rename(f"{run}.partial", run)
    os.mkfifo(analysis_path(run))
    assert main(["analyse", str(run), "--store"]) == 2
    assert "a FIFO" in _one_line(capsys.readouterr().err)


def test_store_on_a_full_disk_keeps_the_run_file(interrupted, small_fs, capsys):
    run = _copy_run(interrupted, small_fs)
    before = _sha(run)
    filler = fill_fs(small_fs, 0)
    assert main(["analyse", str(run), "--store", "--json"]) == 1
    cap = capsys.readouterr()
    line = _one_line(cap.err)
    assert "disk full" in line and "not stored" in line and "run file is unchanged" in line
    assert json.loads(cap.out)["run"]["status"] == "interrupted"  # printed all the same
    assert _sha(run) == before
    assert sorted(os.listdir(small_fs)) == ["filler", "r.h5", "r.h5.ckpt"]
    filler.unlink()
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    assert stored_metrics(run, []) is not None


def _timed(argv) -> float:
    t0 = time.time()
    r = subprocess.run([sys.executable, "-m", "plaiting.cli", *argv], env=_env(),
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    return time.time() - t0


def _analyse_store_kills(interrupted, tmp_path, n):
    run = _copy_run(interrupted, tmp_path)
    before = _sha(run)
    argv = ["analyse", str(run), "--store", "-q"]
    duration = _timed(argv)
    want = _numbers(read_stored(run)["metrics"])
    os.remove(analysis_path(run))

    def check(i):
        assert _sha(run) == before, f"kill {i} changed the run file"
        doc = read_stored(run)
        if os.path.exists(analysis_path(run)):
            assert doc is not None, f"kill {i} left a damaged stored analysis"
            assert _numbers(doc["metrics"]) == want
        assert main(["analyse", str(run), "--only", "run"]) == 0  # still reads
        if i % 3 == 2:  # sometimes a stored analysis is there when the next kill comes
            assert main(["analyse", str(run), "--store", "-q"]) == 0

    kill_loop(argv, check, n, 7, duration)
    assert main(["analyse", str(run), "--store", "-q"]) == 0
    assert sorted(os.listdir(tmp_path)) == ["r.h5", "r.h5.analysis.json", "r.h5.ckpt"]


def test_kills_during_analyse_store_few(interrupted, tmp_path, capsys):
    _analyse_store_kills(interrupted, tmp_path, 2)


@pytest.mark.faults
def test_kills_during_analyse_store_many(interrupted, tmp_path, capsys):
    _analyse_store_kills(interrupted, tmp_path, 30)
