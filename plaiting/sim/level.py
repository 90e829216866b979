"""Level control of pull-off: the nip speed trimmed to hold the outlet bed at a target height.

A plant holds its J-box level: the tow is threaded to the nip from the start and pulled slowly
while the box fills, then the nip speed is trimmed so the outlet bed stays where it should.
Here a level sensor samples the outlet bed every ``sample_period_s`` of simulated time: the
height of the packed surface at the duct centre (the same surface ``jbox analyse`` fits for
the bed tilt, :func:`plaiting.analysis.bed_tilt.bed_tilt_frame`), 0 when the outlet holds no
packed tow (an empty outlet reads as the bottom of the duct). The controller has two phases:

- **fill**: the nip runs at ``fill_ratio`` x U (V < U, so the box stores tow) until the level
  first reaches the target; that moment is the end of the fill (``fill_end_s``);
- **hold**: with the error in duct widths ``e = (level - target) / w``,
  ``V = U clip(1 + kp e + ki I, min_ratio, max_ratio)``, ``I = sum of e x sample period``;
  the integral stops growing while the output is saturated (anti-windup). V = U is the
  steady state: the box neither fills nor empties.

Every sample is kept (time, level, nip speed) for the run file's ``/level_control`` group.
The law (:class:`plaiting.sim.controller.PILaw`, shared with tilt feedback) is a pure object
over numbers, tested on a synthetic box.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from plaiting.sim.pi_law import PILaw


@dataclass
class LevelController:
    """Fill at ``fill_ratio`` x U, then hold the outlet bed at ``target_m`` (m above the
    bend centre, the bottom of the outlet duct); :meth:`sample` returns the nip speed."""

    law: PILaw
    feed_speed_m_per_s: float
    width_m: float
    target_m: float
    fill_ratio: float
    sample_period_s: float
    # when the next reading is due (s): the run loop's one sampling clock (an AfterPeriod)
    # starts from it, so a resumed or forked run samples where the unbroken one did
    next_sample_s: float = 0.0
    fill_end_s: float | None = None
    speed_m_per_s: float = 0.0
    log: dict = field(default_factory=lambda: {"time_s": [], "level_m": [],
                                               "nip_speed_m_per_s": []})

    def __post_init__(self) -> None:
        self.speed_m_per_s = self.fill_ratio * self.feed_speed_m_per_s

    def sample(self, time_s: float, level_m: float) -> float:
        """One level reading (m; NaN = no packed bed, read as 0); returns the nip speed."""
        level = level_m if math.isfinite(level_m) else 0.0
        if self.fill_end_s is None and level >= self.target_m:
            self.fill_end_s = time_s
        if self.fill_end_s is None:
            ratio = self.fill_ratio
        else:
            ratio = self.law.step((level - self.target_m) / self.width_m, self.sample_period_s)
        self.speed_m_per_s = ratio * self.feed_speed_m_per_s
        self.next_sample_s = time_s + self.sample_period_s
        self.log["time_s"].append(time_s)
        self.log["level_m"].append(level)
        self.log["nip_speed_m_per_s"].append(self.speed_m_per_s)
        return self.speed_m_per_s

    def attrs(self) -> dict:
        """Run-file attributes of the ``/level_control`` group (fill_end_s NaN: never)."""
        return {"fill_end_s": math.nan if self.fill_end_s is None else self.fill_end_s,
                "target_m": self.target_m}


def make_level_controller(section, feed_speed_m_per_s: float, width_m: float) -> LevelController:
    """From the compiled level control (:class:`plaiting.sim.model.LevelModel`)."""
    law = PILaw(section.kp, section.ki_per_s, section.min_ratio, section.max_ratio)
    return LevelController(law, feed_speed_m_per_s, width_m, section.target_height_m,
                           section.fill_ratio, section.sample_period_s)
