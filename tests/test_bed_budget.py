"""The outlet bed's budget by half (plaiting.analysis.bed_budget): exact accounting on
frames of known motion, the transfer-tilt slope on series of known slope, and the report's
command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import analysis_geometry, analysis_tow

from plaiting.analysis.bed_budget import (
    ABOVE,
    BELOW,
    GONE,
    INNER,
    OUTER,
    rigid_share,
    terms,
    transitions,
    zones,
)
from plaiting.analysis.bed_budget_stats import bed_budget, transfer_vs_tilt

GEOM, TOW = analysis_geometry(), analysis_tow()  # a 0.2, b 0.6: mid-line x = 0.4
DY, DT = 0.01, 0.5
SURFACE = 0.1  # m: a flat bed surface


def _flat(position, angle, geom, tow):
    return 0.0, SURFACE, 0.0, None


def _lattice_frames(rows_per_frame: dict[str, int], n_frames: int):
    """A bed of 20 columns (10 a half, 2 cm apart) of segments 1 cm apart, each column
    rising by a whole number of rows a frame (inner, outer), fed from below y = 0 and
    dropped once 5 cm above the surface: (t, ids, pos, angle) frames and the id count."""
    xs = GEOM.a + 0.01 + 0.02 * np.arange(20)
    cols = [{"x": x, "k": rows_per_frame["inner" if x < 0.4 else "outer"],
             "y": list(-0.005 - DY * np.arange(4)[::-1]) + list(0.005 + DY * np.arange(15)),
             "id": []} for x in xs]
    next_id = 0
    for c in cols:
        c["id"] = list(range(next_id, next_id + len(c["y"])))
        next_id += len(c["y"])
    out = []
    for k in range(n_frames):
        ids, pos = [], []
        for c in cols:
            ids += c["id"]
            pos += [(c["x"], y) for y in c["y"]]
        out.append((k * DT, np.array(ids), np.array(pos), np.zeros(len(ids))))
        for c in cols:  # move, drop what is past the strand, feed from below
            c["y"] = [y + c["k"] * DY for y in c["y"]]
            keep = [j for j, y in enumerate(c["y"]) if y < SURFACE + 0.05]
            c["y"], c["id"] = [c["y"][j] for j in keep], [c["id"][j] for j in keep]
            new = [c["y"][0] - DY * (j + 1) for j in range(c["k"])][::-1]
            c["y"] = new + c["y"]
            c["id"] = list(range(next_id, next_id + len(new))) + c["id"]
            next_id += len(new)
    return out, next_id


def test_a_bed_of_known_flow_gives_its_rates_exactly():
    """Inner columns rise a row a frame, outer ones two: 10 and 20 segments cross the
    section and the surface per 0.5 s interval, 0.2 and 0.4 m/s of tow, an inner share of
    1/3 in the rise and the lift, no crossing, the halves' counts held."""
    frames, n = _lattice_frames({"inner": 1, "outer": 2}, 12)
    b = bed_budget(frames, GEOM, TOW, n, surface=_flat)
    assert b["n_intervals"] == 11 and b["closure_m_per_s"] == 0.0
    for k, v in (("rise_inner", 0.2), ("rise_outer", 0.4), ("lift_inner", 0.2),
                 ("lift_outer", 0.4), ("transfer", 0.0), ("dn_inner", 0.0),
                 ("dn_outer", 0.0)):
        np.testing.assert_allclose(b[k], v, atol=1e-12, err_msg=k)
    assert b["rise_inner_share"]["share"] == pytest.approx(1 / 3)
    assert b["lift_inner_share"]["share"] == pytest.approx(1 / 3)
    assert b["mean"]["rise_outer"]["mean"] == pytest.approx(0.4)
    # across the duct, six bins: each bin's share is its columns' rows a frame
    p = b["profile"]
    xs = GEOM.a + 0.01 + 0.02 * np.arange(20)
    k = np.where(xs < 0.4, 1, 2)
    b_of = np.clip(np.searchsorted(p["edges_m"], xs, side="right") - 1, 0, 5)
    want = np.bincount(b_of, weights=k, minlength=6) / k.sum()
    np.testing.assert_allclose(p["rise_share"], want)
    np.testing.assert_allclose(p["lift_share"], want)
    np.testing.assert_allclose(p["lateral_flux_m_per_s"], 0.0, atol=1e-12)
    assert len(p["edge_x_m"]) == 5 and p["edge_x_m"][2] == pytest.approx(0.4)
    np.testing.assert_allclose(sum(p["rigid_share"]), 1.0)


def test_moves_between_zones_are_netted_and_the_halves_balance():
    """One segment crosses the mid-line inward, one flickers above the surface and back,
    one leaves the frame (past the nip) from the outer half, one sinks back under the
    section: each term counts the net move, and dN = rise - lift -+ transfer."""
    at = {0: (0.45, 0.05), 1: (0.3, 0.09), 2: (0.5, 0.08), 3: (0.25, 0.01)}
    f0 = (0.0, np.array(list(at)), np.array(list(at.values())), np.zeros(4))
    f1 = (0.5, np.array([0, 1, 3]), np.array([(0.35, 0.05), (0.3, 0.11), (0.25, -0.01)]),
          np.zeros(3))
    f2 = (1.0, np.array([0, 1, 3]), np.array([(0.35, 0.05), (0.3, 0.09), (0.25, -0.01)]),
          np.zeros(3))
    b = bed_budget([f0, f1, f2], GEOM, TOW, 4, surface=_flat)
    L = TOW.segment_length_m
    assert b["transfer"][0] * DT / L == -1  # the crossing, outer to inner
    assert b["lift_outer"][0] * DT / L == 1  # segment 2, gone
    assert b["lift_inner"][0] * DT / L == 1 and b["lift_inner"][1] * DT / L == -1  # flicker
    assert b["rise_inner"][0] * DT / L == -1  # segment 3 sank under the section
    assert b["lift_inner"].sum() == 0.0 and b["closure_m_per_s"] == 0.0
    assert b["dn_inner"][0] * DT / L == -1 and b["dn_outer"][0] * DT / L == -2
    # the profile's own balance gives the crossing at the mid-line (the middle of 5 edges),
    # and nothing through the walls (the closure checks both)
    rise, lift, dn = (np.asarray(b[k]) for k in ("rise_bins", "lift_bins", "dn_bins"))
    flux = np.cumsum(rise - lift - dn, axis=1)
    assert flux[0, 2] == -1 and (flux[:, -1] == 0).all()
    assert b["profile"]["lateral_flux_m_per_s"][2] == pytest.approx(-L / DT / 2)  # mean of 2


def test_zones_and_transitions():
    pos = np.array([(0.3, 0.05), (0.5, 0.05), (0.3, 0.2), (0.3, -0.05), (-0.3, 0.5),
                    (5.0, 5.0)])
    z = zones(pos, GEOM, 0.0, SURFACE)
    assert z.tolist() == [INNER, OUTER, ABOVE, BELOW, BELOW, ABOVE]
    # with a sloped line the same point is in the bed or above it
    assert zones(pos[:1], GEOM, -0.5, 0.2)[0] == INNER  # line at x = 0.3: y = 0.05
    assert zones(pos[:1], GEOM, -0.5, 0.19)[0] == ABOVE
    # no bed: the duct holds no bed zone
    assert set(zones(pos, GEOM, math.nan, math.nan).tolist()) <= {BELOW, ABOVE}
    T = transitions(np.array([BELOW, INNER, GONE], np.int8),
                    np.array([INNER, GONE, BELOW], np.int8))
    assert T.sum() == 3 and T[BELOW, INNER] == T[INNER, GONE] == T[GONE, BELOW] == 1
    assert terms(T) == {"rise_inner": 1, "rise_outer": 0, "lift_inner": 1, "lift_outer": 0,
                        "transfer": 0}


def test_rigid_share():
    # flux proportional to r over a <= r <= b: the inner half's share by integration
    a, b = 0.06, 0.21
    r = np.linspace(a, b, 200001)
    mid = 0.5 * (a + b)
    share = np.trapezoid(r * (r < mid), r) / np.trapezoid(r, r)
    assert rigid_share(a, b) == pytest.approx(share, abs=1e-5)
    assert rigid_share(1.0, 1.0 + 1e-6) == pytest.approx(0.5, abs=1e-6)


def test_transfer_slope_recovers_a_known_creep_with_an_honest_error():
    """Series with a known slope (-2 mm/s per degree) under autocorrelated tilt and noise:
    the slope's 95 % interval (t on N_eff - 2) covers it in 90-98 % of 400 draws."""
    rng = np.random.default_rng(5)
    hit = 0
    for _ in range(400):
        e = rng.normal(0, 1, 120)
        tilt = np.empty(120)
        tilt[0] = e[0]
        for i in range(1, 120):
            tilt[i] = 0.5 * tilt[i - 1] + e[i] * 6.0
        tr = -0.002 * tilt - 0.015 + rng.normal(0, 0.04, 120)
        r = transfer_vs_tilt(tilt, tr)
        hit += abs(r["slope"] + 0.002) <= 1.96 * r["slope_se"]
    assert 0.90 < hit / 400 < 0.98, hit / 400


def test_the_command_refuses_bad_input_in_one_line(tmp_path, capsys):
    from plaiting.report.bed_budget import main

    assert main([str(tmp_path / "none.h5")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "none.h5" in err and len(err.splitlines()) == 1
    assert main([str(tmp_path / "none.h5"), "--section", "-1"]) == 2
    assert "--section" in capsys.readouterr().err
    assert main([f"{tmp_path / 'none.h5'}@5:1"]) == 2
    assert "ends before it starts" in capsys.readouterr().err


def test_a_window_without_two_frames_is_refused(tmp_path, capsys):
    from conftest import write_fake_run

    from plaiting.report.bed_budget import main

    run = write_fake_run(str(tmp_path / "r.h5"))
    assert main([run, "--from", "50", "--to", "60"]) == 2
    err = capsys.readouterr().err.strip()
    assert "holds 0 frame(s)" in err and "--from/--to" in err and len(err.splitlines()) == 1


def test_over_runs_relates_the_runs_tilt_to_their_crossing():
    """Run summaries on a known line (tilt = 20 x crossing fraction, + noise): the slope is
    recovered within its SE band, and fewer than three runs give no figure."""
    from plaiting.report.bed_budget import across_runs, crossing_fraction

    rng = np.random.default_rng(3)
    x = rng.uniform(-0.06, -0.01, 12)
    runs = [{"transfer_m_per_s": v * 0.45, "lift_m_per_s": 0.45,
             "tilt_deg": 20.0 * v + rng.normal(0, 0.1)} for v in x]
    for r in runs:
        r["crossing_fraction"] = crossing_fraction(r)
    a = across_runs(runs)
    assert a["n"] == 12 and a["r"] > 0.8
    assert abs(a["slope_deg"] - 20.0) < 3 * a["slope_se_deg"]
    assert across_runs(runs[:2])["r"] is None


def test_a_ledger_entry_gives_the_budget_its_run_file_gives():
    """An entry carries the budget's series as lists (NaN as null, through JSON); its
    budget over a window is the same as the series' own, and the pulled tow is the mean
    nip speed of the window's frames."""
    import json

    from plaiting.analysis.bed_budget import as_lists, budget_series
    from plaiting.analysis.bed_budget_stats import summarise
    from plaiting.report.bed_budget import entry_budget

    frames, n = _lattice_frames({"inner": 1, "outer": 3}, 14)
    ser = budget_series(frames, GEOM, TOW, n, surface=_flat)
    t_fr = [f[0] for f in frames]
    entry = json.loads(json.dumps({
        "name": "r", "seed": 2, "params": {"emitter.period_s": 5.4},
        "series": {"bed_budget": as_lists(ser),
                   "frames": {"t_s": t_fr, "nip_speed_m_per_s": [None] + [0.8] * 13}}}))
    b = entry_budget(entry, 1.0, 5.0)
    ref = summarise(ser, 1.0 + 1e-6, 5.0)
    assert b["budget"]["n_intervals"] == ref["n_intervals"] == 8
    assert b["rise_inner_share"] == pytest.approx(0.25) == ref["rise_inner_share"]["share"]
    assert b["lift_m_per_s"] == pytest.approx(0.8) and b["pulled_m_per_s"] == 0.8
    assert (b["from_s"], b["to_s"]) == (1.0, 5.0) and b["emitter"]["period_s"] == 5.4
    assert entry_budget({"series": {}}) is None


def test_the_command_reads_a_ledger_and_says_what_it_lacks(tmp_path, capsys):
    import json

    from plaiting.analysis.bed_budget import as_lists, budget_series
    from plaiting.report.bed_budget import main

    frames, n = _lattice_frames({"inner": 1, "outer": 2}, 8)
    ser = as_lists(budget_series(frames, GEOM, TOW, n, surface=_flat))
    led = tmp_path / "led"
    led.mkdir()
    base = {"ledger_version": 1, "status": "complete", "seed": 1, "params": {}, "metrics": {},
            "scenario_sha256": "x", "fingerprint": "f"}
    (led / "a.json").write_text(json.dumps({**base, "name": "a", "series": {
        "bed_budget": ser, "frames": {"t_s": [f[0] for f in frames]}}}))
    (led / "b.json").write_text(json.dumps({**base, "name": "b", "series": {}}))
    assert main(["--ledger", str(led), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["run"] for r in out["runs"]] == ["a"]
    assert out["runs"][0]["rise_inner_share"] == pytest.approx(1 / 3)
    assert out["notes"] == ["1 ledger entries carry no budget (made before it was recorded): "
                            "give their run files"]
    (led / "a.json").unlink()
    assert main(["--ledger", str(led)]) == 2
    assert "1 ledger entries carry no budget" in capsys.readouterr().err
    assert main(["--ledger", str(tmp_path / "none")]) == 2
    assert main(["--ledger", str(led), "--section", "0.02"]) == 2


def test_the_bed_can_end_at_its_columns_rather_than_the_line():
    """A dome: with the fitted line its crown is above the bed, with the columns' heights in
    it; a column with no height is left out of the interpolation."""
    pos = np.array([(0.4, 0.12), (0.25, 0.07)])
    cols = (np.array([0.25, 0.4, 0.55, 0.58]), np.array([0.08, 0.13, 0.08, np.nan]))
    assert zones(pos, GEOM, 0.0, SURFACE).tolist() == [ABOVE, INNER]
    assert zones(pos, GEOM, 0.0, SURFACE, columns=cols).tolist() == [OUTER, INNER]


def test_the_tilt_is_set_beside_each_end_of_the_bed():
    """Series where the tilt swings with the delivery's inner-outer difference and not with
    the lift's: the first link is found (strongly negative), the second is not."""
    from plaiting.analysis.bed_budget_stats import summarise

    rng = np.random.default_rng(9)
    n = 120
    d_rise = rng.normal(0.0, 0.1, n)
    ser = {"t_s": 0.5 * np.arange(1, n + 1), "rise_inner": 0.2 + d_rise / 2,
           "rise_outer": 0.3 - d_rise / 2, "lift_inner": 0.2 + rng.normal(0, 0.05, n),
           "lift_outer": 0.3 + rng.normal(0, 0.05, n), "transfer": np.zeros(n),
           "dn_inner": np.zeros(n), "dn_outer": np.zeros(n),
           "tilt_deg": -20.0 * d_rise + rng.normal(0.0, 1.0, n)}
    b = summarise(ser)
    assert b["rise_difference_vs_tilt"]["r"] < -0.8
    lo, hi = b["lift_difference_vs_tilt"]["ci_low"], b["lift_difference_vs_tilt"]["ci_high"]
    assert lo < 0 < hi


def test_a_term_that_makes_the_swings_goes_with_the_tilts_rate_not_the_tilt():
    """The lift's inner-outer difference set to the tilt's rate of change (a swing made by
    the lift): its r with the tilt itself is ~0, with the rate ~1; the delivery, in phase
    with the tilt, the other way round."""
    from plaiting.analysis.bed_budget_stats import summarise

    rng = np.random.default_rng(4)
    n = 240
    t = 0.5 * np.arange(1, n + 1)
    tilt = 6.0 * np.sin(2 * math.pi * t / 7.0) + rng.normal(0.0, 0.2, n)
    d_lift = 0.01 * np.gradient(tilt, t)
    ser = {"t_s": t, "rise_inner": 0.2 - 0.002 * tilt, "rise_outer": 0.3 + 0.002 * tilt,
           "lift_inner": 0.2 + d_lift / 2, "lift_outer": 0.3 - d_lift / 2,
           "transfer": np.zeros(n), "dn_inner": np.zeros(n), "dn_outer": np.zeros(n),
           "tilt_deg": tilt}
    b = summarise(ser)
    assert b["lift_difference_vs_tilt_rate"]["r"] > 0.95
    assert abs(b["lift_difference_vs_tilt"]["r"]) < 0.15
    assert b["rise_difference_vs_tilt"]["r"] < -0.95
    assert abs(b["rise_difference_vs_tilt_rate"]["r"]) < 0.15


def test_the_tilts_rate_is_taken_over_joined_intervals_only():
    """A known linear tilt (2 deg/s) over intervals with one skipped: the rate is 2 where
    both neighbours join, NaN at the ends and beside the gap."""
    from plaiting.analysis.bed_budget_stats import tilt_rate

    t = np.array([0.5, 1.0, 1.5, 2.0, 3.0, 3.5, 4.0])  # the interval ending at 2.5 s skipped
    r = tilt_rate(t, 2.0 * t, np.full(7, 0.5))
    assert np.isnan(r[[0, 3, 4, 6]]).all()
    assert np.allclose(r[[1, 2, 5]], 2.0)
    assert np.isnan(tilt_rate(t[:2], t[:2])).all()
