"""Where the outlet bed's tow comes from and goes, by half, over runs: the bed budget.

    python -m plaiting.report.bed_budget RUN.h5[@T0:T1] [RUN2.h5 ...] [--ledger DIR]
        [--from S] [--to S] [--section M] [--surface line|columns] [--json]

Per run (:mod:`plaiting.analysis.bed_budget` over the window's frames, or a ledger entry's
recorded budget): the inner half's share of what the bend delivers (the rise through the
section) and of what the nip lifts, beside the share a rigidly turning plug would deliver;
the tow crossing the mid-line inside the bed (inner to outer, m/s); the total lift against
the tow the puller took over the same window (an independent count: they agree when the
bed's zones are right); the mass-surface tilt; and the crossing's frame-by-frame link to
the tilt. Over the runs: each figure's mean and spread, the link pooled on Fisher's z, the
runs' tilt against their crossing, and the budget across the duct in six bins.

Runs forked from one state share part of their course over a window (docs/states.md), so
the t interval over runs is "as if independent" and leans narrow; each run's block SE is
beside it. Run files are read, never written.
"""

from __future__ import annotations

import json
import math
import sys

import numpy as np

from plaiting.analysis.bed_budget import TERMS, run_file_series
from plaiting.analysis.bed_budget_stats import summarise
from plaiting.analysis.tilt_companions import pooled_correlation
from plaiting.analysis.tilt_stats import block_mean_se, mean_ci, rows_regression
from plaiting.cli_help import Parser
from plaiting.jsonsafe import json_safe
from plaiting.report.run_windows import add_window_args, run_windows
from plaiting.report.tilt_answer_text import num as _f
from plaiting.scenario_stored import stored_tables

SUMMARY = ("rise_inner_share", "lift_inner_share", "transfer_m_per_s", "crossing_fraction",
           "lift_m_per_s", "pulled_m_per_s", "tilt_deg")


def _pulled_rate(f, lo: float, hi: float) -> float | None:
    """Tow the puller took per second over [lo, hi] (its logged ``pulled_m``), m/s."""
    t, p = f["series/time_s"][:], f["series/pulled_m"][:]
    n = min(len(t), len(p))
    m = (t[:n] >= lo) & (t[:n] <= hi)
    if m.sum() < 2:
        return None
    tt, pp = t[:n][m], p[:n][m]
    return float((pp[-1] - pp[0]) / (tt[-1] - tt[0]))


def run_budget(path: str, t_from: float | None = None, t_to: float | None = None,
               section_m: float = 0.0, surface: str = "line") -> dict:
    """The budget of one run file over its frames in [t_from, t_to] (default: from the
    fill's end to the last frame) with its summary figures (:data:`SUMMARY`) and the run's
    name, seed and emitter settings; ``from_s``/``to_s`` are the first and last frame used.
    InputError when the window holds fewer than two frames."""
    from dem.io.reader import open_run
    from plaiting.analysis.process import fill_end_s

    with open_run(path) as f:
        t = f["frames/time_s"][:]
        fill = fill_end_s(f, f["tow/pulled_time_s"][:])
        lo, hi = _frames_window(t, t_from, t_to, fill)
        ser = run_file_series(f, section_m, lo, hi, surface)
        pulled = _pulled_rate(f, lo, hi)
        seed = int(f.attrs["seed"]) if "seed" in f.attrs else None
        em = stored_tables(f.attrs).get("emitter", {})
    return _figures(str(path), seed, em, summarise(ser), lo, hi, pulled)


def _frames_window(t: np.ndarray, t_from, t_to, fill) -> tuple[float, float]:
    """The first and last frame time in the window (default: the fill's end to the end);
    InputError when it holds fewer than two frames."""
    from plaiting.errors import InputError

    lo = t_from if t_from is not None else (fill if fill is not None else float(t[0]))
    hi = t_to if t_to is not None else float(t[-1])
    inside = t[(t >= lo - 1e-9) & (t <= hi + 1e-9)]
    if len(inside) < 2:
        raise InputError(f"the window {lo:g}-{hi:g} s holds {len(inside)} frame(s)",
                         "--from/--to", f"give a window within the run's frames, "
                         f"{t[0]:g}-{t[-1]:g} s")
    return float(inside[0]), float(inside[-1])


def entry_budget(entry: dict, t_from: float | None = None, t_to: float | None = None
                 ) -> dict | None:
    """The budget of a ledger entry (its ``series.bed_budget``, which entries carry from
    this version on; None for an entry without it) over its intervals ending in
    (t_from, t_to]; the tow pulled from the entry's per-frame nip speed."""
    ser = (entry.get("series") or {}).get("bed_budget")
    if not ser or not ser.get("t_s"):
        return None
    t = np.asarray(ser["t_s"], float)
    lo = t_from if t_from is not None else float(t[0]) - 1.0
    hi = t_to if t_to is not None else float(t[-1])
    b = summarise(ser, lo + 1e-6, hi)  # intervals ending after lo: frames from lo on
    fr = (entry.get("series") or {}).get("frames") or {}
    tf = np.asarray(fr.get("t_s") or [], float)
    nip = np.asarray([np.nan if v is None else v for v in fr.get("nip_speed_m_per_s") or []],
                     float)
    m = (tf > lo + 1e-6) & (tf <= hi + 1e-9)
    pulled = float(np.nanmean(nip[m[:len(nip)]])) if len(nip) and m[:len(nip)].any() \
        else None
    em = {k.split(".", 1)[1]: v for k, v in (entry.get("params") or {}).items()
          if k.startswith("emitter.")}
    t_used = b["t_s"]
    return _figures(entry.get("name", "?"), entry.get("seed"), em, b,
                    float(t_used[0]) - float(np.median(np.diff(t))) if len(t_used) else lo,
                    float(t_used[-1]) if len(t_used) else hi, pulled)


def ledger_budgets(ledger: str, t_from: float | None, t_to: float | None
                   ) -> tuple[list[dict], int]:
    """(budgets of the ledger's complete entries that carry one, how many complete entries
    do not); InputError when ``ledger`` is not a folder."""
    from pathlib import Path

    from plaiting.errors import InputError
    from plaiting.sweep.ledger import read_ledger

    if not Path(ledger).is_dir():
        raise InputError(f"{ledger} is not a folder", "--ledger",
                         "give a sweep's results ledger (results/<sweep>/)")
    _, entries, _ = read_ledger(Path(ledger))
    got, without = [], 0
    for e in entries.values():
        if e.get("status") != "complete":
            continue
        b = entry_budget(e, t_from, t_to)
        if b is None:
            without += 1
        else:
            got.append(b)
    return got, without


def _figures(run: str, seed, emitter: dict, b: dict, lo: float, hi: float,
             pulled: float | None) -> dict:
    m = b["mean"]
    lift = [m[k]["mean"] for k in ("lift_inner", "lift_outer")]
    tilt = block_mean_se(b["t_s"], b["tilt_deg"])
    out = {"run": run, "seed": seed, "from_s": float(lo), "to_s": float(hi),
           "emitter": {k: emitter.get(k) for k in ("period_s", "inner_dwell_fraction",
                                                    "modulation_amplitude_m")},
           "budget": b, "rise_inner_share": b["rise_inner_share"]["share"],
           "lift_inner_share": b["lift_inner_share"]["share"],
           "transfer_m_per_s": m["transfer"]["mean"],
           "lift_m_per_s": None if None in lift else float(sum(lift)),
           "pulled_m_per_s": pulled,
           "tilt_deg": float(np.mean(tilt["block_means"])) if tilt["block_means"] else None}
    out["crossing_fraction"] = crossing_fraction(out)
    return out


def over_runs(budgets: list[dict]) -> dict:
    """Each summary figure over the runs (:func:`~plaiting.analysis.tilt_stats.mean_ci`: as
    if independent), its min and max, and the transfer-tilt link pooled on Fisher's z."""
    out = {}
    for k in SUMMARY:
        v = [b[k] for b in budgets if b.get(k) is not None]
        out[k] = {**mean_ci(v), "min": min(v) if v else None, "max": max(v) if v else None}
    for k in ("transfer_vs_tilt", "rise_difference_vs_tilt", "lift_difference_vs_tilt",
              "rise_difference_vs_tilt_rate", "lift_difference_vs_tilt_rate"):
        out[k] = pooled_correlation([b["budget"][k] for b in budgets])
    sl = [(b["budget"]["transfer_vs_tilt"]["slope"], b["budget"]["transfer_vs_tilt"]
           ["slope_se"]) for b in budgets if b["budget"]["transfer_vs_tilt"]["slope_se"]]
    if sl:
        w = np.array([1.0 / s ** 2 for _, s in sl])
        k = float(np.sum(w * np.array([x for x, _ in sl])) / np.sum(w))
        out["transfer_slope"] = {"mean": k, "se": float(1.0 / math.sqrt(np.sum(w))),
                                 "runs": len(sl)}
    out["rigid_share"] = budgets[0]["budget"]["rigid_share"] if budgets else None
    out["tilt_vs_crossing_over_runs"] = across_runs(budgets)
    out["against_pull_rate"] = {k: rows_regression(budgets, "pulled_m_per_s", k)
                                for k in ("rise_inner_share", "lift_inner_share",
                                          "crossing_fraction", "tilt_deg")}
    out["profile"] = profile_over_runs(budgets)
    return out


def profile_over_runs(budgets: list[dict]) -> dict | None:
    """The budget across the duct over the runs that have one on the same bins: per bin
    the mean over runs of the rise and lift shares and per edge of the lateral flux, with
    their sd among runs; the rigid plug's shares beside."""
    ps = [b["budget"].get("profile") for b in budgets]
    ps = [p for p in ps if p and p.get("rise_share") and p.get("lift_share")]
    if not ps:
        return None
    ps = [p for p in ps if np.allclose(p["edges_m"], ps[0]["edges_m"])]
    out = {"runs": len(ps), "edges_m": ps[0]["edges_m"], "rigid_share": ps[0]["rigid_share"],
           "edge_x_m": ps[0]["edge_x_m"]}
    for k in ("rise_share", "lift_share", "lateral_flux_m_per_s"):
        v = np.array([p[k] for p in ps], float)
        out[k] = v.mean(axis=0).tolist()
        out[k + "_sd"] = v.std(axis=0, ddof=1).tolist() if len(ps) > 1 else None
    return out


def crossing_fraction(b: dict) -> float | None:
    """A run's crossing (inner to outer) as a fraction of its total lift."""
    tr, lift = b.get("transfer_m_per_s"), b.get("lift_m_per_s")
    return tr / lift if tr is not None and lift else None


def across_runs(budgets: list[dict]) -> dict:
    """Do the runs that carry more of their tow inward across the mid-line stand higher on
    the inner side? The run means' tilt against their crossing fraction
    (:func:`crossing_fraction`): Pearson r with its t test on n - 2 dof, and the slope
    (degrees per unit fraction). Each run is one point: this is the drive's link (a run's
    settled crossing and its tilt), where the frame-by-frame link is the bed's response
    (``transfer_vs_tilt``). Forks of one state share part of their course, so the runs are
    not fully independent and p leans small."""
    r = rows_regression(budgets, "crossing_fraction", "tilt_deg")
    return {"n": r["n"], "r": r["r"], "p": r["p"], "slope_deg": r["slope"],
            "slope_se_deg": r["slope_se"]}


def _share(b: dict, bb: dict, k: str) -> str:
    return f"{_f(b[k], '{:.3f}')} ± {_f(bb[k]['se'], '{:.3f}')}"


def markdown(budgets: list[dict]) -> str:
    """The per-run table and the lines over runs."""
    lines = ["| run | seed | window | rise: inner share | lift: inner share | transfer in→out "
             "(m/s) | lift / pulled (m/s) | mass tilt | r(transfer, tilt) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for b in budgets:
        bb, tv = b["budget"], b["budget"]["transfer_vs_tilt"]
        tr = bb["mean"]["transfer"]
        lines.append(
            f"| {b['run']} | {b['seed']} | {b['from_s']:g}–{b['to_s']:g} s | "
            f"{_share(b, bb, 'rise_inner_share')} | {_share(b, bb, 'lift_inner_share')} | "
            f"{_f(tr['mean'], '{:+.4f}')} ± {_f(tr['se'], '{:.4f}')} | "
            f"{_f(b['lift_m_per_s'], '{:.3f}')} / {_f(b['pulled_m_per_s'], '{:.3f}')} | "
            f"{_f(b['tilt_deg'], '{:+.2f}')}° | {_f(tv['r'], '{:+.2f}')} "
            f"({_f(tv['ci_low'], '{:+.2f}')} to {_f(tv['ci_high'], '{:+.2f}')}) |")
    o = over_runs(budgets)
    lines += ["", f"Over {len(budgets)} runs (mean, 95 % over runs as if independent; "
              "min to max):"]
    for k, name, fmt in (("rise_inner_share", "the bend's delivery, inner half's share",
                          "{:.3f}"),
                         ("lift_inner_share", "the nip's lift, inner half's share", "{:.3f}"),
                         ("transfer_m_per_s", "crossing the mid-line, inner to outer (m/s)",
                          "{:+.4f}"),
                         ("tilt_deg", "mass tilt (°)", "{:+.2f}")):
        s = o[k]
        lines.append(f"- {name}: {_f(s.get('mean'), fmt)} ({_f(s.get('ci_low'), fmt)} to "
                     f"{_f(s.get('ci_high'), fmt)}; {_f(s['min'], fmt)} to "
                     f"{_f(s['max'], fmt)})")
    if o["rigid_share"] is not None:
        lines.append(f"- a plug turning rigidly about the bend's centre would deliver an "
                     f"inner share of {o['rigid_share']:.3f}; a uniform one 0.500")
    for k, name in (("transfer_vs_tilt", "the crossing"),
                    ("rise_difference_vs_tilt", "the bend's delivery, inner less outer"),
                    ("lift_difference_vs_tilt", "the nip's lift, inner less outer"),
                    ("rise_difference_vs_tilt_rate", "the bend's delivery, inner less outer"),
                    ("lift_difference_vs_tilt_rate", "the nip's lift, inner less outer")):
        c = o.get(k) or {"r": None}
        what = "the tilt's rate of change" if k.endswith("_rate") else "the tilt"
        if c["r"] is not None:
            lines.append(f"- {what} against {name}, frame by frame, pooled: r {c['r']:+.2f} "
                         f"({_f(c['ci_low'])} to {_f(c['ci_high'])}, {c['runs']} runs, N_eff "
                         f"{c['n_eff']:.0f}, runs disagree p "
                         f"{_f(c['p_heterogeneity'], '{:.2g}')})")
        if k == "transfer_vs_tilt" and "transfer_slope" in o:
            s = o["transfer_slope"]
            lines.append(f"- the crossing's slope on the tilt: {s['mean'] * 1000:+.2f} ± "
                         f"{s['se'] * 1000:.2f} mm/s of tow per degree (inverse-variance "
                         f"over {s['runs']} runs)")
    ar = o["tilt_vs_crossing_over_runs"]
    if ar["r"] is not None:
        lines.append(f"- over runs, the run's mean tilt against its crossing as a fraction of "
                     f"its lift: r {ar['r']:+.2f} (p {ar['p']:.2g}, {ar['n']} runs), "
                     f"{ar['slope_deg'] / 100:+.2f} ± {ar['slope_se_deg'] / 100:.2f}° per "
                     "point of the flux crossing inner to outer")
    pr = o["against_pull_rate"]
    parts = [f"{name} r {pr[k]['r']:+.2f} (p {pr[k]['p']:.2g})" for k, name in (
        ("tilt_deg", "mass tilt"), ("lift_inner_share", "lift's inner share"),
        ("crossing_fraction", "crossing per unit lift"),
        ("rise_inner_share", "delivery's inner share")) if pr[k]["r"] is not None]
    if parts:
        lines.append(f"- over runs, against the tow each pulled per second "
                     f"({pr['tilt_deg']['n']} runs): " + "; ".join(parts))
    lines += profile_lines(o["profile"])
    return "\n".join(lines)


def profile_lines(pr: dict | None) -> list[str]:
    """The budget across the duct over runs (:func:`profile_over_runs`) as a table."""
    if pr is None:
        return []
    e = np.asarray(pr["edges_m"])
    sd = {k: pr.get(k + "_sd") or [None] * len(pr[k]) for k in
          ("rise_share", "lift_share", "lateral_flux_m_per_s")}
    lines = ["", f"Across the duct ({pr['runs']} runs; mean over runs ± sd among them; x "
             "from the inner wall; the lateral flux at each bin's outer edge, inner to "
             "outer):", "",
             "| bin (cm from the inner wall) | rise share | lift share | rigid plug | "
             "lateral flux at its outer edge (m/s) |", "|---|---|---|---|---|"]
    for j in range(len(e) - 1):
        fl = (f"{_f(pr['lateral_flux_m_per_s'][j], '{:+.4f}')} ± "
              f"{_f(sd['lateral_flux_m_per_s'][j], '{:.4f}')}"
              if j < len(e) - 2 else "0 (the wall)")
        lines.append(
            f"| {100 * (e[j] - e[0]):.1f}–{100 * (e[j + 1] - e[0]):.1f} | "
            f"{_f(pr['rise_share'][j], '{:.3f}')} ± {_f(sd['rise_share'][j], '{:.3f}')} | "
            f"{_f(pr['lift_share'][j], '{:.3f}')} ± {_f(sd['lift_share'][j], '{:.3f}')} | "
            f"{pr['rigid_share'][j]:.3f} | {fl} |")
    return lines + [""]


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.bed_budget",
                description=__doc__.split("\n\n")[0])
    add_window_args(ap, "also every entry of this results ledger that carries the budget")
    ap.add_argument("--section", type=float, default=0.0,
                    help="the bed's bottom, m above the bend's end (default 0)")
    ap.add_argument("--surface", default="line", choices=("line", "columns"),
                    help="the bed's top: the mass surface's fitted line (default) or its own "
                    "column heights")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    from dem.io.reader import RunFileError
    from plaiting.errors import InputError

    if a.section < 0:
        print("error: --section: must be 0 or more (m above the bend's end)", file=sys.stderr)
        return 2
    if a.ledger and (a.section != 0 or a.surface != "line"):
        print("error: --section/--surface: a ledger entry holds the budget at the bend's end "
              "under the fitted line only; give run files for another", file=sys.stderr)
        return 2
    budgets = []
    try:
        for path, t0, t1 in run_windows(a):
            budgets.append(run_budget(path, t0, t1, a.section, a.surface))
    except InputError as exc:
        print(exc.line(), file=sys.stderr)
        return 2
    except RunFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    notes = []
    if a.ledger:
        try:
            got, without = ledger_budgets(a.ledger, a.t_from, a.t_to)
        except InputError as exc:
            print(exc.line(), file=sys.stderr)
            return 2
        budgets += got
        if without:
            notes.append(f"{without} ledger entries carry no budget (made before it was "
                         "recorded): give their run files")
    if not budgets:
        print("error: runs: nothing to report (no run file given and no ledger entry with "
              f"a budget{'; ' + notes[0] if notes else ''})", file=sys.stderr)
        return 2
    if a.json:
        shown = [{**b, "budget": {k: v for k, v in b["budget"].items()
                                  if not isinstance(v, np.ndarray)}} for b in budgets]
        print(json.dumps(json_safe({"runs": shown, "over_runs": over_runs(budgets),
                                    "terms": list(TERMS), "notes": notes}), indent=1))
    else:
        print("\n".join([markdown(budgets), *notes]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
