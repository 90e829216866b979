"""The results ledger: entries, skip by digest, redo on change, stale fingerprints, atomic writes,
the report from the ledger alone.

One tiny sweep (two seeds of 0.5 s of the small inline scenario, a few tenths of a second per
run) is run once; each test works on its own copy of the sweep folder and ledger. Every sweep
goes to one local Dask cluster started for the module (``--scheduler``), so the workers start
once.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from plaiting.errors import InputError
from plaiting.sweep.fingerprint import current_fingerprint, fingerprint
from plaiting.sweep.ledger import (
    check_lines,
    classify,
    read_entry,
    read_ledger,
    write_json_atomic,
)
from plaiting.sweep.plan import load_sweep
from plaiting.sweep.runner import check_sweep, read_summary, run_sweep
from tests.conftest import SMALL

SWEEP = """
[sweep]
base = "small.toml"
seeds = 2
analyses = ["bed_tilt", "inner_gap"]
ledger = "results/tiny"

[sweep.set]
"run.sim_time_s" = {sim}
"""


def _plan(d: Path, sim: float = 0.5):
    (d / "small.toml").write_text(SMALL)
    (d / "s.toml").write_text(textwrap.dedent(SWEEP.format(sim=sim)))
    return load_sweep(d / "s.toml")


@pytest.fixture(scope="module")
def scheduler():
    import logging

    from distributed import LocalCluster

    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=":0", silence_logs=logging.ERROR) as cluster:
        yield cluster.scheduler_address


def _sweep(plan, out, scheduler, **kw):
    return run_sweep(plan, out, scheduler=scheduler, progress=False, **kw)


@pytest.fixture(scope="module")
def made(tmp_path_factory, scheduler):
    d = tmp_path_factory.mktemp("ledger")
    plan = _plan(d)
    res = _sweep(plan, d / "out", scheduler)
    assert res.n_run == 2 and res.n_failed == 0
    return d


@pytest.fixture
def sweep(made, tmp_path, scheduler):
    """A fresh copy of the made sweep: (folder with s.toml, sweep folder, ledger, scheduler)."""
    d = tmp_path / "w"
    shutil.copytree(made, d)
    return d, d / "out", d / "results" / "tiny", scheduler


def _mtimes(*dirs: Path) -> dict:
    return {str(p): p.stat().st_mtime_ns for d in dirs for p in d.rglob("*") if p.is_file()}


def test_entry_holds_digest_seed_series_provenance(sweep):
    d, out, led, sch = sweep
    plan = _plan(d)
    info, entries, bad = read_ledger(led)
    assert not bad and set(entries) == {r.name for r in plan.runs}
    assert info["ledger_version"] == 1 and [r["name"] for r in info["runs"]] == \
        [r.name for r in plan.runs]
    for spec in plan.runs:
        e = entries[spec.name]
        with h5py.File(out / f"{spec.name}.h5", "r") as f:
            stored = f.attrs["scenario_toml"]
            frame_t = f["frames/time_s"][:]
            force = f["series/pull_force_N"][:]
            t_ser = f["series/time_s"][:]
            versions = json.loads(f.attrs["versions"])
        # the digest of the text the run file stores is the one the plan predicted
        assert e["scenario_sha256"] == hashlib.sha256(stored.encode()).hexdigest() \
            == spec.scenario_sha256 == info["runs"][spec.index]["scenario_sha256"]
        assert e["seed"] == spec.seed and e["params"] == spec.params
        assert e["status"] == "complete" and e["steps"] == 625
        assert e["fingerprint"] == current_fingerprint()
        assert e["provenance"]["run"]["git_commit"] == versions["git_commit"]
        assert {"bed_tilt", "inner_gap", "mass_balance", "run"} <= set(e["metrics"])
        assert "deg_series" not in e["metrics"]["bed_tilt"]  # moved to the series
        fr = e["series"]["frames"]
        assert fr["t_s"] == pytest.approx(frame_t.tolist())
        # a frame's pull force: the mean over the steps since the previous frame
        k = int(np.searchsorted(t_ser, frame_t[1] + 1e-9, side="right")) - 1
        k0 = int(np.searchsorted(t_ser, frame_t[0] + 1e-9, side="right"))
        assert fr["pull_force_N"][1] == pytest.approx(float(np.mean(force[k0:k + 1])))
        assert len(e["series"]["bed_tilt"]["deg"]) == len(e["series"]["bed_tilt"]["t_s"])
        assert e["series"]["inner_gap"]["t_s"]
        # the bed's budget by half, per interval between frames (empty where no bed)
        bb = e["series"]["bed_budget"]
        assert bb["closure_m_per_s"] == 0.0 and len(bb["t_s"]) <= len(frame_t) - 1
        assert all(len(bb[k]) == len(bb["t_s"]) for k in ("rise_inner", "transfer"))
    rows = read_summary(out)
    assert all(r["source"] == "ran" and r["fingerprint"] == current_fingerprint() for r in rows)


def test_skips_by_digest_with_the_run_files_gone(sweep):
    d, out, led, sch = sweep
    for p in out.glob("*.h5"):
        p.unlink()
    before = {p.name: p.read_bytes() for p in led.glob("*.json") if p.name != "sweep.json"}
    res = _sweep(_plan(d), out, sch)
    assert res.n_skipped == 2 and res.n_run == 0 and res.n_failed == 0
    assert not list(out.glob("*.h5"))  # nothing was run
    assert {p.name: p.read_bytes() for p in led.glob("*.json") if p.name != "sweep.json"} \
        == before
    for r in read_summary(out):
        e, _ = read_entry(led / f"{r['name']}.json")
        assert r["source"] == "ledger" and r["skipped"] and r["status"] == "complete"
        assert r["run.steps"] == e["metrics"]["run"]["steps"] == 625
        assert r["scenario_sha256"] == e["scenario_sha256"]


def test_changed_set_is_refused_naming_the_runs_then_redone(sweep):
    d, out, led, sch = sweep
    plan = _plan(d, sim=0.6)  # [sweep.set] run.sim_time_s 0.5 -> 0.6
    before = _mtimes(out, led)
    with pytest.raises(InputError) as err:
        _sweep(plan, out, sch)
    line = err.value.line()
    assert "2 of 2 runs were made from another scenario" in line and "--redo-changed" in line
    assert all(r.name in line for r in plan.runs)
    assert _mtimes(out, led) == before  # refused before anything was written
    # the ledger gone, the run files still differ: refused too
    shutil.rmtree(led)
    with pytest.raises(InputError, match="its run file ran another scenario"):
        _sweep(plan, out, sch)
    res = _sweep(plan, out, sch, redo_changed=True)
    assert res.n_run == 2 and res.n_skipped == 0
    info = json.loads((out / "sweep.json").read_text())
    for spec, r in zip(plan.runs, info["runs"], strict=True):
        e, _ = read_entry(led / f"{spec.name}.json")
        assert e["steps"] == 750 and e["scenario_sha256"] == spec.scenario_sha256 \
            == r["scenario_sha256"]
        with h5py.File(out / f"{spec.name}.h5", "r") as f:
            assert int(f.attrs["steps"]) == 750
    # and a seed that differs is named as such
    e, _ = read_entry(led / f"{plan.runs[0].name}.json")
    e["seed"] = 7
    write_json_atomic(led / f"{plan.runs[0].name}.json", e)
    (out / f"{plan.runs[0].name}.h5").unlink()
    v = classify(plan, led, out, current_fingerprint())
    assert v[0].state == "differs" and "another seed" in v[0].why and v[1].state == "valid"


def test_stale_fingerprint_named_and_redone(sweep, capsys):
    d, out, led, sch = sweep
    plan = _plan(d)
    name = plan.runs[1].name
    e, _ = read_entry(led / f"{name}.json")
    e["fingerprint"] = "fp1-0000000000000000"  # as if made by code with other trajectories
    write_json_atomic(led / f"{name}.json", e)
    led_dir, verdicts = check_sweep(plan, out)
    assert led_dir == led
    assert [v.state for v in verdicts] == ["valid", "stale"]
    lines = check_lines(verdicts, led)
    assert any(line.split()[:2] == ["stale", name] and "fp1-0000000000000000" in line
               for line in lines)
    assert lines[-1] == "2 runs: 1 valid, 1 stale"
    # the command prints the same, and runs nothing
    from plaiting.cli import main

    before = _mtimes(out, led)
    assert main(["sweep", str(d / "s.toml"), "-o", str(out), "--check"]) == 0
    printed = capsys.readouterr().out
    assert f"stale     {name}" in printed and "1 valid, 1 stale" in printed
    assert _mtimes(out, led) == before
    kept = _sweep(plan, out, sch, keep_stale=True)
    assert kept.n_run == 0 and kept.n_skipped == 2
    res = _sweep(plan, out, sch)
    assert res.n_run == 1 and res.n_skipped == 1
    assert read_entry(led / f"{name}.json")[0]["fingerprint"] == current_fingerprint()


def test_complete_run_file_without_entry_is_entered_not_run(sweep):
    d, out, led, sch = sweep
    plan = _plan(d)
    name = plan.runs[0].name
    want, _ = read_entry(led / f"{name}.json")
    (led / f"{name}.json").unlink()
    (led / f"{plan.runs[1].name}.json").write_text('{"ledger_version": 1, "na')  # damaged
    h5 = out / f"{name}.h5"
    m0 = h5.stat().st_mtime_ns
    (out / f"{plan.runs[1].name}.h5").unlink()
    v = classify(plan, led, out, current_fingerprint())
    assert v[0].state == "recorded"
    assert v[1].state == "missing" and "unreadable entry" in v[1].why
    res = _sweep(plan, out, sch)
    assert res.n_entered == 1 and res.n_run == 1
    assert h5.stat().st_mtime_ns == m0  # only read
    got, _ = read_entry(led / f"{name}.json")
    assert got["fingerprint"] == current_fingerprint()  # same code made the file
    assert got["metrics"]["bed_tilt"] == want["metrics"]["bed_tilt"]
    assert read_entry(led / f"{plan.runs[1].name}.json")[0] is not None


def test_report_from_the_ledger_alone(sweep, tmp_path):
    from plaiting.report.cli import write_report

    d, out, led, sch = sweep
    plan = _plan(d)
    alone = tmp_path / "committed" / "tiny"
    shutil.copytree(led, alone)
    shutil.rmtree(d)  # no run file, no sweep folder, no scenario left
    # synthetic tilt: seed 1 at 6 deg, seed 2 at 8 deg, each + sin(t), beyond 5 deg
    t = np.linspace(0.0, 10.0, 41)
    for spec in plan.runs:
        p = alone / f"{spec.name}.json"
        e = json.loads(p.read_text())
        deg = 4.0 + 2.0 * spec.seed + np.sin(t)
        e["series"]["bed_tilt"] = {"t_s": t.tolist(), "deg": deg.tolist(),
                                   "height_m": [0.05] * len(t)}
        p.write_text(json.dumps(e))
    info = write_report([str(alone)], str(tmp_path / "rep"), threshold_deg=5.0)
    nums = json.loads((Path(info["index"]).parent / "report.json").read_text())
    assert [r["status"] for r in nums["runs"]] == ["complete", "complete"]
    exp = [float(np.mean(np.abs(4.0 + 2.0 * s + np.sin(t)))) for s in (1, 2)]
    assert nums["overall"]["abs_mean_deg"]["mean"] == pytest.approx(np.mean(exp))
    assert nums["overall"]["abs_mean_deg"]["half_width"] == pytest.approx(
        12.706205 * np.std(exp, ddof=1) / math.sqrt(2), rel=1e-5)  # t_{0.975, 1}
    assert "ledger" in Path(info["index"]).read_text()
    # a stale entry is named and left out unless asked for
    p = alone / f"{plan.runs[1].name}.json"
    e = json.loads(p.read_text())
    e["fingerprint"] = "fp1-0000000000000000"
    p.write_text(json.dumps(e))
    info = write_report([str(alone)], str(tmp_path / "rep2"))
    nums = json.loads((Path(info["index"]).parent / "report.json").read_text())
    assert [r["status"] for r in nums["runs"]] == ["complete", "stale"]
    assert any("1 entries are stale" in n and plan.runs[1].name in n for n in info["notes"])
    assert nums["overall"]["abs_mean_deg"]["n"] == 1
    info = write_report([str(alone)], str(tmp_path / "rep3"), include_stale=True)
    nums = json.loads((Path(info["index"]).parent / "report.json").read_text())
    assert nums["overall"]["abs_mean_deg"]["n"] == 2
    # a window: the statistics over t >= 5 s only (a fork's first seconds are its parent's)
    info = write_report([str(alone)], str(tmp_path / "rep4"), include_stale=True, from_s=5.0)
    nums = json.loads((Path(info["index"]).parent / "report.json").read_text())
    late = t >= 5.0
    exp = [float(np.mean(np.abs(4.0 + 2.0 * s + np.sin(t[late])))) for s in (1, 2)]
    assert nums["overall"]["abs_mean_deg"]["mean"] == pytest.approx(np.mean(exp))
    assert any("t >= 5 s" in n for n in info["notes"])


def test_report_of_a_sweep_folder_reads_its_ledger(sweep, tmp_path):
    from plaiting.report.cli import write_report

    d, out, led, sch = sweep
    for p in out.glob("*.h5"):
        p.unlink()
    info = write_report([str(out)], str(tmp_path / "rep"))
    nums = json.loads((Path(info["index"]).parent / "report.json").read_text())
    assert Path(nums["sweep"]["ledger"]) == led.resolve()
    assert [r["status"] for r in nums["runs"]] == ["complete", "complete"]


def test_atomic_write_leaves_the_old_entry_on_failure(tmp_path, monkeypatch):
    p = tmp_path / "run.json"
    write_json_atomic(p, {"v": 1})
    assert oct(p.stat().st_mode & 0o777) == oct(0o666 & ~_umask())

    def boom(fd):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        write_json_atomic(p, {"v": 2, "big": list(range(1000))})
    assert json.loads(p.read_text()) == {"v": 1}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["run.json"]  # no temporary left


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


KILLED_WRITER = """
import os, sys
from pathlib import Path
import plaiting.sweep.ledger as ledger
where = sys.argv[2]
if where == "mid-write":  # the process dies with half the new text in the temporary
    real = os.fdopen
    class Half:
        def __init__(self, fh):
            self.fh = fh
        def __enter__(self):
            return self
        def __exit__(self, *a):
            return False
        def write(self, data):
            self.fh.write(data[: len(data) // 2])
            self.fh.flush()
            os._exit(9)
    os.fdopen = lambda fd, mode: Half(real(fd, mode))
else:  # it dies after the temporary is whole, before the rename
    os.replace = lambda a, b: os._exit(9)
ledger.write_json_atomic(Path(sys.argv[1]), {"i": 2, "pad": list(range(10000))})
"""


@pytest.mark.parametrize("where", ["mid-write", "before-rename"])
def test_killed_writer_leaves_the_old_entry(tmp_path, where):
    """A writer that dies inside a write (no clean-up runs, as under SIGKILL) leaves the old
    entry whole; its temporary is not read as an entry and the next write removes it once
    old."""
    p = tmp_path / "run.json"
    write_json_atomic(p, {"i": 1})
    rc = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(p), where]).returncode
    assert rc == 9
    assert json.loads(p.read_text()) == {"i": 1}
    left = [x for x in tmp_path.iterdir() if x.name != "run.json"]
    assert len(left) == 1 and left[0].name.startswith(".run.json.") and \
        left[0].suffix == ".tmp"
    _, entries, bad = read_ledger(tmp_path)
    assert set(bad) == {"run.json"}  # (not an entry); the temporary is not read at all
    os.utime(left[0], (time.time() - 3600, time.time() - 3600))
    write_json_atomic(p, {"i": 3})
    assert json.loads(p.read_text()) == {"i": 3}
    assert sorted(x.name for x in tmp_path.iterdir()) == ["run.json"]


def test_fingerprint_is_reproducible_and_follows_the_physics():
    a = current_fingerprint()
    assert a.startswith("fp1-") and len(a) == 20
    assert fingerprint() == a
    assert fingerprint(("jbox.wall_friction=0.31",)) != a
    assert fingerprint(("tow.friction=0.51",)) != a


def test_a_rewritten_start_state_is_another_run(tmp_path, scheduler):
    """A run forked from a packed state is the same run only from the same state's bytes:
    the scenario names the file, the entry records its SHA-256."""
    from plaiting.sim import state
    from plaiting.sim.run_loop import execute, load_model

    (tmp_path / "small.toml").write_text(SMALL)
    src = tmp_path / "src.toml"
    src.write_text('base = "small.toml"\n[run]\nsim_time_s = 0.75\ncheckpoint_interval_s = 0.25\n'
                   "keep_states = true\n")
    execute(load_model(src), str(tmp_path / "a.h5"))
    first, second = sorted((tmp_path / "a.h5.states").glob("*.jbxstate"))[:2]
    shutil.copyfile(first, tmp_path / "start.jbxstate")
    (tmp_path / "fork.toml").write_text('base = "small.toml"\n[run]\n'
                                        'start_state = "start.jbxstate"\n'
                                        "checkpoint_interval_s = 0.25\n")
    (tmp_path / "s.toml").write_text('[sweep]\nbase = "fork.toml"\nanalyses = ["bed_tilt"]\n'
                                     '[sweep.set]\n"run.sim_time_s" = 0.25\n')
    plan = load_sweep(tmp_path / "s.toml")
    want = state.file_sha256(str(tmp_path / "start.jbxstate"))
    assert plan.runs[0].start_state_sha256 == want
    out = tmp_path / "out"
    res = _sweep(plan, out, scheduler)
    assert res.n_run == 1 and res.n_failed == 0, res.rows
    e, _ = read_entry(out / "ledger" / f"{plan.runs[0].name}.json")
    assert e["start_state_sha256"] == want
    shutil.copyfile(second, tmp_path / "start.jbxstate")  # same name, another state
    plan2 = load_sweep(tmp_path / "s.toml")
    assert plan2.runs[0].scenario_sha256 == plan.runs[0].scenario_sha256  # same text
    (out / f"{plan.runs[0].name}.h5").unlink()
    _, verdicts = check_sweep(plan2, out)
    assert verdicts[0].state == "differs" and "another start state" in verdicts[0].why


def test_a_run_killed_mid_sweep_goes_on_from_its_checkpoint(tmp_path):
    """A sweep run killed after its first checkpoint is resumed by the next sweep (not run
    from the start) and ends with the frames of an unbroken run."""
    import dataclasses
    import signal as _signal

    from plaiting.sweep.task import resumable, run_one

    d = tmp_path
    plan = _plan(d, sim=2.0)
    spec = plan.runs[0]
    out = d / "runs"
    out.mkdir()
    path = out / f"{spec.name}.h5"
    # the run as the sweep would start it, in its own process, killed after 1 s of its 2
    code = textwrap.dedent(f"""
        from plaiting.sim.model import compile_model
        from plaiting.sim.run_loop import execute
        from plaiting.scenario import load
        execute(compile_model(load({str(plan.base)!r}, {list(spec.overrides)!r}
                                   + ["run.checkpoint_interval_s=1.0"])), {str(path)!r})
    """)
    # the checkpoint interval is part of the scenario: plan it the same way
    from plaiting.scenario import load
    from plaiting.sim.model import compile_model
    from plaiting.sweep.plan import planned_digest

    ov = tuple(spec.overrides) + ("run.checkpoint_interval_s=1.0",)
    spec = dataclasses.replace(spec, overrides=ov, scenario_sha256=planned_digest(
        compile_model(load(str(plan.base), list(ov)))))
    p = subprocess.Popen([sys.executable, "-c", code])
    ck = Path(str(path) + ".ckpt")
    t0 = time.time()
    while not ck.exists() and time.time() - t0 < 120:
        time.sleep(0.01)
    p.send_signal(_signal.SIGKILL)
    p.wait()
    assert ck.exists() and Path(str(path) + ".partial").exists()
    assert resumable(path, spec)
    assert not resumable(path, dataclasses.replace(spec, seed=spec.seed + 5))
    assert not resumable(path, dataclasses.replace(spec, scenario_sha256="0" * 64))
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt"], "run", str(d / "led"))
    assert row["status"] == "complete" and row.get("resumed") is True
    ref = d / "ref.h5"
    from plaiting.sim.run_loop import execute

    execute(compile_model(load(str(plan.base), list(spec.overrides))), str(ref))
    with h5py.File(path) as a, h5py.File(ref) as b:
        for k in ("time_s", "position_m", "seg_id"):
            np.testing.assert_array_equal(a[f"frames/{k}"][:], b[f"frames/{k}"][:])


def test_an_entry_written_before_a_key_was_added_is_still_valid(tmp_path):
    """An entry whose stored scenario lacks a key the planned one holds at its default is the
    same run (valid); a key at another value differs."""
    from plaiting.sweep.entry import scenario_digest
    from plaiting.sweep.ledger import entry_path

    plan = _plan(tmp_path)
    led = tmp_path / "led"
    led.mkdir()
    spec = plan.runs[0]
    planned = spec.scenario_toml
    assert 'web = "rigid"' in planned
    for text, state in ((planned.replace('web = "rigid"\n', ""), "valid"),
                        (planned.replace("friction = 0.5", "friction = 0.45"), "differs")):
        assert text != planned
        e = {"ledger_version": 1, "name": spec.name, "seed": spec.seed,
             "scenario_sha256": scenario_digest(text), "scenario_toml": text,
             "start_state_sha256": spec.start_state_sha256, "metrics": {}, "series": {},
             "fingerprint": current_fingerprint()}
        write_json_atomic(entry_path(led, spec.name), e)
        assert classify(plan, led, None, current_fingerprint())[0].state == state


def _planned(d: Path):
    from plaiting.sweep.runner import _with_digests

    return _with_digests(_plan(d))


def test_a_task_asks_the_ledger_again_when_it_starts(sweep):
    """A task planned as 'run' whose run was entered since (a worker Dask restarted, another
    sweep on the folder) reads the entry back instead of running it again; with the entry
    gone but its complete run file there, it enters the file without running."""
    from plaiting.sweep.task import run_one

    d, out, led, _ = sweep
    plan = _planned(d)
    spec = plan.runs[0]
    h5, entry = out / f"{spec.name}.h5", led / f"{spec.name}.json"
    before = (h5.stat().st_mtime_ns, entry.read_bytes())
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt", "inner_gap"], "run", str(led))
    assert row["status"] == "complete" and row["source"] == "ledger" and row["skipped"]
    assert (h5.stat().st_mtime_ns, entry.read_bytes()) == before  # nothing ran, nothing written
    entry.unlink()
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt", "inner_gap"], "run", str(led))
    assert row["status"] == "complete" and row["source"] == "run file"
    assert h5.stat().st_mtime_ns == before[0] and read_entry(entry)[0] is not None


def test_a_run_a_guard_stopped_is_entered_and_not_run_again(sweep, monkeypatch):
    """A run that ends on a stability guard (here a joint-stretch limit no run meets) is its
    outcome: its task enters it with its status and stop reason, the sweep calls it valid
    and does not run it again; a stopped run file without an entry is entered from the
    file, not run again."""
    import dataclasses

    import plaiting.sim.run_loop as run_loop
    from plaiting.sweep.task import run_one

    d, out, led, _ = sweep
    plan = _planned(d)
    spec = plan.runs[0]
    h5, entry = out / f"{spec.name}.h5", led / f"{spec.name}.json"
    entry.unlink()
    h5.unlink()
    strict = dataclasses.replace(run_loop.GuardLimits(), joint_stretch=1e-9)
    monkeypatch.setattr(run_loop, "GuardLimits", lambda: strict)
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt", "inner_gap"], "run", str(led))
    assert row["status"] == "failed" and "stability guard 'joint_stretch'" in row["error"]
    assert row["error"].startswith("stopped, entered: ")
    e, _ = read_entry(entry)
    assert e["status"] == "failed" and "joint_stretch" in e["stop_reason"]
    assert "bed_tilt" in e["metrics"]
    verdicts = {v.name: v.state for v in check_sweep(plan, out)[1]}
    assert verdicts[spec.name] == "valid"
    made = h5.stat().st_mtime_ns
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt", "inner_gap"], "run", str(led))
    assert row["source"] == "ledger" and h5.stat().st_mtime_ns == made  # not run again
    entry.unlink()
    assert {v.name: v.state for v in check_sweep(plan, out)[1]}[spec.name] == "recorded"
    row = run_one(str(plan.base), spec, str(out), ["bed_tilt", "inner_gap"], "run", str(led))
    assert row["source"] == "run file" and h5.stat().st_mtime_ns == made
    assert read_entry(entry)[0]["status"] == "failed"


def test_a_task_never_deletes_a_run_another_process_is_writing(sweep):
    """A task whose run is being written by another process (it holds the writer lock) fails
    its row, naming that process, and leaves the other's files alone."""
    from plaiting.sweep.task import run_one

    d, out, led, _ = sweep
    plan = _planned(d)
    spec = plan.runs[0]
    h5 = out / f"{spec.name}.h5"
    (led / f"{spec.name}.json").unlink()
    h5.unlink()
    part = Path(str(h5) + ".partial")
    part.write_bytes(b"another writer's frames")
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from dem.io.lock import acquire; "
         f"acquire({str(h5)!r}); print('held', flush=True); time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        row = run_one(str(plan.base), spec, str(out), ["bed_tilt"], "run", str(led))
    finally:
        holder.kill()
        holder.wait()
    assert row["status"] == "failed" and f"process {holder.pid}" in row["error"]
    assert part.read_bytes() == b"another writer's frames" and not h5.exists()
    assert read_entry(led / f"{spec.name}.json")[0] is None


def test_check_says_what_an_unfinished_runs_files_show(sweep, capsys):
    """A run with no entry whose writer is alive and has checkpointed is listed as being
    written and resumable from the checkpoint's simulated time; the closing line prices
    what is left at the ledger's median wall time. Nothing is locked or written."""
    import json as _json

    from plaiting.cli import main
    from plaiting.sim.checkpoint import MAGIC
    from plaiting.sweep.progress import run_lengths

    d, out, led, _ = sweep
    spec = _planned(d).runs[1]
    (led / f"{spec.name}.json").unlink()
    run = out / f"{spec.name}.h5"
    run.rename(str(run) + ".partial")
    Path(str(run) + ".lock").write_text(f"{os.getpid()}\n")
    Path(str(run) + ".ckpt").write_bytes(MAGIC + _json.dumps(
        {"identity": {}, "progress": {"frames": 2}}).encode() + b"\n")
    sim, frame = run_lengths(spec.scenario_toml)
    before = _mtimes(out, led)
    assert main(["sweep", str(d / "s.toml"), "-o", str(out), "--check"]) == 0
    printed = capsys.readouterr().out
    line = next(x for x in printed.splitlines() if spec.name in x)
    assert line.split()[0] == "missing" and "no run file" not in line
    assert f"being written (process {os.getpid()}), resumable from {2 * frame:g} of " \
        f"{sim:g} s" in line
    assert "1 run left (1 being written): ~" in printed and "median of" in printed
    assert _mtimes(out, led) == before


def test_an_interrupted_sweep_says_it_goes_on_from_its_checkpoints(tmp_path, monkeypatch,
                                                                   capsys):
    """Ctrl-C in a sweep: one line, 130, saying the same command goes on (a sweep resumes
    its runs from their checkpoints), not that nothing can be resumed."""
    import plaiting.sweep.runner as runner
    from plaiting.cli import main

    _plan(tmp_path)

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(runner, "run_sweep", interrupted)
    assert main(["sweep", str(tmp_path / "s.toml"), "-o", str(tmp_path / "out")]) == 130
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("error: interrupted (jbox sweep)")
    assert "last checkpoint" in err[0] and "cannot be resumed" not in err[0]


def test_backfill_adds_the_budget_from_the_entrys_own_run_file(sweep, capsys):
    """Entries made before the budget was recorded get it from their run files, exactly as
    a new entry computes it, with a provenance note; an entry whose run file is gone or
    holds another run is left and named; the sweep's verdicts do not change."""
    from plaiting.sweep.backfill import main as backfill_main

    d, out, led, _ = sweep
    plan = _plan(d)
    names = [r.name for r in plan.runs]
    made = {}
    for n in names:  # as entries made before the budget was recorded
        e, _ = read_entry(led / f"{n}.json")
        made[n] = e["series"].pop("bed_budget")
        write_json_atomic(led / f"{n}.json", e)
    before = [v.state for v in check_sweep(plan, out)[1]]
    (out / f"{names[1]}.h5").rename(out / "elsewhere.h5")
    assert backfill_main([str(led), str(out)]) == 1  # one left
    printed = capsys.readouterr().out
    assert f"filled: {names[0]}" in printed
    assert f"left: its run file is not here: {names[1]}" in printed
    e, _ = read_entry(led / f"{names[0]}.json")
    assert e["series"]["bed_budget"] == made[names[0]]
    assert e["provenance"]["backfilled"]["series"] == ["bed_budget"]
    assert [v.state for v in check_sweep(plan, out)[1]] == before
    # the other run's file back under its name, but holding the first run: refused
    import shutil

    shutil.copy(out / f"{names[0]}.h5", out / f"{names[1]}.h5")
    assert backfill_main([str(led), str(out)]) == 1
    assert "holds another run" in capsys.readouterr().out
    (out / f"{names[1]}.h5").unlink()
    (out / "elsewhere.h5").rename(out / f"{names[1]}.h5")
    assert backfill_main([str(led), str(out), "--dry-run"]) == 0
    assert f"would fill: {names[1]}" in capsys.readouterr().out
    assert backfill_main([str(led), str(out)]) == 0
    assert backfill_main([str(led / "none"), str(out)]) == 2


def test_backfill_analyses_again_replaces_only_the_named_results(sweep, capsys):
    """--analyses runs the named analysers again on each entry's run file: their results
    are this version's (as ``jbox analyse`` gives them), a name the sweep did not ask for is
    added, the rest of the entry stays, and a second pass finds it done; a bad name is one
    line, exit 2, nothing touched."""
    from plaiting.metrics import analyse_run
    from plaiting.sweep.backfill import main as backfill_main

    d, out, led, _ = sweep
    names = [r.name for r in _plan(d).runs]
    before = {n: read_entry(led / f"{n}.json")[0] for n in names}
    assert backfill_main([str(led), str(out), "--analyses", "nope"]) == 2
    assert "--analyses" in capsys.readouterr().err
    assert {n: read_entry(led / f"{n}.json")[0] for n in names} == before
    assert backfill_main([str(led), str(out), "--analyses", "scrumple", "layer_order"]) == 0
    assert "2 filled" in capsys.readouterr().out
    for n in names:
        e, _ = read_entry(led / f"{n}.json")
        fresh = analyse_run(out / f"{n}.h5", ["scrumple", "layer_order"])
        assert json.loads(json.dumps(fresh["scrumple"])) == e["metrics"]["scrumple"]
        assert json.loads(json.dumps(fresh["layer_order"])) == e["metrics"]["layer_order"]
        assert "scrumple" in e["analyses"] and "scrumple" not in before[n]["analyses"]
        assert [p["analyses"] for p in e["provenance"]["reanalysed"]] == [
            ["scrumple", "layer_order"]]
        assert e["series"] == before[n]["series"]
        for k in before[n]["metrics"]:
            if k not in ("scrumple", "layer_order"):
                assert e["metrics"][k] == before[n]["metrics"][k]
    assert backfill_main([str(led), str(out), "--analyses", "layer_order"]) == 0
    assert "2 had it" in capsys.readouterr().out
    assert backfill_main([str(led), str(out), "--analyses", "layer_order", "--again"]) == 0
    assert "2 filled" in capsys.readouterr().out
    e, _ = read_entry(led / f"{names[0]}.json")
    assert [p["analyses"] for p in e["provenance"]["reanalysed"]] == [
        ["scrumple", "layer_order"], ["layer_order"]]


def test_the_plan_records_each_runs_canonical_digest(sweep):
    from plaiting.sweep.entry import canonical_digest

    _, _, led, _ = sweep
    info = json.loads((led / "sweep.json").read_text())
    for r in info["runs"]:
        e, _ = read_entry(led / f"{r['name']}.json")
        assert r["scenario_canonical_sha256"] == canonical_digest(e["scenario_toml"])


def test_a_run_file_of_code_that_made_other_entries_takes_their_fingerprint(tmp_path):
    """A run file entered by later code (a sweep's stopped run entered from its file) gets
    the fingerprint of the entries its own code made in the same ledger; none when its
    commit is dirty, when no entry of its code has one, or when they disagree."""
    from plaiting.sweep.task import _fingerprint_of_code

    code = {"jbox": "0.1.0", "git_commit": "abc", "libraries": {"pymunk": "7.1.0"},
            "command_line": "jbox sweep ..."}

    def put(name, versions, fp):
        (tmp_path / f"{name}.json").write_text(json.dumps(
            {"ledger_version": 1, "name": name, "seed": 1, "scenario_sha256": "",
             "metrics": {}, "series": {}, "fingerprint": fp,
             "provenance": {"run": versions}}))

    put("a", {**code, "command_line": "other"}, "fp1-x")
    put("b", {**code, "git_commit": "def"}, "fp1-y")
    assert _fingerprint_of_code(code, str(tmp_path)) == "fp1-x"
    assert _fingerprint_of_code({**code, "git_commit": "abc+dirty"}, str(tmp_path)) is None
    assert _fingerprint_of_code({**code, "git_commit": "zzz"}, str(tmp_path)) is None
    put("c", code, "fp1-z")
    assert _fingerprint_of_code(code, str(tmp_path)) is None  # they disagree: unknown
