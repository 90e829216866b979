"""Box snapshots for a report: the J-box at a few times, drawn to scale and labelled.

Each panel shows the wall faces (black), every segment as a line from its centre along its
axis coloured by the time it was laid, and what a plant engineer looks for: where the tow
comes in (inlet) and leaves (outlet), the plaiting arm's feed point at that moment, the
pull-off nip, a scale bar in metres, and axes in metres (origin at the bend centre). The
panels are cropped to the box and the arm, so little of the figure is blank.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from plaiting.report.html import mpl, no_data, save_figure
from plaiting.scenario_sections import NO_TOW_SEGMENT_LENGTH_M

N_SNAPSHOTS = 4


def snapshot_frames(times_s: np.ndarray, want: list[float] | None) -> list[int]:
    """Frames nearest the wanted times, or N_SNAPSHOTS spread over the run (the last one
    included)."""
    if len(times_s) == 0:
        return []
    if want:
        return sorted({int(np.argmin(np.abs(times_s - t))) for t in want})
    k = min(N_SNAPSHOTS, len(times_s))
    return sorted({int(round(x)) for x in np.linspace(0, len(times_s) - 1, k + 1)[1:]})


def _scale_bar_m(span_m: float) -> float:
    """A round bar length near a fifth of the span: 1, 2 or 5 x 10^k m."""
    raw = span_m / 5.0
    k = math.floor(math.log10(raw))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**k >= raw:
            return m * 10**k
    return 10.0 ** (k + 1)


def _bar_label(m: float) -> str:
    return f"{m * 100:g} cm" if m < 1 else f"{m:g} m"


def box_marks(g: dict, scenario: dict) -> dict:
    """Label positions (m) from the geometry attrs and the stored scenario: inlet and outlet
    mouths, the feed-point height, the nip (None without a puller)."""
    a, w = float(g["inner_radius_m"]), float(g["width_m"])
    b = a + w
    h, H = float(g["inlet_height_m"]), float(g["outlet_height_m"])
    em, pu = scenario.get("emitter") or {}, scenario.get("puller") or {}
    nip = None
    if pu and pu.get("enabled", True):
        nip = (0.5 * (a + b) + float(pu.get("nip_offset_m", 0.0)),
               H + float(pu.get("nip_height_m", 0.1)))
    return {"a": a, "b": b, "h": h, "H": H,
            "inlet": (-0.5 * (a + b), h), "outlet": (0.5 * (a + b), H),
            "arm_y": h + float(em.get("drop_height_m", 0.05)) if em else None, "nip": nip}


def fig_snapshots(f, out: Path, times: list[float] | None, scenario: dict
                  ) -> tuple[dict, str | None]:
    """snapshots.png of open run file ``f``; returns (numbers, note or None)."""
    from matplotlib.collections import LineCollection
    from mpl_toolkits.axes_grid1.anchored_artists import AnchoredSizeBar

    plt = mpl()
    fr = f["frames"]
    t_all = fr["time_s"][:] if "time_s" in fr else np.zeros(0)
    ks = snapshot_frames(t_all, times)
    laid = f["tow/laid_time_s"][:] if "tow" in f and "laid_time_s" in f["tow"] else np.zeros(0)
    ell = (float(f["tow"].attrs.get("segment_length_m", NO_TOW_SEGMENT_LENGTH_M)) if "tow" in f
           else NO_TOW_SEGMENT_LENGTH_M)
    walls = {n: ds[:] for n, ds in f["geometry/walls"].items()} if "geometry/walls" in f else {}
    ser_t = f["series/time_s"][:] if "series/time_s" in f else np.zeros(0)
    arm_x = f["series/arm_x_m"][:] if "series/arm_x_m" in f else np.zeros(0)
    g = dict(f["geometry"].attrs) if "geometry" in f else {}
    marks = box_marks(g, scenario) if "width_m" in g else None
    # crop: the walls, the feed point and the nip, plus a margin for the labels
    pts = np.concatenate(list(walls.values())) if walls else np.zeros((1, 2))
    x0, x1 = float(pts[:, 0].min()), float(pts[:, 0].max())
    y0, y1 = float(pts[:, 1].min()), float(pts[:, 1].max())
    if marks is not None:
        y1 = max(y1, marks["arm_y"] or y1, marks["nip"][1] if marks["nip"] else y1)
    pad = 0.06 * max(x1 - x0, y1 - y0)
    xlim, ylim = (x0 - pad, x1 + pad), (y0 - pad, y1 + 2.2 * pad)
    n = max(1, len(ks))
    aspect = (ylim[1] - ylim[0]) / (xlim[1] - xlim[0])
    pw = 3.3
    fig, axes = plt.subplots(1, n, figsize=(pw * n + 0.9, pw * aspect + 0.7), squeeze=False,
                             sharey=True, layout="constrained")
    vmax = float(np.nanmax(laid)) if np.isfinite(laid).any() else 1.0
    shown, lc = [], None
    bar = _scale_bar_m(x1 - x0)
    for i, (ax, k) in enumerate(zip(axes[0], ks or [None], strict=False)):
        for p in walls.values():
            ax.plot(p[:, 0], p[:, 1], color="k", lw=1.2)
        ax.set_aspect("equal")
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        ax.set_xlabel("x (m)", fontsize=8)
        if i == 0:
            ax.set_ylabel("y (m), from the bend centre", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.add_artist(AnchoredSizeBar(ax.transData, bar, _bar_label(bar), "lower center",
                                      pad=0.3, frameon=False, size_vertical=0.0025 * (y1 - y0),
                                      fontproperties={"size": 7}))
        if marks is not None:
            _label_marks(ax, marks)
        if k is None:
            no_data(ax, "no frames in the file")
            continue
        s, c = int(fr["start"][k]), int(fr["count"][k])
        ids = fr["seg_id"][s : s + c].astype(np.int64)
        pos = fr["position_m"][s : s + c].astype(np.float64)
        ang = fr["angle_rad"][s : s + c].astype(np.float64)
        half = 0.5 * ell * np.stack([np.cos(ang), np.sin(ang)], axis=1)
        segs = np.stack([pos - half, pos + half], axis=1)
        colour = laid[np.clip(ids, 0, len(laid) - 1)] if len(laid) else np.zeros(len(ids))
        lc = LineCollection(segs, array=colour, cmap="viridis", linewidths=1.0)
        lc.set_clim(0.0, vmax)
        ax.add_collection(lc)
        if marks is not None and marks["arm_y"] is not None and len(ser_t):
            xa = float(arm_x[min(np.searchsorted(ser_t, t_all[k]), len(arm_x) - 1)])
            if math.isfinite(xa):
                ax.plot([xa], [marks["arm_y"]], "v", color="C3", ms=6)
                ax.annotate("arm", (xa, marks["arm_y"]), (0, 5), textcoords="offset points",
                            ha="center", va="bottom", fontsize=7, color="C3")
        ax.set_title(f"t = {t_all[k]:.1f} s, {c} segments", fontsize=9)
        shown.append({"frame": k, "time_s": float(t_all[k]), "n_segments": c})
    if lc is not None:
        fig.colorbar(lc, ax=axes[0].tolist(), shrink=0.8, label="lay time (s)", pad=0.01)
    save_figure(fig, out / "snapshots.png", tight=False)  # laid out by "constrained"
    return {"snapshots": shown, "scale_bar_m": bar}, None if shown else "no frames: no snapshots"


def _label_marks(ax, m: dict) -> None:
    kw = {"fontsize": 7, "ha": "center", "color": "0.25"}
    ax.annotate("inlet", m["inlet"], (0, -9), textcoords="offset points", va="top", **kw)
    ax.annotate("outlet", m["outlet"], (0, -9), textcoords="offset points", va="top", **kw)
    if m["nip"] is not None:
        ax.plot([m["nip"][0]], [m["nip"][1]], "s", color="C1", ms=5)
        ax.annotate("nip", m["nip"], (0, 5), textcoords="offset points", va="bottom",
                    **{**kw, "color": "C1"})


__all__ = ["fig_snapshots", "snapshot_frames", "box_marks", "N_SNAPSHOTS"]
