"""The outlet bed's tow budget by half: where the bend delivers it, where the nip lifts it,
and what crosses between the halves.

The bed is the tow in the outlet duct between a section at ``section_m`` (default 0, where
the bend ends) and the bed's surface line (the mass-surface fit of :mod:`.bed_mass_tilt`,
frame by frame). It is split at the duct's mid-line into an inner half (x < (a + b) / 2, the
side of the bend's inner wall) and an outer half. Each segment of a frame is in one zone:

    BELOW  the bend and inlet, or the outlet under the section
    INNER  the bed's inner half
    OUTER  the bed's outer half
    ABOVE  the outlet above the surface line (the strand rising to the nip), or out of the box
    GONE   not in the frame (past the nip, or not laid yet)

Between two frames every segment moves from one zone to another (or stays), and the counts
of those moves T[from, to] make the budget exact, segment by segment:

    rise_h     = T[BELOW, h] - T[h, BELOW]                  delivered by the bend into half h
    lift_h     = T[h, ABOVE] + T[h, GONE] - T[ABOVE, h] - T[GONE, h]   lifted off half h
    transfer   = T[INNER, OUTER] - T[OUTER, INNER]          crossing the mid-line, inner to outer
    dN_INNER   = rise_INNER - lift_INNER - transfer
    dN_OUTER   = rise_OUTER - lift_OUTER + transfer

so net moves are counted: a segment that flickers across the fitted surface line (the
surface is rough on the scale of its folds) adds as much to the lift as it takes back. Each
term is given in metres of tow per second (counts x segment length / frame interval), so the
total lift compares directly with the nip's speed and the total rise with the tow pulled.

Why it answers the tilt: in a steady bed each half's count holds, so each half lifts what it
is delivered plus what crosses into it. Where the bend delivers a share of the tow to the
inner half that differs from the share the nip lifts there, the difference must cross the
mid-line inside the bed, and the bed's surface is the shape that carries that crossing. A
plug turning rigidly about the bend's centre delivers a flux proportional to the radius,
an inner share of ``(m^2 - a^2) / (b^2 - a^2)`` with m the mid-line (:func:`rigid_share`);
a uniform plug 0.5. The transfer's correlation with the tilt, frame by frame, says whether
the crossing answers the slope (tow moving downhill when one side stands higher).
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import AS_BUILT, OUTLET, JBoxGeometry

from .bed_mass_tilt import mass_tilt_frame
from .common import TowShape
from .tilt_companions import correlation
from .tilt_stats import block_mean_se

BELOW, INNER, OUTER, ABOVE, GONE = range(5)
ZONES = ("below", "inner", "outer", "above", "gone")
TERMS = ("rise_inner", "rise_outer", "lift_inner", "lift_outer", "transfer")


def rigid_share(a_m: float, b_m: float) -> float:
    """The inner half's share of the flux of a plug turning rigidly about the bend's centre
    (speed proportional to the radius r, over a <= r <= b): (m^2 - a^2) / (b^2 - a^2)."""
    m = 0.5 * (a_m + b_m)
    return (m * m - a_m * a_m) / (b_m * b_m - a_m * a_m)


def zones(position: np.ndarray, geom: JBoxGeometry, slope: float, intercept_m: float,
          section_m: float = 0.0) -> np.ndarray:
    """(n,) zone (BELOW, INNER, OUTER or ABOVE) of each segment centre of position (n, 2) m,
    for the surface line y = intercept + slope x; all BELOW or ABOVE when the line is not
    finite (no bed: nothing is in it)."""
    x, y = position[:, 0], position[:, 1]
    out = np.full(len(position), BELOW, np.int8)
    reg = geom.region_of(position, **AS_BUILT)
    out[reg < 0] = ABOVE  # out of the box: on its way to the nip
    duct = (reg == OUTLET) & (y >= section_m)
    if not (math.isfinite(slope) and math.isfinite(intercept_m)):
        out[duct] = ABOVE
        return out
    under = y <= intercept_m + slope * x
    mid = 0.5 * (geom.a + geom.b)
    out[duct & under] = np.where(x[duct & under] < mid, INNER, OUTER)
    out[duct & ~under] = ABOVE
    return out


def transitions(z0: np.ndarray, z1: np.ndarray) -> np.ndarray:
    """(5, 5) counts of segments by (zone in the first frame, zone in the second); z0, z1
    (S,) zones indexed by segment id (GONE where absent)."""
    T = np.zeros((5, 5), np.int64)
    np.add.at(T, (z0, z1), 1)
    return T


def terms(T: np.ndarray) -> dict[str, int]:
    """The budget's net moves (segments) of one interval's transition counts ``T``."""
    return {"rise_inner": int(T[BELOW, INNER] - T[INNER, BELOW]),
            "rise_outer": int(T[BELOW, OUTER] - T[OUTER, BELOW]),
            "lift_inner": int(T[INNER, ABOVE] + T[INNER, GONE] - T[ABOVE, INNER]
                              - T[GONE, INNER]),
            "lift_outer": int(T[OUTER, ABOVE] + T[OUTER, GONE] - T[ABOVE, OUTER]
                              - T[GONE, OUTER]),
            "transfer": int(T[INNER, OUTER] - T[OUTER, INNER])}


def _share(t: np.ndarray, inner: np.ndarray, outer: np.ndarray, block_s: float) -> dict:
    """The inner half's share of inner + outer over the window, with the SE of its block
    values (each block's own ratio of sums)."""
    tot = inner.sum() + outer.sum()
    out = {"share": float(inner.sum() / tot) if tot > 0 else None, "se": None,
           "n_blocks": 0}
    if not len(t):
        return out
    k = np.floor((t - t[0]) / block_s).astype(int)
    r = [inner[k == j].sum() / (inner[k == j].sum() + outer[k == j].sum())
         for j in np.unique(k) if (inner[k == j].sum() + outer[k == j].sum()) > 0
         and (k == j).sum() * 2 >= np.bincount(k).max()]  # whole blocks only
    if len(r) >= 2:
        out.update(se=float(np.std(r, ddof=1) / math.sqrt(len(r))), n_blocks=len(r))
    return out


def _block_mean(t: np.ndarray, v: np.ndarray, block_s: float) -> dict:
    """mean (of the block means), se, ci_low, ci_high, n_blocks of a series."""
    b = block_mean_se(t, v, block_s)
    return {"mean": float(np.mean(b["block_means"])) if b["block_means"] else None,
            **{k: b[k] for k in ("se", "ci_low", "ci_high", "n_blocks")}}


def mass_surface_line(position: np.ndarray, angle: np.ndarray, geom: JBoxGeometry,
                      tow: TowShape) -> tuple[float, float, float]:
    """(slope, intercept m, tilt deg) of the frame's mass-surface line (NaN: no bed)."""
    mt = mass_tilt_frame(position, angle, geom, tow)
    return mt["slope"], mt["intercept_m"], mt["deg"]


def budget_series(frames, geom: JBoxGeometry, tow: TowShape, n_segments: int,
                  section_m: float = 0.0, surface=mass_surface_line) -> dict:
    """The budget's per-interval series over consecutive frames.

    frames: iterable of (t_s, seg_id (n,), position (n, 2) m, angle (n,) rad) in time order;
    n_segments: S, the run's segment count (ids < S); ``surface(position, angle, geom, tow)``
    gives a frame's surface line as (slope, intercept m, tilt deg), by default
    :func:`mass_surface_line`. An interval whose either frame has no bed surface is
    skipped. Returns ``t_s`` (K,), the intervals' end times; each of :data:`TERMS` as (K,)
    metres of tow per second; ``dn_inner``, ``dn_outer`` (K,) m/s, the halves' count changes;
    ``tilt_deg`` (K,), the mass-surface tilt, mean of the interval's two frames; and
    ``closure_m_per_s``, the largest |dN - (rise - lift -+ transfer)| of any interval (zero:
    the accounting is exact), ``section_m`` and ``rigid_share``.
    """
    L = tow.segment_length_m
    prev = None
    rows: list[tuple] = []
    worst = 0.0
    for t, ids, pos, ang in frames:
        slope, intercept, deg = surface(pos, ang, geom, tow)
        z = np.full(n_segments, GONE, np.int8)
        ok = math.isfinite(slope)
        if ok:
            z[np.asarray(ids, np.int64)] = zones(pos, geom, slope, intercept, section_m)
        if prev is not None and prev[2] and ok:
            T = transitions(prev[1], z)
            d = terms(T)
            dn_i = int((z == INNER).sum() - (prev[1] == INNER).sum())
            dn_o = int((z == OUTER).sum() - (prev[1] == OUTER).sum())
            worst = max(worst, abs(dn_i - (d["rise_inner"] - d["lift_inner"] - d["transfer"])),
                        abs(dn_o - (d["rise_outer"] - d["lift_outer"] + d["transfer"])))
            dt = float(t) - prev[0]
            rows.append((float(t), *(d[k] * L / dt for k in TERMS), dn_i * L / dt,
                         dn_o * L / dt, 0.5 * (prev[3] + deg)))
        prev = (float(t), z, ok, deg)
    R = np.array(rows, dtype=float).reshape(-1, 9)
    return {"t_s": R[:, 0], **{k: R[:, 1 + j] for j, k in enumerate(TERMS)},
            "dn_inner": R[:, 6], "dn_outer": R[:, 7], "tilt_deg": R[:, 8],
            "section_m": float(section_m), "closure_m_per_s": worst * L,
            "rigid_share": rigid_share(geom.a, geom.b)}


SERIES = ("t_s", *TERMS, "dn_inner", "dn_outer", "tilt_deg")


def summarise(series: dict, lo: float = -math.inf, hi: float = math.inf,
              block_s: float = 5.0) -> dict:
    """The budget over the intervals ending in [lo, hi] of :func:`budget_series`' output
    (or the same keys as lists, from a ledger entry). Returns the series cut to the window
    (arrays) and:

    - ``mean``: per term (and ``dn_*``), the mean of its block means, its SE and 95 %
      interval (:func:`~.tilt_stats.block_mean_se`);
    - ``rise_inner_share``, ``lift_inner_share``: the inner half's share of the rise and of
      the lift, with block SEs; ``rigid_share`` and 0.5 to set beside them;
    - ``transfer_vs_tilt``: the frame-by-frame correlation of the transfer with the tilt
      (with Bretherton's N_eff) and the least-squares slope (m/s per degree) with its SE
      on N_eff;
    - ``n_intervals``, ``closure_m_per_s``, ``section_m``.
    """
    t = np.asarray(series["t_s"], float)
    w = (t >= lo - 1e-9) & (t <= hi + 1e-9)
    out = {k: np.asarray(series[k], float)[w] for k in SERIES}
    out.update({k: series.get(k) for k in ("section_m", "closure_m_per_s", "rigid_share")})
    out["n_intervals"] = int(w.sum())
    tt = out["t_s"]
    out["mean"] = {k: _block_mean(tt, out[k], block_s)
                   for k in (*TERMS, "dn_inner", "dn_outer")}
    out["rise_inner_share"] = _share(tt, out["rise_inner"], out["rise_outer"], block_s)
    out["lift_inner_share"] = _share(tt, out["lift_inner"], out["lift_outer"], block_s)
    out["transfer_vs_tilt"] = transfer_vs_tilt(out["tilt_deg"], out["transfer"])
    return out


def bed_budget(frames, geom: JBoxGeometry, tow: TowShape, n_segments: int,
               section_m: float = 0.0, block_s: float = 5.0, surface=mass_surface_line
               ) -> dict:
    """:func:`summarise` of :func:`budget_series` over all the frames given."""
    return summarise(budget_series(frames, geom, tow, n_segments, section_m, surface),
                     block_s=block_s)


def as_lists(series: dict) -> dict:
    """:func:`budget_series`' output as plain lists (NaN as None), for a ledger entry."""
    from plaiting.jsonsafe import json_safe

    return json_safe({k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in series.items()})


def run_file_series(f, section_m: float = 0.0, lo: float = -math.inf,
                    hi: float = math.inf) -> dict:
    """:func:`budget_series` of an open run file's frames in [lo, hi]."""
    geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
    tow = TowShape.from_attrs(f["tow"].attrs)
    fr = f["frames"]
    t, start, count = fr["time_s"][:], fr["start"][:], fr["count"][:]

    def frames():
        for k in np.nonzero((t >= lo - 1e-9) & (t <= hi + 1e-9))[0]:
            s, c = int(start[k]), int(count[k])
            yield (float(t[k]), fr["seg_id"][s: s + c].astype(np.int64),
                   fr["position_m"][s: s + c].astype(np.float64),
                   fr["angle_rad"][s: s + c].astype(np.float64))

    return budget_series(frames(), geom, tow, len(f["tow/laid_time_s"]), section_m)


def transfer_vs_tilt(tilt_deg: np.ndarray, transfer: np.ndarray) -> dict:
    """How the mid-line crossing answers the tilt: r (with its N_eff interval,
    :func:`~.tilt_companions.correlation`) and the slope d(transfer)/d(tilt) in m/s per
    degree with its SE on N_eff - 2. A negative slope is downhill creep: with the inner side
    higher (tilt < 0) more tow crosses to the outer half."""
    x, y = np.asarray(tilt_deg, float), np.asarray(transfer, float)
    ok = np.isfinite(x) & np.isfinite(y)
    out = {**correlation(x[ok], y[ok]), "slope": None, "slope_se": None}
    if ok.sum() < 4 or np.std(x[ok]) == 0:
        return out
    k, c = np.polyfit(x[ok], y[ok], 1)
    res = y[ok] - (k * x[ok] + c)
    n_eff = out.get("n_eff") or ok.sum()
    if n_eff > 3:
        out["slope"] = float(k)
        out["slope_se"] = float(np.std(res, ddof=2) / (np.std(x[ok]) * math.sqrt(n_eff - 2)))
    return out


__all__ = ["BELOW", "INNER", "OUTER", "ABOVE", "GONE", "ZONES", "TERMS", "SERIES",
           "rigid_share", "zones", "transitions", "terms", "mass_surface_line",
           "budget_series", "summarise", "bed_budget", "as_lists", "run_file_series",
           "transfer_vs_tilt"]
