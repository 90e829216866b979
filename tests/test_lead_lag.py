"""Which leads (plaiting.analysis.lead_lag): a known delay and sign are found on the right
side of lag 0, and nothing is called a link between series that share none."""

from __future__ import annotations

import numpy as np

from plaiting.analysis.lead_lag import lagged_correlation, lead_lag


def _ar1(rng, n: int, phi: float = 0.6) -> np.ndarray:
    x = np.zeros(n)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + rng.normal()
    return x


def test_a_known_delay_is_found_where_the_driver_leads():
    """y[k] = -x[k - 2] + noise over ten runs of 60 frames (0.5 s): the strongest link is
    at +1 s (x leads), negative, and its interval excludes zero; at -1 s it is weak."""
    rng = np.random.default_rng(3)
    pairs = []
    for _ in range(10):
        x = _ar1(rng, 62)
        y = -x[:-2] + rng.normal(0.0, 1.0, 60)
        pairs.append((x[2:], y))
    ll = lead_lag(pairs, 4, 0.5)
    assert ll["lag_s"][4] == 0.0 and len(ll["lag_s"]) == 9 and ll["runs"] == 10
    i = ll["lag_s"].index(1.0)
    assert ll["r"][i] < -0.5 and ll["goes_with"][i] and ll["ci_high"][i] < 0
    assert ll["x_leads"] == 1.0
    # the other way round (y first) the link is x's own memory only: phi^4 of it, weak
    back = ll["r"][ll["lag_s"].index(-1.0)]
    assert abs(back) < 0.25 and abs(back) < abs(ll["r"][i]) / 3


def test_lagged_pairs_and_their_edges():
    x = np.arange(10.0)
    y = np.r_[np.zeros(3), np.arange(7.0)]  # y[k + 3] = x[k]
    assert lagged_correlation(x, y, 3)["r"] == 1.0 and lagged_correlation(x, y, 3)["n"] == 7
    assert lagged_correlation(y, x, -3)["r"] == 1.0
    assert lagged_correlation(x, y, 10)["r"] is None


def test_independent_runs_rarely_show_a_link_at_any_lag():
    """Independent AR(1) pairs: at each of the 9 lags the pooled interval holds zero about
    95 % of the time (the lags are not independent tests, so a peak is read with care)."""
    rng = np.random.default_rng(8)
    hits, n_draws = 0, 200
    for _ in range(n_draws):
        pairs = [(_ar1(rng, 60), _ar1(rng, 60)) for _ in range(5)]
        ll = lead_lag(pairs, 4, 0.5)
        hits += sum(not g for g in ll["goes_with"] if g is not None)
    assert 0.92 < hits / (9 * n_draws) < 0.985
