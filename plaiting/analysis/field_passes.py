"""The frame passes of the fields over the box: density along the centreline, stress from
the contacts, the bend's displacement and the gridded fields.

Each is a :class:`~plaiting.analysis.frame_passes.FramePass` like the bed's passes (see
there for the protocol); the frame-by-frame work is in the analysers' own modules
(density.py, stress.py, bend.py, fields.py). Lengths in m, stresses in Pa.
"""

from __future__ import annotations

import numpy as np

from plaiting.geometry import AS_BUILT

from .bend import BOTTOM, ENTRY, EXIT, BendTracer, bend_displacement
from .density import centreline_edges, default_ds_m, mass_along_centreline, summarise_density
from .fields import FieldAccumulator
from .frame_passes import FramePass, FrameView, RunInputs
from .stress import StressAccumulator, branch_tensors, force_on_b, wall_forces


class DensityPass(FramePass):
    name = "density_profile"

    def __init__(self, run: RunInputs) -> None:
        self.run = run
        self.edges = centreline_edges(run.geom, default_ds_m(run.geom, run.tow))
        self.mass_sum = np.zeros(len(self.edges) - 1)
        self.n = 0

    def add(self, v: FrameView) -> None:
        if v.t >= self.run.late_from:
            self.mass_sum += mass_along_centreline(v.pos, v.ang, self.run.geom, self.run.tow,
                                                   self.edges)
            self.n += 1

    def result(self, run: RunInputs, out: dict) -> dict:
        t_to = float(run.times[-1]) if len(run.times) else float("nan")
        return summarise_density(self.mass_sum, self.n, self.edges, run.geom,
                                 float(run.late_from), t_to)


class StressPass(FramePass):
    """Contact stress over the late frames and the mean force on each wall part."""

    name = "stress"

    def __init__(self, run: RunInputs, walls: dict[int, str], has_contacts: bool) -> None:
        self.run, self.walls, self.has_contacts = run, walls, has_contacts
        self.acc = StressAccumulator(run.geom)
        self.wall_sum = np.zeros((len(walls), 5))
        self.n_wall = 0
        self.n_flipped = 0

    def add(self, v: FrameView) -> None:
        if v.t < self.run.late_from:
            return
        c = v.contacts()
        if c is None:
            return
        force, fl = force_on_b(c["normal"], c["force_N"])
        self.n_flipped += fl
        fd, pt = branch_tensors(c["a"], c["b"], c["point_m"], force, v.ids, v.pos)
        self.acc.add(fd, pt)
        if self.walls:
            self.wall_sum += wall_forces(c["a"], c["b"], c["normal"], force, len(self.walls))
            self.n_wall += 1

    def result(self, run: RunInputs, out: dict) -> dict:
        if not self.has_contacts:
            return {"p_Pa": None, "tau_Pa": None, "walls": None,
                    "reason": "run recorded no contacts (/contacts absent)"}
        st = self.acc.result()
        ws, n = self.wall_sum, self.n_wall
        st["walls"] = [
            {"name": name, "part_index": idx, "normal_N": ws[idx, 2] / n,
             "shear_N": ws[idx, 3] / n, "force_N": [ws[idx, 0] / n, ws[idx, 1] / n],
             "n_contacts_mean": ws[idx, 4] / n}
            for idx, name in self.walls.items()
        ] if n else None
        st["force_convention"] = (
            "force_N taken as documented (on b by a)" if self.n_flipped == 0 else
            f"force_N pointed against the normals in {self.n_flipped} of "
            f"{self.acc.n_frames} frames: taken as the force on a and negated there")
        return st


class BendPass(FramePass):
    name = "bend_displacement"

    def __init__(self) -> None:
        self.tracer = BendTracer()

    def add(self, v: FrameView) -> None:
        self.tracer.add(v.t, v.ids, v.pos)

    def result(self, run: RunInputs, out: dict) -> dict:
        r = self.tracer.r
        return bend_displacement(r[:, ENTRY], r[:, BOTTOM], run.geom, r_exit=r[:, EXIT])


class FieldsPass(FramePass):
    """Coarse-grained density and velocity, from the fill's end (else the late frames)."""

    name = "fields"

    def __init__(self, run: RunInputs) -> None:
        self.geom = run.geom
        self.acc = FieldAccumulator(run.geom, run.tow.segment_length_m,
                                    run.tow.segment_mass_kg)
        t_fill = run.fill_end_of_pulls()
        self.from_s = t_fill if t_fill is not None else float(run.late_from)

    def velocity(self, k: int, t: float) -> bool:
        return t >= self.from_s

    def add(self, v: FrameView) -> None:
        if v.t >= self.from_s and len(v.ids):
            inside = self.geom.region_of(v.pos, **AS_BUILT) >= 0
            self.acc.add(v.t, v.pos[inside], v.vel[inside])

    def result(self, run: RunInputs, out: dict) -> dict:
        return self.acc.result()
