"""The pull-off nip: takes tow off the top of the outlet bed, leading end first.

The nip sits above the outlet duct's centre at ``nip_height_m`` over the walls. It waits
until the outlet column (the 95th percentile height of the tow in the outlet duct, counted
only once the duct holds a full layer) reaches the start height; or, threaded (as a plant
starts: the tow runs to the nip from the beginning), until the leading end lies in the bend
(below the bend centre, moving slower than ``land_speed_m_per_s``: gripping a falling end would
snatch it). Then it grips the leading
end of the tow — the tail of the oldest segment still in the box — with a rope (a slide joint
of maximum length L) from the nip. The rope stands for the free strand between bed and nip:
it shortens at the nip speed V, so the tow is drawn in at V wherever it lies, and it pulls
with at most ``max_force_N`` (beyond that the tow slips in the nip). When the gripped end
reaches the nip, the segment is past the nip: it is removed, its time recorded, and the rope
passes to the next segment's end with one segment length more. The pull force is the rope's
force.
"""

from __future__ import annotations

import math

import numpy as np

from dem.world import World


class Puller:
    """Pull-off updater; call :meth:`update` between steps."""

    def __init__(
        self,
        world: World,
        nip_m: tuple[float, float],
        speed_m_per_s: float,
        start_height_m: float,
        duct_x_m: tuple[float, float],
        max_force_N: float,
        min_segments: int,
        threaded: bool = False,
        land_speed_m_per_s: float = 0.0,
    ) -> None:
        self.world = world
        self.nip = np.asarray(nip_m, dtype=float)
        self.speed = speed_m_per_s
        self.start_height = start_height_m
        self.duct_x = duct_x_m
        self.max_force = max_force_N
        self.min_segments = min_segments
        self.threaded = threaded
        self.land_speed = land_speed_m_per_s
        self.ell = world.chain.segment_length_m
        self.anchor = None
        self.rope = None
        self.gripped: int | None = None
        self.rope_length = 0.0
        self.started_at: float | None = None
        self.pulled: list[tuple[int, float]] = []  # (seg id, time) in pull order
        self.blocked_by: int | None = None  # id the puller may not take (still in the feed)

    def column_height(self, snapshot: dict) -> float:
        """Outlet column height (m above the bend centre); -inf until a full layer is there."""
        p = snapshot["position_m"]
        x0, x1 = self.duct_x
        inside = (p[:, 0] >= x0) & (p[:, 0] <= x1) & (p[:, 1] >= 0.0)
        if np.count_nonzero(inside) < self.min_segments:
            return -np.inf
        return float(np.quantile(p[inside, 1], 0.95))

    def ready(self, snapshot: dict) -> bool:
        """Whether pull-off may start: the leading end has landed in the bend (threaded), or
        the outlet column has reached the start height."""
        if len(snapshot["seg_id"]) == 0:
            return False
        if self.threaded:
            lead_y = snapshot["position_m"][0, 1]
            lead_speed = float(np.hypot(*snapshot["velocity_m_per_s"][0]))
            return lead_y < 0.0 and lead_speed < self.land_speed
        return self.column_height(snapshot) >= self.start_height

    def move_nip(self, nip_m: tuple[float, float]) -> None:
        """Put the nip at ``nip_m`` (a fork that moves it): a running puller's rope is
        regripped on the same segment at its distance from the new place, so the tow is not
        snatched; a waiting one starts there."""
        self.nip = np.asarray(nip_m, dtype=float)
        if self.anchor is None:
            return
        self.world.move_anchor(self.anchor, tuple(self.nip))
        if self.gripped is not None:
            self._grip(self.gripped)

    def maybe_start(self, time_s: float, snapshot: dict) -> bool:
        """Start pulling once ready (:meth:`ready`); True when running."""
        if self.started_at is not None:
            return True
        if not self.ready(snapshot):
            return False
        ids = snapshot["seg_id"]
        self.anchor = self.world.add_anchor(tuple(self.nip))
        self.started_at = time_s
        self._grip(int(ids[0]))
        return True

    def _tail(self, seg_id: int) -> np.ndarray:
        return self.world.segment_local_to_world(seg_id, (-0.5 * self.ell, 0.0))

    def _grip(self, seg_id: int, rope_length_m: float | None = None) -> None:
        if self.rope is not None:
            self.world.remove_constraint(self.rope)
        self.gripped = seg_id
        if rope_length_m is None:
            rope_length_m = float(np.linalg.norm(self._tail(seg_id) - self.nip))
        self.rope_length = rope_length_m
        self.rope = self.world.rope_to_anchor(
            self.anchor, seg_id, (-0.5 * self.ell, 0.0), max(self.rope_length, 0.0),
            self.max_force, max_speed_m_per_s=4.0 * self.speed,
        )

    def update(self, time_s: float, dt_s: float) -> list[int]:
        """Reel in V dt of rope; a segment whose rope is all reeled in, and whose end has come
        within one segment length of the nip, is past the nip: it is removed and the rope
        passes to the next segment with one segment length more (the tow between them).
        The rope length is thus the tow still to be reeled, and pull-off runs at exactly V
        unless the tow cannot follow (then the nip slips: it holds and pulls at max force).
        Returns the removed ids."""
        if self.gripped is None:
            return []
        removed = []
        self.rope_length -= self.speed * dt_s
        while (self.rope_length <= 0.0
               and np.linalg.norm(self._tail(self.gripped) - self.nip) < self.ell):
            nxt = self.gripped + 1
            if self.blocked_by is not None and nxt >= self.blocked_by:
                break  # never pull the segment still in the feed
            k = self.gripped
            self.world.remove_constraint(self.rope)
            self.rope = None
            self.world.remove_segment(k)
            self.pulled.append((k, time_s))
            removed.append(k)
            self._grip(nxt, self.rope_length + self.ell)
        self.rope_length = max(self.rope_length, 0.0)
        self.world.set_rope_length(self.rope, self.rope_length)
        return removed

    def force_N(self) -> float:
        """Pull force over the last step (N); 0 before pull-off starts."""
        if self.rope is None:
            return 0.0
        f = self.world.constraint_force_N(self.rope)
        return f if math.isfinite(f) else float("nan")
