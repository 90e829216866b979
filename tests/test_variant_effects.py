"""Settings against the baseline, paired by seed, from a ledger alone (variant_effects)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plaiting.analysis.tilt_stats import t975
from plaiting.report.variant_effects import main, run_stats, variant_effects
from plaiting.sweep.fingerprint import current_fingerprint

ROOT = Path(__file__).resolve().parents[1]
KEY = "emitter.inner_dwell_fraction"
SCN = "[emitter]\nspeed_m_per_min = 30.0\n"


def _ledger(d: Path, series: dict[tuple[float, int], np.ndarray], t: np.ndarray,
            budgets: dict | None = None, nip: dict | None = None,
            settings: list | None = None) -> Path:
    """A ledger of settings {(dwell, seed): mass tilt series (F,)} at frame times ``t``;
    ``budgets``: {(dwell, seed): series.bed_budget} for the entries that carry one."""
    d.mkdir()
    runs = []
    for i, ((dwell, seed), deg) in enumerate(sorted(series.items())):
        name = f"inner_dwell_fraction-{dwell}__seed-{seed}"
        digest = f"{dwell}".ljust(64, "0")
        runs.append({"index": i, "name": name, "seed": seed, "params": {KEY: dwell},
                     "scenario_sha256": digest, "start_state_sha256": ""})
        e = {"ledger_version": 1, "name": name, "index": i, "params": {KEY: dwell},
             "seed": seed, "scenario_sha256": digest, "start_state_sha256": "",
             "scenario_toml": SCN, "status": "complete", "wall_s": 600.0 + i,
             "fingerprint": current_fingerprint(), "metrics": {"bed_tilt": {
                 "mass_deg_series": deg.tolist(), "deg_series": deg.tolist()}},
             "series": {"bed_tilt": {"t_s": t.tolist(), "deg": deg.tolist()},
                        "frames": {"t_s": t.tolist(),
                                   "nip_speed_m_per_s": np.full(len(t), (nip or {}).get(
                                       (dwell, seed), 0.45)).tolist(),
                                   "bend_inner_normal_N": np.full(len(t), 1.0).tolist(),
                                   "bend_outer_normal_N": np.full(len(t), 3.0).tolist()}}}
        if budgets and (dwell, seed) in budgets:
            e["series"]["bed_budget"] = budgets[(dwell, seed)]
        (d / f"{name}.json").write_text(json.dumps(e))
    plan = {"parameters": [KEY], "mode": "list", "runs": runs}
    if settings:
        plan["settings"] = settings
    (d / "sweep.json").write_text(json.dumps(plan))
    return d


T = np.arange(0.5, 60.01, 0.5)


def _wiggle(seed: int) -> np.ndarray:
    return np.random.default_rng(seed).normal(0.0, 3.0, len(T))


def test_paired_by_seed_finds_an_effect_the_seed_spread_hides(tmp_path):
    # seeds far apart (10 degrees a seed), the variant 1 degree lower at each: over seeds the
    # two settings overlap, paired the effect is resolved
    s = {}
    for seed in (1, 2, 3, 4):
        b = 10.0 * seed + _wiggle(seed)
        s[(0.0, seed)] = b
        s[(0.4, seed)] = b - 1.0 + 0.05 * _wiggle(seed + 10)
    res = variant_effects(_ledger(tmp_path / "led", s, T))
    base, var = res["settings"]
    assert var["over_seeds"]["mean_deg"]["ci_low"] < base["over_seeds"]["mean_deg"]["mean"]
    d = var["against_baseline"]["mean_deg"]
    # the seeds agree within their time noise: pooled on it (the model-free t over seeds
    # beside it agrees here)
    assert d["n"] == 4 and d["noise"] == "time, 4 seeds"
    assert d["t_over_seeds"]["ci_high"] < 0
    assert d["mean"] == pytest.approx(-1.0, abs=0.05)
    assert d["ci_high"] < 0 and d["verdict"] == "reduces"
    # every tilt here is > 5 degrees in magnitude at seeds 2-4: mean |tilt| follows the mean
    assert var["label"] == f"{KEY}=0.4" and base["label"] == "baseline"
    assert var["over_seeds"]["v_over_u"]["mean"] == pytest.approx(0.9)  # 0.45 / (30 / 60)
    assert var["over_seeds"]["bend_inner_share"]["mean"] == pytest.approx(0.25)
    p = res["progress"]
    assert (p["planned"], p["done"], p["left"]) == (8, 8, 0)


def test_one_seed_uses_the_runs_time_noise_and_says_so(tmp_path):
    s = {(0.0, 2): 2.0 + _wiggle(2), (0.4, 2): 2.0 + _wiggle(3)}
    res = variant_effects(_ledger(tmp_path / "led", s, T))
    d = res["settings"][1]["against_baseline"]["mean_deg"]
    assert d["noise"] == "time (one seed)" and d["n"] == 1
    r0, r1 = (res["settings"][i]["per_seed"][0] for i in (0, 1))
    # t on the two runs' block degrees of freedom (12 blocks of 5 s each: 11 + 11)
    assert r0["mean_deg_dof"] + r1["mean_deg_dof"] == 22
    h = t975(22) * np.hypot(r0["mean_deg_se"], r1["mean_deg_se"])
    assert d["ci_high"] - d["ci_low"] == pytest.approx(2 * h)
    # two draws of the same noise: no effect found; one of 1 degree excluded or not
    assert d["verdict"] == ("no effect of that size" if -1 < d["ci_low"] and d["ci_high"] < 1
                            else "unresolved")


def test_the_window_drops_a_forks_first_frames(tmp_path):
    deg = np.where(T < 30.0, 40.0, 1.0)
    res = variant_effects(_ledger(tmp_path / "led", {(0.0, 1): deg, (0.4, 1): deg}, T),
                          from_s=30.0)
    r = res["settings"][0]["per_seed"][0]
    assert r["mean_deg"] == pytest.approx(1.0) and r["from_s"] == 30.0
    assert r["frac_beyond"] == 0.0


def test_matches_the_analysers_own_figures_on_a_real_entry():
    # the bed-tilt analyser's steady mean and block SE over the same frames, computed apart
    led = ROOT / "results" / "tilt_answer"
    e = json.loads(next(p for p in sorted(led.glob("*seed-2.json"))).read_text())
    steady = e["metrics"]["bed_tilt"]["steady"]["mass"]
    r = run_stats(e, "mass", steady["bed_from_s"], None)
    assert r["mean_deg"] == pytest.approx(steady["mean_deg"], abs=1e-9)
    assert r["mean_deg_se"] == pytest.approx(steady["se_block_deg"], rel=1e-9)
    assert r["frac_beyond"] == pytest.approx(steady["frac_beyond"], abs=1e-9)
    # the bed's plug order over the whole run: the layer-order analyser's frame mean (its
    # 120 frames fill 12 blocks of 5 s, so the mean of block means is the frame mean)
    order = e["metrics"]["layer_order"]["bed_order"]["bed_tau"]
    whole = run_stats(e, "mass", None, None)
    assert order["n_frames"] == 120 and whole["bed_tau_dof"] == 11
    assert whole["bed_tau"] == pytest.approx(order["mean"], abs=1e-9)


def test_cli_markdown_json_and_one_line_errors(tmp_path, capsys):
    led = _ledger(tmp_path / "led", {(0.0, 1): _wiggle(1), (0.4, 1): _wiggle(2)}, T)
    assert main([str(led), "--from", "10"]) == 0
    out = capsys.readouterr().out
    assert "| baseline | 1 of 1 |" in out and "paired by seed" in out
    assert main([str(led), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["progress"]["done"] == 2
    for argv, field in (([str(tmp_path / "nope")], "ledger:"),
                        ([str(led), "--baseline", "5"], "--baseline:")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith(f"error: {field}") and "\n" not in err


def test_the_sweep_page_of_a_list_ledger_carries_the_paired_answer(tmp_path):
    from plaiting.report.sweep_pages import write_sweep_report

    s = {}
    for seed in (1, 2, 3):
        b = 8.0 + 4.0 * seed + _wiggle(seed)
        s[(0.0, seed)], s[(0.4, seed)] = b, b - 2.0 + 0.05 * _wiggle(seed + 7)
    led = _ledger(tmp_path / "led", s, T)
    (tmp_path / "rep").mkdir()
    write_sweep_report(led, tmp_path / "rep", 5.0, ledger=led, from_s=5.0)
    rep = json.loads((tmp_path / "rep" / "report.json").read_text())
    d = rep["variant_effects"]["settings"][1]["against_baseline"]["abs_mean_deg"]
    assert d["verdict"] == "reduces" and d["n"] == 3
    assert any("paired by seed" in line and "reduces" in line for line in rep["summary"])
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "Each setting against the baseline" in page
    assert "data-file='setting_effects.png'" in page and (tmp_path / "rep" /
                                                          "setting_effects.png").exists()
    assert "Layer order and dislocations" not in page  # its entries carry no layer order


def test_settings_named_in_the_plan_are_called_by_their_names(tmp_path):
    s = {(d, seed): _wiggle(seed + int(10 * d)) for d in (0.0, 0.4) for seed in (1, 2)}
    named = [{"name": "as laid", "params": {KEY: 0.0}},
             {"name": "inside-biased", "params": {KEY: 0.4}}]
    res = variant_effects(_ledger(tmp_path / "led", s, T, settings=named))
    assert [r["label"] for r in res["settings"]] == ["as laid", "inside-biased"]
    plain = variant_effects(_ledger(tmp_path / "led2", s, T))
    assert plain["settings"][1]["label"] == f"{KEY}=0.4"


def test_the_effect_figure_draws_each_settings_interval(tmp_path, capsys):
    """The figure's intervals are the report's own (among runs, and at equal V / U where the
    runs' V / U differ); the command writes the PNG and refuses a folder that is not there."""
    from plaiting.report.effect_figure import intervals, main

    rng = np.random.default_rng(5)
    s, nip = {}, {}
    for seed in (1, 2, 3):
        for dwell in (0.0, 0.4):
            nip[(dwell, seed)] = 0.5 * (1.0 + rng.normal(0.0, 0.05))
            s[(dwell, seed)] = 4.0 * seed - 2.0 * dwell + _wiggle(seed + int(10 * dwell))
    led = _ledger(tmp_path / "led", s, T, nip=nip)
    res = variant_effects(led, from_s=5.0)
    (row,) = intervals(res, "abs_mean_deg")
    assert row["among"]["ci_low"] == res["settings"][1]["against_baseline"]["abs_mean_deg"][
        "ci_low"]
    assert row["at_v"]["ci_low"] < row["at_v"]["mean"] < row["at_v"]["ci_high"]
    png = tmp_path / "e.png"
    assert main([str(led), "--from", "5", "-o", str(png)]) == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    capsys.readouterr()
    for bad in (tmp_path / "nope" / "e.png", tmp_path):
        assert main([str(led), "-o", str(bad)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("error: -o") and "\n" not in err


def test_runs_sharing_a_trajectory_take_their_noise_from_the_spread_among_runs(tmp_path):
    """Every run carries one shared trajectory (sd 6, as forks of one state do) plus its own
    small noise; the settings 0.2 and 0.4 shift the tilt by 0 and -1 degree. Among runs
    (setting + seed, 9 - 3 - 2 = 4 dof) the shared part cancels: -1 is resolved and 0 is
    bounded within 1 degree, where each run's time noise (which counts the shared part)
    leaves both unresolved. The decomposition finds the shared trajectory."""
    shared = np.random.default_rng(99).normal(0.0, 6.0, len(T))
    s = {}
    for seed in (1, 2, 3):
        for dwell, eff in ((0.0, 0.0), (0.2, 0.0), (0.4, -1.0)):
            s[(dwell, seed)] = shared + eff + 0.3 * _wiggle(100 * seed + int(10 * dwell))
    res = variant_effects(_ledger(tmp_path / "led", s, T))
    zero, minus = (res["settings"][i]["against_baseline"]["mean_deg"] for i in (1, 2))
    for d in (zero, minus):
        assert d["basis"] == "among runs" and d["among_runs"]["dof"] == 4
        p = d["pooled"]
        assert p["ci_high"] - p["ci_low"] > 5 * (d["ci_high"] - d["ci_low"])
        assert p["ci_low"] < 0 < p["ci_high"]  # unresolved on the runs' time noise
    assert minus["verdict"] == "reduces" and minus["mean"] == pytest.approx(-1.0, abs=0.2)
    assert zero["verdict"] == "no effect of that size"
    sh = res["shared_trajectory"]
    assert sh["n_runs"] == 9 and sh["decompose"]["p_time"] < 1e-6
    assert sh["decompose"]["shared_fraction"] > 0.9
    e = sh["ensemble"]
    assert e["as_if_independent"]["ci_high"] - e["as_if_independent"]["ci_low"] < \
        0.5 * (e["ci_high"] - e["ci_low"])


def test_each_settings_own_spread_is_reported_beside_the_common_noise(tmp_path):
    """One setting's runs spread 8x more than the others' about setting + seed: its own
    spread (sd, with its share of the dof) says so in the JSON and the markdown, while the
    effects keep the one common noise they assume. The seed term hands part of the noisy
    setting's scatter to the others' residuals (a seed's effect is the mean over its three
    runs), so with three settings its s2 stands only a few times above theirs."""
    s = {}
    for seed in (1, 2, 3, 4):
        for dwell, amp in ((0.0, 0.3), (0.2, 0.3), (0.4, 2.4)):
            s[(dwell, seed)] = amp * _wiggle(100 * seed + int(10 * dwell))
    res = variant_effects(_ledger(tmp_path / "led", s, T))
    by = res["among_runs_noise"]["abs_mean_deg"]["by_setting"]
    assert set(by) == {0, 1, 2}
    assert sum(b["dof"] for b in by.values()) == pytest.approx(
        res["among_runs_noise"]["abs_mean_deg"]["dof"])
    assert by[2]["s2"] > 2.5 * max(by[0]["s2"], by[1]["s2"])
    from plaiting.report.variant_tables import markdown

    assert "own spread about setting + seed (mean |tilt|" in markdown(res)


def test_the_settings_effect_on_the_bed_budget_is_fitted_among_runs(tmp_path):
    """Runs whose budget has a known lift share (0.40 at the baseline, 0.45 under the
    setting, plus a seed effect and a little noise): the effect among runs recovers +0.05
    within its interval; entries without a budget are left out of it and counted."""
    rng = np.random.default_rng(7)
    s, budgets = {}, {}
    for seed in (1, 2, 3, 4):
        off = rng.normal(0.0, 0.02)
        for dwell, share in ((0.0, 0.40), (0.4, 0.45)):
            s[(dwell, seed)] = _wiggle(10 * seed + int(10 * dwell))
            if seed == 4 and dwell == 0.4:
                continue  # made before the budget was recorded
            lift = share + off + rng.normal(0.0, 0.003)
            n = len(T) - 1
            budgets[(dwell, seed)] = {
                "t_s": T[1:].tolist(), "rise_inner": [0.18] * n, "rise_outer": [0.27] * n,
                "lift_inner": [0.45 * lift] * n, "lift_outer": [0.45 * (1 - lift)] * n,
                "transfer": [-0.01] * n, "dn_inner": [0.0] * n, "dn_outer": [0.0] * n,
                "tilt_deg": s[(dwell, seed)][1:].tolist()}
    res = variant_effects(_ledger(tmp_path / "led", s, T, budgets))
    b = res["budget"]["lift_inner_share"]
    assert b["n_runs"] == 7 and b["dof"] == 7 - 2 - 3
    e = b["effects"][1]
    assert e["ci_low"] < 0.05 < e["ci_high"] and e["ci_high"] - e["ci_low"] < 0.04
    assert b["by_setting"][1]["n"] == 3
    from plaiting.report.variant_tables import markdown

    assert "The bed's budget by setting (7 runs carry it" in markdown(res)


def test_an_entry_whose_scenario_only_adds_keys_at_defaults_is_the_planned_run(tmp_path):
    """A version that knows more keys stores them at their defaults: the sweep calls such an
    entry valid, and so does the report from the ledger (the plan's canonical digest); one
    whose added key is not at its default differs."""
    from plaiting.scenario_stored import scenario_difference
    from plaiting.sweep.entry import canonical_digest

    same = SCN + "[puller]\nnip_offset_m = 0.0\n"
    other = SCN + "[puller]\nnip_offset_m = 0.05\n"
    assert scenario_difference(SCN, same) is None and scenario_difference(SCN, other)
    assert canonical_digest(SCN) == canonical_digest(same) != canonical_digest(other)
    s = {(0.0, 1): _wiggle(1), (0.4, 1): _wiggle(2), (0.0, 2): _wiggle(3)}
    led = _ledger(tmp_path / "led", s, T)
    plan = json.loads((led / "sweep.json").read_text())
    for r in plan["runs"]:
        r["scenario_canonical_sha256"] = canonical_digest(SCN)
    (led / "sweep.json").write_text(json.dumps(plan))
    for name, text in ((plan["runs"][1]["name"], same), (plan["runs"][2]["name"], other)):
        e = json.loads((led / f"{name}.json").read_text())
        e["scenario_toml"], e["scenario_sha256"] = text, "f" * 64
        (led / f"{name}.json").write_text(json.dumps(e))
    from plaiting.report.sweep_sources import runs_from_ledger

    runs, _, _, notes = runs_from_ledger(led, 5.0)
    assert [r["status"] for r in runs] == ["complete", "complete", "differs"]
    assert any(n.startswith("1 entries ran another scenario") and runs[2]["name"] in n
               for n in notes)


def test_each_runs_tilt_is_set_against_its_pull_speed(tmp_path):
    """Runs whose mean tilt falls with their V / U (-4 degrees per unit, one setting pulling
    slower): the link over all runs is found, and without the slow setting's runs it is
    still there; the sentence names the setting whose runs carry it most."""
    rng = np.random.default_rng(11)
    s, nip = {}, {}
    for seed in (1, 2, 3, 4):
        for dwell, v in ((0.0, 1.0), (0.2, 1.0), (0.4, 0.8)):
            vu = v + rng.normal(0.0, 0.08)
            nip[(dwell, seed)] = 0.5 * vu  # U = 30 m/min = 0.5 m/s
            s[(dwell, seed)] = -4.0 * vu + 0.3 * _wiggle(seed * 7 + int(10 * dwell))
    res = variant_effects(_ledger(tmp_path / "led", s, T, nip=nip))
    a = res["against_v_over_u"]["mean_deg"]
    assert a["n"] == 12 and a["r"] < -0.8
    assert abs(a["slope"] + 4.0) < 3 * a["slope_se"]
    assert set(a["without"]) == {0, 1, 2} and a["without"][2]["n"] == 8
    # the slow setting lays nothing differently: its effect is its pull speed's, and at
    # equal V / U it goes (the slope's interval holds the -4 put in)
    q = res["at_equal_v_over_u"]["mean_deg"]
    g, e = q["per_unit_v_over_u"], q["effects"][2]
    assert g["ci_low"] < -4.0 < g["ci_high"]
    assert e["ci_low"] < 0.0 < e["ci_high"]
    assert abs(e["mean"]) < abs(res["settings"][2]["against_baseline"]["mean_deg"]["mean"])
    from plaiting.report.variant_tables import markdown

    assert "mean tilt against V / U" in markdown(res)
    assert "At equal V / U (mean tilt" in markdown(res)


def test_a_stopped_entry_is_named_and_left_out_of_the_statistics(tmp_path):
    """A run a guard stopped is entered as its outcome: the report names it with its stop
    reason and keeps it out of every figure; the runs still to go do not count it."""
    import shutil

    from plaiting.report.variant_effects import variant_effects

    src = ROOT / "results" / "tilt_laying"
    led = tmp_path / "l"
    shutil.copytree(src, led)
    stopped = [p for p in led.glob("*seed-*.json")
               if json.loads(p.read_text()).get("status") == "failed"]
    assert stopped, "the shipped laying ledger holds a stopped run"
    for p in led.glob("*seed-*.json"):  # seed 2 only: later seeds may stop or not
        if json.loads(p.read_text()).get("seed") != 2:
            p.unlink()
    res = variant_effects(led, from_s=310.0, include_stale=True)
    note = [n for n in res["notes"] if "stopped before their end" in n]
    assert len(note) == 1 and "overflow" in note[0]
    arm = [s for s in res["settings"] if s["params"].get("emitter.period_s") == 1.072]
    assert len(arm) == 1 and arm[0]["done"] == 0 and arm[0]["per_seed"] == []
    complete = sum(json.loads(p.read_text()).get("status") == "complete"
                   for p in led.glob("*seed-*.json"))
    assert complete == 3 and sum(s["done"] for s in res["settings"]) == complete
