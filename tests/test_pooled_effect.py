"""Per-seed effects with their own time noise, pooled (inverse variance, DerSimonian-Laird)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from plaiting.analysis.pooled_effect import pooled_effect, seeds_for


def test_agreeing_seeds_pool_to_the_inverse_variance_mean():
    d, v = [1.0, 2.0, 1.5], [0.25, 1.0, 0.5]
    p = pooled_effect(d, v, [10, 10, 10])
    w = np.array([4.0, 1.0, 2.0])
    mean = float(np.dot(w, d) / w.sum())  # 1.357: Q = 0.43 < 2, so tau = 0
    assert p["tau"] == 0.0 and p["mean"] == pytest.approx(mean)
    assert p["se"] == pytest.approx(1 / math.sqrt(7.0))
    assert p["dof"] == 30
    assert p["ci_high"] - p["mean"] == pytest.approx(stats.t.ppf(0.975, 30) / math.sqrt(7.0))
    q = float(np.dot(w, (np.array(d) - mean) ** 2))
    assert p["q"] == pytest.approx(q) and p["p_heterogeneity"] == pytest.approx(
        stats.chi2.sf(q, 2))


def test_disagreeing_seeds_widen_to_their_spread():
    # the seeds differ by ~10 against a time noise of 0.1: the seed-to-seed term dominates
    d, v = [-10.0, 0.0, 10.0, 5.0], [0.01] * 4
    p = pooled_effect(d, v, [10] * 4)
    q = sum((x - np.mean(d)) ** 2 / 0.01 for x in d)
    tau2 = (q - 3) / (400.0 - 4 * 1e4 / 400.0)  # (Q - df) / (sum w - sum w^2 / sum w)
    assert p["tau"] == pytest.approx(math.sqrt(tau2))
    assert p["dof"] == 3 and p["p_heterogeneity"] < 1e-6
    # with equal time noise the pooled interval is then close to the t over seeds
    t = stats.t.ppf(0.975, 3) * np.std(d, ddof=1) / 2
    assert p["ci_high"] - p["mean"] == pytest.approx(t, rel=0.15)


def test_the_interval_covers_the_true_effect_95_in_100():
    # 6 blocks per run (dof 5 + 5 per seed), a true seed-to-seed spread of 0.3 at times
    rng = np.random.default_rng(7)
    hits, n = 0, 1000
    for i in range(n):
        k = 3
        tau = 0.3 if i % 2 else 0.0
        sig = rng.uniform(0.3, 1.0, k)  # each seed's true time noise of the difference
        # each difference's variance estimated from 10 degrees of freedom, as block SEs are
        v = sig ** 2 * rng.chisquare(10, k) / 10
        d = 1.0 + rng.normal(0.0, tau, k) + rng.normal(0.0, sig)
        p = pooled_effect(d, v, [10] * k)
        hits += p["ci_low"] <= 1.0 <= p["ci_high"]
    # binomial sd at 95 %: 0.7 points; DerSimonian-Laird at 3 seeds undercovers a little
    assert 0.92 <= hits / n <= 0.985


def test_one_seed_is_its_own_noise_and_nothing_is_none():
    p = pooled_effect([2.0], [4.0], [8])
    assert p["mean"] == 2.0 and p["se"] == 2.0 and p["q"] is None and p["dof"] == 8
    assert pooled_effect([None, 1.0], [1.0, None], [3, 3])["n"] == 0
    assert pooled_effect([], [], [])["mean"] is None


def test_seeds_needed_for_a_half_width():
    assert seeds_for(2.0, 1.0) == math.ceil((1.959963984540054 * 2.0) ** 2)  # 16
    assert seeds_for(0.1, 1.0, have=3) == 3
    assert seeds_for(None, 1.0) is None
