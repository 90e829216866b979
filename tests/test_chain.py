"""Chain definitions: masses, crimp rest angles, joint gaps; a built chain keeps its length."""

from __future__ import annotations

import math

import numpy as np
import pymunk

from dem.chain import ChainDef, Crimp, end_points, joint_gaps, shape_friction_pair
from dem.world import SolverDef, World

CH = ChainDef(segment_length_m=0.01, radius_m=0.002, linear_density_kg_per_m=0.33,
              bending_stiffness_N_m2=2e-4)


def test_mass_and_moment_from_linear_density():
    assert math.isclose(CH.segment_mass_kg, 0.0033)
    assert math.isclose(CH.segment_moment_kg_m2,
                        pymunk.moment_for_segment(0.0033, (-0.005, 0), (0.005, 0), 0.002))
    assert math.isclose(CH.joint_stiffness_N_m_per_rad, 2e-4 / 0.01)


def test_friction_pair_product_is_the_physical_value():
    ft, fw = shape_friction_pair(0.5, 0.3)
    assert math.isclose(ft * ft, 0.5) and math.isclose(ft * fw, 0.3)
    assert shape_friction_pair(0.0, 0.3) == (0.0, None)
    assert shape_friction_pair(0.0, 0.0) == (0.0, 0.0)


def test_crimp_rest_angles_trace_the_sine():
    """Integrating the rest angles reproduces the sine's tangent angle at segment centres."""
    ell, lam, amp = 0.005, 0.04, 0.003
    c = Crimp(ell, lam, amp, phase_rad=0.3)
    n = 64
    rest = c.rest_angles(np.arange(n))
    assert rest[0] == 0.0
    k = 2 * math.pi / lam
    tangent = np.arctan(amp * k * np.cos(k * (np.arange(n) + 0.5) * ell + 0.3))
    np.testing.assert_allclose(np.cumsum(rest) + tangent[0], tangent, atol=1e-12)
    # periodic with the wavelength (8 segments here)
    np.testing.assert_allclose(rest[1:-8], rest[9:], atol=1e-12)
    assert np.all(Crimp(ell, lam, 0.0).rest_angles(np.arange(5)) == 0)


def test_joint_gaps_and_ends():
    pos = np.array([[0.005, 0.0], [0.015, 0.0], [0.03, 0.0]])
    ang = np.zeros(3)
    tail, head = end_points(pos, ang, 0.01)
    np.testing.assert_allclose(tail[:, 0], [0.0, 0.01, 0.025])
    gaps = joint_gaps(np.array([0, 1, 2]), pos, ang, 0.01)
    np.testing.assert_allclose(gaps, [0.0, 0.005], atol=1e-15)
    # non-consecutive ids are not a joint
    assert joint_gaps(np.array([0, 2]), pos[:2], ang[:2], 0.01).size == 0


def test_built_chain_hangs_together():
    w = World(SolverDef(dt_s=1e-3, iterations=20))
    w.set_chain(CH)
    anchor = w.add_anchor((0.0, 0.0))
    n = 20
    for i in range(n):
        w.add_segment(i, (0.0, -(i + 0.5) * 0.01), -math.pi / 2, (0.0, 0.0))
        if i:
            w.join(i, 0.0)
    w.pin_to_anchor(anchor, 0, (-0.005, 0.0))
    for _ in range(500):
        w.step()
    s = w.snapshot()
    np.testing.assert_array_equal(s["seg_id"], np.arange(n))
    gaps = joint_gaps(s["seg_id"], s["position_m"], s["angle_rad"], 0.01)
    assert gaps.max() < 0.005 * 0.01  # joints closed to 0.5 % of a link
    # it hangs straight down, length n l
    tail, head = end_points(s["position_m"], s["angle_rad"], 0.01)
    assert abs(head[-1, 1] + n * 0.01) < 0.01 * 0.01
