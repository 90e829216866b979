"""Layer order over a ledger (plaiting.report.layer_order), from the entries alone."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from plaiting.report.layer_order import layer_order_report, main, run_figures
from plaiting.sweep.fingerprint import current_fingerprint

ROOT = Path(__file__).resolve().parents[1]
KEY = "emitter.inner_dwell_fraction"
SCN = "[emitter]\nspeed_m_per_min = 30.0\n"
T = np.arange(0.5, 60.01, 0.5)


def _layer_order(in_seq: float, tau: np.ndarray, near: float, ref: float,
                 longest_m: float = 2.0) -> dict:
    # geometric bins from 1 cm, every one filled, the last ending at the longest length
    edges = [e for e in (0.01 * 1.5 ** i for i in range(20)) if e < longest_m] + [longest_m]
    counts = [5] * (len(edges) - 1)
    return {"bed_kendall_tau": float(np.mean(tau)), "inlet_kendall_tau": 0.88,
            "plaiting_layer_length_m": 1.35,
            "bed_order": {"series_t": T.tolist(), "bed_tau_series": tau.tolist()},
            "lift_depth_m": {"mean": 0.01, "p95": 0.027, "max": 0.06},
            "out_of_sequence_m": {"n": 2500, "fraction_in_sequence": in_seq,
                                  "edges_m": edges, "counts": counts,
                                  "quantiles_m": {"p99": 0.12}, "peaks_m": [0.02, 0.3],
                                  "quanta": {"plaiting_layer": {
                                      "quantum_m": 1.35, "share_near": near,
                                      "share_log_uniform": ref}}}}


def _ledger(d: Path, runs: dict[tuple[float, int], dict]) -> Path:
    """A ledger of settings {(dwell, seed): layer_order metrics}."""
    d.mkdir()
    plan = []
    for i, ((dwell, seed), lo) in enumerate(sorted(runs.items())):
        name = f"inner_dwell_fraction-{dwell}__seed-{seed}"
        digest = f"{dwell}".ljust(64, "0")
        plan.append({"index": i, "name": name, "seed": seed, "params": {KEY: dwell},
                     "scenario_sha256": digest, "start_state_sha256": ""})
        deg = np.zeros(len(T))
        e = {"ledger_version": 1, "name": name, "index": i, "params": {KEY: dwell},
             "seed": seed, "scenario_sha256": digest, "start_state_sha256": "",
             "scenario_toml": SCN, "status": "complete", "wall_s": 600.0,
             "fingerprint": current_fingerprint(),
             "metrics": {"bed_tilt": {"mass_deg_series": deg.tolist(),
                                      "deg_series": deg.tolist()}, "layer_order": lo},
             "series": {"bed_tilt": {"t_s": T.tolist(), "deg": deg.tolist()}}}
        (d / f"{name}.json").write_text(json.dumps(e))
    (d / "sweep.json").write_text(json.dumps({"parameters": [KEY], "mode": "list",
                                              "runs": plan}))
    return d


def _runs(effect: float, near: float, ref: float, seeds=range(1, 7),
          longest_m: float = 2.0) -> dict:
    rng = np.random.default_rng(3)
    out = {}
    for seed in seeds:
        seed_term = 0.01 * rng.normal()
        for dwell, shift in ((0.0, 0.0), (0.4, effect)):
            tau = np.full(len(T), 0.6)
            tau[T >= 30] = 0.7  # the window's order differs from the whole run's
            out[(dwell, seed)] = _layer_order(0.93 + seed_term + shift
                                              + 0.002 * rng.normal(), tau, near, ref,
                                              longest_m)
    return out


def test_over_runs_and_the_window_are_the_entries_figures(tmp_path):
    runs = _runs(0.0, 0.01, 0.04)
    res = layer_order_report(_ledger(tmp_path / "l", runs), from_s=30.0)
    vals = [lo["out_of_sequence_m"]["fraction_in_sequence"] for lo in runs.values()]
    o = res["over_runs"]["in_sequence"]
    assert o["mean"] == pytest.approx(np.mean(vals)) and o["n"] == len(vals)
    assert o["std"] == pytest.approx(np.std(vals, ddof=1))
    assert o["min"] == pytest.approx(min(vals)) and o["max"] == pytest.approx(max(vals))
    assert res["over_runs"]["bed_tau_window"]["mean"] == pytest.approx(0.7)
    assert res["over_runs"]["bed_tau_run"]["mean"] == pytest.approx(np.mean(
        np.where(T >= 30, 0.7, 0.6)))
    assert res["n_measured"] == 2500 * len(vals)
    whole = layer_order_report(tmp_path / "l")
    assert whole["over_runs"]["bed_tau_window"]["mean"] == pytest.approx(
        res["over_runs"]["bed_tau_run"]["mean"])


def test_a_settings_effect_on_the_share_in_sequence_is_found_among_runs(tmp_path):
    res = layer_order_report(_ledger(tmp_path / "l", _runs(0.02, 0.01, 0.04)))
    s = res["by_setting"]["in_sequence"]
    eff = s["settings"][1]["against_baseline"]
    assert eff["ci_low"] < 0.02 < eff["ci_high"] and eff["ci_low"] > 0  # found, and right
    assert s["settings"][0]["against_baseline"] is None and s["dof"] == 5
    null = layer_order_report(_ledger(tmp_path / "n", _runs(0.0, 0.01, 0.04)))
    e0 = null["by_setting"]["in_sequence"]["settings"][1]["against_baseline"]
    assert e0["ci_low"] < 0 < e0["ci_high"]


def _with_shares(runs: dict, near, ref: float = 0.05, seed: int = 5) -> dict:
    rng = np.random.default_rng(seed)
    for lo in runs.values():
        lo["out_of_sequence_m"]["quanta"]["plaiting_layer"].update(
            share_near=near + 0.02 * rng.normal(), share_log_uniform=ref)
    return runs


@pytest.mark.parametrize("near, verdict", [(0.33, "excess"), (0.05, "unresolved"),
                                           (0.0, "fewer")])
def test_the_quantum_verdict_is_three_way_on_the_runs_that_reach_the_layer(
        tmp_path, near, verdict):
    res = layer_order_report(_ledger(tmp_path / "l", _with_shares(_runs(0.0, 0, 0), near)))
    q = res["quantum"]
    assert q["verdict"] == verdict and q["runs_testable"] == 12
    assert q["excess"]["mean"] == pytest.approx(near - 0.05, abs=0.02)


def test_runs_whose_lengths_fall_short_of_the_layer_are_not_tested(tmp_path, capsys):
    # as on the steady bed: no out-of-sequence length reaches 0.75 of a 1.35 m layer, and
    # the shares near it are 0 = 0; they must not count as evidence either way
    short = _runs(0.0, 0.0, 0.0, longest_m=0.9)
    res = layer_order_report(_ledger(tmp_path / "s", short))
    assert res["quantum"]["verdict"] == "not testable" and res["quantum"]["runs_testable"] == 0
    assert res["quantum"]["longest_m"] == pytest.approx(0.9)
    assert main([str(tmp_path / "s")]) == 0
    assert "Quantum at the plaiting layer: not testable" in capsys.readouterr().out
    mixed = _with_shares(_runs(0.0, 0.0, 0.0, seeds=(1, 2, 3)), 0.33)
    for (dwell, seed), lo in _runs(0.0, 0.0, 0.0, seeds=(4, 5, 6), longest_m=0.9).items():
        mixed[(dwell, seed)] = lo
    m = layer_order_report(_ledger(tmp_path / "m", mixed))["quantum"]
    assert m["runs_testable"] == 6 and m["verdict"] == "excess"


def test_an_entry_without_a_layer_order_gives_none_not_an_error():
    fig = run_figures({"metrics": {}})
    assert fig["in_sequence"] is None and fig["bed_tau_window"] is None
    assert fig["oos_peaks_m"] == []


def test_own_tow_figures_are_read_where_the_entries_have_them(tmp_path, capsys):
    """--own-tow reads each entry's figures over the tow laid after its start; an entry
    without them gives None there (left out of the means), and the bed order stays."""
    runs = _runs(0.0, 0.01, 0.04, seeds=(1, 2))
    for i, lo in enumerate(runs.values()):
        if i < 3:
            lo["own_tow"] = {"laid_from_s": 230.0, "lift_depth_m": {"mean": 0.02},
                             "out_of_sequence_m": {**lo["out_of_sequence_m"],
                                                   "fraction_in_sequence": 0.80, "n": 900}}
    d = _ledger(tmp_path / "l", runs)
    whole = layer_order_report(d)
    own = layer_order_report(d, own=True)
    assert [x["in_sequence"] for x in own["runs"]] == [0.80, 0.80, 0.80, None]
    assert own["over_runs"]["lift_mean_m"]["mean"] == pytest.approx(0.02)
    assert [x["bed_tau_run"] for x in own["runs"]] == [x["bed_tau_run"] for x in whole["runs"]]
    assert own["n_measured"] == 2700 and whole["n_measured"] == 4 * 2500
    assert main([str(d), "--own-tow"]) == 0
    assert "laid after each run's start" in capsys.readouterr().out


def test_cli_markdown_json_and_one_line_errors(tmp_path, capsys):
    d = _ledger(tmp_path / "l", _runs(0.0, 0.01, 0.04, seeds=(1, 2)))
    assert main([str(d), "--from", "30"]) == 0
    out = capsys.readouterr().out
    assert "pulled in sequence (%)" in out and "window t >= 30 s" in out
    assert "Out-of-sequence lengths over 4 runs" in out
    assert "Second mode: not testable (no local maximum follows" in out
    assert main([str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["n_runs"] == 4
    for argv, what in (([str(tmp_path / "none")], "ledger:"),
                       ([str(d), "--baseline", "5"], "--baseline:")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith("error: ") and what in err[0]


def test_on_the_shipped_ledger_each_run_is_its_entrys_analysis():
    ledger = ROOT / "results" / "tilt_answer"
    res = layer_order_report(ledger, from_s=260.0)
    assert res["n_runs"] >= 20
    entries = {p.stem: json.loads(p.read_text()) for p in ledger.glob("*seed-*.json")}
    for x in res["runs"]:
        lo = entries[x["run"]]["metrics"]["layer_order"]
        assert x["in_sequence"] == lo["out_of_sequence_m"]["fraction_in_sequence"]
        assert x["bed_tau_run"] == lo["bed_kendall_tau"]
    # the spectrum is the entries' histograms over their measured segments
    sp = res["spectrum"]
    assert sp["n_runs"] == res["n_runs"]
    widths = np.diff(np.log(sp["edges_m"]))
    share = sum(m * w for m, w in zip(sp["mean"], widths, strict=True))
    oos = [entries[x["run"]]["metrics"]["layer_order"]["out_of_sequence_m"]
           for x in res["runs"]]
    assert share == pytest.approx(np.mean([sum(o["counts"]) / o["n"] for o in oos]), rel=1e-9)


def test_the_sweep_page_of_a_ledger_carries_its_layer_order(tmp_path):
    from plaiting.report.sweep_pages import write_sweep_report

    d = _ledger(tmp_path / "l", _runs(0.0, 0.01, 0.04, seeds=(1, 2, 3)))
    (tmp_path / "rep").mkdir()
    write_sweep_report(d, tmp_path / "rep", 5.0, ledger=d, from_s=30.0)
    page = (tmp_path / "rep" / "index.html").read_text()
    assert "Layer order and dislocations" in page and "Quantum at the plaiting layer" in page
    assert "pulled in sequence (%)" in page and "per unit ln(length)" in page
