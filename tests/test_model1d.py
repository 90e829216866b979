"""The 1D model against closed forms: hydrostatics, Janssen, capstan, mass, jam direction.

Tolerances: closed forms within 1e-6 relative (the ODE solver runs at rtol 1e-9); the
estimate's table within half a unit of its last printed digit; profile integrals within 1e-3
(trapezoid on the reported profile).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plaiting.model1d import max_outlet_bed_m
from plaiting.model1d.density import DensityLaw
from plaiting.model1d.params import params_from_scenario
from plaiting.model1d.solve import integrate, janssen_inlet_Pa, push, steady
from plaiting.scenario import load

DEFAULT = "scenarios/scaled_box.toml"
PLANT = "scenarios/plant.toml"
G = 9.81


def prm_of(path=DEFAULT, *sets):
    return params_from_scenario(load(path, list(sets)))


def constant(prm, rho=100.0):
    return prm.with_(density=DensityLaw("constant", rho, rho, 1.0))


@pytest.mark.parametrize("law", ["constant", "saturating"])
def test_frictionless_box_is_hydrostatic(law):
    prm = prm_of(DEFAULT, "jbox.wall_friction=0", f'model1d.density_law="{law}"',
                 "jbox.outlet_height_m=0.6")
    st = steady(prm)
    h, R = prm.inlet_height_m, prm.centre_radius_m
    if law == "constant":
        rho = prm.density.rho_loose_kg_per_m3
        y = np.where(st.s_m <= h, h - st.s_m, 0.0)  # height of each point above the bend centre
        bend = (st.s_m > h) & (st.s_m < h + math.pi * R)
        y[bend] = -R * np.sin((st.s_m[bend] - h) / R)
        out = st.s_m >= h + math.pi * R
        y[out] = st.s_m[out] - h - math.pi * R
        assert st.p_Pa == pytest.approx(rho * G * (prm.inlet_fill_m - y), rel=1e-6, abs=1e-6)
    # communicating vessels: the outlet bed rises to the inlet column's level
    assert st.push.max_outlet_bed_m == pytest.approx(prm.inlet_fill_m, rel=1e-6)


def test_inlet_saturates_as_janssen():
    prm = constant(prm_of(DEFAULT, "jbox.inlet_height_m=6.0", "jbox.wall_friction=0.3"))
    lam = prm.janssen_length_m
    assert lam == pytest.approx(0.15 / (2 * 0.3 * prm.K))
    ps = push(prm)
    for z in (0.1, 0.5, 1.0, 6.0):  # z: depth below the column's top (s = 0)
        assert ps.p(z)[0] == pytest.approx(janssen_inlet_Pa(prm, z), rel=1e-6)
    # 6 m is 11 lambda: saturated at rho g lambda within e^-11
    assert ps.p(6.0)[0] == pytest.approx(100.0 * G * lam, rel=2e-5)


@pytest.mark.parametrize("k_inner", [0.0, 0.9])
@pytest.mark.parametrize("mu", [0.1, 0.3, 0.5])
def test_bend_without_gravity_is_capstan(mu, k_inner):
    prm = prm_of(DEFAULT, f"jbox.wall_friction={mu}").with_(gravity_m_per_s2=0.0,
                                                            K_inner=k_inner)
    h, L = prm.inlet_height_m, prm.bend_length_m
    _, p = integrate(prm, h, h + L, 1000.0)
    # outer wall only (K_inner = 0): exactly the capstan law; the inner wall's lateral stress
    # adds its friction: a capstan of coefficient mu (1 + 2 K_i a / w)
    mu_eff = mu * (1 + 2 * k_inner * prm.a / prm.width_m)
    assert p[-1] / 1000.0 == pytest.approx(math.exp(-mu_eff * math.pi), rel=1e-6)


def test_mass_is_conserved_along_the_box():
    prm = prm_of(DEFAULT)
    st = steady(prm, n=2001)
    area = prm.width_m * prm.depth_m
    m_profile = np.trapezoid(st.rho_kg_per_m3 * area, st.s_m)
    assert st.stored_mass_kg == pytest.approx(m_profile, rel=1e-3)
    # residence time as the transit time of a tracer, integral of ds / u, u = lambda U/(rho w c)
    transit = np.trapezoid(1.0 / st.plug_speed_m_per_s, st.s_m)
    assert st.residence_time_s == pytest.approx(transit, rel=1e-3)
    assert st.stored_length_m == pytest.approx(st.residence_time_s * prm.feed_speed_m_per_s,
                                               rel=1e-12)
    # mass flow = line density x U at every point
    flux = st.rho_kg_per_m3 * st.plug_speed_m_per_s * area
    assert flux == pytest.approx(prm.linear_density_kg_per_m * prm.feed_speed_m_per_s)


# the estimate: K = 0.5, all the bend's load on the outer wall, constant density
ESTIMATE = ("model1d.lateral_stress_ratio=0.5", "model1d.bend_inner_stress_ratio=0",
            'model1d.density_law="constant"')


@pytest.mark.parametrize("path,h,table", [
    (DEFAULT, 0.5, (1.1, 0.13, 0.0)),
    (DEFAULT, 0.9, (1.8, 0.37, 0.0)),
    (PLANT, 3.0, (1.8, 0.37, 0.0)),
])
def test_reproduces_the_estimate_table(path, h, table):
    for mu, want in zip((0.15, 0.3, 0.5), table, strict=True):
        scn = load(path, [*ESTIMATE, f"jbox.wall_friction={mu}", f"jbox.inlet_height_m={h}"])
        got = max_outlet_bed_m(scn) / scn.jbox.width_m
        # half a unit of the table's last printed digit
        assert got == pytest.approx(want, abs=0.05 if want >= 1 else 0.005)
        if want == 0.0:
            assert push(params_from_scenario(scn)).stall_part == 1  # spent in the bend


def test_jam_boundary_moves_the_right_way():
    base = prm_of(DEFAULT)
    h0 = push(base).max_outlet_bed_m
    assert 0 < h0
    assert push(base.with_(inlet_fill_m=0.4)).max_outlet_bed_m < h0  # shorter column
    taller = base.with_(inlet_height_m=0.9, inlet_fill_m=0.9)
    assert push(taller).max_outlet_bed_m > h0
    assert push(base.with_(wall_friction=0.2)).max_outlet_bed_m < h0
    assert push(base.with_(wall_friction=0.1)).max_outlet_bed_m > h0
    assert push(base.with_(K=0.6)).max_outlet_bed_m > h0
    assert push(base.with_(K=1.5)).max_outlet_bed_m < h0
    assert push(base.with_(K_inner=0.0)).max_outlet_bed_m > h0
    # and a stiffer friction jams in the bend
    assert push(base.with_(wall_friction=0.5)).stall_part == 1


def test_steady_flags_a_jam_below_the_needed_bed():
    st = steady(prm_of(DEFAULT, "model1d.outlet_bed_m=0.2"))
    assert st.max_outlet_bed_m < 0.2 and st.jams and st.flows
    st = steady(prm_of(DEFAULT, "jbox.wall_friction=0.5"))
    assert st.jams and not st.flows and st.residence_time_s is None
    st = steady(prm_of(DEFAULT, "jbox.wall_friction=0.03"))
    # the push would hold a bed above the outlet walls: held at their top, the inlet sinks
    assert not st.jams and st.bed_m == pytest.approx(st.prm.outlet_height_m)
    assert st.fill_m < st.prm.inlet_height_m
    assert push(st.prm, st.fill_m).max_outlet_bed_m == pytest.approx(st.bed_m, rel=1e-6)


def test_validate_case_passes():
    from plaiting.validation import run_case

    r = run_case("model1d")
    assert r["passed"], r
    assert r["measured"] <= 1e-6
    assert set(r["details"]["errors"]) >= {"hydrostatic_p", "communicating_vessels", "janssen",
                                           "capstan", "mass_profile", "transit_time"}


@pytest.mark.physics
@pytest.mark.parametrize("tow_mu", [
    0.3,
    pytest.param(0.5, marks=pytest.mark.xfail(strict=True, reason=(
        "measured: with the mid-column K 0.74 the 1D base force is 23 % above the DEM's "
        "(the force balance implies K 1.02)"))),
])
def test_inlet_equation_against_the_janssen_case(tow_mu):
    """The 1D inlet equation with the case's own K (mid-column) and mobilised friction gives
    the slot's base force and wall shear within 15 % (K and lambda are statistics of a few
    hundred contacts: the case's own lambda tolerance)."""
    from plaiting.model1d.calibrate import compare_janssen
    from plaiting.validation import run_case

    r = compare_janssen(run_case("janssen", [f"tow.friction={tow_mu}"]))
    assert abs(r["base_rel_error"]) <= 0.15, r
    assert abs(r["shear_rel_error"]) <= 0.15, r
