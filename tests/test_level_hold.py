"""Whether a level-controlled run holds V = U and its level (plaiting.analysis.level_hold),
on synthetic controller readings of known mean, and on a real small run."""

from __future__ import annotations

import numpy as np
import pytest

from plaiting.analysis.level_hold import level_hold

U = 0.5


def _readings(ratio: float, level: float, t_end: float = 120.0, seed: int = 0):
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end, 0.5)
    return t, level + 0.005 * rng.standard_normal(len(t)), U * (ratio + 0.05 *
                                                               rng.standard_normal(len(t)))


def test_a_box_at_v_equals_u_with_its_level_held():
    t, lv, v = _readings(1.0, 0.06)
    r = level_hold(t, lv, v, U, 0.06)
    assert r["v_equals_u"] and r["level_held"]
    assert r["nip_ratio_mean"] == pytest.approx(1.0, abs=0.02)
    assert r["from_s"] == pytest.approx(59.5) and r["n_readings"] == 121
    assert r["within_tolerance_fraction"] > 0.9


def test_a_nip_6_percent_slow_or_a_level_2_cm_off_fails_its_test():
    t, lv, v = _readings(0.94, 0.06)
    r = level_hold(t, lv, v, U, 0.06)
    assert r["v_equals_u"] is False and r["level_held"]
    t, lv, v = _readings(1.0, 0.08)
    r = level_hold(t, lv, v, U, 0.06)
    assert r["v_equals_u"] and r["level_held"] is False
    assert r["level_error_m"] == pytest.approx(0.02, abs=0.002)


def test_stored_length_drift_is_the_rate_the_box_fills():
    t, lv, v = _readings(1.0, 0.06)
    ts = np.linspace(0, 120, 1201)
    r = level_hold(t, lv, v, U, 0.06, series_t_s=ts, stored_m=10.0 + 0.03 * ts)
    assert r["stored_drift_m_per_s"] == pytest.approx(0.03)


def test_a_run_shorter_than_the_window_says_so_and_no_readings_give_none():
    t, lv, v = _readings(1.0, 0.06, t_end=20.0)
    assert "less than the window" in level_hold(t, lv, v, U, 0.06)["note"]
    assert level_hold([], [], [], U, 0.06)["v_equals_u"] is None


def test_jbox_analyse_reports_it_for_a_level_controlled_run(tmp_path):
    from conftest import SMALL, SMALL_LEVEL, write_scenario

    from plaiting.metrics import analyse_run
    from plaiting.sim.run_loop import execute, load_model

    out = str(tmp_path / "r.h5")
    execute(load_model(write_scenario(tmp_path, SMALL_LEVEL), sim_time_s=2.0), out)
    r = analyse_run(out, ["level_hold"])["level_hold"]
    assert r["n_readings"] > 0 and r["target_m"] == pytest.approx(0.02)
    out2 = str(tmp_path / "plain.h5")
    execute(load_model(write_scenario(tmp_path, SMALL, "p.toml"), sim_time_s=0.5), out2)
    assert "no level control" in analyse_run(out2, ["level_hold"])["level_hold"]["reason"]


def test_ratio_windows_show_a_box_that_stores_then_gives_back():
    """A box that stores 0.05 m/s for 30 s, then gives it back for 30 s: V / U 0.9 in the
    first two 15 s windows and 1.1 in the next two, whose 60 s mean is 1.0."""
    from plaiting.analysis.level_hold import ratio_windows

    u = 0.5
    t = np.linspace(100.0, 160.0, 6001)
    stored = 30.0 + np.where(t < 130.0, 0.05 * (t - 100.0), 1.5 - 0.05 * (t - 130.0))
    w = ratio_windows(t, stored, u, 100.0)
    assert [round(x["from_s"]) for x in w] == [100, 115, 130, 145]
    assert [x["nip_ratio"] for x in w] == pytest.approx([0.9, 0.9, 1.1, 1.1])
    lv = np.full_like(t, 0.06)
    r = level_hold(t, lv, np.full_like(t, u), u, 0.06, series_t_s=t, stored_m=stored)
    assert len(r["nip_ratio_windows"]) == 4
    assert ratio_windows(t, stored, 0.0, 100.0) == []
