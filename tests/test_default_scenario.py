"""The default scenario end to end (long: behind the 'physics' marker, run by .ci/run).

Tolerances: mass balance exact to the segment (lost 0, escaped 0), emitted length = U x feed
time within one segment, tow pulled off the outlet, a packed inlet bed (inlet holds at least
a quarter of the tow in the box).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from plaiting.cli import analyse_file, main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.physics
def test_default_scenario_fills_flows_and_is_pulled_off(tmp_path):
    out = tmp_path / "default.h5"
    assert main(["run", os.path.join(ROOT, "scenarios", "scaled_box.toml"), "-o", str(out),
                 "--quiet"]) == 0
    res = analyse_file(str(out))
    mb = res["mass_balance"]
    assert mb["lost_m"] == 0 and mb["escaped_segments"] == 0
    u, t = 0.5, 90.0
    assert abs(mb["emitted_m"] - u * t) <= 0.01 + 1e-9
    assert mb["pulled_m"] > 0
    import h5py

    from dem.io.runfile import read_frame

    with h5py.File(out) as f:
        last = read_frame(f, f["frames/time_s"].shape[0] - 1)
    in_inlet = np.count_nonzero((last["position_m"][:, 0] < -0.06) & (last["position_m"][:, 1] > 0))
    assert in_inlet >= 0.25 * len(last["seg_id"])
