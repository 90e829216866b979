"""The arm: triangle-wave sweep at 2 (x_hi - x_lo) per period; laid length = U t."""

from __future__ import annotations

import math

import numpy as np

from plaiting.scenario import load
from plaiting.sim.emitter import ArmPath
from plaiting.sim.model import compile_model
from plaiting.sim.scene import build_scene


def test_sweep_kinematics():
    arm = ArmPath(x_lo_m=-0.7, x_hi_m=-0.2, y_m=4.1, period_s=9.1, phase=0.0)
    assert arm.x(0.0) == -0.7 and math.isclose(arm.x(4.55), -0.2)
    assert math.isclose(arm.x(9.1), -0.7, abs_tol=1e-12)
    t = np.linspace(0, 30, 30001)
    x = np.array([arm.x(s) for s in t])
    assert x.min() >= -0.7 - 1e-12 and x.max() <= -0.2 + 1e-12
    speed = np.abs(np.diff(x)) / np.diff(t)
    # constant speed 2 * 0.5 / 9.1 except at the turnarounds
    assert math.isclose(np.median(speed), arm.tip_speed_m_per_s, rel_tol=1e-6)
    assert math.isclose(arm.tip_speed_m_per_s, 1.0 / 9.1)
    # total distance per period = 2 (x_hi - x_lo)
    dist = np.sum(np.abs(np.diff(x[t <= 9.1])))
    assert math.isclose(dist, 1.0, rel_tol=1e-3)


def test_disabled_arm_stays_over_the_centre():
    arm = ArmPath(-0.7, -0.2, 4.1, 9.1, 0.3, enabled=False)
    assert arm.x(0.0) == arm.x(5.0) and math.isclose(arm.x(0.0), -0.45)
    assert arm.tip_speed_m_per_s == 0.0


def test_seed_sets_the_phase(small_scenario):
    a = compile_model(load(small_scenario, ["run.seed=1"])).arm
    b = compile_model(load(small_scenario, ["run.seed=2"])).arm
    assert a.phase != b.phase


def test_laid_length_is_feed_speed_times_time(small_scenario):
    m = compile_model(load(small_scenario, ["puller.enabled=false"]))
    sc = build_scene(m)
    dt = m.solver.dt_s
    ell = m.chain.segment_length_m
    steps = 1000
    for step in range(steps):
        sc.feeder.update(step * dt, dt)
        sc.world.step()
    fed = m.feed_speed_m_per_s * (steps - 1) * dt  # feed length at the last update
    released = sc.feeder.released * ell
    assert fed - ell <= released <= fed
    # laid times: segment k leaves when U t reaches (k + 1) l, to within one step
    laid = np.asarray(sc.record.laid_time_s)
    expect = (np.arange(len(laid)) + 1) * ell / m.feed_speed_m_per_s
    assert np.all(laid >= expect - 1e-9) and np.all(laid <= expect + dt + 1e-9)
    # the chain is continuous: released joints are closed
    s = sc.world.snapshot()
    from dem.chain import joint_gaps

    gaps = joint_gaps(s["seg_id"], s["position_m"], s["angle_rad"], ell)
    assert gaps.max() < 0.05 * ell
