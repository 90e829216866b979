"""Hanging chain: N pinned rigid links, no bending stiffness, both ends pinned.

Scene: gravity only; N links of length ``length_m / N`` (mass at their centres), pinned by the
outer ends to two anchors ``span_m`` apart at the same height. The chain starts on a circular
arc of the same length (not the answer) and settles under ``damping`` (velocity kept per
second) for ``settle_time_s``. Damping changes the path, not the equilibrium.

Exact discrete solution (docs/physics.md §4): link i (1..N, left to right) makes
tan(theta_i) = (m g / H)(i - (N+1)/2) with the horizontal, H the horizontal tension.
H is measured from the pin forces: each pin carries half the weight vertically, so
H = sqrt(|F_pin|^2 - (N m g / 2)^2), averaged over both pins and the last ``average_time_s``.
Measured: the largest |theta_i - theta_i(H)| (rad), against 1e-3 rad; and the largest joint
stretch (joint opening / link length, the end pins included), against 0.5 %. The H that closes
the span exactly (solved from sum l cos theta_i = span) is reported as ``H_exact_N``.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dem.chain import ChainDef, end_points, joint_gaps
from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.world import World
from plaiting.errors import InputError
from plaiting.scenario import ScenarioDef
from plaiting.validation.common import params, result, solver_def

CASE = "hanging_chain"
SECTION = "hanging_chain"  # its free-form scenario section, checked by common.params
ORDER = 2  # place in the list of `jbox validate`
TOLERANCE_RAD = 1e-3   # largest link-angle error (docs/physics.md §2)
STRETCH_TOLERANCE = 5e-3  # largest joint opening / link length (docs/physics.md §2)
G = STANDARD_GRAVITY_M_PER_S2

DEFAULTS = {
    "links": 20,                # N
    "span_m": 0.15,             # distance between the pins
    "length_m": 0.2,            # chain length (link = length / N)
    "thickness_m": 0.004,       # capsule diameter (no contacts in this scene)
    "linear_density_kg_per_m": 0.33,
    "settle_time_s": 5.0,       # simulated settling time (2 s leaves 4e-4 rad of sway)
    "average_time_s": 0.2,      # pin forces and angles averaged over the last part
    "damping": 0.01,            # velocity kept per second while settling
}


def link_angles(n: int, weight_per_link_N: float, h_N: float) -> np.ndarray:
    """Exact angles (n,) of the links of a hanging pinned chain with horizontal tension H."""
    i = np.arange(1, n + 1, dtype=float)
    return np.arctan(weight_per_link_N / h_N * (i - (n + 1) / 2.0))


def exact_h(n: int, weight_per_link_N: float, link_m: float, span_m: float) -> float:
    """H that makes the links span ``span_m`` (bisection on sum l cos theta_i = span)."""
    if span_m >= n * link_m:
        raise ValueError("span must be shorter than the chain")

    def span(h):
        return float(np.sum(link_m * np.cos(link_angles(n, weight_per_link_N, h))))

    lo, hi = 1e-12, 1.0
    while span(hi) < span_m:
        hi *= 2.0
    for _ in range(200):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if span(mid) < span_m else (lo, mid)
    return math.sqrt(lo * hi)


def _arc_joints(n: int, link_m: float, span_m: float) -> np.ndarray:
    """Join points (n+1, 2) of n equal chords of a circular arc hanging below two pins."""
    def chord(rho):  # span of n chords of length link_m on a circle of radius rho
        half = n * math.asin(min(link_m / (2 * rho), 1.0))
        return 2 * rho * math.sin(half)

    lo, hi = link_m / 2 + 1e-12, 1e6
    for _ in range(200):  # span grows with rho for a given total length
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if chord(mid) < span_m else (lo, mid)
    rho = 0.5 * (lo + hi)
    d = 2 * math.asin(link_m / (2 * rho))
    a = -math.pi / 2 - 0.5 * n * d + np.arange(n + 1) * d
    cy = rho * math.cos(0.5 * n * d)  # centre above the pins
    return np.stack([rho * np.cos(a), cy + rho * np.sin(a)], axis=1)


def run(scn: ScenarioDef, where: str = "hanging_chain") -> dict:
    p = params(scn, "hanging_chain", DEFAULTS, where)
    n, span, length = p["links"], p["span_m"], p["length_m"]
    if n < 2 or span <= 0 or span >= length:
        raise InputError(f"invalid hanging_chain: links {n}, span_m {span}, length_m {length}",
                         where, "use links >= 2 and 0 < span_m < length_m")
    ell = length / n
    chain = ChainDef(segment_length_m=ell, radius_m=0.5 * min(p["thickness_m"], ell),
                     linear_density_kg_per_m=p["linear_density_kg_per_m"],
                     bending_stiffness_N_m2=0.0)
    sd = solver_def(scn, p["thickness_m"])
    world = World(sd)
    world.space.damping = p["damping"]
    world.set_chain(chain)
    joints = _arc_joints(n, ell, span)
    for i in range(n):
        a, b = joints[i], joints[i + 1]
        c = 0.5 * (a + b)
        world.add_segment(i, (float(c[0]), float(c[1])),
                          math.atan2(b[1] - a[1], b[0] - a[0]), (0.0, 0.0))
        world.set_segment_group(i, 1, collide=False)  # nothing to touch
        if i > 0:
            world.join(i, 0.0)
    left = world.add_anchor((float(joints[0][0]), float(joints[0][1])))
    right = world.add_anchor((float(joints[-1][0]), float(joints[-1][1])))
    pin_l = world.pin_to_anchor(left, 0, (-0.5 * ell, 0.0))
    pin_r = world.pin_to_anchor(right, n - 1, (0.5 * ell, 0.0))

    n_steps = int(round(p["settle_time_s"] / sd.dt_s))
    n_avg = max(1, int(round(p["average_time_s"] / sd.dt_s)))
    forces, angles, stretch = [], [], 0.0
    t0 = time.perf_counter()
    for step in range(n_steps):
        world.step()
        if step >= n_steps - n_avg:
            forces.append((world.constraint_force_N(pin_l), world.constraint_force_N(pin_r)))
            s = world.snapshot()
            angles.append(s["angle_rad"])
            gaps = joint_gaps(s["seg_id"], s["position_m"], s["angle_rad"], ell)
            tail, head = end_points(s["position_m"], s["angle_rad"], ell)
            ends = [np.linalg.norm(tail[0] - joints[0]), np.linalg.norm(head[-1] - joints[-1])]
            stretch = max(stretch, float(np.max(np.concatenate([gaps, ends]))) / ell)
    wall = time.perf_counter() - t0

    w_link = chain.segment_mass_kg * G
    f_pin = float(np.mean(forces))
    h_meas = math.sqrt(max(f_pin**2 - (0.5 * n * w_link) ** 2, 1e-30))
    theta = np.mean(np.array(angles), axis=0)
    theta = (theta + math.pi) % (2 * math.pi) - math.pi
    expected = link_angles(n, w_link, h_meas)
    err = float(np.max(np.abs(theta - expected)))
    h_exact = exact_h(n, w_link, ell, span)
    angle_ok = err <= TOLERANCE_RAD
    stretch_ok = stretch <= STRETCH_TOLERANCE
    details = {
        "links": n, "span_m": span, "length_m": length, "link_mass_kg": chain.segment_mass_kg,
        "H_measured_N": h_meas, "H_exact_N": h_exact, "H_rel_error": h_meas / h_exact - 1.0,
        "max_joint_stretch": stretch, "stretch_tolerance": STRETCH_TOLERANCE,
        "stretch_passed": bool(stretch_ok), "angle_passed": bool(angle_ok),
        "end_angle_measured_rad": float(theta[-1]), "end_angle_expected_rad": float(expected[-1]),
        "max_speed_m_per_s": float(np.max(np.linalg.norm(s["velocity_m_per_s"], axis=1))),
        "steps": n_steps,
    }
    # measured/expected: the end link's angle; error: the worst link's angle error (rad)
    return result(CASE, float(theta[-1]), float(expected[-1]), error=err,
                  tolerance=TOLERANCE_RAD, wall_s=wall, scn=scn, relative=False,
                  details=details, passed=angle_ok and stretch_ok)
