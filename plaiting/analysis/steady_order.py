"""Layer order, dislocations and tension over a run's steady bed only (the frames after a time).

``jbox analyse`` gives the layer-order figures over the whole run, from the first pull-off
on, and a run started from empty spends most of its frames filling (no outlet bed: then the
order is measured behind the tow's front). This module measures the same figures over the
frames from ``from_s`` on (the end of the fill, say), with the same definitions and the same
surface (the grid estimator's line, :mod:`plaiting.analysis.bed_tilt`) as
:mod:`plaiting.analysis.bed_order`:

- per frame, Kendall's tau between depth below the bed surface and laid time (+1: plug order)
  and the fraction of inverted pairs, for the outlet bed and for a w-tall section of the inlet
  column (sign turned there, so +1 is again plug order); mean, std and the standard error of
  the mean from 5 s block means (:func:`plaiting.analysis.tilt_stats.block_mean_se`);
- for the segments pulled off at or after ``from_s``: lift depth (depth below the surface
  when last seen in the bed) and out-of-sequence length (tow, in laid order, between it and
  the nearest surface tow), with the quanta of the study group (fold length, U t_p / 2);
- the pull force over the same time, with the pillows (slip events of the run's
  ``pillowing``) and tilt excursions (grid estimator) that start in it.

:func:`steady_from_run` does it for an open run file and its ``jbox analyse --json`` result
(docs/tilt_estimator.md, "Layer order and dislocations on the steady bed").

A segment pulled right after ``from_s`` was last seen in the bed in an earlier frame; the
tracker is fed from ``from_s`` on, so such a segment counts only if a steady frame saw it.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import JBoxGeometry
from plaiting.scenario_stored import stored_tables

from .bed_order import (
    LiftTracker,
    bed_depths,
    inlet_column_top,
    inlet_depths,
    order_stats,
    summarise_bed_order,
)
from .bed_tilt import bed_tilt_frame, default_cell_m
from .common import TowShape
from .tension import tension
from .tilt_stats import block_mean_se

MIN_ORDER = 20  # segments a bed (or inlet section) needs for its order to count


def _series_stats(t: np.ndarray, v: np.ndarray) -> dict:
    ok = np.isfinite(v)
    b = block_mean_se(t, v, 5.0)
    return {"mean": float(v[ok].mean()) if ok.any() else None,
            "std": float(v[ok].std(ddof=1)) if ok.sum() > 1 else None,
            "se_block": b["se"], "n_blocks": b["n_blocks"], "n_frames": int(ok.sum())}


def steady_order(frames, geom: JBoxGeometry, tow: TowShape, laid_s: np.ndarray,
                 pulled_s: np.ndarray, arc_m: np.ndarray, from_s: float,
                 scrumple_m: float | None = None, layer_m: float | None = None) -> dict:
    """Bed and inlet order, lift depth and out-of-sequence lengths over steady frames.

    frames: iterable of (t_s, seg_id (n,), position (n, 2), angle (n,)) at t >= from_s, in
    time order; laid_s, pulled_s, arc_m (S,) per segment id (NaN: not yet). Returns the keys
    of :func:`plaiting.analysis.bed_order.summarise_bed_order` (lift and out-of-sequence over
    the segments pulled at or after from_s) plus ``bed_tau``, ``bed_inverted``,
    ``inlet_tau``, ``inlet_inverted`` with block standard errors, and ``tilt_t_s`` /
    ``tilt_deg`` (the grid estimator's series over the same frames).
    """
    laid_s = np.asarray(laid_s, float)
    lifts = LiftTracker(arc_m, default_cell_m(geom, tow))
    rows, tilt_t, tilt_d = [], [], []
    for t, ids, pos, ang in frames:
        bt = bed_tilt_frame(pos, ang, geom, tow)
        tilt_t.append(t)
        tilt_d.append(bt["deg"])
        ok_id = ids < len(laid_s)
        lt = laid_s[np.clip(ids, 0, len(laid_s) - 1)]
        d_bed = np.full(len(ids), np.nan)
        if math.isfinite(bt["slope"]):
            d_bed = bed_depths(pos, geom, bt["slope"], bt["intercept_m"])
        d_bed[~ok_id] = np.nan
        lifts.add(t, ids, d_bed)
        m = np.isfinite(d_bed)
        tau_b, inv_b, _ = (order_stats(d_bed[m], lt[m]) if m.sum() >= MIN_ORDER
                           else (math.nan, math.nan, 0))
        d_in = inlet_depths(pos, geom, geom.width_m, inlet_column_top(pos, geom))
        m = np.isfinite(d_in) & ok_id
        tau_i, inv_i, _ = (order_stats(d_in[m], -lt[m]) if m.sum() >= MIN_ORDER
                           else (math.nan, math.nan, 0))
        rows.append((t, tau_b, inv_b, tau_i, inv_i))
    rows = np.array(rows, dtype=float).reshape(-1, 5)
    pulled = np.asarray(pulled_s, float)
    late = np.where(pulled >= from_s, pulled, np.nan)  # only what the steady bed let go
    out = summarise_bed_order(rows, lifts, late, tow.segment_length_m, scrumple_m, layer_m)
    for j, name in ((1, "bed_tau"), (2, "bed_inverted"), (3, "inlet_tau"),
                    (4, "inlet_inverted")):
        out[name] = _series_stats(rows[:, 0], rows[:, j])
    out["from_s"] = float(from_s)
    out["n_frames"] = int(len(rows))
    out["n_pulled"] = int(np.count_nonzero(np.isfinite(late)))
    out["tilt_t_s"], out["tilt_deg"] = np.array(tilt_t), np.array(tilt_d)
    return out


def steady_tension(t_s, force_N, from_s: float, tilt_t_s, tilt_deg,
                   pillow_events: list[dict] | None, **kw) -> dict:
    """:func:`plaiting.analysis.tension.tension` over the samples at t >= from_s, with the
    pillows that start then; ``kw`` go to it (period_s, fold_length_m, pull_speed_m_per_s)."""
    t, f = np.asarray(t_s, float), np.asarray(force_N, float)
    m = t >= from_s
    ev = [e for e in (pillow_events or []) if e.get("t_start_s", -1.0) >= from_s]
    return tension(t[m], f[m], pillow_events=ev, tilt_t_s=np.asarray(tilt_t_s, float),
                   tilt_deg=np.asarray(tilt_deg, float), **kw)


def steady_from_run(f, metrics: dict, from_s: float | None = None) -> dict:
    """:func:`steady_order` and :func:`steady_tension` over an open run file's frames from
    ``from_s`` (default: the end of its fill, :func:`plaiting.analysis.process.fill_end_s`).

    ``metrics``: the run's ``jbox analyse --json`` result (its scrumple length, layer length,
    pillows and the scenario's arm period and pull speed are used). Returns {"order": ...,
    "tension": ..., "from_s": ...}; the order's tilt series are dropped (plain JSON).
    """
    from .process import fill_end_s

    tg, se, fr = f["tow"], f["series"], f["frames"]
    pulled = tg["pulled_time_s"][:]
    t0 = fill_end_s(f, pulled) if from_s is None else float(from_s)
    if t0 is None:
        raise ValueError("the box never filled: give from_s")
    geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
    tow = TowShape.from_attrs(f["tow"].attrs)
    t, start, count = fr["time_s"][:], fr["start"][:], fr["count"][:]

    def frames():
        for k in np.nonzero(t >= t0)[0]:
            s, c = int(start[k]), int(count[k])
            yield (float(t[k]), fr["seg_id"][s: s + c].astype(np.int64),
                   fr["position_m"][s: s + c].astype(np.float64),
                   fr["angle_rad"][s: s + c].astype(np.float64))

    lo = metrics.get("layer_order") or {}
    order = steady_order(frames(), geom, tow, tg["laid_time_s"][:], pulled,
                         tg["arc_length_m"][:], t0, lo.get("scrumple_length_m"),
                         lo.get("plaiting_layer_length_m"))
    sc = stored_tables(f.attrs)
    em, pu = sc.get("emitter", {}), sc.get("puller", {})
    period = em.get("period_s") if em.get("enabled", True) else None
    pull = pu.get("speed_m_per_min")
    n = min(len(se["time_s"]), len(se["pull_force_N"]))
    ten = steady_tension(se["time_s"][:n], se["pull_force_N"][:n], t0, order.pop("tilt_t_s"),
                         order.pop("tilt_deg"), (metrics.get("pillowing") or {}).get("events"),
                         period_s=float(period) if period else None,
                         fold_length_m=(metrics.get("scrumple") or {}).get("length_m"),
                         pull_speed_m_per_s=float(pull) / 60.0 if pull else None)
    return {"from_s": t0, "order": order, "tension": ten}


__all__ = ["steady_order", "steady_tension", "steady_from_run"]
