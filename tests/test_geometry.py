"""J-box walls against the formulas: faces on the duct boundaries, capsules R outside them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plaiting.geometry import WALL_PARTS, JBoxGeometry

G = JBoxGeometry(width_m=0.5, inner_radius_m=0.2, inlet_height_m=4.0, outlet_height_m=2.0,
                 depth_m=1.0, wall_radius_m=0.01)


def test_faces_lie_on_the_duct_boundaries():
    f = G.faces(0.005)
    a, b = 0.2, 0.7
    assert set(f) == set(WALL_PARTS)
    np.testing.assert_allclose(f["inlet_inner"], [[-a, 0], [-a, 4.0]])
    np.testing.assert_allclose(f["inlet_outer"], [[-b, 0], [-b, 4.0]])
    np.testing.assert_allclose(f["outlet_inner"], [[a, 0], [a, 2.0]])
    np.testing.assert_allclose(f["outlet_outer"], [[b, 0], [b, 2.0]])
    np.testing.assert_allclose(np.hypot(*f["bend_inner"].T), a)
    np.testing.assert_allclose(np.hypot(*f["bend_outer"].T), b)
    assert np.all(f["bend_outer"][:, 1] <= 1e-12)  # the bend is below the centre


def test_capsule_centres_sit_one_radius_outside():
    c = G.capsule_centres(0.005)
    R = G.wall_radius_m
    assert math.isclose(c["inlet_inner"][0, 0], -0.2 + R)
    assert math.isclose(c["inlet_outer"][0, 0], -0.7 - R)
    assert math.isclose(c["outlet_inner"][0, 0], 0.2 - R)
    assert math.isclose(c["outlet_outer"][0, 0], 0.7 + R)
    r = np.hypot(*c["bend_outer"].T)
    np.testing.assert_allclose(r, 0.7 + R)
    # polygon sag at chord midpoints stays under 5 % of the tow thickness
    mid = 0.5 * (c["bend_outer"][1:] + c["bend_outer"][:-1])
    sag = (0.7 + R) - np.hypot(*mid.T)
    assert sag.max() < 0.05 * 0.005


def test_regions_and_centreline():
    pts = np.array([[-0.45, 1.0], [0.0, -0.45], [0.45, 1.0], [0.0, 1.0], [0.0, -0.1],
                    [-0.9, 1.0]])
    np.testing.assert_array_equal(G.region_of(pts), [0, 1, 2, -1, -1, -1])
    s, q = G.centreline_coords(pts[:3])
    rc = 0.45
    np.testing.assert_allclose(s, [3.0, 4.0 + rc * math.pi / 2, 4.0 + rc * math.pi + 1.0])
    np.testing.assert_allclose(q, [0.25, 0.25, 0.25])  # the duct middles: w / 2 from the inner


def test_region_views_differ_only_above_the_wall_tops_and_within_the_tolerance():
    from plaiting.geometry import AS_BUILT, REGION_TOL_M

    a, b = G.a, G.b
    pts = np.array([
        [-(a + b) / 2, G.inlet_height_m + 0.1],   # above the inlet wall top
        [(a + b) / 2, G.outlet_height_m + 0.1],   # above the outlet wall top
        [-a + 0.5 * REGION_TOL_M, 0.5],           # a hair inside the inner inlet wall face
        [b + 0.5 * REGION_TOL_M, 0.2],            # a hair beyond the outer outlet wall face
        [-(a + b) / 2, 0.5 * G.inlet_height_m],   # well inside: both agree
    ])
    np.testing.assert_array_equal(G.region_of(pts), [0, 2, 0, 2, 0])
    np.testing.assert_array_equal(G.region_of(pts, **AS_BUILT), [-1, -1, -1, -1, 0])
    s, _ = G.centreline_coords(pts, **AS_BUILT)
    assert np.isnan(s[:4]).all() and s[4] == pytest.approx(0.5 * G.inlet_height_m)


def test_area():
    expected = 0.5 * 4 + 0.5 * 2 + 0.5 * math.pi * (0.7**2 - 0.2**2)
    assert math.isclose(G.area_m2(), expected)


def test_outside_kinds_through_a_wall_spilled_and_over_a_wall_body():
    """Below the wall tops, outside is through a wall; above them, beyond the walls' outer
    faces is spilled, and over the wall body itself (the falling strand swaying above the
    walls, tow on a wall top) is still on the box."""
    a, b, R = G.a, G.b, G.wall_radius_m
    h_in, h_out = G.inlet_height_m, G.outlet_height_m
    pts = np.array([
        [-b - R, 0.5 * h_in],          # in the outer inlet wall, below its top: through
        [0.0, 0.5 * min(h_in, h_out)],  # in the hump below the tops: through
        [-b - R, h_in + 0.01],         # over the outer inlet wall's body: neither
        [-b - 3 * R, h_in + 0.01],     # beyond it, above the top: spilled
        [b + 3 * R, h_out + 0.01],     # beyond the outer outlet wall: spilled
        [0.0, max(h_in, h_out) + 0.1],  # fallen into the hump from above: spilled
        [-(a + b) / 2, h_in + 0.5],    # above the inlet, in the duct column: inside
    ])
    through, spilled = G.outside_kinds(pts)
    np.testing.assert_array_equal(through, [1, 1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(spilled, [0, 0, 0, 1, 1, 1, 0])
    np.testing.assert_array_equal(G.escaped(pts), through | spilled)
