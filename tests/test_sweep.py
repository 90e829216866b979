"""Sweeps: sweep-file validation, a tiny sweep on a 2-worker local Dask cluster, re-runs, failures.

The runs are 0.5 s of the small inline scenario (a few tenths of a second each). One list-mode
row (solver.iterations = 1 with a fast feed) passes validation but trips the joint-stretch
stability guard at run time, so the sweep has a real failing run.
"""

from __future__ import annotations

import json
import math
import re
import textwrap
from pathlib import Path

import h5py
import pytest

from plaiting.errors import InputError
from plaiting.sweep.plan import load_sweep, run_name
from plaiting.sweep.runner import SUMMARY_CSV, SUMMARY_PARQUET, read_summary, run_sweep
from tests.conftest import SMALL

SWEEP = """
[sweep]
base = "small.toml"
seeds = 2
mode = "list"
analyses = ["bed_tilt", "inner_gap", "residence"]

[sweep.parameters]
"emitter.period_s" = [1.5, 2.0, 2.0]
"solver.iterations" = [10, 10, 1]
"emitter.speed_m_per_min" = [30.0, 30.0, 200.0]

[sweep.set]
"run.sim_time_s" = 0.5
"""


def _write(d: Path, sweep: str = SWEEP, name: str = "sweep.toml") -> Path:
    (d / "small.toml").write_text(SMALL)
    p = d / name
    p.write_text(textwrap.dedent(sweep))
    return p


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    plan = load_sweep(_write(d))
    res = run_sweep(plan, d / "out", workers=2, progress=False)
    mtimes = {p.name: p.stat().st_mtime_ns for p in (d / "out").glob("*.h5")}
    return plan, res, mtimes


def test_plan_names_and_overrides(tmp_path):
    plan = load_sweep(_write(tmp_path))
    assert len(plan.runs) == 6
    names = [r.name for r in plan.runs]
    assert len(set(names)) == 6
    assert all(set(n) <= set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-")
               for n in names)
    r = plan.runs[5]
    assert r.seed == 2 and r.params["solver.iterations"] == 1
    assert "run.seed=2" in r.overrides and "run.sim_time_s=0.5" in r.overrides
    assert run_name({"a.b": "x y/z"}, 3) == "b-x_y_z__seed-3"
    # readable: the key without its section, values as written; the section only where two
    # varied keys share a name
    assert run_name({"puller.speed_m_per_min": 33.0, "emitter.period_s": 8.1}, 2) == \
        "speed_m_per_min-33__period_s-8.1__seed-2"
    assert run_name({"puller.speed_m_per_min": 33.0, "emitter.speed_m_per_min": 30.0}, 1) == \
        "puller.speed_m_per_min-33__emitter.speed_m_per_min-30__seed-1"
    long = run_name({f"s.k{i}": "v" * 20 for i in range(9)}, 1)
    assert len(long) <= 150 and re.search(r"__[0-9a-f]{8}__seed-1$", long)


def test_values_that_read_the_same_get_a_short_hash(tmp_path):
    plan = load_sweep(_write(tmp_path, """
        [sweep]
        base = "small.toml"
        [sweep.parameters]
        "emitter.period_s" = [2.0, 2.0000001, 1.5]
        [sweep.set]
        "run.sim_time_s" = 0.5
        """))
    names = [r.name for r in plan.runs]
    assert names[2] == "period_s-1.5__seed-1"  # no hash where none is needed
    assert names[0] != names[1] and all(re.fullmatch(r"period_s-2__[0-9a-f]{8}__seed-1", n)
                                        for n in names[:2])


def test_grid_mode_and_seed_list(tmp_path):
    plan = load_sweep(_write(tmp_path, """
        [sweep]
        base = "small.toml"
        seeds = [4, 9]
        [sweep.parameters]
        "emitter.period_s" = [1.5, 2.0]
        "puller.speed_m_per_min" = [25.0, 30.0, 35.0]
        """))
    assert len(plan.runs) == 12
    assert {r.seed for r in plan.runs} == {4, 9}


@pytest.mark.parametrize("body, expect", [
    ('seeds = 2\nsedes = 3', "unknown key 'sweep.sedes'"),
    ('seeds = 0', "invalid value for sweep.seeds"),
    ('mode = "zip"', "invalid value for sweep.mode"),
    ('analyses = ["bed_tlit"]', "did you mean 'bed_tilt'"),
    ('[sweep.parameters]\n"emitter.period_s" = [2.0, -1.0]',
     "invalid value for emitter.period_s = -1.0"),
    ('[sweep.parameters]\n"emitter.perod_s" = [2.0]', "did you mean 'period_s'"),
    ('[sweep.parameters]\n"solver.dt_s" = [0.0008, 0.01]', "solver step too long"),
    ('[sweep.parameters]\n"run.seed" = [1, 2]', "use sweep.seeds"),
    ('mode = "list"\nnames = ["a"]\n[sweep.parameters]\n"emitter.period_s" = [2.0, 3.0]',
     "sweep.names has 1 names for 2 settings"),
    ('names = ["a", "b"]\n[sweep.parameters]\n"emitter.period_s" = [2.0, 3.0]',
     "sweep.names names the settings of a list sweep"),
    ('mode = "list"\nnames = ["a", "a"]\n[sweep.parameters]\n"emitter.period_s" = [2.0, 3.0]',
     "invalid value for sweep.names"),
])
def test_bad_sweep_rejected_before_any_run(tmp_path, body, expect):
    p = _write(tmp_path, '[sweep]\nbase = "small.toml"\n' + body + "\n")
    with pytest.raises(InputError) as err:
        load_sweep(p)
    line = err.value.line()
    assert expect in line and "\n" not in line
    assert str(p) in line


def test_a_list_sweep_names_its_settings_in_its_plan(tmp_path):
    """sweep.names: each setting's name beside its values, in the plan the ledger keeps."""
    from plaiting.sweep.ledger import plan_info
    from plaiting.sweep.plan import setting_names

    plan = load_sweep(_write(tmp_path, """
        [sweep]
        base = "small.toml"
        mode = "list"
        names = ["slow arm", "fast arm"]
        [sweep.parameters]
        "emitter.period_s" = [2.0, 1.5]
        """), validate_runs=False)
    want = [{"name": "slow arm", "params": {"emitter.period_s": 2.0}},
            {"name": "fast arm", "params": {"emitter.period_s": 1.5}}]
    assert setting_names(plan) == want
    assert plan_info(plan, ".", in_ledger=True)["settings"] == want


def test_missing_base_and_list_lengths(tmp_path):
    with pytest.raises(InputError, match="base scenario not found"):
        load_sweep(_write(tmp_path, '[sweep]\nbase = "nope.toml"\n'))
    with pytest.raises(InputError, match="one length"):
        load_sweep(_write(tmp_path, '[sweep]\nbase = "small.toml"\nmode = "list"\n'
                          '[sweep.parameters]\n"emitter.period_s" = [1.0, 2.0]\n'
                          '"tow.friction" = [0.3]\n'))


def test_summary_matches_run_files(swept):
    plan, res, _ = swept
    out = res.out_dir
    rows = read_summary(out)
    assert (out / SUMMARY_CSV).exists() and (out / SUMMARY_PARQUET).exists()
    assert len(rows) == len(plan.runs) == 6
    assert [r["index"] for r in rows] == list(range(6))
    for r, spec in zip(rows, plan.runs, strict=True):
        assert r["name"] == spec.name and r["seed"] == spec.seed
        assert r["param.emitter.period_s"] == spec.params["emitter.period_s"]
        with h5py.File(out / r["file"], "r") as f:
            assert f.attrs["status"] == r["status"]
            assert int(f.attrs["seed"]) == spec.seed
            assert math.isclose(float(f.attrs["wall_s"]), r["wall_s"])
            assert "analysis" not in f  # a sweep only reads its run files
            entry = out / "ledger" / f"{spec.name}.json"
            if r["status"] == "complete":
                assert r["run.steps"] == f.attrs["steps"] == 625  # 0.5 s / 0.8 ms
                stored = json.loads(entry.read_text())
                assert r["mass_balance.emitted_m"] == stored["metrics"]["mass_balance"][
                    "emitted_m"]
                assert r["bed_tilt.n_frames_used"] == stored["metrics"]["bed_tilt"][
                    "n_frames_used"]
                assert len(stored["series"]["bed_tilt"]["deg"]) == f["frames/time_s"].shape[0]
            else:  # a run a guard stopped is its outcome: entered with its stop reason
                stored = json.loads(entry.read_text())
                assert stored["status"] == "failed" == r["status"]
                assert "stability guard 'joint_stretch'" in stored["stop_reason"]
    # no list-valued metric leaks into the table
    assert not any(isinstance(v, list) for r in rows for v in r.values())
    with open(out / SUMMARY_CSV) as fh:
        assert len(fh.read().strip().splitlines()) == 7


def test_failing_run_recorded_others_complete(swept):
    _, res, _ = swept
    by = {(r["param.solver.iterations"], r["seed"]): r for r in res.rows}
    for seed in (1, 2):
        bad = by[(1, seed)]
        assert bad["status"] == "failed"
        assert "stability guard 'joint_stretch'" in bad["error"]
    ok = [r for r in res.rows if r["param.solver.iterations"] == 10]
    assert len(ok) == 4 and all(r["status"] == "complete" and r["error"] == "" for r in ok)
    assert res.n_failed == 2 and res.n_run == 6 and res.n_skipped == 0


def test_rerun_skips_finished_runs_and_redoes_the_unfinished(swept):
    plan, res, mtimes = swept
    out = res.out_dir
    # a complete run's file removed: its ledger entry stands for it, so it is skipped; another
    # left half-written and its entry gone: redone; the ones a guard stopped are entered as
    # what they are (the same code and seed stop there again): skipped
    gone, cut = plan.runs[0].name + ".h5", plan.runs[2].name + ".h5"
    (out / gone).unlink()
    with h5py.File(out / cut, "a") as f:
        f.attrs["status"] = "interrupted"
    (out / "ledger" / (plan.runs[2].name + ".json")).unlink()
    mtimes[cut] = (out / cut).stat().st_mtime_ns
    res2 = run_sweep(plan, out, workers=2, progress=False)
    assert res2.n_skipped == 5 and res2.n_run == 1
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("*.h5")}
    for r in res2.rows:
        if r["file"] != cut:
            assert r["skipped"] and r["source"] == "ledger"
            assert r["file"] == gone or after[r["file"]] == mtimes[r["file"]]
        else:
            assert not r["skipped"] and after[r["file"]] != mtimes.get(r["file"])
    stopped = [r for r in res2.rows if r["param.solver.iterations"] == 1]
    assert len(stopped) == 2 and all(r["status"] == "failed" for r in stopped)
    assert not (out / gone).exists() and len(read_summary(out)) == 6
    assert {r["name"]: r["status"] for r in read_summary(out)}[plan.runs[2].name] == "complete"


def test_cli_sweep_dry_run_and_errors(tmp_path, capsys):
    import argparse

    from plaiting.report.cli import add_report_parser
    from plaiting.sweep.cli import add_sweep_parser

    p = argparse.ArgumentParser()
    sub = p.add_subparsers(dest="command", required=True)
    add_sweep_parser(sub)
    add_report_parser(sub)
    args = p.parse_args(["sweep", str(_write(tmp_path)), "-o", str(tmp_path / "o"),
                         "--dry-run"])
    assert args.func(args) == 0
    assert "6 runs validated" in capsys.readouterr().out
    assert not (tmp_path / "o").exists()
    args = p.parse_args(["report", str(tmp_path / "missing"), "-o", str(tmp_path / "r")])
    with pytest.raises(InputError, match="input not found"):
        args.func(args)


def test_runs_start_seed_by_seed(tmp_path):
    """Every setting of the first seed starts before any run of the second."""
    from plaiting.sweep.runner import start_order

    plan = load_sweep(_write(tmp_path, """
[sweep]
base = "small.toml"
seeds = [3, 1]
mode = "list"
[sweep.parameters]
"emitter.period_s" = [3.0, 4.0, 5.0]
"""))
    order = start_order(plan.runs, list(plan.sweep.seed_list))
    assert [s.seed for s in order] == [3, 3, 3, 1, 1, 1]
    assert [s.params["emitter.period_s"] for s in order] == [3.0, 4.0, 5.0] * 2
