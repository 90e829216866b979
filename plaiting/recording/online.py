"""Recording while a J-box run goes: the run loop's view of the recorder
(:class:`plaiting.recording.recorder.Recorder`).

:func:`make_recorder` builds a :class:`SceneRecorder` from the compiled model; the run loop
calls ``log_frame(time_s, step, snapshot, scene)`` at every frame and ``close()`` at the end.
Per frame it logs the tow (coloured by laid time over the run's sim time, alternate arm passes
shaded), the feed point on the arm path, the puller nip, and, when the analysers can run on
this geometry, the bed surface, its tilt line and the inner gap. Scalars: when the loop hands
over its per-step ``series`` (SERIES_NAMES columns since the last frame) and the frame's
solver ``stats``, those are sent in bulk; without them the recorder logs, once per frame, what
it can read cheaply: segments in the box, kinetic energy, pull force, emitted and pulled
length, arm position.
"""

from __future__ import annotations

import numpy as np

from plaiting.recording.overlays import make_frame_overlays
from plaiting.recording.recorder import Recorder
from plaiting.scenario_sections import NO_TOW_SEGMENT_LENGTH_M, NO_TOW_THICKNESS_M


class SceneRecorder:
    """Logs frames of a running scene to a recording; see the module docstring."""

    def __init__(self, rrd_path: str, model, *, overlays: bool = True) -> None:
        self.model = model
        chain = model.chain
        self.thickness_m = 2.0 * chain.radius_m if chain is not None else NO_TOW_THICKNESS_M
        self.segment_length_m = (chain.segment_length_m if chain is not None
                                 else NO_TOW_SEGMENT_LENGTH_M)
        geometry = model.geometry.attrs() if model.geometry is not None else {}
        walls = model.geometry.faces(self.thickness_m) if model.geometry is not None else {}
        arm = model.arm
        layer = 0.5 * arm.period_s if arm is not None and arm.enabled else None
        self.recorder = Recorder(
            rrd_path,
            geometry,
            walls,
            self.segment_length_m,
            self.thickness_m,
            laid_time_span_s=model.run.sim_time_s,
            layer_period_s=layer,
        )
        self._overlays = None
        if overlays and model.geometry is not None and chain is not None:
            self._overlays = make_frame_overlays(
                geometry,
                {"segment_length_m": self.segment_length_m, "thickness_m": self.thickness_m},
            )

    def log_frame(
        self,
        time_s: float,
        step: int,
        snapshot: dict,
        scene,
        series: dict | None = None,
        stats: dict | None = None,
    ) -> None:
        """Log the frame at ``time_s`` (s), ``step`` from a world snapshot (seg_id, position_m,
        angle_rad, velocity_m_per_s, angular_velocity) and the scene (record, feeder,
        puller). ``series``: per-step columns since the last frame; ``stats``: solver stats."""
        m = self.model
        pos = np.asarray(snapshot["position_m"], dtype=np.float64)
        ang = np.asarray(snapshot["angle_rad"], dtype=np.float64)
        extras: dict = {}
        if m.arm is not None:
            extras["arm_x_m"] = m.arm.x(time_s)
            extras["feed_point"] = m.arm(time_s)
        if scene.puller is not None:
            extras["nip_point"] = scene.puller.nip
        if self._overlays is not None:
            extras.update(self._overlays(pos, ang))
        laid = np.asarray(scene.record.laid_time_s, dtype=np.float64)
        self.recorder.log_frame(
            time_s, step, snapshot["seg_id"], pos, ang, laid, extras, stats=stats
        )
        if series is not None and len(series.get("time_s", ())):
            cols = {k: np.asarray(v, dtype=np.float64) for k, v in series.items()}
            if "step" not in cols:
                cols["step"] = step - len(cols["time_s"]) + 1 + np.arange(len(cols["time_s"]))
            self.recorder.log_series(cols)
        else:
            self.recorder.log_series(self._frame_scalars(time_s, step, snapshot, scene))

    def _frame_scalars(self, time_s: float, step: int, snapshot: dict, scene) -> dict:
        m, chain = self.model, self.model.chain
        v = np.asarray(snapshot.get("velocity_m_per_s", np.zeros((0, 2))))
        w = np.asarray(snapshot.get("angular_velocity", np.zeros(0)))
        out = {
            "time_s": [time_s],
            "step": [step],
            "n_segments": [len(snapshot["seg_id"])],
            "kinetic_energy_J": [
                0.5 * chain.segment_mass_kg * float((v * v).sum())
                + 0.5 * chain.segment_moment_kg_m2 * float((w * w).sum())
            ],
        }
        if scene.feeder is not None:
            out["emitted_m"] = [scene.feeder.released * chain.segment_length_m]
        if scene.puller is not None:
            out["pull_force_N"] = [scene.puller.force_N()]
            out["pulled_m"] = [len(scene.puller.pulled) * chain.segment_length_m]
        if m.arm is not None:
            out["arm_x_m"] = [m.arm.x(time_s)]
        return {k: np.asarray(x) for k, x in out.items()}

    def close(self) -> str:
        """Flush and close the recording; returns its path."""
        return self.recorder.close()


def make_recorder(rrd_path: str, model, *, overlays: bool = True) -> SceneRecorder:
    """The recorder ``jbox run --rerun RUN.rrd`` hands to the run loop."""
    return SceneRecorder(rrd_path, model, overlays=overlays)
