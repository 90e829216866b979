"""The plant-regime box and its steady default (long: behind the 'physics' marker).

- The capstan at the plant-regime scene's own solver (read from scenarios/plant_regime.toml)
  holds within 3 % of e^(mu theta) up to mu theta = 0.6 pi, and the case's own standard
  error of the ratio (block means over the averaged half of the pull) is at most 1 %: the
  pull lasts 16 s, so 8 s of steady sliding are averaged (1.2 s gave 21 % standard error;
  8 s of pull left mu 0.4 over 270 deg at 1.3 %). Measured: mu 0.3 / 180 deg -0.35 %,
  mu 0.6 / 180 deg -1.1 % (8 s pull), mu 0.4 / 270 deg -0.72 % with standard error 0.57 %.
- The default scenario (the steady box from the shipped packed state) holds a bed in at
  least 80 % of its frames and meets the depth goals in its own stability (joints <= 2 % of
  a link, overlap p99 <= 5 %, worst <= 20 % of the thickness), with nothing lost.
"""

from __future__ import annotations

import math
import os

import pytest

from plaiting.scenario import load
from plaiting.validation import run_case

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PLANT_REGIME = os.path.join(ROOT, "scenarios", "plant_regime.toml")
DEFAULT = os.path.join(ROOT, "scenarios", "default.toml")


def _solver_overrides(path: str) -> list[str]:
    s = load(path).solver
    return [f"solver.dt_s={s.dt_s!r}", f"solver.substeps={s.substeps}",
            f"solver.iterations={s.iterations}"]


def test_default_runs_the_plant_regime_solver():
    assert _solver_overrides(DEFAULT) == _solver_overrides(PLANT_REGIME)
    assert load(DEFAULT).run.start_state


@pytest.mark.physics
@pytest.mark.parametrize("mu,wrap", [(0.3, 180), (0.6, 180), (0.4, 270)])
def test_capstan_at_the_plant_regime_solver(mu, wrap):
    r = run_case("capstan", [f"capstan.friction={mu}", f"capstan.wrap_deg={wrap}",
                             "capstan.pull_time_s=16.0", *_solver_overrides(PLANT_REGIME)])
    assert r["expected"] == pytest.approx(math.exp(mu * math.radians(wrap)))
    assert r["rel_error"] <= 0.03, r
    assert r["details"]["rel_error_sem"] <= 0.01, r


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """The default scenario run once (4 s from the shipped state, frames every 0.5 s)."""
    from plaiting.cli import main

    out = tmp_path_factory.mktemp("default") / "d.h5"
    assert main(["run", DEFAULT, "-o", str(out), "--quiet"]) == 0
    return out


@pytest.mark.physics
def test_default_is_a_steady_level_held_bed(default_run):
    from plaiting.cli import analyse_file

    m = analyse_file(str(default_run))
    assert m["mass_balance"]["lost_m"] == 0 and m["mass_balance"]["escaped_segments"] == 0
    assert m["bed_tilt"]["fraction_of_steady_frames"] >= 0.8, m["bed_tilt"]
    s = m["stability"]
    assert s["max_joint_stretch"] <= 0.02, s
    assert s["overlap_p99_fraction"] <= 0.05, s
    assert s["max_overlap_fraction"] <= 0.20, s


def test_the_shipped_state_fits_the_default_and_is_small():
    from plaiting.provenance import versions
    from plaiting.sim import state
    from plaiting.sim.run_loop import load_model

    model = load_model(DEFAULT)  # refuses a state of another box or tow
    path = state.resolve(model.scenario.run.start_state)
    head, _ = state.read_header(path)
    assert head["segments"] > 3000 and head["time_s"] > 100.0
    assert os.path.getsize(path) < 3e6  # a few MB at most
    assert state.check_start(model, versions()) == path


def test_the_default_starts_from_the_state_in_seconds(tmp_path):
    # a few steps of the default: the state loads, the run goes on from its time
    import plaiting

    sim = plaiting.Simulation(DEFAULT)
    t0 = sim.time_s
    assert t0 > 100.0 and sim.n_segments > 3000
    sim.step(5)
    assert sim.time_s == pytest.approx(t0 + 5 * sim.model.solver.dt_s)
    sim.close()


def test_the_shipped_compressible_state_fits_its_scenario_and_runs():
    """plaiting/states/plant_regime_web_settled: the settled compressible box (t = 350 s,
    seed 2) fits scenarios/plant_regime_web_settled.toml, is a few MB, and a run goes on
    from it with every segment's web thinner than the loose t0."""
    import numpy as np

    import plaiting
    from plaiting.provenance import versions
    from plaiting.sim import state
    from plaiting.sim.run_loop import load_model

    path = os.path.join(ROOT, "scenarios", "plant_regime_web_settled.toml")
    model = load_model(path)
    shipped = state.resolve(model.scenario.run.start_state)
    head, _ = state.read_header(shipped)
    assert head["time_s"] == 350.0 and head["segments"] > 7000 and head["seed"] == 2
    assert os.path.getsize(shipped) < 3e6
    assert state.check_start(model, versions()) == shipped
    sim = plaiting.Simulation(path)
    sim.step(5)
    assert sim.time_s == pytest.approx(350.0 + 5 * sim.model.solver.dt_s)
    t = sim.arrays()["thickness_m"]  # the web under load: thinner than t0, down to its floor
    tow = model.scenario.tow
    assert len(t) == head["segments"] or len(t) > 7000
    assert np.mean(t) < 0.8 * tow.thickness_m and np.min(t) >= tow.web_min_thickness_m - 1e-12
    sim.close()


@pytest.mark.physics
def test_the_bed_budget_of_the_default_closes_on_the_puller(default_run):
    """The bed's budget by half over the default's 4 s (plaiting.analysis.bed_budget):
    - the accounting is exact (every interval's count change is rise - lift -+ transfer);
    - the total lift agrees with the tow the puller took, an independent count, within
      10 % (4 s windows of the steady box's 60 s forks spread 0.93-1.06);
    - the bend delivers less than half to the inner half: between 0.30 and 0.47 (4 s
      windows of those forks: 0.32-0.45; their 30 s windows 0.385-0.396, beside a rigidly
      turning plug's 0.361 and a uniform plug's 0.5). Swapped halves would give ~0.6."""
    from plaiting.report.bed_budget import run_budget

    b = run_budget(str(default_run))
    assert b["budget"]["closure_m_per_s"] == 0.0
    assert b["budget"]["n_intervals"] >= 6
    assert b["lift_m_per_s"] == pytest.approx(b["pulled_m_per_s"], rel=0.10), b
    assert 0.30 < b["rise_inner_share"] < 0.47, b["rise_inner_share"]


@pytest.mark.physics
def test_a_ledger_entry_takes_the_budget_from_the_analysers_one_pass(default_run):
    """The sweep asks the process analysers for ``bed_budget`` (one read of the frames, the
    bed_tilt fit shared): the entry's series is the one read from the file again, and the
    other metrics are as without it."""
    import json
    from types import SimpleNamespace

    from plaiting.metrics import analyse_run
    from plaiting.sweep.entry import build_entry

    spec = SimpleNamespace(name="r", index=0, params={}, seed=1, overrides=[])
    ana = ["bed_tilt", "inner_gap"]
    plain, both = analyse_run(default_run, ana), analyse_run(default_run, [*ana, "bed_budget"])
    a = json.loads(json.dumps(build_entry(spec, default_run, plain, ana, fingerprint=None)))
    b = json.loads(json.dumps(build_entry(spec, default_run, both, ana, fingerprint=None)))
    assert len(a["series"]["bed_budget"]["t_s"]) >= 6
    assert b["series"]["bed_budget"] == a["series"]["bed_budget"]
    for m in (a["metrics"], b["metrics"]):
        m.pop("analysis_info", None)
    assert b["metrics"] == a["metrics"]
    assert both["bed_budget"]["summary"]["closure_m_per_s"] == 0.0


def test_a_fork_can_move_the_nip_across_the_outlet():
    """puller.nip_offset_m on a fork of the shipped state: the nip (its anchor and the
    rope's far end) moves toward the outer wall, the rope is regripped at its distance
    from there, and the run goes on; at 0 the nip stays exactly where the state had it."""
    import numpy as np

    import plaiting

    sim = plaiting.Simulation(DEFAULT, set={"puller.nip_offset_m": 0.05})
    p, g = sim.scene.puller, sim.model.geometry
    assert p.nip[0] == pytest.approx(0.5 * (g.a + g.b) + 0.05)
    assert tuple(p.anchor.position) == pytest.approx(tuple(p.nip))
    tail = sim.scene.world.segment_local_to_world(p.gripped, (-0.5 * p.ell, 0.0))
    assert p.rope_length == pytest.approx(float(np.linalg.norm(tail - p.nip)))
    sim.step(5)
    sim.close()
    same = plaiting.Simulation(DEFAULT)
    assert same.scene.puller.nip[0] == 0.5 * (g.a + g.b)
    same.close()


def test_a_nip_outside_the_outlet_is_refused():
    from plaiting.errors import InputError

    with pytest.raises(InputError, match="puller.nip_offset_m"):
        load(DEFAULT, ["puller.nip_offset_m=0.2"])
