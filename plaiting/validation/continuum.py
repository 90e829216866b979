"""The continuum model against closed forms and the 1D model (``jbox validate continuum``).

The checks of :mod:`plaiting.continuum.checks`, each with its stated tolerance: Bingham plane
Poiseuille (velocity profile 1 % of the centre speed, plug half-width 3 % of h), Bingham
cylindrical Couette (yield radius, from the torque and from the rigid area, 3 % of the gap),
the straight inlet with wall friction against the 1D model's Janssen column (2 % of
rho g lambda), and mass conservation through the box (1 % of lambda_l U, incompressible and
compressible). On the scene's box (scenes/continuum.toml: the default box).

Measured: the worst error over its tolerance (``error``; passes at <= 1). The scene's
``[continuum_check] resolution`` scales every mesh (the ladder's rungs).
"""

from __future__ import annotations

import time

from plaiting.continuum.checks import all_checks
from plaiting.scenario import ScenarioDef
from plaiting.validation.common import params, result

CASE = "continuum"
SECTION = "continuum_check"
ORDER = 8  # place in the list of `jbox validate`
DEFAULTS = {"resolution": 1.0}


def run(scn: ScenarioDef, where: str = "continuum") -> dict:
    prm = params(scn, SECTION, DEFAULTS, where)
    t0 = time.perf_counter()
    res = all_checks(scn, prm["resolution"])
    wall = time.perf_counter() - t0
    worst = max(res["ratios"].values())
    return result(CASE, worst, 0.0, error=worst, tolerance=1.0, wall_s=wall, scn=scn,
                  relative=True, details=res)
