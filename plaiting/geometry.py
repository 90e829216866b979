"""J-box geometry: wall parts, their faces, and the regions of the box.

Origin at the bend centre O, x horizontal, y up. With inner radius ``a``, width ``w`` and
outer radius ``b = a + w``::

    inlet duct   x in [-b, -a],  0 <= y <= h          (tow enters at the top)
    bend         a <= r <= b,    y <= 0               (semicircular annulus)
    outlet duct  x in [ a,  b],  0 <= y <= H          (tow pulled off the top)

Six wall parts, each its own static body so the force on it can be measured:
inlet_inner (x = -a), inlet_outer (x = -b), bend_inner (r = a), bend_outer (r = b),
outlet_inner (x = a), outlet_outer (x = b). A wall is a row of capsules of radius R whose
*face* lies exactly on the duct boundary: centres sit R outside it. The inner bend is a solid
disc of radius a (exact, no polygon sag); the outer bend is a polygon fine enough that its
sag is under 5 % of the tow thickness.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

WALL_PARTS = (
    "inlet_inner",
    "inlet_outer",
    "bend_inner",
    "bend_outer",
    "outlet_inner",
    "outlet_outer",
)


@dataclass(frozen=True)
class JBoxGeometry:
    """Immutable J-box dimensions (m); ``depth_m`` is the box depth c (out of the plane),
    ``wall_radius_m`` half the wall thickness (0 where only the tow's side matters)."""

    width_m: float
    inner_radius_m: float
    inlet_height_m: float
    outlet_height_m: float
    depth_m: float
    wall_radius_m: float = 0.0

    @classmethod
    def from_attrs(cls, attrs) -> JBoxGeometry:
        """From the /geometry attributes of a run file (width_m, inner_radius_m, ...)."""
        return cls(
            width_m=float(attrs["width_m"]),
            inner_radius_m=float(attrs["inner_radius_m"]),
            inlet_height_m=float(attrs["inlet_height_m"]),
            outlet_height_m=float(attrs["outlet_height_m"]),
            depth_m=float(attrs.get("depth_m", 1.0)),
            wall_radius_m=0.5 * float(attrs.get("wall_thickness_m", 0.0)),
        )

    @property
    def centre_radius_m(self) -> float:
        return self.inner_radius_m + 0.5 * self.width_m

    @property
    def bend_length_m(self) -> float:
        """Length of the centre arc of the bend, pi r_c (m)."""
        return math.pi * self.centre_radius_m

    @property
    def centreline_length_m(self) -> float:
        return self.inlet_height_m + self.bend_length_m + self.outlet_height_m

    @property
    def a(self) -> float:
        return self.inner_radius_m

    @property
    def b(self) -> float:
        return self.inner_radius_m + self.width_m

    def attrs(self) -> dict:
        """Geometry scalars for the run file's /geometry attributes."""
        return {
            "width_m": self.width_m,
            "inner_radius_m": self.a,
            "outer_radius_m": self.b,
            "inlet_height_m": self.inlet_height_m,
            "outlet_height_m": self.outlet_height_m,
            "depth_m": self.depth_m,
            "wall_thickness_m": 2 * self.wall_radius_m,
        }

    def bend_polygon_count(self, tow_thickness_m: float) -> int:
        """Pieces of the outer-bend polygon (semicircle) keeping sag < 5 % of the thickness."""
        r = self.b + self.wall_radius_m
        sag = 0.05 * tow_thickness_m
        half_angle = math.acos(max(1.0 - sag / r, -1.0))
        return max(16, math.ceil(math.pi / (2 * half_angle)))

    def faces(self, tow_thickness_m: float) -> dict[str, np.ndarray]:
        """Wall faces as polylines (K, 2): the surfaces the tow touches."""
        a, b, h, H = self.a, self.b, self.inlet_height_m, self.outlet_height_m
        n = self.bend_polygon_count(tow_thickness_m)
        th = np.linspace(math.pi, 2 * math.pi, n + 1)
        arc = np.stack([np.cos(th), np.sin(th)], axis=1)
        return {
            "inlet_inner": np.array([[-a, 0.0], [-a, h]]),
            "inlet_outer": np.array([[-b, 0.0], [-b, h]]),
            "bend_inner": a * arc,
            "bend_outer": b * arc,
            "outlet_inner": np.array([[a, 0.0], [a, H]]),
            "outlet_outer": np.array([[b, 0.0], [b, H]]),
        }

    def capsule_centres(self, tow_thickness_m: float) -> dict[str, np.ndarray]:
        """Centre polylines of the wall capsules (bend_inner: the disc centre, (1, 2))."""
        R = self.wall_radius_m
        a, b, h, H = self.a, self.b, self.inlet_height_m, self.outlet_height_m
        n = self.bend_polygon_count(tow_thickness_m)
        th = np.linspace(math.pi, 2 * math.pi, n + 1)
        arc = np.stack([np.cos(th), np.sin(th)], axis=1)
        return {
            "inlet_inner": np.array([[-a + R, 0.0], [-a + R, h]]),
            "inlet_outer": np.array([[-b - R, 0.0], [-b - R, h]]),
            "bend_inner": np.zeros((1, 2)),
            "bend_outer": (b + R) * arc,
            "outlet_inner": np.array([[a - R, 0.0], [a - R, H]]),
            "outlet_outer": np.array([[b + R, 0.0], [b + R, H]]),
        }

    # -- regions ----------------------------------------------------------------------------
    def region_of(self, points_m: np.ndarray) -> np.ndarray:
        """Region code per point (n,): 0 inlet, 1 bend, 2 outlet, -1 outside the box walls.

        Duct regions extend upward without limit (the open tops); a point is inside when it
        lies within the duct's width band (tolerance 1e-9 m).
        """
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        x, y = p[:, 0], p[:, 1]
        a, b, eps = self.a, self.b, 1e-9
        r = np.hypot(x, y)
        out = np.full(len(p), -1, dtype=np.int64)
        out[(y >= 0) & (x >= -b - eps) & (x <= -a + eps)] = 0
        out[(y < 0) & (r >= a - eps) & (r <= b + eps)] = 1
        out[(y >= 0) & (x >= a - eps) & (x <= b + eps)] = 2
        return out

    def overflowed(self, points_m: np.ndarray) -> np.ndarray:
        """Mask (n,) of points outside the box *above* the wall tops: tow that spilled over."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        top = min(self.inlet_height_m, self.outlet_height_m)
        return (self.region_of(p) < 0) & (p[:, 1] > top)

    def centreline_s(self, points_m: np.ndarray) -> np.ndarray:
        """Distance along the duct centreline (n,), from the top of the inlet (s = 0) down
        the inlet, round the bend and up the outlet; NaN outside the box."""
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        reg = self.region_of(p)
        h = self.inlet_height_m
        rc = 0.5 * (self.a + self.b)
        s = np.full(len(p), np.nan)
        s[reg == 0] = h - p[reg == 0, 1]
        ang = np.arctan2(p[:, 1], p[:, 0])  # in (-pi, 0) in the bend
        s[reg == 1] = h + rc * (ang[reg == 1] + math.pi)
        s[reg == 2] = h + math.pi * rc + p[reg == 2, 1]
        return s

    def area_m2(self) -> float:
        """Plane area of the box up to the tops of the walls."""
        w = self.width_m
        return w * self.inlet_height_m + w * self.outlet_height_m + 0.5 * math.pi * (
            self.b**2 - self.a**2
        )
