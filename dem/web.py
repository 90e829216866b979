"""A compressible web: each capsule's thickness follows the normal load on it.

A chain of capsules stands for a web of fibres of width ``depth_m`` (the 2D model is per unit
depth). A fibre web squeezed between its neighbours thins, and a wet one keeps most of that
when the load comes off. This module holds the law and the mutable state; the world only
learns the new radii (``World.set_radii``). Nothing here knows what the chain is for.

The law, of van Wyk's kind for fibre masses: p = K (phi^3 - phi_0^3), phi the fibre volume
fraction of the web. The web's fibre content per length is fixed, so phi = phi_0 t_0 / t and

    t_eq(p) = t_0 (1 + p / p_0)^(-1/3),   p_0 = K phi_0^3,   clipped to [t_min, t_0].

The pressure on a segment of length l is its contacts' compressive normal forces summed, over
both faces: p = sum |f_n| / (2 l c). A flat layer in a stack under a pressure p is pushed by
p l c from above and from below, so it reads p; a wall contact is one face.

The load is sampled every ``interval_s`` (between engine steps, from the last step's
contacts) and smoothed by a first-order low pass of time constant ``smoothing_s``:
p_s += (p - p_s) (1 - exp(-interval / smoothing)). The web keeps its set: with t_c the
thinnest the segment has been (its set), t = t_c + (1 - set_kept) (t_eq(p_s) - t_c). With
``set_kept`` = 1 it never thickens again, with 0 it is elastic.

Mass per length is unchanged (the shape's mass is fixed); the world keeps the loose moment
(the mass spread along the link, which a squeeze across the web does not move).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PUSH_TOLERANCE = 1e-3  # a thickness is sent to the engine when it moved this much of t_0


@dataclass(frozen=True)
class WebLaw:
    """The compressible web's parameters (SI).

    loose_thickness_m: t_0, the unloaded web (the capsule diameter at rest).
    min_thickness_m: t_min, the floor (fibres packed solid), 0 < t_min <= t_0.
    p0_Pa: the law's offset p_0 = K phi_0^3: the pressure that thins the web by 2^(1/3).
    set_kept: share of the compression strain kept on unloading, in [0, 1].
    depth_m: c, the web width the 2D chain stands for (N on the chain -> Pa on the web).
    smoothing_s: time constant of the load's low pass (>= 0; 0 = the last sample).
    interval_s: time between updates (> 0).
    """

    loose_thickness_m: float
    min_thickness_m: float
    p0_Pa: float
    set_kept: float
    depth_m: float
    smoothing_s: float
    interval_s: float

    def __post_init__(self):
        if not 0 < self.min_thickness_m <= self.loose_thickness_m:
            raise ValueError("web: need 0 < min_thickness_m <= loose_thickness_m")
        if self.p0_Pa <= 0 or self.depth_m <= 0 or self.interval_s <= 0:
            raise ValueError("web: p0_Pa, depth_m and interval_s must be positive")
        if not 0.0 <= self.set_kept <= 1.0 or self.smoothing_s < 0:
            raise ValueError("web: set_kept in [0, 1], smoothing_s >= 0")

    def equilibrium_thickness(self, pressure_Pa: np.ndarray) -> np.ndarray:
        """t_eq(p) (m), same shape as ``pressure_Pa``: the law, clipped to [t_min, t_0]
        (a negative pressure reads as none)."""
        p = np.maximum(np.asarray(pressure_Pa, dtype=float), 0.0)
        t = self.loose_thickness_m * np.cbrt(self.p0_Pa / (self.p0_Pa + p))
        return np.clip(t, self.min_thickness_m, self.loose_thickness_m)

    def pressure_for(self, thickness_m: np.ndarray) -> np.ndarray:
        """The law inverted: p (Pa) at which the loose web is t thick (t in (0, t_0])."""
        t = np.asarray(thickness_m, dtype=float)
        return self.p0_Pa * ((self.loose_thickness_m / t) ** 3 - 1.0)

    @property
    def gain(self) -> float:
        """The low pass's share of a new sample per update: 1 - exp(-interval / tau)."""
        if self.smoothing_s <= 0:
            return 1.0
        return -math.expm1(-self.interval_s / self.smoothing_s)


def segment_pressure_Pa(n: int, a: np.ndarray, b: np.ndarray, normal: np.ndarray,
                        force_N: np.ndarray, segment_length_m: float, depth_m: float
                        ) -> np.ndarray:
    """Pressure on each segment id 0..n-1 (n,) in Pa from contacts: a, b (C,) ids (negative
    for walls), normal (C, 2) from a to b, force_N (C, 2) on b. Only compressive normal
    components count; each contact loads both of its segments."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    fn = np.einsum("ij,ij->i", np.asarray(force_N, float).reshape(-1, 2),
                   np.asarray(normal, float).reshape(-1, 2))
    fn = np.maximum(fn, 0.0)  # force on b along a -> b: pushing apart
    load = np.zeros(n)
    for ids in (a, b):
        ok = (ids >= 0) & (ids < n)
        load += np.bincount(ids[ok], weights=fn[ok], minlength=n)[:n]
    return load / (2.0 * segment_length_m * depth_m)


class WebState:
    """Mutable per-segment state, index = segment id (grows as ids appear).

    thickness_m (n,): current thickness; pressure_Pa (n,): smoothed load; set_m (n,): the
    thinnest each has been; pushed_m (n,): the thickness the engine has.
    """

    def __init__(self, law: WebLaw, segment_length_m: float) -> None:
        self.law = law
        self.segment_length_m = segment_length_m
        t0 = law.loose_thickness_m
        self.thickness_m = np.full(0, t0)
        self.pressure_Pa = np.zeros(0)
        self.set_m = np.full(0, t0)
        self.pushed_m = np.full(0, t0)
        self.next_update_s = 0.0

    def _grow(self, n: int) -> None:
        k = n - len(self.thickness_m)
        if k <= 0:
            return
        t0 = self.law.loose_thickness_m
        self.thickness_m = np.concatenate([self.thickness_m, np.full(k, t0)])
        self.pressure_Pa = np.concatenate([self.pressure_Pa, np.zeros(k)])
        self.set_m = np.concatenate([self.set_m, np.full(k, t0)])
        self.pushed_m = np.concatenate([self.pushed_m, np.full(k, t0)])

    def update(self, n: int, contacts: dict) -> tuple[np.ndarray, np.ndarray]:
        """One update from ``contacts`` (:meth:`dem.world.World.contacts`' a, b, normal,
        force_N) for ids 0..n-1. Returns (ids (k,), thickness_m (k,)): the segments whose
        thickness moved by more than PUSH_TOLERANCE t_0 since the engine was last told."""
        self._grow(n)
        law = self.law
        p = segment_pressure_Pa(n, contacts["a"], contacts["b"], contacts["normal"],
                                contacts["force_N"], self.segment_length_m, law.depth_m)
        ps = self.pressure_Pa[:n]
        ps += (p - ps) * law.gain
        t_eq = law.equilibrium_thickness(ps)
        s = self.set_m[:n]
        np.minimum(s, t_eq, out=s)
        t = s + (1.0 - law.set_kept) * (t_eq - s)
        self.thickness_m[:n] = t
        moved = np.flatnonzero(np.abs(t - self.pushed_m[:n])
                               > PUSH_TOLERANCE * law.loose_thickness_m)
        self.pushed_m[moved] = t[moved]
        return moved, t[moved]

    def thickness_of(self, seg_ids: np.ndarray) -> np.ndarray:
        """Current thickness (k,) of ``seg_ids`` (t_0 for ids not seen yet)."""
        ids = np.asarray(seg_ids, dtype=np.int64)
        out = np.full(len(ids), self.law.loose_thickness_m)
        ok = ids < len(self.pushed_m)
        out[ok] = self.pushed_m[ids[ok]]  # what the engine has: the capsules as they touch
        return out


def contact_overlap_fractions(depth_m: np.ndarray, a: np.ndarray, b: np.ndarray,
                              thickness_of) -> np.ndarray:
    """Each contact's overlap (C,) over the thickness of the pair as it is now: the mean of
    the two segments' thicknesses, or the one segment's against a wall (negative id).
    ``thickness_of(ids) -> (k,)`` gives current thicknesses."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    ta = thickness_of(np.maximum(a, 0))
    tb = thickness_of(np.maximum(b, 0))
    t = np.where(a < 0, tb, np.where(b < 0, ta, 0.5 * (ta + tb)))
    return np.asarray(depth_m, dtype=float) / t
