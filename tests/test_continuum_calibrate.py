"""The plastic law's calibration on the DEM (plaiting.continuum.calibrate) and the DEM
comparison's profile measures (plaiting.continuum.compare), on synthetic fields with known
answers."""

from __future__ import annotations

import numpy as np
import pytest

from plaiting.continuum.calibrate import fit_yield, rate_field
from plaiting.continuum.compare import _asym, profile_difference


def test_fit_recovers_a_known_yield_law_within_its_standard_errors():
    rng = np.random.default_rng(3)
    p = rng.uniform(50.0, 800.0, 400)
    c0, mu, noise = 40.0, 0.35, 15.0
    tau = c0 + mu * p + rng.normal(0.0, noise, p.size)
    fit = fit_yield(p, tau)
    assert fit["n_cells"] == 400
    assert abs(fit["internal_friction"] - mu) < 3 * fit["internal_friction_se"]
    assert abs(fit["cohesion_Pa"] - c0) < 3 * fit["cohesion_se_Pa"]
    assert fit["residual_sd_Pa"] == pytest.approx(noise, rel=0.15)
    # the standard error of the slope is the textbook one: noise / sqrt(sum (p - mean)^2)
    se = noise / np.sqrt(np.sum((p - p.mean()) ** 2))
    assert fit["internal_friction_se"] == pytest.approx(se, rel=0.15)
    exact = fit_yield(p, c0 + mu * p)
    assert exact["internal_friction"] == pytest.approx(mu, rel=1e-12)
    assert exact["cohesion_Pa"] == pytest.approx(c0, rel=1e-10)
    assert exact["sigma0_Pa"] == pytest.approx(np.mean(c0 + mu * p), rel=1e-12)


def test_fit_refuses_too_few_cells_or_no_spread():
    with pytest.raises(ValueError, match="at least"):
        fit_yield(np.arange(3.0), np.arange(3.0))
    with pytest.raises(ValueError, match="same p"):
        fit_yield(np.full(10, 5.0), np.arange(10.0))


def test_rate_field_of_simple_shear_and_rotation():
    dx, g = 0.01, 0.4
    y, x = np.mgrid[0:20, 0:30] * dx
    shear = np.stack([g * y, np.zeros_like(x)], axis=-1)
    assert np.allclose(rate_field(shear, dx), 0.5 * g)  # |D'| = |du/dy| / 2
    rot = np.stack([-g * y, g * x], axis=-1)  # rigid rotation: no deformation
    assert np.allclose(rate_field(rot, dx), 0.0, atol=1e-12)


def test_profile_difference_of_a_profile_with_itself_and_its_mirror():
    r = np.linspace(0.06, 0.21, 41)
    q = 1.0 + 2.0 * (r - r[0])
    s = {"r_m": r, "mass_flux": 3.0 * q, "speed_m_per_s": q, "flux_asymmetry": _asym(r, q)}
    same = profile_difference(s, dict(s, mass_flux=q))  # scale does not count
    assert same["rms_difference"] == pytest.approx(0.0, abs=1e-12)
    assert same["asymmetry_difference"] == 0.0
    assert _asym(r, q) > 0  # more flux at the outer wall
    assert _asym(r, q[::-1]) == pytest.approx(-_asym(r, q), rel=1e-12)


def test_bad_inputs_are_one_line_errors(tmp_path, capsys):
    from plaiting.cli import main
    from plaiting.continuum.calibrate import calibrate
    from plaiting.errors import InputError

    with pytest.raises(InputError, match="give a run file written by jbox run"):
        calibrate(str(tmp_path / "missing.h5"))
    assert main(["continuum", "scenarios/plant.toml", "--map", "--dem", "run.h5"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: --map") and len(err.splitlines()) == 1
    assert main(["continuum", "scenarios/plant.toml", "--map", "--map-axis",
                 "wall_friction=low"]) == 2
    assert "--map-axis" in capsys.readouterr().err
