"""The benchmark runs and reports its figures (no timing is asserted: figures are read, not
tested; see `jbox bench`)."""

from __future__ import annotations

import json

import numpy as np

from plaiting.cli import main


def test_bench_reports_both_loops(capsys):
    assert main(["bench", "--json", "--sizes", "300", "--steps", "30"]) == 0
    res = json.loads(capsys.readouterr().out)
    row = res["rows"][0]
    assert row["segments"] == 300 and row["steps"] == 30
    for key in ("bare_segment_steps_per_s", "full_segment_steps_per_s", "full_over_bare",
                "bare_bbtree_segment_steps_per_s"):
        assert row[key] > 0


def test_zones_share_of_segments_above_inlet_cuts(tmp_path):
    """The shares fall as the cut rises and the bottom cut counts every inlet segment."""
    from conftest import SMALL, write_scenario

    from dem.io.reader import open_run
    from dem.io.runfile import read_frame
    from plaiting.bench.zones import inlet_shares
    from plaiting.geometry import JBoxGeometry
    from plaiting.sim.run_loop import execute, load_model

    out = str(tmp_path / "z.h5")
    execute(load_model(write_scenario(tmp_path, SMALL), sim_time_s=1.0), out)
    r = inlet_shares(out, [0.0, 0.05, 0.1], every=1)
    s = r["shares"]
    assert s[0.0] >= s[0.05] >= s[0.1] and r["frames"] > 0
    with open_run(out) as f:  # the last frame by hand
        g = JBoxGeometry.from_attrs(f["geometry"].attrs)
        p = read_frame(f, f["frames/time_s"].shape[0] - 1)["position_m"]
    one = inlet_shares(out, [0.0], t_from=float(r["to_s"]), every=1)["shares"][0.0]
    assert one == (np.count_nonzero((p[:, 0] <= -g.a) & (p[:, 1] > 0)) / len(p))
