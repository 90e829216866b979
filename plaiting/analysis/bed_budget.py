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

This module counts the budget (:class:`BudgetTracker`, :func:`budget_series`); its
statistics over a window are :mod:`.bed_budget_stats`.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import AS_BUILT, OUTLET, JBoxGeometry

from .bed_mass_tilt import mass_tilt_frame
from .common import TowShape

BELOW, INNER, OUTER, ABOVE, GONE = range(5)
ZONES = ("below", "inner", "outer", "above", "gone")
TERMS = ("rise_inner", "rise_outer", "lift_inner", "lift_outer", "transfer")


def rigid_share(a_m: float, b_m: float) -> float:
    """The inner half's share of the flux of a plug turning rigidly about the bend's centre
    (speed proportional to the radius r, over a <= r <= b): (m^2 - a^2) / (b^2 - a^2)."""
    m = 0.5 * (a_m + b_m)
    return (m * m - a_m * a_m) / (b_m * b_m - a_m * a_m)


def zones(position: np.ndarray, geom: JBoxGeometry, slope: float, intercept_m: float,
          section_m: float = 0.0, columns: tuple | None = None) -> np.ndarray:
    """(n,) zone (BELOW, INNER, OUTER or ABOVE) of each segment centre of position (n, 2) m,
    for the surface line y = intercept + slope x, or, given ``columns`` = (x (nx,), y (nx,))
    m, the surface heights by column (linear between column centres, NaN columns left out);
    all BELOW or ABOVE when the line is not finite (no bed: nothing is in it)."""
    x, y = position[:, 0], position[:, 1]
    out = np.full(len(position), BELOW, np.int8)
    reg = geom.region_of(position, **AS_BUILT)
    out[reg < 0] = ABOVE  # out of the box: on its way to the nip
    duct = (reg == OUTLET) & (y >= section_m)
    if not (math.isfinite(slope) and math.isfinite(intercept_m)):
        out[duct] = ABOVE
        return out
    top = intercept_m + slope * x
    if columns is not None:
        cx, cy = (np.asarray(v, float) for v in columns)
        ok = np.isfinite(cy)
        if ok.sum() >= 2:
            top = np.interp(x, cx[ok], cy[ok])
    under = y <= top
    mid = 0.5 * (geom.a + geom.b)
    out[duct & under] = np.where(x[duct & under] < mid, INNER, OUTER)
    out[duct & ~under] = ABOVE
    return out


def transitions(z0: np.ndarray, z1: np.ndarray, n_zones: int = 5) -> np.ndarray:
    """(n_zones, n_zones) counts of segments by (zone in the first frame, zone in the
    second); z0, z1 (S,) zone codes < n_zones indexed by segment id (GONE, or the profile's
    last code, where absent)."""
    code = z0.astype(np.int64) * n_zones + z1
    return np.bincount(code, minlength=n_zones * n_zones).reshape(n_zones, n_zones)


def terms(T: np.ndarray) -> dict[str, int]:
    """The budget's net moves (segments) of one interval's transition counts ``T``."""
    return {"rise_inner": int(T[BELOW, INNER] - T[INNER, BELOW]),
            "rise_outer": int(T[BELOW, OUTER] - T[OUTER, BELOW]),
            "lift_inner": int(T[INNER, ABOVE] + T[INNER, GONE] - T[ABOVE, INNER]
                              - T[GONE, INNER]),
            "lift_outer": int(T[OUTER, ABOVE] + T[OUTER, GONE] - T[ABOVE, OUTER]
                              - T[GONE, OUTER]),
            "transfer": int(T[INNER, OUTER] - T[OUTER, INNER])}


def mass_surface_line(position: np.ndarray, angle: np.ndarray, geom: JBoxGeometry,
                      tow: TowShape) -> tuple[float, float, float, None]:
    """(slope, intercept m, tilt deg, None) of the frame's mass-surface line (NaN: no bed):
    the bed ends at the fitted line."""
    mt = mass_tilt_frame(position, angle, geom, tow)
    return mt["slope"], mt["intercept_m"], mt["deg"], None


def mass_surface_columns(position: np.ndarray, angle: np.ndarray, geom: JBoxGeometry,
                         tow: TowShape) -> tuple[float, float, float, tuple]:
    """As :func:`mass_surface_line`, with the mass surface's own column heights as the
    bed's top ((x, y) of its columns): a dome's crown and flanks are then in the bed where
    the line would cut them."""
    mt = mass_tilt_frame(position, angle, geom, tow)
    return mt["slope"], mt["intercept_m"], mt["deg"], (mt["surface_x_m"], mt["surface_y_m"])


SURFACES = {"line": mass_surface_line, "columns": mass_surface_columns}


def bin_codes(z: np.ndarray, x_m: np.ndarray, geom: JBoxGeometry, n_bins: int) -> np.ndarray:
    """(n,) profile code of each segment of zone ``z`` (n,) at x (n,) m: the bed's segments by
    bin across the duct (0 .. n_bins - 1, equal widths from the inner wall), BELOW as
    n_bins, ABOVE as n_bins + 1, GONE as n_bins + 2."""
    edges = np.linspace(geom.a, geom.b, n_bins + 1)
    b = np.clip(np.searchsorted(edges, x_m, side="right") - 1, 0, n_bins - 1)
    out = np.where(z == BELOW, n_bins, np.where(z == ABOVE, n_bins + 1, n_bins + 2))
    bed = (z == INNER) | (z == OUTER)
    out[bed] = b[bed]
    return out.astype(np.int16)


def profile_terms(c0: np.ndarray, c1: np.ndarray, n_bins: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(rise, lift, dN) per bin (n_bins,) in segments, from the profile codes of one
    interval's two frames (S,) (:func:`bin_codes`): rise and lift net as the halves' are.
    The lateral flux across the edge after bin j (inner to outer) is then
    ``cumsum(rise - lift - dN)[j]``: the bins' own balance, with none through the walls."""
    T = transitions(c0, c1, n_bins + 3)
    below, above, gone = n_bins, n_bins + 1, n_bins + 2
    j = np.arange(n_bins)
    rise = T[below, j] - T[j, below]
    lift = T[j, above] + T[j, gone] - T[above, j] - T[gone, j]
    dn = T[:, j].sum(axis=0) - T[j, :].sum(axis=1)
    return rise, lift, dn


class BudgetTracker:
    """:func:`budget_series` one frame at a time, for a loop that reads each frame once (the
    process analysers', :mod:`.process`). Arguments as :func:`budget_series`'."""

    def __init__(self, geom: JBoxGeometry, tow: TowShape, n_segments: int,
                 section_m: float = 0.0, surface=mass_surface_line, n_bins: int = 6) -> None:
        if n_bins < 2 or n_bins % 2:
            raise ValueError(f"n_bins must be even and at least 2, not {n_bins}")
        self.geom, self.tow, self.n, self.section_m = geom, tow, int(n_segments), section_m
        self.surface, self.n_bins = surface, n_bins
        self.prev: tuple | None = None
        self.rows: list[tuple] = []
        self.prof: list[np.ndarray] = []
        self.worst = 0

    def add(self, t: float, ids: np.ndarray, pos: np.ndarray, ang: np.ndarray,
            fit: tuple | None = None) -> None:
        """One frame: seg_id (n,), position (n, 2) m, angle (n,) rad; ``fit``, the frame's
        surface as ``surface`` would give it, where the caller has it already."""
        geom, nb = self.geom, self.n_bins
        slope, intercept, deg, cols = fit if fit is not None else self.surface(
            pos, ang, geom, self.tow)
        z = np.full(self.n, GONE, np.int8)
        c = np.full(self.n, nb + 2, np.int16)
        ok = math.isfinite(slope)
        if ok:
            ids = np.asarray(ids, np.int64)
            z[ids] = zones(pos, geom, slope, intercept, self.section_m, cols)
            c[ids] = bin_codes(z[ids], pos[:, 0], geom, nb)
        prev = self.prev
        if prev is not None and prev[2] and ok:
            d = terms(transitions(prev[1], z))
            dn_i = int((z == INNER).sum() - (prev[1] == INNER).sum())
            dn_o = int((z == OUTER).sum() - (prev[1] == OUTER).sum())
            rise_b, lift_b, dn_b = profile_terms(prev[4], c, nb)
            flux = np.cumsum(rise_b - lift_b - dn_b)
            self.worst = max(
                self.worst, abs(dn_i - (d["rise_inner"] - d["lift_inner"] - d["transfer"])),
                abs(dn_o - (d["rise_outer"] - d["lift_outer"] + d["transfer"])),
                abs(int(flux[-1])), abs(int(flux[nb // 2 - 1]) - d["transfer"]))
            L, dt = self.tow.segment_length_m, float(t) - prev[0]
            self.rows.append((float(t), *(d[k] * L / dt for k in TERMS), dn_i * L / dt,
                              dn_o * L / dt, 0.5 * (prev[3] + deg), dt))
            self.prof.append(np.concatenate([rise_b, lift_b, dn_b]))
        self.prev = (float(t), z, ok, deg, c)

    def series(self) -> dict:
        """The series so far, as :func:`budget_series` returns them."""
        nb, L = self.n_bins, self.tow.segment_length_m
        R = np.array(self.rows, dtype=float).reshape(-1, 10)
        P = np.array(self.prof, dtype=np.int64).reshape(-1, 3 * nb)
        return {"t_s": R[:, 0], **{k: R[:, 1 + j] for j, k in enumerate(TERMS)},
                "dn_inner": R[:, 6], "dn_outer": R[:, 7], "tilt_deg": R[:, 8],
                "dt_s": R[:, 9],
                "rise_bins": P[:, :nb], "lift_bins": P[:, nb: 2 * nb], "dn_bins": P[:, 2 * nb:],
                "bin_edges_m": np.linspace(self.geom.a, self.geom.b, nb + 1),
                "segment_length_m": float(L),
                "section_m": float(self.section_m), "closure_m_per_s": self.worst * L,
                "rigid_share": rigid_share(self.geom.a, self.geom.b)}


def budget_series(frames, geom: JBoxGeometry, tow: TowShape, n_segments: int,
                  section_m: float = 0.0, surface=mass_surface_line,
                  n_bins: int = 6) -> dict:
    """The budget's per-interval series over consecutive frames.

    frames: iterable of (t_s, seg_id (n,), position (n, 2) m, angle (n,) rad) in time order;
    n_segments: S, the run's segment count (ids < S); ``surface(position, angle, geom, tow)``
    gives a frame's surface as (slope, intercept m, tilt deg, columns or None), by default
    :func:`mass_surface_line` (:data:`SURFACES`). An interval whose either frame has no bed
    surface is skipped. Returns:

    - ``t_s`` (K,), the intervals' end times, and ``dt_s`` (K,) their lengths;
    - each of :data:`TERMS` as (K,) metres of tow per second, and ``dn_inner``,
      ``dn_outer`` (K,) m/s, the halves' count changes;
    - ``tilt_deg`` (K,), the mass-surface tilt, the mean of the interval's two frames;
    - ``closure_m_per_s``: the largest miss of any interval of the accounting's identities
      (zero: it is exact): each half's dN = rise - lift -+ transfer, no lateral flux
      through the walls, the profile's flux at the mid-line equal to the transfer counted
      directly;
    - ``section_m`` and ``rigid_share``.

    The profile across the duct, in ``n_bins`` equal bins (even, so the mid-line is an
    edge): ``rise_bins``, ``lift_bins``, ``dn_bins`` (K, n_bins) segment counts per interval,
    ``bin_edges_m`` (n_bins + 1,) and ``segment_length_m`` to turn counts into m/s
    (:func:`.bed_budget_stats.profile`).
    """
    tracker = BudgetTracker(geom, tow, n_segments, section_m, surface, n_bins)
    for t, ids, pos, ang in frames:
        tracker.add(t, ids, pos, ang)
    return tracker.series()


def as_lists(series: dict) -> dict:
    """:func:`budget_series`' output as plain lists (NaN as None), for a ledger entry."""
    from plaiting.jsonsafe import json_safe

    return json_safe({k: (v.tolist() if isinstance(v, np.ndarray) else v)
                      for k, v in series.items()})


def run_file_series(f, section_m: float = 0.0, lo: float = -math.inf,
                    hi: float = math.inf, surface: str = "line") -> dict:
    """:func:`budget_series` of an open run file's frames in [lo, hi]; ``surface``: a key of
    :data:`SURFACES` (the bed's top: the fitted line, or the surface's own columns)."""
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

    out = budget_series(frames(), geom, tow, len(f["tow/laid_time_s"]), section_m,
                        SURFACES[surface])
    out["surface"] = surface
    return out


__all__ = ["BELOW", "INNER", "OUTER", "ABOVE", "GONE", "ZONES", "TERMS", "rigid_share",
           "zones", "transitions", "terms", "bin_codes", "profile_terms", "mass_surface_line",
           "mass_surface_columns", "SURFACES", "BudgetTracker", "budget_series", "as_lists",
           "run_file_series"]
