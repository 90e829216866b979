"""The tow's bulk density as a function of the compressive stress it carries, rho(p).

Two stated laws (parameters in the scenario's [model1d] section):

- ``saturating``: rho(p) = rho_loose + (rho_dense - rho_loose) (1 - exp(-p / p_c)): loose,
  crimp-held layers at no load; the crimp flattens over a stress scale p_c and the density
  approaches that of the packed tow.
- ``constant``: rho = rho_loose everywhere (an incompressible tow; the classical Janssen
  column).

Tensile (negative) p is treated as p = 0: bulk tow cannot carry tension. A fit to the DEM's
compaction may replace these later through the same interface (a callable of p in Pa).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.constants import STANDARD_GRAVITY_M_PER_S2

LAWS = ("saturating", "constant")


@dataclass(frozen=True)
class DensityLaw:
    """rho(p) in kg/m^3 for p in Pa; see the module docstring."""

    kind: str
    rho_loose_kg_per_m3: float
    rho_dense_kg_per_m3: float
    compaction_stress_Pa: float

    def __post_init__(self):
        if self.kind not in LAWS:
            raise ValueError(f"unknown density law {self.kind!r}")

    def __call__(self, p_Pa):
        """Density (kg/m^3) at stress p (Pa); scalar in, float out; array in, array out."""
        r0 = self.rho_loose_kg_per_m3
        if self.kind == "constant":
            return r0 if np.ndim(p_Pa) == 0 else np.full(np.shape(p_Pa), r0)
        p = np.maximum(p_Pa, 0.0)
        x = -np.expm1(-p / self.compaction_stress_Pa)
        out = r0 + (self.rho_dense_kg_per_m3 - r0) * x
        return float(out) if np.ndim(p_Pa) == 0 else out

    @property
    def minimum_kg_per_m3(self) -> float:
        """Lowest density the law gives (at p <= 0)."""
        return self.rho_loose_kg_per_m3

    def describe(self) -> str:
        if self.kind == "constant":
            return f"constant {self.rho_loose_kg_per_m3:.4g} kg/m^3"
        return (f"saturating {self.rho_loose_kg_per_m3:.4g} -> "
                f"{self.rho_dense_kg_per_m3:.4g} kg/m^3 over p_c = "
                f"{self.compaction_stress_Pa:.4g} Pa")

    def as_dict(self) -> dict:
        return {"law": self.kind, "rho_loose_kg_per_m3": self.rho_loose_kg_per_m3,
                "rho_dense_kg_per_m3": self.rho_dense_kg_per_m3,
                "compaction_stress_Pa": self.compaction_stress_Pa}


def head_m(p_Pa: float, law: DensityLaw, g: float = STANDARD_GRAVITY_M_PER_S2) -> float:
    """p in metres of loose-tow head, p / (rho_loose g)."""
    return p_Pa / (law.rho_loose_kg_per_m3 * g) if g > 0 else math.nan
