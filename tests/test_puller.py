"""The nip pulls the leading end first, at the nip speed, and records pull times and force."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem.chain import ChainDef
from dem.world import SolverDef, World
from plaiting.sim.puller import Puller

ELL = 0.01


def _chain_on_floor(n: int) -> World:
    w = World(SolverDef(dt_s=1e-3, iterations=20, collision_slop_m=4e-5))
    w.add_wall_polyline(np.array([[-1.0, -0.01], [3.0, -0.01]]), 0.01, 0.5, 0)
    w.set_chain(ChainDef(ELL, 0.002, 0.33, 2e-4, friction=math.sqrt(0.5)))
    for i in range(n):
        w.add_segment(i, ((i + 0.5) * ELL, 0.002), 0.0, (0.0, 0.0))
        if i:
            w.join(i, 0.0)
    return w


def test_pulls_at_the_nip_speed_leading_end_first():
    n, v, dt = 150, 0.5, 1e-3
    w = _chain_on_floor(n)
    nip = (-0.1, 0.2)
    p = Puller(w, nip, v, 0.0, (-1.0, 3.0), max_force_N=100.0, min_segments=1)
    assert p.maybe_start(0.0, w.snapshot())
    d0 = math.hypot(0.0 - nip[0], 0.002 - nip[1])
    steps = 1500
    forces = []
    for step in range(steps):
        p.update(step * dt, dt)
        w.step()
        forces.append(p.force_N())
    ids = [k for k, _ in p.pulled]
    assert ids == list(range(len(ids)))  # leading end first, in tow order
    expected = (v * steps * dt - d0) / ELL
    assert abs(len(ids) - expected) <= 3, (len(ids), expected)
    times = np.array([t for _, t in p.pulled])
    rate = (len(times) - 1) * ELL / (times[-1] - times[0])
    assert abs(rate - v) / v < 0.05  # steady pull-off at V within 5 %
    # removed segments are gone from the world
    assert w.n_segments() == n - len(ids)
    # it pulls: the force is positive and no more than the nip's limit
    f = np.array(forces[100:])
    assert np.all(f >= 0) and f.mean() > 0 and f.max() <= 100.0 + 1e-9


def test_waits_for_a_full_layer_and_the_start_height():
    w = _chain_on_floor(10)
    p = Puller(w, (0.05, 0.3), 0.5, 0.05, (-1.0, 3.0), 100.0, min_segments=20)
    assert not p.maybe_start(0.0, w.snapshot())  # only 10 of 20 segments in the duct
    p2 = Puller(w, (0.05, 0.3), 0.5, 0.05, (-1.0, 3.0), 100.0, min_segments=5)
    assert not p2.maybe_start(0.0, w.snapshot())  # column 2 mm high < 5 cm
    p3 = Puller(w, (0.05, 0.3), 0.5, 0.0, (-1.0, 3.0), 100.0, min_segments=5)
    assert p3.maybe_start(0.0, w.snapshot())


def test_threaded_start_grips_a_landed_leading_end_in_the_bend_only():
    w = _chain_on_floor(10)  # lying still at y = 2 mm: above the bend centre
    kw = dict(threaded=True, land_speed_m_per_s=0.25)
    p = Puller(w, (0.05, 0.3), 0.5, 10.0, (-1.0, 3.0), 100.0, 5, **kw)
    assert not p.maybe_start(0.0, w.snapshot())  # not in the bend (y >= 0)
    snap = w.snapshot()
    low = dict(snap, position_m=snap["position_m"] - [0.0, 0.1])
    assert p.ready(low)  # in the bend, at rest: grip, though no outlet column stands
    fast = dict(low, velocity_m_per_s=low["velocity_m_per_s"] + [0.0, -3.0])
    assert not p.ready(fast)  # still falling: gripping would snatch it


def _pull(substeps: int, steps: int = 1200):
    w = World(SolverDef(dt_s=1e-3, substeps=substeps, iterations=20 if substeps == 1 else 5,
                        collision_slop_m=4e-5))
    w.add_wall_polyline(np.array([[-1.0, -0.01], [3.0, -0.01]]), 0.01, 0.5, 0)
    w.set_chain(ChainDef(ELL, 0.002, 0.33, 2e-4, friction=math.sqrt(0.5)))
    for i in range(150):
        w.add_segment(i, ((i + 0.5) * ELL, 0.002), 0.0, (0.0, 0.0))
        if i:
            w.join(i, 0.0)
    p = Puller(w, (-0.1, 0.2), 0.5, 0.0, (-1.0, 3.0), max_force_N=100.0, min_segments=1)
    p.maybe_start(0.0, w.snapshot())
    forces, gaps = [], []
    from dem.chain import joint_gaps
    for step in range(steps):
        p.update(step * 1e-3, 1e-3)
        w.step()
        forces.append(p.force_N())
        if step % 50 == 0 and step > 200:
            s = w.snapshot()
            gaps.append(joint_gaps(s["seg_id"], s["position_m"], s["angle_rad"], ELL).max())
    return np.array(forces[300:]), np.array(gaps), len(p.pulled)


def test_rope_force_and_held_joint_do_not_depend_on_substeps():
    # the force is the rope's impulse over the whole outer step, and the rope closes the same
    # fraction of its error per outer step however many substeps: with 4 substeps the pull
    # force matches 1 substep's and the joints next to the held segment stay closed
    f1, g1, n1 = _pull(1)
    f4, g4, n4 = _pull(4)
    assert abs(n4 - n1) <= 2  # pulled off at the same rate
    assert f4.mean() == pytest.approx(f1.mean(), rel=0.2), (f1.mean(), f4.mean())
    assert g4.max() < 0.02 * ELL, g4.max() / ELL
