"""The spectrum of out-of-sequence lengths over runs: where its modes lie, and whether a
second mode stands above the trough before it.

Each run's layer-order analysis keeps a histogram of its out-of-sequence lengths (the metres
of laid tow between a pulled segment and the nearest tow on the bed surface, on log-spaced
bins; :mod:`plaiting.analysis.bed_order`). Runs differ in their bins and in how many
segments they pulled, so each run's histogram is put on one log grid as a density: the share
of that run's measured segments per unit of ln(length) (a scale-free length shows as a
straight line in ln(length); a length the tow prefers shows as a mode).

Over runs, the mean density per grid cell with a 95 % t interval. Its modes are the local
maxima of the mean curve. Whether a second mode is real, and not a wiggle of the tail, is
tested on runs that did not choose it: the runs in even places (in the order given) locate,
on their mean curve, the highest cell, the highest local maximum after it (the second mode)
and the lowest cell between the two (the trough); the runs in odd places then give, per
run, the density at the mode less the density at the trough (each averaged over the cell
and its two neighbours), with a 95 % t interval over those runs. "second mode" where the
interval lies above zero, "none" where it lies below, "unresolved" across it, "not
testable" with fewer than two runs a side or no local maximum after the highest cell.

The test holds out runs, not what they pulled: forks of one state that pull tow laid before
the fork pull from one laid bed, so there it sets a mode against the pull-to-pull noise of
that bed, not against the laying's.

All lengths in m, densities in (share of a run's measured segments) per unit ln(length).
"""

from __future__ import annotations

import numpy as np
from scipy.signal import find_peaks

from plaiting.analysis.tilt_stats import mean_ci

N_CELLS = 20  # grid cells between the shortest and the longest edge of the runs' histograms
NEIGHBOURS = 1  # cells either side averaged into a mode's or a trough's density


def grid_of(hists: list[tuple[np.ndarray, np.ndarray, int]], n: int = N_CELLS) -> np.ndarray:
    """(n + 1,) log-spaced cell edges (m) from the shortest to the longest histogram edge of
    ``hists`` (each (edges (k + 1,), counts (k,), n_measured)); empty where none has bins."""
    ed = [e for e, c, _ in hists if len(c)]
    if not ed:
        return np.zeros(0)
    lo = min(float(e[0]) for e in ed)
    hi = max(float(e[-1]) for e in ed)
    return np.geomspace(lo, hi, n + 1) if hi > lo > 0 else np.zeros(0)


def density_on(grid: np.ndarray, edges: np.ndarray, counts: np.ndarray,
               n_measured: int) -> np.ndarray:
    """(len(grid) - 1,) one run's density per unit ln(length) on ``grid``: its counts
    re-binned (cumulative counts interpolated in ln(length), uniform within a bin) over its
    measured segments ``n_measured``. Zero where the run has no bins or none measured."""
    out = np.zeros(max(len(grid) - 1, 0))
    if not len(counts) or n_measured <= 0 or len(grid) < 2:
        return out
    cum = np.concatenate([[0.0], np.cumsum(np.asarray(counts, float))])
    at = np.interp(np.log(grid), np.log(np.asarray(edges, float)), cum,
                   left=0.0, right=cum[-1])
    return np.diff(at) / np.diff(np.log(grid)) / n_measured


def modes(density: np.ndarray) -> list[int]:
    """Cell indices of the local maxima of ``density`` (n,), by height (scipy find_peaks on
    the curve padded with zeros, prominence >= 5 % of its highest cell)."""
    d = np.asarray(density, float)
    if not len(d) or not np.isfinite(d).all() or d.max() <= 0:
        return []
    pk, _ = find_peaks(np.concatenate([[0.0], d, [0.0]]), prominence=0.05 * d.max())
    pk = pk - 1
    return [int(i) for i in pk[np.argsort(-d[pk])]]


def second_mode_cells(density: np.ndarray) -> tuple[int, int] | None:
    """(trough, mode) cells of ``density`` (n,): the mode is the highest local maximum
    (:func:`modes`) after the highest cell, the trough the lowest cell between the two; None
    when no local maximum follows the highest cell."""
    d = np.asarray(density, float)
    if len(d) < 3 or not np.isfinite(d).all() or d.max() <= 0:
        return None
    first = int(np.argmax(d))
    pk = [i for i in modes(d) if i > first]
    if not pk:
        return None
    mode = max(pk, key=lambda i: d[i])
    trough = first + int(np.argmin(d[first:mode + 1]))
    return (trough, mode) if first < trough < mode else None


def _around(d: np.ndarray, i: int) -> float:
    return float(d[max(0, i - NEIGHBOURS): i + NEIGHBOURS + 1].mean())


def spectrum(hists: list[tuple[np.ndarray, np.ndarray, int]]) -> dict:
    """The spectrum over runs (module docstring) as a dict: ``edges_m`` (n + 1,),
    ``centres_m`` (n,), ``mean`` (n,) and per cell ``cells`` (mean_ci dicts), ``modes_m``
    of the mean curve by height, and ``second_mode`` (the located cells' lengths, the test
    runs' difference mode − trough with its interval, verdict)."""
    grid = grid_of(hists)
    used = [(e, c, n) for e, c, n in hists if n > 0]
    if not len(grid) or not used:
        return {"edges_m": [], "centres_m": [], "mean": [], "cells": [], "modes_m": [],
                "n_runs": len(used), "second_mode": {
                    "verdict": "not testable", "why": "no run has out-of-sequence lengths"}}
    dens = np.array([density_on(grid, e, c, n) for e, c, n in used])
    centres = np.sqrt(grid[:-1] * grid[1:])
    mean = dens.mean(axis=0)
    out = {"edges_m": grid.tolist(), "centres_m": centres.tolist(), "mean": mean.tolist(),
           "cells": [mean_ci(dens[:, i].tolist()) for i in range(dens.shape[1])],
           "modes_m": [float(centres[i]) for i in modes(mean)], "n_runs": len(used)}
    out["second_mode"] = _held_out(dens, centres)
    return out


def _held_out(dens: np.ndarray, centres: np.ndarray) -> dict:
    locate, test = dens[0::2], dens[1::2]
    if len(locate) < 2 or len(test) < 2:
        return {"verdict": "not testable", "why": "fewer than two runs a side"}
    cells = second_mode_cells(locate.mean(axis=0))
    if cells is None:
        return {"verdict": "not testable",
                "why": "no local maximum follows the locating runs' highest cell"}
    trough, mode = cells
    diff = mean_ci([_around(d, mode) - _around(d, trough) for d in test])
    at_trough = float(np.mean([_around(d, trough) for d in test]))
    at_mode = float(np.mean([_around(d, mode) for d in test]))
    if diff["ci_low"] is None:
        verdict = "unresolved"
    else:
        verdict = ("second mode" if diff["ci_low"] > 0 else "none" if diff["ci_high"] < 0
                   else "unresolved")
    return {"verdict": verdict, "trough_m": float(centres[trough]),
            "mode_m": float(centres[mode]), "n_locate": len(locate), "n_test": len(test),
            "difference": diff, "test_trough": at_trough, "test_mode": at_mode}
