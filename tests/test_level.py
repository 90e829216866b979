"""Level control of pull-off: fill at V < U, then hold the outlet bed at its target."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plaiting.sim.level import LevelController
from plaiting.sim.pi_law import PILaw

U, W = 0.5, 0.15


def _tank(ctl: LevelController, t_end: float, dt: float = 0.01, lag_s: float = 0.0):
    """A synthetic box: tow stored S' = U - V; the outlet bed rises once the box holds
    S0 = 10 m, by 1 cm per 1 m stored beyond it, seen ``lag_s`` late."""
    stored, t, hist = 0.0, 0.0, []
    speed = ctl.speed_m_per_s
    while t < t_end:
        level = max(0.0, (stored - 10.0) * 0.01)
        if t >= ctl.next_sample_s:  # the loop's AfterPeriod clock
            seen = hist[-int(lag_s / dt) - 1][1] if lag_s and len(hist) > lag_s / dt else level
            speed = ctl.sample(t, seen if seen > 0 else math.nan)
        stored += (U - speed) * dt
        hist.append((t, level, speed))
        t += dt
    return np.array(hist)


def _ctl(**kw):
    args = dict(kp=2.0, ki_per_s=0.2, min_ratio=0.3, max_ratio=1.5)
    args.update(kw)
    return LevelController(PILaw(**args), U, W, target_m=0.05, fill_ratio=0.4,
                           sample_period_s=0.5)


def test_fills_at_the_fill_ratio_then_holds_the_target():
    ctl = _ctl()
    h = _tank(ctl, 400.0, lag_s=1.0)
    # the fill: V = 0.4 U until the level first reaches 5 cm (10 m + 5 m stored at 0.3 m/s)
    assert ctl.fill_end_s == pytest.approx(15.0 / (0.6 * U), abs=1.5)
    before = h[h[:, 0] < ctl.fill_end_s - 0.5]
    assert np.allclose(before[:, 2], 0.4 * U)
    late = h[h[:, 0] > 300.0]
    assert abs(late[:, 1].mean() - 0.05) < 0.002  # holds the target within 2 mm
    assert abs(late[:, 2].mean() - U) < 0.01 * U  # at V = U: neither fills nor empties
    assert set(ctl.log) == {"time_s", "level_m", "nip_speed_m_per_s"}
    assert len(ctl.log["time_s"]) == len(ctl.log["level_m"]) == len(ctl.log["nip_speed_m_per_s"])
    assert ctl.attrs()["fill_end_s"] == ctl.fill_end_s


def test_no_bed_reads_as_empty_and_never_ends_the_fill():
    ctl = _ctl()
    for k in range(10):
        assert ctl.sample(0.5 * k, math.nan) == pytest.approx(0.4 * U)
    assert ctl.fill_end_s is None and math.isnan(ctl.attrs()["fill_end_s"])
    assert ctl.log["level_m"] == [0.0] * 10


def test_law_saturates_without_winding_up():
    law = PILaw(kp=1.0, ki_per_s=1.0, min_ratio=0.5, max_ratio=1.5)
    for _ in range(100):
        assert law.step(5.0, 1.0) == 1.5  # far above target: saturated, integral frozen
    assert law.integral == 0.0
    assert law.step(0.0, 1.0) == 1.0  # back at target: no stored wind-up
    assert law.step(math.nan, 1.0) == 1.0  # no reading: hold


def test_threaded_level_controlled_run_writes_level_and_speed(tmp_path, small_scenario):
    import h5py

    from plaiting.analysis.run_metrics import all_metrics
    from plaiting.cli import main

    out = tmp_path / "lv.h5"
    sets = ["puller.start=threaded", "level_control.target_height_m=0.03",
            "level_control.fill_ratio=0.5", "puller.start_outlet_height_m=0.2"]
    args = ["run", str(small_scenario), "-o", str(out), "--quiet"]
    for s in sets:
        args += ["--set", s]
    assert main(args) == 0
    with h5py.File(out, "r") as f:
        g = f["level_control"]
        t, lv, v = g["time_s"][:], g["level_m"][:], g["nip_speed_m_per_s"][:]
        assert len(t) == len(lv) == len(v) > 0
        assert t[0] < 1.8  # gripped once the leading end landed (no 0.2 m column in 2 s)
        assert np.allclose(v[:3], 0.5 * U)  # filling at half the feed speed
        ts, force = f["series/time_s"][:], f["series/pull_force_N"][:]
        assert force[ts < t[0]].max() == 0.0 and force[ts > t[0] + 0.1].max() > 0.0  # pulling
        assert np.isnan(g.attrs["fill_end_s"]) or g.attrs["fill_end_s"] >= t[0]
        m = all_metrics(f, {"bed_tilt"})
    bt = m["bed_tilt"]
    assert "fraction_of_steady_frames" in bt and "fill_end_s" in bt
