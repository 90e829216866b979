"""Every shipped scenario validates and compiles; ``base =`` merges section by section."""

from __future__ import annotations

import glob
import os

import pytest

from plaiting.errors import InputError
from plaiting.scenario import load
from plaiting.scenario_stored import to_toml
from plaiting.sim.model import compile_model

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FILES = sorted(glob.glob(os.path.join(ROOT, "scenarios", "*.toml"))
               + glob.glob(os.path.join(ROOT, "scenarios", "variants", "*.toml")))


@pytest.mark.parametrize("path", FILES, ids=[os.path.basename(p) for p in FILES])
def test_shipped_scenario_compiles(path):
    m = compile_model(load(path))
    assert m.chain is not None and m.geometry is not None
    # the stored text is itself a valid scenario that compiles to the same model numbers
    import tomllib

    from plaiting.scenario import validate

    again = validate(tomllib.loads(to_toml(m.scenario)), "stored")
    assert again == m.scenario


SWEEPS = sorted(glob.glob(os.path.join(ROOT, "scenarios", "sweeps", "*.toml")))


@pytest.mark.parametrize("path", SWEEPS, ids=[os.path.basename(p) for p in SWEEPS])
def test_shipped_sweep_plans_every_run(path):
    """Every shipped sweep file validates with every run's scenario, and keeps its ledger in
    the project's results folder; each run's settings are its own (no two runs alike)."""
    from plaiting.sweep.plan import load_sweep

    plan = load_sweep(path, validate_runs=True)
    assert plan.runs
    assert os.path.dirname(os.path.abspath(plan.ledger)) == os.path.join(ROOT, "results")
    keys = {(tuple(sorted(r.params.items())), r.seed) for r in plan.runs}
    assert len(keys) == len(plan.runs)


def test_base_merges_over_the_base(tmp_path):
    (tmp_path / "base.toml").write_text("[run]\nsim_time_s = 5.0\nseed = 3\n")
    (tmp_path / "v.toml").write_text('base = "base.toml"\n[run]\nseed = 4\n')
    scn = load(tmp_path / "v.toml")
    assert scn.run.sim_time_s == 5.0 and scn.run.seed == 4


def test_base_cycle_and_missing_base(tmp_path):
    (tmp_path / "a.toml").write_text('base = "b.toml"\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    with pytest.raises(InputError, match="nest too deep"):
        load(tmp_path / "a.toml")
    (tmp_path / "c.toml").write_text('base = "nope.toml"\n')
    with pytest.raises(InputError, match="not found"):
        load(tmp_path / "c.toml")


def test_shipped_bench_scene_is_the_default_scenario():
    # the bench ships the default scenario written out; the two must not drift apart
    from plaiting.bench.loop import DEFAULT

    assert load(DEFAULT) == load(os.path.join(ROOT, "scenarios", "scaled_box.toml"))


def test_scenario_difference_takes_missing_keys_at_their_defaults():
    """Two stored texts are the same scenario when one lacks keys the other holds at their
    defaults (a version that knew fewer keys wrote it); any other value differs."""
    from plaiting.scenario_stored import scenario_difference, section_defaults

    d = section_defaults("tow")
    assert d["web"] == "rigid"
    old = '[tow]\nfriction = 0.3\n[run]\nseed = 1\n'
    new = '[tow]\nfriction = 0.3\nweb = "rigid"\n[run]\nseed = 1\n'
    assert scenario_difference(old, new) is None and scenario_difference(new, old) is None
    assert scenario_difference(old, new.replace('"rigid"', '"compressible"')) == "tow.web"
    assert scenario_difference(old, new.replace("0.3", "0.4")) == "tow.friction"
    assert scenario_difference(old, "not = toml = ") == "(scenario text)"
