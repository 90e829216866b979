"""Compaction: a slot of tow pressed by a lid in steps, loading then unloading.

Scene: gravity; a floor (part 0) and two side walls (1, 2, frictionless by default, so the lid's
pressure reaches the floor); the scenario's ``[tow]`` (the J-box's own chain, crimp and
plastic set, see :mod:`plaiting.sim.model`) fed from a nozzle sweeping the slot at U / V = 10 (the
plaiting arm's ratio) until ``tow_length_m`` is laid, then settled. A kinematic lid (part 3)
comes down under servo control: each step it moves at ``lid_speed`` x clip(3 (p* - p) / p*)
where p is its contact pressure (low-passed over 20 ms), until p is within 5 % of the target
p*, then holds it there for ``hold_time_s``; the last half of the hold is averaged.

Pressure p (Pa) is the 2D lid force per unit slot width (N/m) divided by the box depth c
(``depth_m``: the 2D chain is the whole web of width c). Gravity is switched off once the
pile has settled, so p is the pressure all through the pile (no self-weight gradient: a thin
pad test); ``floor_over_lid`` checks that the floor carries the lid's force. Packing
fraction phi = (links x l x thickness) / (w x lid height): the chain's area over the space
under the lid; bulk density = phi lambda / (t c). With a compressible web (``tow.web``, see
:mod:`dem.web`) the thickness is the loose one t_0, so phi stays the bulk density over
lambda / (t_0 c) and the ratios below are density ratios; each step also reports the mean
thickness and the capsules' own packing fraction (``capsule_phi``, at the thickness now).

Measured and fitted:
- loading branch against van Wyk's law for fibre masses, p = K (phi^3 - phi_0^3) (K = k E,
  linear least squares in phi^3), and with a free exponent p = K (phi^n - phi_0^n)
  (scipy curve_fit); residual: rms of (p_fit - p) / p over the loading steps;
- ``compaction_ratio`` = phi at the plant-bottom pressure p_b = rho g lambda_J (rho = 400
  kg/m^3 at the bottom, lambda_J = 1.67 m: w 0.5 m, mu_w 0.3, K 0.5; 6.55 kPa) over phi at
  the loose top (``top_pressure_Pa``, 30 Pa: about 5 cm of loose tow), both interpolated
  (log p) on the loading branch;
- ``set_after_unloading`` = (phi_unloaded(p_top) - phi_loaded(p_top)) /
  (phi(p_max) - phi_loaded(p_top)): the share of the compaction kept when the load is taken
  off (1 = all kept, 0 = all recovered: the hysteresis that an elastic tow lacks).
The case's ``error`` is |compaction_ratio / 6 - 1| (the plant compacts about 6x from the top
of the column to the bottom); tolerance 30 %, stated before the tow was calibrated.
"""

from __future__ import annotations

import bisect
import math
import time

import numpy as np

from dem.chain import shape_friction_pair
from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.feeder import ChainFeeder
from dem.hinges import step_plastic
from dem.web import WebState, contact_overlap_fractions
from dem.world import World
from plaiting.errors import InputError
from plaiting.scenario import ScenarioDef
from plaiting.sim.model import tow_chain, tow_crimp, tow_plastic, tow_web
from plaiting.sim.scene import PLASTIC_AFTER_S
from plaiting.validation.common import params, result
from plaiting.validation.janssen import _wall_force, column_solver

CASE = "compaction"
SECTION = "compaction"  # its free-form scenario section, checked by common.params
ORDER = 7  # place in the list of `jbox validate`
G = STANDARD_GRAVITY_M_PER_S2
TARGET_RATIO = 6.0
TOLERANCE = 0.30  # |compaction_ratio / 6 - 1|
FLOOR, LEFT, RIGHT, LID = 0, 1, 2, 3

DEFAULTS = {
    "width_m": 0.2,               # slot width w
    "tow_length_m": 1.5,          # tow fed into the slot
    "depth_m": 0.3,               # box depth c: 2D N/m -> Pa (the default scenario's)
    "feed_speed_m_per_s": 0.5,    # U
    "sweep_speed_m_per_s": 0.05,  # V: U / V = 10 (the plant's 7.5-15)
    "feed_height_m": 0.15,        # nozzle above the floor
    "settle_time_s": 0.3,         # after feeding, before the lid comes down
    "feed_jitter_m_per_s": 0.02,  # lateral flutter at release (the default emitter's): with
                                  # the crimp's start, what the seed changes
    "loads_Pa": [10.0, 30.0, 100.0, 300.0, 1000.0, 2000.0, 4000.0, 7000.0],
    "unloads_Pa": [2000.0, 300.0, 30.0, 10.0],
    "top_pressure_Pa": 30.0,      # the loose top of the column
    "bottom_density_kg_per_m3": 400.0,  # plant bottom (docs/physics.md §1)
    "janssen_length_m": 1.67,     # lambda_J = w / (2 mu_w K), w 0.5, mu_w 0.3, K 0.5
    "hold_time_s": 0.3,           # per load step, after the target is reached
    "lid_speed_m_per_s": 0.05,    # the servo's fastest lid speed
    "wall_friction": 0.0,         # side walls and floor
    "max_step_time_s": 8.0,       # a step that cannot reach its target gives up
}


def bottom_pressure_Pa(p: dict) -> float:
    """The plant-bottom pressure rho g lambda_J (Pa)."""
    return p["bottom_density_kg_per_m3"] * G * p["janssen_length_m"]


def fit_vanwyk(phi: np.ndarray, p: np.ndarray) -> dict:
    """p = K (phi^3 - phi_0^3) by least squares in phi^3, and p = K (phi^n - phi_0^n) with n
    free. Returns K_Pa, phi0, residual (rms relative), and n_free, K_free_Pa, phi0_free,
    residual_free (NaN where the fit fails)."""
    from scipy.optimize import curve_fit

    phi, p = np.asarray(phi, float), np.asarray(p, float)
    a, b = np.polyfit(phi**3, p, 1, w=1.0 / p)  # relative residuals: p spans decades
    k3 = float(a)
    phi0 = float(np.cbrt(-b / a)) if a > 0 and b < 0 else math.nan
    fit3 = a * phi**3 + b
    out = {"K_Pa": k3, "phi0": phi0,
           "residual": float(np.sqrt(np.mean(((fit3 - p) / p) ** 2)))}

    def law(x, k, x0, n):
        return k * (x**n - x0**n)

    import warnings

    from scipy.optimize import OptimizeWarning

    try:
        x0 = 0.9 * float(np.min(phi))
        with warnings.catch_warnings():  # few points: no covariance, the fit is what we use
            warnings.simplefilter("ignore", OptimizeWarning)
            popt, _ = curve_fit(law, phi, p, p0=[max(k3, 1.0), x0, 3.0], sigma=p,
                                bounds=([0, 0, 0.3], [np.inf, float(np.min(phi)), 60]),
                                maxfev=20000)
        fitn = law(phi, *popt)
        out.update({"K_free_Pa": float(popt[0]), "phi0_free": float(popt[1]),
                    "n_free": float(popt[2]),
                    "residual_free": float(np.sqrt(np.mean(((fitn - p) / p) ** 2)))})
    except (RuntimeError, ValueError):
        out.update({"K_free_Pa": math.nan, "phi0_free": math.nan, "n_free": math.nan,
                    "residual_free": math.nan})
    return out


def phi_at(p_target: float, p: np.ndarray, phi: np.ndarray) -> float:
    """phi at ``p_target`` by linear interpolation in log p (p ascending); NaN outside."""
    p, phi = np.asarray(p, float), np.asarray(phi, float)
    order = np.argsort(p)
    lp = np.log(p[order])
    if not (lp[0] - 1e-9 <= math.log(p_target) <= lp[-1] + 1e-9):
        return math.nan
    return float(np.interp(math.log(p_target), lp, phi[order]))


def _sweep(t: float, x_lo: float, x_hi: float, v: float) -> float:
    span = x_hi - x_lo
    ph = (t % (2 * span / v)) * v
    return x_lo + (ph if ph <= span else 2 * span - ph)


def run_slot(scn: ScenarioDef, where: str) -> dict:
    """Build, fill, load and unload the slot; returns the steps and raw measures."""
    p = params(scn, SECTION, DEFAULTS, where)
    if scn.tow is None:
        raise InputError("the compaction case needs a [tow] section", where, "add [tow]")
    t = scn.tow
    w, c = p["width_m"], p["depth_m"]
    ell, thick = t.segment_length_m, t.thickness_m
    loads = [float(x) for x in p["loads_Pa"]]
    unloads = [float(x) for x in p["unloads_Pa"]]
    if len(loads) < 3 or any(x <= 0 for x in loads + unloads) or loads != sorted(loads):
        raise InputError("compaction.loads_Pa must be 3 or more rising positive pressures",
                         where, "list them low to high, e.g. [10.0, 100.0, 1000.0]")
    if thick >= w / 4:
        raise InputError(f"tow.thickness_m {thick} is not small against compaction.width_m {w}",
                         where, "use a tow under a quarter of the slot width")
    f_tow, f_wall = shape_friction_pair(max(t.friction, 1e-9), p["wall_friction"])
    chain = tow_chain(t, f_tow)
    rng = np.random.default_rng(scn.run.seed)
    crimp = tow_crimp(t, float(rng.random()))
    plastic = tow_plastic(t)
    hinges = plastic.state(crimp, chain) if plastic is not None else None
    n_links = int(round(p["tow_length_m"] / ell))
    sd = column_solver(scn, thick, ell, n_links)
    world = World(sd)
    world.set_chain(chain)
    law = tow_web(t, c, sd.dt_s)  # the compressible web, or None: rigid capsules
    web = None  # loose until the pressure test starts (below)
    web_every = max(1, round(law.interval_s / sd.dt_s)) if law is not None else 0
    rw = 0.005
    top = p["feed_height_m"] + 0.1
    world.add_wall_polyline(np.array([[-0.5 * w - rw, -rw], [0.5 * w + rw, -rw]]), rw, f_wall,
                            FLOOR)
    world.add_wall_polyline(np.array([[-0.5 * w - rw, -rw], [-0.5 * w - rw, top]]), rw,
                            f_wall, LEFT)
    world.add_wall_polyline(np.array([[0.5 * w + rw, -rw], [0.5 * w + rw, top]]), rw,
                            f_wall, RIGHT)
    clear = thick + t.crimp_amplitude_m
    x_lo, x_hi = -0.5 * w + clear, 0.5 * w - clear
    u, v, h = p["feed_speed_m_per_s"], p["sweep_speed_m_per_s"], p["feed_height_m"]
    laid: list[float] = []
    feeder = ChainFeeder(world, lambda tt: (_sweep(tt, x_lo, x_hi, v), h), u, (0.0, -1.0),
                         crimp, rng, lateral_jitter_m_per_s=p["feed_jitter_m_per_s"],
                         on_release=lambda k, tt: laid.append(tt))
    dt = sd.dt_s
    clock = [0.0, 0]  # time (s), steps

    def advance():
        world.step()
        clock[0] += dt
        clock[1] += 1
        if hinges is not None:  # as the J-box run: only tow that left the nozzle a while ago
            last = bisect.bisect_right(laid, clock[0] - PLASTIC_AFTER_S) - 1
            if last >= 1:
                step_plastic(world, hinges, dt, last)
        if web is not None and clock[1] % web_every == 0:  # as plaiting.sim.scene.web_step
            moved, th = web.update(world.id_bound(), world.contacts())
            if len(moved):
                world.set_radii(moved, 0.5 * th)

    def thickness_now(ids):
        return web.thickness_of(ids) if web is not None else np.full(len(ids), thick)

    def overlaps(con):
        """Each contact's overlap over its pair's thickness now (C,)."""
        return contact_overlap_fractions(con["depth_m"], con["a"], con["b"], thickness_now)

    t0 = time.perf_counter()
    step = 0
    while feeder.released < n_links:
        feeder.update(step * dt, dt)
        advance()
        step += 1
        if step * dt > 10 * p["tow_length_m"] / u:
            raise InputError("the slot did not take the tow", where, "use a wider slot")
    feeder.stop()
    world.remove_segment(feeder.current)  # the link still in the nozzle
    for _ in range(int(round(p["settle_time_s"] / dt))):
        advance()
    snap = world.snapshot()
    n = len(snap["seg_id"])
    area = n * ell * thick
    weight_Pa = n * chain.segment_mass_kg * G / (w * c)  # whole pile, per area of floor
    r_lid = max(thick, 0.004)
    y_lid = float(np.max(snap["position_m"][:, 1])) + 0.5 * ell + thick  # lid's lower face
    world.add_wall_polyline(np.array([[-0.5 * w, y_lid + r_lid], [0.5 * w, y_lid + r_lid]]),
                            r_lid, 0.0, LID)
    world.set_wall_part_velocity(LID, (0.0, 0.0))
    # a pressure test of the settled pile: without gravity the lid's pressure is the
    # pressure all through it (no self-weight gradient, as in a thin-pad test)
    world.set_gravity((0.0, 0.0))
    # the web starts loose with the test: the fill's own weight (n m g / (w c), about 80 Pa
    # on the floor, above the loose top's 30 Pa) must not set it, as a loose top never
    # carried more than the top pressure
    web = WebState(law, ell) if law is not None else None
    steps = []
    p_f = 0.0
    alpha = min(1.0, dt / 0.02)
    n_hold = max(2, int(round(p["hold_time_s"] / dt)))
    n_max = int(round(p["max_step_time_s"] / dt))
    for branch, targets in (("load", loads), ("unload", unloads)):
        for target in targets:
            lid_2d = target * c  # N/m
            held, reached, k = [], False, 0
            floor_acc = []
            while k < n_max:
                con = world.contacts()
                f_lid, _ = _wall_force(con, LID)
                p_lid = float(np.sum(f_lid[:, 1])) / w  # tow pushes the lid up: N/m
                p_f += (p_lid - p_f) * alpha
                err = (lid_2d - p_f) / lid_2d
                vel = -p["lid_speed_m_per_s"] * max(-1.0, min(1.0, 3.0 * err))
                world.set_wall_part_velocity(LID, (0.0, vel))
                advance()
                y_lid += vel * dt
                k += 1
                reached = reached or abs(err) < 0.05
                if reached:
                    f_floor, _ = _wall_force(con, FLOOR)
                    held.append((p_lid, y_lid))
                    floor_acc.append(-float(np.sum(f_floor[:, 1])) / w)
                    if len(held) >= n_hold:
                        break
            last = held[len(held) // 2:] if held else [(math.nan, y_lid)]
            p_lid_mean = float(np.mean([x[0] for x in last])) / c
            height = float(np.mean([x[1] for x in last]))
            floor_mean = float(np.mean(floor_acc[len(floor_acc) // 2:])) / c if floor_acc \
                else math.nan
            end = world.contacts()
            depth = overlaps(end)
            snap_now = world.snapshot()
            ys = snap_now["position_m"][:, 1]
            t_now = thickness_now(snap_now["seg_id"])
            steps.append({
                "branch": branch, "target_Pa": target, "lid_Pa": p_lid_mean,
                "pressure_Pa": p_lid_mean, "height_m": height,
                "phi": area / (w * height), "reached": bool(held),
                "mean_thickness_m": float(np.mean(t_now)),
                "capsule_phi": float(np.sum(t_now)) * ell / (w * height),
                "floor_over_lid": floor_mean / p_lid_mean,
                "step_time_s": k * dt,
                "overlap_p99_fraction": float(np.percentile(depth, 99)) if len(depth) else 0.0,
                "max_overlap_fraction": float(np.max(depth)) if len(depth) else 0.0,
                "links_above_lid": int(np.count_nonzero(ys > y_lid)),
            })
    wall = time.perf_counter() - t0
    snap = world.snapshot()
    con = world.contacts()
    depth = overlaps(con)
    return {"p": p, "n": n, "steps": steps, "wall_s": wall, "weight_Pa": weight_Pa,
            "overlap_p99_fraction": float(np.percentile(depth, 99)) if len(depth) else 0.0,
            "max_overlap_fraction": float(np.max(depth)) if len(depth) else 0.0,
            "finite": bool(np.all(np.isfinite(snap["position_m"]))),
            "linear_density": t.linear_density_kg_per_m, "thickness_m": thick}


def summarise(r: dict) -> dict:
    """Fits and the case's figures from :func:`run_slot`'s steps."""
    p = r["p"]
    load = [s for s in r["steps"] if s["branch"] == "load" and s["reached"]]
    unload = [s for s in r["steps"] if s["branch"] == "unload" and s["reached"]]
    pl = np.array([s["pressure_Pa"] for s in load])
    fl = np.array([s["phi"] for s in load])
    pu = np.array([s["pressure_Pa"] for s in unload])
    fu = np.array([s["phi"] for s in unload])
    p_b, p_top = bottom_pressure_Pa(p), p["top_pressure_Pa"]
    phi_b, phi_top = phi_at(p_b, pl, fl), phi_at(p_top, pl, fl)
    ratio = phi_b / phi_top if phi_top > 0 else math.nan
    fit = fit_vanwyk(fl, pl) if len(pl) >= 3 else {}
    phi_max = float(np.max(fl)) if len(fl) else math.nan
    phi_un = phi_at(p_top, pu, fu) if len(pu) >= 2 else math.nan
    kept = (phi_un - phi_top) / (phi_max - phi_top) if phi_max > phi_top else math.nan
    rho_per_phi = r["linear_density"] / (r["thickness_m"] * p["depth_m"])
    return {
        "compaction_ratio": ratio, "target_ratio": TARGET_RATIO,
        "bottom_pressure_Pa": p_b, "top_pressure_Pa": p_top,
        "phi_bottom": phi_b, "phi_top": phi_top, "phi_max": phi_max,
        "phi_unloaded_top": phi_un,
        "bulk_density_bottom_kg_per_m3": phi_b * rho_per_phi,
        "bulk_density_top_kg_per_m3": phi_top * rho_per_phi,
        "vanwyk_exponent": fit.get("n_free", math.nan),
        "vanwyk_K_Pa": fit.get("K_Pa", math.nan), "vanwyk_phi0": fit.get("phi0", math.nan),
        "vanwyk_residual": fit.get("residual", math.nan),
        "vanwyk_free_K_Pa": fit.get("K_free_Pa", math.nan),
        "vanwyk_free_phi0": fit.get("phi0_free", math.nan),
        "vanwyk_free_residual": fit.get("residual_free", math.nan),
        "set_after_unloading": kept,
    }


def run(scn: ScenarioDef, where: str = "compaction") -> dict:
    r = run_slot(scn, where)
    s = summarise(r)
    ratio = s["compaction_ratio"]
    err = abs(ratio / TARGET_RATIO - 1.0) if np.isfinite(ratio) else math.inf
    details = dict(s)
    details.update({
        "links": r["n"], "tow_model": scn.tow.model, "web": scn.tow.web,
        "crimp_stiffness_N_m_per_rad": scn.tow.crimp_stiffness_N_m_per_rad,
        "pile_weight_Pa": r["weight_Pa"], "depth_m": r["p"]["depth_m"],
        "width_m": r["p"]["width_m"], "steps": r["steps"],
        "overlap_p99_fraction": r["overlap_p99_fraction"],
        "max_overlap_fraction": r["max_overlap_fraction"], "finite": r["finite"],
    })
    return result(CASE, ratio, TARGET_RATIO, error=err, tolerance=TOLERANCE,
                  wall_s=r["wall_s"], scn=scn, relative=True, details=details)
