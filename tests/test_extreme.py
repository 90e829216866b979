"""Stiff and extreme cases: each runs with the guards quiet, or is refused up front with the
limit named (and then runs when the named remedy is applied). None may blow up silently.

Short runs (default tests) fill the box a little; the physics-marked version runs longer so
the tow lands on tow and packs. Guard limits (dem.guards): energy ratio 1, joint opening a
quarter of a link, overlap a full thickness, no escapes.
"""

from __future__ import annotations

import os

import h5py
import pytest

from dem.guards import GuardLimits
from plaiting.errors import InputError
from plaiting.scenario import load
from plaiting.sim.model import compile_model
from plaiting.sim.run_loop import execute

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DEFAULT = os.path.join(ROOT, "scenarios", "scaled_box.toml")

# (name, overrides, refused up front?, remedy that must then run)
CASES = [
    # tow 100 x stiffer folds little and packs loose: it reaches the inlet top and spills
    # over the inner wall at 14 s (the overflow guard names it); feed 10 s
    ("stiff x100", ["tow.bending_stiffness=5e-3", "run.feed_time_s=10.0"], "bending spring",
     ["solver.substeps=4"]),
    # at 100 m/min the default box overfills in ~11 s (the overflow guard names it): feed
    # 6 s (10 m of tow), so the packed run tests stability at speed, not the box's capacity
    ("100 m/min", ["emitter.speed_m_per_min=100.0", "puller.speed_m_per_min=100.0",
                   "run.feed_time_s=6.0"], None, []),
    ("friction 0", ["tow.friction=0.0", "jbox.wall_friction=0.0"], None, []),
    ("tow friction 0, wall 0.3", ["tow.friction=0.0", "jbox.wall_friction=0.3"], None, []),
    ("friction 1", ["tow.friction=1.0", "jbox.wall_friction=1.0"], None, []),
    ("4 m inlet", ["jbox.inlet_height_m=4.0"], "tunnelling", ["solver.substeps=2"]),
    ("1 m wide", ["jbox.width_m=1.0", "jbox.depth_m=2.0"], "tunnelling",
     ["solver.substeps=2"]),
    # 5 mm links: spring limit 0.82 ms, just above the default 0.8 ms step
    ("half segments", ["tow.segment_length_m=0.005"], None, []),
    ("double segments", ["tow.segment_length_m=0.02"], "crimp_wavelength_m",
     ["tow.crimp_wavelength_m=0.08"]),
    ("250 % moisture", ["tow.linear_density_kg_per_m=0.42"], None, []),
]


def _run(overrides, tmp_path, sim_time):
    scn = load(DEFAULT, overrides + [f"run.sim_time_s={sim_time}", "run.frame_interval_s=0.25"])
    out = tmp_path / "x.h5"
    res = execute(compile_model(scn), str(out))
    with h5py.File(out) as f:
        import json

        guards = json.loads(f.attrs["guards"])
    return res, guards


def _check(name, overrides, refused, remedy, tmp_path, sim_time):
    if refused is not None:
        with pytest.raises(InputError) as exc:
            compile_model(load(DEFAULT, overrides))
        assert refused in exc.value.line()
        assert "limit" in exc.value.line() or "use" in exc.value.line()
        overrides = overrides + remedy
    res, g = _run(overrides, tmp_path, sim_time)  # a tripped guard raises: the test fails
    lim = GuardLimits()
    assert res.status == "complete"
    assert g["nan_steps"] == 0
    assert g["energy_ratio"] < lim.energy_ratio
    assert g["max_joint_stretch"] < lim.joint_stretch
    assert g["max_overlap_fraction"] < lim.overlap_fraction
    assert g["escaped_segments"] == 0


@pytest.mark.parametrize("name,overrides,refused,remedy", CASES, ids=[c[0] for c in CASES])
def test_extreme_case_short(name, overrides, refused, remedy, tmp_path):
    _check(name, overrides, refused, remedy, tmp_path, sim_time=1.5)


@pytest.mark.physics
@pytest.mark.parametrize("name,overrides,refused,remedy", CASES, ids=[c[0] for c in CASES])
def test_extreme_case_packed(name, overrides, refused, remedy, tmp_path):
    """Long enough (15 s) for tow to land on tow and pack at the bottom."""
    _check(name, overrides, refused, remedy, tmp_path, sim_time=15.0)
