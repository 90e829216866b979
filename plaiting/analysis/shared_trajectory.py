"""Forks of one state share a trajectory: the runs x time decomposition of their series.

A sweep forks every run from one packed state, and the seed reseeds only the feed's jitter.
The forks part frame by frame within seconds, but the bed they pull off over the next minute
is the state's bed, so its slow evolution is common to every fork. Over one window of time a
series (a bed tilt) is then, run r, frame t,

    x[r, t] = mu_r + c(t) + e[r, t],

with ``c`` the trajectory the forks share (the same in every run), ``mu_r`` the run's setting
and ``e`` the run's own noise. Its consequences, each a function here:

- :func:`spread_by_block`, how the forks part: the spread of their block means over time.
- :func:`decompose`, whether the forks share a trajectory. It is a two-way analysis of
  variance of the block means (runs x blocks, one value per cell). It returns:
  - F of the blocks against the residual, with its p-value;
  - the shared variance of a block mean, ``(MS_time - MS_res) / R``;
  - the run's own variance of a block mean, ``MS_res``.
- :func:`ensemble_mean`, the runs' mean over the window. It carries ``c``'s time noise however
  many runs there are, so its honest error is the block SE of the runs' mean series. The
  spread of the run means over sqrt(R) sees only ``e``: with a shared trajectory it is too
  narrow.
- :func:`among_runs`, a setting's effect. A difference of settings over the same window
  cancels ``c``, so its noise is the spread of the run means about an additive model of
  setting and seed (a two-way analysis of variance), on N - settings - (seeds - 1) degrees
  of freedom. A run's own block SE includes ``c``'s fluctuation, so it overstates that
  noise (it is conservative).

Assumed: every run covers the same window of the same shared trajectory (the same fork state
and clock); the settings shift the mean and share the run noise's variance; the runs' own
noise is independent between runs (the seeds). It says nothing about windows or fork states
not run: an effect here is the effect 30-60 s after the setting starts on this state.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.analysis.tilt_stats import float_array, t975


def common_clock(series: list[tuple], lo: float = -math.inf,
                 hi: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Runs' series on the frames every run has.

    series: R pairs (t_s, v) of equal-length sequences (None or NaN where unmeasured).
    Returns t (T,) in s, the frames at lo <= t <= hi present in every run (times matched to
    the millisecond), and X (R, T), NaN where a run did not measure that frame.
    """
    keyed = []
    for t, v in series:
        t, v = float_array(t), float_array(v)
        n = min(len(t), len(v))
        w = np.isfinite(t[:n]) & (t[:n] >= lo) & (t[:n] <= hi)
        keyed.append(dict(zip(np.round(t[:n][w] * 1000.0).astype(np.int64).tolist(),
                              v[:n][w].tolist(), strict=True)))
    common = sorted(set.intersection(*(set(k) for k in keyed))) if keyed else []
    X = np.array([[k[c] for c in common] for k in keyed], dtype=np.float64)
    return np.array(common, dtype=np.float64) / 1000.0, X.reshape(len(keyed), len(common))


def block_means(t: np.ndarray, X: np.ndarray, block_s: float) -> np.ndarray:
    """(R, K) means of blocks of ``block_s`` seconds from t[0], over each run's measured
    frames. A block counts when every run measured at least half its frames (blocks of
    ``block_s`` / the median frame spacing; a short last block is left out)."""
    if t.size < 2 or not block_s > 0:
        return np.empty((X.shape[0], 0))
    per_block = max(1.0, block_s / float(np.median(np.diff(t))))
    k = np.floor((t - t[0]) / block_s + 1e-9).astype(np.int64)
    cols = []
    for b in np.unique(k):
        cell = X[:, k == b]
        if np.all(np.isfinite(cell).sum(axis=1) >= 0.5 * per_block):
            cols.append(np.nanmean(cell, axis=1))
    return np.array(cols).T if cols else np.empty((X.shape[0], 0))


def spread_by_block(t: np.ndarray, X: np.ndarray, block_s: float = 5.0) -> dict:
    """How the forks part: per block of ``block_s`` from t[0], its start time (s), the mean
    over the runs and the standard deviation among the runs of their block means. Forks of
    one state start with no spread; once it levels off at sqrt(shared + own variance of a
    block mean of independent runs) they have parted. Returns lists t0_s, mean, sd_among."""
    B = block_means(t, X, block_s)
    if B.shape[1] == 0 or t.size < 2:
        return {"block_s": float(block_s), "t0_s": [], "mean": [], "sd_among": []}
    k = np.floor((t - t[0]) / block_s + 1e-9).astype(np.int64)
    per_block = max(1.0, block_s / float(np.median(np.diff(t))))
    kept = [b for b in np.unique(k)
            if np.all(np.isfinite(X[:, k == b]).sum(axis=1) >= 0.5 * per_block)]
    return {"block_s": float(block_s), "t0_s": [float(t[0] + block_s * b) for b in kept],
            "mean": B.mean(axis=0).tolist(),
            "sd_among": (B.std(axis=0, ddof=1) if B.shape[0] > 1
                         else np.full(B.shape[1], np.nan)).tolist()}


def decompose(t: np.ndarray, X: np.ndarray, block_s: float = 5.0) -> dict:
    """Two-way decomposition of the runs' block means (module docstring).

    Returns n_runs, n_blocks, block_s, ms_time, ms_run, ms_res, f_time and p_time (F of the
    blocks on (K - 1, (R - 1)(K - 1)) degrees of freedom: p small = the runs share a
    trajectory), shared_var (variance of a block mean common to every run, >= 0), run_var (a
    block mean's variance of the run's own) and shared_fraction (shared / both). None where
    fewer than 2 runs or 2 blocks.
    """
    from scipy.stats import f as f_dist

    B = block_means(t, X, block_s)
    R, K = B.shape
    out = {"n_runs": R, "n_blocks": K, "block_s": float(block_s), "ms_time": None,
           "ms_run": None, "ms_res": None, "f_time": None, "p_time": None, "shared_var": None,
           "run_var": None, "shared_fraction": None}
    if R < 2 or K < 2:
        return out
    grand, rows, cols = B.mean(), B.mean(axis=1), B.mean(axis=0)
    res = B - rows[:, None] - cols[None, :] + grand
    df_t, df_r, df_e = K - 1, R - 1, (R - 1) * (K - 1)
    ms_t = R * float(((cols - grand) ** 2).sum()) / df_t
    ms_r = K * float(((rows - grand) ** 2).sum()) / df_r
    ms_e = float((res ** 2).sum()) / df_e
    shared = max(0.0, (ms_t - ms_e) / R)
    out.update(ms_time=ms_t, ms_run=ms_r, ms_res=ms_e, run_var=ms_e, shared_var=shared,
               shared_fraction=shared / (shared + ms_e) if shared + ms_e > 0 else None)
    if ms_e > 0:
        out["f_time"] = ms_t / ms_e
        out["p_time"] = float(f_dist.sf(out["f_time"], df_t, df_e))
    return out


def _series_se(t: np.ndarray, X: np.ndarray, block_s: float) -> float | None:
    B = block_means(t, X, block_s)
    if B.shape[1] < 2:
        return None
    return float(B.mean(axis=0).std(ddof=1) / math.sqrt(B.shape[1]))


def ensemble_mean(t: np.ndarray, X: np.ndarray, block_s: float = 5.0,
                  ladder_s: tuple[float, ...] = (2.5, 5.0, 10.0, 20.0)) -> dict:
    """The runs' mean over the window with the shared trajectory's time noise in its error.

    Returns mean (of the block means of the runs' mean series), se (their std / sqrt(K)),
    dof (K - 1), ci_low, ci_high (t interval), n_runs, n_blocks; ``se_by_block_s``, the same
    SE at each block length of ``ladder_s`` (None with fewer than 2 blocks): one that grows
    with the block says the shared trajectory's memory outlasts ``block_s`` and the interval
    is too narrow. Beside it, ``as_if_independent``: the t interval of the run means, which
    assumes runs that share nothing (too narrow when :func:`decompose` finds a shared
    trajectory).
    """
    B = block_means(t, X, block_s)
    R, K = B.shape
    out = {"n_runs": R, "n_blocks": K, "block_s": float(block_s), "mean": None, "se": None,
           "dof": None, "ci_low": None, "ci_high": None, "as_if_independent": None,
           "se_by_block_s": {float(b): _series_se(t, X, b) for b in ladder_s}}
    if K == 0 or R == 0:
        return out
    series = B.mean(axis=0)
    out["mean"] = float(series.mean())
    if K >= 2:
        se = float(series.std(ddof=1) / math.sqrt(K))
        h = t975(K - 1) * se
        out.update(se=se, dof=K - 1, ci_low=out["mean"] - h, ci_high=out["mean"] + h)
    if R >= 2:
        run = B.mean(axis=1)
        se = float(run.std(ddof=1) / math.sqrt(R))
        h = t975(R - 1) * se
        out["as_if_independent"] = {"mean": float(run.mean()), "se": se, "dof": R - 1,
                                    "ci_low": float(run.mean()) - h,
                                    "ci_high": float(run.mean()) + h}
    return out


def over_runs(series: list[tuple], block_s: float = 5.0,
              ladder_s: tuple[float, ...] = (2.5, 5.0, 10.0, 20.0)) -> dict | None:
    """The three views of runs over one window at once: ``series``, R pairs (t_s, v), on
    their :func:`common_clock`; returns n_runs, from_s, to_s (the common frames' first and
    last), ``decompose``, ``ensemble`` (:func:`ensemble_mean` with ``ladder_s``) and
    ``spread`` (:func:`spread_by_block`). None for fewer than 2 runs or 2 common frames."""
    if len(series) < 2:
        return None
    t, X = common_clock(series)
    if t.size < 2:
        return None
    return {"n_runs": len(series), "from_s": float(t[0]), "to_s": float(t[-1]),
            "decompose": decompose(t, X, block_s),
            "ensemble": ensemble_mean(t, X, block_s, ladder_s),
            "spread": spread_by_block(t, X, block_s)}


def among_runs(runs: list[tuple], baseline, by_seed: bool = True,
               covariate: bool = False) -> dict:
    """Each setting's effect against the baseline from the spread among runs.

    runs: (setting, seed, value) per run, every run over the same window of one shared
    trajectory (a value of None or NaN is left out). The model is additive,
    ``value = mu_setting + beta_seed + e`` (``by_seed``; without it ``value = mu_setting +
    e``), fitted by least squares; the noise is the residual variance s2 on N - rank degrees
    of freedom (a two-way analysis of variance without interaction: with a seed term a
    difference pairs by seed where the design allows and drops anything a seed adds to every
    setting alike). Returns ``s2``, ``dof`` (None when 0), ``seed_f`` and ``seed_p`` (F of
    the seed term: do the seeds themselves differ beyond the noise), ``by_setting`` and
    ``equal_noise_p`` (:func:`noise_by_setting`: does one noise fit every setting, which the
    intervals assume), and ``effects``:
    {setting: {"mean", "se", "ci_low", "ci_high", "n", "n_baseline", "dof"}}, mean = mu_setting -
    mu_baseline, se from s2 (X'X)^-1, a t interval on ``dof``. None where the baseline has
    no run or the setting is not connected to it.

    ``covariate``: runs are (setting, seed, value, x), and the model gains ``+ gamma (x -
    mean x)`` (a run without a finite x is left out): the effects are then at equal x, and
    ``covariate`` gives gamma with its SE and t interval (None where setting and seed leave
    x no variation of its own, e.g. x set by the setting). Where x is what a setting changes
    (a controller's answer to it), that reads the setting apart from x only as far as gamma
    is one line shared by every setting, which the runs within each setting fix.
    """
    from scipy.stats import f as f_dist

    def finite(v) -> bool:
        return v is not None and math.isfinite(float(v))

    kept = [r for r in runs if finite(r[2]) and (not covariate or finite(r[3]))]
    rows = [(r[0], r[1], float(r[2])) for r in kept]
    xs = np.array([float(r[3]) for r in kept]) if covariate else None
    settings = list(dict.fromkeys(k for k, _, _ in rows))
    seeds = list(dict.fromkeys(sd for _, sd, _ in rows)) if by_seed else []
    out = {"s2": None, "dof": None, "seed_f": None, "seed_p": None, "by_setting": {},
           "equal_noise_chi2": None, "equal_noise_p": None, "effects": {},
           "covariate": None}
    if not rows:
        return out
    y = np.array([v for _, _, v in rows])

    def design(with_seeds: bool) -> np.ndarray:
        cols = [[1.0 if k == s else 0.0 for k, _, _ in rows] for s in settings]
        if with_seeds:  # seed contrasts against the first seed
            cols += [[1.0 if sd == s else 0.0 for _, sd, _ in rows] for s in seeds[1:]]
        if xs is not None:  # last column: the covariate, centred
            cols.append(list(xs - xs.mean()))
        return np.array(cols).T

    def fit(X: np.ndarray):
        beta, *_ = np.linalg.lstsq(X, y, rcond=None)
        rank = int(np.linalg.matrix_rank(X))
        return beta, float(((y - X @ beta) ** 2).sum()), rank

    X = design(bool(seeds))
    beta, ss, rank = fit(X)
    dof = len(y) - rank
    s2 = ss / dof if dof > 0 else None
    out.update(s2=s2, dof=dof if dof > 0 else None)
    if seeds and len(seeds) > 1 and s2:
        _, ss0, rank0 = fit(design(False))
        df_seed = rank - rank0
        if df_seed > 0:
            out["seed_f"] = (ss0 - ss) / df_seed / s2
            out["seed_p"] = float(f_dist.sf(out["seed_f"], df_seed, dof))
    out.update(noise_by_setting([k for k, _, _ in rows], y - X @ beta, X))
    cov = np.linalg.pinv(X.T @ X)
    # the slope only where the runs fix it: x must vary beyond what setting and seed take
    # (x set by the setting, as with the pull speed held per setting, leaves it undetermined)
    e_x = np.zeros(X.shape[1])
    e_x[-1] = 1.0
    if xs is not None and s2 is not None and np.ptp(xs) > 0 and \
            np.allclose(e_x @ np.linalg.pinv(X) @ X, e_x, atol=1e-9):
        g, se = float(beta[-1]), math.sqrt(max(0.0, float(cov[-1, -1])) * s2)
        out["covariate"] = {"slope": g, "se": se, "ci_low": g - t975(dof) * se,
                            "ci_high": g + t975(dof) * se}
    n_of = {k: sum(1 for kk, _, _ in rows if kk == k) for k in settings}
    for j, k in enumerate(settings):
        if k == baseline:
            continue
        e = {"mean": None, "se": None, "ci_low": None, "ci_high": None, "n": n_of[k],
             "n_baseline": n_of.get(baseline, 0), "dof": out["dof"]}
        if baseline in n_of:
            c = np.zeros(X.shape[1])
            c[j], c[settings.index(baseline)] = 1.0, -1.0
            # estimable only if c lies in the row space of X: X pinv(X) leaves it unchanged
            if np.allclose(c @ np.linalg.pinv(X) @ X, c, atol=1e-9):
                e["mean"] = float(c @ beta)
                if s2 is not None:
                    se = math.sqrt(max(0.0, float(c @ cov @ c)) * s2)
                    h = t975(dof) * se
                    e.update(se=se, ci_low=e["mean"] - h, ci_high=e["mean"] + h)
        out["effects"][k] = e
    return out


def noise_by_setting(labels: list, resid: np.ndarray, X: np.ndarray,
                     min_dof: float = 0.5) -> dict:
    """Each setting's own residual variance, and whether one noise fits them all.

    labels: (N,) the setting of each row; resid: (N,) least-squares residuals; X: (N, p) the
    design. A setting's share of the degrees of freedom is the sum of ``1 - h_ii`` over its
    rows (h the hat matrix's diagonal; the shares add up to N - rank), so ``s2_k =
    sum(resid_k^2) / dof_k`` is unbiased under one common noise. Bartlett's test on those
    (chi-squared on K - 1 dof, K the settings with ``dof_k >= min_dof``) gives
    ``equal_noise_p``: small means a setting's runs spread more than the others', and the
    common-noise intervals are then too narrow for it and too wide for the rest. The
    residuals of one seed's runs are correlated through the seed term, so the test is
    approximate (its false-alarm rate on simulated equal noise: tests/). Returns
    ``by_setting`` {setting: {"s2", "dof"}}, ``equal_noise_chi2`` and ``equal_noise_p``
    (None with fewer than two settings to compare).
    """
    from scipy.stats import chi2

    h = np.einsum("ij,ji->i", X, np.linalg.pinv(X))  # the hat matrix's diagonal
    by: dict = {}
    for k, r, hi in zip(labels, resid, h, strict=True):
        b = by.setdefault(k, {"ss": 0.0, "dof": 0.0})
        b["ss"] += float(r) ** 2
        b["dof"] += max(0.0, 1.0 - float(hi))
    out = {"by_setting": {k: {"s2": b["ss"] / b["dof"] if b["dof"] >= min_dof else None,
                              "dof": b["dof"]} for k, b in by.items()},
           "equal_noise_chi2": None, "equal_noise_p": None}
    use = [b for b in by.values() if b["dof"] >= min_dof and b["ss"] > 0.0]
    if len(use) < 2:
        return out
    nu = np.array([b["dof"] for b in use])
    s2 = np.array([b["ss"] for b in use]) / nu
    sp = float((nu * s2).sum() / nu.sum())
    stat = float(nu.sum() * math.log(sp) - (nu * np.log(s2)).sum())
    c = 1.0 + (float((1.0 / nu).sum()) - 1.0 / float(nu.sum())) / (3.0 * (len(use) - 1))
    out["equal_noise_chi2"] = stat / c
    out["equal_noise_p"] = float(chi2.sf(stat / c, len(use) - 1))
    return out


__all__ = ["common_clock", "block_means", "spread_by_block", "decompose", "ensemble_mean",
           "over_runs", "among_runs", "noise_by_setting"]
