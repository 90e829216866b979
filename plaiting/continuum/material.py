"""The tow as a regularised rigid-plastic (Bingham-like) material: its effective viscosity.

Von Mises yield in the plane: the deviatoric stress tau has
|tau| = sqrt(tau_xx^2 + tau_xy^2) (tau_yy = -tau_xx) and the material flows where
|tau| = sigma_0; below it, it is rigid. The flow law tau = 2 lambda D' (D' the deviatoric
rate of strain, |D'| = sqrt(D'_xx^2 + D'_xy^2) = sqrt(D':D' / 2)) with the effective viscosity

    lambda = mu_p + sigma_0 / (2 sqrt(|D'|^2 + eps^2))

so that |tau| = sigma_0 |D'| / sqrt(|D'|^2 + eps^2) + 2 mu_p |D'|: the regularised Bingham law
(Bercovier-Engelman), with mu_p = 0 the study group's rigid-plastic material. In simple shear
(|D'| = |du/dy| / 2) sigma_0 is the yield stress in shear and mu_p the plastic viscosity, as
in the closed forms (Bingham Poiseuille and Couette). eps (1/s) is the regularisation: the
material is "rigid" where |D'| << eps (viscosity sigma_0 / (2 eps) there); a point counts as
yielded where |tau| >= YIELD_LEVEL sigma_0, i.e. |D'| >= 7.02 eps (for mu_p = 0).

Yield stress: constant sigma_0 (the study group's), or pressure-dependent sigma_0 = c_0 + mu_i p^+
(p the mean compressive stress, p^+ = max(p, 0)), a frictional tow's Drucker-Prager-like
cone, lagged in the Picard iteration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

YIELD_LEVEL = 0.99  # a point is yielded where |tau| >= 0.99 sigma_0
YIELD_RATE_FACTOR = YIELD_LEVEL / math.sqrt(1.0 - YIELD_LEVEL**2)  # |D'| / eps there: 7.02


@dataclass(frozen=True)
class PlasticLaw:
    """sigma_0 = cohesion_Pa + internal_friction p^+ (Pa); plastic_viscosity_Pa_s mu_p;
    internal_friction 0 gives the constant-sigma_0 von Mises material."""

    cohesion_Pa: float
    internal_friction: float = 0.0
    plastic_viscosity_Pa_s: float = 0.0

    @property
    def pressure_dependent(self) -> bool:
        return self.internal_friction > 0.0

    def yield_stress(self, p_Pa):
        """sigma_0 (Pa) at mean compressive stress p (Pa); array in, array out."""
        p = np.asarray(p_Pa, float)
        return self.cohesion_Pa + self.internal_friction * np.maximum(p, 0.0)

    def viscosity(self, rate, eps, p_Pa=0.0):
        """Effective viscosity lambda (Pa s) at |D'| = rate (1/s), regularisation eps (1/s)."""
        rate = np.asarray(rate, float)
        s0 = self.yield_stress(p_Pa)
        return self.plastic_viscosity_Pa_s + s0 / (2.0 * np.sqrt(rate * rate + eps * eps))

    def yielded(self, rate, eps, p_Pa=0.0):
        """Mask: |tau| >= YIELD_LEVEL sigma_0 (see the module docstring)."""
        rate = np.asarray(rate, float)
        s0 = np.maximum(self.yield_stress(p_Pa), 1e-300)
        tau = 2.0 * self.viscosity(rate, eps, p_Pa) * rate
        return tau >= YIELD_LEVEL * s0

    def describe(self) -> str:
        if self.pressure_dependent:
            s = f"sigma_0 = {self.cohesion_Pa:.4g} Pa + {self.internal_friction:.3g} p"
        else:
            s = f"sigma_0 = {self.cohesion_Pa:.4g} Pa"
        if self.plastic_viscosity_Pa_s:
            s += f", mu_p = {self.plastic_viscosity_Pa_s:.4g} Pa s"
        return s
