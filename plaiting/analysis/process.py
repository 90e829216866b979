"""All analysers over one run file: ``process_metrics`` and ``write_analysis``.

``process_metrics(f)`` reads an open run file (layout in dem/io/runfile.py, schema 1) in one
pass over its frames and returns a JSON-ready dict with one object per analyser:

    bed_tilt           tilt of the outlet bed per frame (deg; + when the outer wall side is
                       higher): deg_mean, deg_std, deg_slope_per_s, deg_series_t, deg_series;
                       the mass surface's (bed_mass_tilt.py) mass_deg_*, mass_deg_domed_*,
                       dome_*; steady: each estimator's statistics after the fill with the
                       block standard error and beyond_noise (tilt_stats.py)
    inner_gap          gap along the inner wall: fraction_of_bend, fraction_of_outlet, max_m
                       (largest clearance), max_m_mean, longest_m_mean, series
    scrumple           fold length on the inlet bed per arm sweep: length_m, fold_counts, ...
    layer_order        laid vs pulled order: kendall_tau, out_of_sequence_fraction, offsets_m;
                       spatial order in the bed: bed_kendall_tau, inverted_pair_fraction,
                       lift_depth_m, out_of_sequence_m (see bed_order.py); without any
                       outlet bed front_kendall_tau instead (the order behind the front)
    residence          pulled - laid time: mean_s, std_s, quantiles, histogram, stored_over_u_s
    density_profile    bulk density along the centreline: s_m, kg_per_m3 (last 20 % of the run)
    stress             contact stress p, tau (Pa) on a grid and along s, wall forces per part
    bend_displacement  radius at bend entry vs at the bottom, beside sqrt((a+b) r - ab)
    pillowing          slip events on a tilted outlet bed: n_events, events, event_times_s
    tension            pull-off force: mean_N, std_N, peak_frequencies_hz, spikes, lags
    analysis_info      wall time, frames read, seconds per analyser

and, only when named in ``only`` (``jbox analyse --only fields``; a grid is large):

    fields             coarse-grained bulk density and velocity on a grid over the box,
                       averaged after the fill (Gaussian kernel, see fields.py)
    bed_budget         the outlet bed's rise, lift and mid-line crossing by half
                       (bed_budget.py): ``series`` over every frame interval (what a ledger
                       entry keeps) and ``summary`` from the fill's end, on the same
                       mass-surface fit bed_tilt makes (read and fitted once)

Every number is finite or None; an object whose headline values are None carries a ``reason``
(a single value the run does not have: ``<key>_reason`` beside it). A run with no outlet bed
in any frame has no inner gap and no bed order (see inner_gap.py, bed_order.py).
``only`` restricts the work to the named analysers. ``write_analysis`` stores a result beside
the run file, with what it analysed (:mod:`plaiting.analysis.stored`).

The analysers that read frames are passes (:mod:`.frame_passes`, :mod:`.field_passes`):
each frame is read once and handed to every pass asked for, with the bed's fits this driver
makes once per frame (the tilt series they feed is bed_tilt's); the rest read the tow's
records and the series at the end (residence the last frame too, tension the tilt series
and the pillow events, level hold the level controller's readings).
``analysis_info.seconds`` times each pass asked for, ``read`` the frame reads alone.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import h5py
import numpy as np

from plaiting.geometry import AS_BUILT, JBoxGeometry
from plaiting.jsonsafe import json_safe
from plaiting.scenario_stored import stored_tables

from .bed_mass_tilt import mass_tilt_frame
from .bed_tilt import bed_tilt_frame
from .common import TowShape, null_result
from .field_passes import BendPass, DensityPass, FieldsPass, StressPass
from .frame_passes import (
    BudgetPass,
    FrameView,
    InnerGapPass,
    OrderPass,
    PillowPass,
    RunInputs,
    ScrumplePass,
    TiltSeries,
)
from .level_hold import level_hold
from .residence import residence
from .tension import tension

ANALYSERS = ("bed_tilt", "inner_gap", "scrumple", "layer_order", "residence",
             "density_profile", "stress", "bend_displacement", "pillowing", "tension",
             "level_hold")
OPTIONAL_ANALYSERS = ("fields", "bed_budget")  # run only when asked for by name
LATE_FRACTION = 0.2  # density and stress average over the last 20 % of the run's frames


def _scenario(f: h5py.File) -> dict:
    return stored_tables(f.attrs)


def _speed(section: dict, key: str = "speed_m_per_min") -> float | None:
    v = section.get(key)
    return None if v is None else float(v) / 60.0


class _Frames:
    """Per-frame slices of an open run file, without the jbox writer."""

    def __init__(self, f: h5py.File) -> None:
        fr = f["frames"]
        self.fr = fr
        self.time = fr["time_s"][:] if "time_s" in fr else np.zeros(0)
        self.start = fr["start"][:] if "start" in fr else np.zeros(0, np.int64)
        self.count = fr["count"][:] if "count" in fr else np.zeros(0, np.int64)
        self.n = min(len(self.time), len(self.start), len(self.count))
        c = f["contacts"] if "contacts" in f else None
        self.c = c
        if c is not None:
            self.c_start = c["start"][:]
            self.c_count = c["count"][:]

    def read(self, k: int, velocity: bool) -> dict:
        s, n = int(self.start[k]), int(self.count[k])
        fr = self.fr
        out = {
            "t": float(self.time[k]),
            "seg_id": fr["seg_id"][s: s + n].astype(np.int64),
            "position": fr["position_m"][s: s + n].astype(np.float64),
            "angle": fr["angle_rad"][s: s + n].astype(np.float64),
        }
        if velocity:
            out["velocity"] = fr["velocity_m_per_s"][s: s + n].astype(np.float64)
        return out

    def contacts(self, k: int) -> dict | None:
        if self.c is None or k >= len(self.c_start):
            return None
        s, n = int(self.c_start[k]), int(self.c_count[k])
        return {name: self.c[name][s: s + n] for name in ("a", "b", "point_m", "normal",
                                                          "force_N")}


def fill_end_s(f: h5py.File, pulled_time_s: np.ndarray) -> float | None:
    """When the box is filled (s): when level control first reached its target, else when
    the first segment was pulled off (a puller that waits for a bed starts on a full box);
    None if neither happened."""
    if "level_control" in f:
        t = float(f["level_control"].attrs.get("fill_end_s", float("nan")))
        return t if math.isfinite(t) else None
    done = pulled_time_s[np.isfinite(pulled_time_s)]
    return float(done.min()) if done.size else None


def process_metrics(f: h5py.File, only: set[str] | None = None) -> dict:
    """Every analyser (or those in ``only``) over an open run file; see the module docstring.

    One read of each frame, handed to every pass asked for (:mod:`.frame_passes`); the bed's
    fits that several passes share are made once per frame here. Raises ValueError for an
    unknown analyser name in ``only`` or a file without /geometry.
    """
    t_start = time.perf_counter()
    want = set(ANALYSERS) if only is None else set(only)
    unknown = want - set(ANALYSERS) - set(OPTIONAL_ANALYSERS)
    if unknown:
        raise ValueError(f"unknown analyser(s) {sorted(unknown)}; known: "
                         f"{', '.join(ANALYSERS + OPTIONAL_ANALYSERS)}")
    if "geometry" not in f or "tow" not in f:
        raise ValueError("run file has no /geometry or /tow group: not a J-box run")
    frames = _Frames(f) if "frames" in f else None
    nf = frames.n if frames is not None else 0
    run = _run_inputs(f, frames.time[:nf] if nf else np.zeros(0))
    cost: dict[str, float] = defaultdict(float)

    # the line fit feeds these; the mass-surface fit bed_tilt (and bed_budget reuses it)
    need_tilt = bool(want & {"bed_tilt", "inner_gap", "pillowing", "layer_order", "tension"})
    tilt = TiltSeries(nf)
    passes = _passes(want, run, nf, tilt, frames)
    last = None
    for k in range(nf):
        t0 = time.perf_counter()
        t_k = float(frames.time[k])
        fr = frames.read(k, velocity=any(p.velocity(k, t_k) for p in passes))
        cost["read"] += time.perf_counter() - t0
        ids, pos, ang = fr["seg_id"], fr["position"], fr["angle"]
        bt = mt = None
        if need_tilt and len(ids):
            t0 = time.perf_counter()
            bt = bed_tilt_frame(pos, ang, run.geom, run.tow)
            if "bed_tilt" in want:
                mt = mass_tilt_frame(pos, ang, run.geom, run.tow)
            cost["bed_tilt"] += time.perf_counter() - t0
        view = FrameView(k, fr["t"], ids, pos, ang, fr.get("velocity"),
                         lambda k=k: frames.contacts(k), bt, mt)
        tilt.add(view)
        for p in passes:
            t0 = time.perf_counter()
            p.add(view)
            cost[p.name] += time.perf_counter() - t0
        last = view

    out: dict = {}
    done = {p.name: p for p in passes}
    for name in FINISH_ORDER:
        if name not in want:
            continue
        t0 = time.perf_counter()
        if name == "bed_tilt":
            out[name] = tilt.result(run, out)
        elif name == "residence":
            out[name] = _residence(run, last, nf)
        elif name == "tension":
            out[name] = _tension(run, out, tilt)
        elif name == "level_hold":
            out[name] = _level_hold(f, run.feed)
        elif name in done:
            out[name] = done[name].result(run, out)
        elif name == "bed_budget":  # no frames, so no pass
            out[name] = null_result("run recorded no frames", ("summary",))
        if name in ("layer_order", "tension"):
            cost[name] += time.perf_counter() - t0
    out["analysis_info"] = {
        "wall_s": time.perf_counter() - t_start,
        "n_frames": int(nf),
        "seconds": dict(cost),
        "analysers": sorted(want),
    }
    return json_safe(out)


# the order the results are finished (and listed) in: the layer order reads the scrumple
# length, the tension the pillow events
FINISH_ORDER = ("bed_tilt", "inner_gap", "scrumple", "layer_order", "residence",
                "density_profile", "stress", "bend_displacement", "pillowing", "tension",
                "level_hold", "fields", "bed_budget")


def _modulation_period(em: dict) -> float:
    """The sweep modulation's period (s) of a stored ``[emitter]``, 0 when it has none."""
    f_hz = float(em.get("modulation_frequency_hz") or 0.0)
    amp = float(em.get("modulation_amplitude_m") or 0.0)
    return 1.0 / f_hz if f_hz > 0 and amp > 0 else 0.0


def _run_inputs(f: h5py.File, times: np.ndarray) -> RunInputs:
    """What the passes read of the run besides its frames (:class:`.frame_passes.RunInputs`)."""
    sc = _scenario(f)
    em, pu = sc.get("emitter", {}), sc.get("puller", {})
    period = em.get("period_s")
    tg = f["tow"]

    def col(name):
        return tg[name][:] if name in tg else np.zeros(0)

    pulled = col("pulled_time_s")
    return RunInputs(
        f=f, geom=JBoxGeometry.from_attrs(f["geometry"].attrs),
        tow=TowShape.from_attrs(f["tow"].attrs), laid=col("laid_time_s"), pulled=pulled,
        arc=col("arc_length_m"), rest=col("rest_angle_rad"), feed=_speed(em), period=period,
        arm_on=bool(em.get("enabled", period is not None)), pull_speed=_speed(pu),
        times=times,
        late_from=(times[-1] - LATE_FRACTION * (times[-1] - times[0]) if len(times) else 0.0),
        fill_end=fill_end_s(f, pulled),
        start_time=float(f.attrs.get("start_time_s", 0.0) or 0.0),
        modulation_period=_modulation_period(em))


def _passes(want: set[str], run: RunInputs, nf: int, tilt: TiltSeries, frames) -> list:
    """The frame passes ``want`` asks for, in the order they take each frame."""
    make = {
        "bed_budget": lambda: BudgetPass(run) if nf else None,
        "inner_gap": lambda: InnerGapPass(run, nf, tilt),
        "pillowing": lambda: PillowPass(run),
        "layer_order": lambda: OrderPass(run),
        "bend_displacement": BendPass,
        "scrumple": lambda: ScrumplePass(run),
        "density_profile": lambda: DensityPass(run),
        "stress": lambda: StressPass(run, _wall_parts(run.f),
                                     frames is not None and frames.c is not None),
        "fields": lambda: FieldsPass(run),
    }
    made = [make[name]() for name in make if name in want]
    return [p for p in made if p is not None]


def _residence(run: RunInputs, last: FrameView | None, nf: int) -> dict:
    """Residence times, with the tow left in the box at the last frame."""
    n_in = None
    if nf:
        inside = run.geom.region_of(last.pos, **AS_BUILT) >= 0
        n_in = int(np.count_nonzero(inside)) if len(last.ids) else 0
    res = residence(run.laid, run.pulled, run.tow.segment_length_m, run.feed, n_in)
    res["feed_speed_m_per_s"] = run.feed
    res["puller_speed_m_per_s"] = run.pull_speed
    return res


def _tension(run: RunInputs, out: dict, tilt: TiltSeries) -> dict:
    """The pull force's statistics, beside the arm, the folds, the pillows and the tilt."""
    f = run.f
    ser = f["series"] if "series" in f else {}
    if "pull_force_N" not in ser or "time_s" not in ser:
        return null_result("run recorded no pull force series",
                           ("mean_N", "std_N", "peak_frequencies_hz"))
    n = min(len(ser["time_s"]), len(ser["pull_force_N"]))
    return tension(
        ser["time_s"][:n], ser["pull_force_N"][:n],
        period_s=float(run.period) if run.period and run.arm_on else None,
        fold_length_m=(out.get("scrumple") or {}).get("length_m"),
        pull_speed_m_per_s=run.pull_speed,
        pillow_events=(out.get("pillowing") or {}).get("events"),
        tilt_t_s=tilt.t, tilt_deg=tilt.deg)


def _level_hold(f: h5py.File, feed: float | None) -> dict:
    """V = U and the level held over the last minute (:mod:`.level_hold`), from the level
    controller's readings; a null result for a run without level control."""
    lc = f["level_control"] if "level_control" in f else None
    if lc is None or "time_s" not in lc or not feed:
        return null_result("run had no level control (no /level_control readings)",
                           ("nip_ratio_mean", "level_mean_m", "v_equals_u", "level_held"))
    ser = f["series"] if "series" in f else {}
    st, stored = None, None
    if all(k in ser for k in ("time_s", "emitted_m", "pulled_m")):
        n = min(len(ser["time_s"]), len(ser["emitted_m"]), len(ser["pulled_m"]))
        st = ser["time_s"][:n]
        stored = ser["emitted_m"][:n] - ser["pulled_m"][:n]
    return level_hold(lc["time_s"][:], lc["level_m"][:], lc["nip_speed_m_per_s"][:], feed,
                      float(lc.attrs.get("target_m", float("nan"))), series_t_s=st,
                      stored_m=stored)


def _wall_parts(f: h5py.File) -> dict[int, str]:
    """Wall part index -> name from /geometry/walls (empty when absent)."""
    if "geometry" not in f or "walls" not in f["geometry"]:
        return {}
    parts = {int(ds.attrs.get("part_index", i)): name
             for i, (name, ds) in enumerate(f["geometry/walls"].items())}
    # index by position so every part fits the (n_parts, ...) tables
    n = max(parts) + 1 if parts else 0
    return {i: parts.get(i, f"part{i}") for i in range(n)}


def write_analysis(path: str, metrics: dict) -> str:
    """Store ``metrics`` beside the run file (``RUN.h5.analysis.json``, never inside it: see
    :mod:`plaiting.analysis.stored`); returns the path written."""
    from .stored import write_analysis as store

    return store(path, metrics)
