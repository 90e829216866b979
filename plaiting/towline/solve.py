"""The steady tow line by shooting: flow rate, exit angle and span lengths from the nip conditions.

Unknowns (non-dimensional): the mass flow q, the departure angle of every span (the first is
the exit angle theta_j), the length of every span (their sum is the band length s_*) and, at
each intermediate nip, the tension the band leaves it with. Shooting: guess them, integrate
each span (:mod:`plaiting.towline.span`) from the exit, apply each support's jump
(:mod:`plaiting.towline.support`) and compare with the conditions: every span ends on the next
support (x, y), every nip grips the band at its own speed (rho = q / V; at the take-up nip this
is the end condition rho(s_*) = q / u_n). With no supports this is exactly the three-unknown
problem (q, theta_j, s_*) against the nip's position and density. The unknowns are improved
together by scipy's ``root`` (MINPACK hybrd, a Powell hybrid Newton method) from straight-chord
guesses; if that fails, gravity is brought in by continuation (gamma from 0, where the chord
guess is exact, to its value in steps).

A support is a point (its radius is small against the spans); the band's turn over it is the
difference of the span angles, and its declared ``wrap`` (cw/ccw) must agree with the sign of
that turn, else the band does not touch it (reported in ``contact``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import root

from plaiting.towline.line import LineDef
from plaiting.towline.material import Material, Scales, chord
from plaiting.towline.span import integrate_span
from plaiting.towline.support import effective_tension, jump_tau


@dataclass(frozen=True)
class Problem:
    """A compiled line, non-dimensional. points (n+2, 2): exit, supports, take-up nip (S0
    units); kinds, turn (+1 ccw, -1 cw), mu, v (nip surface speed / U0; NaN elsewhere) per
    support; tau_j the exit tension in m0 U0^2 units."""

    mat: Material
    scales: Scales
    points: np.ndarray
    names: tuple[str, ...]
    kinds: tuple[str, ...]
    turn: np.ndarray
    mu: np.ndarray
    v: np.ndarray
    tau_j: float
    rtol: float = 1e-9
    xtol: float = 1e-11
    gamma_factor: float = 1.0

    @property
    def n_supports(self) -> int:
        return len(self.kinds)

    @property
    def nips(self) -> list[int]:
        return [i for i, k in enumerate(self.kinds) if k == "nip"]

    @property
    def gamma(self) -> float:
        return self.scales.gamma * self.gamma_factor


def compile_line(line: LineDef, exit_tension_N: float | None = None,
                 offsets_m: dict[str, tuple[float, float]] | None = None,
                 rtol: float | None = None) -> Problem:
    """The line file as a Problem; ``exit_tension_N`` replaces [exit] tension_N and
    ``offsets_m`` moves named supports (for a vibrated guide)."""
    u0 = line.nip.speed_m_per_min / 60.0
    pts = [(line.exit.x_m, line.exit.y_m)]
    for s in line.support:
        dx, dy = (offsets_m or {}).get(s.name, (0.0, 0.0))
        pts.append((s.x_m + dx, s.y_m + dy))
    pts.append((line.nip.x_m, line.nip.y_m))
    pts = np.array(pts, dtype=float)
    s0 = float(np.hypot(*(pts[-1] - pts[0]))) or 1.0
    sc = Scales(line.band.mass_per_m_kg, line.band.modulus_N, u0, s0, line.gravity_m_per_s2)
    t_exit = line.exit.tension_N if exit_tension_N is None else exit_tension_N
    return Problem(
        mat=Material(exponent=line.band.modulus_exponent), scales=sc, points=pts / s0,
        names=tuple(s.name for s in line.support),
        kinds=tuple(s.kind for s in line.support),
        turn=np.array([1.0 if s.wrap == "ccw" else -1.0 for s in line.support]),
        mu=np.array([s.friction for s in line.support]),
        v=np.array([(s.speed_m_per_min / 60.0 / u0) if s.kind == "nip" else math.nan
                    for s in line.support]),
        tau_j=t_exit / sc.flux_N, rtol=line.solver.rtol if rtol is None else rtol,
        xtol=line.solver.xtol)


def _unpack(pb: Problem, z: np.ndarray):
    n = pb.n_supports
    q = z[0]
    angles = z[1:n + 2]
    lengths = z[n + 2:2 * n + 3]
    nip_tau = z[2 * n + 3:]
    return q, angles, lengths, nip_tau


def initial_guess(pb: Problem) -> np.ndarray:
    """Straight chords, no sag: exact when gamma = 0 (the band then runs straight)."""
    n = pb.n_supports
    lengths, angles = [], []
    for k in range(n + 1):
        ln, ang = chord(pb.points[k], pb.points[k + 1])
        if k > 0:  # unwrap so that the turn has the declared sign
            d = ang - angles[-1]
            d = (d + math.pi) % (2 * math.pi) - math.pi
            if d * pb.turn[k - 1] < 0:
                d += 2 * math.pi * pb.turn[k - 1]
            ang = angles[-1] + d
        lengths.append(ln)
        angles.append(ang)
    rho_j = pb.mat.rho_of_T(pb.tau_j / pb.scales.lam)
    return np.concatenate([[rho_j], angles, lengths, [pb.tau_j] * len(pb.nips)])


@dataclass
class Walk:
    """One pass along the line for a given unknown vector (what the residual and the
    solution share)."""

    ok: bool = True
    why: str = ""
    spans: list = field(default_factory=list)        # SpanResult per span
    tau_in: list = field(default_factory=list)       # tension arriving at each support
    tau_out: list = field(default_factory=list)      # tension leaving each support
    wraps: list = field(default_factory=list)        # signed turn at each support (rad)
    residual: np.ndarray | None = None


def walk(pb: Problem, z: np.ndarray, dense: bool = False) -> Walk:
    """Integrate span by span from the exit, applying the jumps; fill the residual."""
    q, angles, lengths, nip_tau = _unpack(pb, z)
    lam, gam, mat = pb.scales.lam, pb.gamma, pb.mat
    w = Walk()
    res = []
    tau = pb.tau_j
    x, y = pb.points[0]
    nip_i = 0
    if not q > 0:
        w.ok, w.why = False, "flow rate not positive"
        w.residual = np.full(len(z), 1e3)
        return w
    for k in range(pb.n_supports + 1):
        sp = integrate_span(mat, lam, gam, q, tau, angles[k], x, y, lengths[k],
                            rtol=pb.rtol, atol=pb.rtol * 1e-3, dense=dense)
        w.spans.append(sp)
        if not sp.ok:
            w.ok, w.why = False, f"span {k}: {sp.why}"
            w.residual = np.full(len(z), 1e3)
            return w
        tau_end, th_end, x, y = sp.state[:4]
        res += [x - pb.points[k + 1][0], y - pb.points[k + 1][1]]
        rho_end = mat.rho_of_T(tau_end / lam)
        if k == pb.n_supports:
            res.append(q - rho_end)  # take-up nip: rho(s_*) = q / u_n, u_n = 1
            break
        turn = angles[k + 1] - th_end
        w.tau_in.append(tau_end)
        w.wraps.append(turn)
        phi = turn * pb.turn[k]  # angle wrapped (signed: negative = no contact)
        kind = pb.kinds[k]
        if kind == "guide":
            tau = jump_tau(mat, lam, q, tau_end, phi, pb.mu[k], 1.0, rtol=pb.rtol * 0.1)
        elif kind == "roller":
            tau = tau_end  # zero torque: V = u, no slip, no jump
        else:
            res.append(q - rho_end * pb.v[k])  # the nip grips: u = V
            tau = nip_tau[nip_i]
            nip_i += 1
        w.tau_out.append(tau)
    w.residual = np.array(res)
    return w


@dataclass(frozen=True)
class Solution:
    """A solved line. z the unknowns; walk with dense span paths; success, message, nfev,
    wall_s; contact (per support: the band turns the declared way and presses on it)."""

    pb: Problem
    z: np.ndarray
    success: bool
    message: str
    nfev: int
    wall_s: float
    walk: Walk
    contact: tuple[bool, ...]


def solve(pb: Problem, guess: np.ndarray | None = None, continuation: bool = True) -> Solution:
    """Solve the steady line; ``guess`` a previous solution's z (continuation)."""
    t0 = time.perf_counter()
    z0 = initial_guess(pb) if guess is None else np.asarray(guess, dtype=float)
    nfev = 0

    def attempt(p, z):
        nonlocal nfev
        r = root(lambda zz: walk(p, zz).residual, z, method="hybr",
                 options={"xtol": p.xtol, "maxfev": 400 * (len(z) + 1)})
        nfev += int(r.nfev)
        ok = bool(r.success) and float(np.max(np.abs(r.fun))) < 1e-7
        return ok, r

    ok, r = attempt(pb, z0)
    if not ok and continuation:
        z = initial_guess(pb) if guess is None else z0
        for frac in (0.0, 0.1, 0.25, 0.5, 0.75, 1.0):
            from dataclasses import replace

            ok, r = attempt(replace(pb, gamma_factor=frac), z)
            if not ok:
                break
            z = r.x
    w = walk(pb, r.x, dense=True)
    contact = []
    for k in range(pb.n_supports):
        if k >= len(w.wraps):
            contact.append(False)
            continue
        turned_right_way = w.wraps[k] * pb.turn[k] > 0
        presses = effective_tension(pb.mat, pb.scales.lam, r.x[0], w.tau_in[k]) > 0
        contact.append(bool(turned_right_way and presses))
    msg = "converged" if ok else f"not converged: {r.message}"
    if ok and not w.ok:
        ok, msg = False, w.why
    return Solution(pb, r.x, ok, msg, nfev, time.perf_counter() - t0, w, tuple(contact))


def summary(sol: Solution) -> dict:
    """Dimensional figures of a solution (SI): flow, exit angle, band length, tensions at the
    exit, at each support and at the take-up nip, stretch at the nip, stored length."""
    pb, w = sol.pb, sol.walk
    sc = pb.scales
    q, angles, lengths, _ = _unpack(pb, sol.z)
    fl = sc.flux_N
    tau_n = w.spans[-1].state[0] if w.spans else math.nan
    rho_n = pb.mat.rho_of_T(tau_n / sc.lam)
    mass = sum(sp.state[4] for sp in w.spans) * sc.s0_m
    t_transit = sum(sp.state[5] for sp in w.spans) * sc.s0_m / sc.u0_m_per_s
    sup = []
    for k in range(pb.n_supports):
        if k < len(w.tau_in):
            sup.append({"name": pb.names[k], "kind": pb.kinds[k],
                        "tension_in_N": float(w.tau_in[k] * fl),
                        "tension_out_N": float(w.tau_out[k] * fl),
                        "wrap_deg": float(abs(math.degrees(w.wraps[k]))),
                        "contact": sol.contact[k]})
    return {
        "converged": sol.success, "message": sol.message, "nfev": sol.nfev,
        "wall_s": sol.wall_s,
        "flow_kg_per_s": float(q * sc.m0_kg_per_m * sc.u0_m_per_s),
        "exit_speed_m_per_s": float(q / pb.mat.rho_of_T(pb.tau_j / sc.lam) * sc.u0_m_per_s),
        "exit_angle_deg": float(math.degrees(angles[0])),
        "band_length_m": float(np.sum(lengths) * sc.s0_m),
        "exit_tension_N": float(pb.tau_j * fl),
        "nip_tension_N": float(tau_n * fl),
        "nip_stretch": float(1.0 / rho_n - 1.0),
        "nip_angle_deg": float(math.degrees(w.spans[-1].state[1])) if w.spans else None,
        "stored_unstretched_m": float(mass),
        "transit_time_s": float(t_transit),
        "supports": sup,
        "lambda": sc.lam, "gamma": sc.gamma,
    }


def path_xy(sol: Solution) -> np.ndarray:
    """(k, 3) samples of the band along the line: x (m), y (m), tension (N)."""
    sc = sol.pb.scales
    rows = [np.stack([sp.path[2] * sc.s0_m, sp.path[3] * sc.s0_m, sp.path[0] * sc.flux_N],
                     axis=1) for sp in sol.walk.spans if sp.path is not None]
    return np.concatenate(rows) if rows else np.zeros((0, 3))
