"""Compile a validated scenario into an immutable Model: every derived number, computed once.

The scenario says what the user chose; the model says what that means for the simulator:
segment mass and moment, joint stiffness, pymunk friction values (pymunk multiplies the two
shapes' values, so the physical pair values are converted here), the wall thickness that the
fastest tow cannot cross in one step, the arm path, the nip position, the solver settings.
It also refuses, up front, scenarios that cannot be stable (:func:`stability_limits`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dem.chain import ChainDef, Crimp, shape_friction_pair
from dem.constants import STANDARD_GRAVITY_M_PER_S2
from dem.hinges import CreaseCrimp, PlasticHinges
from dem.web import WebLaw
from dem.world import SolverDef
from plaiting.errors import InputError
from plaiting.geometry import JBoxGeometry
from plaiting.scenario import ScenarioDef
from plaiting.scenario_sections import NO_TOW_SEGMENT_LENGTH_M, NO_TOW_THICKNESS_M
from plaiting.sim.emitter import ArmPath

G = STANDARD_GRAVITY_M_PER_S2


@dataclass(frozen=True)
class PullerModel:
    nip_m: tuple[float, float]
    speed_m_per_s: float
    start_height_m: float
    max_force_N: float
    min_segments: int
    threaded: bool = False  # grip the leading end once it lies in the bend
    land_speed_m_per_s: float = 0.0  # ... and moves slower than this (half the feed speed)
    max_speed_m_per_s: float = 0.0  # fastest the nip can run (level control may speed it up)


@dataclass(frozen=True)
class RunModel:
    """The run's own settings (``[run]``, ``[outputs]``): seed, length, writing cadence."""

    seed: int
    sim_time_s: float  # simulated time of this run (s), from its start (or its state's time)
    frame_interval_s: float
    checkpoint_interval_s: float  # 0 = none
    start_state: str | None  # a shipped state's name or a .jbxstate path
    keep_states: bool
    contacts: bool  # write per-frame contacts


@dataclass(frozen=True)
class LevelModel:
    """Level control (:mod:`plaiting.sim.level`): PI gains per duct width of level error, the
    bed height to hold (m above the bend centre), V / U while filling, the sensor period (s)."""

    kp: float
    ki_per_s: float
    min_ratio: float
    max_ratio: float
    target_height_m: float
    fill_ratio: float
    sample_period_s: float


@dataclass(frozen=True)
class TiltFeedbackModel:
    """Tilt feedback (:mod:`plaiting.sim.tilt_feedback`): PI gains per degree of tilt error, the
    speed ratio's limits, the sensor period (s), noise (deg) and setpoint (deg), and the
    stretch of readings (s) the law acts on the mean of (0: each reading)."""

    kp_per_deg: float
    ki_per_deg_s: float
    min_ratio: float
    max_ratio: float
    sample_period_s: float
    noise_deg: float
    setpoint_deg: float
    average_s: float = 0.0


def _fields_of(cls, section) -> dict:
    """The values of a scenario section that a compiled definition of the same names keeps."""
    return {f: getattr(section, f) for f in cls.__dataclass_fields__}


def run_model(scn: ScenarioDef) -> RunModel:
    r = scn.run
    return RunModel(seed=int(r.seed), sim_time_s=float(r.sim_time_s),
                    frame_interval_s=float(r.frame_interval_s),
                    checkpoint_interval_s=float(r.checkpoint_interval_s),
                    start_state=r.start_state or None, keep_states=bool(r.keep_states),
                    contacts=bool(scn.outputs.contacts))


def level_model(scn: ScenarioDef) -> LevelModel | None:
    """Level control as compiled: None when the section is absent or disabled."""
    lc = scn.level_control
    return LevelModel(**_fields_of(LevelModel, lc)) if lc is not None and lc.enabled else None


def tilt_feedback_model(scn: ScenarioDef) -> TiltFeedbackModel | None:
    """Tilt feedback as compiled: None when the section is absent or disabled."""
    c = scn.tilt_feedback
    return (TiltFeedbackModel(**_fields_of(TiltFeedbackModel, c))
            if c is not None and c.enabled else None)


@dataclass(frozen=True)
class PlasticDef:
    """Plastic set of the tow's hinges (docs/tow.md): yield torques (N m, inf = never) and the
    rate law's relaxation time (s, 0 = return map)."""

    yield_crease_N_m: float
    yield_soft_N_m: float
    relaxation_s: float

    def state(self, crimp, chain: ChainDef) -> PlasticHinges:
        """A fresh mutable plastic state for a chain of ``crimp`` (one per run)."""
        return PlasticHinges(crimp, self.yield_crease_N_m, self.yield_soft_N_m,
                             self.relaxation_s, chain.joint_stiffness_N_m_per_rad)


@dataclass(frozen=True)
class Model:
    """Everything a J-box run needs, derived once from a ScenarioDef.

    ``scenario`` is kept for what the run stores (its text, digest and provenance); nothing
    that steps the run reads it: every setting a run uses is one of the fields below."""

    scenario: ScenarioDef
    run: RunModel
    geometry: JBoxGeometry | None
    chain: ChainDef | None
    crimp: Crimp | CreaseCrimp | None
    arm: ArmPath | None
    feed_speed_m_per_s: float
    jitter_m_per_s: float
    puller: PullerModel | None
    solver: SolverDef
    wall_shape_friction: float
    wall_pair_friction_override: float | None
    max_speed_m_per_s: float
    n_steps: int
    feed_steps: int
    plastic: PlasticDef | None = None
    web: WebLaw | None = None  # the compressible web (tow.web = "compressible")
    level: LevelModel | None = None  # level control, when on
    tilt_feedback: TiltFeedbackModel | None = None  # tilt feedback, when on
    tow_model: str = ""  # the tow's model name ([tow] model), for the run file
    crimp_stiffness_N_m_per_rad: float = 0.0  # the crimp's joint stiffness, for the run file

    def __setstate__(self, state: dict) -> None:
        """A model pickled before a field existed (a checkpoint or shipped state) gets it
        compiled from its own scenario, as this version would have."""
        scn = state["scenario"]
        missing = {"run": lambda: run_model(scn), "level": lambda: level_model(scn),
                   "tilt_feedback": lambda: tilt_feedback_model(scn),
                   "tow_model": lambda: _tow_model_name(scn),
                   "crimp_stiffness_N_m_per_rad": lambda: _crimp_stiffness(
                       scn, state["chain"])}
        for name, make in missing.items():
            if name not in state:
                state[name] = make()
        for k, v in state.items():
            object.__setattr__(self, k, v)


def _max_speed(scn: ScenarioDef) -> float:
    """Fastest the tow can move: feed speed plus free fall over the box's full height."""
    u = scn.emitter.speed_m_per_min / 60.0 if scn.emitter else 0.0
    j = scn.jbox
    fall = 0.0
    if j is not None:
        drop = scn.emitter.drop_height_m if scn.emitter else 0.0
        fall = j.inlet_height_m + drop + j.inner_radius_m + j.width_m
    return math.sqrt(u * u + 2 * G * fall)


def stability_limits(scn: ScenarioDef) -> dict[str, float]:
    """Up-front limits on the pymunk step h = dt / substeps (s).

    tunnel_h_s: two tow capsules moving apart at the fastest speed pass through each other
        when one step carries them further than the sum of their radii (the thickness);
        walls are made thicker than that, see compile.
    spring_h_s: an explicit bending spring of stiffness k between segments of moment I is
        stable while k h^2 (1/I_a + 1/I_b) < 1, i.e. h < sqrt(I / (2 k)).
    """
    t = scn.tow
    out = {}
    if t is None:
        return out
    chain = _chain(scn)
    v = _max_speed(scn)
    thin = t.web_min_thickness_m if t.web == "compressible" else t.thickness_m
    out["tunnel_h_s"] = thin / v if v > 0 else math.inf  # the thinnest the tow gets
    k = max_joint_stiffness(scn)
    out["spring_h_s"] = math.sqrt(chain.segment_moment_kg_m2 / (2 * k)) if k > 0 else math.inf
    return out


AUTO_SUBSTEP_MARGIN = 0.5  # "auto" substeps keep the pymunk step within half of each limit


def resolved_substeps(scn: ScenarioDef) -> int:
    """``solver.substeps`` as a number: ``"auto"`` is the fewest substeps that keep
    dt / substeps <= AUTO_SUBSTEP_MARGIN x min(tunnelling, bending-spring limit)."""
    s = scn.solver
    if s.substeps != "auto":
        return int(s.substeps)
    lim = min(stability_limits(scn).values(), default=math.inf)
    if not math.isfinite(lim):
        return 1
    return max(1, math.ceil(s.dt_s / (AUTO_SUBSTEP_MARGIN * lim) - 1e-9))


def tow_crimp(t, phase: float) -> Crimp | CreaseCrimp:
    """The tow's crimp: a sine on every joint (stiffness B / l), or, with
    ``crimp_stiffness_N_m_per_rad``, a zigzag of crease hinges every half wavelength;
    ``phase`` in [0, 1) sets where along the chain the pattern starts."""
    if t.crimp_stiffness_N_m_per_rad is None:
        return Crimp(t.segment_length_m, t.crimp_wavelength_m, t.crimp_amplitude_m,
                     2 * math.pi * phase)
    legs = int(round(t.crimp_wavelength_m / (2 * t.segment_length_m)))
    return CreaseCrimp(t.segment_length_m, legs, t.crimp_amplitude_m,
                       t.crimp_stiffness_N_m_per_rad, t.bending_stiffness,
                       int(phase * 2 * legs) % legs)


def tow_plastic(t) -> PlasticDef | None:
    """The plastic set of ``[tow]``, or None for the elastic tow."""
    if t.model != "plastic":
        return None
    inf = math.inf
    return PlasticDef(
        t.crimp_yield_torque_N_m if t.crimp_yield_torque_N_m is not None else inf,
        t.bend_yield_torque_N_m if t.bend_yield_torque_N_m is not None else inf,
        t.plastic_relaxation_s,
    )


def tow_web(t, depth_m: float, dt_s: float) -> WebLaw | None:
    """The compressible web of ``[tow]`` (docs/tow.md), or None for rigid capsules.
    ``depth_m``: the web width c the chain stands for; the update interval is rounded to
    whole steps of ``dt_s``."""
    if t.web != "compressible":
        return None
    steps = max(1, round(t.web_update_interval_s / dt_s))
    return WebLaw(t.thickness_m, t.web_min_thickness_m, t.web_p0_Pa, t.web_set_kept,
                  depth_m, t.web_smoothing_s, steps * dt_s)


def max_joint_stiffness(scn: ScenarioDef) -> float:
    """Stiffest joint of the tow (N m/rad): B / l, or the larger of the crease and soft
    hinges of a crease crimp."""
    t = scn.tow
    crimp = tow_crimp(t, 0.0)
    if isinstance(crimp, CreaseCrimp):
        return crimp.max_stiffness_N_m_per_rad()
    return _chain(scn).joint_stiffness_N_m_per_rad


def tow_chain(t, shape_friction: float) -> ChainDef:
    """The engine's chain of a ``[tow]`` section (its links, thickness, mass per length,
    bending stiffness and damping) with the tow shapes' friction ``shape_friction`` (the
    tow's share of the product rule against a wall: :func:`dem.chain.shape_friction_pair`).
    The one builder of a tow's chain: the J-box model and the validation scenes use it."""
    return ChainDef(
        segment_length_m=t.segment_length_m,
        radius_m=0.5 * t.thickness_m,
        linear_density_kg_per_m=t.linear_density_kg_per_m,
        bending_stiffness_N_m2=t.bending_stiffness,
        bending_damping_ratio=t.bending_damping_ratio,
        friction=shape_friction,
    )


def _chain(scn: ScenarioDef) -> ChainDef:
    t = scn.tow
    wall_mu = scn.jbox.wall_friction if scn.jbox else 0.0
    f_tow, _ = shape_friction_pair(t.friction, wall_mu)
    return tow_chain(t, f_tow)


def _tow_model_name(scn: ScenarioDef) -> str:
    return scn.tow.model if scn.tow is not None else ""


def _crimp_stiffness(scn: ScenarioDef, chain: ChainDef | None) -> float:
    """The crimp's joint stiffness (N m/rad): the tow's own value, else the chain's."""
    if scn.tow is not None and scn.tow.crimp_stiffness_N_m_per_rad is not None:
        return float(scn.tow.crimp_stiffness_N_m_per_rad)
    return float(chain.joint_stiffness_N_m_per_rad) if chain is not None else 0.0


def _hash_cells(geometry: JBoxGeometry | None, scn: ScenarioDef) -> int:
    """Spatial-hash cell count: about 10 per shape the box can hold packed (pymunk advice)."""
    if geometry is None or scn.tow is None:
        return 10000
    n = geometry.area_m2() / (scn.tow.segment_length_m * scn.tow.thickness_m)
    return int(min(max(10 * n, 1000), 2_000_000))


def compile_model(scn: ScenarioDef) -> Model:
    """Derive the Model; raises InputError for a scenario that cannot be stable."""
    s = scn.solver
    substeps = resolved_substeps(scn)
    h = s.dt_s / substeps
    limits = stability_limits(scn)
    for name, key in (("tunnel_h_s", "tunnelling"), ("spring_h_s", "bending spring")):
        lim = limits.get(name, math.inf)
        if h > lim:
            need = math.ceil(s.dt_s / lim)
            raise InputError(
                f"solver step too long for the {key} limit: dt_s/substeps = {h:.3g} s > "
                f"{lim:.3g} s",
                "solver.dt_s, solver.substeps",
                f"use solver.substeps >= {need} or solver.dt_s <= {lim:.3g}",
            )
    rng = np.random.default_rng(scn.run.seed)
    arm_phase, crimp_phase = rng.random(2)

    geometry = chain = crimp = arm = puller = None
    wall_f = 0.5
    wall_override = None
    v_max = _max_speed(scn)
    if scn.tow is not None:
        t = scn.tow
        chain = _chain(scn)
        crimp = tow_crimp(t, float(crimp_phase))
    if scn.jbox is not None:
        j = scn.jbox
        thick = scn.tow.thickness_m if scn.tow else NO_TOW_THICKNESS_M
        # walls: thicker than the fastest tow moves in one step, and than the tow itself
        radius = j.wall_thickness_m / 2 if j.wall_thickness_m else max(2 * v_max * h, thick)
        if radius > j.inner_radius_m:
            raise InputError(
                f"wall thickness {2 * radius:.3g} m exceeds the bend's inner diameter",
                "jbox.wall_thickness_m, jbox.inner_radius_m",
                "use a thinner wall or a larger inner radius",
            )
        geometry = JBoxGeometry(
            width_m=j.width_m,
            inner_radius_m=j.inner_radius_m,
            inlet_height_m=j.inlet_height_m,
            outlet_height_m=j.outlet_height_m,
            depth_m=j.depth_m if j.depth_m else 2.0 * j.width_m,
            wall_radius_m=radius,
        )
        if scn.tow is not None:
            _, wf = shape_friction_pair(scn.tow.friction, j.wall_friction)
            if wf is None:
                wall_override = j.wall_friction
                wall_f = 0.0
            else:
                wall_f = wf
    if scn.emitter is not None:
        e = scn.emitter
        if geometry is not None:
            clear = scn.tow.thickness_m + scn.tow.crimp_amplitude_m
            x_lo, x_hi = -geometry.b + clear, -geometry.a - clear
            y = geometry.inlet_height_m + e.drop_height_m
        else:
            x_lo, x_hi, y = -0.5, 0.5, e.drop_height_m
        period = e.period_s
        if e.arm_speed_ratio is not None:
            period = 2.0 * (x_hi - x_lo) / (e.arm_speed_ratio * e.speed_m_per_min / 60.0)
        arm = ArmPath(x_lo, x_hi, y, period, float(arm_phase), e.enabled,
                      inner_dwell=e.inner_dwell_fraction,
                      modulation_amplitude_m=e.modulation_amplitude_m,
                      modulation_frequency_hz=e.modulation_frequency_hz)
    if scn.puller is not None and scn.puller.enabled and geometry is not None:
        p = scn.puller
        lam = scn.tow.linear_density_kg_per_m if scn.tow else 0.3
        thick = scn.tow.thickness_m if scn.tow else NO_TOW_THICKNESS_M
        box_mass = geometry.area_m2() * lam / thick
        ell = scn.tow.segment_length_m if scn.tow else NO_TOW_SEGMENT_LENGTH_M
        puller = PullerModel(
            nip_m=(0.5 * (geometry.a + geometry.b) + p.nip_offset_m,
                   geometry.outlet_height_m + p.nip_height_m),
            speed_m_per_s=p.speed_m_per_min / 60.0,
            start_height_m=p.start_outlet_height_m,
            max_force_N=p.max_force_N if p.max_force_N else 20.0 * box_mass * G,
            min_segments=max(1, math.ceil(geometry.width_m / ell)),
            threaded=p.start == "threaded",
            land_speed_m_per_s=0.5 * (scn.emitter.speed_m_per_min / 60.0 if scn.emitter
                                      else p.speed_m_per_min / 60.0),
            max_speed_m_per_s=p.speed_m_per_min / 60.0 if scn.level_control is None
            else scn.level_control.max_ratio * scn.emitter.speed_m_per_min / 60.0,
        )
    solver = SolverDef(
        dt_s=s.dt_s,
        substeps=substeps,
        iterations=s.iterations,
        collision_slop_m=s.collision_slop_fraction
        * (scn.tow.thickness_m if scn.tow else NO_TOW_THICKNESS_M),
        collision_bias=s.collision_bias,
        spatial_hash_cell_m=2 * (scn.tow.segment_length_m if scn.tow else NO_TOW_SEGMENT_LENGTH_M)
        if s.broad_phase == "spatial_hash"
        else 0.0,
        spatial_hash_count=_hash_cells(geometry, scn),
        damping=s.damping,
    )
    run = scn.run
    n_steps = int(round(run.sim_time_s / s.dt_s))
    feed_time = run.feed_time_s if run.feed_time_s is not None else run.sim_time_s
    return Model(
        scenario=scn,
        run=run_model(scn),
        level=level_model(scn),
        tilt_feedback=tilt_feedback_model(scn),
        tow_model=_tow_model_name(scn),
        crimp_stiffness_N_m_per_rad=_crimp_stiffness(scn, chain),
        geometry=geometry,
        chain=chain,
        crimp=crimp,
        arm=arm,
        feed_speed_m_per_s=scn.emitter.speed_m_per_min / 60.0 if scn.emitter else 0.0,
        jitter_m_per_s=scn.emitter.jitter_m_per_s if scn.emitter else 0.0,
        puller=puller,
        solver=solver,
        wall_shape_friction=wall_f,
        wall_pair_friction_override=wall_override,
        max_speed_m_per_s=v_max,
        n_steps=n_steps,
        feed_steps=int(round(feed_time / s.dt_s)),
        plastic=tow_plastic(scn.tow) if scn.tow is not None else None,
        web=tow_web(scn.tow, geometry.depth_m if geometry is not None else 1.0, s.dt_s)
        if scn.tow is not None else None,
    )
