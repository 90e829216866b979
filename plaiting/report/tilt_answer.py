"""The tilt answer of steady runs: which way the bed tilts, how much, and what it goes with.

For each run file, over a steady window of its frames (``--from``, default the fill's end
recorded by level control, to ``--to``, default the last frame), per tilt estimator (grid,
mass surface, mass surface with a dome term; docs/tilt_estimator.md): the mean tilt with its
standard error from 5 s block means and the 95 % interval (:func:`block_mean_se`), the
spread per frame, the share of frames beyond 5 degrees, and the drift (the slope of the
block means against time, with its standard error), and the SE's ladder over block lengths
of 2.5-20 s (flat when 5 s blocks outlast the tilt's memory). Then what the tilt (the
mass-surface estimate, the least noisy line) goes with, frame by frame: the inner-wall gap
of the outlet and of the bend, the bed's level, the pull force, the nip speed, the arm
position, the bend walls' normal loads and the inner wall's share of them (run files that
record the walls' load), and the arm's sweep phase
(:mod:`plaiting.analysis.tilt_companions`; intervals on the effective number of frames).
Several runs (seeds) are pooled by their per-run means (mean of means, t interval over
runs). Runs answered over the same window (forks of one state) are also taken on one clock:
whether they share a trajectory, and their mean tilt with that trajectory's time noise
(:func:`shared_over_runs`), the interval to quote where they do.

    python -m plaiting.report.tilt_answer RUN.h5[@T0:T1] [RUN2.h5 ...] [--ledger DIR]
        [--from T] [--to T] [--json]

A run given as ``RUN.h5@T0:T1`` is answered over its own window; the others over
``--from``/``--to``.
With ``--ledger DIR`` the complete entries of a results ledger are answered too, from the
entries alone (their analyses and frame series are the run files'). Over several runs the
companions are pooled as well: r on Fisher's z weighted by each run's N_eff - 3, with
Cochran's test of whether the runs disagree, and the arm phase's p values by Fisher's method.

Prints markdown tables (or JSON). Sign: + when the outer-wall side of the bed is higher.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from plaiting.analysis.tilt_companions import (
    combined_p,
    companions,
    phase_correlation,
    pooled_correlation,
)
from plaiting.analysis.tilt_stats import block_mean_se, float_array, mean_ci
from plaiting.cli_help import Parser
from plaiting.jsonsafe import json_safe
from plaiting.report.run_windows import add_window_args, run_windows
from plaiting.scenario_stored import stored_tables

THRESHOLD_DEG = 5.0
BLOCK_S = 5.0
#: block lengths (s) of the standard error's ladder (each needs two blocks in the window)
LADDER_BLOCKS_S = (2.5, 5.0, 10.0, 20.0)
#: companions whose lead or lag on the tilt is measured over runs, up to LEAD_LAG_S each way
LEAD_LAG = ("nip_speed_m_per_s", "bed_level_m")
LEAD_LAG_S = 4.0
ESTIMATORS = {"grid": ("bed_tilt", "deg_series"),
              "mass": ("bed_tilt", "mass_deg_series"),
              "mass_domed": ("bed_tilt", "mass_deg_domed_series")}


def _drift(block_t: np.ndarray, block_v: np.ndarray) -> dict:
    """Slope (deg/s) of block means against block times, with its standard error."""
    if len(block_v) < 3:
        return {"per_s": None, "se_per_s": None}
    A = np.column_stack([np.ones(len(block_t)), block_t])
    coef, res, *_ = np.linalg.lstsq(A, block_v, rcond=None)
    r = block_v - A @ coef
    s2 = float(r @ r) / (len(block_v) - 2)
    cov = s2 * np.linalg.inv(A.T @ A)
    return {"per_s": float(coef[1]), "se_per_s": float(math.sqrt(cov[1, 1]))}


def estimator_stats(t: np.ndarray, deg: np.ndarray) -> dict:
    """Mean (of the block means), SE, 95 % interval, sd, share beyond THRESHOLD_DEG and
    drift of one tilt series (F,) over its measured frames (NaN = none)."""
    m = np.isfinite(deg)
    b = block_mean_se(t, deg, BLOCK_S)
    means = np.asarray(b.get("block_means", []), np.float64)
    out = {"n_frames": int(m.sum()),
           "mean_deg": float(means.mean()) if len(means) else None, "se_deg": b.get("se"),
           "ci_low_deg": b.get("ci_low"), "ci_high_deg": b.get("ci_high"),
           "n_blocks": b.get("n_blocks"),
           "sd_deg": float(np.std(deg[m], ddof=1)) if m.sum() > 1 else None,
           "frac_beyond": float(np.mean(np.abs(deg[m]) > THRESHOLD_DEG)) if m.any() else None}
    d = _drift(np.asarray(b["block_t_s"]), means)
    out.update(drift_deg_per_s=d["per_s"], drift_se_deg_per_s=d["se_per_s"])
    # the SE's block-length ladder: flat when 5 s blocks outlast the tilt's memory; growing
    # with the block when the tilt wanders slower than that (then the 5 s SE is too small)
    out["se_by_block_s"] = {f"{bl:g}": block_mean_se(t, deg, bl).get("se")
                            for bl in LADDER_BLOCKS_S}
    return out


def _window(f, t_from, t_to):
    """Frame mask (F,) of the window and the fill end used."""
    from plaiting.analysis.process import fill_end_s

    t = f["frames/time_s"][:].astype(np.float64)
    pulled = f["tow/pulled_time_s"][:] if "tow/pulled_time_s" in f else np.zeros(0)
    fill = fill_end_s(f, pulled)
    lo = t_from if t_from is not None else (fill if fill is not None else t[0])
    hi = t_to if t_to is not None else t[-1]
    return (t >= lo - 1e-9) & (t <= hi + 1e-9), lo, hi


def bend_wall_series(fs: dict, win: np.ndarray) -> dict[str, np.ndarray]:
    """The bend walls' normal loads (N) per frame of the window, and the inner wall's share of
    the two (``bend_inner_share``), from :func:`plaiting.sweep.entry.frame_series`'s output
    ``fs``; empty for a run file without the walls' load."""
    if "bend_inner_normal_N" not in fs or "bend_outer_normal_N" not in fs:
        return {}
    inner = float_array(fs["bend_inner_normal_N"])[win]
    outer = float_array(fs["bend_outer_normal_N"])[win]
    tot = inner + outer
    share = np.divide(inner, tot, out=np.full_like(tot, np.nan), where=tot > 0)
    return {"bend_inner_normal_N": inner, "bend_outer_normal_N": outer,
            "bend_inner_share": share}


def answer_of(met: dict, fs: dict, scn: dict, t_frames, lo: float, hi: float,
              run: str) -> dict:
    """The tilt answer (module docstring) of one run's analyses ``met`` (the
    :func:`plaiting.metrics.metrics_of` dict with ``bed_tilt`` and ``inner_gap``), its frame
    series ``fs`` (:func:`plaiting.sweep.entry.frame_series`) and scenario tables ``scn``, over
    the frames (times ``t_frames``, (F,)) at lo <= t <= hi (s); ``run`` names it."""
    tf = float_array(t_frames)
    win = (tf >= lo - 1e-9) & (tf <= hi + 1e-9)
    t = float_array(met["bed_tilt"]["deg_series_t"])[win]
    est = {name: estimator_stats(t, float_array(met[g][k])[win])
           for name, (g, k) in ESTIMATORS.items()}
    tilt = float_array(met["bed_tilt"]["mass_deg_series"])[win]
    comp_series = {
        "inner_gap_fraction_of_outlet": float_array(
            met["inner_gap"]["fraction_of_outlet_series"])[win],
        "inner_gap_fraction_of_bend": float_array(
            met["inner_gap"]["fraction_of_bend_series"])[win],
        "bed_level_m": float_array(met["bed_tilt"]["mass_height_series_m"])[win],
        "pull_force_N": float_array(fs.get("pull_force_N"))[win] if "pull_force_N" in fs else None,
        "nip_speed_m_per_s": (float_array(fs.get("nip_speed_m_per_s"))[win]
                              if "nip_speed_m_per_s" in fs else None),
        "arm_x_m": float_array(fs.get("arm_x_m"))[win] if "arm_x_m" in fs else None,
    }
    comp_series.update(bend_wall_series(fs, win))
    comp_series = {k: v for k, v in comp_series.items() if v is not None and len(v) == len(t)}
    period = float(scn.get("emitter", {}).get("period_s") or 0.0)
    series = {"t_s": t.tolist(), **{name: float_array(met[g][k])[win].tolist()
                                    for name, (g, k) in ESTIMATORS.items()}}
    return {"run": run, "from_s": float(lo), "to_s": float(hi), "estimators": est,
            "tilt_series": series, "_companion_series": comp_series,
            "companions": companions(tilt, comp_series),
            "arm_phase": phase_correlation(t, tilt, period) if period else None,
            "means": {k: _nanmean(comp_series[k]) for k in
                      ("bed_level_m", "inner_gap_fraction_of_outlet", "bend_inner_normal_N",
                       "bend_outer_normal_N", "bend_inner_share") if k in comp_series}}


def _nanmean(x: np.ndarray) -> float | None:
    """Mean over the measured values; None when there are none."""
    x = np.asarray(x, np.float64)
    m = np.isfinite(x)
    return float(x[m].mean()) if m.any() else None


def run_answer(path: str, t_from: float | None = None, t_to: float | None = None) -> dict:
    """The tilt answer of one run file (module docstring) as a dict."""
    from dem.io.reader import open_run
    from plaiting.metrics import metrics_of
    from plaiting.sweep.entry import frame_series

    with open_run(path) as f:
        met = metrics_of(f, ["bed_tilt", "inner_gap"])
        fs = frame_series(f)
        _, lo, hi = _window(f, t_from, t_to)
        scn = stored_tables(f.attrs)
        t_frames = f["frames/time_s"][:]
    return answer_of(met, fs, scn, t_frames, lo, hi, path)


def entry_answer(entry: dict, t_from: float | None = None, t_to: float | None = None) -> dict:
    """The tilt answer of one results-ledger entry (no run file read): its analyses and frame
    series are the run file's, so the figures are those of :func:`run_answer`."""
    import tomllib

    from plaiting.sweep.entry import entry_metrics

    fs = (entry.get("series") or {}).get("frames") or {}
    t_frames = float_array(fs.get("t_s") or [])
    if not len(t_frames):
        raise ValueError(f"ledger entry {entry.get('name')}: no frame series")
    lo = t_from if t_from is not None else float(t_frames[0])
    hi = t_to if t_to is not None else float(t_frames[-1])
    scn = tomllib.loads(entry.get("scenario_toml") or "")
    return answer_of(entry_metrics(entry), fs, scn, t_frames, lo, hi,
                     f"{entry.get('name')} (ledger)")


def pooled(answers: list[dict]) -> dict:
    """Over runs (seeds): per estimator the mean of the run means with its t interval."""
    out = {}
    for name in ESTIMATORS:
        vals = [a["estimators"][name]["mean_deg"] for a in answers
                if a["estimators"][name]["mean_deg"] is not None]
        out[name] = mean_ci(vals)
    return out


def shared_over_runs(answers: list[dict]) -> list[dict]:
    """Runs answered over the same window (forks of one state, say): per group of two or more,
    whether they share a trajectory and their mean tilt with its time noise, per estimator
    (:func:`plaiting.analysis.shared_trajectory.decompose` and ``ensemble_mean`` on the
    frames all of them have). The mean of means of :func:`pooled` treats the runs as
    sharing nothing; where they share a trajectory, this is the interval to quote."""
    from plaiting.analysis.shared_trajectory import over_runs

    groups: dict[tuple, list[dict]] = {}
    for a in answers:
        if a.get("tilt_series"):
            groups.setdefault((round(a["from_s"], 3), round(a["to_s"], 3)), []).append(a)
    out = []
    for (lo, hi), runs in groups.items():
        if len(runs) < 2:
            continue
        est = {}
        for name in ESTIMATORS:
            v = over_runs([(a["tilt_series"]["t_s"], a["tilt_series"][name]) for a in runs],
                          BLOCK_S, LADDER_BLOCKS_S)
            if v is not None:
                est[name] = {"decompose": v["decompose"], "ensemble": v["ensemble"]}
        out.append({"from_s": lo, "to_s": hi, "runs": [a["run"] for a in runs],
                    "estimators": est, "companions_own": _own_links(runs),
                    "lead_lag_own": _own_lead_lag(runs)})
    return out


def _own_inputs(runs: list[dict]) -> tuple[list[tuple], dict[str, list]]:
    """The runs' mass tilts and their companions, per run, as
    :mod:`plaiting.analysis.own_parts` takes them (a companion on its run's tilt clock)."""
    tilts = [(a["tilt_series"]["t_s"], a["tilt_series"]["mass"]) for a in runs]
    names = list(dict.fromkeys(n for a in runs for n in a.get("_companion_series", {})))
    comps = {n: [(a["tilt_series"]["t_s"], a["_companion_series"][n])
                 if n in a.get("_companion_series", {}) else None for a in runs]
             for n in names}
    return tilts, comps


def _own_links(runs: list[dict]) -> dict:
    """Each companion's r with the mass tilt on the runs' own parts, pooled over those runs
    (:func:`plaiting.analysis.own_parts.own_links`): what goes with the tilt beyond the
    trajectory they share."""
    from plaiting.analysis.own_parts import own_links

    return own_links(*_own_inputs(runs))


def _own_lead_lag(runs: list[dict]) -> dict:
    """Each of :data:`LEAD_LAG` against the mass tilt at lags up to :data:`LEAD_LAG_S` on
    the runs' own parts (:func:`plaiting.analysis.own_parts.own_lead_lag`; positive lag: the
    companion leads the tilt)."""
    from plaiting.analysis.own_parts import own_lead_lag

    tilts, comps = _own_inputs(runs)
    return own_lead_lag(tilts, {n: comps[n] for n in LEAD_LAG if n in comps}, LEAD_LAG_S)


def pooled_links(answers: list[dict]) -> dict:
    """Over runs: each companion's r pooled on Fisher's z with its heterogeneity test
    (:func:`plaiting.analysis.tilt_companions.pooled_correlation`), and the arm phase's p
    values joined by Fisher's method (each run at its own sweep period)."""
    names = [n for a in answers for n in a["companions"]]
    names = list(dict.fromkeys(names))
    return {"companions": {n: pooled_correlation([a["companions"][n] for a in answers
                                                  if n in a["companions"]]) for n in names},
            "arm_phase": combined_p([(a.get("arm_phase") or {}).get("p_value")
                                     for a in answers])}


def ledger_answers(ledger: str, t_from: float | None, t_to: float | None,
                   include_stale: bool = False) -> list[dict]:
    """:func:`entry_answer` of every complete entry of a results ledger (its plan's order;
    stale entries only with ``include_stale``)."""
    from plaiting.report.sweep_sources import complete_entries, runs_from_ledger

    runs, *_ = runs_from_ledger(Path(ledger), THRESHOLD_DEG, include_stale)
    return [entry_answer(e, t_from, t_to) for _, e in complete_entries(runs, Path(ledger))]


def answer_set(answers: list[dict]) -> dict:
    """The report over ``answers`` (one per run or entry) as one dict: the runs (without
    their private arrays), pooled by their means, on one clock where they share a window,
    and their companions pooled; what ``--json`` prints and
    :func:`plaiting.report.tilt_answer_text.markdown` renders."""
    return {"runs": [{k: v for k, v in a.items() if not k.startswith("_")} for a in answers],
            "pooled": pooled(answers), "shared_over_runs": shared_over_runs(answers),
            "pooled_links": pooled_links(answers)}


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.tilt_answer",
                description=__doc__.split("\n\n")[0])
    add_window_args(ap, "also every complete entry of this results ledger (no run file read)")
    ap.add_argument("--include-stale", action="store_true",
                    help="with --ledger: count entries made by code with another fingerprint")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    if a.ledger and not Path(a.ledger).is_dir():
        print(f"error: --ledger: {a.ledger} is not a folder; give a sweep's results ledger "
              "(results/<sweep>/)", file=sys.stderr)
        return 2
    from plaiting.errors import InputError

    try:
        answers = [run_answer(path, t0, t1) for path, t0, t1 in run_windows(a)]
    except InputError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    if a.ledger:
        answers += ledger_answers(a.ledger, a.t_from, a.t_to, a.include_stale)
    res = answer_set(answers)
    if a.json:
        print(json.dumps(json_safe(res), indent=1))
    else:
        from plaiting.report.tilt_answer_text import markdown

        print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
