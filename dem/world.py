"""The world: the one module that owns pymunk objects.

Everything outside speaks integer segment ids (chain order) and numpy arrays. The world holds
a ``pymunk.Space``, the static wall parts (one static body per part, so the force on each part
can be measured), the chain segments keyed by id, and the joints between consecutive ids.
Bodies are added or removed only between steps.

Solver settings come from :class:`SolverDef`. Reading state goes through ``pymunk.batch``
(one copy into numpy buffers instead of per-body Python reads); rows come in the engine's
order, so they are always mapped back to segment ids through the body ids.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pymunk
import pymunk.batch as pb

from dem.chain import ChainDef
from dem.constants import STANDARD_GRAVITY_M_PER_S2

TOW_CATEGORY = 0b01
WALL_CATEGORY = 0b10
_TOW_FILTER = pymunk.ShapeFilter(categories=TOW_CATEGORY, mask=pymunk.ShapeFilter.ALL_MASKS())
_NO_COLLIDE = pymunk.ShapeFilter(categories=TOW_CATEGORY, mask=0)
WALL_COLLISION_TYPE = 2


@dataclass(frozen=True)
class SolverDef:
    """Solver settings (documented defaults).

    dt_s: time step of one outer step; each is split into ``substeps`` equal pymunk steps.
    iterations: Gauss-Seidel iterations per pymunk step (pymunk default 10).
    collision_slop_m: allowed overlap before correction; must be a small fraction of the
        capsule radius (pymunk's default 0.1 is for pixels).
    collision_bias: fraction of overlap left after one second (pymunk default (1-0.1)^60).
    spatial_hash_cell_m: cell size of the spatial-hash broad phase, 0 keeps the BB tree.
    spatial_hash_count: number of hash cells (about 10x the shape count).
    damping: fraction of velocity kept per second (1 = none).
    """

    dt_s: float = 1e-3
    substeps: int = 1
    iterations: int = 10
    collision_slop_m: float = 1e-4
    collision_bias: float = (1.0 - 0.1) ** 60
    spatial_hash_cell_m: float = 0.0
    spatial_hash_count: int = 10000
    damping: float = 1.0


def _set_friction(arbiter, space, data) -> None:
    """pre_solve handler: the pair's friction from the handler's data (module level, so a
    space with it still pickles)."""
    arbiter.friction = data["mu"]


class World:
    """A pymunk space with static wall parts and one chain addressed by segment id."""

    def __init__(self, solver: SolverDef,
                 gravity_m_per_s2: tuple[float, float] = (0.0, -STANDARD_GRAVITY_M_PER_S2)):
        s = pymunk.Space()
        s.gravity = gravity_m_per_s2
        s.iterations = solver.iterations
        s.collision_slop = solver.collision_slop_m
        s.collision_bias = solver.collision_bias
        s.damping = solver.damping
        if solver.spatial_hash_cell_m > 0:
            s.use_spatial_hash(solver.spatial_hash_cell_m, solver.spatial_hash_count)
        self.space = s
        self.solver = solver
        self.substep_dt = solver.dt_s / solver.substeps
        self.chain: ChainDef | None = None
        self._bodies: dict[int, pymunk.Body] = {}
        self._shapes: dict[int, pymunk.Segment] = {}
        self._pivot: dict[int, pymunk.PivotJoint] = {}  # joint i joins i-1 and i
        self._spring: dict[int, pymunk.DampedRotarySpring] = {}
        self._seg_of_body: dict[int, int] = {}
        self._wall_bodies: list[pymunk.Body] = []
        self._wall_parts: list[int] = []  # part index of each wall body
        self._wall_of_body: dict[int, int] = {}
        self._tracked: dict = {}  # ropes -> impulse summed over the substeps of the last step
        self._buf = pb.Buffer()
        self._id_map_dirty = True
        self._sorted_body_ids = np.zeros(0, dtype=np.uint64)
        self._sorted_seg_ids = np.zeros(0, dtype=np.int64)

    # -- walls ----------------------------------------------------------------------------
    def add_wall_polyline(
        self, points_m: np.ndarray, radius_m: float, friction: float, part_index: int
    ) -> None:
        """A static wall part: capsules of ``radius_m`` along the polyline (K, 2) of centres."""
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        shapes = []
        pts = np.asarray(points_m, dtype=float)
        for p, q in zip(pts[:-1], pts[1:], strict=True):
            sh = pymunk.Segment(body, tuple(p), tuple(q), radius_m)
            sh.friction = friction
            sh.collision_type = WALL_COLLISION_TYPE
            sh.filter = pymunk.ShapeFilter(categories=WALL_CATEGORY)
            shapes.append(sh)
        self.space.add(body, *shapes)
        self._wall_bodies.append(body)
        self._wall_parts.append(part_index)
        self._wall_of_body[body.id] = part_index

    def add_wall_disc(
        self, centre_m: tuple[float, float], radius_m: float, friction: float, part_index: int
    ) -> None:
        """A static solid disc wall part (e.g. a cylinder, the inner bend of a duct)."""
        body = pymunk.Body(body_type=pymunk.Body.STATIC)
        sh = pymunk.Circle(body, radius_m, centre_m)
        sh.friction = friction
        sh.collision_type = WALL_COLLISION_TYPE
        sh.filter = pymunk.ShapeFilter(categories=WALL_CATEGORY)
        self.space.add(body, sh)
        self._wall_bodies.append(body)
        self._wall_parts.append(part_index)
        self._wall_of_body[body.id] = part_index

    def set_wall_part_velocity(self, part_index: int, velocity_m_per_s: tuple[float, float]):
        """Move wall part ``part_index`` rigidly at a constant velocity (it becomes kinematic:
        it pushes the tow and nothing pushes it); (0, 0) holds it where it is."""
        for body in self._wall_bodies:
            if self._wall_of_body[body.id] == part_index:
                if body.body_type != pymunk.Body.KINEMATIC:
                    body.body_type = pymunk.Body.KINEMATIC
                body.velocity = tuple(velocity_m_per_s)

    def set_gravity(self, gravity_m_per_s2: tuple[float, float]) -> None:
        """Change gravity between steps (e.g. off for a pressure test on a settled pile)."""
        self.space.gravity = tuple(gravity_m_per_s2)

    def set_solver(self, solver: SolverDef) -> None:
        """Solver settings for the steps to come (a run started from a saved state with
        another ladder rung). Setting the values a space already has changes nothing, so a
        restored state goes on bit for bit. A spatial hash cannot be turned back into the
        BB tree: a state built with a hash keeps it (a loaded one gets it back on load)."""
        s = self.space
        s.iterations = solver.iterations
        s.collision_slop = solver.collision_slop_m
        s.collision_bias = solver.collision_bias
        s.damping = solver.damping
        old = self.solver
        if solver.spatial_hash_cell_m > 0 and (
                solver.spatial_hash_cell_m, solver.spatial_hash_count) != (
                old.spatial_hash_cell_m, old.spatial_hash_count):
            s.use_spatial_hash(solver.spatial_hash_cell_m, solver.spatial_hash_count)
        self.solver = solver
        self.substep_dt = solver.dt_s / solver.substeps

    def set_wall_pair_friction(self, mu: float, collision_type: int) -> None:
        """Force the friction of chain-wall contacts to ``mu`` (only needed when the product
        rule cannot express it, i.e. a frictionless chain against a rough wall)."""

        self.space.on_collision(collision_type, WALL_COLLISION_TYPE, pre_solve=_set_friction,
                                data={"mu": mu})

    # -- chain ----------------------------------------------------------------------------
    def set_chain(self, chain: ChainDef) -> None:
        self.chain = chain

    def add_segment(
        self,
        seg_id: int,
        position_m: tuple[float, float],
        angle_rad: float,
        velocity_m_per_s: tuple[float, float],
        *,
        kinematic: bool = False,
    ) -> None:
        """Add segment ``seg_id``; a kinematic one is driven by :meth:`drive` and collides with
        nothing until :meth:`release` makes it dynamic."""
        c = self.chain
        half = 0.5 * c.segment_length_m
        if kinematic:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        else:
            body = pymunk.Body(c.segment_mass_kg, c.segment_moment_kg_m2)
        body.position = position_m
        body.angle = angle_rad
        body.velocity = velocity_m_per_s
        sh = pymunk.Segment(body, (-half, 0.0), (half, 0.0), c.radius_m)
        sh.mass = c.segment_mass_kg
        sh.friction = c.friction
        sh.collision_type = c.collision_type
        sh.filter = _NO_COLLIDE if kinematic else _TOW_FILTER
        self.space.add(body, sh)
        self._bodies[seg_id] = body
        self._shapes[seg_id] = sh
        self._seg_of_body[body.id] = seg_id
        self._id_map_dirty = True

    def release(self, seg_id: int) -> None:
        """Turn a kinematic (fed) segment dynamic and collidable; it keeps its velocity."""
        body = self._bodies[seg_id]
        v = body.velocity
        w = body.angular_velocity
        body.body_type = pymunk.Body.DYNAMIC
        body.mass = self.chain.segment_mass_kg
        body.moment = self.chain.segment_moment_kg_m2
        body.velocity = v
        body.angular_velocity = w
        self._shapes[seg_id].filter = _TOW_FILTER

    def drive(self, seg_id: int, velocity_m_per_s: tuple[float, float], angular_velocity: float):
        """Set a kinematic segment's velocity for the next step."""
        b = self._bodies[seg_id]
        b.velocity = velocity_m_per_s
        b.angular_velocity = angular_velocity

    def join(self, seg_id: int, rest_angle_rad: float,
             stiffness_N_m_per_rad: float | None = None) -> None:
        """Pin segment ``seg_id`` to ``seg_id - 1`` with a pivot and a bending spring.

        ``stiffness_N_m_per_rad``: this joint's own stiffness (a crease hinge); None: the
        chain's B / l. Damping is the chain's fraction of critical for that stiffness."""
        c = self.chain
        half = 0.5 * c.segment_length_m
        a, b = self._bodies[seg_id - 1], self._bodies[seg_id]
        pivot = pymunk.PivotJoint(a, b, (half, 0.0), (-half, 0.0))
        pivot.collide_bodies = False
        if stiffness_N_m_per_rad is None:
            k, damping = c.joint_stiffness_N_m_per_rad, c.joint_damping_N_m_s
        else:
            k, damping = stiffness_N_m_per_rad, c.damping_for(stiffness_N_m_per_rad)
        spring = pymunk.DampedRotarySpring(a, b, rest_angle_rad, k, damping)
        spring.collide_bodies = False
        self.space.add(pivot, spring)
        self._pivot[seg_id] = pivot
        self._spring[seg_id] = spring

    def set_rest_angles(self, joint_ids: np.ndarray, rest_angle_rad: np.ndarray) -> None:
        """Set the bending springs' rest angles (between steps; a plastic set). Joints that
        no longer exist are skipped."""
        springs = self._spring
        for i, r in zip(np.asarray(joint_ids).tolist(), np.asarray(rest_angle_rad).tolist(),
                        strict=True):
            sp = springs.get(i)
            if sp is not None:
                sp.rest_angle = r

    def rest_angles(self, joint_ids: np.ndarray) -> np.ndarray:
        """Current rest angles (k,) of the springs of ``joint_ids`` (NaN where none)."""
        return np.array([self._spring[i].rest_angle if i in self._spring else np.nan
                         for i in np.asarray(joint_ids).tolist()], dtype=float)

    def set_radii(self, seg_ids: np.ndarray, radius_m: np.ndarray) -> None:
        """Set the capsule radii of ``seg_ids`` (between steps; a compressible web, see
        dem.web). Mass is unchanged; a dynamic segment keeps the chain's moment (the engine
        would recompute it from the new radius). Segments no longer there are skipped."""
        shapes, bodies = self._shapes, self._bodies
        moment = self.chain.segment_moment_kg_m2
        dynamic = pymunk.Body.DYNAMIC
        for i, r in zip(np.asarray(seg_ids).tolist(), np.asarray(radius_m).tolist(),
                        strict=True):
            sh = shapes.get(i)
            if sh is None:
                continue
            sh.unsafe_set_radius(r)
            body = bodies[i]
            if body.body_type == dynamic:
                body.moment = moment

    def radii(self, seg_ids: np.ndarray) -> np.ndarray:
        """Current capsule radii (k,) of ``seg_ids`` (NaN where none)."""
        return np.array([self._shapes[i].radius if i in self._shapes else np.nan
                         for i in np.asarray(seg_ids).tolist()], dtype=float)

    def remove_segment(self, seg_id: int) -> None:
        """Remove a segment and the joints to its neighbours."""
        for j in (seg_id, seg_id + 1):
            if j in self._pivot:
                self.space.remove(self._pivot.pop(j), self._spring.pop(j))
        body = self._bodies.pop(seg_id)
        self.space.remove(body, self._shapes.pop(seg_id))
        del self._seg_of_body[body.id]
        self._id_map_dirty = True

    def n_segments(self) -> int:
        return len(self._bodies)

    def segment_ids(self) -> list[int]:
        """The ids of the segments in the world, ascending."""
        return sorted(self._bodies)

    def id_bound(self) -> int:
        """One past the largest segment id in the world (0 when empty)."""
        return max(self._bodies, default=-1) + 1

    def segment_pose(self, seg_id: int) -> tuple[tuple[float, float], float]:
        """((x, y) m, angle rad) of one segment."""
        b = self._bodies[seg_id]
        p = b.position
        return (p.x, p.y), b.angle

    def segment_local_to_world(self, seg_id: int, local: tuple[float, float]) -> np.ndarray:
        return np.array(self._bodies[seg_id].local_to_world(local))

    def set_segment_group(self, seg_id: int, group: int, *, collide: bool = True) -> None:
        """Put segment ``seg_id`` in pymunk shape group ``group`` (shapes of one nonzero group
        never touch each other); ``collide=False`` makes it touch nothing at all."""
        self._shapes[seg_id].filter = pymunk.ShapeFilter(
            group=group, categories=TOW_CATEGORY,
            mask=pymunk.ShapeFilter.ALL_MASKS() if collide else 0)

    def apply_force(
        self, seg_id: int, force_N: tuple[float, float], point_m: tuple[float, float] | None = None
    ) -> None:
        """Add a world-frame force to segment ``seg_id`` at world point ``point_m`` (default its
        centre) for the next pymunk step only (pymunk clears forces after every step: call it
        before each substep, see :meth:`step`'s ``before_substep``)."""
        b = self._bodies[seg_id]
        b.apply_force_at_world_point(tuple(force_N), b.position if point_m is None else point_m)

    def joint(self, seg_id: int):
        """The pivot joining ``seg_id - 1`` to ``seg_id`` (an opaque handle for
        :meth:`constraint_force_N`)."""
        return self._pivot[seg_id]

    # -- generic constraints to the world frame ------------------------------------------
    def add_anchor(self, position_m: tuple[float, float]) -> pymunk.Body:
        """A kinematic anchor body (nips, pins, moving anchors); the handle is opaque."""
        body = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
        body.position = position_m
        self.space.add(body)
        return body

    def move_anchor(self, anchor, position_m: tuple[float, float]) -> None:
        """Put an anchor (from :meth:`add_anchor`) at ``position_m``; the constraints on it
        see the new place from the next step."""
        anchor.position = position_m
        self.space.reindex_shapes_for_body(anchor)

    def pin_to_anchor(self, anchor, seg_id: int, local: tuple[float, float]):
        j = pymunk.PivotJoint(anchor, self._bodies[seg_id], (0.0, 0.0), local)
        j.collide_bodies = False
        self.space.add(j)
        return j

    def rope_to_anchor(
        self, anchor, seg_id: int, local, length_m: float, max_force_N: float,
        max_speed_m_per_s: float = math.inf, correction_per_step: float = 0.2,
    ):
        """A slide joint (rope) of max length ``length_m`` from anchor to a segment point.

        A rope whose length is shortened every step must close the error that opens each
        step at once, not at pymunk's default rate (10 % per 1/60 s), or the tow lags behind
        the rope by speed / rate. ``correction_per_step`` is the fraction of the error closed
        per outer step (the caller shortens the rope once per outer step; with substeps the
        correction is spread over them, not repeated in each: closing 20 % in every substep
        snatches the held segment and opens the joints next to it), ``max_speed_m_per_s``
        caps the correcting speed.
        """
        j = pymunk.SlideJoint(anchor, self._bodies[seg_id], (0.0, 0.0), local, 0.0, length_m)
        j.collide_bodies = False
        j.max_force = max_force_N
        j.error_bias = (1.0 - correction_per_step) ** (1.0 / self.solver.dt_s)
        j.max_bias = max_speed_m_per_s
        self.space.add(j)
        self._tracked[j] = 0.0
        return j

    def set_rope_length(self, handle, length_m: float) -> None:
        handle.max = length_m

    def remove_constraint(self, handle) -> None:
        self.space.remove(handle)
        self._tracked.pop(handle, None)

    def constraint_force_N(self, handle) -> float:
        """Magnitude of a constraint's force over the last outer step: for a rope, its
        impulse summed over the substeps / dt (one substep's alone would miss the others);
        for other constraints, the last pymunk step's."""
        if self.solver.substeps > 1 and handle in self._tracked:
            return float(self._tracked[handle]) / self.solver.dt_s
        return float(handle.impulse) / self.substep_dt

    # -- checkpoints --------------------------------------------------------------------------
    def __getstate__(self) -> dict:
        state = dict(self.__dict__)
        state["_buf"] = None  # cffi buffers do not pickle; made anew on load
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.__dict__.setdefault("_tracked", {})
        self._buf = pb.Buffer()
        # body ids are addresses: new after a load
        self._seg_of_body = {b.id: k for k, b in self._bodies.items()}
        self._wall_of_body = {b.id: i for b, i in zip(self._wall_bodies, state["_wall_parts"],
                                                     strict=True)}
        self._id_map_dirty = True
        # pymunk pickles the shapes but not the broad phase: a loaded space is on the BB tree
        # again, 1.2-1.3x slower on a packed box, until the hash is chosen anew
        if self.solver.spatial_hash_cell_m > 0:
            self.space.use_spatial_hash(self.solver.spatial_hash_cell_m,
                                        self.solver.spatial_hash_count)

    # -- stepping ---------------------------------------------------------------------------
    def step(self, before_substep=None) -> None:
        """Advance one outer step (``substeps`` pymunk steps of dt / substeps); the optional
        ``before_substep()`` runs before each pymunk step (to apply forces)."""
        h = self.substep_dt
        many = self.solver.substeps > 1 and self._tracked
        if many:
            for c in self._tracked:
                self._tracked[c] = 0.0
        for _ in range(self.solver.substeps):
            if before_substep is not None:
                before_substep()
            self.space.step(h)
            if many:
                for c in self._tracked:
                    self._tracked[c] += c.impulse

    # -- state --------------------------------------------------------------------------------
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
