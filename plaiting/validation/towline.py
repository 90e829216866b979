"""The steady tow line against closed forms: capstan, catenary, shooting from many guesses.

No DEM here: the case checks the tow-line solver (:mod:`plaiting.towline`) at the ODE
tolerance ``rtol`` of its ``[towline]`` section (the ladder varies it). Checks, each with its
tolerance:

The result row: measured / expected are the capstan ratio and e^(mu theta); ``error`` is the
worst check's error divided by its own tolerance (so ``tolerance`` is 1), named in
``details.worst_check``.

1. Capstan: a band pulled slowly (0.06 m/min) over one
   guide, no gravity, nearly inextensible (E0 = 1e9 N): nip tension / exit tension against
   e^(mu theta), relative, tolerance 1e-6. The whole solver runs (shooting for q, angles,
   lengths), the jump is the wrap equation with the factor rho (docs/towline.md, "Over a
   support") integrated by solve_ivp. The printed form (without rho) is run on an extensible
   band (5 % stretch) for comparison: its error is reported, not passed or failed.
2. Jump integrator: the wrap equation integrated in rho against the closed form of its invariant
   (F = lambda T - q^2 / rho grows as e^(mu phi)) on a fast, extensible band with a
   stiffening modulus E = rho^-2; relative, tolerance 1e-7.
3. Catenary: no supports, E0 = 1e9 N, slow, gravity on: the exit angle, band length and nip
   tension against the catenary through the same two points with the same exit tension
   (40 N; solved independently for its parameter and vertex), relative, tolerance 1e-6.
4. Shooting from several guesses: the shipped plant-schematic line (the package's copy,
   ``scenes/towline_line.toml``) from the chord guess and six
   perturbed ones (flow x0.7 / x1.3, every angle +-0.15 rad, every length x0.9 / x1.15), with
   no continuation: all must converge to the same solution (nip tension spread relative
   1e-8).
"""

from __future__ import annotations

import math
import time
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.optimize import fsolve

from plaiting.scenario import ScenarioDef
from plaiting.towline.line import validate_line
from plaiting.towline.material import Material
from plaiting.towline.solve import compile_line, initial_guess, solve, summary
from plaiting.towline.support import effective_tension, jump_rho
from plaiting.validation.common import params, result

CASE = "towline"
SECTION = "towline"
ORDER = 8  # place in the list of `jbox validate`
TOL_CAPSTAN = 1e-6
TOL_JUMP = 1e-7
TOL_CATENARY = 1e-6
TOL_SHOOTING = 1e-8

DEFAULTS = {
    "friction": 0.3,       # guide mu
    "wrap_deg": 150.0,     # turn over the guide
    "rtol": 1e-9,          # solve_ivp relative tolerance (the ladder's rung)
}
FIGURE1 = Path(str(resources.files("plaiting.validation") / "scenes" / "towline_line.toml"))


def _line(supports, nip, *, e0=1e9, g=0.0, speed=0.06, tension=10.0, rtol=1e-9):
    return validate_line({
        "gravity_m_per_s2": g,
        "band": {"mass_per_m_kg": 0.33, "modulus_N": e0},
        "exit": {"x_m": 0.0, "y_m": 0.0, "tension_N": tension},
        "support": supports, "nip": {"x_m": nip[0], "y_m": nip[1], "speed_m_per_min": speed},
        "solver": {"rtol": rtol},
    }, "towline validation")


def capstan_check(mu: float, wrap_deg: float, rtol: float) -> dict:
    th = math.radians(wrap_deg)
    guide = {"name": "G", "kind": "guide", "x_m": 1.0, "y_m": 0.0, "wrap": "ccw",
             "friction": mu}
    nip = (1.0 + math.cos(th), math.sin(th))
    sol = solve(compile_line(_line([guide], nip, rtol=rtol)))
    s = summary(sol)
    ratio = s["nip_tension_N"] / s["exit_tension_N"]
    want = math.exp(mu * th)
    # the printed form of the wrap equation on an extensible band: 10 N on E0 = 200 N is 5 % stretch
    mat = Material()
    lam = 200.0 / (0.33 * (0.06 / 60) ** 2)
    rho_in = mat.rho_of_T(10.0 / 200.0)
    q = rho_in * 1e-6  # slow
    ratios = {}
    for printed in (False, True):
        rho_out = jump_rho(mat, lam, q, rho_in, th, mu, 1.0, printed=printed, rtol=1e-11)
        ratios[printed] = float(mat.T(rho_out) / mat.T(rho_in))
    return {"measured": ratio, "expected": want, "error": abs(ratio / want - 1),
            "converged": sol.success, "wrap_deg_solved": s["supports"][0]["wrap_deg"],
            "extensible_ratio_with_rho": ratios[False],
            "extensible_ratio_printed_form": ratios[True],
            "printed_form_error": abs(ratios[True] / want - 1),
            "with_rho_error": abs(ratios[False] / want - 1)}


def jump_check(mu: float, wrap_deg: float, rtol: float) -> dict:
    th = math.radians(wrap_deg)
    mat = Material(exponent=2.0)
    lam, q = 50.0, 1.0
    rho_in = mat.rho_of_T(0.1)  # tau = 5 q^2: fast, stretched
    rho_out = jump_rho(mat, lam, q, rho_in, th, mu, 1.0, rtol=rtol)
    f_in = effective_tension(mat, lam, q, lam * float(mat.T(rho_in)))
    f_out = effective_tension(mat, lam, q, lam * float(mat.T(rho_out)))
    return {"measured": f_out / f_in, "expected": math.exp(mu * th),
            "error": abs(f_out / f_in / math.exp(mu * th) - 1)}


def catenary_check(rtol: float) -> dict:
    m, g, tj = 0.33, 9.81, 40.0  # 20 N cannot hold a 10 m span: no catenary exists
    xn, yn = 10.0, 2.0
    sol = solve(compile_line(_line([], (xn, yn), g=g, tension=tj, rtol=rtol)))
    s = summary(sol)

    def eqs(p):  # catenary y = A cosh((x - x0)/A) + c through (0, 0) and (xn, yn)
        a, x0 = p
        return [a * (math.cosh((xn - x0) / a) - math.cosh(-x0 / a)) - yn,
                m * g * a * math.cosh(-x0 / a) - tj]

    a, x0 = fsolve(eqs, [tj / (m * g), xn / 2], xtol=1e-14)
    length = a * (math.sinh((xn - x0) / a) - math.sinh(-x0 / a))
    t_nip = m * g * a * math.cosh((xn - x0) / a)
    angle = math.degrees(math.atan(math.sinh(-x0 / a)))
    errs = {"band_length": abs(s["band_length_m"] / length - 1),
            "nip_tension": abs(s["nip_tension_N"] / t_nip - 1),
            "exit_angle": abs(s["exit_angle_deg"] / angle - 1)}
    return {"error": max(errs.values()), "errors": errs, "converged": sol.success,
            "catenary_parameter_m": a, "band_length_m": s["band_length_m"],
            "catenary_length_m": length, "nip_tension_N": s["nip_tension_N"],
            "catenary_nip_tension_N": t_nip}


def shooting_check(rtol: float) -> dict:
    from plaiting.towline.line import load_line

    line = load_line(FIGURE1)
    pb = compile_line(line, rtol=rtol)
    z0 = initial_guess(pb)
    n = pb.n_supports
    guesses = [z0]
    for fq, da, fl in ((0.7, 0, 1), (1.3, 0, 1), (1, 0.15, 1), (1, -0.15, 1), (1, 0, 0.9),
                       (1, 0, 1.15)):
        z = z0.copy()
        z[0] *= fq
        z[1:n + 2] += da
        z[n + 2:2 * n + 3] *= fl
        guesses.append(z)
    tens, conv, nfev = [], [], []
    for z in guesses:
        sol = solve(pb, z, continuation=False)
        conv.append(sol.success)
        nfev.append(sol.nfev)
        tens.append(summary(sol)["nip_tension_N"])
    tens = np.array(tens)
    spread = float((tens.max() - tens.min()) / np.median(tens))
    return {"error": spread if all(conv) else math.inf, "converged": conv,
            "nip_tension_N": tens.tolist(), "evaluations": nfev}


def run(scn: ScenarioDef, where: str = "") -> dict:
    p = params(scn, SECTION, DEFAULTS, where)
    t0 = time.perf_counter()
    cap = capstan_check(p["friction"], p["wrap_deg"], p["rtol"])
    jmp = jump_check(p["friction"], p["wrap_deg"], p["rtol"])
    cat = catenary_check(p["rtol"])
    sht = shooting_check(p["rtol"])
    wall = time.perf_counter() - t0
    checks = {
        "capstan": (cap, TOL_CAPSTAN), "jump_closed_form": (jmp, TOL_JUMP),
        "catenary": (cat, TOL_CATENARY), "shooting_guesses": (sht, TOL_SHOOTING),
    }
    details = {}
    for k, (c, tol) in checks.items():
        details[k] = dict(c, tolerance=tol, passed=bool(c["error"] <= tol))
    details["rtol"] = p["rtol"]
    worst = max(c["error"] / tol for c, tol in checks.values())
    details["worst_check"] = max(checks, key=lambda k: checks[k][0]["error"] / checks[k][1])
    # the row's error: the worst check in units of its own tolerance (passes at <= 1)
    return result(CASE, cap["measured"], cap["expected"], error=worst, tolerance=1.0,
                  wall_s=wall, scn=scn, relative=True, details=details)
