"""Mass balance of a J-box run: nothing lost, nothing outside the walls (docs/physics.md §7).

Runs the scenario (a small box that reaches pull-off quickly) through the ordinary run loop
into a temporary run file and reads it back with ``jbox analyse``'s mass balance. Measured:
the tow unaccounted for, ``emitted - in box - pulled`` plus segments outside the walls, in
segment lengths; expected 0, tolerance 0 (to the segment). The emitted length against U x
feed time (within one segment) and the pulled length are in ``details``.
"""

from __future__ import annotations

import os
import tempfile
import time

import h5py

from plaiting.analysis.run_metrics import mass_balance
from plaiting.geometry import JBoxGeometry
from plaiting.scenario import ScenarioDef
from plaiting.sim.model import compile_model
from plaiting.sim.run_loop import execute
from plaiting.validation.common import result

CASE = "mass_balance"
SECTION = None  # a J-box scene: no section of its own
ORDER = 6  # place in the list of `jbox validate`


def run(scn: ScenarioDef, where: str = "") -> dict:
    model = compile_model(scn)
    ell = model.chain.segment_length_m
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "mass_balance.h5")
        execute(model, path)
        with h5py.File(path) as f:
            geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
            mb = mass_balance(f, geom.escaped)
    wall = time.perf_counter() - t0
    unaccounted = abs(mb["lost_m"]) / ell + mb["escaped_segments"]
    feed_time = scn.run.feed_time_s or scn.run.sim_time_s
    fed = model.feed_speed_m_per_s * feed_time
    emitted_ok = fed - ell - 1e-9 <= mb["emitted_m"] <= fed + 1e-9
    details = dict(mb, fed_m=fed, emitted_within_one_segment=emitted_ok,
                   pulled_off=mb["pulled_m"] > 0)
    return result("mass_balance", unaccounted, 0.0, error=unaccounted, tolerance=0.0,
                  wall_s=wall, scn=scn, relative=False, details=details,
                  passed=unaccounted == 0 and emitted_ok and mb["pulled_m"] > 0)
