"""``jbox model1d``: JSON keys, sweeps, bad input; and the pulled strand's tension."""

from __future__ import annotations

import json

import pytest

from plaiting.cli import main
from plaiting.model1d.params import params_from_scenario
from plaiting.model1d.solve import push
from plaiting.model1d.tension import max_outlet_bed_pulled_m, pulled, tension_needed_N
from plaiting.scenario import load


@pytest.mark.parametrize("path", ["scenarios/scaled_box.toml", "scenarios/plant.toml"])
def test_json_has_the_keys_scripts_read(path, capsys):
    assert main(["model1d", path, "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    for k in ("residence_time_s", "stored_length_m", "max_outlet_bed_m", "jams", "profile"):
        assert k in res
    prof = res["profile"]
    n = len(prof["s_m"])
    assert n > 10 and len(prof["p_Pa"]) == n and len(prof["rho_kg_per_m3"]) == n
    assert isinstance(res["jams"], bool)
    assert set(res["wall_forces"]) == {"inlet_inner", "inlet_outer", "bend_inner",
                                       "bend_outer", "outlet_inner", "outlet_outer"}


def test_text_output(capsys):
    assert main(["model1d", "scenarios/scaled_box.toml"]) == 0
    out = capsys.readouterr().out
    assert "residence time" in out and "max_outlet_bed_m" in out


@pytest.mark.parametrize("argv", [
    ["model1d", "scenarios/scaled_box.toml", "--set", "model1d.nope=1"],
    ["model1d", "scenarios/scaled_box.toml", "--set", "model1d.lateral_stress_ratio=4"],
    ["model1d", "scenarios/scaled_box.toml", "--set", "model1d.inlet_fill_m=3"],
    ["model1d", "plaiting/validation/scenes/janssen.toml"],
    ["model1d", "missing.toml"],
    ["model1d", "scenarios/scaled_box.toml", "--vary", "jbox.wall_friction"],
    ["model1d", "scenarios/scaled_box.toml", "--vary", "jbox.wall_friction=0.1,-1",
     "--no-figure"],
])
def test_bad_input_is_one_line_exit_2(argv, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1


def test_sweep_table_and_figure(tmp_path, capsys):
    fig = tmp_path / "s.png"
    argv = ["model1d", "scenarios/scaled_box.toml", "--vary", "jbox.inlet_height_m=0.4,0.6",
            "--vary", "jbox.wall_friction=0.15,0.3", "--figure", str(fig)]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert fig.stat().st_size > 1000
    assert len(out.strip().splitlines()) == 1 + 4 + 1  # header, 4 points, "wrote"
    assert main(argv) == 2  # the figure exists: --force needed
    capsys.readouterr()
    assert main([*argv, "--force", "--json", "--vary", 'model1d.density_law=constant']) == 0
    rows = json.loads(capsys.readouterr().out)
    assert len(rows) == 4 and {r["model1d.density_law"] for r in rows} == {"constant"}
    # the table moves the right way: a taller inlet holds a taller bed
    low = [r for r in rows if r["jbox.inlet_height_m"] == 0.4]
    high = [r for r in rows if r["jbox.inlet_height_m"] == 0.6]
    for a, b in zip(low, high, strict=True):
        assert b["max_outlet_bed_m"] >= a["max_outlet_bed_m"]


def _jammed():
    return params_from_scenario(load("scenarios/scaled_box.toml", [
        "jbox.wall_friction=0.3", "tow.friction=0.5"]))


def test_pull_tension_lifts_a_jammed_box():
    prm = _jammed()
    ps = push(prm)
    assert ps.stall_part == 1  # the push is spent in the bend
    need = tension_needed_N(prm, 0.02, ps)
    assert 0 < need < 100
    # just above the needed pull it flows, just below it does not
    assert pulled(prm, 0.02, need * 1.01, ps).margin_Pa > 0
    assert pulled(prm, 0.02, need * 0.99, ps).margin_Pa < 0
    beds = [max_outlet_bed_pulled_m(prm, t, ps) for t in (need, 2 * need, 4 * need)]
    assert beds[0] == pytest.approx(0.02, abs=1e-4)
    assert beds[0] < beds[1] < beds[2]
    # the pull reaches into the bend through a bare bed
    assert pulled(prm, 0.02, need, ps).reach_in_bend_m > 0


def test_no_pull_needed_where_the_push_holds_the_bed():
    prm = params_from_scenario(load("scenarios/scaled_box.toml"))
    assert tension_needed_N(prm, 0.02) == 0.0
    r = pulled(prm, 0.05, 1.0)
    # the pull is spent within the bed's top layers: it supports about its own weight of bed
    rho = prm.density.minimum_kg_per_m3
    carried = 1.0 / (rho * 9.81 * prm.width_m * prm.depth_m)
    assert 0 < r.reach_m < 3 * carried


def test_beside_dem_reads_the_run_scenario():
    from pathlib import Path

    from plaiting.model1d.beside import beside_dem

    text = Path("scenarios/scaled_box.toml").read_text()
    h, ds = 0.5, 0.04
    s = [0.02 + ds * i for i in range(30)]
    rho = [0.0 if x < 0.2 else 200.0 for x in s]  # inlet column top at s = 0.2 - ds / 2
    metrics = {"density_profile": {"s_m": s, "kg_per_m3": rho, "bend_start_s_m": h,
                                   "ds_m": ds},
               "bed_tilt": {"bed_height_mean_m": None},
               "residence": {"stored_length_m": 20.0, "stored_over_u_s": 40.0}}
    out = beside_dem(text, metrics)
    assert out["dem_inlet_fill_m"] == pytest.approx(h - (0.22 - ds / 2))
    full = params_from_scenario(load("scenarios/scaled_box.toml"))
    assert out["max_outlet_bed_m"] == pytest.approx(push(full).max_outlet_bed_m)
    assert out["max_outlet_bed_at_dem_fill_m"] < out["max_outlet_bed_m"]
    assert out["dem_stored_over_u_s"] == 40.0
    assert "reason" in beside_dem("[emitter]\nenabled = true\n", metrics)


def test_compare_janssen_on_a_closed_form_row():
    import math

    from plaiting.model1d.calibrate import compare_janssen

    w, H, rho_g, mu, K = 0.1, 0.3, 700.0, 0.3, 1.1
    lam = w / (2 * mu * K)
    base = rho_g * lam * -math.expm1(-H / lam) * w
    weight = rho_g * w * H
    row = {"details": {"width_m": w, "fill_height_settled_m": H, "rho_g_N_per_m2": rho_g,
                       "wall_friction": mu, "mobilised_friction": 1.0, "K": K,
                       "weight_N": weight, "base_N": base, "wall_shear_N": weight - base}}
    out = compare_janssen(row)
    assert out["base_rel_error"] == pytest.approx(0.0, abs=1e-12)
    assert out["shear_rel_error"] == pytest.approx(0.0, abs=1e-12)
    assert out["K_from_base_force"] == pytest.approx(K, rel=1e-6)


def test_regime_map_grid_and_figure(tmp_path):
    from plaiting.model1d.sweep import regime_map

    prm = params_from_scenario(load("scenarios/plant.toml"))
    out = regime_map(prm, str(tmp_path / "m.png"), mu_w=[0.05, 0.3], h_over_w=[3.0, 6.0],
                     k_of_mu_tt={0.3: 1.1})
    z = out["bed_per_w"]["0.3"]
    assert z[1][0] > z[0][0] > 0  # a taller inlet holds a taller bed
    assert z[0][1] == 0.0 and z[1][1] == 0.0  # mu_w 0.3 jams in the bend
    assert (tmp_path / "m.png").stat().st_size > 1000


def test_profiles_beside_start_at_the_column_top_the_run_had():
    from pathlib import Path

    from plaiting.model1d.beside import profiles_beside

    text = Path("scenarios/scaled_box.toml").read_text()
    h, ds = 0.5, 0.04
    s = [0.02 + ds * i for i in range(30)]
    rho = [0.0 if x < 0.2 else 200.0 for x in s]
    profs = profiles_beside(text, {"s_m": s, "kg_per_m3": rho, "bend_start_s_m": h,
                                   "ds_m": ds})
    assert [p["label"].split(",")[0] for p in profs] == ["1D", "1D"]
    full, at_run = profs
    assert full["s_m"][0] == pytest.approx(0.0)  # inlet full: the column starts at the top
    assert at_run["s_m"][0] == pytest.approx(0.22 - ds / 2)  # the run's column top
    for p in profs:
        assert len(p["s_m"]) == len(p["rho_kg_per_m3"])
        assert all(b >= a for a, b in zip(p["s_m"], p["s_m"][1:], strict=False))
    assert profiles_beside("[emitter]\nenabled = true\n", {}) == []


def test_calibrate_from_the_walls_load_matches_the_contacts(tmp_path):
    """A run without contacts is compared from its walls' per-frame load: the DEM's wall
    forces are the contacts' (float32 in the file) over the same late frames, K comes from
    the inlet walls' total, and the 1D model's walls follow from it."""
    import shutil

    import h5py
    from conftest import SMALL_LEVEL, write_scenario

    from plaiting.model1d.calibrate import compare_run
    from plaiting.sim.run_loop import execute, load_model

    scn = write_scenario(tmp_path, SMALL_LEVEL + "\n[outputs]\ncontacts = true\n")
    out = str(tmp_path / "c.h5")
    execute(load_model(scn, sim_time_s=6.0), out)
    bare = str(tmp_path / "bare.h5")
    shutil.copy(out, bare)
    with h5py.File(bare, "a") as f:
        del f["contacts"]
    full, walls = compare_run(out), compare_run(bare)
    assert walls["inlet"]["method"] == "inlet walls' total normal load"
    for part, w in full["dem_walls"].items():
        assert walls["dem_walls"][part]["normal_N"] == pytest.approx(w["normal_N"], rel=1e-3,
                                                                      abs=1e-4), part


def test_inlet_k_from_the_walls_recovers_the_models_own_k():
    """The 1D model's own inlet wall forces at K = 1.1, taken as the DEM's, give back K 1.1
    (and a mobilised friction of 1: the model's walls carry mu_w times their normal)."""
    from plaiting.model1d.calibrate import _inlet_k_from_walls
    from plaiting.model1d.equations import wall_stresses
    from plaiting.model1d.params import params_from_scenario
    from plaiting.model1d.report import wall_forces
    from plaiting.model1d.solve import steady
    from plaiting.scenario import load

    prm = params_from_scenario(load("scenarios/plant_regime.toml"), "plant_regime")
    st = steady(prm.with_(K=1.1), n=401)
    walls = wall_forces(st, wall_stresses(st.prm, st.s_m, st.p_Pa))
    got = _inlet_k_from_walls(prm, walls, prm.wall_friction)
    assert got["K"] == pytest.approx(1.1, rel=1e-4)
    assert got["mobilised_friction"] == pytest.approx(1.0, rel=1e-3)
