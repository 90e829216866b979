"""The runs x time decomposition of forks that share a trajectory, against hand computations
and simulated runs of known shared and own noise (seeded; the tolerances are 3-4 binomial
standard errors of the coverage over the draws)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plaiting.analysis.shared_trajectory import (
    among_runs,
    block_means,
    common_clock,
    decompose,
    ensemble_mean,
    spread_by_block,
)

FRAME_S, N_FRAMES = 0.5, 60  # a 30 s window of 0.5 s frames, as the tilt sweep's


def _ar1(rng, shape, rho: float, sd: float) -> np.ndarray:
    """AR(1) series along the last axis, stationary with standard deviation ``sd``."""
    x = np.empty(shape)
    x[..., 0] = rng.normal(0.0, sd, shape[:-1])
    s = sd * math.sqrt(1 - rho * rho)
    for k in range(1, shape[-1]):
        x[..., k] = rho * x[..., k - 1] + rng.normal(0.0, s, shape[:-1])
    return x


def _runs(rng, n_runs: int, shared_sd: float, own_sd: float, effects=None):
    """(t, X): runs sharing one AR(1) trajectory (0.5 s frames, lag-1 0.6) plus their own."""
    t = np.arange(N_FRAMES) * FRAME_S
    c = _ar1(rng, (N_FRAMES,), 0.6, shared_sd) if shared_sd else np.zeros(N_FRAMES)
    X = c[None, :] + _ar1(rng, (n_runs, N_FRAMES), 0.6, own_sd)
    if effects is not None:
        X += np.asarray(effects, float)[:, None]
    return t, X


def test_common_clock_keeps_the_frames_every_run_has():
    a = ([0.0, 0.5, 1.0, 1.5, 2.0], [1, 2, None, 4, 5])
    b = ([0.5, 1.0, 1.5, 2.0, 2.5], [20, 30, 40, 50, 60])
    t, X = common_clock([a, b], lo=0.6)
    np.testing.assert_allclose(t, [1.0, 1.5, 2.0])
    np.testing.assert_allclose(X, [[np.nan, 4, 5], [30, 40, 50]])


def test_block_means_and_the_two_way_table_by_hand():
    t = np.arange(8) * 0.5  # two blocks of 2 s
    X = np.array([[1, 1, 1, 1, 3, 3, 3, 3], [2, 2, 2, np.nan, 6, 6, 6, 6],
                  [0, 0, 0, 0, 0, 0, 0, 0]], float)
    B = block_means(t, X, 2.0)
    np.testing.assert_allclose(B, [[1, 3], [2, 6], [0, 0]])
    d = decompose(t, X, 2.0)
    # grand 2; block means 1, 3; run means 2, 4, 0; residuals +-(0, 1, 1)
    assert math.isclose(d["ms_time"], 3 * 2 * 1.0 ** 2 / 1)
    assert math.isclose(d["ms_run"], 2 * (0 + 4 + 4) / 2)
    assert math.isclose(d["ms_res"], (0 + 0 + 1 + 1 + 1 + 1) / 2)
    assert math.isclose(d["shared_var"], (6.0 - 2.0) / 3)
    assert math.isclose(d["f_time"], 3.0)


def test_independent_runs_show_no_shared_trajectory():
    """With no shared part, F of the blocks is F-distributed: p < 0.05 in 5 % of draws."""
    rng = np.random.default_rng(11)
    p = [decompose(*_runs(rng, 11, 0.0, 6.5), 5.0)["p_time"] for _ in range(600)]
    assert 0.025 < np.mean(np.array(p) < 0.05) < 0.08  # 3.4 binomial SEs of 0.05 at 600


def test_the_shared_variance_is_recovered():
    """A shared AR(1) of sd 3 and own noise of sd 6.5 (about the sweep's): the shared variance
    of a 5 s block mean is estimated without bias (its value from the AR(1) formula)."""
    rng = np.random.default_rng(12)
    rho, m = 0.6, 10  # frames per block
    k = np.arange(1, m)
    var_block = 9.0 / m * (1 + 2 * np.sum((1 - k / m) * rho ** k))  # AR(1) mean of m frames
    est = [decompose(*_runs(rng, 11, 3.0, 6.5), 5.0)["shared_var"] for _ in range(600)]
    # the truth within 10 %: the block-to-block variance of a realisation over 6 blocks is
    # itself noisy (chi2 on 5 dof), so the mean over 600 draws is good to ~3 %
    assert abs(np.mean(est) / var_block - 1) < 0.10
    assert decompose(*_runs(rng, 11, 3.0, 6.5), 5.0)["p_time"] < 0.05


def test_the_ensemble_interval_covers_and_the_independent_one_does_not():
    """The long-run mean (0) of runs that share a trajectory: the ensemble's block interval
    covers it ~95 % of the time; the t over run means, which sees only the runs' own noise,
    covers it far less often. Shared sd 4.5 (lag-1 0.6: a 30 s mean of sd ~1.2) against the
    runs' own 6.5 (a run mean's ~1.7, ~0.5 over 11 runs), about the sweep's ratio of the two
    in a 5 s block mean; the shared part's memory (~1 s) is short against the blocks', which
    the interval needs (the ensemble's SE ladder over block lengths shows when it is not)."""
    rng = np.random.default_rng(13)
    hit, hit_indep = [], []
    for _ in range(800):
        e = ensemble_mean(*_runs(rng, 11, 4.5, 6.5), 5.0)
        hit.append(e["ci_low"] <= 0.0 <= e["ci_high"])
        a = e["as_if_independent"]
        hit_indep.append(a["ci_low"] <= 0.0 <= a["ci_high"])
    assert 0.92 < np.mean(hit) < 0.98
    assert np.mean(hit_indep) < 0.7


@pytest.mark.parametrize("shared_sd,seed_sd", [(0.0, 0.0), (3.0, 0.0), (3.0, 2.0)])
def test_among_runs_covers_a_known_effect(shared_sd, seed_sd):
    """Five settings (baseline at seeds 1-3, the others at 1-2) with effects 0, -1, +0.5, 0,
    +2 over one shared trajectory, and in one case a seed effect (sd 2) common to every
    setting at that seed: each effect's interval covers the truth ~95 % of the time."""
    rng = np.random.default_rng(14)
    truth = {"b": 0.0, "s1": -1.0, "s2": 0.5, "s3": 0.0, "s4": 2.0}
    plan = [("b", 1), ("b", 2), ("b", 3)] + [(k, sd) for k in ("s1", "s2", "s3", "s4")
                                             for sd in (1, 2)]
    hits = {k: 0 for k in truth if k != "b"}
    n_draws = 800
    for _ in range(n_draws):
        seed_effect = rng.normal(0.0, seed_sd, 4) if seed_sd else np.zeros(4)
        t, X = _runs(rng, len(plan), shared_sd, 6.5,
                     [truth[k] + seed_effect[sd] for k, sd in plan])
        means = block_means(t, X, 5.0).mean(axis=1)
        res = among_runs([(k, sd, m) for (k, sd), m in zip(plan, means, strict=True)], "b")
        assert res["dof"] == 11 - 5 - 2
        for k, e in res["effects"].items():
            hits[k] += e["ci_low"] <= truth[k] <= e["ci_high"]
    for k, h in hits.items():
        assert 0.92 < h / n_draws < 0.98, (k, h / n_draws)


def test_among_runs_by_hand():
    runs = [("b", 1, 1.0), ("b", 2, 3.0), ("v", 1, 4.0), ("v", 2, 8.0), ("v", 3, None)]
    # by seed: the mean of the paired differences (3, 5); s2 = (3 - 5)^2 / 4 on 1 dof, the
    # SE that of a mean of two differences of sd sqrt(2)
    res = among_runs(runs, "b")
    v = res["effects"]["v"]
    assert res["dof"] == 1 and math.isclose(res["s2"], 1.0)
    assert math.isclose(v["mean"], 4.0) and math.isclose(v["se"], 1.0)
    assert math.isclose(v["ci_high"] - v["ci_low"], 2 * 12.706204736, rel_tol=1e-6)
    # without the seed term: one-way, s2 = (2 + 8) / 2, se = sqrt(s2 (1/2 + 1/2))
    one = among_runs(runs, "b", by_seed=False)
    assert one["dof"] == 2 and math.isclose(one["s2"], 5.0)
    assert math.isclose(one["effects"]["v"]["se"], math.sqrt(5.0))
    # a setting run only at a seed the baseline never ran cannot be told from that seed
    cut = among_runs(runs + [("w", 9, 10.0)], "b")
    assert cut["effects"]["w"]["mean"] is None
    assert math.isclose(cut["effects"]["v"]["mean"], 4.0)
    assert among_runs([("v", 1, 1.0), ("v", 2, 2.0)], "b")["effects"]["v"]["mean"] is None


def test_among_runs_at_equal_covariate_removes_what_the_covariate_carries():
    """A setting that changes nothing itself but pulls slower (x 0.6 against 1.0) under
    y = -4 x + seed + noise: without the covariate its effect is ~ +1.6 and its interval
    misses zero most of the time; with it, the effect's interval covers 0 and the slope's
    covers -4 about 95 % of the time, and the slope's dof is one fewer."""
    rng = np.random.default_rng(21)
    n_draws, hit_eff, hit_slope, biased = 600, 0, 0, 0
    for _ in range(n_draws):
        seeds = rng.normal(0.0, 1.0, 4)
        runs = []
        for k, x0 in (("b", 1.0), ("v", 0.6), ("w", 1.0)):
            for sd in range(4):
                x = x0 + rng.normal(0.0, 0.08)
                runs.append((k, sd, -4.0 * x + seeds[sd] + rng.normal(0.0, 0.3), x))
        plain = among_runs([r[:3] for r in runs], "b")
        at = among_runs(runs, "b", covariate=True)
        assert at["dof"] == plain["dof"] - 1 == 12 - 3 - 3 - 1
        e, g = at["effects"]["v"], at["covariate"]
        hit_eff += e["ci_low"] <= 0.0 <= e["ci_high"]
        hit_slope += g["ci_low"] <= -4.0 <= g["ci_high"]
        biased += plain["effects"]["v"]["ci_low"] > 0.0
    assert 0.92 < hit_eff / n_draws < 0.98
    assert 0.92 < hit_slope / n_draws < 0.98
    assert biased / n_draws > 0.8
    # a run without the covariate is left out (kept, v's effect would be (2 + 7) / 2); a
    # covariate that does not vary gives none
    one = among_runs([("b", 1, 1.0, 1.0), ("b", 2, 2.0, 1.0), ("v", 1, 3.0, 1.0),
                      ("v", 2, 9.0, None)], "b", covariate=True)
    assert one["covariate"] is None and math.isclose(one["effects"]["v"]["mean"], 2.0)
    # x set by the setting (0.8 for every run of v): setting and slope cannot be told apart,
    # so neither the slope nor v's effect is given, however the noise falls
    fixed = among_runs([("b", sd, 1.0 + sd + 0.01 * sd * sd, 1.0) for sd in range(4)]
                       + [("v", sd, 2.0 + sd, 0.8) for sd in range(4)], "b", covariate=True)
    assert fixed["covariate"] is None and fixed["effects"]["v"]["mean"] is None


def _two_way_draws(rng, sds: dict, n_seeds: int, n_draws: int, seed_sd: float = 1.0):
    """among_runs over settings x seeds with a seed effect and each setting's own sd."""
    for _ in range(n_draws):
        se = rng.normal(0.0, seed_sd, n_seeds)
        yield among_runs([(k, s, se[s] + rng.normal(0.0, sd)) for k, sd in sds.items()
                          for s in range(n_seeds)], "b")


def test_noise_by_setting_is_unbiased_and_its_test_conservative_under_one_noise():
    """Five settings x 4 seeds, one noise (sd 1) and seed effects: each setting's s2 averages
    to 1 within 5 % over 2 000 draws, the dof shares add up to the fit's dof, and the
    equal-noise test alarms at most at its 5 % level (measured ~1 %: conservative, because
    the seed term correlates a seed's residuals)."""
    rng = np.random.default_rng(21)
    sds = {k: 1.0 for k in ("b", "s1", "s2", "s3", "s4")}
    s2 = {k: [] for k in sds}
    alarms = []
    for res in _two_way_draws(rng, sds, 4, 2000):
        assert math.isclose(sum(b["dof"] for b in res["by_setting"].values()), res["dof"])
        for k in sds:
            s2[k].append(res["by_setting"][k]["s2"])
        alarms.append(res["equal_noise_p"] < 0.05)
    for k, v in s2.items():
        assert abs(np.mean(v) - 1.0) < 0.05, (k, np.mean(v))
    assert np.mean(alarms) <= 0.05


def test_noise_by_setting_finds_a_noisier_setting_with_enough_seeds():
    """One setting 3x noisier: at 8 seeds the test sees it in ~half the draws (measured 0.48),
    at 4 seeds hardly ever (0.06): the sweep's first seeds cannot check one noise, and the
    per-setting s2 shows the noisy one (~5x the others' on average)."""
    rng = np.random.default_rng(22)
    sds = {"b": 1.0, "s1": 1.0, "s2": 1.0, "s3": 1.0, "s4": 3.0}
    for n_seeds, lo, hi in ((8, 0.35, 0.62), (4, 0.0, 0.15)):
        res = list(_two_way_draws(rng, sds, n_seeds, 1000))
        power = np.mean([r["equal_noise_p"] < 0.05 for r in res])
        assert lo < power < hi, (n_seeds, power)
    ratio = np.mean([r["by_setting"]["s4"]["s2"] for r in res]) / \
        np.mean([r["by_setting"]["b"]["s2"] for r in res])
    assert ratio > 3.0


def test_noise_by_setting_one_way_is_bartletts_test():
    """Without a seed term each setting's s2 is its sample variance, and the test is
    Bartlett's (scipy's, as an independent computation)."""
    from scipy.stats import bartlett

    b, v = [1.0, 2.0, 4.0], [1.0, 5.0, 0.0, 2.0]
    res = among_runs([("b", i, x) for i, x in enumerate(b)] +
                     [("v", i, x) for i, x in enumerate(v)], "b", by_seed=False)
    assert math.isclose(res["by_setting"]["b"]["s2"], np.var(b, ddof=1))
    assert math.isclose(res["by_setting"]["v"]["s2"], np.var(v, ddof=1))
    ref = bartlett(np.array(b), np.array(v))
    assert math.isclose(res["equal_noise_chi2"], ref.statistic)
    assert math.isclose(res["equal_noise_p"], ref.pvalue)


def test_spread_by_block_follows_forks_parting():
    """Runs identical at first whose own noise grows in: no spread in the first block, the
    spread of independent block means at the end."""
    rng = np.random.default_rng(21)
    t = np.arange(N_FRAMES) * FRAME_S
    ramp = np.clip(t / 20.0, 0.0, 1.0)  # the own part grows in over 20 s
    X = 3.0 * rng.standard_normal(N_FRAMES)[None, :] + \
        ramp[None, :] * 5.0 * rng.standard_normal((400, N_FRAMES))
    sp = spread_by_block(t, X, 5.0)
    assert sp["t0_s"] == [0.0, 5.0, 10.0, 15.0, 20.0, 25.0]
    assert sp["sd_among"][0] < 0.4 * sp["sd_among"][-1]
    # the last blocks: 10 independent frames of sd 5 per run, so sd 5 / sqrt(10)
    assert sp["sd_among"][-1] == pytest.approx(5.0 / math.sqrt(10), rel=0.12)
