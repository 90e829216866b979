"""Laying: tow fed onto a floor from a point sweeping across it (the plaiting analogue).

Scene: gravity; a static floor (part 0, surface y = 0, thick capsules); a
:class:`dem.feeder.ChainFeeder` feeding straight down at speed U from a point at height H that
sweeps x back and forth over ``sweep_width_m`` at speed V (triangle wave, first sweep to +x).
No box, arm or puller. Tow straight (no crimp), bending stiffness B, mass per length lambda_l.

Measured (after ``sweeps`` sweeps and ``settle_time_s`` of rest):
- laid length: released segments x link length against U t; tolerance one link (docs/physics.md §2:
  "to the segment"), i.e. |L - U t| <= l.
- free folds against the planar reference (:mod:`plaiting.validation.heavy_fold`): a planar
  rod laid on a floor folds back on itself, and a quiescent free fold is a heavy elastica of
  height 0.91 L_gb, L_gb = (B / (lambda_l g))^(1/3) (this convention: no factor 2; Habibi,
  Ribe and Bonn's and Jawed et al.'s L_gb carries one). Measured on the settled pile: at each
  turning point of x(s) whose loop (4.68 L_gb of arc) has no tow above it (the top layer),
  the loop's height; the median against 0.91 L_gb, tolerance 30 % (stated before measuring;
  t / L_gb = 0.16 and friction make the fold's seat rough on that scale). The end still
  hanging from the stopped nozzle is left out.
- reported, no longer checked (they were mis-specified for a planar rod): folds x fold length
  per sweep against the excess (U/V - 1) x width, which ignores tow that piles vertically
  (``excess_vertical``: arc length - sum |dx|), and fold length against a band L_gb x
  (0.5-4) that comes from 3D coiling. Runs of x against the sweep direction longer than half a
  thickness, on the middle ``window`` of each sweep, are the folds; n_f their count, fold
  length l_f = 2 x their mean backward extent.
The case row's ``error`` is the free-fold height error; ``passed`` needs it and the laid
length.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dem.chain import Crimp, shape_friction_pair
from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.feeder import ChainFeeder
from dem.world import World
from plaiting.errors import InputError
from plaiting.scenario import ScenarioDef
from plaiting.sim.model import tow_chain
from plaiting.validation.common import params, result, solver_def
from plaiting.validation.heavy_fold import fold_shape, free_fold_heights

CASE = "laying"
SECTION = "laying"  # its free-form scenario section, checked by common.params
ORDER = 5  # place in the list of `jbox validate`
G = STANDARD_GRAVITY_M_PER_S2
TOLERANCE = 0.25          # |n_f l_f / ((U/V - 1) x width) - 1|
FOLD_RATIO_RANGE = (0.5, 4.0)  # l_f / L_gb
FOLD_HEIGHT_TOLERANCE = 0.30  # |median free-fold height / heavy-elastica height - 1|

DEFAULTS = {
    "feed_speed_m_per_s": 0.5,    # U (the default scenario's 30 m/min)
    "sweep_speed_m_per_s": 0.1,   # V: U / V = 5
    "sweep_width_m": 0.3,         # width of one sweep
    "height_m": 0.05,             # H: feed point above the floor
    "sweeps": 2,
    "settle_time_s": 0.3,         # after the last sweep the feed stops and the tow rests
    "window": 0.6,                # middle fraction of each sweep that is measured
    "floor_friction": 0.5,        # tow-floor mu
}


def gravito_bending_length(b_N_m2: float, lam_kg_per_m: float, g: float = G) -> float:
    """L_gb = (B / (lambda_l g))^(1/3) (no factor 2)."""
    return (b_N_m2 / (lam_kg_per_m * g)) ** (1.0 / 3.0)


def sweep_x(t: float, x0: float, width: float, v: float) -> float:
    """Triangle wave: x0 -> x0 + width at speed v, back, and so on."""
    period = 2.0 * width / v
    ph = (t % period) * v
    return x0 + (ph if ph <= width else 2.0 * width - ph)


def folds(x: np.ndarray, direction: float, min_extent: float) -> np.ndarray:
    """Backward extents (k,) of the runs of x (ordered by arc length) against ``direction``
    (+1 or -1) longer than ``min_extent``."""
    u = direction * np.asarray(x, float)
    out = []
    i, n = 0, len(u)
    while i < n - 1:
        if u[i + 1] < u[i]:
            j = i
            while j < n - 1 and u[j + 1] <= u[j]:
                j += 1
            d = u[i] - u[j]
            if d > min_extent:
                out.append(d)
            i = j
        else:
            i += 1
    return np.array(out)


def run(scn: ScenarioDef, where: str = "laying") -> dict:
    p = params(scn, "laying", DEFAULTS, where)
    if scn.tow is None:
        raise InputError("the laying case needs a [tow] section", where, "add [tow]")
    t = scn.tow
    u, v, width, h = (p["feed_speed_m_per_s"], p["sweep_speed_m_per_s"], p["sweep_width_m"],
                      p["height_m"])
    if not (0 < v < u) or width <= 0 or h <= 0:
        raise InputError(f"invalid laying: U {u}, V {v}, width {width}, H {h}", where,
                         "use 0 < sweep_speed < feed_speed and positive width and height")
    ell, thick = t.segment_length_m, t.thickness_m
    f_tow, f_floor = shape_friction_pair(max(t.friction, 1e-9), p["floor_friction"])
    chain = tow_chain(t, f_tow)
    sd = solver_def(scn, thick)
    world = World(sd)
    world.set_chain(chain)
    rw = max(thick, 0.005)
    x0 = 0.0
    world.add_wall_polyline(np.array([[x0 - 0.5, -rw], [x0 + width + 0.5, -rw]]), rw,
                            f_floor, 0)
    released: list[float] = []
    feeder = ChainFeeder(world, lambda tt: (sweep_x(tt, x0, width, v), h), u, (0.0, -1.0),
                         Crimp(ell, 4 * ell, 0.0), np.random.default_rng(scn.run.seed),
                         on_release=lambda k, tt: released.append(tt))
    t_feed = p["sweeps"] * width / v
    n_feed = int(round(t_feed / sd.dt_s))
    n_rest = int(round(p["settle_time_s"] / sd.dt_s))
    t0 = time.perf_counter()
    for step in range(n_feed + n_rest):
        tt = step * sd.dt_s
        if step == n_feed:
            feeder.stop()
        feeder.update(tt, sd.dt_s)
        world.step()
    wall = time.perf_counter() - t0

    snap = world.snapshot()
    laid = feeder.released * ell  # released links (the one in the nozzle is not laid)
    expected_len = u * t_feed
    len_err = abs(laid - expected_len)
    rel_t = np.array(released)
    pos = snap["position_m"][: len(rel_t)]
    # each link lands about H / U after its release (it leaves the nozzle moving at U)
    t_land = rel_t + h / u
    sweep_t = width / v
    n_f, ext, win_len, arc_len, abs_dx = 0, [], 0.0, 0.0, 0.0
    for k in range(p["sweeps"]):
        a = (k + 0.5 - 0.5 * p["window"]) * sweep_t
        b = (k + 0.5 + 0.5 * p["window"]) * sweep_t
        sel = (t_land >= a) & (t_land < b)
        x = pos[sel, 0]
        if len(x) < 3:
            continue
        direction = 1.0 if k % 2 == 0 else -1.0
        e = folds(x, direction, 0.5 * thick)
        n_f += len(e)
        ext.extend(e.tolist())
        win_len += (b - a) * v
        arc_len += len(x) * ell
        abs_dx += float(np.sum(np.abs(np.diff(x))))
    excess = (u / v - 1.0) * win_len
    fold_len = 2.0 * float(np.mean(ext)) if ext else 0.0
    measured = n_f * fold_len
    err = abs(measured / excess - 1.0) if excess > 0 else math.inf
    lgb = gravito_bending_length(t.bending_stiffness, t.linear_density_kg_per_m)
    ratio = fold_len / lgb if lgb > 0 else math.inf
    len_ok = len_err <= ell * (1 + 1e-9)  # float rounding of released x l against U t
    ratio_ok = FOLD_RATIO_RANGE[0] <= ratio <= FOLD_RATIO_RANGE[1]
    details = {
        "U_m_per_s": u, "V_m_per_s": v, "U_over_V": u / v, "sweep_width_m": width,
        "height_m": h, "H_over_Lgb": h / lgb if lgb > 0 else math.inf,
        "laid_length_m": laid, "U_t_m": expected_len, "laid_length_error_m": len_err,
        "laid_length_tolerance_m": ell, "laid_length_passed": bool(len_ok),
        "folds_per_sweep": n_f / p["sweeps"], "fold_length_m": fold_len,
        "folds_x_length_m": measured, "excess_length_m": excess,
        "excess_vertical_m": arc_len - abs_dx - (arc_len - win_len - 2 * sum(ext)) * 0.0,
        "arc_length_in_windows_m": arc_len, "sum_abs_dx_m": abs_dx,
        "L_gb_m": lgb, "L_gb_convention": "(B / (lambda g))^(1/3), no factor 2",
        "fold_over_Lgb": ratio, "fold_ratio_range": list(FOLD_RATIO_RANGE),
        "fold_ratio_passed": bool(ratio_ok), "links": int(feeder.released),
        "finite": bool(np.all(np.isfinite(snap["position_m"]))),
        "max_height_m": float(np.max(snap["position_m"][:, 1])),
    }
    # the planar reference: free folds of the top layer against the heavy elastica
    # the end still hanging from the stopped nozzle is not laid: leave out H + a loop of it
    hang = int(math.ceil((h + fold_shape()["arc_length"] * lgb) / ell))
    heights = free_fold_heights(snap["position_m"][: max(0, len(rel_t) - hang)], ell, thick,
                                lgb)
    ref = fold_shape()["height"] * lgb
    h_med = float(np.median(heights)) if len(heights) else math.nan
    h_err = abs(h_med / ref - 1.0) if len(heights) else math.inf
    details.update({
        "free_folds": int(len(heights)), "fold_heights_m": heights.tolist(),
        "fold_height_median_m": h_med, "fold_height_reference_m": ref,
        "fold_height_spread_m": [float(np.percentile(heights, 25)),
                                 float(np.percentile(heights, 75))] if len(heights) else [],
        "fold_height_error": h_err, "fold_height_tolerance": FOLD_HEIGHT_TOLERANCE,
        "thickness_over_Lgb": thick / lgb if lgb > 0 else math.inf,
        "landing_speed_sq_over_g_Lgb": (u * u + 2 * G * h) / (G * lgb) if lgb > 0 else math.inf,
        "fold_balance_error": err, "fold_balance_passed": bool(err <= TOLERANCE),
    })
    return result(CASE, h_med, ref, error=h_err, tolerance=FOLD_HEIGHT_TOLERANCE, wall_s=wall,
                  scn=scn, relative=True, details=details,
                  passed=bool(h_err <= FOLD_HEIGHT_TOLERANCE) and len_ok)
