"""The tow band as a 1D elastic line: modulus E(rho), tension T(rho), scales.

Non-dimensional variables (docs/towline.md, "Variables and the band's law"): density
rho = m / m0 (m the mass per metre, m0 the unstretched mass per metre), speed u / U0 (U0 the
take-up nip speed), arc length s / S0 (S0 the straight distance from the J-box exit to the
take-up nip), tension T / E0 (E0 the force that would stretch the band by 100 % at the
unstretched modulus). Then

    lambda = E0 / (m0 U0^2),   gamma = g S0 / U0^2,

``lambda T`` is the tension in units of the momentum flux m0 U0^2, and the constitutive law is

    T(rho) = integral from rho to 1 of E(xi) / xi^2 d xi           (tension from density)

so T(1) = 0 (unstretched), dT/drho = -E(rho)/rho^2 < 0 (a stretched band is lighter per metre).
A band stretched by strain e has rho = 1 / (1 + e).

E(rho) is general: :class:`Material` takes any positive callable and computes T by quadrature
(scipy ``quad``) on a grid, then interpolates; the power-law family E = rho^(-n) has the closed
form T = (rho^(-n-1) - 1) / (n + 1) (n = 0: Hooke's law in strain, T = e) and is used directly.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import quad
from scipy.interpolate import CubicSpline
from scipy.optimize import brentq

from dem.constants import STANDARD_GRAVITY_M_PER_S2

G_M_PER_S2 = STANDARD_GRAVITY_M_PER_S2


@dataclass(frozen=True)
class Scales:
    """Dimensional scales (SI) and the two groups of the steady equations.

    m0_kg_per_m: unstretched mass per metre; e0_N: modulus scale (force per unit strain at
    rho = 1); u0_m_per_s: take-up nip speed; s0_m: length scale; g_m_per_s2: gravity.
    """

    m0_kg_per_m: float
    e0_N: float
    u0_m_per_s: float
    s0_m: float
    g_m_per_s2: float = G_M_PER_S2

    @property
    def lam(self) -> float:
        """lambda = E0 / (m0 U0^2): stiffness against momentum flux."""
        return self.e0_N / (self.m0_kg_per_m * self.u0_m_per_s ** 2)

    @property
    def gamma(self) -> float:
        """gamma = g S0 / U0^2: gravity against inertia over the line."""
        return self.g_m_per_s2 * self.s0_m / self.u0_m_per_s ** 2

    @property
    def flux_N(self) -> float:
        """m0 U0^2 (N): the unit of ``lambda T`` and of q^2."""
        return self.m0_kg_per_m * self.u0_m_per_s ** 2


@dataclass(frozen=True)
class Material:
    """E(rho) and T(rho) of the band (non-dimensional).

    ``exponent`` n selects the closed-form power law E = rho^(-n); ``modulus`` (a callable
    rho -> E, vectorised or not) overrides it and T is then tabulated by quadrature on
    [rho_min, 1.2].
    """

    exponent: float = 0.0
    modulus: Callable[[float], float] | None = None
    rho_min: float = 0.5
    _table: CubicSpline | None = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.modulus is not None:
            grid = np.linspace(self.rho_min, 1.2, 401)
            vals = np.array([self.tension_quad(r) for r in grid])
            object.__setattr__(self, "_table", CubicSpline(grid, vals))

    def E(self, rho):
        """Modulus E(rho), non-dimensional (E0 units)."""
        if self.modulus is not None:
            return self.modulus(rho)
        return rho ** (-self.exponent)

    def tension_quad(self, rho: float) -> float:
        """T(rho) by quadrature of E(xi)/xi^2 from rho to 1 (the definition; for checks)."""
        val, _ = quad(lambda xi: float(self.E(xi)) / (xi * xi), rho, 1.0,
                      epsabs=1e-13, epsrel=1e-11)
        return val

    def T(self, rho):
        """Tension T(rho) (E0 units): closed form for the power law, else the tabulated
        quadrature."""
        if self._table is not None:
            return self._table(rho)
        n = self.exponent
        if n == -1.0:
            return -np.log(rho)
        return (rho ** (-n - 1.0) - 1.0) / (n + 1.0)

    def rho_of_T(self, t: float) -> float:
        """Density carrying tension t (E0 units), t > -0.1: the inverse of T by brentq."""
        if self._table is None:  # power law: closed-form inverse (exact for stiff lines too)
            n1 = self.exponent + 1.0
            if n1 == 0.0:
                return math.exp(-t)
            return (1.0 + n1 * t) ** (-1.0 / n1)
        return brentq(lambda r: float(self.T(r)) - t, self.rho_min, 1.2, xtol=1e-15,
                      rtol=1e-15)


def strain_of_rho(rho):
    """Engineering strain e of a band at density rho: rho = 1 / (1 + e)."""
    return 1.0 / np.asarray(rho) - 1.0


def chord(p0, p1) -> tuple[float, float]:
    """(length, angle) of the straight line from p0 to p1 (angle in rad from +x)."""
    dx, dy = p1[0] - p0[0], p1[1] - p0[1]
    return math.hypot(dx, dy), math.atan2(dy, dx)
