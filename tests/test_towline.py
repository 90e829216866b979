"""The steady tow line: material law, support jumps, line files, shooting, run-driven slit."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from plaiting.errors import InputError
from plaiting.towline.line import load_line, validate_line
from plaiting.towline.material import Material
from plaiting.towline.quasi_steady import from_run, running_mean
from plaiting.towline.solve import compile_line, solve, summary
from plaiting.towline.support import (
    effective_tension,
    jump_rho,
    jump_tau,
    jump_tau_closed,
    roller_speed,
    roller_torque_sign,
)

ROOT = Path(__file__).resolve().parents[1]
FIG1 = ROOT / "scenarios" / "lines" / "figure1.toml"
SMALL = """
[band]
modulus_N = 2000.0
[exit]
tension_N = 10.0
[[support]]
name = "G"
kind = "guide"
x_m = 0.25
y_m = 2.0
wrap = "cw"
friction = 0.3{extra}
[nip]
x_m = 6.0
y_m = 1.5
speed_m_per_min = 50.0
"""


def _small(tmp_path, extra=""):
    p = tmp_path / "small.toml"
    p.write_text(SMALL.format(extra=extra))
    return p


def test_tension_quadrature_matches_power_law():
    """T(rho) by quadrature of a general E against the closed form, 1e-9."""
    closed = Material(exponent=2.0)
    general = Material(modulus=lambda r: r ** -2.0)
    for rho in (0.7, 0.9, 0.99, 1.0, 1.1):
        assert abs(general.T(rho) - closed.T(rho)) < 1e-9
        assert abs(closed.rho_of_T(float(closed.T(rho))) - rho) < 1e-12
        assert abs(general.rho_of_T(float(general.T(rho))) - rho) < 1e-8
    assert Material().T(1 / 1.05) == pytest.approx(0.05, rel=1e-12)  # Hooke: T = strain


@pytest.mark.parametrize("n", [0.0, 2.0])
def test_eq39_with_rho_is_capstan_for_effective_tension(n):
    """The integrated wrap equation with the factor rho: F_out / F_in = e^(mu phi) to 1e-9,
    on a fast stretched band; the tau form agrees with the closed form to 1e-9."""
    mat, lam, q, mu, phi = Material(exponent=n), 40.0, 1.0, 0.4, 2.0
    rho_in = mat.rho_of_T(0.12)
    rho_out = jump_rho(mat, lam, q, rho_in, phi, mu)
    f_in = effective_tension(mat, lam, q, lam * float(mat.T(rho_in)))
    f_out = effective_tension(mat, lam, q, lam * float(mat.T(rho_out)))
    assert f_out / f_in == pytest.approx(math.exp(mu * phi), rel=1e-9)
    tau_in = lam * float(mat.T(rho_in))
    assert jump_tau(mat, lam, q, tau_in, phi, mu) == pytest.approx(
        jump_tau_closed(mat, lam, q, tau_in, phi, mu), rel=1e-9)


def test_printed_eq39_misses_the_slow_capstan_limit():
    """Slow band at 10 % stretch: with rho the ratio is e^(mu phi) (1e-9); the printed form
    is off by more than 5 %."""
    mat, lam, mu, phi = Material(), 1e4, 0.3, math.pi
    rho_in = mat.rho_of_T(0.1)
    q = 1e-5
    good = mat.T(jump_rho(mat, lam, q, rho_in, phi, mu)) / mat.T(rho_in)
    bad = mat.T(jump_rho(mat, lam, q, rho_in, phi, mu, printed=True)) / mat.T(rho_in)
    assert good == pytest.approx(math.exp(mu * phi), rel=1e-8)
    assert abs(bad / math.exp(mu * phi) - 1) > 0.05


def test_free_roller_zero_torque_speed_is_band_speed():
    mat, lam, q, tau = Material(), 100.0, 1.0, 5.0
    v = roller_speed(mat, lam, q, tau)
    assert roller_torque_sign(mat, lam, q, tau, v * 0.99, 1.0, 0.3) > 0
    assert roller_torque_sign(mat, lam, q, tau, v * 1.01, 1.0, 0.3) < 0
    assert roller_torque_sign(mat, lam, q, tau, v, 1.0, 0.3) == 0


def _straight(g=0.0, supports=(), nip=(5.0, 0.0)):
    return validate_line({"gravity_m_per_s2": g, "exit": {"tension_N": 10.0},
                          "support": list(supports),
                          "nip": {"x_m": nip[0], "y_m": nip[1]}}, "test")


def test_straight_line_without_gravity_is_exact():
    """No gravity, no supports: uniform tension, length = chord, q = rho u_n (1e-10)."""
    s = summary(solve(compile_line(_straight())))
    assert s["converged"]
    assert s["band_length_m"] == pytest.approx(5.0, rel=1e-10)
    assert s["nip_tension_N"] == pytest.approx(10.0, rel=1e-10)
    assert s["exit_angle_deg"] == pytest.approx(0.0, abs=1e-8)


def test_figure1_line_solves_and_touches_every_support():
    s = summary(solve(compile_line(load_line(FIG1))))
    assert s["converged"]
    assert all(sp["contact"] for sp in s["supports"])
    g = s["supports"][0]  # capstan over G, with the momentum-flux correction
    flux = 0.33 * (50 / 60) ** 2
    fr = (g["tension_out_N"] - flux * (1 + s["nip_stretch"])) / (g["tension_in_N"] - flux)
    assert fr == pytest.approx(math.exp(0.3 * math.radians(g["wrap_deg"])), rel=2e-3)
    assert 28 < s["band_length_m"] < 35


def test_intermediate_nip_grips_at_its_speed():
    """A nip at 0.98 x the take-up speed (a draw): the band there has rho = q / V."""
    nip = {"name": "N1", "kind": "nip", "x_m": 3.0, "y_m": 0.0, "wrap": "ccw",
           "speed_m_per_min": 49.0}
    line = _straight(supports=[nip], nip=(6.0, 0.5))
    sol = solve(compile_line(line))
    assert sol.success
    s = summary(sol)
    mat = Material()
    rho_grip = mat.rho_of_T(s["supports"][0]["tension_in_N"] / 1000.0)
    assert sol.z[0] == pytest.approx(rho_grip * 49.0 / 50.0, rel=1e-9)


@pytest.mark.parametrize("raw,msg", [
    ({"nip": {"x_m": 1.0, "y_m": 0.0}, "bandd": {}}, "unknown key 'bandd'"),
    ({"nip": {"x_m": 1.0, "y_m": 0.0}, "band": {"modulus_N": -1}}, "band.modulus_N"),
    ({"nip": {"x_m": 1.0, "y_m": 0.0}, "support": [
        {"name": "N", "kind": "nip", "x_m": 0.5, "y_m": 0, "wrap": "cw"}]}, "speed_m_per_min"),
    ({}, "missing key 'nip'"),
])
def test_bad_line_files_are_one_line_errors(raw, msg):
    with pytest.raises(InputError) as e:
        validate_line(raw, "x.toml")
    line = e.value.line()
    assert msg in line and "\n" not in line and "(x.toml)" in line


def test_cli_bad_file_exits_2_and_good_file_prints_json(tmp_path, capsys):
    from plaiting.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("[nip]\nx_m = 1.0\ny_m = 0.0\nspeed_m_per_min = -3\n")
    env = {"PYTHONPATH": str(ROOT)}
    p = subprocess.run([sys.executable, "-m", "plaiting.cli", "towline", str(bad)],
                       capture_output=True, text=True, env=env)
    assert p.returncode == 2 and p.stderr.startswith("error: invalid value for nip.speed")
    assert p.stdout == ""
    assert main(["towline", str(_small(tmp_path)), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["steady"]["converged"]


def _fake_run(path, force):
    t = np.arange(len(force)) * 0.01
    with h5py.File(path, "w") as f:
        f["series/time_s"] = t
        f["series/pull_force_N"] = force


def test_slit_misalignment_from_a_tension_step(tmp_path):
    """Half A gets a 20 s tension step the running mean of half B smooths out. With a
    constant force there is no misalignment; with the step the throughput part equals
    u_n x the difference in 1/(1+e_n) integrated over time (by the same map, 1e-6 m)."""
    line = load_line(_small(tmp_path))
    const = tmp_path / "c.h5"
    _fake_run(const, np.full(6000, 3.0))
    r = from_run(line, str(const))
    assert r["slit"]["misalignment_m"]["max_abs"] < 1e-9
    assert r["nip_stretch"]["std"] < 1e-12
    f = np.full(6000, 3.0)
    f[2000:4000] = 6.0
    step = tmp_path / "s.h5"
    _fake_run(step, f)
    r = from_run(line, str(step))
    assert r["slit"]["misalignment_m"]["max_abs"] > 1e-3
    assert r["interp_error_stretch"] < 1e-6
    sl = r["slit"]
    # the stretch part of the stored-length difference is at most length x stretch difference
    assert sl["storage_stretch_part_max_abs_m"] <= 1.01 * (
        r["band_length_m"] * sl["stretch_difference_max"])
    assert sl["storage_part_max_abs_m"] <= (sl["storage_sag_part_max_abs_m"]
                                            + sl["storage_stretch_part_max_abs_m"] + 1e-12)


def test_running_mean_of_a_constant_is_the_constant():
    t = np.linspace(0, 10, 101)
    assert np.allclose(running_mean(t, np.full(101, 2.5), 3.0), 2.5)


def test_vibrated_guide_modulates_wrap_and_pull_off_speed(tmp_path):
    p = _small(tmp_path, "\nvibration_amplitude_m = 0.02\nvibration_frequency_hz = 0.5")
    from plaiting.towline.cli import towline_result

    v = towline_result(str(p))["vibrated"][0]
    assert v["converged"]
    assert v["wrap_deg"]["max"] > v["wrap_deg"]["min"]
    assert v["nip_tension_N"]["max"] > v["nip_tension_N"]["min"]
    mean_u = 50 / 60 / (1 + 10 / 2000)
    assert v["exit_speed_m_per_s"]["mean"] == pytest.approx(mean_u, rel=2e-2)


def test_validation_copy_of_the_shipped_line_is_the_same_line():
    from plaiting.validation.towline import FIGURE1 as COPY

    assert load_line(COPY) == load_line(FIG1)
