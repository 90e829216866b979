"""Build a J-box scene from a Model: only the parts the scenario declares.

A scene is the world plus its updaters. Walls come from ``[jbox]``, the chain and its feed
from ``[tow]`` + ``[emitter]``, the nip from ``[puller]``. The scene also keeps the
per-segment records (laid time, arc length, pulled time, rest angle) as growing arrays.
"""

from __future__ import annotations

import bisect
from dataclasses import dataclass, field

import numpy as np

from dem.feeder import ChainFeeder
from dem.hinges import PlasticHinges, step_plastic
from dem.web import WebState
from dem.world import World
from plaiting.geometry import WALL_PARTS
from plaiting.scenario_sections import NO_TOW_THICKNESS_M
from plaiting.sim.level import LevelController, make_level_controller
from plaiting.sim.model import Model
from plaiting.sim.puller import Puller
from plaiting.sim.tilt_feedback import TiltController, make_controller


@dataclass
class TowRecord:
    """Per-segment records, index = segment id (growing lists, turned into arrays on write)."""

    laid_time_s: list[float] = field(default_factory=list)
    pulled_time_s: list[float] = field(default_factory=list)

    def on_release(self, seg_id: int, time_s: float) -> None:
        """The feeder released ``seg_id`` at ``time_s``."""
        self.laid_time_s.append(time_s)
        self.pulled_time_s.append(np.nan)

    def arrays(self, segment_length_m: float, crimp, n: int | None = None, hinges=None
               ) -> dict[str, np.ndarray]:
        """The records as (n,) arrays; ids past the released ones (the segment still in the
        nozzle) get NaN laid and pulled times. ``n`` defaults to the released count.
        ``rest_angle_rad`` is the current rest angle: the plastic set where ``hinges`` holds
        one, else the crimp's."""
        k = len(self.laid_time_s)
        n = k if n is None else max(n, k)
        ids = np.arange(n)
        pad = np.full(n - k, np.nan)
        if hinges is not None:
            rest = hinges.rest_of(ids)
        else:
            rest = crimp.rest_angles(ids) if crimp else np.zeros(n)
        return {
            "laid_time_s": np.concatenate([np.asarray(self.laid_time_s, dtype=float), pad]),
            "arc_length_m": (ids + 0.5) * segment_length_m,
            "pulled_time_s": np.concatenate([np.asarray(self.pulled_time_s, dtype=float),
                                             pad]),
            "rest_angle_rad": rest,
        }


@dataclass
class Scene:
    model: Model
    world: World
    feeder: ChainFeeder | None
    puller: Puller | None
    record: TowRecord
    walls_face: dict[str, np.ndarray]
    controller: TiltController | None = None
    level: LevelController | None = None
    hinges: PlasticHinges | None = None  # the plastic set (tow.model = "plastic")
    web: WebState | None = None  # the compressible web (tow.web = "compressible")


def build_scene(model: Model) -> Scene:
    world = World(model.solver)
    faces: dict[str, np.ndarray] = {}
    g = model.geometry
    thick = model.chain.radius_m * 2 if model.chain else NO_TOW_THICKNESS_M
    if g is not None:
        faces = g.faces(thick)
        centres = g.capsule_centres(thick)
        for index, part in enumerate(WALL_PARTS):
            if part == "bend_inner":
                world.add_wall_disc((0.0, 0.0), g.a, model.wall_shape_friction, index)
            else:
                world.add_wall_polyline(
                    centres[part], g.wall_radius_m, model.wall_shape_friction, index
                )
    record = TowRecord()
    feeder = None
    if model.chain is not None:
        world.set_chain(model.chain)
        if model.wall_pair_friction_override is not None:
            world.set_wall_pair_friction(
                model.wall_pair_friction_override, model.chain.collision_type
            )
    if model.arm is not None and model.chain is not None:
        feeder = ChainFeeder(
            world,
            model.arm,
            model.feed_speed_m_per_s,
            (0.0, -1.0),
            model.crimp,
            np.random.default_rng([model.run.seed, 1]),
            lateral_jitter_m_per_s=model.jitter_m_per_s,
            on_release=record.on_release,
        )
    puller = None
    if model.puller is not None and model.chain is not None:
        p = model.puller
        puller = Puller(
            world,
            p.nip_m,
            p.speed_m_per_s,
            p.start_height_m,
            (g.a, g.b),
            p.max_force_N,
            p.min_segments,
            threaded=p.threaded,
            land_speed_m_per_s=p.land_speed_m_per_s,
        )
    level = None
    if model.level is not None and puller is not None:
        level = make_level_controller(model.level, model.feed_speed_m_per_s, g.width_m)
        puller.speed = level.speed_m_per_s
    controller = None
    if model.tilt_feedback is not None and puller is not None:
        controller = make_controller(model.tilt_feedback, model.puller.speed_m_per_s,
                                     model.run.seed)
    hinges = None
    if model.plastic is not None and model.chain is not None:
        hinges = model.plastic.state(model.crimp, model.chain)
    web = WebState(model.web, model.chain.segment_length_m) if model.web is not None and \
        model.chain is not None else None
    return Scene(model, world, feeder, puller, record, faces, controller, level, hinges, web)


PLASTIC_AFTER_S = 0.1  # a joint takes part in the plastic set this long after its release


def plastic_step(scene: Scene, time_s: float, dt_s: float) -> None:
    """Between steps: advance the scene's plastic set by ``dt_s`` (see dem.hinges) on the
    joints whose segments left the nozzle at least PLASTIC_AFTER_S before ``time_s`` (the
    crimp forms as a segment leaves the nozzle straight; that is not a set)."""
    laid = scene.record.laid_time_s
    last = bisect.bisect_right(laid, time_s - PLASTIC_AFTER_S) - 1
    if last >= 1:
        step_plastic(scene.world, scene.hinges, dt_s, last)


def web_step(scene: Scene, step: int) -> bool:
    """After outer step ``step``: on every ``interval_s`` of the web's law, read the last
    step's contacts, update each segment's thickness (dem.web) and give the engine the
    ones that moved. Returns whether it updated."""
    web = scene.web
    k = max(1, round(web.law.interval_s / scene.model.solver.dt_s))
    if step % k:
        return False
    world = scene.world
    moved, thick = web.update(world.id_bound(), world.contacts())
    if len(moved):
        world.set_radii(moved, 0.5 * thick)
    return True
