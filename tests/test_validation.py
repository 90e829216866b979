"""Validation cases (docs/physics.md §2-4): structure and formulas fast; tolerances under
-m physics."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from plaiting.errors import InputError
from plaiting.validation import run_case
from plaiting.validation.hanging_chain import exact_h, link_angles
from plaiting.validation.ladder import ladder, write_ladder

FIELDS = {"case", "measured", "expected", "tolerance", "passed", "wall_s", "settings"}


def test_discrete_hanging_chain_formula():
    # N = 3: middle link horizontal, outer links at -/+ atan(m g / H)
    th = link_angles(3, 2.0, 4.0)
    assert th == pytest.approx([-math.atan(0.5), 0.0, math.atan(0.5)])
    # H closes the span, and the chain is symmetric
    h = exact_h(10, 0.01 * 9.81, 0.02, 0.15)
    th = link_angles(10, 0.01 * 9.81, h)
    assert np.sum(0.02 * np.cos(th)) == pytest.approx(0.15, rel=1e-9)
    assert np.sum(np.sin(th)) == pytest.approx(0.0, abs=1e-12)


def test_hanging_chain_structure_and_error():
    r = run_case("hanging_chain", ["hanging_chain.links=6", "hanging_chain.settle_time_s=1.0"])
    assert FIELDS <= set(r) and "abs_error" in r
    assert r["case"] == "hanging_chain"
    d = r["details"]
    # the error is the worst link against the exact formula with the measured H
    assert r["error"] >= abs(r["measured"] - r["expected"])
    assert r["expected"] == pytest.approx(
        float(link_angles(6, d["link_mass_kg"] * 9.81, d["H_measured_N"])[-1]))
    assert r["settings"] == {"dt_s": 0.001, "substeps": 1, "iterations": 10}
    json.dumps(r)


def test_capstan_structure_and_rel_error():
    r = run_case("capstan", ["capstan.pull_time_s=0.3", "capstan.wrap_deg=90"])
    assert FIELDS <= set(r) and "rel_error" in r
    assert r["expected"] == pytest.approx(math.exp(0.3 * math.pi / 2))
    assert r["rel_error"] == pytest.approx(abs(r["measured"] / r["expected"] - 1))
    assert r["details"]["T_lo_N"] > 0 and r["details"]["link_mass_kg"] >= 1e-3
    json.dumps(r)


def test_unknown_case_and_key():
    with pytest.raises(InputError, match="capstan"):
        run_case("capstn")
    with pytest.raises(InputError, match="friction"):
        run_case("capstan", ["capstan.frcition=0.3"])


def test_ladder_writes_table_and_plot(tmp_path):
    rows = ladder("hanging_chain", ["hanging_chain.links=4", "hanging_chain.settle_time_s=0.3"],
                  rungs=[(2e-3, 5, 1), (1e-3, 10, 1), (1e-3, 10, 2), (5e-4, 20, 1)])
    assert len(rows) == 4 and all(r["wall_s"] > 0 for r in rows)
    csv_path, png_path = write_ladder(rows, tmp_path)
    assert len(csv_path.read_text().splitlines()) == 5
    assert png_path.stat().st_size > 1000


def test_cli_validate(capsys):
    import argparse

    from plaiting.validation.cli import add_validate_parser

    p = argparse.ArgumentParser()
    add_validate_parser(p.add_subparsers())
    args = p.parse_args(["validate", "hanging_chain", "--json",
                         "--set", "hanging_chain.links=4", "--set",
                         "hanging_chain.settle_time_s=0.5"])
    assert args.func(args) in (0, 1)
    out = json.loads(capsys.readouterr().out)
    assert out[0]["case"] == "hanging_chain"
    with pytest.raises(InputError):
        a = p.parse_args(["validate", "janson"])
        a.func(a)


# -- physics: the tolerances, not loosened -----------------------------------------
CAPSTAN_TOL = 0.03  # |T_hi/T_lo / e^(mu theta) - 1|
CAPSTAN_CASES = [  # (mu, wrap_deg, solver overrides): high ratios need a small dt
    (0.1, 90, []),
    (0.3, 180, []),
    (0.6, 90, []),
    (0.1, 360, ["solver.dt_s=0.0005", "solver.iterations=20"]),
    # 0.3 at 270 deg misses at dt 0.5 ms (3.1 %: T_hi fluctuates by 60 % of its mean)
    (0.3, 270, ["solver.dt_s=0.00025", "solver.iterations=50"]),
    (0.6, 360, ["solver.dt_s=0.00025", "solver.iterations=50"]),
]


@pytest.mark.physics
@pytest.mark.parametrize("mu,wrap,solver", CAPSTAN_CASES)
def test_capstan_within_3_percent(mu, wrap, solver):
    r = run_case("capstan", [f"capstan.friction={mu}", f"capstan.wrap_deg={wrap}"] + solver)
    assert r["expected"] == pytest.approx(math.exp(mu * math.radians(wrap)))
    assert r["rel_error"] <= CAPSTAN_TOL, r


# The J-box bend is a 180-degree wrap. At the depth-faithful solver (dt 0.8 ms, 4 substeps x 3
# iterations: the cheapest rung of the deep-column ladder, docs/results.md) the capstan law holds up
# to mu theta = 0.6 pi. Each case is repeated at four (slack-end load, pull speed) pairs, which
# the slow-limit law does not depend on; tolerance 3 % on the mean over the repeats, and the
# repeats' own standard error must be under 1 % (so a pass is not one lucky average).
DEPTH_SOLVER = ["solver.dt_s=0.0008", "solver.substeps=4", "solver.iterations=3"]
CAPSTAN_REPEATS = [(0.1, 0.02), (0.2, 0.02), (0.1, 0.01), (0.05, 0.02)]  # (load N, speed m/s)


def _capstan_repeats(mu: float, wrap: float, solver: list[str]) -> np.ndarray:
    errs = []
    for load, speed in CAPSTAN_REPEATS:
        r = run_case("capstan", [f"capstan.friction={mu}", f"capstan.wrap_deg={wrap}",
                                 f"capstan.load_N={load}",
                                 f"capstan.pull_speed_m_per_s={speed}"] + solver)
        errs.append(r["measured"] / r["expected"] - 1.0)
    return np.array(errs)


@pytest.mark.physics
@pytest.mark.parametrize("mu", [0.3, 0.45, 0.6])
def test_capstan_180_deg_at_depth_faithful_settings(mu):
    e = _capstan_repeats(mu, 180, DEPTH_SOLVER)
    sem = e.std(ddof=1) / math.sqrt(len(e))
    assert abs(e.mean()) <= CAPSTAN_TOL and sem <= 0.01, e


@pytest.mark.physics
@pytest.mark.xfail(strict=True, reason="measured 2026-12-15 at dt 0.8 ms, 4 x 3: mu 0.3 over "
                   "360 deg (mu theta = 0.6 pi, tails crossing) errs -2.3 % mean, sd 2.8 % over "
                   "the four repeats (worst -5.7 %): the mean passes, its spread does not")
def test_capstan_360_deg_at_depth_faithful_settings():
    e = _capstan_repeats(0.3, 360, DEPTH_SOLVER)
    sem = e.std(ddof=1) / math.sqrt(len(e))
    assert abs(e.mean()) <= CAPSTAN_TOL and sem <= 0.01, e


@pytest.mark.physics
@pytest.mark.parametrize("links", [10, 20, 50])
def test_hanging_chain_angles_and_stretch(links):
    r = run_case("hanging_chain", [f"hanging_chain.links={links}"])
    assert r["abs_error"] <= 1e-3, r  # rad
    assert r["details"]["max_joint_stretch"] <= 5e-3, r


def test_every_case_has_a_ladder():
    from plaiting.validation import CASES
    from plaiting.validation.ladder import LADDERS

    assert set(CASES) == set(LADDERS)
    assert all(len(LADDERS[c]) >= 4 for c in CASES)


@pytest.mark.physics
def test_jbox_mass_balance_to_the_segment():
    """Tolerance: exactly 0 segments lost or outside the walls; emitted = U t within one
    segment; tow was pulled off."""
    from plaiting.validation import run_case

    r = run_case("mass_balance")
    assert r["measured"] == 0 and r["details"]["emitted_within_one_segment"]
    assert r["details"]["pulled_off"] and r["passed"]
