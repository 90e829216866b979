"""Compaction case: fits and structure fast; the plant's figures under -m physics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plaiting.validation import CASES, run_case
from plaiting.validation.compaction import bottom_pressure_Pa, fit_vanwyk, phi_at

RATIO_TARGET, RATIO_TOL = 6.0, 0.30  # plant: ~6x from the loose top to the bottom
BOTTOM_DENSITY, DENSITY_TOL = 400.0, 0.25  # plant bottom bulk density (report), kg/m^3
VANWYK_N, VANWYK_TOL = 3.0, 0.6  # van Wyk's exponent for fibre masses
BALANCE_TOL = 0.02  # |floor force / lid force - 1| at every held step (gravity off)

TINY = ["compaction.tow_length_m=0.4", "compaction.loads_Pa=[10.0, 100.0, 1000.0]",
        "compaction.unloads_Pa=[100.0, 10.0]", "compaction.hold_time_s=0.05",
        "compaction.settle_time_s=0.05", "solver.substeps=4"]
RIGID = ['tow.web="rigid"', "tow.thickness_m=0.002"]  # the chain before the web


def test_web_thins_under_the_lid():
    d = run_case("compaction", TINY)["details"]
    assert d["web"] == "compressible"
    t = [s["mean_thickness_m"] for s in d["steps"]]
    # thinner at each higher load, never thicker again on unloading by more than the 20 %
    # of the strain the web gives back; within the loose web and the floor
    assert t[0] > t[1] > t[2] and 0.001 <= min(t) and max(t) <= 0.005
    assert t[3] - t[2] <= 0.2 * (0.005 - t[2]) + 1e-12 and t[4] >= t[3] - 1e-12


def test_vanwyk_fit_recovers_its_law():
    phi = np.linspace(0.2, 0.7, 8)
    p = 2000.0 * (phi**3 - 0.15**3)
    f = fit_vanwyk(phi, p)
    assert f["K_Pa"] == pytest.approx(2000.0, rel=1e-6)
    assert f["phi0"] == pytest.approx(0.15, rel=1e-6)
    assert f["residual"] < 1e-9
    q = 500.0 * (phi**5 - 0.1**5)
    g = fit_vanwyk(phi, q)
    assert g["n_free"] == pytest.approx(5.0, rel=1e-3)
    assert g["residual_free"] < 1e-3 < g["residual"]


def test_phi_at_and_bottom_pressure():
    p = np.array([10.0, 100.0, 1000.0])
    phi = np.array([0.2, 0.4, 0.6])
    assert phi_at(math.sqrt(10 * 100), p, phi) == pytest.approx(0.3)
    assert math.isnan(phi_at(5.0, p, phi))
    assert bottom_pressure_Pa({"bottom_density_kg_per_m3": 400.0, "janssen_length_m": 1.67}) \
        == pytest.approx(6553.1, rel=1e-4)


def test_compaction_structure():
    assert "compaction" in CASES
    # rigid capsules: on holds this short the servo's figures are its own (a compressible
    # web still creeps under the lowest load within 0.05 s, see test_web_thins_under_the_lid)
    r = run_case("compaction", TINY + RIGID)
    d = r["details"]
    for key in ("compaction_ratio", "vanwyk_exponent", "set_after_unloading", "vanwyk_K_Pa",
                "vanwyk_residual", "bottom_pressure_Pa", "steps"):
        assert key in d
    assert [s["branch"] for s in d["steps"]] == ["load"] * 3 + ["unload"] * 2
    assert d["finite"] and d["tow_model"] == "plastic"
    held = [s for s in d["steps"] if s["reached"]]
    # the servo holds each target (loosely on holds this short)
    assert held and all(abs(s["lid_Pa"] / s["target_Pa"] - 1) < 0.25 for s in held)
    json.dumps(r)


@pytest.fixture(scope="module")
def plastic_case():
    return run_case("compaction")


@pytest.mark.physics
def test_floor_carries_the_lid(plastic_case):
    d = plastic_case["details"]
    held = [s for s in d["steps"] if s["reached"]]
    assert len(held) == len(d["steps"]), d["steps"]
    assert all(abs(s["floor_over_lid"] - 1) <= BALANCE_TOL for s in held if s["target_Pa"]
               >= 30), [s["floor_over_lid"] for s in held]


SEEDS = (1, 2, 3)


@pytest.fixture(scope="module")
def web_seeds(plastic_case):
    """The scene at seeds 1-3 (the compressible web; seed 1 is ``plastic_case``)."""
    return [plastic_case] + [run_case("compaction", [f"run.seed={s}"]) for s in SEEDS[1:]]


def _mean_se(values):
    v = np.asarray(values, float)
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(len(v)))


def _resolved_within(values, target, tol):
    """The mean over seeds within ``tol`` of ``target`` by more than two standard errors:
    a pass inside the noise is not a pass."""
    m, se = _mean_se(values)
    return abs(m - target) + 2 * se <= tol, (m, se, list(values))


@pytest.mark.physics
def test_rigid_bottom_density_is_the_plants():
    """Rigid 2 mm capsules (the tow before the web), seed 1: 400 kg/m3 within 25 %."""
    rho = run_case("compaction", RIGID)["details"]["bulk_density_bottom_kg_per_m3"]
    assert abs(rho / BOTTOM_DENSITY - 1) <= DENSITY_TOL, rho


@pytest.mark.physics
@pytest.mark.xfail(strict=True, reason="compressible web, seeds 1-3: 527, 465, 456 kg/m3 at "
                   "6.55 kPa (mean 483 +- 22), the band's edge 500 inside two SE: the fed 2D "
                   "pile's loose top is 107-126 kg/m3 against the plant's ~67 (400 / 6), so "
                   "a x4-5 compaction from there overshoots")
def test_bottom_density_is_the_plants(web_seeds):
    ok, got = _resolved_within([c["details"]["bulk_density_bottom_kg_per_m3"]
                                for c in web_seeds], BOTTOM_DENSITY, DENSITY_TOL * BOTTOM_DENSITY)
    assert ok, got


@pytest.mark.physics
def test_plastic_tow_keeps_its_set_and_elastic_does_not(plastic_case):
    kept = plastic_case["details"]["set_after_unloading"]
    # same tow, no set: elastic hinges and a web that springs back
    elastic = run_case("compaction", ['tow.model="elastic"', "tow.web_set_kept=0.0"])
    assert kept >= 0.5, kept
    assert elastic["details"]["set_after_unloading"] <= 0.2, elastic["details"]


@pytest.mark.physics
@pytest.mark.xfail(strict=True, reason="compressible web (p0 calibrated on seed 1): x4.91, "
                   "x3.65, x4.1 at seeds 1-3, mean x4.2 +- 0.4 against x6 +- 30 % (x4.2-7.8): "
                   "at the band's edge, not inside it by two SE; rigid capsules gave x2.0-2.7")
def test_compaction_ratio_is_the_plants(web_seeds):
    ok, got = _resolved_within([c["details"]["compaction_ratio"] for c in web_seeds],
                               RATIO_TARGET, RATIO_TOL * RATIO_TARGET)
    assert ok, got


@pytest.mark.physics
@pytest.mark.xfail(strict=True, reason="compressible web: exponent 2.99, 3.95, ~3.6 at seeds "
                   "1-3, mean ~3.5 +- 0.3 against 3 +- 0.6: inside the band by less than two "
                   "SE; rigid capsules gave 5.2-6.6")
def test_compressible_web_follows_van_wyk(web_seeds):
    assert all(c["details"]["web"] == "compressible" for c in web_seeds)
    ok, got = _resolved_within([c["details"]["vanwyk_exponent"] for c in web_seeds],
                               VANWYK_N, VANWYK_TOL)
    assert ok, got
