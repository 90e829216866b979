"""The 1D model's inputs: one frozen record, compiled once from a scenario.

Everything the equations need, in SI units, per box depth c (the 2D DEM is per metre of
depth; the 1D model works in bulk stress p (Pa) and bulk density rho (kg/m^3), with the box
depth c converting the tow's line density into bulk density). Geometry, friction, feed speed
and the tow come from [jbox], [tow] and [emitter]; the 1D model's own closures (K, the
density law, the outlet bed it must push, the pull-off tension) from the optional [model1d]
section (:class:`plaiting.scenario_sections.Model1DDef`), whose left-out values are derived here:

- rho_dense = 0.83 rho_s, rho_s = lambda_l / (t c): the chain of thickness t packed to 83 %
  of the plane;
- rho_loose = 0.94 rho_s t / (t + 2 A): loose layers held apart by the crimp's height (A its
  amplitude);
- p_c = 28 B A / (c lambda_c^4): the stress that flattens the crimp, in the form of a beam of
  stiffness B bent through A over a crimp wavelength lambda_c by a load p c per length.

The three coefficients (0.83, 0.94, 28) are a fit of the saturating law to the default box's
DEM (inlet column density against the stress from its wall contacts, 60 s run, last 20 %:
rho_loose 86, rho_dense 228 kg/m^3, p_c 72 Pa, rms 2 kg/m^3).
``jbox model1d --set model1d.KEY=VALUE`` replaces them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from plaiting.errors import InputError
from plaiting.model1d.density import DensityLaw
from plaiting.scenario import Model1DDef, ScenarioDef

G = STANDARD_GRAVITY_M_PER_S2


@dataclass(frozen=True)
class Model1DParams:
    """Inputs of one 1D solve (SI units).

    width_m: duct width w; inner_radius_m: bend inner radius a (outer b = a + w);
    depth_m: box depth c; inlet_fill_m: top of the inlet column above the bend centre;
    inlet_height_m / outlet_height_m: the duct walls above the bend centre;
    outlet_bed_m: the bed the box must push up to run (the jam criterion's threshold);
    wall_friction: mu_w; tow_friction: mu_tt; K: lateral stress ratio in the ducts;
    K_inner: inner-bend wall stress / axial stress; density: rho(p);
    linear_density_kg_per_m: lambda_l; feed_speed_m_per_s: U;
    pull_tension_N: pull-off tension at the bed top; gravity_m_per_s2: g.
    """

    width_m: float
    inner_radius_m: float
    depth_m: float
    inlet_height_m: float
    outlet_height_m: float
    inlet_fill_m: float
    outlet_bed_m: float
    wall_friction: float
    tow_friction: float
    K: float
    K_inner: float
    density: DensityLaw
    linear_density_kg_per_m: float
    feed_speed_m_per_s: float
    pull_tension_N: float = 0.0
    gravity_m_per_s2: float = G

    @property
    def a(self) -> float:
        return self.inner_radius_m

    @property
    def b(self) -> float:
        return self.inner_radius_m + self.width_m

    @property
    def centre_radius_m(self) -> float:
        return self.inner_radius_m + 0.5 * self.width_m

    @property
    def bend_length_m(self) -> float:
        return math.pi * self.centre_radius_m

    @property
    def janssen_length_m(self) -> float:
        """lambda_J = w / (2 mu_w K) (m); infinite without wall friction."""
        mk = self.wall_friction * self.K
        return math.inf if mk <= 0 else self.width_m / (2.0 * mk)

    @property
    def mass_flow_kg_per_s(self) -> float:
        return self.linear_density_kg_per_m * self.feed_speed_m_per_s

    def with_(self, **kw) -> Model1DParams:
        """A copy with some fields replaced (sweeps, tests)."""
        return replace(self, **kw)


def default_density(scn: ScenarioDef, depth_m: float) -> tuple[float, float, float]:
    """(rho_loose, rho_dense, p_c) from the tow, per the module docstring."""
    t = scn.tow
    rho_s = t.linear_density_kg_per_m / (t.thickness_m * depth_m)
    rho_dense = 0.83 * rho_s
    rho_loose = 0.94 * rho_s * t.thickness_m / (t.thickness_m + 2.0 * t.crimp_amplitude_m)
    p_c = 28.0 * t.bending_stiffness * max(t.crimp_amplitude_m, 1e-4) / (
        depth_m * t.crimp_wavelength_m**4)
    return rho_loose, rho_dense, max(p_c, 1.0)


def params_from_scenario(scn: ScenarioDef, where: str = "scenario") -> Model1DParams:
    """Compile the 1D model's inputs; a scenario without [jbox], [tow] and [emitter] (a
    validation scene) is a one-line InputError."""
    missing = [s for s in ("jbox", "tow", "emitter") if getattr(scn, s) is None]
    if missing:
        raise InputError(f"the 1D model needs [{'], ['.join(missing)}]", where,
                         "give a J-box scenario (scenarios/scaled_box.toml, scenarios/plant.toml)")
    j, t, m = scn.jbox, scn.tow, scn.model1d or Model1DDef()
    depth = j.depth_m if j.depth_m else 2.0 * j.width_m
    rho_loose, rho_dense, p_c = default_density(scn, depth)
    rho_loose = m.rho_loose_kg_per_m3 or rho_loose
    rho_dense = m.rho_dense_kg_per_m3 or max(rho_dense, rho_loose)
    if rho_dense < rho_loose:
        raise InputError(f"invalid model1d.rho_dense_kg_per_m3: {rho_dense:g} is below "
                         f"rho_loose {rho_loose:g}", where,
                         "give a dense density at least the loose one")
    fill = m.inlet_fill_m if m.inlet_fill_m is not None else j.inlet_height_m
    if fill > j.inlet_height_m + 1e-12:
        raise InputError(f"invalid model1d.inlet_fill_m: {fill:g} m is above the inlet walls "
                         f"({j.inlet_height_m:g} m)", where, "use at most jbox.inlet_height_m")
    if m.outlet_bed_m is not None:
        bed = m.outlet_bed_m
    elif scn.puller is not None and scn.puller.enabled:
        bed = scn.puller.start_outlet_height_m
    else:
        bed = 0.0
    if bed > j.outlet_height_m + 1e-12:
        raise InputError(f"invalid model1d.outlet_bed_m: {bed:g} m is above the outlet walls "
                         f"({j.outlet_height_m:g} m)", where, "use at most jbox.outlet_height_m")
    law = DensityLaw(m.density_law, rho_loose, rho_dense,
                     m.compaction_stress_Pa or p_c)
    return Model1DParams(
        width_m=j.width_m, inner_radius_m=j.inner_radius_m, depth_m=depth,
        inlet_height_m=j.inlet_height_m, outlet_height_m=j.outlet_height_m,
        inlet_fill_m=fill, outlet_bed_m=bed, wall_friction=j.wall_friction,
        tow_friction=t.friction, K=m.lateral_stress_ratio,
        K_inner=m.lateral_stress_ratio if m.bend_inner_stress_ratio is None
        else m.bend_inner_stress_ratio,
        density=law, linear_density_kg_per_m=t.linear_density_kg_per_m,
        feed_speed_m_per_s=scn.emitter.speed_m_per_min / 60.0,
        pull_tension_N=m.pull_tension_N,
    )
