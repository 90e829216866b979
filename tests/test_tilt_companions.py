"""What the tilt goes with (plaiting.analysis.tilt_companions): correlations whose intervals
respect the frames' own correlation, checked on synthetic series of known correlation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from plaiting.analysis.tilt_companions import correlation, effective_n, phase_correlation


def _ar1(rng, n, rho):
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = e[0]
    for i in range(1, n):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho * rho) * e[i]
    return x


def test_effective_n_of_white_noise_is_n_and_of_ar1_pairs_is_bretherton():
    rng = np.random.default_rng(1)
    n = 4000
    assert effective_n(rng.standard_normal(n), rng.standard_normal(n)) == pytest.approx(
        n, rel=0.1)
    # two AR(1) series of rho 0.8: N_eff = N (1 - rho^2) / (1 + rho^2) = 0.2195 N
    x, y = _ar1(rng, n, 0.8), _ar1(rng, n, 0.8)
    assert effective_n(x, y) / n == pytest.approx((1 - 0.64) / (1 + 0.64), rel=0.15)


def test_a_known_correlation_is_found_inside_its_interval():
    rng = np.random.default_rng(2)
    x = _ar1(rng, 2000, 0.6)
    y = 0.5 * x + math.sqrt(1 - 0.25) * _ar1(rng, 2000, 0.6)  # r = 0.5
    c = correlation(x, y)
    assert c["ci_low"] < 0.5 < c["ci_high"] and c["goes_with"]
    assert c["r"] == pytest.approx(0.5, abs=0.06)


def test_independent_correlated_series_are_rarely_called_companions():
    """Two independent AR(1) series (rho 0.7, 180 frames, as 90 s of frames at 0.5 s): the
    95 % interval must exclude zero in about 5 % of trials (tolerance: at most 10 % of 300);
    with the frames counted as independent it would be ~20 %."""
    rng = np.random.default_rng(3)
    hits = sum(bool(correlation(_ar1(rng, 180, 0.7), _ar1(rng, 180, 0.7))["goes_with"])
               for _ in range(300))
    assert hits <= 30


def test_gaps_and_constant_series_give_none_not_numbers():
    x = np.array([1.0, np.nan, 2.0, 3.0, np.nan, 5.0])
    c = correlation(x, np.ones(6))
    assert c["r"] is None and c["goes_with"] is None
    assert correlation([1.0, 2.0], [2.0, 1.0])["r"] is None


def test_phase_correlation_finds_a_swing_at_the_sweep_period():
    rng = np.random.default_rng(4)
    T = 5.4
    t = np.arange(0, 90, 0.5)
    tilt = 3.0 * np.sin(2 * math.pi * (t / T - 0.25)) + 2.0 * rng.standard_normal(len(t))
    p = phase_correlation(t, tilt, T)
    assert p["amplitude_deg"] == pytest.approx(3.0, abs=0.6)
    # sin(2 pi (phase - 0.25)) peaks at phase 0.5
    assert abs(((p["peak_phase"] - 0.5) + 0.5) % 1.0 - 0.5) < 0.05
    assert p["p_value"] < 1e-3
    flat = phase_correlation(t, 2.0 * rng.standard_normal(len(t)), T)
    assert flat["p_value"] > 0.01


def test_estimator_stats_mean_spread_and_drift_of_a_known_series():
    """A tilt of 2 deg + 0.05 deg/s drift + noise: the block mean, the share beyond 5 deg and
    the drift (tolerance: 3 of its standard errors) come back."""
    from plaiting.report.tilt_answer import estimator_stats

    rng = np.random.default_rng(5)
    t = np.arange(0.0, 90.0, 0.5)
    deg = 2.0 + 0.05 * (t - 45.0) + 1.0 * rng.standard_normal(len(t))
    deg[::7] = np.nan  # unmeasured frames drop out
    e = estimator_stats(t, deg)
    assert e["mean_deg"] == pytest.approx(2.0, abs=0.3)
    assert abs(e["drift_deg_per_s"] - 0.05) < 3 * e["drift_se_deg_per_s"]
    m = np.isfinite(deg)
    assert e["frac_beyond"] == pytest.approx(np.mean(np.abs(deg[m]) > 5.0))
    assert e["n_frames"] == m.sum() and e["n_blocks"] == 18


def test_the_se_ladder_is_flat_for_short_memory_and_grows_for_a_slow_wander():
    """White noise (sd 3 deg, 0.5 s frames, 2 000 s): the SE at every block length is the
    analytic sd / sqrt(N) within 25 % (the 20 s rung has 100 blocks: ~7 % noise). An AR(1)
    wander with a 10 s memory: the 2.5 s blocks see under 60 % of the 20 s blocks' SE."""
    from plaiting.report.tilt_answer import estimator_stats

    rng = np.random.default_rng(11)
    t = np.arange(0.0, 2000.0, 0.5)
    white = 3.0 * rng.standard_normal(len(t))
    lad = estimator_stats(t, white)["se_by_block_s"]
    assert set(lad) == {"2.5", "5", "10", "20"}
    for v in lad.values():
        assert v == pytest.approx(3.0 / np.sqrt(len(t)), rel=0.25)
    phi = np.exp(-0.5 / 10.0)
    x = np.zeros(len(t))
    for i in range(1, len(t)):
        x[i] = phi * x[i - 1] + np.sqrt(1 - phi ** 2) * 3.0 * rng.standard_normal()
    lad = estimator_stats(t, x)["se_by_block_s"]
    assert lad["2.5"] < 0.6 * lad["20"] and lad["5"] < lad["10"] < lad["20"]


def test_tilt_answer_of_a_run_file(tmp_path):
    """The command runs on a real (small, level-controlled) run file and gives every
    estimator and companion."""
    import subprocess
    import sys

    from conftest import SMALL_LEVEL, write_scenario

    from plaiting.sim.run_loop import execute, load_model

    scn = write_scenario(tmp_path, SMALL_LEVEL)
    out = str(tmp_path / "r.h5")
    execute(load_model(scn, sim_time_s=3.0), out)
    r = subprocess.run([sys.executable, "-m", "plaiting.report.tilt_answer", out, "--from",
                        "0", "--json"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    import json

    ans = json.loads(r.stdout)["runs"][0]
    assert set(ans["estimators"]) == {"grid", "mass", "mass_domed"}
    assert "inner_gap_fraction_of_outlet" in ans["companions"]
    assert "inner_gap_fraction_of_bend" in ans["companions"]
    # the run file records the walls' load: the bend walls are companions, and the inner
    # wall's share of the two is a fraction
    for k in ("bend_inner_normal_N", "bend_outer_normal_N", "bend_inner_share"):
        assert k in ans["companions"], k
    share = ans["means"].get("bend_inner_share")
    assert share is None or 0.0 <= share <= 1.0
    # the same run answered from its ledger entry alone: the same figures
    from types import SimpleNamespace

    from plaiting.metrics import analyse_run
    from plaiting.report.tilt_answer import entry_answer, run_answer
    from plaiting.sweep.entry import build_entry

    spec = SimpleNamespace(name="r", index=0, params={}, seed=1, overrides=[])
    entry = json.loads(json.dumps(build_entry(spec, out, analyse_run(
        out, ["bed_tilt", "inner_gap"]), ["bed_tilt", "inner_gap"], fingerprint=None)))
    a, b = run_answer(out, 1.0), entry_answer(entry, 1.0)
    for k in ("grid", "mass"):
        for q in ("mean_deg", "se_deg", "frac_beyond", "n_frames"):
            va, vb = a["estimators"][k][q], b["estimators"][k][q]
            assert (va is None and vb is None) or vb == pytest.approx(va, rel=1e-9), (k, q)
    for k, c in a["companions"].items():
        assert (c["r"] is None and b["companions"][k]["r"] is None) or \
            b["companions"][k]["r"] == pytest.approx(c["r"], rel=1e-9), k


def test_pooled_correlation_and_combined_p_against_their_formulas():
    """Two runs agreeing (r 0.3, N_eff 103 each): r 0.3, z interval +-1.96 / sqrt(200), no
    disagreement; r +0.5 against -0.5: pooled 0 and Cochran's Q = 200 atanh(0.5)^2. Fisher's
    method: one p comes back itself; two p of 0.5 give e^-x/2 (1 + x/2) at x = 4 ln 2."""
    import math

    from plaiting.analysis.tilt_companions import combined_p, pooled_correlation

    c = pooled_correlation([{"r": 0.3, "n_eff": 103.0}, {"r": 0.3, "n_eff": 103.0}])
    h = 1.959963984540054 / math.sqrt(200.0)
    assert c["r"] == pytest.approx(0.3) and c["runs"] == 2 and c["n_eff"] == 206.0
    assert c["ci_low"] == pytest.approx(math.tanh(math.atanh(0.3) - h))
    assert c["q"] == pytest.approx(0.0, abs=1e-12) and c["p_heterogeneity"] == pytest.approx(1.0)
    assert c["goes_with"] is True
    d = pooled_correlation([{"r": 0.5, "n_eff": 103.0}, {"r": -0.5, "n_eff": 103.0},
                            {"r": None, "n_eff": None}, {"r": 0.9, "n_eff": 2.0}])
    assert d["runs"] == 2 and d["r"] == pytest.approx(0.0, abs=1e-12)
    assert d["q"] == pytest.approx(200.0 * math.atanh(0.5) ** 2)
    assert d["p_heterogeneity"] < 1e-10 and d["goes_with"] is False
    assert combined_p([0.03])["p"] == pytest.approx(0.03)
    x = 4.0 * math.log(2.0)
    assert combined_p([0.5, None, 0.5]) == pytest.approx(
        {"p": math.exp(-x / 2) * (1 + x / 2), "runs": 2})
    assert pooled_correlation([])["r"] is None and combined_p([None])["p"] is None


def test_tilt_answer_arguments_are_refused_in_one_line(tmp_path, capsys):
    """A bad window, a missing file, no input at all: exit 2, one line naming the field."""
    from plaiting.report.tilt_answer import main

    for argv, said in (([str(tmp_path / "r.h5@3")], "RUN.h5@T0:T1"),
                       ([str(tmp_path / "r.h5@3:9")], "does not exist"),
                       ([], "(runs)"),
                       (["--ledger", str(tmp_path / "nope")], "--ledger:")):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert said in err and err.startswith("error:") and "\n" not in err


def test_runs_over_one_window_are_taken_on_one_clock():
    """Three forks over the same window sharing most of their tilt are one group, whose mean
    carries the shared series' time noise (the ensemble's block SE); a run over another
    window stands alone."""
    from plaiting.analysis.shared_trajectory import common_clock, ensemble_mean
    from plaiting.analysis.tilt_companions import companions
    from plaiting.report.tilt_answer import ESTIMATORS, shared_over_runs

    rng = np.random.default_rng(3)
    t = np.arange(260.0, 290.01, 0.5)
    shared = 4.0 * _ar1(rng, t.size, 0.8)

    def answer(name, tt, deg):
        return {"run": name, "from_s": float(tt[0]), "to_s": float(tt[-1]),
                "tilt_series": {"t_s": tt.tolist(), **{k: deg.tolist() for k in ESTIMATORS}}}

    runs = []
    for i in range(3):
        own = 2.0 * rng.standard_normal(t.size)
        a = answer(f"r{i}", t, shared + own)
        # a companion that follows the run's own tilt and runs against the shared part
        a["_companion_series"] = {"gap": own + 0.5 * rng.standard_normal(t.size) - shared}
        runs.append(a)
    other = answer("late", t + 100.0, rng.standard_normal(t.size))
    (g,) = shared_over_runs([*runs, other])
    own_r = g["companions_own"]["gap"]
    assert own_r["runs"] == 3 and own_r["ci_low"] > 0.8  # the own parts: r ~0.97
    raw = companions(np.asarray(runs[0]["tilt_series"]["mass"]),
                     {"gap": runs[0]["_companion_series"]["gap"]})["gap"]
    assert raw["r"] < 0.3  # one run's raw series mixes the two
    assert g["runs"] == ["r0", "r1", "r2"] and (g["from_s"], g["to_s"]) == (260.0, 290.0)
    m = g["estimators"]["mass"]
    want = ensemble_mean(*common_clock([(a["tilt_series"]["t_s"], a["tilt_series"]["mass"])
                                        for a in runs]), 5.0)
    assert m["ensemble"]["mean"] == pytest.approx(want["mean"])
    assert m["ensemble"]["se"] == pytest.approx(want["se"])
    assert m["decompose"]["p_time"] < 1e-3 and m["decompose"]["shared_fraction"] > 0.5
    ind = m["ensemble"]["as_if_independent"]
    assert ind["ci_high"] - ind["ci_low"] < m["ensemble"]["ci_high"] - m["ensemble"]["ci_low"]


def test_a_nip_that_leads_the_tilt_is_seen_on_the_runs_own_parts():
    """Forks whose own tilt follows their own nip speed 1 s later (and share a course that
    the nip does not): the report's lead-lag puts the link at +1 s, the nip leading, and
    prints the table."""
    from plaiting.report.tilt_answer import ESTIMATORS, shared_over_runs
    from plaiting.report.tilt_answer_text import lead_lag_lines

    rng = np.random.default_rng(6)
    t = np.arange(260.0, 290.01, 0.5)
    shared = 4.0 * _ar1(rng, t.size + 2, 0.8)[2:]
    runs = []
    for i in range(6):
        nip = _ar1(rng, t.size + 2, 0.6)
        deg = shared - 2.0 * nip[:-2] + rng.standard_normal(t.size)  # the tilt 2 frames on
        runs.append({"run": f"r{i}", "from_s": 260.0, "to_s": 290.0,
                     "tilt_series": {"t_s": t.tolist(), **{k: deg.tolist() for k in ESTIMATORS}},
                     "_companion_series": {"nip_speed_m_per_s": nip[2:]}})
    (g,) = shared_over_runs(runs)
    ll = g["lead_lag_own"]["nip_speed_m_per_s"]
    assert ll["x_leads"] == 1.0 and ll["r"][ll["lag_s"].index(1.0)] < -0.5
    text = "\n".join(lead_lag_lines(g["lead_lag_own"]))
    assert "| nip_speed_m_per_s |" in text and "+1 s" in text
    # frames one run lacks (every other one after 270 s) leave holes in the common clock:
    # the lags stay in seconds (counted in array places, the peak would show at +0.5 s)
    cut = runs[0]
    keep = [i for i in range(t.size) if i < 20 or i % 2 == 0]
    cut["tilt_series"] = {k: [v[i] for i in keep] for k, v in cut["tilt_series"].items()}
    cut["_companion_series"] = {"nip_speed_m_per_s": cut["_companion_series"][
        "nip_speed_m_per_s"][keep]}
    (g,) = shared_over_runs(runs)
    ll = g["lead_lag_own"]["nip_speed_m_per_s"]
    assert ll["x_leads"] == 1.0 and ll["lag_s"][-1] == 4.0
