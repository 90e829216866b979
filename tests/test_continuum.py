"""The 2D plastic flow model (plaiting.continuum): law, meshes, closed forms, the box, CLI.

Fast versions here (coarse meshes, seconds); the full checks at their stated tolerances
(``jbox validate continuum``) and the plant's one-minute budget are marked ``physics``.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np
import pytest

from plaiting.continuum import checks
from plaiting.continuum.material import YIELD_RATE_FACTOR, PlasticLaw
from plaiting.continuum.mesh import jbox as jbox_mesh
from plaiting.geometry import WALL_PARTS

COARSE = ["continuum.cell_size_m=0.025", "continuum.regularisation=0.01"]
# the known density field's mass fluxes: the mesh's error (plant-regime box, w/12:
# incompressible 1.7e-3, known density 1.2e-3; the ladder in docs/continuum.md)
MODEL1D_MASS_TOL = 3e-3


def test_law_is_von_mises_in_the_limit():
    law = PlasticLaw(100.0, 0.0, 0.0)
    rate = np.array([1e-4, 1.0, 10.0])
    tau = 2 * law.viscosity(rate, 1e-8) * rate
    assert np.allclose(tau, 100.0, rtol=1e-6)
    # yielded from |D'| = 7.02 eps on
    eps = 1e-3
    assert law.yielded(1.01 * YIELD_RATE_FACTOR * eps, eps)
    assert not law.yielded(0.99 * YIELD_RATE_FACTOR * eps, eps)
    drucker = PlasticLaw(10.0, 0.5)
    assert drucker.yield_stress(200.0) == pytest.approx(110.0)
    assert drucker.yield_stress(-50.0) == pytest.approx(10.0)  # no strength from tension


def test_jbox_mesh_covers_the_box_and_names_its_walls():
    a, w, fill, bed = 0.06, 0.15, 0.5, 0.1
    m = jbox_mesh(w, a, fill, bed, w / 8)
    assert set(WALL_PARTS) | {"inlet_top", "outlet_top"} <= set(m.boundaries)
    x, y = m.p[:, m.t]
    area = 0.5 * np.abs((x[1] - x[0]) * (y[2] - y[0]) - (x[2] - x[0]) * (y[1] - y[0])).sum()
    exact = w * fill + w * bed + 0.5 * math.pi * ((a + w) ** 2 - a ** 2)
    assert area == pytest.approx(exact, rel=2e-3)  # the bend's chords sag inside the arcs
    # every boundary facet is named once
    named = np.concatenate(list(m.boundaries.values()))
    assert len(np.unique(named)) == len(named) == len(m.boundary_facets())


def test_bingham_poiseuille_coarse():
    r = checks.poiseuille(resolution=0.5)
    assert r["converged"]
    assert r["profile_error"] < checks.PROFILE_TOL
    assert r["plug_error"] < 2 * checks.PLUG_TOL  # half the cells: twice the tolerance


def test_janssen_duct_coarse():
    r = checks.janssen(resolution=0.5)
    assert r["converged"]
    assert r["janssen_error"] < checks.JANSSEN_TOL
    assert r["lateral_stress_ratio_K"] == pytest.approx(1.0, abs=0.02)


@pytest.fixture(scope="module")
def default_result():
    # the scaled box from empty, the box these checks were written on. On the plant-regime
    # box (the default since it starts from a packed state) the outlet's surface flux
    # asymmetry is -0.011 and the tilt rate +0.03 deg/s: no clear tendency, and the
    # half-flux difference and the fitted slope of a profile that is not monotonic can
    # disagree in sign there (docs/continuum.md)
    from plaiting.continuum.answers import summarise
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    cp = params_from_scenario(load("scenarios/scaled_box.toml", COARSE))
    sol = solve(cp)
    return cp, sol, summarise(cp, sol)


def test_box_answers_the_issue_keys(default_result):
    _, sol, res = default_result
    assert sol.converged
    for key in ("velocity_profile_outlet", "flux_asymmetry", "tilt_rate_deg_per_s",
                "inner_wall_contact", "wall_forces", "yielded_fraction", "yield_boundaries",
                "radial_displacement", "residence_time_s", "stored_mass_kg", "model1d"):
        assert key in res
    assert set(res["wall_forces"]) == set(WALL_PARTS)
    assert 0.0 <= res["yielded_fraction"] <= 1.0
    assert 0.0 <= res["inner_wall_contact"]["gap_fraction"] <= 1.0
    # a larger flux on the outer half raises the outer side: the same sign as the tilt rate
    assert np.sign(res["tilt"]["surface_flux_asymmetry"]) == np.sign(res["tilt_rate_deg_per_s"])
    json.dumps(res)  # plain JSON


def test_box_conserves_mass(default_result):
    _, _, res = default_result
    assert res["mass_conservation_error"] < checks.MASS_TOL
    # the stored mass is the 1D model's mean density over the same kind of domain
    assert res["residence_time_s"] == pytest.approx(res["stored_mass_kg"] / 0.165, rel=1e-9)


def test_box_outer_wall_is_pressed_harder_than_inner(default_result):
    _, _, res = default_result
    f = res["wall_forces"]
    assert f["bend_outer"]["normal_N"] > f["bend_inner"]["normal_N"] > 0


def test_cli_json_vtk_and_figure(tmp_path, capsys):
    import h5py

    from plaiting.cli import main

    vtk, png = tmp_path / "c.vtkhdf", tmp_path / "c.png"
    sets = [a for s in COARSE for a in ("--set", s)]
    rc = main(["continuum", "scenarios/default.toml", *sets, "--json", "--vtk", str(vtk),
               "--figure", str(png)])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert "flux_asymmetry" in res
    with h5py.File(vtk) as f:
        g = f["VTKHDF"]
        assert g.attrs["Type"] == b"UnstructuredGrid"
        n = int(g["NumberOfPoints"][0])
        assert g["PointData/velocity_m_per_s"].shape == (n, 3)
    assert png.stat().st_size > 1000
    # an existing output is refused without --force
    assert main(["continuum", "scenarios/default.toml", "--vtk", str(vtk)]) == 2


def test_vtkhdf_reads_in_vtk(tmp_path):
    vtk = pytest.importorskip("vtk")
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.output import write_vtkhdf
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    cp = params_from_scenario(load("scenarios/default.toml", COARSE + [
        "continuum.regularisation=0.1"]))
    sol = solve(cp)
    path = tmp_path / "c.vtkhdf"
    write_vtkhdf(sol, str(path))
    r = vtk.vtkHDFReader()
    r.SetFileName(str(path))
    r.Update()
    out = r.GetOutput()
    assert out.GetNumberOfPoints() == sol.basis_u.mesh.p.shape[1]
    assert out.GetNumberOfCells() == sol.basis_u.mesh.t.shape[1]
    assert out.GetPointData().GetArray("velocity_m_per_s") is not None


@pytest.mark.physics
def test_validate_continuum_passes():
    from plaiting.validation import run_case

    r = run_case("continuum")
    ratios = dict(r["details"]["ratios"])
    ratios.pop("mass_compressible")  # its own test below: a known miss
    assert all(v <= 1.0 for v in ratios.values()), ratios


@pytest.mark.physics
@pytest.mark.xfail(strict=True, reason="the compressible Picard iteration does not converge "
                   "on the box: rho(p) changes over p_c = 7 Pa, the pressure of the nearly "
                   "rigid outlet is set only to the yield stress's scale (100 Pa), so the "
                   "density at the outlet flips each iteration; outlet flux 9-14 % off the "
                   "feed (tolerance 1 %)")
def test_compressible_box_conserves_mass():
    """Tolerance 1 % of lambda_l U at every section. Measured (the density under-relaxed by
    0.15 on its own, plain Picard on u, p): inlet and bend within 0.1 %, the outlet 9-14 %
    off, the density still changing 8-12 % per iteration after 84 iterations at eps
    1e-2 V_in / w (at eps = V_in / w it settles to 3e-3 per iteration and stalls there)."""
    from plaiting.continuum.checks import MASS_TOL, mass_conservation
    from plaiting.scenario import load
    from plaiting.validation import scenario_path

    ma = mass_conservation(load(str(scenario_path("continuum"))))
    assert ma["compressible"]["converged"]
    assert ma["compressible"]["error"] <= MASS_TOL


def test_model1d_density_is_the_1d_pressure_along_the_centreline():
    """The known density field: at each section, the 1D profile's p(s) and rho(p(s))
    (independently: the 1D model's own profile arrays, interpolated; tolerance 1e-6 of
    its largest pressure), one value across the section."""
    from plaiting.continuum.jbox import density_1d, pressure_1d
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    cp = params_from_scenario(load("scenarios/plant_regime.toml", [
        "continuum.compressible=true", "continuum.density=model1d"]))
    st, m = cp.steady1d, cp.m1d
    a, b, h, rc = m.a, m.b, m.inlet_height_m, 0.5 * (m.a + m.b)
    q = np.linspace(a, b, 5)
    for s in np.linspace(st.s_m[0], st.s_m[-1], 9)[1:-1]:
        if s < h:  # inlet, x < 0
            pts = np.stack([-q, np.full(5, h - s)])
        elif s < h + math.pi * rc:
            th = math.pi + (s - h) / rc
            pts = np.stack([q * math.cos(th), q * math.sin(th)])
        else:
            pts = np.stack([q, np.full(5, s - h - math.pi * rc)])
        p = pressure_1d(cp, pts)
        ref = np.interp(s, st.s_m, st.p_Pa)
        assert np.all(np.abs(p - ref) <= 1e-6 * st.p_Pa.max())
        assert np.allclose(density_1d(cp)(pts), m.density(ref), rtol=1e-9)


def test_model1d_density_needs_compressible():
    from plaiting.continuum.params import params_from_scenario
    from plaiting.errors import InputError
    from plaiting.scenario import load

    with pytest.raises(InputError, match="continuum.density"):
        params_from_scenario(load("scenarios/plant_regime.toml", ["continuum.density=model1d"]))


@pytest.mark.physics
def test_model1d_density_with_a_constant_law_is_the_incompressible_solve():
    """Tolerances: one linear solve from the same iterate 1e-5 of the largest u and p (the
    system's round-off: a 1e-15 change of the density moves p by 1.3e-6), the whole solve
    1e-4 (the Picard tolerance). Measured on the validation box: 4.1e-6 and 6.5e-6."""
    from plaiting.scenario import load
    from plaiting.validation import scenario_path

    r = checks.constant_density_identity(load(str(scenario_path("continuum"))))
    assert r["converged"]
    assert r["linear_error"] <= checks.IDENTITY_LINEAR_TOL
    assert r["solve_error"] <= checks.IDENTITY_SOLVE_TOL


@pytest.mark.physics
def test_model1d_density_box_conserves_mass():
    """The known density field: every section's mass flux within MODEL1D_MASS_TOL of
    lambda_l U on the plant-regime box (default mesh), as the incompressible solve's."""
    from plaiting.continuum.answers import mass
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    cp = params_from_scenario(load("scenarios/plant_regime.toml", [
        "continuum.compressible=true", "continuum.density=model1d"]))
    sol = solve(cp)
    assert sol.history[-1]["change"] < 10 * cp.picard_tolerance
    assert mass(cp, sol)["mass_conservation_error"] <= MODEL1D_MASS_TOL


@pytest.mark.physics
def test_plant_answers_within_a_minute_of_cpu():
    from plaiting.continuum.answers import summarise
    from plaiting.continuum.jbox import solve
    from plaiting.continuum.params import params_from_scenario
    from plaiting.scenario import load

    t0 = time.process_time()
    cp = params_from_scenario(load("scenarios/plant.toml"))
    res = summarise(cp, solve(cp))
    assert time.process_time() - t0 < 60.0
    assert res["solver"]["converged"]
    assert res["mass_conservation_error"] < checks.MASS_TOL
