"""The outlet bed's budget over a window: means, shares, links with the tilt, the profile.

:mod:`.bed_budget` counts, interval by interval, what the bend delivers into each half of the
outlet bed, what the nip lifts off it and what crosses the mid-line. This module turns those
series (arrays from a run file, or the same keys as lists from a ledger entry) into what is
reported: each term's mean with the standard error of its block means, the inner half's
share of the rise and of the lift beside a rigidly turning plug's, the crossing's and the
halves' differences against the tilt and against its rate of change, and the budget across
the duct (:func:`profile`).
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import JBoxGeometry

from .bed_budget import TERMS, budget_series, mass_surface_line
from .common import TowShape
from .tilt_companions import correlation
from .tilt_stats import block_mean_se


def _share(t: np.ndarray, inner: np.ndarray, outer: np.ndarray, block_s: float) -> dict:
    """The inner half's share of inner + outer over the window, with the SE of its block
    values (each block's own ratio of sums)."""
    tot = inner.sum() + outer.sum()
    out = {"share": float(inner.sum() / tot) if tot > 0 else None, "se": None,
           "n_blocks": 0}
    if not len(t):
        return out
    k = np.floor((t - t[0]) / block_s).astype(int)
    r = [inner[k == j].sum() / (inner[k == j].sum() + outer[k == j].sum())
         for j in np.unique(k) if (inner[k == j].sum() + outer[k == j].sum()) > 0
         and (k == j).sum() * 2 >= np.bincount(k).max()]  # whole blocks only
    if len(r) >= 2:
        out.update(se=float(np.std(r, ddof=1) / math.sqrt(len(r))), n_blocks=len(r))
    return out


def _block_mean(t: np.ndarray, v: np.ndarray, block_s: float) -> dict:
    """mean (of the block means), se, ci_low, ci_high, n_blocks of a series."""
    b = block_mean_se(t, v, block_s)
    return {"mean": float(np.mean(b["block_means"])) if b["block_means"] else None,
            **{k: b[k] for k in ("se", "ci_low", "ci_high", "n_blocks")}}


def rigid_profile(edges_m: np.ndarray) -> np.ndarray:
    """Each bin's share of a rigidly turning plug's flux (speed proportional to the radius):
    (r_j+1^2 - r_j^2) / (b^2 - a^2) over the bins' edges (n + 1,)."""
    e = np.asarray(edges_m, float)
    return (e[1:] ** 2 - e[:-1] ** 2) / (e[-1] ** 2 - e[0] ** 2)


def profile(series: dict, block_s: float = 5.0) -> dict | None:
    """The budget across the duct over a window's intervals (:func:`budget_series`' bin
    counts, cut to the window): ``rise_share`` and ``lift_share`` per bin (n,), the share
    of the window's rise and lift each bin took; ``rigid_share`` per bin; and
    ``lateral_flux_m_per_s`` per internal edge (n - 1,), inner to outer, the mean over the
    window's intervals with the SE of its 5 s block means (``lateral_flux_se``; None with
    fewer than two whole blocks); ``edge_x_m`` the edges' positions. None
    without bin counts (an entry made before they were recorded)."""
    if "rise_bins" not in series or not len(series["t_s"]):
        return None
    rise, lift, dn = (np.asarray(series[k], float) for k in ("rise_bins", "lift_bins",
                                                             "dn_bins"))
    dt = np.asarray(series["dt_s"], float)[:, None]
    L = float(series["segment_length_m"])
    flux = np.cumsum(rise - lift - dn, axis=1)[:, :-1] * L / dt  # (K, n - 1) m/s
    t = np.asarray(series["t_s"], float)
    blocks = [_block_mean(t, flux[:, j], block_s) for j in range(flux.shape[1])]
    edges = np.asarray(series["bin_edges_m"], float)
    tot_r, tot_l = rise.sum(), lift.sum()
    return {"edges_m": edges.tolist(),
            "rise_share": (rise.sum(axis=0) / tot_r).tolist() if tot_r > 0 else None,
            "lift_share": (lift.sum(axis=0) / tot_l).tolist() if tot_l > 0 else None,
            "rigid_share": rigid_profile(edges).tolist(),
            "edge_x_m": edges[1:-1].tolist(),
            "lateral_flux_m_per_s": flux.mean(axis=0).tolist(),
            "lateral_flux_se": [b["se"] for b in blocks]}


SERIES = ("t_s", *TERMS, "dn_inner", "dn_outer", "tilt_deg")


PROFILE_SERIES = ("t_s", "dt_s", "rise_bins", "lift_bins", "dn_bins")


def summarise(series: dict, lo: float = -math.inf, hi: float = math.inf,
              block_s: float = 5.0) -> dict:
    """The budget over the intervals ending in [lo, hi] of :func:`budget_series`' output
    (or the same keys as lists, from a ledger entry). Returns the series cut to the window
    (arrays) and:

    - ``mean``: per term (and ``dn_*``), the mean of its block means, its SE and 95 %
      interval (:func:`~.tilt_stats.block_mean_se`);
    - ``rise_inner_share``, ``lift_inner_share``: the inner half's share of the rise and of
      the lift, with block SEs; ``rigid_share`` and 0.5 to set beside them;
    - ``transfer_vs_tilt``: the frame-by-frame correlation of the transfer with the tilt
      (with Bretherton's N_eff) and the least-squares slope (m/s per degree) with its SE
      on N_eff;
    - ``rise_difference_vs_tilt``, ``lift_difference_vs_tilt``: the tilt's frame-by-frame
      correlation with the rise into the inner half less the outer's, and with the lift off
      the inner half less the outer's (which end of the bed its swings go with);
    - ``rise_difference_vs_tilt_rate``, ``lift_difference_vs_tilt_rate``: the same
      differences against the tilt's rate of change (deg/s, :func:`tilt_rate`: the
      central difference over joined intervals). A term that makes or unmakes the swings goes with
      the rate, a quarter period out of phase with the tilt itself, so its r with the tilt
      is ~0 however strong the link; the lift counts where the surface line passes a
      segment, so a moving surface shows in it too;
    - ``profile``: the budget across the duct (:func:`profile`; None without bin counts);
    - ``n_intervals``, ``closure_m_per_s``, ``section_m``.
    """
    t = np.asarray(series["t_s"], float)
    w = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    out = {k: np.asarray(series[k], float)[w] for k in SERIES}
    out.update({k: series.get(k) for k in ("section_m", "closure_m_per_s", "rigid_share")})
    cut = {k: np.asarray(series[k])[w] for k in PROFILE_SERIES if k in series}
    out["profile"] = profile({**series, **cut}, block_s) if cut else None
    out.update({k: v for k, v in cut.items() if k != "t_s"})
    out["n_intervals"] = int(w.sum())
    tt = out["t_s"]
    out["mean"] = {k: _block_mean(tt, out[k], block_s)
                   for k in (*TERMS, "dn_inner", "dn_outer")}
    out["rise_inner_share"] = _share(tt, out["rise_inner"], out["rise_outer"], block_s)
    out["lift_inner_share"] = _share(tt, out["lift_inner"], out["lift_outer"], block_s)
    out["transfer_vs_tilt"] = transfer_vs_tilt(out["tilt_deg"], out["transfer"])
    # which end of the bed the tilt's swings go with: the bend's delivery into the inner
    # half less the outer's, or the nip's lift off the inner half less the outer's
    out["rise_difference_vs_tilt"] = correlation(
        out["tilt_deg"], out["rise_inner"] - out["rise_outer"])
    out["lift_difference_vs_tilt"] = correlation(
        out["tilt_deg"], out["lift_inner"] - out["lift_outer"])
    # a term that drives the swings goes with the tilt's rate, not with the tilt
    rate = tilt_rate(tt, out["tilt_deg"],
                     np.asarray(series["dt_s"], float)[w] if "dt_s" in series else None)
    out["rise_difference_vs_tilt_rate"] = correlation(
        rate, out["rise_inner"] - out["rise_outer"])
    out["lift_difference_vs_tilt_rate"] = correlation(
        rate, out["lift_inner"] - out["lift_outer"])
    return out


def tilt_rate(t_s: np.ndarray, tilt_deg: np.ndarray, dt_s: np.ndarray | None = None
              ) -> np.ndarray:
    """The tilt's rate of change (deg/s) at each interval (K,): the central difference of
    its neighbours' tilts where both join it (an interval ends one ``dt_s`` after the one
    before: no interval skipped between), NaN elsewhere (the ends, gaps, unmeasured tilt).
    ``dt_s`` (K,): the intervals' lengths (None: the median spacing of ``t_s``)."""
    t, v = np.asarray(t_s, float), np.asarray(tilt_deg, float)
    out = np.full(len(t), np.nan)
    if len(t) < 3:
        return out
    d = np.asarray(dt_s, float) if dt_s is not None and len(dt_s) == len(t) else \
        np.full(len(t), float(np.median(np.diff(t))))
    step = np.diff(t)
    joined = np.abs(step - d[1:]) <= 1e-6 * np.maximum(d[1:], 1e-9)  # i joins i + 1
    both = joined[:-1] & joined[1:]
    out[1:-1] = np.where(both, (v[2:] - v[:-2]) / (t[2:] - t[:-2]), np.nan)
    return out


def bed_budget(frames, geom: JBoxGeometry, tow: TowShape, n_segments: int,
               section_m: float = 0.0, block_s: float = 5.0, surface=mass_surface_line
               ) -> dict:
    """:func:`summarise` of :func:`budget_series` over all the frames given."""
    return summarise(budget_series(frames, geom, tow, n_segments, section_m, surface),
                     block_s=block_s)


def run_summary(series: dict, from_s: float | None = None) -> dict:
    """:func:`summarise` over the intervals from ``from_s`` (None: all), without its
    per-interval arrays: what ``jbox analyse --only bed_budget`` prints beside the series."""
    lo = -math.inf if from_s is None else float(from_s)
    out = {k: v for k, v in summarise(series, lo).items() if not isinstance(v, np.ndarray)}
    return {**out, "from_s": from_s}


def transfer_vs_tilt(tilt_deg: np.ndarray, transfer: np.ndarray) -> dict:
    """How the mid-line crossing answers the tilt: r (with its N_eff interval,
    :func:`~.tilt_companions.correlation`) and the slope d(transfer)/d(tilt) in m/s per
    degree with its SE on N_eff - 2. A negative slope is downhill creep: with the inner side
    higher (tilt < 0) more tow crosses to the outer half."""
    x, y = np.asarray(tilt_deg, float), np.asarray(transfer, float)
    ok = np.isfinite(x) & np.isfinite(y)
    out = {**correlation(x[ok], y[ok]), "slope": None, "slope_se": None}
    if ok.sum() < 4 or np.std(x[ok]) == 0:
        return out
    k, c = np.polyfit(x[ok], y[ok], 1)
    res = y[ok] - (k * x[ok] + c)
    n_eff = out.get("n_eff") or ok.sum()
    if n_eff > 3:
        out["slope"] = float(k)
        out["slope_se"] = float(np.std(res, ddof=2) / (np.std(x[ok]) * math.sqrt(n_eff - 2)))
    return out


__all__ = ["SERIES", "PROFILE_SERIES", "rigid_profile", "profile", "summarise", "tilt_rate",
           "bed_budget", "run_summary", "transfer_vs_tilt"]
