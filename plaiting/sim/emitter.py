"""The plaiting arm: where the feed point is at each moment.

The arm lays tow back and forth across the inlet. Its feed point moves on a triangle wave
between ``x_lo`` and ``x_hi`` — the duct width less a clearance of one tow thickness plus the
crimp amplitude at each wall, so the fed tow never starts inside a wall — covering the sweep
distance ``2 (x_hi - x_lo)`` (about 2 w) once per period ``t_p`` at constant speed
``2 (x_hi - x_lo) / t_p``. Its height is the top of the inlet walls plus the drop height.
The start phase (fraction of a period) comes from the seed. With the arm disabled the feed
point stays over the inlet centre and the tow falls freely.

Process variants (the study group's suggestions; docs/scenarios.md), each off by default and
free when off:

- inner dwell ``d``: the arm spends a fraction (1 + d) / 2 of each period on the inner half
  of its sweep (nearer the bend's inner radius a), moving there at 2 L / ((1 + d) t_p) and on
  the outer half at 2 L / ((1 - d) t_p) (L = x_hi - x_lo); the mean speed is unchanged.
- high-frequency modulation: ``A sin(2 pi f t)`` added to x, clipped to [x_lo, x_hi].
- arm speed following the tow: the period is set from a tip-speed / feed-speed ratio r,
  t_p = 2 L / (r U) (see plaiting.sim.model).

The tow leaves the feed point straight down at the feed speed U; see :mod:`dem.feeder`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ArmPath:
    """Feed-point path: x_lo, x_hi (m), height y_m (m), period_s, phase (0-1), enabled."""

    x_lo_m: float
    x_hi_m: float
    y_m: float
    period_s: float
    phase: float
    enabled: bool = True
    inner_dwell: float = 0.0
    modulation_amplitude_m: float = 0.0
    modulation_frequency_hz: float = 0.0

    @property
    def centre_m(self) -> float:
        return 0.5 * (self.x_lo_m + self.x_hi_m)

    @property
    def tip_speed_m_per_s(self) -> float:
        """Sweep speed along the wave, 0 when the arm is off."""
        if not self.enabled:
            return 0.0
        return 2.0 * (self.x_hi_m - self.x_lo_m) / self.period_s

    def sweep_fraction(self, u: float) -> float:
        """Position across the sweep, 0 at x_lo (outer) to 1 at x_hi (inner), at phase u."""
        u = u if u <= 0.5 else 1.0 - u  # the way back mirrors the way out
        d = self.inner_dwell
        if d == 0.0:
            return 2.0 * u
        t_out = 0.25 * (1.0 - d)  # phase spent crossing the outer half, one way
        if u < t_out:
            return 0.5 * u / t_out
        return 0.5 + 0.5 * (u - t_out) / (0.25 * (1.0 + d))

    def x(self, time_s: float) -> float:
        """Feed-point x at ``time_s``: x_lo at phase 0, x_hi at phase 1/2."""
        if not self.enabled:
            return self.centre_m
        u = (time_s / self.period_s + self.phase) % 1.0
        x = self.x_lo_m + (self.x_hi_m - self.x_lo_m) * self.sweep_fraction(u)
        if self.modulation_amplitude_m > 0.0:
            x += self.modulation_amplitude_m * math.sin(
                2.0 * math.pi * self.modulation_frequency_hz * time_s
            )
            x = min(max(x, self.x_lo_m), self.x_hi_m)
        return x

    def __call__(self, time_s: float) -> tuple[float, float]:
        return (self.x(time_s), self.y_m)

