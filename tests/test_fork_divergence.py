"""Decorrelation of two forks (plaiting.analysis.fork_divergence) on synthetic series."""

from __future__ import annotations

import numpy as np
import pytest

from plaiting.analysis.fork_divergence import binned, decorrelation_time


def test_forks_that_part_at_a_known_time():
    rng = np.random.default_rng(3)
    t = np.arange(100.0, 160.0, 0.5)
    common = rng.normal(0.0, 9.0, t.size)
    a = common.copy()
    b = common.copy()
    late = t >= 120.0  # identical for 20 s, then independent samples of the same spread
    b[late] = rng.normal(0.0, 9.0, late.sum())
    r = decorrelation_time(t, a, b, t0_s=100.0, window_s=2.0)
    assert r["independent_rms"] == pytest.approx(np.sqrt(2) * 9.0, rel=0.25)
    assert r["time_s"] == pytest.approx(20.0, abs=1.5)  # within the window


def test_forks_that_never_part_give_none_and_a_lower_bound():
    t = np.arange(0.0, 10.0, 0.5)
    x = np.sin(t)
    r = decorrelation_time(t, x, x + 1e-6, t0_s=0.0)
    assert r["time_s"] is None and r["lower_bound_s"] == pytest.approx(9.5)


def test_binned_means():
    t = np.array([0.1, 0.2, 0.6, 0.7, 1.6])
    x = np.array([1.0, 3.0, 5.0, 7.0, 9.0])
    out = binned(t, x, np.array([0.0, 0.5, 1.0, 1.5]))
    assert out[0] == 2.0 and out[1] == 6.0 and np.isnan(out[2])
