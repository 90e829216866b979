"""Pillowing: tow slipping or rolling down a tilted outlet bed.

When the outlet bed tilts, tow on its surface can roll down the slope and form a "pillow"
(as the study group described it), which snags when it is pulled off. In a frame with a tilted bed
(|tilt| at least ``min_tilt_deg``, the surface line from bed_tilt.py), the analyser takes the
segments in the outlet duct at or above ``band_m`` below the surface, and their velocity
relative to the column (the median velocity of the outlet segments below that band). A segment
slips when its relative velocity along the downhill direction of the surface line exceeds
``speed_m_per_s`` (default: 0.02 m/s or five times the column's speed, whichever is larger; a
strand being pulled up moves uphill and never counts). Slipping segments whose centres lie
within ``link_m`` of each other form a group (single linkage); a group of at least
``min_segments`` is a pillow. A pillow in one frame that shares a segment with a pillow in the
frame before continues the same event; the run gives the events with their start and end
times, largest size, where they started and how fast they went.
"""

from __future__ import annotations

import math

import numpy as np

from plaiting.geometry import AS_BUILT, OUTLET, JBoxGeometry

from .common import TowShape, to_list


def cluster_labels(points, link):
    """Single-linkage groups of points (k, 2) m closer than ``link`` (m): (k,) labels 0..g-1,
    numbered in order of each group's first point.

    Pairs closer than ``link`` from a k-d tree (O(k log k); strictly closer, as the distance
    test of the definition), groups as the connected components of that graph.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pts = np.asarray(points, np.float64).reshape(-1, 2)
    k = len(pts)
    if k == 0:
        return np.zeros(0, np.int64)
    pairs = cKDTree(pts).query_pairs(np.nextafter(link, 0.0), output_type="ndarray")
    graph = coo_matrix((np.ones(len(pairs), np.int8), (pairs[:, 0], pairs[:, 1])), shape=(k, k))
    _, lab = connected_components(graph, directed=False)
    _, first = np.unique(lab, return_index=True)  # renumber by first appearance
    order = np.empty(len(first), np.int64)
    order[np.argsort(first)] = np.arange(len(first))
    return order[lab]


def slipping_groups(seg_id, position, velocity, slope: float, intercept_m: float,
                    geom: JBoxGeometry, tow: TowShape, band_m: float | None = None,
                    speed_m_per_s: float | None = None, link_m: float | None = None,
                    min_segments: int = 5) -> dict:
    """Pillows of one frame. seg_id (n,), position (n, 2) m, velocity (n, 2) m/s; the bed
    surface y = intercept_m + slope x. Returns n_slipping, groups (list of id arrays),
    group centroids (g, 2) m, group speeds (g,) m/s downhill relative to the column.
    """
    band = 3.0 * max(tow.segment_length_m, tow.thickness_m) if band_m is None else band_m
    link = 2.0 * tow.segment_length_m if link_m is None else link_m
    pos = np.asarray(position, np.float64).reshape(-1, 2)
    vel = np.asarray(velocity, np.float64).reshape(-1, 2)
    ids = np.asarray(seg_id, np.int64)
    out_reg = geom.region_of(pos, **AS_BUILT) == OUTLET
    surf = intercept_m + slope * pos[:, 0]
    top = out_reg & (pos[:, 1] >= surf - band)
    below = out_reg & ~top
    v_col = np.median(vel[below], axis=0) if below.any() else np.zeros(2)
    thr = max(0.02, 5.0 * float(np.hypot(*v_col))) if speed_m_per_s is None else speed_m_per_s
    tangent = np.array([1.0, slope]) / math.hypot(1.0, slope)
    downhill = -math.copysign(1.0, slope) * tangent
    v_down = (vel - v_col) @ downhill
    slip = top & (v_down > thr)
    sp = pos[slip]
    labels = cluster_labels(sp, link)
    groups, centroids, speeds = [], [], []
    for g in range(int(labels.max()) + 1 if len(labels) else 0):
        m = labels == g
        if m.sum() >= min_segments:
            groups.append(ids[slip][m])
            centroids.append(sp[m].mean(axis=0))
            speeds.append(float(v_down[slip][m].mean()))
    return {"n_slipping": int(slip.sum()), "groups": groups,
            "centroids": np.array(centroids).reshape(-1, 2), "speeds": np.array(speeds),
            "threshold_m_per_s": thr}


class PillowTracker:
    """Joins per-frame pillows into events (a pillow sharing a segment with one before)."""

    def __init__(self) -> None:
        self.events: list[dict] = []
        self._active: list[tuple[int, np.ndarray]] = []  # (event index, ids last seen)
        self.series_t: list[float] = []
        self.series_slipping: list[float] = []
        self.n_frames = 0

    def add(self, t_s: float, frame: dict | None) -> None:
        """Feed frames in time order: the result of :func:`slipping_groups`, or None when the
        frame has no tilted bed to measure on."""
        self.series_t.append(float(t_s))
        if frame is None:
            self.series_slipping.append(float("nan"))
            self._active = []
            return
        self.n_frames += 1
        self.series_slipping.append(float(frame["n_slipping"]))
        active = []
        for ids, c, v in zip(frame["groups"], frame["centroids"], frame["speeds"], strict=True):
            ev = None
            for k, prev in self._active:
                if np.intersect1d(prev, ids, assume_unique=True).size:
                    ev = k
                    break
            if ev is None:
                self.events.append({"t_start_s": float(t_s), "t_end_s": float(t_s),
                                    "max_segments": int(len(ids)), "x_m": float(c[0]),
                                    "y_m": float(c[1]), "max_speed_m_per_s": float(v)})
                ev = len(self.events) - 1
            else:
                e = self.events[ev]
                e["t_end_s"] = float(t_s)
                e["max_segments"] = max(e["max_segments"], int(len(ids)))
                e["max_speed_m_per_s"] = max(e["max_speed_m_per_s"], float(v))
            active.append((ev, ids))
        self._active = active

    def result(self, max_listed: int = 500) -> dict:
        if self.n_frames == 0:
            return {"n_events": None, "events": None,
                    "reason": "no frame with a tilted outlet bed to measure on"}
        return {
            "n_events": len(self.events),
            "events": self.events[:max_listed],
            "event_times_s": [e["t_start_s"] for e in self.events[:max_listed]],
            "n_frames_measured": int(self.n_frames),
            "series_t": self.series_t,
            "slipping_series": to_list(self.series_slipping),
        }
