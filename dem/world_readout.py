"""Reading the world's state as arrays: one pymunk.batch copy, rows mapped back to ids.

The world's bodies live in pymunk in the engine's order, which follows memory addresses and
changes between runs and after a load. Every read here goes through ``pymunk.batch`` (one
copy of the wanted fields of every body or arbiter into a numpy buffer, instead of a Python
read per body) and then maps each row's body id to its segment id (or, for a contact, to
``-1 - part`` for a wall part), so what leaves the world is keyed by segment id and sorted in
an order that is the same in every run of the same state.

:class:`BatchReadout` is a part of :class:`dem.world.World` (a mixin): it reads the world's
``space``, its reusable ``_buf`` (``pymunk.batch.Buffer``), the maps ``_seg_of_body`` (body
id -> segment id) and ``_wall_of_body`` (body id -> wall part), ``_id_map_dirty`` (set when
bodies come or go) and ``substep_dt`` (s, to turn impulses into forces).
"""

from __future__ import annotations

import numpy as np
import pymunk.batch as pb


class BatchReadout:
    """The world's array reads (see the module docstring for what it needs of the world)."""

    def _refresh_id_map(self) -> None:
        body_ids = np.fromiter(self._seg_of_body.keys(), dtype=np.uint64)
        seg_ids = np.fromiter(self._seg_of_body.values(), dtype=np.int64)
        order = np.argsort(body_ids)
        self._sorted_body_ids = body_ids[order]
        self._sorted_seg_ids = seg_ids[order]
        self._id_map_dirty = False

    def _seg_ids_of(self, body_ids: np.ndarray) -> np.ndarray:
        """Segment id for each body id (n,); -1 for bodies that are not segments."""
        if self._id_map_dirty:
            self._refresh_id_map()
        idx = np.searchsorted(self._sorted_body_ids, body_ids)
        idx = np.clip(idx, 0, max(len(self._sorted_body_ids) - 1, 0))
        out = np.full(len(body_ids), -1, dtype=np.int64)
        if len(self._sorted_body_ids):
            hit = self._sorted_body_ids[idx] == body_ids
            out[hit] = self._sorted_seg_ids[idx[hit]]
        return out

    _VEL_FIELDS = pb.BodyFields.VELOCITY | pb.BodyFields.ANGULAR_VELOCITY
    _VEL_LAYOUT = pb.get_body_layout(_VEL_FIELDS)

    def velocities_sum_sq(self) -> tuple[float, float]:
        """(sum |v|^2, sum omega^2) over every body: the cheap per-step energy (static bodies
        add zeros)."""
        buf = self._buf
        buf.clear()
        pb.get_space_bodies(self.space, self._VEL_FIELDS, buf)
        lay = self._VEL_LAYOUT
        f = np.frombuffer(buf.float_buf(), dtype=np.float64)
        if f.size == 0:
            return 0.0, 0.0
        sums = np.square(f).reshape(-1, lay.float_stride).sum(axis=0)
        v = lay[pb.BodyFields.VELOCITY][0]
        return float(sums[v] + sums[v + 1]), float(sums[lay[pb.BodyFields.ANGULAR_VELOCITY][0]])

    def snapshot(self) -> dict[str, np.ndarray]:
        """State of every segment, sorted by id: seg_id (n,), position_m (n, 2), angle_rad (n,),
        velocity_m_per_s (n, 2), angular_velocity (n,)."""
        buf = self._buf
        buf.clear()
        fields = (
            pb.BodyFields.BODY_ID
            | pb.BodyFields.POSITION
            | pb.BodyFields.ANGLE
            | pb.BodyFields.VELOCITY
            | pb.BodyFields.ANGULAR_VELOCITY
        )
        pb.get_space_bodies(self.space, fields, buf)
        layout = pb.get_body_layout(fields)
        fl = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, layout.float_stride)
        ids = np.frombuffer(buf.int_buf(), dtype=np.uint64).copy()
        seg = self._seg_ids_of(ids)
        keep = seg >= 0
        order = np.argsort(seg[keep], kind="stable")
        rows = fl[keep][order]

        def cols(field, width):
            off = layout[field][0]
            return rows[:, off : off + width]

        return {
            "seg_id": seg[keep][order],
            "position_m": cols(pb.BodyFields.POSITION, 2).copy(),
            "angle_rad": cols(pb.BodyFields.ANGLE, 1)[:, 0].copy(),
            "velocity_m_per_s": cols(pb.BodyFields.VELOCITY, 2).copy(),
            "angular_velocity": cols(pb.BodyFields.ANGULAR_VELOCITY, 1)[:, 0].copy(),
        }

    def contacts(self) -> dict[str, np.ndarray]:
        """Touching contacts of the last step: a, b (C,) (segment id, or -1 - wall part),
        point_m (C, 2), normal (C, 2) from a to b, force_N (C, 2) on b, depth_m (C,) overlap
        (positive = penetration, the deepest of the pair's contact points); sorted by a, b and
        the point, the same order in every run of the same state."""
        buf = self._buf
        buf.clear()
        F = pb.ArbiterFields
        fields = (
            F.BODY_A_ID
            | F.BODY_B_ID
            | F.TOTAL_IMPULSE
            | F.NORMAL
            | F.CONTACT_COUNT
            | F.POINT_A_1
            | F.DISTANCE_1
            | F.DISTANCE_2
        )
        pb.get_space_arbiters(self.space, fields, buf)
        layout = pb.get_arbiter_layout(fields)
        ints = np.frombuffer(buf.int_buf(), dtype=np.uint64).reshape(-1, layout.int_stride)
        fl = np.frombuffer(buf.float_buf(), dtype=np.float64).reshape(-1, layout.float_stride)

        def icol(field):
            return ints[:, layout[field][0]]

        def fcols(field, width):
            off = layout[field][0]
            return fl[:, off : off + width]

        count = icol(F.CONTACT_COUNT).astype(np.int64)
        live = count > 0
        a_body = icol(F.BODY_A_ID)[live]
        b_body = icol(F.BODY_B_ID)[live]
        d1 = fcols(F.DISTANCE_1, 1)[live, 0]
        d2 = np.where(count[live] > 1, fcols(F.DISTANCE_2, 1)[live, 0], np.inf)
        depth = -np.minimum(d1, d2)
        a, b = self._ids_with_walls(a_body), self._ids_with_walls(b_body)
        point = fcols(F.POINT_A_1, 2)[live]
        # the engine lists arbiters in an order that follows memory addresses, so it differs
        # between runs; sums over contacts that feed back (a servo's wall force, a web's
        # load) would then differ in their last bits and the runs part. A canonical order:
        order = np.lexsort((point[:, 1], point[:, 0], b, a))
        return {
            "a": a[order],
            "b": b[order],
            "point_m": point[order].copy(),
            "normal": fcols(F.NORMAL, 2)[live][order].copy(),
            # pymunk's total impulse is the one applied to body a: negate for the force on b
            "force_N": -fcols(F.TOTAL_IMPULSE, 2)[live][order] / self.substep_dt,
            "depth_m": depth[order],
        }

    def _ids_with_walls(self, body_ids: np.ndarray) -> np.ndarray:
        out = self._seg_ids_of(body_ids)
        for bid, part in self._wall_of_body.items():
            out[body_ids == bid] = -1 - part
        return out
