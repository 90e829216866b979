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

INLET, BEND, OUTLET, OUTSIDE = 0, 1, 2, -1  # region codes (region_of)
REGION_TOL_M = 1e-9  # the guards' tolerance on the duct width band (region_of)
AS_BUILT = {"up_to_wall_tops": True, "tol_m": 0.0}  # region_of's view of the analysers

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
    def region_of(self, points_m: np.ndarray, *, up_to_wall_tops: bool = False,
                  tol_m: float = REGION_TOL_M) -> np.ndarray:
        """Region code per point (n,) int: INLET 0, BEND 1, OUTLET 2, OUTSIDE -1.

        Two views of "inside", both in use:

        - the guards' (default): the ducts extend upward without limit (their tops are open,
          tow above a wall top is not outside *through* a wall) and a point within ``tol_m``
          (1e-9 m) of the width band counts as inside;
        - the analysers' (``**AS_BUILT``: ``up_to_wall_tops=True, tol_m=0``): the box as
          built, each duct bounded by its wall height, exact bounds.

        The bend is ``y < 0`` and ``a <= r <= b`` (widened by ``tol_m``) in both.
        """
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        x, y = p[:, 0], p[:, 1]
        a, b, eps = self.a, self.b, tol_m
        r = np.hypot(x, y)
        in_h = y <= self.inlet_height_m if up_to_wall_tops else True
        out_h = y <= self.outlet_height_m if up_to_wall_tops else True
        out = np.full(len(p), OUTSIDE, dtype=np.int64)
        out[(y >= 0) & in_h & (x >= -b - eps) & (x <= -a + eps)] = INLET
        out[(y < 0) & (r >= a - eps) & (r <= b + eps)] = BEND
        out[(y >= 0) & out_h & (x >= a - eps) & (x <= b + eps)] = OUTLET
        return out

    def _wall_top_m(self, x: np.ndarray) -> np.ndarray:
        """Height (m) of the wall tops over each x (n,): the inlet's beside the inlet, the
        outlet's beside the outlet, the lower of the two over the hump between the ducts."""
        low = min(self.inlet_height_m, self.outlet_height_m)
        return np.where(x <= -self.a, self.inlet_height_m,
                        np.where(x >= self.a, self.outlet_height_m, low))

    def outside_kinds(self, points_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Masks (n,) of the points outside the box: ``(through_wall, spilled)``.

        Through a wall: outside the box below the wall tops (only a solver failure puts tow
        there). Spilled: above the wall tops and beyond the walls' outer faces, i.e. tow that
        went over the top. A point above a wall top but over the wall's own body (within the
        wall thickness of the duct, e.g. the falling strand swaying above the walls, or tow
        lying on a wall top) is neither: it is still on the box.
        """
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        outside = self.region_of(p) < 0
        above = p[:, 1] > self._wall_top_m(p[:, 0])
        over_wall = self.region_of(p, tol_m=2.0 * self.wall_radius_m + REGION_TOL_M) >= 0
        return outside & ~above, outside & above & ~over_wall

    def overflowed(self, points_m: np.ndarray) -> np.ndarray:
        """Mask (n,) of points outside the box *above* the wall tops and beyond the walls:
        tow that spilled over (see :meth:`outside_kinds`)."""
        return self.outside_kinds(points_m)[1]

    def escaped(self, points_m: np.ndarray) -> np.ndarray:
        """Mask (n,) of points lost from the box: through a wall or spilled over the top."""
        through, spilled = self.outside_kinds(points_m)
        return through | spilled

    def centreline_coords(self, points_m: np.ndarray, *, up_to_wall_tops: bool = False,
                          tol_m: float = REGION_TOL_M) -> tuple[np.ndarray, np.ndarray]:
        """Centreline distance s (m) and lateral coordinate q (m) of points (n, 2).

        s runs from the top of the inlet (s = 0) down the inlet (s = h - y), round the bend
        along the centre arc of radius r_c = a + w/2 (s = h + r_c (theta + pi), theta =
        atan2(y, x) in (-pi, 0)) and up the outlet (s = h + pi r_c + y). q is the distance
        from the inner wall (0 there, w at the outer wall). Points outside the box (in the
        view of :meth:`region_of` with the same keywords) get NaN. Returns two (n,) arrays.
        """
        p = np.asarray(points_m, dtype=float).reshape(-1, 2)
        x, y = p[:, 0], p[:, 1]
        reg = self.region_of(p, up_to_wall_tops=up_to_wall_tops, tol_m=tol_m)
        s = np.full(len(p), np.nan)
        q = np.full(len(p), np.nan)
        h = self.inlet_height_m
        rc = self.centre_radius_m
        m = reg == INLET
        s[m] = h - y[m]
        q[m] = -self.a - x[m]
        m = reg == BEND
        theta = np.arctan2(y[m], x[m])
        s[m] = h + rc * (theta + math.pi)
        q[m] = np.hypot(x[m], y[m]) - self.a
        m = reg == OUTLET
        s[m] = h + math.pi * rc + y[m]
        q[m] = x[m] - self.a
        return s, q

    def area_m2(self) -> float:
        """Plane area of the box up to the tops of the walls."""
        w = self.width_m
        return w * self.inlet_height_m + w * self.outlet_height_m + 0.5 * math.pi * (
            self.b**2 - self.a**2
        )
