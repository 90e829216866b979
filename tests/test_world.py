"""World: contact data conventions, id mapping, kinetic energy sums."""

from __future__ import annotations

import math
import pickle

import numpy as np

from dem.chain import ChainDef
from dem.world import SolverDef, World


def _resting_segment():
    w = World(SolverDef(dt_s=1e-3, iterations=20, collision_slop_m=4e-5))
    w.add_wall_polyline(np.array([[-1.0, -0.01], [1.0, -0.01]]), 0.01, 0.5, 3)
    w.set_chain(ChainDef(0.01, 0.002, 0.33, 2e-4, friction=0.7))
    w.add_segment(7, (0.0, 0.002), 0.0, (0.0, 0.0))
    return w


def test_contact_force_is_the_force_on_b_along_the_normal():
    w = _resting_segment()
    for _ in range(300):
        w.step()
    c = w.contacts()
    assert len(c["a"]) == 1
    assert {int(c["a"][0]), int(c["b"][0])} == {-1 - 3, 7}  # wall part 3, segment 7
    f_on_b = c["force_N"][0]
    n = c["normal"][0]
    assert float(np.dot(f_on_b, n)) > 0  # repulsive: along the normal from a to b
    weight = 0.0033 * 9.81
    seg_is_b = int(c["b"][0]) == 7
    f_on_seg = f_on_b if seg_is_b else -f_on_b
    assert math.isclose(f_on_seg[1], weight, rel_tol=0.02)  # it carries the weight


def test_snapshot_maps_engine_rows_to_ids_and_energy_sums():
    w = World(SolverDef())
    w.set_chain(ChainDef(0.01, 0.002, 0.33, 2e-4))
    for i in (5, 2, 9):
        w.add_segment(i, (0.1 * i, 0.0), 0.0, (float(i), 0.0))
    s = w.snapshot()
    np.testing.assert_array_equal(s["seg_id"], [2, 5, 9])
    np.testing.assert_allclose(s["position_m"][:, 0], [0.2, 0.5, 0.9])
    np.testing.assert_allclose(s["velocity_m_per_s"][:, 0], [2.0, 5.0, 9.0])
    v2, w2 = w.velocities_sum_sq()
    assert math.isclose(v2, 4 + 25 + 81) and w2 == 0.0
    w.remove_segment(5)
    np.testing.assert_array_equal(w.snapshot()["seg_id"], [2, 9])


# --- broad phase across a load ------------------------------------------------------------


def _scattered_world(cell_m: float) -> World:
    """300 free segments scattered over a 1 m square (seeded), no walls."""
    w = World(SolverDef(dt_s=1e-3, spatial_hash_cell_m=cell_m, spatial_hash_count=2000),
              gravity_m_per_s2=(0.0, 0.0))
    w.set_chain(ChainDef(segment_length_m=0.01, radius_m=0.002, linear_density_kg_per_m=0.3,
                         bending_stiffness_N_m2=0.0))
    rng = np.random.default_rng(1)
    for k in range(300):
        x, y = rng.random(2)
        w.add_segment(k, (float(x), float(y)), float(rng.random()), (0.0, 0.0))
    return w


def _query_order(w: World) -> list[int]:
    """Shape order of a box query: the broad phase's own traversal order (hash cells or tree
    nodes), so it tells which index a space is using."""
    import pymunk

    seg_of = {id(s): k for k, s in w._shapes.items()}
    return [seg_of[id(s)] for s in w.space.bb_query(pymunk.BB(0, 0, 1, 1), pymunk.ShapeFilter())]


def test_a_loaded_world_is_on_its_spatial_hash_again():
    """pymunk pickles no broad phase; a World chosen with a spatial hash must be on it after
    a load (else every run from a state or checkpoint steps on the slower BB tree). Checked
    by the query order, which is the index's own: the loaded world's must be the hashed
    world's, not the tree's."""
    hashed = _scattered_world(0.02)
    tree = _scattered_world(0.0)
    assert _query_order(hashed) != _query_order(tree)  # the check can tell them apart
    loaded = pickle.loads(pickle.dumps(hashed))
    assert _query_order(loaded) == _query_order(hashed)
