"""Scrumple length of a tow folded at a known length, and the reversal kernel against numpy."""

import math

import numpy as np
import pytest

from plaiting.analysis.scrumple import (
    crimp_wavelength_m,
    reversal_kernel,
    reversal_numpy,
    summarise_scrumple,
    sweep_folds,
    sweep_windows,
)

L = 0.01  # segment length (m)


def folded_tow(fold_m: float, n: int, crimp_m: float = 0.04, crimp_rad: float = 0.35,
               bias: float = 0.2, turn_m: float = 0.02, seed: int = 0):
    """Centres (n, 2) of a tow laid back and forth: folds of arc length fold_m (1 +- bias)
    alternating in x, each a straight run ending in a half turn of arc turn_m, with a crimp
    zigzag and a little noise. The horizontal tangent reverses mid-turn, once per fold."""
    rng = np.random.default_rng(seed)
    s = (np.arange(n) + 0.5) * L
    lengths = fold_m * (1 + bias * (-1.0) ** np.arange(n))  # more folds than needed
    ends = np.cumsum(lengths)
    k = np.searchsorted(ends, s)  # fold index of each centre
    into = s - (ends[k] - lengths[k])
    turning = np.clip((into - (lengths[k] - turn_m)) / turn_m, 0, 1)
    phi = math.pi * (k + turning)  # heading 0, pi, 2 pi, ...; half turn at each fold's end
    phi = phi + crimp_rad * np.sin(2 * math.pi * s / crimp_m) + rng.normal(0, 0.05, n)
    steps = L * np.stack([np.cos(phi), np.sin(phi)], axis=1)
    return np.cumsum(steps, axis=0)


def test_reversal_kernel_matches_numpy():
    rng = np.random.default_rng(3)
    for _ in range(20):
        tx = np.cumsum(rng.normal(0, 0.3, 500))
        tx = np.clip(tx / 3, -1, 1)
        np.testing.assert_array_equal(reversal_kernel(tx, 0.3), reversal_numpy(tx, 0.3))


def test_reversals_of_a_square_wave():
    tx = np.repeat([1.0, -1.0, 1.0, -1.0], 10)
    np.testing.assert_array_equal(reversal_kernel(tx, 0.3), [10, 20, 30])


@pytest.mark.parametrize("fold_m", [0.08, 0.15])
def test_fold_length_of_folded_tow(fold_m):
    n = 600
    pos = folded_tow(fold_m, n)
    d = sweep_folds(np.arange(n), pos, L, half_window=2)
    assert d["fold_length_m"] == pytest.approx(fold_m, rel=0.05)
    assert d["spectral_length_m"] == pytest.approx(fold_m, rel=0.15)
    assert d["n_folds"] == pytest.approx(n * L / fold_m, abs=1.5)


def test_gaps_in_ids_split_the_tow():
    pos = folded_tow(0.1, 400)
    ids = np.concatenate([np.arange(200), np.arange(250, 400)])
    d = sweep_folds(ids, pos[ids], L, half_window=2)
    assert d["laid_length_m"] == pytest.approx(350 * L)
    assert d["fold_length_m"] == pytest.approx(0.1, rel=0.15)


def test_crimp_wavelength_from_rest_angles():
    s = np.arange(400) * L
    rest = 0.3 * np.sign(np.sin(2 * math.pi * (s + 0.5 * L) / 0.04))
    assert crimp_wavelength_m(rest, L) == pytest.approx(0.04, rel=0.05)
    assert math.isnan(crimp_wavelength_m(np.zeros(10), L))


def test_summary_and_reason():
    per = [dict(n_folds=10, fold_length_m=0.1, laid_length_m=1.0, spectral_length_m=0.11,
                t_s=1.0),
           dict(n_folds=12, fold_length_m=0.09, laid_length_m=1.0, spectral_length_m=0.1,
                t_s=2.0)]
    s = summarise_scrumple(per, speed_m_per_s=1.0, arm_speed_m_per_s=0.1, width_m=0.4,
                           crimp_m=0.04)
    assert s["length_m"] == pytest.approx(0.095)
    assert s["fold_counts"] == [10, 12]
    assert s["excess_length_per_sweep_m"] == pytest.approx(3.6)
    # a sweep whose tow was not found settled: no count, not zero
    few = dict(n_folds=0, fold_length_m=float("nan"), laid_length_m=0.1, spectral_length_m=0.1,
               t_s=3.0, duration_s=1.0)
    s = summarise_scrumple(per + [few], 1.0, 0.1, 0.4, 0.04)
    assert s["fold_counts"] == [10, 12, None]
    assert s["folds_times_length_m"] == pytest.approx(11 * 0.095)
    empty = summarise_scrumple([], 1.0, 0.1, 0.4, float("nan"))
    assert empty["length_m"] is None and "reason" in empty


def test_sweep_windows_follow_the_arm():
    t = np.arange(0.0, 10.0, 0.01)
    u = (t / 2.0 + 0.3) % 1.0  # period 2 s, phase 0.3: turning points at 0.4, 1.4, ...
    x = 0.4 * (1 - np.abs(2 * u - 1))
    w, v = sweep_windows(t, x, 2.0, 10.0)
    np.testing.assert_allclose(w[:, 0], np.arange(0.4, 8.5, 1.0), atol=0.011)
    np.testing.assert_allclose(w[:, 1] - w[:, 0], 1.0, atol=0.011)
    assert v == pytest.approx(0.4, rel=0.01)
    # no arm path: half-period windows from 0
    w, v = sweep_windows(t, np.zeros_like(t), 2.0, 3.5)
    np.testing.assert_allclose(w, [[0, 1], [1, 2], [2, 3]])
    assert v is None


# (amplitude m, frequency Hz, inner dwell, tolerance s on a turn): the sweep spans 0.13 m;
# at 0.06 m the walls clip the sine over most of each stroke, and the turns are found to
# within a sixth of a stroke only
@pytest.mark.parametrize("amp_m, f_hz, dwell, tol_s", [(0.0375, 1.5, 0.0, 0.25),
                                                        (0.02, 3.0, 0.4, 0.25),
                                                        (0.06, 0.9, 0.0, 0.45)])
def test_a_modulated_arms_sweeps_are_its_strokes(amp_m, f_hz, dwell, tol_s):
    """A sine on the sweep (clipped at the walls, as the emitter lays it) turns the tip
    within each cycle; the sweeps are still the base strokes, half a period each, with
    their turns at the base path's (phase 0.3: turning points at 2.7 k - 1.62 s)."""
    from plaiting.sim.emitter import ArmPath

    arm = ArmPath(-0.2, -0.07, 1.0, 5.4, 0.3, inner_dwell=dwell,
                  modulation_amplitude_m=amp_m, modulation_frequency_hz=f_hz)
    t = np.arange(0.0, 60.0, 0.0008)
    x = np.array([arm.x(s) for s in t])
    w, _ = sweep_windows(t, x, 5.4, 60.0, 1.0 / f_hz)
    assert len(w) in (20, 21)
    np.testing.assert_allclose(w[:, 1] - w[:, 0], 2.7, atol=2 * tol_s)
    base = (np.arange(1, 23) * 2.7 - 1.62)
    nearest = np.min(np.abs(w[:, 0][:, None] - base[None, :]), axis=1)
    assert nearest.max() < tol_s
    # without the modulation's period the tip's every turn bounds a window
    w_all, _ = sweep_windows(t, x, 5.4, 60.0)
    assert len(w_all) > 2 * len(w)
