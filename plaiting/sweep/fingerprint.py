"""The trajectory fingerprint: a short hash that changes when the code's trajectories change.

A ledger entry (:mod:`plaiting.sweep.ledger`) says what a run gave; whether the code running
now would give the same is what this answers, cheaply. :func:`fingerprint` runs one fixed tiny
scene (a small J-box, the tow threaded to the nip, level control and tilt feedback on, so the
feed, the arm, the contacts, the joints, the puller and both controllers all act) for
``FP_STEPS`` steps through the same run loop every run goes through
(:func:`plaiting.sim.run_loop.execute`), then hashes what the run left: the last frame's poses and
velocities, every per-step series (pull force, pulled length, arm position, ...), the tow's
laid and pulled times and the controllers' logs. About a second of one core.

A change to the engine, the solver, the scene building, the feed, the puller or a controller
that moves any segment by any amount changes the hash; a change to analysis code, reports or
file layout (the values are hashed, not the file's bytes) does not. The hash is of float64
bit patterns, so it also differs between builds of pymunk or numpy that round differently
(another machine may call every entry stale; the entry's provenance says where it was made).
The scene and step count are part of the fingerprint's name (``FP_VERSION``): changing them
makes every entry stale, which is the honest answer (nothing says the old entries would match).
"""

from __future__ import annotations

import functools
import hashlib
import tempfile
from pathlib import Path

import numpy as np

FP_VERSION = "fp1"
FP_STEPS = 1500  # 1.2 s of simulated time at dt 0.8 ms
FP_SCENE = """\
[jbox]
width_m = 0.15
inlet_height_m = 0.08
inner_radius_m = 0.05
outlet_height_m = 0.1
wall_friction = 0.3

[tow]
segment_length_m = 0.01
thickness_m = 0.004
crimp_wavelength_m = 0.04
crimp_amplitude_m = 0.003
bending_stiffness = 2e-4
linear_density_kg_per_m = 0.33
friction = 0.5

[emitter]
speed_m_per_min = 90.0
period_s = 0.5
drop_height_m = 0.02

[puller]
start = "threaded"
start_outlet_height_m = 0.05
speed_m_per_min = 30.0

[level_control]
target_height_m = 0.02
sample_period_s = 0.05

[tilt_feedback]
sample_period_s = 0.05
ki_per_deg_s = 0.01

[solver]
dt_s = 0.0008

[run]
seed = 3
sim_time_s = 1.2
frame_interval_s = 0.3
checkpoint_interval_s = 0.6
"""


def _hash_run_file(path: Path) -> str:
    """SHA-256 over the values a run file holds that the trajectory decides."""
    import h5py

    from dem.io.runfile import read_frame

    h = hashlib.sha256()

    def add(name: str, arr) -> None:
        a = np.ascontiguousarray(np.asarray(arr))
        h.update(name.encode() + str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())

    with h5py.File(path, "r") as f:
        add("steps", np.int64(f.attrs["steps"]))
        last = read_frame(f, f["frames/time_s"].shape[0] - 1)
        for name in ("seg_id", "position_m", "angle_rad", "velocity_m_per_s"):
            add("frame/" + name, last[name])
        for name in sorted(f["series"]):
            add("series/" + name, f["series"][name][:])
        for name in sorted(f["tow"]):
            add("tow/" + name, f["tow"][name][:])
        for table in ("level_control", "controller"):
            if table in f:
                for name in sorted(f[table]):
                    add(f"{table}/{name}", f[table][name][:])
    return h.hexdigest()


def fingerprint(overrides: tuple[str, ...] = ()) -> str:
    """``fp1-<16 hex>``: the hash of the fixed tiny scene after ``FP_STEPS`` steps.

    ``overrides``: ``section.key=value`` strings on top of the scene (tests: a changed
    physics parameter must change the fingerprint). Deterministic for one build.
    """
    from plaiting.scenario import load
    from plaiting.sim.model import compile_model
    from plaiting.sim.run_loop import execute

    with tempfile.TemporaryDirectory(prefix="jbox-fp-") as tmp:
        scn = Path(tmp) / "fingerprint.toml"
        scn.write_text(FP_SCENE)
        model = compile_model(load(scn, list(overrides)))
        out = Path(tmp) / "fingerprint.h5"
        execute(model, str(out), status_every_s=0.0)
        return f"{FP_VERSION}-{_hash_run_file(out)[:16]}"


@functools.cache
def current_fingerprint() -> str:
    """The fingerprint of the code in this process (computed once per process)."""
    return fingerprint()


__all__ = ["fingerprint", "current_fingerprint", "FP_VERSION", "FP_STEPS", "FP_SCENE"]
