"""Tilt feedback on pull-off: a sensor reads the outlet bed's tilt, a PI law trims the nip.

The sensor samples every ``sample_period_s`` of simulated time, as an ultrasonic sensor over
the bed would: it sees the bed tilt of the current state (the same analyser ``jbox analyse``
uses, :func:`plaiting.analysis.bed_tilt.bed_tilt_frame`) plus Gaussian noise of
``noise_deg``. With error ``e = tilt - setpoint`` the nip speed is

    V = V0 * clip(1 + kp e + ki I, min_ratio, max_ratio),    I = sum of e * sample period,

and the integral stops growing while the output is saturated (anti-windup). With no bed to
read (NaN tilt) the speed is held. With ``average_s`` set, ``e`` is the mean of the readings
taken over the last ``average_s`` (the one just taken included, no-bed readings left out): the
bed rocks by several degrees from one half-second to the next with little memory beyond a few
seconds, and a law on single readings answers that rocking, where a trim of the nip can only
hope to move the mean. The window's readings are those of the log, so a resumed run averages
what the unbroken one did. Every sample is kept (time, measured tilt, speed ratio)
for the run file's ``/controller`` group (the name files have always used). The law itself
(:class:`plaiting.sim.pi_law.PILaw`, shared with level control) is a pure object over numbers,
tested on synthetic tilt signals.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from plaiting.sim.pi_law import PILaw


@dataclass
class TiltController:
    """Samples the tilt on its own period and sets the puller's speed."""

    law: PILaw
    base_speed_m_per_s: float
    sample_period_s: float
    noise_deg: float
    setpoint_deg: float
    rng: np.random.Generator
    average_s: float = 0.0  # the law acts on the mean reading over this stretch (s); 0: each
    # when the next reading is due (s): the run loop's one sampling clock (an AfterPeriod)
    # starts from it, so a resumed or forked run samples where the unbroken one did
    next_sample_s: float = 0.0
    log: dict = field(default_factory=lambda: {"time_s": [], "tilt_measured_deg": [],
                                               "speed_ratio": []})

    def sample(self, time_s: float, tilt_deg: float) -> float:
        """Take one reading (true tilt + noise), update the law; returns the nip speed."""
        measured = tilt_deg + (self.rng.normal(0.0, self.noise_deg) if self.noise_deg else 0.0)
        signal = measured if self.average_s <= 0 else self._window_mean(time_s, measured)
        ratio = self.law.step(signal - self.setpoint_deg, self.sample_period_s)
        self.next_sample_s = time_s + self.sample_period_s
        self.log["time_s"].append(time_s)
        self.log["tilt_measured_deg"].append(measured)
        self.log["speed_ratio"].append(ratio)
        return ratio * self.base_speed_m_per_s

    def _window_mean(self, time_s: float, measured: float) -> float:
        """The mean of this reading and the logged ones of the last ``average_s`` (NaN
        readings, no bed, left out; NaN when none is finite)."""
        times, vals = self.log["time_s"], self.log["tilt_measured_deg"]
        total, n = (measured, 1) if np.isfinite(measured) else (0.0, 0)
        k = len(times) - 1
        while k >= 0 and times[k] > time_s - self.average_s + 1e-9:
            if np.isfinite(vals[k]):
                total, n = total + vals[k], n + 1
            k -= 1
        return total / n if n else float("nan")


def make_controller(section, base_speed_m_per_s: float, seed: int) -> TiltController:
    """From the compiled tilt feedback (:class:`plaiting.sim.model.TiltFeedbackModel`)."""
    law = PILaw(section.kp_per_deg, section.ki_per_deg_s, section.min_ratio,
                  section.max_ratio)
    return TiltController(law, base_speed_m_per_s, section.sample_period_s, section.noise_deg,
                          section.setpoint_deg, np.random.default_rng([seed, 2]),
                          average_s=section.average_s)
