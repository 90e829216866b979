"""Layer order over a steady bed only: plug order read as +1, and only the late frames count."""

import math

import numpy as np
import pytest

from plaiting.analysis.common import TowShape
from plaiting.analysis.steady_order import steady_order, steady_tension
from plaiting.analysis.tilt_beds import folded_stack
from plaiting.geometry import JBoxGeometry

GEOM = JBoxGeometry(inner_radius_m=0.06, width_m=0.15, inlet_height_m=0.9, outlet_height_m=0.45,
                    depth_m=0.3)
TOW = TowShape(segment_length_m=0.01, thickness_m=0.004, segment_mass_kg=0.0033)


def _frames(reverse: bool, times):
    """A level 8 cm folded stack in the outlet, laid top first (plug order: the earliest
    laid on top) or, with ``reverse``, bottom first; the same bed in every frame."""
    pos, ang = folded_stack(GEOM, TOW, 0.0, 0.08, seed=3)
    order = np.argsort(-pos[:, 1])  # top first
    if reverse:
        order = order[::-1]
    laid = np.empty(len(pos))
    laid[order] = np.arange(len(pos)) * 0.02
    ids = np.arange(len(pos))
    return [(t, ids, pos, ang) for t in times], laid, np.full(len(pos), np.nan), \
        np.arange(len(pos)) * TOW.segment_length_m


@pytest.mark.parametrize("reverse,sign", [(False, 1.0), (True, -1.0)])
def test_bed_order_of_a_stack(reverse, sign):
    frames, laid, pulled, arc = _frames(reverse, 0.5 * np.arange(30))
    r = steady_order(frames, GEOM, TOW, laid, pulled, arc, from_s=0.0)
    assert r["n_frames"] == 30 and r["bed_tau"]["n_frames"] == 30
    assert sign * r["bed_tau"]["mean"] > 0.8
    assert r["bed_tau"]["se_block"] == pytest.approx(0.0, abs=1e-9)  # the same bed each frame
    assert r["n_pulled"] == 0 and r["lift_depth_m"]["n"] == 0


def test_only_segments_pulled_after_from_s_count():
    frames, laid, pulled, arc = _frames(False, [10.0, 10.5, 11.0])
    top = int(np.argmax([p[1] for p in frames[0][2]]))
    pulled[:] = np.nan
    pulled[top] = 11.2  # pulled off the top after from_s: lift depth about 0
    pulled[0] = 5.0  # pulled before from_s: left out
    r = steady_order(frames, GEOM, TOW, laid, pulled, arc, from_s=10.0)
    assert r["n_pulled"] == 1 and r["lift_depth_m"]["n"] == 1
    assert r["lift_depth_m"]["max"] < 0.02


def test_steady_tension_uses_the_late_samples_and_events():
    t = np.arange(0.0, 60.0, 0.004)
    f = np.where(t < 30.0, 10.0, 2.0) + 0.1 * np.sin(2 * math.pi * 5.0 * t)
    ev = [{"t_start_s": 10.0, "t_end_s": 10.5}, {"t_start_s": 40.0, "t_end_s": 40.5}]
    r = steady_tension(t, f, 30.0, [], [], ev)
    assert r["mean_N"] == pytest.approx(2.0, abs=0.01)
    assert r["pillow_force_ratio"]["n_events"] == 1
    assert any(abs(p - 5.0) < 0.3 for p in r["peak_frequencies_hz"])


def test_steady_from_run_reads_a_run_file(tmp_path):
    import h5py

    from plaiting.analysis.steady_order import steady_from_run
    from tests.conftest import write_fake_run

    path = write_fake_run(str(tmp_path / "fake.h5"))
    with h5py.File(path, "r+") as f:  # the hand-made file has no outlet; give it one
        f["geometry"].attrs["outlet_height_m"] = 0.3
        f["tow"].attrs["segment_mass_kg"] = 0.001
    with h5py.File(path, "r") as f:
        r = steady_from_run(f, {}, from_s=0.15)
    assert r["from_s"] == 0.15 and r["order"]["n_frames"] == 2  # frames at 0.2 and 0.3 s
    assert r["order"]["bed_tau"]["mean"] is None  # no outlet bed in that file
    assert "tilt_t_s" not in r["order"]
    # the force series sin(t) from 0.15 s on
    assert r["tension"]["mean_N"] == pytest.approx(np.mean(np.sin(np.arange(0.15, 0.4, 0.001))),
                                                   rel=0.05)
    with h5py.File(path, "r") as f, pytest.raises(ValueError, match="never filled"):
        steady_from_run(f, {})
