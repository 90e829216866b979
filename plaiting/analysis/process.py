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
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import h5py
import numpy as np

from plaiting.geometry import AS_BUILT, JBoxGeometry
from plaiting.jsonsafe import json_safe
from plaiting.scenario import stored_tables

from .bed_budget import BudgetTracker, run_summary
from .bed_mass_tilt import mass_tilt_frame, summarise_mass_tilt
from .bed_order import (
    LiftTracker,
    bed_depths,
    front_depths,
    inlet_column_top,
    inlet_depths,
    order_stats,
    summarise_bed_order,
)
from .bed_tilt import bed_tilt_frame, default_cell_m, summarise_bed_tilt
from .bend import BOTTOM, ENTRY, EXIT, BendTracer, bend_displacement
from .common import TowShape, null_result
from .density import centreline_edges, default_ds_m, mass_along_centreline, summarise_density
from .fields import FieldAccumulator
from .inner_gap import inner_gap_frame, summarise_inner_gap
from .layer_order import layer_order
from .level_hold import level_hold
from .pillowing import PillowTracker, slipping_groups
from .residence import residence
from .scrumple import crimp_wavelength_m, summarise_scrumple, sweep_folds, sweep_windows
from .stress import StressAccumulator, branch_tensors, force_on_b, wall_forces
from .tension import tension

ANALYSERS = ("bed_tilt", "inner_gap", "scrumple", "layer_order", "residence",
             "density_profile", "stress", "bend_displacement", "pillowing", "tension",
             "level_hold")
OPTIONAL_ANALYSERS = ("fields", "bed_budget")  # run only when asked for by name
MIN_ORDER = 20  # segments a bed (or inlet section) needs for its order to count
LATE_FRACTION = 0.2  # density and stress average over the last 20 % of the run's frames
SETTLE_FRACTION = 0.5  # scrumple: a sweep's tow is measured half a sweep after it ends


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

    Raises ValueError for an unknown analyser name in ``only`` or a file without /geometry.
    """
    t_start = time.perf_counter()
    want = set(ANALYSERS) if only is None else set(only)
    unknown = want - set(ANALYSERS) - set(OPTIONAL_ANALYSERS)
    if unknown:
        raise ValueError(f"unknown analyser(s) {sorted(unknown)}; known: "
                         f"{', '.join(ANALYSERS + OPTIONAL_ANALYSERS)}")
    if "geometry" not in f or "tow" not in f:
        raise ValueError("run file has no /geometry or /tow group: not a J-box run")
    geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
    tow = TowShape.from_attrs(f["tow"].attrs)
    sc = _scenario(f)
    em, pu = sc.get("emitter", {}), sc.get("puller", {})
    feed = _speed(em)
    period = em.get("period_s")
    arm_on = bool(em.get("enabled", period is not None))
    tg = f["tow"]
    laid = tg["laid_time_s"][:] if "laid_time_s" in tg else np.zeros(0)
    pulled = tg["pulled_time_s"][:] if "pulled_time_s" in tg else np.zeros(0)
    arc = tg["arc_length_m"][:] if "arc_length_m" in tg else np.zeros(0)
    rest = tg["rest_angle_rad"][:] if "rest_angle_rad" in tg else np.zeros(0)
    frames = _Frames(f) if "frames" in f else None
    nf = frames.n if frames is not None else 0
    cost: dict[str, float] = defaultdict(float)
    out: dict = {}

    # which frames feed which analyser
    need_tilt = bool(want & {"bed_tilt", "inner_gap", "pillowing", "layer_order", "tension"})
    budget = (BudgetTracker(geom, tow, len(laid)) if "bed_budget" in want and nf
              else None)
    times = frames.time[:nf] if nf else np.zeros(0)
    late_from = times[-1] - LATE_FRACTION * (times[-1] - times[0]) if nf else 0.0
    sweeps: dict[int, list[int]] = defaultdict(list)
    windows, arm_v = np.zeros((0, 2)), None
    if "scrumple" in want and nf and len(laid):
        ser = f["series"] if "series" in f else {}
        t_ser = ser["time_s"][:] if "time_s" in ser else np.zeros(0)
        x_ser = ser["arm_x_m"][:] if "arm_x_m" in ser else np.zeros(0)
        t_laid = float(np.nanmax(laid)) if np.isfinite(laid).any() else float("nan")
        windows, arm_v = sweep_windows(t_ser[: len(x_ser)], x_ser[: len(t_ser)], period, t_laid)
        windows = windows[windows[:, 1] <= t_laid] if len(windows) else windows
        for k, (w0, w1) in enumerate(windows):
            j = int(np.searchsorted(times, w1 + SETTLE_FRACTION * (w1 - w0)))
            if j < nf:
                sweeps[j].append(k)
    crimp = crimp_wavelength_m(rest, tow.segment_length_m)
    hw = max(1, int(round(crimp / (2 * tow.segment_length_m)))) if math.isfinite(crimp) else 2

    tilt = {"t": np.full(nf, np.nan), "deg": np.full(nf, np.nan), "h": np.full(nf, np.nan)}
    mass = {k: np.full(nf, np.nan) for k in ("deg", "domed", "h", "dome")}  # bed_mass_tilt
    gap = {k: np.full(nf, np.nan) for k in ("fb", "fo", "mx", "lg")}
    edges = centreline_edges(geom, default_ds_m(geom, tow))
    mass_sum = np.zeros(len(edges) - 1)
    n_dens = 0
    stress = StressAccumulator(geom) if "stress" in want else None
    walls = _wall_parts(f)
    wall_sum = np.zeros((len(walls), 5))
    n_wall = 0
    n_flipped = 0
    tracer = BendTracer() if "bend_displacement" in want else None
    pillows = PillowTracker() if "pillowing" in want else None
    per_sweep: list[dict] = []
    lifts = LiftTracker(arc, default_cell_m(geom, tow)) if "layer_order" in want else None
    order_rows: list[tuple[float, float, float, float, float]] = []
    order_on_bed: list[bool] = []  # per order row: measured in an outlet bed
    n_front = 0  # frames measured behind the tow's front for want of an outlet bed
    last_ids, last_pos = np.zeros(0, np.int64), np.zeros((0, 2))
    fields = None
    if "fields" in want:
        fields = FieldAccumulator(geom, tow.segment_length_m, tow.segment_mass_kg)
        t_fill = fill_end_s(f, pulled) if len(pulled) else None
        fields_from = t_fill if t_fill is not None else float(late_from)

    for k in range(nf):
        t0 = time.perf_counter()
        in_fields = fields is not None and frames.time[k] >= fields_from
        fr = frames.read(k, velocity=bool(pillows is not None or sweeps.get(k) or in_fields))
        if in_fields and len(fr["seg_id"]):
            t1 = time.perf_counter()
            inside = geom.region_of(fr["position"], **AS_BUILT) >= 0
            fields.add(fr["t"], fr["position"][inside], fr["velocity"][inside])
            cost["fields"] += time.perf_counter() - t1
        cost["read"] += time.perf_counter() - t0
        pos, ang, ids = fr["position"], fr["angle"], fr["seg_id"]
        tilt["t"][k] = fr["t"]
        bt, mt = None, None
        if need_tilt and len(ids):
            t0 = time.perf_counter()
            bt = bed_tilt_frame(pos, ang, geom, tow)
            tilt["deg"][k], tilt["h"][k] = bt["deg"], bt["height_m"]
            if "bed_tilt" in want:
                mt = mass_tilt_frame(pos, ang, geom, tow)
                mass["deg"][k], mass["domed"][k] = mt["deg"], mt["deg_domed"]
                mass["h"][k], mass["dome"][k] = mt["height_m"], mt["dome_m"]
            cost["bed_tilt"] += time.perf_counter() - t0
        if budget is not None:
            t0 = time.perf_counter()
            budget.add(fr["t"], ids, pos, ang, None if mt is None else (
                mt["slope"], mt["intercept_m"], mt["deg"], None))  # the same fit, made once
            cost["bed_budget"] += time.perf_counter() - t0
        if "inner_gap" in want and len(ids):
            t0 = time.perf_counter()
            h_in = bt["intercept_m"] + bt["slope"] * geom.a if bt is not None else float("nan")
            g = inner_gap_frame(pos, ang, geom, tow, h_in)
            gap["fb"][k], gap["fo"][k] = g["fraction_of_bend"], g["fraction_of_outlet"]
            gap["mx"][k], gap["lg"][k] = g["max_m"], g["longest_m"]
            cost["inner_gap"] += time.perf_counter() - t0
        if pillows is not None:
            t0 = time.perf_counter()
            ok_bed = bt is not None and math.isfinite(bt["slope"]) and abs(bt["deg"]) >= 1.0
            pillows.add(fr["t"], slipping_groups(ids, pos, fr["velocity"], bt["slope"],
                                                 bt["intercept_m"], geom, tow)
                        if ok_bed else None)
            cost["pillowing"] += time.perf_counter() - t0
        if lifts is not None and bt is not None and len(laid):
            t0 = time.perf_counter()
            ok_id = ids < len(laid)
            lt_f = laid[np.clip(ids, 0, len(laid) - 1)]
            d_bed = np.full(len(ids), np.nan)
            if math.isfinite(bt["slope"]):
                d_bed = bed_depths(pos, geom, bt["slope"], bt["intercept_m"])
            on_bed = np.count_nonzero(np.isfinite(d_bed) & ok_id) >= MIN_ORDER
            if not on_bed:  # no outlet bed: depth along the path behind the tow's front
                d_bed, _ = front_depths(pos, geom, geom.width_m)
            d_bed[~ok_id] = np.nan
            lifts.add(fr["t"], ids, d_bed)
            n_front += int(not on_bed)
            m = np.isfinite(d_bed)
            tau_b, inv_b, _ = order_stats(d_bed[m], lt_f[m]) if m.sum() >= MIN_ORDER else (
                math.nan, math.nan, 0)
            d_in = inlet_depths(pos, geom, geom.width_m, inlet_column_top(pos, geom))
            m = np.isfinite(d_in) & ok_id
            # the inlet fills from the top: latest-laid on top, so -laid keeps +1 = plug order
            tau_i, inv_i, _ = order_stats(d_in[m], -lt_f[m]) if m.sum() >= MIN_ORDER else (
                math.nan, math.nan, 0)
            order_rows.append((fr["t"], tau_b, inv_b, tau_i, inv_i))
            order_on_bed.append(bool(on_bed))
            cost["layer_order"] += time.perf_counter() - t0
        if tracer is not None:
            t0 = time.perf_counter()
            tracer.add(fr["t"], ids, pos)
            cost["bend_displacement"] += time.perf_counter() - t0
        if k in sweeps:
            t0 = time.perf_counter()
            inlet = geom.region_of(pos, **AS_BUILT) >= 0  # landed anywhere in the box
            if feed and "velocity" in fr:
                inlet &= np.hypot(*fr["velocity"].T) < 0.5 * feed
            for s in sweeps[k]:
                lt = laid[np.clip(ids, 0, len(laid) - 1)]
                w0, w1 = windows[s]
                m = inlet & (lt >= w0) & (lt < w1) & (ids < len(laid))
                d = sweep_folds(ids[m], pos[m], tow.segment_length_m, hw)
                d["t_s"], d["duration_s"] = float(w1), float(w1 - w0)
                per_sweep.append(d)
            cost["scrumple"] += time.perf_counter() - t0
        if fr["t"] >= late_from:
            if "density_profile" in want:
                t0 = time.perf_counter()
                mass_sum += mass_along_centreline(pos, ang, geom, tow, edges)
                n_dens += 1
                cost["density_profile"] += time.perf_counter() - t0
            if stress is not None:
                c = frames.contacts(k)
                if c is not None:
                    t0 = time.perf_counter()
                    force, fl = force_on_b(c["normal"], c["force_N"])
                    n_flipped += fl
                    fd, pt = branch_tensors(c["a"], c["b"], c["point_m"], force, ids, pos)
                    stress.add(fd, pt)
                    if walls:
                        wall_sum += wall_forces(c["a"], c["b"], c["normal"], force, len(walls))
                        n_wall += 1
                    cost["stress"] += time.perf_counter() - t0
        last_ids, last_pos = ids, pos

    if "bed_tilt" in want:
        out["bed_tilt"] = summarise_bed_tilt(tilt["t"], tilt["deg"], tilt["h"],
                                             fill_end_s(f, pulled))
        out["bed_tilt"].update(summarise_mass_tilt(tilt["t"], tilt["deg"], mass["deg"],
                                                   mass["domed"], mass["h"], mass["dome"],
                                                   fill_end_s(f, pulled)))
    if "inner_gap" in want:
        out["inner_gap"] = summarise_inner_gap(tilt["t"], gap["fb"], gap["fo"], gap["mx"],
                                               gap["lg"], np.isfinite(tilt["deg"]))
    if "scrumple" in want:
        if not arm_on:
            arm_v = 0.0  # the tow falls freely: windows of t_p / 2, no excess-length check
        elif arm_v is None and period:
            arm_v = 2.0 * geom.width_m / float(period)
        if not per_sweep and not len(windows):
            out["scrumple"] = null_result("no arm path and no [emitter] period_s: no sweeps",
                                          ("length_m", "fold_counts"))
        else:
            out["scrumple"] = summarise_scrumple(per_sweep, feed or 0.0, arm_v or 0.0,
                                                 geom.width_m, crimp)
        out["scrumple"]["arm_enabled"] = arm_on
        out["scrumple"]["arm_speed_m_per_s"] = arm_v
    if "layer_order" in want:
        t0 = time.perf_counter()
        lo = layer_order(laid, pulled, arc, tow.segment_length_m)
        lo["plaiting_layer_length_m"] = feed * float(period) / 2 if feed and period else None
        sl = out.get("scrumple", {}).get("length_m")
        lo["scrumple_length_m"] = sl
        if sl is None and "scrumple" in out:
            lo["scrumple_length_m_reason"] = "not measured: " + out["scrumple"].get(
                "reason", "no scrumple length")
        if lifts is not None:
            lo.update(summarise_bed_order(np.array(order_rows).reshape(-1, 5), lifts, pulled,
                                          tow.segment_length_m, sl,
                                          lo["plaiting_layer_length_m"],
                                          np.array(order_on_bed, bool)))
            lo["bed_order"]["frames_behind_front"] = n_front
        out["layer_order"] = lo
        cost["layer_order"] += time.perf_counter() - t0
    if "residence" in want:
        n_in = None
        if nf:
            inside = geom.region_of(last_pos, **AS_BUILT) >= 0
            n_in = int(np.count_nonzero(inside)) if len(last_ids) else 0
        out["residence"] = residence(laid, pulled, tow.segment_length_m, feed, n_in)
        out["residence"]["feed_speed_m_per_s"] = feed
        out["residence"]["puller_speed_m_per_s"] = _speed(pu)
    if "density_profile" in want:
        t_to = float(times[-1]) if nf else float("nan")
        out["density_profile"] = summarise_density(mass_sum, n_dens, edges, geom,
                                                   float(late_from), t_to)
    if stress is not None:
        if frames is None or frames.c is None:
            out["stress"] = {"p_Pa": None, "tau_Pa": None, "walls": None,
                             "reason": "run recorded no contacts (/contacts absent)"}
        else:
            st = stress.result()
            st["walls"] = [
                {"name": name, "part_index": idx, "normal_N": wall_sum[idx, 2] / n_wall,
                 "shear_N": wall_sum[idx, 3] / n_wall,
                 "force_N": [wall_sum[idx, 0] / n_wall, wall_sum[idx, 1] / n_wall],
                 "n_contacts_mean": wall_sum[idx, 4] / n_wall}
                for idx, name in walls.items()
            ] if n_wall else None
            st["force_convention"] = (
                "force_N taken as documented (on b by a)" if n_flipped == 0 else
                f"force_N pointed against the normals in {n_flipped} of {stress.n_frames} "
                "frames: taken as the force on a and negated there"
            )
            out["stress"] = st
    if tracer is not None:
        r = tracer.r
        out["bend_displacement"] = bend_displacement(r[:, ENTRY], r[:, BOTTOM], geom,
                                                     r_exit=r[:, EXIT])
    if pillows is not None:
        out["pillowing"] = pillows.result()
    if "tension" in want:
        t0 = time.perf_counter()
        ser = f["series"] if "series" in f else {}
        if "pull_force_N" in ser and "time_s" in ser:
            n = min(len(ser["time_s"]), len(ser["pull_force_N"]))
            out["tension"] = tension(
                ser["time_s"][:n], ser["pull_force_N"][:n],
                period_s=float(period) if period and arm_on else None,
                fold_length_m=(out.get("scrumple") or {}).get("length_m"),
                pull_speed_m_per_s=_speed(pu),
                pillow_events=(out.get("pillowing") or {}).get("events"),
                tilt_t_s=tilt["t"], tilt_deg=tilt["deg"])
        else:
            out["tension"] = null_result("run recorded no pull force series",
                                         ("mean_N", "std_N", "peak_frequencies_hz"))
        cost["tension"] += time.perf_counter() - t0
    if "level_hold" in want:
        out["level_hold"] = _level_hold(f, feed)
    if fields is not None:
        out["fields"] = fields.result()
    if "bed_budget" in want:
        if budget is None:
            out["bed_budget"] = null_result("run recorded no frames", ("summary",))
        else:
            ser = {**budget.series(), "surface": "line"}
            t_fill = fill_end_s(f, pulled) if len(pulled) else None
            out["bed_budget"] = {"series": ser, "summary": run_summary(ser, t_fill)}
    out["analysis_info"] = {
        "wall_s": time.perf_counter() - t_start,
        "n_frames": int(nf),
        "seconds": dict(cost),
        "analysers": sorted(want),
    }
    return json_safe(out)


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
