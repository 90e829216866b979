"""A free span of the steady tow line: the band between two supports.

The steady equations for density and tangent angle between supports (from the tangential and
normal momentum balances; docs/towline.md, "Between supports") are

    d rho / ds   = gamma rho^3 sin(theta) / (q^2 - lambda E(rho))
    d theta / ds = -gamma rho^2 cos(theta) / (q^2 - lambda rho T(rho))

with q = rho u the (constant) mass flow. They are integrated here with ``tau = lambda T(rho)``
(the tension in units of m0 U0^2) in place of rho: d tau / ds = lambda T'(rho) d rho / ds with
T' = -E / rho^2 gives

    d tau / ds   = gamma rho sin(theta) lambda E / (lambda E - q^2)
    d theta / ds = gamma rho^2 cos(theta) / (rho tau - q^2)

and rho follows from tau by inverting T. The two forms are the same equations; tau keeps a
very stiff band (lambda -> infinity, rho -> 1) well conditioned, where rho itself changes only
in its ninth digit. Position by x' = cos(theta), y' = sin(theta); the span also
integrates its mass (the unstretched length it stores) and the transit time of a material
point (integral of ds / u = rho ds / q).

The denominators vanish where the band's tension equals its momentum flux (rho tau = q^2: a
string at its own wave speed, whose shape is then undetermined) or where the flow speed reaches
the longitudinal wave speed (q^2 = lambda E); :func:`integrate_span` stops there and says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from plaiting.towline.material import Material


@dataclass(frozen=True)
class SpanResult:
    """End state of one span. ``ok`` false when the span hit a singular point (``why``).

    state: (tau, theta, x, y, mass, time) at the end; ``path`` (6, k) the dense samples when
    asked for.
    """

    ok: bool
    state: np.ndarray
    path: np.ndarray | None
    why: str = ""


def span_rhs(mat: Material, lam: float, gamma: float, q: float):
    """The right-hand side f(s, y) for y = (tau, theta, x, y, mass, time)."""
    q2 = q * q

    def rhs(_s, y):
        tau, th = y[0], y[1]
        rho = mat.rho_of_T(tau / lam)
        le = lam * float(mat.E(rho))
        s, c = math.sin(th), math.cos(th)
        return [gamma * rho * s * le / (le - q2),
                gamma * rho * rho * c / (rho * tau - q2),
                c, s, rho, rho / q]

    return rhs


def integrate_span(mat: Material, lam: float, gamma: float, q: float, tau0: float,
                   theta0: float, x0: float, y0: float, length: float, *, rtol: float = 1e-9,
                   atol: float = 1e-12, dense: bool = False) -> SpanResult:
    """Integrate one span of (non-dimensional) ``length`` from its start state.

    tau0 the tension at the start (m0 U0^2 units), theta0 the departure angle (rad), x0, y0 the
    start point (S0 units). Returns the end state; stops early (ok False) where the tension
    drops to the momentum flux, and refuses a negative length.
    """
    y_start = np.array([tau0, theta0, x0, y0, 0.0, 0.0])
    if not length > 0:
        return SpanResult(False, y_start, None, f"span length {length:.3g} not positive")
    rho0 = mat.rho_of_T(tau0 / lam)
    if rho0 * tau0 - q * q <= 0:
        return SpanResult(False, y_start, None, "tension at or below the momentum flux")

    def slack(_s, y):
        rho = mat.rho_of_T(y[0] / lam)
        return rho * y[0] - q * q - 1e-9 * max(1.0, q * q)

    slack.terminal = True
    n_out = 101 if dense else None
    sol = solve_ivp(span_rhs(mat, lam, gamma, q), (0.0, length), y_start, method="DOP853",
                    rtol=rtol, atol=atol, events=slack,
                    t_eval=np.linspace(0.0, length, n_out) if dense else None)
    if sol.status == 1:
        return SpanResult(False, sol.y[:, -1], sol.y if dense else None,
                          "tension fell to the momentum flux inside the span (slack band)")
    if not sol.success:
        return SpanResult(False, y_start, None, f"integration failed: {sol.message}")
    return SpanResult(True, sol.y[:, -1], sol.y if dense else None)
