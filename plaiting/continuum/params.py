"""The continuum model's inputs, compiled once from a scenario (with the 1D model beside it).

The box and the tow come from [jbox], [tow], [emitter] through the 1D model's own inputs
(:func:`plaiting.model1d.params.params_from_scenario`): the same depth c, friction, feed and
density law rho(p) (:class:`plaiting.model1d.density.DensityLaw`, one home for it). The
continuum's own choices come from the optional [continuum] section
(:class:`plaiting.scenario_sections.ContinuumDef`); left-out values are derived here:

- the domain: the inlet column from its top (the 1D steady state's ``fill_m``) down, the bend,
  and the outlet up to its bed surface: the 1D steady bed where the 1D model flows, else the
  bed the box must push up to run (the puller's start height), at least w / 4;
- the density: compressible, rho(p) itself, either of the solve's own p (``density =
  "solved"``) or of the 1D model's pressure mapped onto the domain by the centreline
  coordinate (``"model1d"``, a fixed field: :func:`plaiting.continuum.jbox.pressure_1d`);
  incompressible, the constant mean density of the 1D steady profile (its stored mass over
  its filled volume), so both models weigh the same column in the mean;
- sigma_0 (constant law): mu_tt rho g w, the tow's friction under a head of one duct width
  (an assumption of scale: the study group gave no value); the pressure-dependent law
  sigma_0 = c_0 + mu_i p takes mu_i = mu_tt unless given;
- the feed: mass flux lambda_l U entering the inlet top as a plug of speed
  V_in = lambda_l U / (rho_top w c), rho_top = rho(0) compressible (the loose top) or the
  constant density.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from plaiting.continuum.material import PlasticLaw
from plaiting.errors import InputError
from plaiting.model1d.density import DensityLaw
from plaiting.model1d.params import Model1DParams
from plaiting.model1d.params import params_from_scenario as params_1d
from plaiting.scenario import ContinuumDef, ScenarioDef

G = 9.81


@dataclass(frozen=True)
class ContinuumParams:
    """Inputs of one continuum solve (SI units); ``m1d`` the 1D model's inputs (geometry,
    friction, feed, density law) and ``steady1d`` its steady state."""

    m1d: Model1DParams
    steady1d: object
    fill_m: float
    bed_m: float
    profile_height_m: float
    cell_m: float
    law: PlasticLaw
    compressible: bool
    rho_const_kg_per_m3: float
    regularisation: float
    slip_regularisation: float
    picard_tolerance: float
    max_iterations: int
    yield_law: str
    density_source: str = "solved"  # compressible: "solved" rho(p) or "model1d" rho(p_1D(s))

    @property
    def fixed_density(self) -> bool:
        """The density is a known field (rho of the 1D model's pressure), not solved for."""
        return self.compressible and self.density_source == "model1d"

    @property
    def density(self) -> DensityLaw:
        """rho(p) used by the solve: the 1D law, or the constant mean density."""
        if self.compressible:
            return self.m1d.density
        r = self.rho_const_kg_per_m3
        return DensityLaw("constant", r, r, 1.0)

    @property
    def rho_top_kg_per_m3(self) -> float:
        return float(self.density(0.0))

    @property
    def inflow_speed_m_per_s(self) -> float:
        m = self.m1d
        return m.mass_flow_kg_per_s / (self.rho_top_kg_per_m3 * m.width_m * m.depth_m)

    @property
    def eps_per_s(self) -> float:
        return self.regularisation * self.inflow_speed_m_per_s / self.m1d.width_m

    def with_(self, **kw) -> ContinuumParams:
        return replace(self, **kw)


def mean_density(st) -> float:
    """The 1D steady profile's stored mass over its filled volume (kg/m^3)."""
    prm = st.prm
    length = float(st.s_m[-1] - st.s_m[0])
    return st.stored_mass_kg / (length * prm.width_m * prm.depth_m)


def params_from_scenario(scn: ScenarioDef, where: str = "scenario") -> ContinuumParams:
    """Compile the continuum's inputs (module docstring); a scenario without [jbox], [tow]
    and [emitter] is a one-line InputError (from the 1D model)."""
    from plaiting.model1d.solve import steady

    m1d = params_1d(scn, where)
    st = steady(m1d)
    c = scn.continuum or ContinuumDef()
    w = m1d.width_m
    fill = c.inlet_fill_m if c.inlet_fill_m is not None else st.fill_m
    if fill > m1d.inlet_height_m + 1e-12:
        raise InputError(f"invalid continuum.inlet_fill_m: {fill:g} m is above the inlet "
                         f"walls ({m1d.inlet_height_m:g} m)", where,
                         "use at most jbox.inlet_height_m")
    if c.outlet_bed_m is not None:
        bed = c.outlet_bed_m
    elif st.flows and st.bed_m > 0:
        bed = st.bed_m
    else:
        bed = m1d.outlet_bed_m
    bed = max(bed, 0.25 * w)
    if bed > m1d.outlet_height_m + 1e-12 and c.outlet_bed_m is not None:
        raise InputError(f"invalid continuum.outlet_bed_m: {bed:g} m is above the outlet "
                         f"walls ({m1d.outlet_height_m:g} m)", where,
                         "use at most jbox.outlet_height_m")
    if c.density == "model1d" and not c.compressible:
        raise InputError("invalid continuum.density: model1d is a compressible density "
                         "(rho of the 1D model's pressure)", where,
                         "add continuum.compressible=true")
    prof = c.profile_height_m if c.profile_height_m is not None else 0.5 * bed
    if prof >= bed:
        raise InputError(f"invalid continuum.profile_height_m: {prof:g} m is not below the "
                         f"bed surface ({bed:g} m)", where, "use a height inside the bed")
    rho_mean = mean_density(st)
    rho_g_w = rho_mean * G * w
    mu_tt = m1d.tow_friction
    if c.yield_law == "constant":
        law = PlasticLaw(c.yield_stress_Pa if c.yield_stress_Pa is not None else mu_tt * rho_g_w,
                         0.0, c.plastic_viscosity_Pa_s)
    else:
        mu_i = c.internal_friction if c.internal_friction is not None else mu_tt
        # a floor of 1e-3 rho g w keeps the loose, unloaded top from having no strength at all
        law = PlasticLaw(max(c.cohesion_Pa, 1e-3 * rho_g_w), mu_i, c.plastic_viscosity_Pa_s)
    return ContinuumParams(
        m1d=m1d, steady1d=st, fill_m=fill, bed_m=bed, profile_height_m=prof,
        cell_m=c.cell_size_m if c.cell_size_m is not None else w / 12.0, law=law,
        compressible=c.compressible, rho_const_kg_per_m3=rho_mean,
        regularisation=c.regularisation, slip_regularisation=c.slip_regularisation,
        picard_tolerance=c.picard_tolerance, max_iterations=c.max_iterations,
        yield_law=c.yield_law, density_source=c.density)
