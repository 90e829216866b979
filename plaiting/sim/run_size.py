"""How big a run file will grow, estimated before the first step: a run that cannot fit on
its disk is refused up front instead of stopping when the disk is full.

The estimate adds what each stored piece takes (sizes in bytes):

- per frame, the segment rows: 24 B each (id int32, centre 2 x float32, angle float32,
  velocity 2 x float32), for the segments in the world at that frame: the tow fed so far
  (U t / l, until the feed stops), but never more than fill the box (its plane area over one
  segment's, l x thickness), which bounds a long run;
- per frame, the index and the solver health: 8 x 8 B; with ``[outputs] contacts``, about
  three contacts per segment at 32 B each;
- per step, the series: 7 x 8 B;
- per segment ever fed, the four /tow arrays: 4 x 8 B;
- the layout itself (groups, walls, one partly filled chunk per growing dataset): 1 MB.

It is an estimate, not a bound: pull-off takes tow out of the box, so a run usually stays
below it, and the run still checks the free space before every frame (dem.io.diskspace). The
refusal names the estimate and the free space, so the user can lengthen the frame interval
or free space.
"""

from __future__ import annotations

import math
import os

from dem.io.diskspace import free_bytes
from plaiting.errors import InputError
from plaiting.sim.model import Model

ROW_BYTES = 24  # seg_id int32, position 2 x f32, angle f32, velocity 2 x f32
FRAME_BYTES = 8 * 8  # time, step, start, count, four health statistics
CONTACTS_PER_SEGMENT = 3
CONTACT_BYTES = 32  # a, b int32, point, normal, force 2 x float32 each (minus rounding)
SERIES_BYTES = 7 * 8  # per step
TOW_BYTES = 4 * 8  # per segment fed
LAYOUT_BYTES = 1 << 20


def estimate_bytes(model: Model, start_step: int = 0) -> int:
    """Estimated size of ``model``'s run file (bytes) written from ``start_step`` on."""
    dt = model.solver.dt_s
    ell = model.chain.segment_length_m
    n_steps = max(model.n_steps - start_step, 0)
    fed_max = model.feed_speed_m_per_s * min(model.feed_steps, model.n_steps) * dt / ell
    cap = math.inf
    if model.geometry is not None:
        cap = model.geometry.area_m2() / (ell * 2 * model.chain.radius_m)
    interval = max(model.run.frame_interval_s, dt)
    t0, t1 = start_step * dt, model.n_steps * dt
    n_frames = max(int(math.floor((t1 - t0) / interval + 1e-9)), 1)
    # the rows: segments in the world at each frame time, summed in closed form over frames
    rows = 0.0
    per_s = model.feed_speed_m_per_s / ell  # segments fed per second
    t_feed = model.feed_steps * dt
    n_top = min(fed_max, cap)
    t_top = n_top / per_s if per_s > 0 else 0.0  # when the world stops growing
    # frames at t0 + interval (k + 1); while the tow still grows they hold per_s * t
    k_top = max(min(int((min(t_top, t_feed) - t0) / interval), n_frames), 0)
    if k_top > 0:
        rows += per_s * (k_top * t0 + interval * k_top * (k_top + 1) / 2)
    rows += (n_frames - k_top) * n_top
    row_bytes = ROW_BYTES + (CONTACTS_PER_SEGMENT * CONTACT_BYTES if model.run.contacts
                             else 0)
    return int(LAYOUT_BYTES + rows * row_bytes + n_frames * FRAME_BYTES
               + n_steps * SERIES_BYTES + min(fed_max, 1e15) * TOW_BYTES)


def check_fits(model: Model, out_path: str, where: str, start_step: int = 0) -> int:
    """Refuse (InputError, exit 2) a run whose estimated file does not fit in the free space
    of ``out_path``'s folder; returns the estimate in bytes."""
    need = estimate_bytes(model, start_step)
    folder = os.path.dirname(os.path.abspath(out_path))
    free = free_bytes(folder)
    if need > free:
        raise InputError(
            f"the run file would not fit: about {_size(need)} estimated, {_size(free)} free "
            f"in {folder}", where,
            f"store fewer frames (run.frame_interval_s = {model.run.frame_interval_s:g} s now), "
            "simulate less (run.sim_time_s), or free some space")
    return need


def _size(n: float) -> str:
    for unit, k in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= k:
            return f"{n / k:.3g} {unit}"
    return f"{n:.0f} B"


__all__ = ["estimate_bytes", "check_fits"]
