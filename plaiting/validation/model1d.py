"""The 1D model against its closed-form limits (``jbox validate model1d``).

On the scenario's box (scenes/model1d.toml: the default box), each limit is
solved with the model's own integrator and compared with its closed form:

- hydrostatic: mu_w = 0, constant density: p = rho g (depth below the inlet column's top)
  everywhere, and the outlet bed rises to the inlet column's level (communicating vessels);
- Janssen: constant density, inlet 10 lambda_J tall: p = rho g lambda (1 - exp(-z / lambda));
- capstan: the bend alone, gravity off, all its load on the outer wall: p_exit / p_entry =
  exp(-mu_w pi);
- mass: stored mass from the ODE against the profile's integral of rho w c ds, and the
  residence time against a tracer's transit time, integral of ds / u.

Measured: the largest relative error of these; expected 0; tolerance 1e-6 for the closed
forms and 1e-3 for the profile integrals (trapezoid on 2 001 points), checked separately.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from plaiting.model1d.density import DensityLaw
from plaiting.model1d.params import params_from_scenario
from plaiting.model1d.solve import integrate, janssen_inlet_Pa, push, steady
from plaiting.scenario import ScenarioDef
from plaiting.validation.common import result

CASE = "model1d"
SECTION = None  # a J-box scene: no section of its own
ORDER = 7  # place in the list of `jbox validate`
TOLERANCE = 1e-6
PROFILE_TOLERANCE = 1e-3
G = STANDARD_GRAVITY_M_PER_S2


def _rel(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def checks(scn: ScenarioDef, where: str) -> dict[str, float]:
    """Relative error of each limit (see the module docstring)."""
    base = params_from_scenario(scn, where)
    rho = base.density.rho_loose_kg_per_m3
    const = DensityLaw("constant", rho, rho, 1.0)
    out = {}
    # hydrostatic
    prm = base.with_(wall_friction=0.0, density=const, outlet_height_m=base.inlet_height_m)
    st = steady(prm)
    h, R = prm.inlet_height_m, prm.centre_radius_m
    s = st.s_m
    y = np.where(s <= h, h - s, 0.0)
    bend = (s > h) & (s < h + math.pi * R)
    y[bend] = -R * np.sin((s[bend] - h) / R)
    up = s >= h + math.pi * R
    y[up] = s[up] - h - math.pi * R
    want = rho * G * (prm.inlet_fill_m - y)
    out["hydrostatic_p"] = float(np.max(np.abs(st.p_Pa - want)) / np.max(want))
    out["communicating_vessels"] = _rel(st.push.max_outlet_bed_m, prm.inlet_fill_m)
    # Janssen
    mu = max(base.wall_friction, 0.1)
    lam = base.width_m / (2 * mu * base.K)
    prm = base.with_(wall_friction=mu, density=const, inlet_height_m=10 * lam,
                     inlet_fill_m=10 * lam)
    ps = push(prm)
    zs = np.linspace(0.05, 10, 12) * lam
    out["janssen"] = max(_rel(ps.p(z)[0], janssen_inlet_Pa(prm, z)) for z in zs)
    # capstan
    prm = base.with_(gravity_m_per_s2=0.0, K_inner=0.0)
    _, p = integrate(prm, prm.inlet_height_m, prm.inlet_height_m + prm.bend_length_m, 1000.0)
    out["capstan"] = _rel(p[-1] / 1000.0, math.exp(-prm.wall_friction * math.pi))
    # mass
    st = steady(base, n=2001)
    area = base.width_m * base.depth_m
    out["mass_profile"] = _rel(st.stored_mass_kg, np.trapezoid(st.rho_kg_per_m3 * area, st.s_m))
    if st.residence_time_s is not None:
        out["transit_time"] = _rel(st.residence_time_s,
                                   np.trapezoid(1.0 / st.plug_speed_m_per_s, st.s_m))
    return out


def run(scn: ScenarioDef, where: str = "model1d") -> dict:
    t0 = time.perf_counter()
    errs = checks(scn, where)
    wall = time.perf_counter() - t0
    closed = {k: v for k, v in errs.items() if k not in ("mass_profile", "transit_time")}
    profile = {k: v for k, v in errs.items() if k in ("mass_profile", "transit_time")}
    worst = max(closed.values())
    ok = worst <= TOLERANCE and all(v <= PROFILE_TOLERANCE for v in profile.values())
    details = {"errors": errs, "tolerance_closed_forms": TOLERANCE,
               "tolerance_profile_integrals": PROFILE_TOLERANCE}
    return result(CASE, worst, 0.0, error=worst, tolerance=TOLERANCE, wall_s=wall, scn=scn,
                  relative=True, details=details, passed=ok)
