"""Across a small-radius support: the jump in density over the wrap angle.

On a cylinder of radius a (non-dimensional, a << span) turning at surface speed V, the band's
normal reaction per unit mass is N = (lambda rho T - rho^2 u^2) / (a rho^2) +- gamma cos(theta),
and the tangential balance carries the friction -mu sgn(u - V) N (docs/towline.md, "Over a
support"). With theta the independent variable, d/ds = -+ (1/a) d/dtheta, and a -> 0
(gravity and inertia along the short wrap drop out against the 1/a terms):

    d rho / d theta = +- mu sgn(u - V) rho (q^2 - lambda rho T) / (q^2 - lambda E)     (*)

The factor rho is the one the printed form of the equation lacks. It matters: (*) says that
F = lambda T - q^2 / rho (tension less momentum flux, in m0 U0^2 units) obeys exactly

    dF / dphi = mu sgn(u - V) F,    phi = |theta - theta_in| the angle wrapped so far,

the capstan law for the effective tension, which in the slow limit (q -> 0) is the
Euler-Eytelwein law T_out / T_in = e^(mu phi). Without rho the slow limit would be
dT/dphi = mu T / rho, not the capstan law. ``eq39_rhs(printed=True)`` keeps the printed form
so that the validation can show the difference.

The kinds of support differ only in V:
- guide (fixed): V = 0, the band slides forward over it, F grows by e^(mu phi) downstream.
- roller (free, no bearing torque): the torque is a mu times the wrap integral of
  sgn(u - V) F, positive for V < u_in and negative for V > u_in (u is monotonic along a
  slipping wrap, away from V), so the V that gives zero torque is V = u_in: the band sticks,
  there is no friction and no jump; the roller only turns the band.
- nip (driven at V): it grips the band, so u = V at the nip line, rho = q / V there; the
  band leaving the nip may slip over the rest of the wrap (the belt-drive creep arc), so the
  density downstream is free within the capstan bounds F_grip e^(-+ mu phi) (wider: the nip
  slips outright). See :mod:`plaiting.towline.solve`.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from plaiting.towline.material import Material

KINDS = ("guide", "roller", "nip")


def eq39_rhs(mat: Material, lam: float, q: float, mu: float, slip: float,
             printed: bool = False):
    """d rho / d phi of (*) along the wrap (phi the angle wrapped, >= 0); ``slip`` is
    sgn(u - V) (+1 on a guide). ``printed`` drops the factor rho (the printed form)."""
    q2 = q * q

    def rhs(_phi, y):
        rho = y[0]
        lt = lam * float(mat.T(rho))
        le = lam * float(mat.E(rho))
        factor = 1.0 if printed else rho
        return [-mu * slip * factor * (q2 - rho * lt) / (q2 - le)]

    return rhs


def jump_rho(mat: Material, lam: float, q: float, rho_in: float, wrap_rad: float, mu: float,
             slip: float = 1.0, printed: bool = False, rtol: float = 1e-10) -> float:
    """Density after wrapping ``wrap_rad`` (>= 0) by integrating (*) in rho (solve_ivp)."""
    if wrap_rad == 0 or slip == 0 or mu == 0:
        return rho_in
    sol = solve_ivp(eq39_rhs(mat, lam, q, mu, slip, printed), (0.0, wrap_rad), [rho_in],
                    method="DOP853", rtol=rtol, atol=1e-14)
    return float(sol.y[0, -1])


def jump_tau(mat: Material, lam: float, q: float, tau_in: float, wrap_rad: float, mu: float,
             slip: float = 1.0, rtol: float = 1e-10) -> float:
    """Tension tau = lambda T after the wrap: (*) integrated with tau as the variable.

    d tau / d phi = lambda T'(rho) d rho / d phi = mu slip (lambda E / (lambda E - q^2))
    (tau - q^2 / rho): the same equation, well conditioned for a stiff band (the solver uses
    this one)."""
    if wrap_rad == 0 or slip == 0 or mu == 0:
        return tau_in
    q2 = q * q

    def rhs(_phi, y):
        rho = mat.rho_of_T(y[0] / lam)
        le = lam * float(mat.E(rho))
        return [mu * slip * le / (le - q2) * (y[0] - q2 / rho)]

    sol = solve_ivp(rhs, (0.0, wrap_rad), [tau_in], method="DOP853", rtol=rtol, atol=1e-14)
    return float(sol.y[0, -1])


def effective_tension(mat: Material, lam: float, q: float, tau: float) -> float:
    """F = tau - q^2 / rho: tension less momentum flux (m0 U0^2 units); the normal reaction
    on a support is F / a, so F <= 0 means the band does not press on it."""
    return tau - q * q / mat.rho_of_T(tau / lam)


def jump_tau_closed(mat: Material, lam: float, q: float, tau_in: float, wrap_rad: float,
                    mu: float, slip: float = 1.0) -> float:
    """The same jump from the closed form F_out = F_in e^(mu slip phi) (for checks)."""
    from scipy.optimize import brentq

    f_out = effective_tension(mat, lam, q, tau_in) * math.exp(mu * slip * wrap_rad)
    g = lambda t: effective_tension(mat, lam, q, t) - f_out  # noqa: E731
    hi = max(tau_in, f_out + q * q) * 2 + 1.0
    lo = q * q * 0.5
    return brentq(g, lo, hi, xtol=1e-14 * hi, rtol=1e-15)


def roller_torque_sign(mat: Material, lam: float, q: float, tau_in: float, surface_v: float,
                       wrap_rad: float, mu: float) -> float:
    """Sign-and-size of the torque a free roller at surface speed V would feel: a mu times
    the wrap integral of sgn(u - V) F (non-dimensional, a = 1). Zero only at V = u_in."""
    u_in = q / mat.rho_of_T(tau_in / lam)
    slip = float(np.sign(u_in - surface_v))
    if slip == 0:
        return 0.0
    phis = np.linspace(0.0, wrap_rad, 33)
    f = [effective_tension(mat, lam, q, jump_tau(mat, lam, q, tau_in, p, mu, slip))
         for p in phis]
    return float(mu * slip * np.trapezoid(f, phis))


def roller_speed(mat: Material, lam: float, q: float, tau_in: float) -> float:
    """Surface speed of a free roller: V = u_in (zero torque, see the module docstring)."""
    return q / mat.rho_of_T(tau_in / lam)
