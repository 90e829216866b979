"""Readers do not trust their input: every damaged or foreign run file, for every command
that reads one, is exit 2 and one line ``error: <file> is not a readable jbox run file
(<what>): <fix>``, with no output made; checkpoints resume only into their own run.
"""

from __future__ import annotations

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

from plaiting.cli import main
from tests.conftest import kill_after_first_checkpoint

SETS = ["--set", "run.checkpoint_interval_s=0.25", "--sim-time", "3.0", "--quiet"]


def _one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith("error: ")
    return lines[0]


def _jbox(*args):
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    return subprocess.Popen([sys.executable, "-m", "plaiting.cli", *args], env=env,
                            stderr=subprocess.PIPE, stdout=subprocess.PIPE, text=True)


def _killed_run(scenario, out, extra=()):
    """A run SIGKILLed after its first checkpoint: OUT.partial and OUT.ckpt."""
    env = {**os.environ, "PYTHONPATH": os.getcwd()}
    kill_after_first_checkpoint(out, scenario, *SETS, *extra, env=env)
    ck = str(out) + ".ckpt"
    assert os.path.exists(ck) and os.path.exists(str(out) + ".partial")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("faults")
    scn = d / "small.toml"
    scn.write_text(SMALL)
    assert main(["run", str(scn), "-o", str(d / "good.h5"), "--sim-time", "1.0",
                 "--quiet"]) == 0
    _killed_run(scn, d / "k1.h5")
    _killed_run(scn, d / "k2.h5", ["--seed", "5"])
    return d


def _flip_data_byte(path):
    with h5py.File(path, "r") as f:
        ds = f["frames/position_m"]
        assert ds.fletcher32, "run files carry checksums"
        off = ds.id.get_chunk_info(0).byte_offset
    with open(path, "r+b") as fh:
        fh.seek(off + 40)
        b = fh.read(1)
        fh.seek(off + 40)
        fh.write(bytes([b[0] ^ 0x10]))


def _edit(path, fn):
    with h5py.File(path, "r+") as f:
        fn(f)


def _set_count(f):
    f["frames/count"][-1] = 10**9


def _set_start(f):
    s = f["frames/start"][:]
    s[1] = s[2]
    f["frames/start"][:] = s


def _schema_only(path):
    os.remove(path)
    with h5py.File(path, "w") as f:
        f.attrs["schema_version"] = 1


def _other_hdf5(path):
    os.remove(path)
    with h5py.File(path, "w") as f:
        f["x"] = np.arange(10)


def _directory(path):
    os.remove(path)
    os.mkdir(path)


def _edit_scenario(f):  # valid TOML, another number: what a flipped attribute byte does
    text = f.attrs["scenario_toml"]
    f.attrs["scenario_toml"] = text.replace("period_s = 2.0", "period_s = 3.0")
    assert f.attrs["scenario_toml"] != text


CORRUPT = {
    "truncated": lambda p: os.truncate(p, os.path.getsize(p) // 2),
    "empty": lambda p: os.truncate(p, 0),
    "text": lambda p: open(p, "w").write("this is not HDF5\n"),
    "directory": _directory,
    "other HDF5": _other_hdf5,
    "schema only": _schema_only,
    "missing dataset": lambda p: _edit(p, lambda f: f.__delitem__("frames/position_m")),
    "schema 99": lambda p: _edit(p, lambda f: f.attrs.__setitem__("schema_version", 99)),
    "schema 'one'": lambda p: _edit(p, lambda f: f.attrs.__setitem__("schema_version", "one")),
    "count past rows": lambda p: _edit(p, _set_count),
    "start not contiguous": lambda p: _edit(p, _set_start),
    "data byte flip": _flip_data_byte,
    "stored scenario changed": lambda p: _edit(p, _edit_scenario),
}


@pytest.mark.parametrize("case", list(CORRUPT))
def test_every_reader_refuses_a_damaged_run_file(runs, tmp_path, capsys, case):
    bad = tmp_path / "bad.h5"
    shutil.copyfile(runs / "good.h5", bad)
    CORRUPT[case](str(bad))
    for argv, out in ((["analyse", str(bad)], None),
                      (["record", str(bad), "-o", str(tmp_path / "x.rrd")], tmp_path / "x.rrd"),
                      (["report", str(bad), "-o", str(tmp_path / "rep")], tmp_path / "rep")):
        assert main(argv) == 2, (case, argv)
        line = _one_line(capsys.readouterr().err)
        if case == "directory" and argv[0] == "report":  # a folder is read as a sweep's
            assert "no sweep summary" in line
        else:
            assert f"{bad} is not a readable jbox run file (" in line, line
        assert out is None or not out.exists(), (case, argv)


def test_schema_refusal_lists_the_readable_versions(runs, tmp_path, capsys):
    from dem.io.reader import READABLE_SCHEMAS

    bad = tmp_path / "bad.h5"
    shutil.copyfile(runs / "good.h5", bad)
    CORRUPT["schema 99"](str(bad))
    assert main(["analyse", str(bad)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "schema_version 99" in line
    assert ", ".join(map(str, READABLE_SCHEMAS)) in line


def _copy_killed(runs, tmp_path, name="k1"):
    for suffix in (".partial", ".ckpt"):
        shutil.copyfile(runs / f"{name}.h5{suffix}", tmp_path / f"r.h5{suffix}")
    return tmp_path / "r.h5"


@pytest.mark.parametrize("case", ["truncated", "schema 99", "count past rows"])
def test_resume_refuses_a_damaged_run_file(runs, tmp_path, capsys, case):
    out = _copy_killed(runs, tmp_path)
    CORRUPT[case](str(out) + ".partial")
    before = (tmp_path / "r.h5.partial").read_bytes()
    assert main(["resume", str(out)]) == 2
    assert "is not a readable jbox run file" in _one_line(capsys.readouterr().err)
    assert (tmp_path / "r.h5.partial").read_bytes() == before


@pytest.mark.parametrize("case", ["garbage", "truncated", "empty", "other run"])
def test_resume_refuses_a_bad_checkpoint(runs, tmp_path, capsys, case):
    out = _copy_killed(runs, tmp_path)
    ck = tmp_path / "r.h5.ckpt"
    if case == "garbage":
        ck.write_bytes(os.urandom(5000))
    elif case == "truncated":
        os.truncate(ck, ck.stat().st_size // 2)
    elif case == "empty":
        os.truncate(ck, 0)
    else:  # a whole, valid checkpoint of another run (seed 5) beside this run's file
        shutil.copyfile(runs / "k2.h5.ckpt", ck)
    before = (tmp_path / "r.h5.partial").read_bytes()
    assert main(["resume", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "checkpoint" in line
    if case == "other run":
        assert "another run" in line
    assert (tmp_path / "r.h5.partial").read_bytes() == before


def test_resume_of_a_good_pair_still_works(runs, tmp_path):
    out = _copy_killed(runs, tmp_path, "k2")
    assert main(["resume", str(out), "--quiet"]) == 0
    with h5py.File(out) as f:
        assert f.attrs["status"] == "complete"


def test_report_checks_every_input_before_making_its_folder(runs, tmp_path, capsys):
    bad = tmp_path / "bad.txt"
    bad.write_text("x")
    rep = tmp_path / "rep"
    assert main(["report", str(runs / "good.h5"), str(bad), "-o", str(rep)]) == 2
    _one_line(capsys.readouterr().err)
    assert not rep.exists()
    assert main(["report", str(runs / "good.h5"), str(tmp_path / "missing.h5"),
                 "-o", str(rep)]) == 2
    _one_line(capsys.readouterr().err)
    assert not rep.exists()


def _interpreter_start_s() -> float:
    """Wall time this machine takes to start a bare interpreter (its own site import), the
    longest of three: a signal before that is the interpreter's, not jbox's (Python stops
    with 'Fatal Python error: init_import_site')."""
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], check=True)
        times.append(time.perf_counter() - t0)
    return max(times)


@pytest.mark.parametrize("delay_s", [0.1, 0.2, 0.35, 0.6, 1.0, 1.5])
def test_sigint_at_any_moment_is_one_line_and_130(small_scenario, tmp_path, delay_s):
    """Any moment once the interpreter runs: ``delay_s`` after its start-up time."""
    out = tmp_path / "r.h5"
    boot = _interpreter_start_s()
    proc = _jbox("run", str(small_scenario), "-o", str(out), "--sim-time", "30", "--quiet",
                 "--set", "run.checkpoint_interval_s=0.5")
    time.sleep(boot + delay_s)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-2000:]
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in err, err[-2000:]
    resumable = os.path.exists(str(out) + ".ckpt")
    if resumable:
        assert f"jbox resume {out}" in lines[0]
    else:
        assert "cannot be resumed" in lines[0]


def _ckpt_frames(ck) -> int:
    from plaiting.sim.checkpoint import read_header

    try:
        return read_header(str(ck)[: -len(".ckpt")])[0]["progress"]["frames"]
    except Exception:  # noqa: BLE001 - being rewritten
        return 0


def test_resume_refuses_a_sibling_checkpoint_that_is_ahead(runs, tmp_path, capsys):
    """Same scenario and seed, a checkpoint further on than this run's .partial."""
    out = _copy_killed(runs, tmp_path)
    with h5py.File(f"{out}.partial") as f:
        mine = f["frames/time_s"].shape[0]
    sib = tmp_path / "sib"
    sib.mkdir()
    sib_run = _copy_killed(runs, sib)
    p = _jbox("resume", str(sib_run), "--quiet")  # the sibling goes on, then is killed
    t0 = time.time()
    while _ckpt_frames(f"{sib_run}.ckpt") <= mine and time.time() - t0 < 120:
        time.sleep(0.005)
    p.kill()
    p.communicate()
    assert _ckpt_frames(f"{sib_run}.ckpt") > mine
    shutil.copyfile(f"{sib_run}.ckpt", f"{out}.ckpt")
    before = (tmp_path / "r.h5.partial").read_bytes()
    assert main(["resume", str(out)]) == 2
    line = _one_line(capsys.readouterr().err)
    assert "is ahead of the run file" in line and "its own checkpoint" in line, line
    assert (tmp_path / "r.h5.partial").read_bytes() == before


def test_resume_refuses_a_checkpoint_made_after_other_frames(runs, tmp_path, capsys):
    out = _copy_killed(runs, tmp_path)
    with h5py.File(f"{out}.partial", "r+") as f:
        t = f["frames/time_s"][:]
        t[0] += 1e-3  # the same number of frames, not the same frames
        f["frames/time_s"][:] = t
    assert main(["resume", str(out)]) == 2
    assert "frames it was made after are not the run file's" in _one_line(
        capsys.readouterr().err)


def test_resume_refuses_a_checkpoint_without_progress(runs, tmp_path, capsys):
    out = _copy_killed(runs, tmp_path)
    ck = tmp_path / "r.h5.ckpt"
    data = ck.read_bytes()
    magic, head, blob = data.split(b"\n", 2)
    h = json.loads(head)
    del h["progress"]
    ck.write_bytes(magic + b"\n" + json.dumps(h).encode() + b"\n" + blob)
    assert main(["resume", str(out)]) == 2
    assert "does not record which frames" in _one_line(capsys.readouterr().err)
