"""Process variants: the arm's path and speed against their formulas; the tilt controller's
response to synthetic tilt signals, limits respected; variants off cost nothing."""

from __future__ import annotations

import math

import h5py
import numpy as np
import pytest

from plaiting.scenario import load
from plaiting.sim.emitter import ArmPath
from plaiting.sim.model import compile_model
from plaiting.sim.pi_law import PILaw
from plaiting.sim.tilt_feedback import TiltController


def _path(arm: ArmPath, t_end: float, n: int = 200001):
    t = np.linspace(0.0, t_end, n)
    return t, np.array([arm.x(s) for s in t])


def test_inner_dwell_time_and_speeds():
    L, tp, d = 0.5, 9.1, 0.4
    arm = ArmPath(-0.7, -0.2, 4.0, tp, 0.0, inner_dwell=d)
    t, x = _path(arm, 10 * tp)
    inner = x > -0.45
    frac = np.mean(inner)
    assert abs(frac - (1 + d) / 2) < 2e-3  # (1 + d) / 2 of the time on the inner half
    v = np.abs(np.diff(x)) / np.diff(t)
    mid = 0.5 * (x[1:] + x[:-1])
    v_in = np.median(v[mid > -0.40])
    v_out = np.median(v[mid < -0.50])
    assert math.isclose(v_in, 2 * L / ((1 + d) * tp), rel_tol=1e-6)
    assert math.isclose(v_out, 2 * L / ((1 - d) * tp), rel_tol=1e-6)
    assert x.min() >= -0.7 - 1e-12 and x.max() <= -0.2 + 1e-12
    # continuous: no jumps larger than the fastest speed allows
    assert np.max(np.abs(np.diff(x))) <= v_out * (t[1] - t[0]) * (1 + 1e-6)


def test_modulation_adds_a_clipped_sine():
    arm0 = ArmPath(-0.7, -0.2, 4.0, 9.1, 0.1)
    arm = ArmPath(-0.7, -0.2, 4.0, 9.1, 0.1, modulation_amplitude_m=0.02,
                  modulation_frequency_hz=2.0)
    for s in np.linspace(0.5, 8.0, 40):
        expect = min(max(arm0.x(s) + 0.02 * math.sin(2 * math.pi * 2.0 * s), -0.7), -0.2)
        assert math.isclose(arm.x(s), expect, abs_tol=1e-12)


def test_arm_speed_ratio_sets_the_period(small_scenario):
    m = compile_model(load(small_scenario, ["emitter.arm_speed_ratio=0.5"]))
    assert math.isclose(m.arm.tip_speed_m_per_s, 0.5 * m.feed_speed_m_per_s, rel_tol=1e-12)
    m0 = compile_model(load(small_scenario))
    assert m0.arm.inner_dwell == 0 and m0.arm.modulation_amplitude_m == 0
    assert m0.scenario.tilt_feedback is None


def test_law_proportional_response_and_limits():
    law = PILaw(kp=0.05, ki_per_s=0.0, min_ratio=0.8, max_ratio=1.2)
    assert math.isclose(law.step(2.0, 1.0), 1.1)
    assert math.isclose(law.step(-2.0, 1.0), 0.9)
    assert law.step(10.0, 1.0) == 1.2 and law.step(-10.0, 1.0) == 0.8
    assert law.step(float("nan"), 1.0) == 0.8  # no reading: hold


def test_law_integral_removes_a_steady_error_and_does_not_wind_up():
    law = PILaw(kp=0.0, ki_per_s=0.01, min_ratio=0.5, max_ratio=1.5)
    ratios = [law.step(1.0, 1.0) for _ in range(30)]
    np.testing.assert_allclose(ratios[:5], 1 + 0.01 * np.arange(1, 6))
    for _ in range(200):
        law.step(5.0, 1.0)  # saturates at 1.5
    assert law.ratio == 1.5
    # anti-windup: the integral stopped at saturation, so one reversed error moves it at once
    assert law.step(-5.0, 1.0) < 1.5


def test_controller_samples_on_its_period_with_noise():
    law = PILaw(0.02, 0.0, 0.8, 1.2)
    c = TiltController(law, 0.5, 1.0, 0.5, 0.0, np.random.default_rng(0))
    speeds = []
    t = 0.0
    while t < 100.0:
        if t >= c.next_sample_s:  # the loop's AfterPeriod clock
            speeds.append(c.sample(t, 3.0))
        t += 0.01
    assert len(c.log["time_s"]) == 100
    assert np.allclose(np.diff(c.log["time_s"]), 1.0, atol=0.011)
    meas = np.array(c.log["tilt_measured_deg"])
    assert abs(meas.mean() - 3.0) < 0.15 and abs(meas.std() - 0.5) < 0.1
    assert all(0.8 * 0.5 <= v <= 1.2 * 0.5 for v in speeds)


def test_controller_actions_are_recorded_in_the_run_file(small_scenario, tmp_path):
    from plaiting.sim.run_loop import execute

    scn = load(small_scenario, ["tilt_feedback.sample_period_s=0.2", "run.sim_time_s=1.0"])
    out = tmp_path / "c.h5"
    execute(compile_model(scn), str(out))
    with h5py.File(out) as f:
        assert "controller" in f
        n = f["controller/time_s"].shape[0]
        assert f["controller/speed_ratio"].shape == (n,)
        if n:
            r = f["controller/speed_ratio"][:]
            assert np.all((r >= 0.8) & (r <= 1.2))


@pytest.mark.parametrize("key", ["emitter.inner_dwell_fraction=0.9",
                                 "emitter.arm_speed_ratio=1.5", "tilt_feedback.min_ratio=0"])
def test_variant_ranges_are_validated(small_scenario, key):
    from plaiting.errors import InputError

    with pytest.raises(InputError):
        load(small_scenario, [key])


def _drive(c: TiltController, tilts) -> np.ndarray:
    """One reading per sample period, at t = k * period; the ratios the law returned."""
    return np.array([c.sample(k * c.sample_period_s, float(x)) / c.base_speed_m_per_s
                     for k, x in enumerate(tilts)])


def test_averaged_controller_acts_on_the_mean_of_its_window():
    """With ``average_s`` the law's error is the mean of the last ``average_s`` of readings
    (computed here independently with a convolution); the bed's rocking (white, sd 8°) about
    a mean of 2° then saturates the trim rarely, where the law on single readings sits at a
    limit about one sample in four (kp 0.02 saturates beyond ±10° of error: P(N(2, 8) > 10)
    + P(N(2, 8) < -10) = 0.159 + 0.067 = 0.226; 3 sd of 4000 samples is 0.02)."""
    rng = np.random.default_rng(5)
    tilts = 2.0 + 8.0 * rng.standard_normal(4000)
    kp, window = 0.02, 10  # readings per window: average_s = 10 s at 1 s
    c = TiltController(PILaw(kp, 0.0, 0.8, 1.2), 0.5, 1.0, 0.0, 0.0, np.random.default_rng(0),
                       average_s=10.0)
    got = _drive(c, tilts)
    mean = np.convolve(tilts, np.ones(window) / window)[:tilts.size]
    mean[:window] = np.cumsum(tilts[:window]) / np.arange(1, window + 1)  # the first readings
    np.testing.assert_allclose(got, np.clip(1 + kp * mean, 0.8, 1.2), rtol=0, atol=1e-12)
    single = _drive(TiltController(PILaw(kp, 0.0, 0.8, 1.2), 0.5, 1.0, 0.0, 0.0,
                                   np.random.default_rng(0)), tilts)
    at_limit = lambda r: np.mean((r <= 0.8) | (r >= 1.2))  # noqa: E731
    assert 0.206 < at_limit(single) < 0.246
    assert at_limit(got) < 0.001  # the mean's sd is 8 / sqrt(10) = 2.5°: 10° is 3 sd away
    # and both answer the mean tilt the same: a mean ratio of 1 + kp * 2 (within its noise)
    assert abs(got.mean() - (1 + kp * 2.0)) < 3 * kp * 2.53 / np.sqrt(tilts.size / window)


def test_averaged_controller_skips_no_bed_readings_and_resumes_from_its_log():
    """No-bed (NaN) readings are left out of the window; a controller pickled part-way (as a
    checkpoint holds it) goes on exactly as the unbroken one; one pickled before the window
    existed (no ``average_s`` of its own) acts on single readings."""
    import pickle

    tilts = np.array([4.0, np.nan, 2.0, 6.0, np.nan, np.nan, 1.0, 3.0, 5.0, 7.0])
    c = TiltController(PILaw(0.02, 0.001, 0.8, 1.2), 0.5, 1.0, 0.0, 0.0,
                       np.random.default_rng(0), average_s=3.0)
    whole = _drive(c, tilts)
    # the window (t - 3, t] by hand, NaNs left out: the errors the law must have seen
    law = PILaw(0.02, 0.001, 0.8, 1.2)
    by_hand = [law.step(e, 1.0) for e in (4, 4, 3, 4, 4, 6, 1, 2, 3, 5)]
    np.testing.assert_allclose(whole, by_hand, rtol=0, atol=1e-12)
    first = TiltController(PILaw(0.02, 0.001, 0.8, 1.2), 0.5, 1.0, 0.0, 0.0,
                           np.random.default_rng(0), average_s=3.0)
    head = _drive(first, tilts[:6])
    rest = pickle.loads(pickle.dumps(first))
    tail = [rest.sample(k * 1.0, float(x)) / 0.5 for k, x in enumerate(tilts[6:], start=6)]
    np.testing.assert_array_equal(np.concatenate([head, tail]), whole)
    old = TiltController(PILaw(0.02, 0.0, 0.8, 1.2), 0.5, 1.0, 0.0, 0.0,
                         np.random.default_rng(0))
    del old.__dict__["average_s"]  # as unpickled from a checkpoint made before the key
    assert old.average_s == 0.0 and math.isclose(old.sample(0.0, 5.0) / 0.5, 1.1)
