"""Spatial layer order, lift depth and out-of-sequence lengths on synthetic beds."""

from __future__ import annotations

import numpy as np
import pytest

from plaiting.analysis.bed_order import (
    LiftTracker,
    bed_depths,
    distribution,
    inverted_fraction_bruteforce,
    order_stats,
    quantum_match,
    summarise_bed_order,
)
from plaiting.geometry import JBoxGeometry


def test_plug_order_is_tau_one_and_no_inversions():
    depth = np.linspace(0, 0.2, 50)
    tau, inv, n = order_stats(depth, 10 + depth * 3)  # deeper = laid later
    assert tau == pytest.approx(1.0) and inv == 0.0 and n == 50
    tau, inv, _ = order_stats(depth, -depth)
    assert tau == pytest.approx(-1.0) and inv == pytest.approx(1.0)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_inverted_fraction_matches_pair_sum_with_ties(seed):
    rng = np.random.default_rng(seed)
    depth = np.round(rng.uniform(0, 1, 300), 1)  # many ties
    laid = np.round(depth * 2 + rng.normal(0, 0.5, 300), 1)
    tau, inv, _ = order_stats(depth, laid)
    assert inv == pytest.approx(inverted_fraction_bruteforce(depth, laid), abs=1e-12)
    assert 0 < tau < 1


def test_one_swapped_layer_of_known_size():
    """Ten layers of 10 segments each in plug order, the top two layers swapped: 100 of the
    4500 untied pairs are inverted."""
    depth = np.repeat(np.arange(10.0), 10)
    laid = depth.copy()
    laid[:10], laid[10:20] = 1.0, 0.0
    _, inv, _ = order_stats(depth, laid)
    assert inv == pytest.approx(100 / 4500)


def _geom():
    return JBoxGeometry(width_m=0.2, inlet_height_m=0.6, inner_radius_m=0.08,
                        outlet_height_m=0.4, depth_m=0.4)


def test_bed_depths_below_a_tilted_surface():
    g = _geom()
    pos = np.array([[0.1, 0.1], [0.2, 0.25], [0.25, 0.05], [-0.2, 0.1]])
    d = bed_depths(pos, g, slope=0.5, intercept_m=0.1)  # surface y = 0.1 + 0.5 x
    assert d[0] == pytest.approx(0.05)
    assert np.isnan(d[1])  # above the surface
    assert d[2] == pytest.approx(0.175)
    assert np.isnan(d[3])  # in the inlet


def test_lift_tracker_keeps_last_bed_frame_and_arc_to_surface():
    """Segment 5 is 0.3 m along the tow from the nearest surface segment (ids 0-1 on the
    surface) and 0.08 m deep when last seen in the bed."""
    arc = np.arange(10) * 0.1
    lt = LiftTracker(arc, surface_band_m=0.01)
    ids = np.array([0, 1, 5, 7])
    lt.add(1.0, ids, np.array([0.0, 0.005, 0.05, 0.1]))
    lt.add(1.5, ids, np.array([0.0, 0.004, 0.08, np.nan]))  # 7 has left the bed
    assert lt.depth[5] == pytest.approx(0.08) and lt.oos_m[5] == pytest.approx(0.4)
    assert lt.depth[7] == pytest.approx(0.1) and lt.t_last[7] == 1.0
    assert lt.oos_m[0] == 0.0


def test_distribution_finds_two_quanta():
    """Lengths clustered at 0.1 m and 2.5 m (the two quanta) plus in-sequence zeros: both
    peaks found within one bin, the quantum shares far above the log-uniform reference."""
    rng = np.random.default_rng(3)
    v = np.concatenate([np.zeros(500), rng.normal(0.1, 0.01, 300),
                        rng.normal(2.5, 0.2, 150)])
    d = distribution(v, 0.01)
    assert d["fraction_in_sequence"] == pytest.approx(500 / 950)
    peaks = sorted(d["peaks_m"][:2])
    assert peaks[0] == pytest.approx(0.1, rel=0.25) and peaks[1] == pytest.approx(2.5, rel=0.25)
    m = quantum_match(v, 0.1, 0.01)
    assert m["share_near"] > 0.6 > m["share_log_uniform"]


def test_log_uniform_lengths_have_no_quantum_excess():
    rng = np.random.default_rng(4)
    v = np.exp(rng.uniform(np.log(0.02), np.log(5.0), 5000))
    m = quantum_match(v, 0.1, 0.01)
    assert m["share_near"] == pytest.approx(m["share_log_uniform"], abs=0.03)


def test_own_tow_counts_only_the_tow_laid_after_the_runs_start():
    """A fork started at 10 s: its own-tow figures are those of the pulled segments laid at
    or after 10 s; the whole figures keep every pulled segment."""
    n = 40
    arc = np.arange(n) * 0.01
    lt = LiftTracker(arc, surface_band_m=0.005)
    ids = np.arange(n)
    # the first 20 laid: every other one 2 cm under the surface; the later 20 all on it
    depth = np.where((ids % 2 == 1) & (ids < 20), 0.02, 0.0)
    lt.add(1.0, ids, depth)
    laid = np.where(ids < 20, 5.0, 12.0)
    pulled = np.full(n, 20.0)
    rows = np.zeros((0, 5))
    whole = summarise_bed_order(rows, lt, pulled, 0.01, None, None)
    out = summarise_bed_order(rows, lt, pulled, 0.01, None, None, laid_time_s=laid,
                              own_from_s=10.0)
    assert "own_tow" not in whole
    own = out["own_tow"]
    assert own["laid_from_s"] == 10.0 and own["lift_depth_m"]["n"] == 20
    assert own["lift_depth_m"]["max"] == 0.0 and whole["lift_depth_m"]["max"] == 0.02
    assert out["lift_depth_m"] == whole["lift_depth_m"]
    assert own["out_of_sequence_m"]["n"] == 20
