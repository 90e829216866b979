"""Janssen: a 2D vertical slot filled with tow, per unit depth.

Scene: gravity; two vertical wall parts (left 1, right 2, each its own static body, surfaces at
x = -w/2 and +w/2) and a floor (part 0, surface at y = 0), made with
:meth:`dem.world.World.add_wall_polyline`. The tow is one continuous straight chain (no crimp:
rest angles 0) placed directly in serpentine rows (like ``plaiting.bench``): each row spans the
slot, rows ``row_gap`` x thickness apart, joined end to end, up to ``fill_height_m``. It settles
for ``settle_time_s`` under global ``damping`` (velocity kept per second; it changes the path,
not what a static pile must satisfy), then contacts are averaged over the last ``average_time_s``.

Measured from :meth:`dem.world.World.contacts` (force on the wall part: ``force_N`` when the part
is ``b``, minus it when it is ``a``):
- force balance: (base force + wall shear) / (weight + lid load); error |balance - 1|, tolerance
  1 % (docs/physics.md §2, §5). Without wall friction the base carries it all (``base_fraction``).
- vertical stress against depth z (from the top surface, the mean height of the top row):
  sigma_v(z) = (weight above the cut - wall shear above the cut) / w, the balance of the slab
  above each cut, in N/m (2D: force per unit length of cut, per unit depth). The wall normal
  stress sigma_h(z) is the wall normal force per unit height, binned (both walls averaged).
- K = sigma_h / sigma_v over the middle of the column (z from 25 % to 90 % of the fill), the
  mobilised wall friction tau / (mu_w sigma_h) on the same cuts, and lambda fitted to
  sigma_v = rho g lambda (1 - exp(-z / lambda)) (rho g = weight / (w H), least squares in
  log lambda) against Janssen's w / (2 mu_w K). Tolerance on lambda: 15 % (K and lambda are
  statistics of a few hundred contacts; stated here before measuring).
Also the deep-column error measures at the bottom (see :mod:`plaiting.validation.deep_column`):
joint opening (max, and as a fraction of a link), contact overlap p99 and max as fractions of
the thickness.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from dem.chain import joint_gaps, shape_friction_pair
from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.world import SolverDef, World
from plaiting.errors import InputError
from plaiting.scenario import ScenarioDef
from plaiting.sim.model import tow_chain
from plaiting.validation.common import params, result, solver_def

CASE = "janssen"
SECTION = "janssen"  # its free-form scenario section, checked by common.params
ORDER = 3  # place in the list of `jbox validate`
TOLERANCE = 0.01  # |(base + wall shear) / weight - 1| (docs/physics.md §2)
LAMBDA_TOLERANCE = 0.15  # |lambda_fit / (w / (2 mu_w K)) - 1|
G = STANDARD_GRAVITY_M_PER_S2
FLOOR, LEFT, RIGHT = 0, 1, 2

DEFAULTS = {
    "width_m": 0.1,             # slot width w
    "fill_height_m": 0.3,       # placed height of the tow rows
    "wall_friction": 0.5,       # tow-wall mu (also the floor's)
    "row_gap": 1.05,            # row spacing / tow thickness when placed
    "row_slack": 0.05,          # extra length of each row over the span, laid as a crimp
    "settle_time_s": 1.0,       # simulated settling time
    "average_time_s": 0.05,     # contact forces averaged over the last part
    "damping": 0.05,            # velocity kept per second while settling
    "lid_load_factor": 0.0,     # extra load on the top row, in units of the column's weight
    "wall_radius_m": 0.005,     # wall capsule radius (thick: nothing tunnels)
    "floor_drop_m": 0.0,        # after settling, lower the floor this far (0: hold it) ...
    "floor_drop_speed_m_per_s": 0.01,  # ... this slowly: the column slides down the walls
                                # and their friction is fully mobilised (Janssen's state)
}


def janssen_sigma(z: np.ndarray, rho_g: float, lam: float) -> np.ndarray:
    """sigma_v(z) = rho g lambda (1 - exp(-z / lambda)) (2D, per unit depth)."""
    z = np.asarray(z, dtype=float)
    if not np.isfinite(lam):
        return rho_g * z
    return rho_g * lam * -np.expm1(-z / lam)


def janssen_lambda(width_m: float, mu_w: float, k: float) -> float:
    """Saturation length w / (2 mu_w K); infinite without wall friction."""
    return math.inf if mu_w * k <= 0 else width_m / (2.0 * mu_w * k)


def fit_lambda(z: np.ndarray, sigma: np.ndarray, rho_g: float) -> float:
    """Least-squares lambda of :func:`janssen_sigma` (1e-3 to 1e3 x the deepest z).

    A coarse grid in log lambda finds the basin (the cost is flat far from it), then
    :func:`scipy.optimize.minimize_scalar` (bounded Brent) converges within it.
    """
    from scipy.optimize import minimize_scalar

    z, sigma = np.asarray(z, float), np.asarray(sigma, float)
    zmax = float(np.max(z))

    def cost(log_l):
        return float(np.sum((janssen_sigma(z, rho_g, math.exp(log_l)) - sigma) ** 2))

    grid = np.linspace(math.log(1e-3 * zmax), math.log(1e3 * zmax), 241)
    i = int(np.argmin([cost(g) for g in grid]))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, len(grid) - 1)]
    res = minimize_scalar(cost, bounds=(lo, hi), method="bounded",
                          options={"xatol": 1e-12, "maxiter": 500})
    return math.exp(float(res.x))


def serpentine_rows(width_m: float, height_m: float, ell: float, thick: float,
                    row_gap: float, slack: float = 0.0
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int, int]:
    """A chain in rows across a slot of ``width_m`` whose floor surface is y = 0.

    Row r lies at y = (r + 1/2) row_gap thick; alternate rows run backwards so that each row's
    last head meets the next row's first tail (one continuous chain). With ``slack`` > 0 each
    row holds (1 + slack) x the span in links, laid as a triangle wave of 4 links per period
    (angles +a, +a, -a, -a; a crimp of amplitude l sin a) that just spans the slot; the
    returned rest angles (n,) of joints i (joining i-1 and i) make that shape stress-free, so
    the rows press on the walls only when the load flattens them. Returns centres (n, 2),
    angles (n,), rest angles (n,), links per row, rows."""
    span = width_m - 1.2 * thick
    per_row = int(round(span * (1.0 + slack) / ell)) if slack > 0 else int(span / ell)
    rows = int(height_m / (row_gap * thick))
    if per_row < 1 or rows < 1:
        raise ValueError("slot too narrow or fill too low for one link")
    alpha = math.acos(min(span / (per_row * ell), 1.0)) if slack > 0 else 0.0
    sgn = np.array([1.0 if (c % 4) in (0, 1) else -1.0 for c in range(per_row)])
    th = alpha * sgn  # link angles of a left-to-right row
    joints_x = np.concatenate([[0.0], np.cumsum(ell * np.cos(th))])
    joints_y = np.concatenate([[0.0], np.cumsum(ell * np.sin(th))])
    joints_x -= 0.5 * joints_x[-1]
    joints_y -= 0.5 * (joints_y.max() + joints_y.min())
    cx, cy = 0.5 * (joints_x[:-1] + joints_x[1:]), 0.5 * (joints_y[:-1] + joints_y[1:])
    pos, ang = [], []
    for r in range(rows):
        y = (r + 0.5) * row_gap * thick
        order = range(per_row) if r % 2 == 0 else range(per_row - 1, -1, -1)
        for c in order:
            pos.append((cx[c], y + cy[c]))
            ang.append(th[c] if r % 2 == 0 else th[c] + math.pi)
    ang = np.array(ang)
    rest = np.zeros(len(ang))
    d = (ang[1:] - ang[:-1] + math.pi) % (2 * math.pi) - math.pi
    within = (np.arange(1, len(ang)) % per_row) != 0  # row-end joints turn freely (rest 0)
    rest[1:] = np.where(within, d, 0.0)
    return np.array(pos), ang, rest, per_row, rows


def column_solver(scn: ScenarioDef, thick: float, ell: float, n: int) -> SolverDef:
    """[solver] for a packed column: spatial hash (docs/physics.md §9: 17x the BB tree on piles)."""
    return replace(solver_def(scn, thick),
                   spatial_hash_cell_m=2.0 * ell if scn.solver.broad_phase == "spatial_hash"
                   else 0.0, spatial_hash_count=max(10000, 10 * n))


def _wall_force(c: dict, part: int) -> tuple[np.ndarray, np.ndarray]:
    """Forces (m, 2) on wall part ``part`` and the contact points (m, 2)."""
    wid = -1 - part
    # contacts only push: the force on b has a positive component along the normal (a to b)
    # in sum; where it has not, the buffer holds the force on a (as plaiting.analysis.stress)
    sign = 1.0 if np.sum(c["force_N"] * c["normal"]) >= 0 else -1.0
    on_b = c["b"] == wid
    on_a = c["a"] == wid
    f = sign * np.concatenate([c["force_N"][on_b], -c["force_N"][on_a]])
    pt = np.concatenate([c["point_m"][on_b], c["point_m"][on_a]])
    return f, pt


WINDOW_SAMPLES = 5  # instants of the averaging window at which the deep-column measures are taken


def run_column(scn: ScenarioDef, section: str, defaults: dict, where: str) -> dict:
    """Build, settle and measure the column; returns raw measures (see the module doc)."""
    p = params(scn, section, defaults, where)
    if scn.tow is None:
        raise InputError(f"the {section} case needs a [tow] section", where, "add [tow]")
    t = scn.tow
    w, mu_w = p["width_m"], p["wall_friction"]
    ell, thick = t.segment_length_m, t.thickness_m
    if thick >= w / 4:
        raise InputError(f"tow.thickness_m {thick} is not small against {section}.width_m {w}",
                         where, "use a tow under a quarter of the slot width")
    if t.friction <= 0:
        raise InputError("tow.friction = 0 cannot express a rough wall (pymunk multiplies)",
                         where, "use tow.friction > 0")
    f_tow, f_wall = shape_friction_pair(t.friction, mu_w)
    chain = tow_chain(t, f_tow)
    try:
        pos, ang, rest, per_row, rows = serpentine_rows(w, p["fill_height_m"], ell, thick,
                                                        p["row_gap"], p["row_slack"])
    except ValueError as exc:
        raise InputError(str(exc), where,
                         f"use a wider {section}.width_m or higher fill") from None
    n = len(pos)
    sd = column_solver(scn, thick, ell, n)
    world = World(sd)
    world.space.damping = p["damping"]
    world.set_chain(chain)
    rw = p["wall_radius_m"]
    top = p["fill_height_m"] * 1.5 + 0.05
    low = -rw - 2.0 * p["floor_drop_m"]  # the walls reach below the lowered floor
    world.add_wall_polyline(np.array([[-0.5 * w, -rw], [0.5 * w, -rw]]), rw, f_wall, FLOOR)
    world.add_wall_polyline(np.array([[-0.5 * w - rw, low], [-0.5 * w - rw, top]]),
                            rw, f_wall, LEFT)
    world.add_wall_polyline(np.array([[0.5 * w + rw, low], [0.5 * w + rw, top]]),
                            rw, f_wall, RIGHT)
    for i in range(n):
        world.add_segment(i, (float(pos[i, 0]), float(pos[i, 1])), float(ang[i]), (0.0, 0.0))
        if i:
            world.join(i, float(rest[i]))
    m = chain.segment_mass_kg
    weight = n * m * G
    lid = p["lid_load_factor"] * weight
    top_row = list(range((rows - 1) * per_row, n))
    f_lid = (0.0, -lid / len(top_row))

    def load_top():
        for i in top_row:
            world.apply_force(i, f_lid)

    before = load_top if lid > 0 else None
    n_settle = int(round(p["settle_time_s"] / sd.dt_s))
    drop_v = p["floor_drop_speed_m_per_s"]
    n_drop = int(round(p["floor_drop_m"] / drop_v / sd.dt_s)) if p["floor_drop_m"] > 0 else 0
    n_steps = n_settle + n_drop
    n_avg = max(1, int(round(p["average_time_s"] / sd.dt_s)))
    acc = []
    window_gaps = []  # largest joint gap (m) at WINDOW_SAMPLES instants of the window
    every = max(1, n_avg // WINDOW_SAMPLES)
    t0 = time.perf_counter()
    for step in range(n_steps):
        if step == n_settle and n_drop:
            world.set_wall_part_velocity(FLOOR, (0.0, -drop_v))
        world.step(before)
        if step >= n_steps - n_avg:
            acc.append(world.contacts())
            if (n_steps - 1 - step) % every == 0:
                sn = world.snapshot()
                g = joint_gaps(sn["seg_id"], sn["position_m"], sn["angle_rad"], ell)
                window_gaps.append(float(np.max(g)) if len(g) else 0.0)
    wall = time.perf_counter() - t0

    snap = world.snapshot()
    y = snap["position_m"][:, 1]
    y_floor = -float(p["floor_drop_m"]) if n_drop else 0.0
    y = y - y_floor  # heights above the floor surface
    y_top = float(np.mean(y[top_row]))
    # forces on the wall parts, averaged over the sampled steps
    base = shear = 0.0
    wall_pts, wall_f = [], []
    for c in acc:
        f, _ = _wall_force(c, FLOOR)
        base += -float(np.sum(f[:, 1]))
        for part in (LEFT, RIGHT):
            f, pt = _wall_force(c, part)
            shear += -float(np.sum(f[:, 1]))
            wall_pts.append(pt)
            wall_f.append(f)
    k = len(acc)
    base, shear = base / k, shear / k
    wall_pts = np.concatenate(wall_pts) if wall_pts else np.zeros((0, 2))
    wall_f = np.concatenate(wall_f) / k if wall_f else np.zeros((0, 2))
    load = weight + lid
    balance = (base + shear) / load

    # stress against depth, on cuts every 2 row spacings from the top row down
    H = y_top
    dz = 2.0 * p["row_gap"] * thick
    cuts = np.arange(H - dz, 0.5 * dz, -dz)
    z = H - cuts
    w_above = np.array([np.sum(y > yc) for yc in cuts]) * m * G + lid
    wy = wall_pts[:, 1] - y_floor
    s_above = np.array([-np.sum(wall_f[wy > yc, 1]) for yc in cuts])
    sigma_v = (w_above - s_above) / w
    band = np.abs(wy[None, :] - cuts[:, None]) < 0.5 * dz
    sigma_h = np.array([np.sum(np.abs(wall_f[b, 0])) for b in band]) / (2.0 * dz)
    tau = np.array([np.sum(-wall_f[b, 1]) for b in band]) / (2.0 * dz)
    mid = (z >= 0.25 * H) & (z <= 0.9 * H)
    k_ratio = float(np.sum(sigma_h[mid]) / np.sum(sigma_v[mid])) if mid.any() else math.nan
    mobilised = (float(np.sum(tau[mid]) / (mu_w * np.sum(sigma_h[mid])))
                 if mu_w > 0 and mid.any() and np.sum(sigma_h[mid]) > 0 else math.nan)
    rho_g = weight / (w * H)
    lam_fit = fit_lambda(z, sigma_v - lid / w, rho_g) if lid == 0 else math.nan
    lam_exp = janssen_lambda(w, mu_w, k_ratio)

    # deep-column error measures: bottom quarter of the column, and everywhere
    gaps = joint_gaps(snap["seg_id"], snap["position_m"], snap["angle_rad"], ell)
    gap_y = 0.5 * (y[:-1] + y[1:])[np.diff(snap["seg_id"]) == 1]
    c = acc[-1]
    tow_pair = (c["a"] >= 0) & (c["b"] >= 0)
    depth = c["depth_m"] / thick
    bottom = c["point_m"][:, 1] - y_floor < 0.25 * H
    gb = gap_y < 0.25 * H
    ke = world.velocities_sum_sq()[0] * 0.5 * m

    def pct(x, q):
        return float(np.percentile(x, q)) if len(x) else 0.0

    # the same measures over the window (one value per sampled step): their spread is the
    # error bar of the end-of-window values
    win_p99 = np.array([pct(np.maximum(ci["depth_m"], 0.0) / thick, 99) for ci in acc[::every]])
    win_max = np.array([float(np.max(ci["depth_m"])) / thick if len(ci["depth_m"]) else 0.0
                        for ci in acc[::every]])
    win_gap = np.array(window_gaps) / ell

    return {
        "p": p, "n": n, "rows": rows, "per_row": per_row, "wall_s": wall, "steps": n_steps,
        "weight_N": weight, "lid_N": lid, "base_N": base, "wall_shear_N": shear,
        "balance": balance, "base_fraction": base / load, "fill_height_settled_m": H,
        "z_m": z, "sigma_v_N_per_m": sigma_v, "sigma_h_N_per_m": sigma_h,
        "K": k_ratio, "mobilised_friction": mobilised, "rho_g_N_per_m2": rho_g,
        "lambda_fit_m": lam_fit, "lambda_janssen_m": lam_exp,
        "max_joint_gap_m": float(np.max(gaps)) if len(gaps) else 0.0,
        "max_joint_gap_fraction": (float(np.max(gaps)) / ell) if len(gaps) else 0.0,
        "bottom_max_joint_gap_fraction": (float(np.max(gaps[gb])) / ell) if gb.any() else 0.0,
        "overlap_p99_fraction": pct(depth, 99),
        "max_overlap_fraction": float(np.max(depth)) if len(depth) else 0.0,
        "bottom_overlap_p99_fraction": pct(depth[bottom], 99),
        "bottom_max_overlap_fraction": float(np.max(depth[bottom])) if bottom.any() else 0.0,
        "window_samples": len(win_gap),
        "max_joint_gap_fraction_window_sd": float(np.std(win_gap)),
        "overlap_p99_fraction_window_sd": float(np.std(win_p99)),
        "max_overlap_fraction_window_sd": float(np.std(win_max)),
        "max_joint_gap_fraction_window_max": float(np.max(win_gap)) if len(win_gap) else 0.0,
        "tow_contacts": int(np.sum(tow_pair)), "kinetic_energy_J": float(ke),
        "finite": bool(np.all(np.isfinite(snap["position_m"]))),
    }


def run(scn: ScenarioDef, where: str = "janssen") -> dict:
    r = run_column(scn, "janssen", DEFAULTS, where)
    p = r["p"]
    err = abs(r["balance"] - 1.0)
    lam_ok = True
    lam_err = math.nan
    if p["wall_friction"] > 0 and np.isfinite(r["lambda_janssen_m"]):
        lam_err = abs(r["lambda_fit_m"] / r["lambda_janssen_m"] - 1.0)
        lam_ok = bool(lam_err <= LAMBDA_TOLERANCE)
    elif p["wall_friction"] == 0:
        lam_ok = True  # no saturation to fit; the base must carry the weight (the balance)
    keep = ("n", "rows", "per_row", "steps", "weight_N", "lid_N", "base_N", "wall_shear_N",
            "balance", "base_fraction", "fill_height_settled_m", "K", "mobilised_friction",
            "rho_g_N_per_m2", "lambda_fit_m", "lambda_janssen_m", "max_joint_gap_m",
            "max_joint_gap_fraction", "overlap_p99_fraction", "max_overlap_fraction",
            "kinetic_energy_J", "finite")
    details = {k: (float(r[k]) if isinstance(r[k], float) else r[k]) for k in keep}
    details.update({
        "width_m": p["width_m"], "wall_friction": p["wall_friction"],
        "lambda_rel_error": lam_err, "lambda_tolerance": LAMBDA_TOLERANCE,
        "lambda_passed": lam_ok, "balance_passed": bool(err <= TOLERANCE),
        "profile": {"z_m": r["z_m"].tolist(), "sigma_v_N_per_m": r["sigma_v_N_per_m"].tolist(),
                    "sigma_h_N_per_m": r["sigma_h_N_per_m"].tolist()},
    })
    # measured / expected: the force balance (base + wall shear) against the weight
    return result(CASE, r["balance"], 1.0, error=err, tolerance=TOLERANCE, wall_s=r["wall_s"],
                  scn=scn, relative=True, details=details, passed=bool(err <= TOLERANCE) and lam_ok)
