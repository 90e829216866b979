"""The scenario's sections: one frozen, strictly typed pydantic model per TOML section.

``[jbox]`` (the box's geometry), ``[tow]`` (the chain of crimped segments), ``[emitter]``
(the feed and the plaiting arm), ``[puller]`` (the nip), ``[level_control]`` and
``[tilt_feedback]`` (the nip's two controllers), ``[solver]``, ``[run]``, ``[outputs]``,
``[model1d]`` (the 1D model beside a run) and ``[continuum]`` (the plastic flow model). Each
field states its unit, its default and why in its description (docs/scenario-keys.md is
generated from them); ranges are the plant's widened for scaled model boxes. A section checks
its own fields and their combinations; what spans sections, and reading files into these
models, is :mod:`plaiting.scenario`'s. Types are strict (no string for a number, no 10.0 for
an integer) and every float is finite.

The table of the sections (:data:`SECTIONS`, name -> model) and the sections renamed since
scenarios were first stored (:data:`RENAMED_SECTIONS`, :func:`renamed_sections`) are here
too, so the loader and the stored texts (:mod:`plaiting.scenario_stored`) share one list.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field

MAX_SEED = 2**63 - 1  # stored as a 64-bit integer in the run file


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


class JBoxDef(_Section):
    """J-box geometry: origin at the bend centre, inlet on the left (x < 0), outlet right."""

    width_m: float = Field(0.2, gt=0, le=2.0, description="duct width w (plant 0.3-1.0 m)")
    inlet_height_m: float = Field(0.6, gt=0, le=8.0, description="inlet duct height h above "
                                  "the bend centre (plant 1-4 m)")
    inner_radius_m: float = Field(0.08, gt=0, le=2.0, description="bend inner radius a "
                                  "(plant 0.1-0.4 m); outer radius b = a + w")
    outlet_height_m: float = Field(0.4, gt=0, le=8.0, description="outlet duct height above "
                                   "the bend centre")
    wall_friction: float = Field(0.3, ge=0, le=2.0, description="tow-wall friction mu")
    depth_m: float | None = Field(None, gt=0, le=4.0, description="box depth c = tow web "
                                  "width, for bulk density; default 2 w (the plant's c:w)")
    wall_thickness_m: float | None = Field(None, gt=0, le=0.5, description="wall thickness; "
                                           "default: thick enough that the fastest tow cannot "
                                           "cross it in one step (see plaiting.sim.model)")


# Length scales a scene without a [tow] section (a validation scene of walls alone) still
# needs: wall thickness, collision slop, the recorder's line widths.
NO_TOW_THICKNESS_M = 0.005
NO_TOW_SEGMENT_LENGTH_M = 0.01


class TowDef(_Section):
    """The tow as a crimped chain (see dem.chain)."""

    segment_length_m: float = Field(0.01, gt=0, le=0.2, description="chain segment length l")
    thickness_m: float = Field(0.004, gt=0, le=0.05, description="capsule diameter: the "
                               "compressed tow thickness (plant web about 5 mm)")
    crimp_wavelength_m: float = Field(0.04, gt=0, le=0.5, description="crimp wavelength "
                                      "(plant 1-10 cm); at least 4 segments long")
    crimp_amplitude_m: float = Field(0.004, ge=0, le=0.1, description="crimp amplitude; the "
                                     "loose tow's bulk comes from it")
    bending_stiffness: float = Field(2e-4, ge=0, le=10.0, description="bending stiffness B "
                                     "in N m^2 (sets the gravito-bending length)")
    linear_density_kg_per_m: float = Field(0.33, gt=0, le=5.0, description="wet tow mass per "
                                           "metre (plant: 0.12 kg/m dry x 2.8 at 180 % moisture)")
    friction: float = Field(0.5, ge=0, le=2.0, description="tow-tow friction mu")
    bending_damping_ratio: float = Field(0.5, ge=0, le=10.0, description="joint damping as a "
                                         "fraction of critical")
    # crimp and bending apart, plastic set (docs/tow.md)
    model: Literal["elastic", "plastic"] = Field("elastic", description="elastic: springs "
                                                 "return to their rest angles; plastic: a "
                                                 "hinge loaded past its yield torque keeps "
                                                 "part of its bend (rest angles creep)")
    crimp_stiffness_N_m_per_rad: float | None = Field(None, gt=0, le=100.0, description="crease "
                                                      "hinge stiffness k_c: the crimp becomes "
                                                      "a zigzag with creases every half "
                                                      "wavelength, the joints between carry B; "
                                                      "default: a sine crimp on every joint, "
                                                      "all of stiffness B / l")
    crimp_yield_torque_N_m: float | None = Field(None, gt=0, description="plastic: torque past "
                                                 "which a crease hinge creeps; default never "
                                                 "(ignored by the elastic model)")
    bend_yield_torque_N_m: float | None = Field(None, gt=0, description="plastic: torque past "
                                                "which a bending (non-crease) hinge creeps; "
                                                "default never")
    plastic_relaxation_s: float = Field(0.0, ge=0, le=100.0, description="plastic: relaxation "
                                        "time of the creep rate law; 0 = return map (the "
                                        "torque is put back on the yield value at once)")
    # the compressible web (docs/tow.md): thickness_m is then the loose web's
    web: Literal["rigid", "compressible"] = Field("rigid", description="rigid: capsules of "
                                                  "tow.thickness_m; compressible: each "
                                                  "segment thins under its contacts' load "
                                                  "(van Wyk law) from tow.thickness_m (loose) "
                                                  "to web_min_thickness_m and keeps a set")
    web_min_thickness_m: float | None = Field(None, gt=0, le=0.05, description="compressible: "
                                              "the thinnest the web gets (fibres packed "
                                              "solid); required with web = compressible")
    web_p0_Pa: float | None = Field(None, gt=0, le=1e7, description="compressible: p_0 of "
                                    "t = t_0 (1 + p / p_0)^(-1/3), the pressure that thins "
                                    "the loose web by 2^(1/3); required with web = "
                                    "compressible")
    web_set_kept: float = Field(0.8, ge=0, le=1.0, description="compressible: share of the "
                                "compression strain kept when the load comes off (1: none "
                                "recovered, 0: elastic)")
    web_smoothing_s: float = Field(0.02, ge=0, le=10.0, description="compressible: time "
                                   "constant of the low pass on each segment's contact load")
    web_update_interval_s: float = Field(0.005, gt=0, le=1.0, description="compressible: "
                                         "simulated time between thickness updates (rounded "
                                         "to whole solver steps)")


class EmitterDef(_Section):
    """The plaiting arm: a feed point sweeping 2 w per period across the inlet."""

    enabled: bool = Field(True, description="false: the tow falls from a fixed point above "
                          "the inlet centre")
    speed_m_per_min: float = Field(30.0, gt=0, le=200.0, description="feed speed U "
                                   "(plant 10-100 m/min)")
    period_s: float = Field(6.0, gt=0, le=120.0, description="full arm cycle t_p (plant 9.1 s)")
    drop_height_m: float = Field(0.05, ge=0, le=4.0, description="height of the feed point "
                                 "above the top of the inlet walls")
    jitter_m_per_s: float = Field(0.02, ge=0, le=5.0, description="std of the lateral speed "
                                  "given to each segment at release (tow flutter; with the arm "
                                  "phase, what the seed changes)")
    inner_dwell_fraction: float = Field(0.0, ge=0, le=0.8, description="variant: the arm "
                                        "spends (1 + d) / 2 of each period on the inner half "
                                        "of the sweep; 0 = even")
    modulation_amplitude_m: float = Field(0.0, ge=0, le=1.0, description="variant: amplitude "
                                          "of a sine added to the sweep; 0 = off")
    modulation_frequency_hz: float = Field(0.0, ge=0, le=50.0, description="variant: its "
                                           "frequency")
    arm_speed_ratio: float | None = Field(None, gt=0, le=1.0, description="variant: arm tip "
                                          "speed / feed speed; when set it replaces period_s "
                                          "(t_p = 2 x sweep / (ratio U))")


class PullerDef(_Section):
    """The pull-off nip above the outlet bed."""

    enabled: bool = Field(True, description="false: nothing is pulled off")
    speed_m_per_min: float = Field(30.0, gt=0, le=200.0, description="nip speed V")
    start_outlet_height_m: float = Field(0.15, ge=0, le=8.0, description="outlet column "
                                         "height (above the bend centre) that starts pull-off")
    nip_height_m: float = Field(0.1, gt=0, le=4.0, description="nip height above the top of "
                                "the outlet walls")
    nip_offset_m: float = Field(0.0, ge=-4.0, le=4.0, description="nip position across the "
                                "outlet: m from the duct's centre line, + toward the outer "
                                "wall; within half the duct width")
    max_force_N: float | None = Field(None, gt=0, description="most the nip pulls with before "
                                      "the tow slips in it; default 20 x the weight of tow "
                                      "the box holds")
    start: Literal["bed", "threaded"] = Field("bed", description="bed: wait for an outlet "
                                              "column of start_outlet_height_m, then grip the "
                                              "leading end; threaded: grip the leading end as "
                                              "soon as it lies in the bend (a plant threads the "
                                              "tow to the nip) and pull from then on")


class LevelControlDef(_Section):
    """Pull-off under level control (plaiting.sim.level): the nip runs at fill_ratio x U until the
    outlet bed first reaches target_height_m, then V = U clip(1 + kp e + ki integral(e),
    min_ratio, max_ratio), e = (level - target) / w. Needs [puller] and [emitter]."""

    enabled: bool = Field(True, description="false: the section is ignored")
    target_height_m: float = Field(0.05, gt=0, le=8.0, description="outlet bed height to hold "
                                   "(m above the bend centre); keep it below the 1D model's "
                                   "tallest bed the inlet can push up")
    fill_ratio: float = Field(0.5, ge=0, le=1.0, description="V / U while the box fills")
    kp: float = Field(2.0, ge=0, le=100.0, description="fractional speed change per duct "
                      "width of level error")
    ki_per_s: float = Field(0.2, ge=0, le=100.0, description="integral gain per duct-width "
                            "second")
    min_ratio: float = Field(0.3, ge=0, le=1.0, description="lowest V / U once holding")
    max_ratio: float = Field(1.5, ge=1.0, le=3.0, description="highest V / U")
    sample_period_s: float = Field(0.5, gt=0, le=60.0, description="level sensor period")


class TiltFeedbackDef(_Section):
    """Variant: tilt feedback on pull-off. A sensor samples the bed tilt (as an ultrasonic
    sensor would: its own period, Gaussian noise) and the nip speed is trimmed to
    V = V0 clip(1 + kp e + ki integral(e), min_ratio, max_ratio), e = tilt - setpoint (the
    mean reading over ``average_s`` where that is set)."""

    enabled: bool = Field(True, description="false: the section is ignored")
    sample_period_s: float = Field(1.0, gt=0, le=60.0, description="sensor sampling period")
    noise_deg: float = Field(0.5, ge=0, le=20.0, description="sensor noise std (degrees)")
    setpoint_deg: float = Field(0.0, ge=-45, le=45, description="tilt to hold")
    kp_per_deg: float = Field(0.02, ge=-1.0, le=1.0, description="proportional gain: "
                              "fractional speed change per degree of error (sign: positive "
                              "pulls faster when the outer side is higher)")
    ki_per_deg_s: float = Field(0.0, ge=-1.0, le=1.0, description="integral gain per "
                                "degree-second")
    min_ratio: float = Field(0.8, gt=0, le=1.0, description="lowest V / V0")
    max_ratio: float = Field(1.2, ge=1.0, le=3.0, description="highest V / V0")
    average_s: float = Field(0.0, ge=0, le=600.0, description="the law acts on the mean of "
                             "the readings over this last stretch of time (s), so that it "
                             "answers the bed's mean tilt rather than its frame-to-frame "
                             "rocking; 0: on each reading itself")


class SolverSettings(_Section):
    """Time stepping and pymunk solver settings (docs/physics.md §9: what they cost)."""

    dt_s: float = Field(1e-3, ge=1e-7, le=0.01, description="outer step: updaters and series "
                        "run once per step")
    substeps: Annotated[int, Field(ge=1, le=64)] | Literal["auto"] = Field(
        1, description="pymunk steps per outer step; \"auto\": the fewest that keep "
        "dt / substeps within half the scene's tunnelling and bending-spring limits "
        "(plaiting.sim.model)")
    iterations: int = Field(10, ge=1, le=1000, description="solver iterations per pymunk step")
    collision_slop_fraction: float = Field(0.02, ge=0, le=0.5, description="allowed overlap "
                                           "as a fraction of the tow thickness")
    collision_bias: float = Field(0.0017970102999999944, gt=0, lt=1, description="overlap "
                                  "left after 1 s (pymunk default 0.9^60)")
    broad_phase: Literal["spatial_hash", "bbtree"] = Field("spatial_hash", description="the "
                                                            "hash is many times faster on "
                                                            "packed piles")
    damping: float = Field(1.0, gt=0, le=1.0, description="velocity kept per second "
                           "(1 = no global damping)")


class RunDef(_Section):
    """How long, which seed, how often to write a frame."""

    sim_time_s: float = Field(60.0, gt=0, le=1e5, description="simulated time")
    seed: int = Field(1, ge=0, le=MAX_SEED, description="random seed: arm start phase, crimp "
                      "phase, jitter (0 to 2^63 - 1)")
    frame_interval_s: float = Field(0.5, gt=0, description="time between written frames, at "
                                    "least one step; a run shorter than it writes its last "
                                    "step as its one frame")
    feed_time_s: float | None = Field(None, gt=0, description="stop feeding after this "
                                      "time; default: feed for the whole run")
    checkpoint_interval_s: float = Field(10.0, ge=0, description="time between checkpoints "
                                         "that 'jbox resume' continues from (at least one "
                                         "step; 0 = none); part of the trajectory")
    start_state: str | None = Field(None, max_length=4096, description="start from a packed "
                                    "state instead of an empty box: a shipped state's name "
                                    "(plant_regime_steady) or a .jbxstate path, relative to "
                                    "the scenario file (docs/states.md); sim_time_s and "
                                    "feed_time_s then count from the state's time")
    # None (left out of the stored scenario, so older scenario digests still match) = false
    keep_states: bool | None = Field(None, description="keep every checkpoint as a packed "
                                     "state in RUN.h5.states/ (for 'jbox state' and "
                                     "run.start_state); default false")


class OutputsDef(_Section):
    """Optional outputs; each costs only when on."""

    contacts: bool = Field(False, description="write per-frame contacts (for stress)")


class Model1DDef(_Section):
    """The steady 1D model of the box (``jbox model1d``; see docs/model1d.md). The DEM does not
    read this section. Defaults left out (None) are derived from [jbox] and [tow] by
    :func:`plaiting.model1d.params.params_from_scenario`."""

    lateral_stress_ratio: float = Field(1.1, ge=0, le=3.0, description="K: wall normal "
                                        "stress / axial stress in the ducts (measured 1.1 in "
                                        "the default box's inlet and the janssen slot at tow "
                                        "mu 0.3; docs/model1d.md)")
    bend_inner_stress_ratio: float | None = Field(0.5, ge=0, le=3.0, description="inner bend "
                                                  "wall normal stress / axial stress "
                                                  "(measured 0.5 in the default box); None: "
                                                  "K; 0 puts all the bend's load on the outer "
                                                  "wall")
    density_law: Literal["saturating", "constant"] = Field("saturating", description="rho(p):"
                                                           " rho_loose + (rho_dense - "
                                                           "rho_loose)(1 - exp(-p / p_c)), or "
                                                           "rho_loose everywhere")
    rho_loose_kg_per_m3: float | None = Field(None, gt=0, le=2000.0, description="bulk "
                                              "density at zero stress; default from the tow")
    rho_dense_kg_per_m3: float | None = Field(None, gt=0, le=2000.0, description="bulk "
                                              "density approached at high stress; default "
                                              "from the tow")
    compaction_stress_Pa: float | None = Field(None, gt=0, le=1e7, description="p_c of the "
                                               "saturating law; default from the crimp's "
                                               "bending stiffness")
    inlet_fill_m: float | None = Field(None, gt=0, le=8.0, description="height of the inlet "
                                       "column's top above the bend centre; default the inlet "
                                       "walls (full)")
    outlet_bed_m: float | None = Field(None, ge=0, le=8.0, description="outlet bed the box "
                                       "must push up to run (jam criterion); default the "
                                       "puller's start height")
    pull_tension_N: float = Field(0.0, ge=0, le=1e5, description="pull-off tension at the "
                                  "bed top, carried into the bed along the tow")


class ContinuumDef(_Section):
    """The steady 2D plastic flow model of the box (``jbox continuum``; see docs/continuum.md).
    The DEM does not read this section. Left-out values (None) are derived from [jbox], [tow]
    and the 1D model by :func:`plaiting.continuum.params.params_from_scenario`."""

    cell_size_m: float | None = Field(None, gt=0, le=1.0, description="mesh cell size; "
                                      "default w / 12")
    regularisation: float = Field(1e-3, gt=0, le=1.0, description="eps of the regularised "
                                  "flow law as a fraction of the feed's strain rate V_in / w")
    yield_law: Literal["constant", "pressure"] = Field("constant", description="sigma_0 "
                                                       "constant (von Mises, the study "
                                                       "group's), or c_0 + mu_i p "
                                                       "(pressure-dependent)")
    yield_stress_Pa: float | None = Field(None, gt=0, le=1e7, description="constant sigma_0; "
                                          "default mu_tt rho g w (the tow's friction under a "
                                          "head of one duct width)")
    cohesion_Pa: float = Field(0.0, ge=0, le=1e7, description="c_0 of the pressure-dependent "
                               "yield stress")
    internal_friction: float | None = Field(None, ge=0, le=3.0, description="mu_i of the "
                                            "pressure-dependent yield stress; default the "
                                            "tow friction")
    plastic_viscosity_Pa_s: float = Field(0.0, ge=0, le=1e9, description="mu_p (Bingham); 0: "
                                          "rigid-plastic")
    compressible: bool = Field(False, description="mass conservation with the 1D model's "
                               "rho(p) (else a constant density: the 1D profile's mean)")
    density: Literal["solved", "model1d"] = Field("solved", description="compressible: rho "
                                                  "of the solve's own p (solved), or a fixed "
                                                  "field rho(p_1D(s)), the 1D model's pressure "
                                                  "at each point's centreline coordinate s "
                                                  "(model1d; needs compressible = true)")
    inlet_fill_m: float | None = Field(None, gt=0, le=8.0, description="inlet column top "
                                       "above the bend centre; default the 1D model's")
    outlet_bed_m: float | None = Field(None, gt=0, le=8.0, description="outlet bed surface "
                                       "above the bend centre; default the 1D model's bed, "
                                       "or the puller's start height where the 1D model jams")
    profile_height_m: float | None = Field(None, gt=0, le=8.0, description="height of the "
                                           "outlet velocity profile; default half the bed")
    slip_regularisation: float = Field(1e-3, gt=0, le=1.0, description="delta / V_in of the "
                                       "regularised wall friction")
    picard_tolerance: float = Field(1e-4, gt=0, le=0.1, description="relative velocity change "
                                    "that ends a Picard level")
    max_iterations: int = Field(60, ge=1, le=10000, description="Picard iterations per eps "
                                "level at most")


# the table of the scenario's sections: name -> its model
SECTIONS: dict[str, type[_Section]] = {
    "jbox": JBoxDef,
    "tow": TowDef,
    "emitter": EmitterDef,
    "puller": PullerDef,
    "tilt_feedback": TiltFeedbackDef,
    "model1d": Model1DDef,
    "continuum": ContinuumDef,
    "level_control": LevelControlDef,
    "solver": SolverSettings,
    "run": RunDef,
    "outputs": OutputsDef,
}


RENAMED_SECTIONS = {"controller": "tilt_feedback"}
"""Sections renamed since scenarios were first stored: old name -> new. A scenario file with
an old name is refused with the new one; a stored scenario (a run file's, a state's, a ledger
entry's) is read with its sections renamed
(:func:`plaiting.scenario_stored.stored_scenario_tables`)."""


def renamed_sections(tables: dict) -> dict:
    """``tables`` with every old section name (:data:`RENAMED_SECTIONS`) under its new one."""
    return {RENAMED_SECTIONS.get(k, k) if k not in SECTIONS else k: v for k, v in tables.items()}
