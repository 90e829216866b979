"""The density law refitted on a run's inlet column (plaiting.model1d.density_fit): the
stress integral against Janssen's closed form, the fit against a known law, the column top."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dem.constants import STANDARD_GRAVITY_M_PER_S2
from plaiting.model1d.density import DensityLaw
from plaiting.model1d.density_fit import column_top_s, fit_saturating, janssen_stress

G = STANDARD_GRAVITY_M_PER_S2


def test_janssen_stress_is_the_closed_form_for_a_constant_density():
    w, K, mu = 0.15, 1.1, 0.12
    lam = w / (2 * K * mu)
    edges = np.linspace(0.0, 0.9, 46)
    sigma = janssen_stress(edges, np.full(45, 230.0), K, mu, w)
    exact = 230.0 * G * lam * (1 - np.exp(-edges[1:] / lam))
    assert np.allclose(sigma, exact, rtol=1e-12)
    # no wall friction: hydrostatic; uneven slabs: the same as even ones at their edges
    assert janssen_stress(edges, np.full(45, 100.0), K, 0.0, w)[-1] == pytest.approx(
        100.0 * G * 0.9)
    uneven = np.array([0.0, 0.1, 0.15, 0.4, 0.9])
    assert janssen_stress(uneven, np.full(4, 230.0), K, mu, w)[-1] == pytest.approx(
        exact[-1], rel=1e-12)


def test_a_layered_column_carries_each_layer_by_its_own_weight():
    """Two layers: the stress at the interface is the top layer's Janssen value, and below
    it relaxes towards the lower layer's rho g lambda_J."""
    w, K, mu = 0.15, 1.0, 0.2
    lam = w / (2 * K * mu)
    s = janssen_stress(np.array([0.0, 0.3, 0.6]), np.array([100.0, 300.0]), K, mu, w)
    s1 = 100 * G * lam * (1 - math.exp(-0.3 / lam))
    assert s[0] == pytest.approx(s1)
    assert s[1] == pytest.approx(300 * G * lam + (s1 - 300 * G * lam) * math.exp(-0.3 / lam))


def test_fit_recovers_a_saturating_law():
    law = DensityLaw("saturating", 90.0, 240.0, 60.0)
    p = np.linspace(5.0, 900.0, 20)
    got = fit_saturating(p, law(p))
    assert got["rho_loose_kg_per_m3"] == pytest.approx(90.0, rel=1e-4)
    assert got["rho_dense_kg_per_m3"] == pytest.approx(240.0, rel=1e-4)
    assert got["compaction_stress_Pa"] == pytest.approx(60.0, rel=1e-3)
    assert got["rms_kg_per_m3"] < 1e-6
    with pytest.raises(ValueError, match="3 slabs"):
        fit_saturating(p[:2], law(p[:2]))


def test_column_top_is_the_half_density_crossing_not_the_falling_strand():
    edges = np.linspace(0.0, 1.0, 11)  # slab centres 0.05, 0.15, ...
    rho = np.array([5.0, 5.0, 5.0, 40.0, 160.0, 200.0, 200.0, 200.0, 200.0, 200.0])
    # half of 200 = 100 lies between the centres 0.35 (40) and 0.45 (160): at 0.40
    assert column_top_s(edges, rho) == pytest.approx(0.40)
    assert column_top_s(edges, np.zeros(10)) == pytest.approx(1.0)  # no column


def test_a_column_that_does_not_saturate_fits_on_the_densest_packing():
    """Density rising linearly with stress: rho_dense goes to the bound it is given (the
    chain packed without voids at its thinnest) and says so."""
    p = np.linspace(100.0, 900.0, 9)
    rho = 230.0 + 0.22 * p
    got = fit_saturating(p, rho, rho_max_kg_per_m3=1100.0)
    assert got["at_bound"] and got["rho_dense_kg_per_m3"] == pytest.approx(1100.0)
    assert got["rms_kg_per_m3"] < 2.0
    law = DensityLaw("saturating", 90.0, 240.0, 60.0)
    assert not fit_saturating(p, law(p), rho_max_kg_per_m3=1100.0)["at_bound"]


def test_cli_refuses_a_missing_run_with_one_line(tmp_path, capsys):
    from plaiting.model1d.density_fit import main

    assert main([str(tmp_path / "none.h5"), "--from", "0"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("error: ") and "none.h5" in err
