"""Each setting of a sweep against its baseline, paired by seed, from the ledger alone.

A variant sweep (``mode = "list"``: baseline, inside-biased laying, modulation, ...) runs
every setting at the same seeds, each forked from the same packed state. At one seed the
settings share the state they fork and the seed's feed-jitter stream, so the difference
*setting - baseline at the same seed* keeps the setting's effect and drops much of what the
two share; over seeds its mean and t interval are the effect and its 95 % interval.

Per run (ledger entry), over its frames at ``from_s <= t <= to_s`` (a fork's first frames are
its parent's trajectory: start the window after the bend's residence):

- ``mean_deg``: the mean tilt of the chosen estimator (mean of 5 s block means; + when the
  outer-wall side is higher), with its block standard error ``se``;
- ``abs_mean_deg``: the mean of |tilt| per frame (the rocking and the tilt together) and
  ``frac_beyond``: the share of frames beyond 5 degrees, each with its block SE;
- ``v_over_u``: mean nip speed over the feed speed U (from the stored scenario);
- ``bend_inner_share``: the bend's inner wall's share of the two bend walls' normal load
  (runs that record the walls' load);
- ``bed_tau``: the outlet bed's plug order (Kendall tau of laid time against depth, per frame;
  1 = laid in order) from the layer-order analysis, where the entry has it.

Per setting: the mean over seeds with its t interval. Per non-baseline setting and statistic,
the effect against the baseline, its noise taken one of two ways (``basis``):

- ``among runs`` (reported where it has ``AMONG_MIN_DOF`` or more degrees of freedom): the
  spread of the run means about an additive model of setting and seed
  (:func:`plaiting.analysis.shared_trajectory.among_runs`). Forks of one state share a
  trajectory over the window (:func:`shared_trajectory` measures how much); a difference
  over the same window cancels it, so this is the difference's own noise.
- ``time noise`` (otherwise): the paired differences over the seeds both have, each seed's
  with its time noise (the two runs' block SEs combined). A run's block SE counts the shared
  trajectory's fluctuation too, so this noise is an upper bound where the runs share one.
  It is always kept under ``pooled``. It pools them
(:func:`plaiting.analysis.pooled_effect.pooled_effect`: inverse-variance weights, a
DerSimonian-Laird seed-to-seed term where the seeds disagree beyond their noise, Cochran's
test of that); ``noise`` says which: ``time, N seeds`` (the seeds agree within their time
noise) or ``seeds`` (they do not: the spread over seeds widens it). Beside it, with two or
more seeds, ``t_over_seeds``: the t interval of the paired differences, which assumes
nothing about the time noise and needs many seeds to be narrow. Verdict on mean |tilt| and
on the share beyond 5 degrees, from the reported interval: ``reduces`` / ``raises`` when it
excludes zero, ``no effect of that size`` when it lies within +-1 degree (+-5 points), else
``unresolved`` with the seeds a 1 degree (5 %) half-width would need at the noise seen.

Under level control each setting pulls at its own V / U (the controller answers it), so
``against_v_over_u`` sets every run's figure against its V / U, and ``at_equal_v_over_u``
gives each effect at equal V / U: the among-runs model with one line in V / U shared by all
settings, its slope fixed by the runs within each setting (an assumption: a setting could
change how the pull speed acts).

Over all runs: whether they share a trajectory (F of 5 s blocks against the residual of
runs x blocks) and their mean tilt with that trajectory's time noise in its error, beside
the interval that assumes the runs share nothing (``shared_trajectory``).

Progress: the runs the plan names, the runs with a valid entry, and the wall time the rest
would take at the median wall time of the entries so far (on the machines that made them).

    python -m plaiting.report.variant_effects results/tilt_answer --from 260 [--to T]
        [--estimator mass|grid|mass_domed] [--baseline 0] [--include-stale] [--json]
"""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path

import numpy as np

from plaiting.analysis.pooled_effect import pooled_effect, seeds_for
from plaiting.analysis.shared_trajectory import among_runs
from plaiting.analysis.tilt_stats import (
    block_mean_se,
    float_array,
    mean_ci,
    rows_regression,
    t975,
)
from plaiting.cli_help import Parser, print_report
from plaiting.report.tilt_answer import bend_wall_series

THRESHOLD_DEG = 5.0
BLOCK_S = 5.0
ESTIMATORS = {"grid": "deg_series", "mass": "mass_deg_series",
              "mass_domed": "mass_deg_domed_series"}
STATS = ("mean_deg", "abs_mean_deg", "frac_beyond", "bed_tau")
#: the half-width (95 %) a verdict is sized for, per statistic
RESOLVE = {"mean_deg": 1.0, "abs_mean_deg": 1.0, "frac_beyond": 0.05, "bed_tau": 0.05}
#: the among-runs noise is the reported one from this many degrees of freedom on
AMONG_MIN_DOF = 4
#: the bed budget's per-run figures (plaiting.report.bed_budget), compared among runs
BUDGET_STATS = ("rise_inner_share", "lift_inner_share", "crossing_fraction")


class VariantError(ValueError):
    """A bad argument: the message names it and the fix."""


def _block(out: dict, stat: str, t: np.ndarray, v: np.ndarray) -> None:
    """``out[stat]``: the mean of the 5 s block means of one series, ``stat_se`` its SE and
    ``stat_dof`` that SE's degrees of freedom (blocks - 1); None when unmeasured."""
    b = block_mean_se(t, v, BLOCK_S)
    means = b.get("block_means") or []
    out[stat] = float(np.mean(means)) if means else None
    out[stat + "_se"] = b.get("se")
    out[stat + "_dof"] = len(means) - 1 if b.get("se") is not None else None


def _windowed(t, v, lo: float, hi: float) -> tuple[np.ndarray, np.ndarray]:
    """A stored series (lists, None where missing) cut to its common length and to the
    frames at ``lo <= t <= hi``: (t, v) arrays."""
    t, v = float_array(t or []), float_array(v or [])
    n = min(len(t), len(v))
    w = (t[:n] >= lo) & (t[:n] <= hi)
    return t[:n][w], v[:n][w]


def run_stats(entry: dict, estimator: str, from_s: float | None, to_s: float | None) -> dict:
    """The per-run figures of the module docstring for one ledger entry."""
    from plaiting.sweep.entry import entry_metrics

    metrics = entry_metrics(entry)
    bt = metrics.get("bed_tilt") or {}
    lo = -math.inf if from_s is None else from_s - 1e-9
    hi = math.inf if to_s is None else to_s + 1e-9
    t, deg = _windowed(bt.get("deg_series_t"), bt.get(ESTIMATORS[estimator]), lo, hi)
    meas = np.isfinite(deg)
    out = {"seed": entry.get("seed"), "name": entry.get("name"), "n_frames": int(meas.sum()),
           "from_s": float(t[0]) if len(t) else None, "to_s": float(t[-1]) if len(t) else None,
           "tilt_series": {"t_s": t.tolist(), "deg": deg.tolist()}}
    _block(out, "mean_deg", t, deg)
    _block(out, "abs_mean_deg", t, np.abs(deg))
    beyond = np.where(meas, (np.abs(deg) > THRESHOLD_DEG).astype(np.float64), np.nan)
    _block(out, "frac_beyond", t, beyond)
    order = (metrics.get("layer_order") or {}).get("bed_order") or {}
    _block(out, "bed_tau", *_windowed(order.get("series_t"), order.get("bed_tau_series"),
                                      lo, hi))
    out["v_over_u"] = _v_over_u(entry, lo, hi)
    out["bend_inner_share"] = _inner_share(entry, lo, hi)
    out.update(_budget(entry, from_s, to_s))
    return out


def _budget(entry: dict, from_s: float | None, to_s: float | None) -> dict:
    """The run's bed budget figures over the window (None where the entry has no budget:
    made before it was recorded and not backfilled)."""
    from plaiting.report.bed_budget import entry_budget

    b = entry_budget(entry, from_s, to_s)
    return {k: (b or {}).get(k) for k in BUDGET_STATS}


def _frames(entry: dict, lo: float, hi: float) -> tuple[dict, np.ndarray]:
    fr = (entry.get("series") or {}).get("frames") or {}
    t = float_array(fr.get("t_s") or [])
    return fr, (t >= lo) & (t <= hi)


def _v_over_u(entry: dict, lo: float, hi: float) -> float | None:
    fr, w = _frames(entry, lo, hi)
    nip = float_array(fr.get("nip_speed_m_per_s") or [])
    try:
        u = float(tomllib.loads(entry.get("scenario_toml") or "")["emitter"]["speed_m_per_min"])
    except (tomllib.TOMLDecodeError, KeyError, TypeError, ValueError):
        return None
    if len(nip) != len(w) or not w.any() or not u > 0:
        return None
    return float(np.nanmean(nip[w]) / (u / 60.0))


def _inner_share(entry: dict, lo: float, hi: float) -> float | None:
    fr, w = _frames(entry, lo, hi)
    walls = bend_wall_series(fr, w) if w.any() else {}
    if not walls:
        return None
    inner = float(np.nansum(walls["bend_inner_normal_N"]))
    tot = inner + float(np.nansum(walls["bend_outer_normal_N"]))
    return inner / tot if tot > 0 else None


def setting_label(params: dict, base: dict, named: list[dict] | None = None) -> str:
    """The setting's name where the plan names it (``sweep.names``), else the keys in which
    it differs from the baseline (``"baseline"`` for none)."""
    for s in named or []:
        if all(params.get(k) == v for k, v in (s.get("params") or {}).items()):
            return str(s["name"])
    diff = [f"{k}={v}" for k, v in params.items() if base.get(k) != v]
    return "baseline" if not diff else ", ".join(diff)


def paired(var: dict[int, dict], base: dict[int, dict], stat: str,
           among: dict | None = None) -> dict:
    """Setting - baseline of ``stat`` over the seeds both have (module docstring).

    ``among``: this setting's effect from the spread among runs
    (:func:`plaiting.analysis.shared_trajectory.among_runs`, with its ``dof``); where it has
    at least ``AMONG_MIN_DOF`` degrees of freedom it is the reported effect and the verdict's
    basis (``basis = 'among runs'``), and the pooled time-noise figure stays beside it."""
    seeds = sorted(s for s in var if s in base and var[s][stat] is not None
                   and base[s][stat] is not None)
    d = [var[s][stat] - base[s][stat] for s in seeds]
    out = {"seeds": seeds, "n": len(seeds), "mean": None, "ci_low": None, "ci_high": None,
           "noise": None, "verdict": None, "seeds_needed": None, "pooled": None,
           "t_over_seeds": None, "among_runs": among, "basis": None}
    if among is not None and among.get("ci_low") is not None and \
            (among.get("dof") or 0) >= AMONG_MIN_DOF:
        out.update(mean=among["mean"], ci_low=among["ci_low"], ci_high=among["ci_high"],
                   noise=f"among runs, {among['dof']} dof", basis="among runs")
        out["verdict"] = verdict_of(out["ci_low"], out["ci_high"], RESOLVE[stat])
        out["seeds_needed"] = _runs_needed(among, RESOLVE[stat])
    if not seeds:
        return out
    var_d, dof = [], []
    for s in seeds:
        se = (var[s].get(stat + "_se"), base[s].get(stat + "_se"))
        nd = (var[s].get(stat + "_dof"), base[s].get(stat + "_dof"))
        ok = None not in se and None not in nd
        var_d.append(se[0] ** 2 + se[1] ** 2 if ok else None)
        dof.append(nd[0] + nd[1] if ok else None)
    p = pooled_effect(d, var_d, dof)
    out["pooled"] = p  # kept beside an among-runs figure; reported where there is none
    if out["basis"] is None and p["ci_low"] is not None:
        out.update(mean=p["mean"], ci_low=p["ci_low"], ci_high=p["ci_high"], basis="time noise",
                   noise="seeds" if (p["tau"] or 0) > 0 else
                   "time (one seed)" if p["n"] == 1 else f"time, {p['n']} seeds")
        out["verdict"] = verdict_of(out["ci_low"], out["ci_high"], RESOLVE[stat])
        out["seeds_needed"] = seeds_for(p["se_per_seed"], RESOLVE[stat], len(seeds))
    elif out["basis"] is None:
        out["mean"] = p["mean"] if p["mean"] is not None else float(np.mean(d))
    if len(seeds) >= 2:
        c = mean_ci(d)
        out["t_over_seeds"] = {"mean": c["mean"], "ci_low": c["ci_low"],
                               "ci_high": c["ci_high"], "spread": c["std"]}
    return out


def verdict_of(lo: float, hi: float, size: float) -> str:
    """``reduces`` / ``raises`` when the 95 % interval excludes zero; ``no effect of SIZE``
    when it lies inside +-``size`` (an effect that large is excluded); else ``unresolved``."""
    if hi < 0:
        return "reduces"
    if lo > 0:
        return "raises"
    return "no effect of that size" if -size < lo and hi < size else "unresolved"


def _runs_needed(among: dict, half_width: float) -> int | None:
    """Runs per setting (the baseline with as many) for a 95 % half-width of ``half_width``
    at the among-runs noise seen: n = 2 (t s / h)^2, t at the pooled dof so far."""
    se, n, nb = among.get("se"), among.get("n"), among.get("n_baseline")
    if not se or not n or not nb:
        return None
    s = se / math.sqrt(1.0 / n + 1.0 / nb)  # one run's noise
    return max(n, math.ceil(2.0 * (t975(among["dof"]) * s / half_width) ** 2))


def _against(settings: list[dict], xk: str, yk: str) -> dict:
    """Every run's ``yk`` against its ``xk`` over all settings (one point a run): r, p (t test
    on n - 2 dof), slope and its SE; also without each setting in turn (``without``:
    {setting index: r, p, n}), so a link that one setting carries shows. Under level control
    V / U differs by setting (the controller answers the setting), so a setting's effect
    and the pull speed's are read apart here."""
    out = rows_regression([r for s in settings for r in s["per_seed"]], xk, yk)
    out["without"] = {s["index"]: {k: v for k, v in rows_regression(
        [r for t in settings if t is not s for r in t["per_seed"]], xk, yk).items()
        if k in ("n", "r", "p")} for s in settings}
    return out


def shared_trajectory(settings: list[dict], block_s: float = BLOCK_S) -> dict | None:
    """Whether the runs share a trajectory over the window, and the runs' mean tilt with it
    (:func:`plaiting.analysis.shared_trajectory.over_runs` of every run's tilt series)."""
    from plaiting.analysis.shared_trajectory import over_runs

    return over_runs([(r["tilt_series"]["t_s"], r["tilt_series"]["deg"])
                      for s in settings for r in s["per_seed"]], block_s)


def variant_effects(ledger: Path, *, from_s: float | None = None, to_s: float | None = None,
                    estimator: str = "mass", baseline: int = 0,
                    include_stale: bool = False) -> dict:
    """Per setting, per seed and paired against the baseline (module docstring), as a dict."""
    from plaiting.report.sweep_sources import complete_entries, runs_from_ledger

    ledger = Path(ledger)
    if not ledger.is_dir():
        raise VariantError(f"ledger: {ledger} is not a folder; give a sweep's ledger folder "
                           "(results/<sweep>/)")
    if estimator not in ESTIMATORS:
        raise VariantError(f"--estimator: {estimator!r} is not one of {', '.join(ESTIMATORS)}")
    runs, keys, info, notes = runs_from_ledger(ledger, THRESHOLD_DEG, include_stale, from_s)
    if not runs:
        raise VariantError(f"ledger: {ledger} names no runs (no sweep.json and no entries); "
                           "run the sweep first")
    done = complete_entries(runs, ledger)
    points: list[tuple] = []
    by_point: dict[tuple, dict] = {}

    def point(r: dict) -> dict:
        key = tuple(r["params"].get(k) for k in keys)
        if key not in by_point:
            points.append(key)
            by_point[key] = {"params": dict(r["params"]), "runs": {}, "planned": 0}
        return by_point[key]

    for r in runs:
        point(r)["planned"] += 1
    for r, e in done:
        point(r)["runs"][r["seed"]] = run_stats(e, estimator, from_s, to_s)
    if not 0 <= baseline < len(points):
        raise VariantError(f"--baseline: {baseline} is not a setting of this sweep; give 0 to "
                           f"{len(points) - 1} (the plan's order)")
    base = by_point[points[baseline]]
    among = {st: among_runs([(i, seed, r[st]) for i, k in enumerate(points)
                             for seed, r in by_point[k]["runs"].items()], baseline)
             for st in STATS}
    settings = []
    for i, key in enumerate(points):
        p = by_point[key]
        row = {"index": i,
               "label": setting_label(p["params"], base["params"], info.get("settings")),
               "params": p["params"],
               "planned": p["planned"], "done": len(p["runs"]),
               "per_seed": [p["runs"][s] for s in sorted(p["runs"])],
               "over_seeds": {st: mean_ci([r[st] for r in p["runs"].values()])
                              for st in (*STATS, "v_over_u", "bend_inner_share")}}
        if i != baseline:
            row["against_baseline"] = {
                st: paired(p["runs"], base["runs"], st, among[st]["effects"].get(i))
                for st in STATS}
        settings.append(row)
    budget = {st: among_runs([(i, seed, r[st]) for i, k in enumerate(points)
                              for seed, r in by_point[k]["runs"].items()], baseline)
              for st in BUDGET_STATS}
    against_v = {st: _against(settings, "v_over_u", st) for st in ("mean_deg", "abs_mean_deg",
                                                                 "frac_beyond")}
    # the same effects at equal V / U: setting + seed + one line in V / U over all runs
    at_v = {}
    for st in ("mean_deg", "abs_mean_deg", "frac_beyond"):
        a = among_runs([(i, seed, r[st], r["v_over_u"]) for i, k in enumerate(points)
                        for seed, r in by_point[k]["runs"].items()], baseline, covariate=True)
        at_v[st] = {"effects": a["effects"], "per_unit_v_over_u": a["covariate"],
                    "dof": a["dof"]}
    walls = [float(e["wall_s"]) for _, e in done if isinstance(e.get("wall_s"), (int, float))]
    left = sum(r["status"] not in ("complete", "stopped") for r in runs)
    med = float(np.median(walls)) if walls else None
    return {"ledger": str(ledger), "estimator": estimator, "from_s": from_s, "to_s": to_s,
            "baseline": baseline, "settings": settings, "notes": notes,
            "shared_trajectory": shared_trajectory(settings), "among_min_dof": AMONG_MIN_DOF,
            "against_v_over_u": against_v, "at_equal_v_over_u": at_v,
            "budget": {st: {"effects": budget[st]["effects"], "dof": budget[st]["dof"],
                            "n_runs": sum(r[st] is not None for s in settings
                                          for r in s["per_seed"]),
                            "by_setting": {s["index"]: mean_ci([r[st] for r in s["per_seed"]
                                                                if r[st] is not None])
                                           for s in settings}}
                       for st in BUDGET_STATS},
            "among_runs_noise": {st: {k: among[st][k] for k in (
                "s2", "dof", "seed_f", "seed_p", "by_setting", "equal_noise_chi2",
                "equal_noise_p")} for st in STATS},
            "progress": {"planned": len(runs), "done": len(runs) - left, "left": left,
                         "median_wall_s_per_run": med,
                         "wall_h_left": med * left / 3600.0 if med is not None else None}}


def add_effect_args(ap) -> None:
    """The arguments of :func:`variant_effects` on a command line: the ledger, ``--from``,
    ``--to``, ``--estimator``, ``--baseline``, ``--include-stale``."""
    ap.add_argument("ledger", help="a sweep's ledger folder (results/<sweep>/)")
    ap.add_argument("--from", dest="from_s", type=float, default=None,
                    help="window start (s): after a fork's parent's frames")
    ap.add_argument("--to", dest="to_s", type=float, default=None, help="window end (s)")
    ap.add_argument("--estimator", default="mass", choices=list(ESTIMATORS),
                    help="tilt estimator (default mass: the least noisy line)")
    ap.add_argument("--baseline", type=int, default=0,
                    help="which setting is the baseline, in the plan's order (default 0)")
    ap.add_argument("--include-stale", action="store_true",
                    help="count entries made by code with another trajectory fingerprint")


def effects_of_args(a) -> dict:
    """:func:`variant_effects` of :func:`add_effect_args`' parsed arguments (VariantError
    for a bad one)."""
    return variant_effects(Path(a.ledger), from_s=a.from_s, to_s=a.to_s,
                           estimator=a.estimator, baseline=a.baseline,
                           include_stale=a.include_stale)


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.variant_effects",
                description=__doc__.split("\n\n")[0])
    add_effect_args(ap)
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    from plaiting.report.variant_tables import markdown

    return print_report(lambda: effects_of_args(a), markdown, a.json, (VariantError,))


if __name__ == "__main__":
    sys.exit(main())
