"""The PI law with anti-windup that both nip trims use (level control and tilt feedback).

A pure object over numbers: an error in, a speed ratio out, its integral the only state.
:mod:`plaiting.sim.level` feeds it the level error in duct widths, :mod:`plaiting.sim.tilt_feedback`
the tilt error in degrees; the gains carry the error's unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class PILaw:
    """PI law with anti-windup on an error signal; ``step(e, dt) -> ratio`` of a speed.

    ``ratio = clip(1 + kp e + ki_per_s I, min_ratio, max_ratio)`` with ``I`` the sum of
    ``e dt``; the gains carry the error's unit (tilt: per degree; level: per duct width).
    The integral stops growing while the output is saturated; NaN (no reading) holds."""

    kp: float
    ki_per_s: float
    min_ratio: float
    max_ratio: float
    integral: float = 0.0
    ratio: float = 1.0

    def step(self, error: float, dt_s: float) -> float:
        if not math.isfinite(error):
            return self.ratio  # no reading: hold
        trial = self.integral + error * dt_s
        raw = 1.0 + self.kp * error + self.ki_per_s * trial
        ratio = min(max(raw, self.min_ratio), self.max_ratio)
        if ratio == raw:  # integrate only while not saturated
            self.integral = trial
        self.ratio = ratio
        return ratio


__all__ = ["PILaw"]
