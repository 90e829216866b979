"""The analysers that read a run's frames, each one small pass over the same single read.

:func:`plaiting.analysis.process.process_metrics` reads every frame of a run file once and
hands it, as a :class:`FrameView`, to each pass that was asked for. A pass keeps what it
needs of the frame (``add``) and turns it into its result at the end (``result``); the
frame-by-frame work itself is in the analysers' own modules (bed_tilt.py, inner_gap.py,
bed_order.py, ...), a pass only wires the frame to them. What several passes share is made
once per frame by the driver and carried in the view: the bed's line fit (``bt``, from
:func:`~plaiting.analysis.bed_tilt.bed_tilt_frame`) and its mass-surface fit (``mt``).

A pass has:

- ``name``: the analyser's key in the result (and in ``analysis_info.seconds``);
- ``velocity(k, t)``: whether it needs frame ``k``'s velocities (read only when some pass
  does);
- ``add(view)``: take one frame;
- ``result(run, out)``: its object; ``out`` holds the results finished before it (the layer
  order reads the scrumple length, the tension the pillow events), so the driver finishes
  the passes in a fixed order.

:class:`RunInputs` is what every pass may read of the run besides its frames (geometry, tow
shape, per-segment records, the stored scenario's feed and arm, the windows in time).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import h5py
import numpy as np

from plaiting.geometry import AS_BUILT, JBoxGeometry

from .bed_budget import BudgetTracker
from .bed_budget_stats import run_summary
from .bed_mass_tilt import summarise_mass_tilt
from .bed_order import (
    LiftTracker,
    bed_depths,
    front_depths,
    inlet_column_top,
    inlet_depths,
    order_stats,
    summarise_bed_order,
)
from .bed_tilt import default_cell_m, summarise_bed_tilt
from .common import TowShape, null_result
from .inner_gap import inner_gap_frame, summarise_inner_gap
from .layer_order import layer_order
from .pillowing import PillowTracker, slipping_groups
from .scrumple import crimp_wavelength_m, summarise_scrumple, sweep_folds, sweep_windows

MIN_ORDER = 20  # segments a bed (or inlet section) needs for its order to count
SETTLE_FRACTION = 0.5  # scrumple: a sweep's tow is measured half a sweep after it ends


@dataclass
class RunInputs:
    """What the passes read of a run besides its frames. Per-segment arrays are (N,) by
    segment id; ``times`` (nf,) the frames' times (s)."""

    f: h5py.File
    geom: JBoxGeometry
    tow: TowShape
    laid: np.ndarray  # laid_time_s (s; NaN: not laid)
    pulled: np.ndarray  # pulled_time_s (s; NaN: not pulled)
    arc: np.ndarray  # arc_length_m (m)
    rest: np.ndarray  # rest_angle_rad
    feed: float | None  # m/s, the emitter's speed U
    period: float | None  # s, the arm's sweep period
    arm_on: bool
    pull_speed: float | None  # m/s, the puller's set speed V
    times: np.ndarray
    late_from: float  # s: density and stress average the frames from here
    fill_end: float | None  # s: when the box was filled (None: never)
    start_time: float = 0.0  # s: the run's start (its start state's time; 0 from empty)
    modulation_period: float = 0.0  # s: the sweep modulation's period (0: none)

    def fill_end_of_pulls(self) -> float | None:
        """The fill's end where the run pulled tow off (its record of pulls exists), else
        None: where the fields and the budget start."""
        return self.fill_end if len(self.pulled) else None


@dataclass
class FrameView:
    """Frame ``k`` at time ``t`` (s): ``ids`` (n,), ``pos`` (n, 2) m, ``ang`` (n,) rad,
    ``vel`` (n, 2) m/s or None when no pass asked for it, ``contacts`` (a callable: the
    frame's contact table or None), and the fits the driver made once: ``bt`` (line),
    ``mt`` (mass surface), each None when not made. Every pass gets the same arrays: a pass
    reads them, never writes them."""

    k: int
    t: float
    ids: np.ndarray
    pos: np.ndarray
    ang: np.ndarray
    vel: np.ndarray | None
    contacts: object
    bt: dict | None
    mt: dict | None


class FramePass:
    """A pass's shape (see the module docstring); by default it needs no velocities."""

    name = ""

    def velocity(self, k: int, t: float) -> bool:
        return False

    def add(self, v: FrameView) -> None:
        raise NotImplementedError

    def result(self, run: RunInputs, out: dict) -> dict:
        raise NotImplementedError


class TiltSeries(FramePass):
    """The bed's tilt per frame (both fits), read by bed_tilt, inner_gap and tension."""

    name = "bed_tilt"

    def __init__(self, nf: int) -> None:
        self.t, self.deg, self.h = (np.full(nf, np.nan) for _ in range(3))
        self.mass = {k: np.full(nf, np.nan) for k in ("deg", "domed", "h", "dome")}

    def add(self, v: FrameView) -> None:
        self.t[v.k] = v.t
        if v.bt is not None:
            self.deg[v.k], self.h[v.k] = v.bt["deg"], v.bt["height_m"]
        if v.mt is not None:
            m = self.mass
            m["deg"][v.k], m["domed"][v.k] = v.mt["deg"], v.mt["deg_domed"]
            m["h"][v.k], m["dome"][v.k] = v.mt["height_m"], v.mt["dome_m"]

    def result(self, run: RunInputs, out: dict) -> dict:
        m = self.mass
        res = summarise_bed_tilt(self.t, self.deg, self.h, run.fill_end)
        res.update(summarise_mass_tilt(self.t, self.deg, m["deg"], m["domed"], m["h"],
                                       m["dome"], run.fill_end))
        return res


class BudgetPass(FramePass):
    name = "bed_budget"

    def __init__(self, run: RunInputs) -> None:
        self.tracker = BudgetTracker(run.geom, run.tow, len(run.laid))

    def add(self, v: FrameView) -> None:
        mt = v.mt
        self.tracker.add(v.t, v.ids, v.pos, v.ang, None if mt is None else (
            mt["slope"], mt["intercept_m"], mt["deg"], None))  # the same fit, made once

    def result(self, run: RunInputs, out: dict) -> dict:
        ser = {**self.tracker.series(), "surface": "line"}
        t_fill = run.fill_end_of_pulls()
        return {"series": ser, "summary": run_summary(ser, t_fill)}


class InnerGapPass(FramePass):
    name = "inner_gap"

    def __init__(self, run: RunInputs, nf: int, tilt: TiltSeries) -> None:
        self.geom, self.tow, self.tilt = run.geom, run.tow, tilt
        self.gap = {k: np.full(nf, np.nan) for k in ("fb", "fo", "mx", "lg")}

    def add(self, v: FrameView) -> None:
        if not len(v.ids):
            return
        bt, g_ = v.bt, self.geom
        h_in = bt["intercept_m"] + bt["slope"] * g_.a if bt is not None else float("nan")
        g = inner_gap_frame(v.pos, v.ang, g_, self.tow, h_in)
        gap = self.gap
        gap["fb"][v.k], gap["fo"][v.k] = g["fraction_of_bend"], g["fraction_of_outlet"]
        gap["mx"][v.k], gap["lg"][v.k] = g["max_m"], g["longest_m"]

    def result(self, run: RunInputs, out: dict) -> dict:
        g, t = self.gap, self.tilt
        return summarise_inner_gap(t.t, g["fb"], g["fo"], g["mx"], g["lg"], np.isfinite(t.deg))


class PillowPass(FramePass):
    name = "pillowing"

    def __init__(self, run: RunInputs) -> None:
        self.geom, self.tow = run.geom, run.tow
        self.tracker = PillowTracker()

    def velocity(self, k: int, t: float) -> bool:
        return True

    def add(self, v: FrameView) -> None:
        bt = v.bt
        ok_bed = bt is not None and math.isfinite(bt["slope"]) and abs(bt["deg"]) >= 1.0
        self.tracker.add(v.t, slipping_groups(v.ids, v.pos, v.vel, bt["slope"],
                                              bt["intercept_m"], self.geom, self.tow)
                         if ok_bed else None)

    def result(self, run: RunInputs, out: dict) -> dict:
        return self.tracker.result()


class OrderPass(FramePass):
    """The bed's and the inlet's spatial order per frame and the lift tracker (bed_order.py);
    the layer order itself (laid vs pulled) is made from the tow records at the end."""

    name = "layer_order"

    def __init__(self, run: RunInputs) -> None:
        self.run = run
        self.lifts = LiftTracker(run.arc, default_cell_m(run.geom, run.tow))
        self.rows: list[tuple[float, float, float, float, float]] = []
        self.on_bed: list[bool] = []  # per row: measured in an outlet bed
        self.n_front = 0  # frames measured behind the tow's front for want of an outlet bed

    def add(self, v: FrameView) -> None:
        laid, geom, bt = self.run.laid, self.run.geom, v.bt
        if bt is None or not len(laid):
            return
        ids, pos = v.ids, v.pos
        ok_id = ids < len(laid)
        lt_f = laid[np.clip(ids, 0, len(laid) - 1)]
        d_bed = np.full(len(ids), np.nan)
        if math.isfinite(bt["slope"]):
            d_bed = bed_depths(pos, geom, bt["slope"], bt["intercept_m"])
        on_bed = np.count_nonzero(np.isfinite(d_bed) & ok_id) >= MIN_ORDER
        if not on_bed:  # no outlet bed: depth along the path behind the tow's front
            d_bed, _ = front_depths(pos, geom, geom.width_m)
        d_bed[~ok_id] = np.nan
        self.lifts.add(v.t, ids, d_bed)
        self.n_front += int(not on_bed)
        m = np.isfinite(d_bed)
        tau_b, inv_b, _ = order_stats(d_bed[m], lt_f[m]) if m.sum() >= MIN_ORDER else (
            math.nan, math.nan, 0)
        d_in = inlet_depths(pos, geom, geom.width_m, inlet_column_top(pos, geom))
        m = np.isfinite(d_in) & ok_id
        # the inlet fills from the top: latest-laid on top, so -laid keeps +1 = plug order
        tau_i, inv_i, _ = order_stats(d_in[m], -lt_f[m]) if m.sum() >= MIN_ORDER else (
            math.nan, math.nan, 0)
        self.rows.append((v.t, tau_b, inv_b, tau_i, inv_i))
        self.on_bed.append(bool(on_bed))

    def result(self, run: RunInputs, out: dict) -> dict:
        ell = run.tow.segment_length_m
        lo = layer_order(run.laid, run.pulled, run.arc, ell)
        feed, period = run.feed, run.period
        lo["plaiting_layer_length_m"] = feed * float(period) / 2 if feed and period else None
        sl = out.get("scrumple", {}).get("length_m")
        lo["scrumple_length_m"] = sl
        if sl is None and "scrumple" in out:
            lo["scrumple_length_m_reason"] = "not measured: " + out["scrumple"].get(
                "reason", "no scrumple length")
        lo.update(summarise_bed_order(np.array(self.rows).reshape(-1, 5), self.lifts,
                                      run.pulled, ell, sl, lo["plaiting_layer_length_m"],
                                      np.array(self.on_bed, bool), run.laid,
                                      run.start_time if run.start_time > 0 else None))
        lo["bed_order"]["frames_behind_front"] = self.n_front
        return lo


class ScrumplePass(FramePass):
    """Fold lengths of each arm sweep's tow once it has settled on the inlet bed: a sweep's
    tow is measured at the first frame ``SETTLE_FRACTION`` of a sweep after it ends."""

    name = "scrumple"

    def __init__(self, run: RunInputs) -> None:
        self.run = run
        laid, times, nf = run.laid, run.times, len(run.times)
        self.sweeps: dict[int, list[int]] = defaultdict(list)
        self.windows, self.arm_v = np.zeros((0, 2)), None
        if nf and len(laid):
            f = run.f
            ser = f["series"] if "series" in f else {}
            t_ser = ser["time_s"][:] if "time_s" in ser else np.zeros(0)
            x_ser = ser["arm_x_m"][:] if "arm_x_m" in ser else np.zeros(0)
            t_laid = float(np.nanmax(laid)) if np.isfinite(laid).any() else float("nan")
            w, self.arm_v = sweep_windows(t_ser[: len(x_ser)], x_ser[: len(t_ser)],
                                          run.period, t_laid, run.modulation_period)
            self.windows = w[w[:, 1] <= t_laid] if len(w) else w
            for s, (w0, w1) in enumerate(self.windows):
                j = int(np.searchsorted(times, w1 + SETTLE_FRACTION * (w1 - w0)))
                if j < nf:
                    self.sweeps[j].append(s)
        self.crimp = crimp_wavelength_m(run.rest, run.tow.segment_length_m)
        ell = run.tow.segment_length_m
        self.hw = max(1, int(round(self.crimp / (2 * ell)))) if math.isfinite(self.crimp) else 2
        self.per_sweep: list[dict] = []

    def velocity(self, k: int, t: float) -> bool:
        return bool(self.sweeps.get(k))

    def add(self, v: FrameView) -> None:
        if v.k not in self.sweeps:
            return
        run, ids, pos = self.run, v.ids, v.pos
        laid = run.laid
        inlet = run.geom.region_of(pos, **AS_BUILT) >= 0  # landed anywhere in the box
        if run.feed and v.vel is not None:
            inlet &= np.hypot(*v.vel.T) < 0.5 * run.feed
        for s in self.sweeps[v.k]:
            lt = laid[np.clip(ids, 0, len(laid) - 1)]
            w0, w1 = self.windows[s]
            m = inlet & (lt >= w0) & (lt < w1) & (ids < len(laid))
            d = sweep_folds(ids[m], pos[m], run.tow.segment_length_m, self.hw)
            d["t_s"], d["duration_s"] = float(w1), float(w1 - w0)
            self.per_sweep.append(d)

    def result(self, run: RunInputs, out: dict) -> dict:
        arm_v = self.arm_v
        if not run.arm_on:
            arm_v = 0.0  # the tow falls freely: windows of t_p / 2, no excess-length check
        elif arm_v is None and run.period:
            arm_v = 2.0 * run.geom.width_m / float(run.period)
        if not self.per_sweep and not len(self.windows):
            res = null_result("no arm path and no [emitter] period_s: no sweeps",
                              ("length_m", "fold_counts"))
        else:
            res = summarise_scrumple(self.per_sweep, run.feed or 0.0, arm_v or 0.0,
                                     run.geom.width_m, self.crimp)
        res["arm_enabled"] = run.arm_on
        res["arm_speed_m_per_s"] = arm_v
        return res
