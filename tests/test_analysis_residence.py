"""Residence time on a strand with a known delay."""

import numpy as np
import pytest

from plaiting.analysis.residence import residence


def test_constant_delay_and_stored_length_check():
    # fed at U = 0.5 m/s, 1 cm segments, every segment stays 60 s; 3000 segments in the box
    U, L = 0.5, 0.01
    laid = np.arange(10000) * L / U
    pulled = laid + 60.0
    pulled[laid > laid[-1] - 60.0] = np.nan
    r = residence(laid, pulled, L, U, n_in_box=3000)
    assert r["mean_s"] == pytest.approx(60.0)
    assert r["std_s"] == pytest.approx(0.0, abs=1e-9)
    assert r["stored_over_u_s"] == pytest.approx(60.0)
    assert r["late"]["mean_s"] == pytest.approx(60.0)
    assert sum(r["histogram"]["counts"]) == r["n"]


def test_spread():
    rng = np.random.default_rng(0)
    laid = np.arange(5000, dtype=float)
    res = rng.normal(100.0, 10.0, 5000)
    r = residence(laid, laid + res, 0.01, 1.0, n_in_box=None)
    assert r["mean_s"] == pytest.approx(res.mean())
    assert r["std_s"] == pytest.approx(res.std(ddof=1))
    assert r["stored_over_u_s"] is None and "reason" in r


def test_nothing_pulled_is_null_with_reason():
    r = residence(np.arange(3.0), np.full(3, np.nan), 0.01, 1.0, 3)
    assert r["mean_s"] is None and r["std_s"] is None and r["reason"]
