"""Triggers: when an operation (a writer, an analyser, a controller) runs during a run.

HOOMD-style: an operation runs on a trigger, not inside the step. :class:`EveryInterval`
fires at the step nearest to each multiple of an interval of simulated time (so a frame
interval that is not a whole number of steps does not drift), and on the last step.
"""

from __future__ import annotations


class EveryInterval:
    """Fires at the steps nearest to t = k * interval_s (k = 1, 2, ...) and at the last step."""

    def __init__(self, interval_s: float, dt_s: float, last_step: int, after_step: int = 0):
        """``after_step``: the trigger starts after this step (a resumed run)."""
        self.interval = interval_s
        self.dt = dt_s
        self.last_step = last_step
        self.k = 1
        while after_step * dt_s >= self.k * interval_s - 0.5 * dt_s:
            self.k += 1

    def __call__(self, step: int) -> bool:
        t = step * self.dt
        fire = step == self.last_step
        while t >= self.k * self.interval - 0.5 * self.dt:
            self.k += 1
            fire = True
        return fire
