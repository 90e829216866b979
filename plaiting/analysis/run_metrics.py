"""Run-level metrics of a run file: mass balance, stability, and what the run cost.

``mass_balance``: tow emitted (released from the feed), in the box, pulled off, and lost
(emitted - in box - pulled, which must be 0 to the segment), plus segments outside the walls
in the last frame. ``stability``: the worst guard values the run saw (see dem.guards).
``run``: steps, sim time, wall time and segment-steps per second.

:func:`all_metrics` gives these and the process analysers (:mod:`plaiting.analysis.process`) of
an open run file, :func:`stored_metrics` the analysis stored beside a run file (used only while
it matches the file). Callers go through :mod:`plaiting.metrics`, which adds the 1D model's
comparison (a floor up) and is the one entry point for the metrics of a run file.
"""

from __future__ import annotations

import json

import h5py
import numpy as np

from dem.io.runfile import read_frame

ALWAYS = ("mass_balance", "stability", "run")  # run-level metrics every analysis has
# the per-step series the analysers read; every jbox run file from schema 2 on has them (a
# schema 3 file also names its series, and the reader checks those)
SERIES_READ = ("time_s", "n_segments", "arm_x_m", "pull_force_N")


def _last_frame(f: h5py.File) -> dict | None:
    n = f["frames/time_s"].shape[0]
    return read_frame(f, n - 1) if n else None


def mass_balance(f: h5py.File, escaped_of=None) -> dict:
    """Lengths in m; ``escaped_of(points) -> mask`` (n,) marks the segments lost from the
    box (through a wall or over the top: ``JBoxGeometry.escaped``)."""
    ell = float(f["tow"].attrs["segment_length_m"])
    laid = f["tow/laid_time_s"][:]
    pulled_t = f["tow/pulled_time_s"][:]
    n_emitted = int(np.count_nonzero(np.isfinite(laid)))  # the nozzle's segment: NaN
    n_pulled = int(np.count_nonzero(np.isfinite(pulled_t)))
    frame = _last_frame(f)
    escaped = 0
    n_in_box = 0
    if frame is not None:
        ids = frame["seg_id"]
        # the segment still in the feed nozzle is not yet emitted
        released = ids[ids < n_emitted]
        n_in_box = len(released)
        if escaped_of is not None and len(released):
            pos = frame["position_m"][ids < n_emitted]
            escaped = int(np.count_nonzero(escaped_of(pos)))
    # the last frame and the tow records are written together, so they agree
    lost = n_emitted - n_in_box - n_pulled
    return {
        "emitted_m": n_emitted * ell,
        "in_box_m": n_in_box * ell,
        "pulled_m": n_pulled * ell,
        "lost_m": lost * ell,
        "escaped_segments": escaped,
        "emitted_segments": n_emitted,
        "pulled_segments": n_pulled,
    }


def stability(f: h5py.File) -> dict:
    g = json.loads(f.attrs.get("guards", "{}"))
    fr = f["frames"]
    out = {k: g.get(k) for k in ("nan_steps", "energy_ratio", "max_joint_stretch",
                                 "overlap_p99_fraction", "max_overlap_fraction",
                                 "escaped_segments")}
    thick = float(f["tow"].attrs["thickness_m"])
    ell = float(f["tow"].attrs["segment_length_m"])
    if fr["time_s"].shape[0]:
        out["joint_gap_max_m_series"] = fr["joint_gap_max_m"][:].tolist()
        out["max_joint_stretch"] = max(out["max_joint_stretch"] or 0.0,
                                       float(np.nanmax(fr["joint_gap_max_m"][:])) / ell)
        out["max_overlap_fraction"] = max(out["max_overlap_fraction"] or 0.0,
                                          float(np.nanmax(fr["overlap_max_m"][:])) / thick)
    out["status"] = str(f.attrs.get("status", ""))
    out["stop_reason"] = str(f.attrs.get("stop_reason", ""))
    return out


def run_info(f: h5py.File) -> dict:
    steps = int(f.attrs.get("steps", 0))
    t = f["series/time_s"]
    sim = float(t[-1]) if t.shape[0] else 0.0
    wall = float(f.attrs.get("wall_s", float("nan")))
    n = f["series/n_segments"][:]
    seg_steps = float(np.sum(n))
    return {
        "steps": steps,
        "sim_time_s": sim,
        "wall_s": wall,
        "segment_steps_per_s": seg_steps / wall if wall > 0 else None,
        "status": str(f.attrs.get("status", "")),
    }


def all_metrics(f: h5py.File, process: set[str] | None = None) -> dict:
    """mass_balance, stability and run of an open run file, plus the process analysers named
    in ``process`` (None: all of them; an empty set: none)."""
    from plaiting.analysis.process import process_metrics
    from plaiting.geometry import JBoxGeometry

    _promised_series(f)
    g = f["geometry"].attrs
    escaped_of = JBoxGeometry.from_attrs(g).escaped if "width_m" in g else None
    out = {"mass_balance": mass_balance(f, escaped_of), "stability": stability(f),
           "run": run_info(f)}
    if process is None or process:
        out.update(process_metrics(f, process))
    return out


def _promised_series(f: h5py.File) -> None:
    """A series the analysers read that a schema 2 (or later) file lacks is damage, not a
    series the run did not record."""
    from dem.io.reader import RunFileError

    if int(f.attrs.get("schema_version", 1)) < 2:
        return
    for name in SERIES_READ:
        if not isinstance(f.get(f"series/{name}"), h5py.Dataset):
            raise RunFileError(f.filename, f"dataset /series/{name} is missing (the file is "
                               "damaged)", "re-run the scenario, or restore the file")


def stored_metrics(path, analyses) -> dict | None:
    """The analysis stored beside the run file at ``path`` when it covers ``analyses`` and
    still matches the file (else None, also for an unreadable file; see
    :mod:`plaiting.analysis.stored`)."""
    from plaiting.analysis.stored import stored_metrics as stored

    return stored(path, analyses, ALWAYS)
