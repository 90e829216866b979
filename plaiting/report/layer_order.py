"""Layer order and dislocations over a sweep's ledger: do layers leave in the order laid?

Each complete ledger entry carries its run's ``layer_order`` analysis (laid against pulled
order, the bed's spatial order, the lift depth, the out-of-sequence lengths; see
:mod:`plaiting.analysis.bed_order`). This report sets the runs side by side, from the entries
alone:

- per run: the bed's plug order (Kendall tau over the whole run and over the window from
  ``--from``), the inlet column's, the share of the segments pulled off a measured bed that
  leave in sequence (and how many there were), the lift depth (mean, p95, max), the p99 of
  the out-of-sequence length and its peaks, the share of out-of-sequence lengths near
  a multiple of the plaiting layer's length U t_p / 2 beside the share a log-uniform spread
  of lengths would put there, and the fold (scrumple) length of the run's own laying where
  its entry has the scrumple analysis;
- over runs: each figure's mean, sd and range;
- the spectrum of the out-of-sequence lengths over runs, its modes and a held-out test of a
  second mode (:mod:`plaiting.analysis.length_spectrum`);
- by setting: the share in sequence, the window's bed order and the fold length, each
  setting against the baseline among runs (setting + seed,
  :func:`plaiting.analysis.shared_trajectory.among_runs`, 95 % t intervals on the residual
  dof; a figure no run has gets no table);
- the quantum test, over the runs whose out-of-sequence lengths reach the band about the
  plaiting layer (0.75 of it; a run whose longest length falls short has nothing to say):
  the share near the layer less the log-uniform share, its mean over those runs with a
  95 % t interval. Layers that come out in whole plaiting layers would put more lengths
  there than a spread without a scale does: "excess" where the interval lies above zero,
  "fewer" below, "unresolved" across it, and "not testable" where no run reaches the band
  (the longest out-of-sequence length of each run is given). The log-uniform reference
  leans toward "fewer" for lengths that fall off steeply, so "fewer" is no proof of
  absence; a fork's layer is its own setting's, while the tow it pulls may have been laid
  before the fork under another.

The share in sequence, the lift depth and the out-of-sequence lengths are each run's whole
figures (all its pulled tow) or, with ``--own-tow``, those over the pulled tow laid after
the run's start (``own_tow``: a fork's own laying; None for an entry without it); only the
bed order's window follows ``--from``.

    python -m plaiting.report.layer_order LEDGER [--from T] [--baseline N] [--own-tow]
        [--include-stale] [--json]

Errors (a folder that is not a ledger, a baseline it lacks) are one line, exit 2.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from plaiting.analysis.length_spectrum import spectrum
from plaiting.analysis.shared_trajectory import among_runs
from plaiting.analysis.tilt_stats import mean_ci
from plaiting.cli_help import Parser, print_report

#: the per-run figures summarised over runs, in the order printed
FIGURES = ("bed_tau_run", "bed_tau_window", "inlet_tau", "in_sequence", "lift_mean_m",
           "lift_p95_m", "lift_max_m", "oos_p99_m", "near_layer", "near_layer_log_uniform",
           "fold_m")
#: the figures fitted by setting against the baseline (a table only where some run has one)
BY_SETTING = ("in_sequence", "bed_tau_window", "fold_m")


class LayerOrderError(ValueError):
    """A bad input (one line)."""


def _get(d: dict | None, *keys):
    for k in keys:
        d = d.get(k) if isinstance(d, dict) else None
    return d


def run_figures(entry: dict, from_s: float | None = None, own: bool = False) -> dict:
    """One ledger entry's layer-order figures (None where its analysis lacks one); lengths
    in m, shares as fractions; ``hist``: its out-of-sequence histogram (edges (k + 1,),
    counts (k,), segments measured) for the spectrum. ``own``: the pulled tow's figures
    (share in sequence, lift depth, out-of-sequence lengths) over the tow laid after the
    run's start only (``own_tow``; None where the entry has none)."""
    lo = _get(entry, "metrics", "layer_order") or {}
    bo = lo.get("bed_order") or {}
    pulled = (lo.get("own_tow") or {}) if own else lo
    t = np.asarray(bo.get("series_t") or [], float)
    tau = np.asarray([np.nan if v is None else v for v in bo.get("bed_tau_series") or []],
                     float)
    win = None
    if len(t) and len(t) == len(tau):
        m = np.isfinite(tau) & (t >= (from_s if from_s is not None else -np.inf) - 1e-9)
        win = float(tau[m].mean()) if m.any() else None
    oos = pulled.get("out_of_sequence_m") or {}
    lift = pulled.get("lift_depth_m") or {}
    quantum = _get(oos, "quanta", "plaiting_layer") or {}
    edges, counts = oos.get("edges_m") or [], oos.get("counts") or []
    filled = [edges[i + 1] for i, c in enumerate(counts) if c and i + 1 < len(edges)]
    return {"bed_tau_run": lo.get("bed_kendall_tau"), "bed_tau_window": win,
            "inlet_tau": lo.get("inlet_kendall_tau"),
            "in_sequence": oos.get("fraction_in_sequence"), "n_measured": oos.get("n"),
            "lift_mean_m": lift.get("mean"), "lift_p95_m": lift.get("p95"),
            "lift_max_m": lift.get("max"), "oos_p99_m": _get(oos, "quantiles_m", "p99"),
            "oos_peaks_m": oos.get("peaks_m") or [],
            "layer_m": quantum.get("quantum_m") or lo.get("plaiting_layer_length_m"),
            "fold_m": lo.get("scrumple_length_m"),
            "near_layer": quantum.get("share_near"),
            "near_layer_log_uniform": quantum.get("share_log_uniform"),
            "longest_m": max(filled) if filled else None,  # the last filled bin's upper edge
            "hist": (np.asarray(edges, float), np.asarray(counts, float),
                     int(oos.get("n") or 0))}


def layer_order_report(ledger: Path, *, from_s: float | None = None, baseline: int = 0,
                       include_stale: bool = False, own: bool = False) -> dict:
    """Per run, over runs, the length spectrum, by setting and the quantum test (module
    docstring), as a dict; ``own``: the pulled tow's figures over each run's own tow."""
    from plaiting.report.sweep_sources import complete_entries, runs_from_ledger
    from plaiting.report.variant_effects import setting_label

    ledger = Path(ledger)
    if not ledger.is_dir():
        raise LayerOrderError(f"ledger: {ledger} is not a folder; give a sweep's ledger "
                              "folder (results/<sweep>/)")
    runs, keys, info, _ = runs_from_ledger(ledger, 5.0, include_stale)
    done = complete_entries(runs, ledger)
    if not done:
        raise LayerOrderError(f"ledger: {ledger} holds no complete runs; run the sweep first")
    points: list[tuple] = []
    for r in runs:
        key = tuple(r["params"].get(k) for k in keys)
        if key not in points:
            points.append(key)
    if not 0 <= baseline < len(points):
        raise LayerOrderError(f"--baseline: {baseline} is not a setting of this sweep; give 0 "
                              f"to {len(points) - 1} (the plan's order)")
    base = dict(zip(keys, points[baseline], strict=True))
    rows = []
    for r, e in done:
        i = points.index(tuple(r["params"].get(k) for k in keys))
        rows.append({"run": r["name"], "seed": r["seed"], "setting": i,
                     "label": setting_label(r["params"], base, info.get("settings")),
                     **run_figures(e, from_s, own)})
    spec = spectrum([x.pop("hist") for x in rows])  # arrays: summarised here, not kept
    over = {f: {**mean_ci([x[f] for x in rows]), **_range([x[f] for x in rows])}
            for f in FIGURES}
    excess, verdict, testable = quantum_test(rows)
    labels = {x["setting"]: x["label"] for x in rows}
    by_setting = {}
    for f in BY_SETTING:
        fit = among_runs([(x["setting"], x["seed"], x[f]) for x in rows], baseline)
        by_setting[f] = {
            "dof": fit["dof"],
            "settings": [{"index": i, "label": labels[i],
                          **mean_ci([x[f] for x in rows if x["setting"] == i]),
                          "against_baseline": fit["effects"].get(i) if i != baseline else None}
                         for i in sorted(labels)]}
    return {"ledger": str(ledger), "from_s": from_s, "own_tow": own, "runs": rows,
            "n_runs": len(rows),
            "n_planned": len(runs), "n_measured": int(sum(x["n_measured"] or 0 for x in rows)),
            "over_runs": over,
            "quantum": {"excess": excess, "verdict": verdict, "runs_testable": testable,
                        "longest_m": _range([x["longest_m"] for x in rows])["max"]},
            "by_setting": by_setting, "spectrum": spec}


def quantum_test(rows: list[dict]) -> tuple[dict, str, int]:
    """(excess over runs, verdict, runs tested): the share of out-of-sequence lengths near
    the plaiting layer less the log-uniform share, over the runs whose longest length reaches
    the band's lower edge (0.75 of the layer; see the module docstring)."""
    use = [x for x in rows if x["near_layer"] is not None
           and x["near_layer_log_uniform"] is not None and x["layer_m"]
           and x["longest_m"] is not None and x["longest_m"] >= 0.75 * x["layer_m"]]
    excess = mean_ci([x["near_layer"] - x["near_layer_log_uniform"] for x in use])
    if not use:
        return excess, "not testable", 0
    if excess["ci_low"] is None:
        return excess, "unresolved", len(use)
    verdict = ("excess" if excess["ci_low"] > 0 else "fewer" if excess["ci_high"] < 0
               else "unresolved")
    return excess, verdict, len(use)


def _range(values) -> dict:
    v = np.asarray([np.nan if x is None else x for x in values], float)
    v = v[np.isfinite(v)]
    return {"min": float(v.min()) if v.size else None, "max": float(v.max()) if v.size else None}


def _f(x, fmt: str, scale: float = 1) -> str:
    """``x * scale`` formatted, "n/a" for None."""
    return "n/a" if x is None else fmt.format(scale * x)


def _ci(d: dict | None, fmt: str) -> str:
    if not d or d.get("mean") is None:
        return "n/a"
    if d.get("ci_low") is None:
        return fmt.format(d["mean"])
    return f"{fmt.format(d['mean'])} ({fmt.format(d['ci_low'])} to {fmt.format(d['ci_high'])})"


# how each figure is printed: (label, scale, format)
SHOWN = {"bed_tau_run": ("bed order tau, whole run", 1, "{:.2f}"),
         "bed_tau_window": ("bed order tau, window", 1, "{:.2f}"),
         "inlet_tau": ("inlet column tau", 1, "{:.2f}"),
         "in_sequence": ("pulled in sequence (%)", 100, "{:.1f}"),
         "lift_mean_m": ("lift depth, mean (cm)", 100, "{:.2f}"),
         "lift_p95_m": ("lift depth, p95 (cm)", 100, "{:.2f}"),
         "lift_max_m": ("lift depth, max (cm)", 100, "{:.1f}"),
         "oos_p99_m": ("out-of-sequence length, p99 (cm)", 100, "{:.0f}"),
         "near_layer": ("out-of-sequence lengths near k U t_p / 2 (%)", 100, "{:.1f}"),
         "near_layer_log_uniform": ("the same for a log-uniform spread (%)", 100, "{:.1f}"),
         "fold_m": ("fold (scrumple) length of the run's laying (cm)", 100, "{:.1f}")}


def headline(res: dict) -> str:
    """The report's first line: runs, window, segments measured."""
    win = "" if res["from_s"] is None else f", window t >= {res['from_s']:g} s"
    tow = ("the pulled tow laid after each run's start (own tow)" if res.get("own_tow")
           else "each whole run's pulled tow")
    return (f"Layer order over {res['n_runs']} of {res['n_planned']} planned runs "
            f"({res['ledger']}{win} for the bed order's window; the rest over {tow}); "
            f"{res['n_measured']} segments pulled off a measured bed.")


def quantum_line(res: dict) -> str:
    """The quantum test in one line."""
    q = res["quantum"]
    longest = q.get("longest_m")
    far = "n/a" if longest is None else f"{100 * longest:.0f} cm"
    if not q["runs_testable"]:
        return (f"Quantum at the plaiting layer: not testable (no run's out-of-sequence "
                f"lengths reach 0.75 of its layer; the longest in any run {far}).")
    pts = {k: (None if v is None else 100 * v) if k in ("mean", "ci_low", "ci_high") else v
           for k, v in q["excess"].items()}
    return (f"Quantum at the plaiting layer, over the {q['runs_testable']} runs whose lengths "
            "reach it: near the layer less log-uniform (points) " + _ci(pts, "{:+.1f}")
            + f": {q['verdict']} (the longest length in any run {far}).")


def spectrum_line(res: dict) -> str:
    """The spectrum's modes and the held-out test of its second mode, in one line."""
    sp = res["spectrum"]
    m = sp["second_mode"]
    modes = ", ".join(f"{100 * x:.1f}" for x in sp["modes_m"])
    head = (f"Out-of-sequence lengths over {sp['n_runs']} runs: "
            + (f"modes of the mean spectrum at {modes} cm." if modes else "no spectrum."))
    if m["verdict"] == "not testable":
        return f"{head} Second mode: not testable ({m.get('why', '')})."
    d = {k: (None if m["difference"].get(k) is None else 100 * m["difference"][k])
         for k in ("mean", "ci_low", "ci_high")}
    return (f"{head} Second mode, located on {m['n_locate']} runs (trough "
            f"{100 * m['trough_m']:.1f} cm, mode {100 * m['mode_m']:.1f} cm) and tested on the "
            f"other {m['n_test']}: density at the mode less at the trough "
            + _ci(d, "{:+.2f}") + f" % per unit ln(length) ({100 * m['test_trough']:.2f} → "
            f"{100 * m['test_mode']:.2f}): {m['verdict']}.")


def spectrum_table(res: dict) -> tuple[str, list[str], list[list[str]]]:
    """(caption, headers, rows): the mean spectrum per grid cell with its interval."""
    sp = res["spectrum"]
    rows = [[f"{100 * c:.1f}", _ci({k: None if v.get(k) is None else 100 * v[k]
                                    for k in ("mean", "ci_low", "ci_high")}, "{:.2f}")]
            for c, v in zip(sp["centres_m"], sp["cells"], strict=True) if v["mean"]]
    return ("Out-of-sequence lengths: share of the measured segments per unit ln(length), "
            "mean over runs (95 %):", ["length (cm)", "% per unit ln(length)"], rows)


def tables(res: dict) -> list[tuple[str, list[str], list[list[str]]]]:
    """(caption, headers, rows) of each table: over runs, the length spectrum, by setting
    (one per figure of :data:`BY_SETTING`), per run."""
    over = []
    for f in FIGURES:
        name, k, fmt = SHOWN[f]
        o = res["over_runs"][f]
        if o["mean"] is None:
            over.append([name, "n/a", ""])
            continue
        sd = "" if o["std"] is None else " ± " + fmt.format(k * o["std"])
        over.append([name, f"{fmt.format(k * o['mean'])}{sd}",
                     f"{fmt.format(k * o['min'])} to {fmt.format(k * o['max'])}"])
    out = [("", ["figure", "mean ± sd over runs", "range"], over)]
    if res["spectrum"]["cells"]:
        out.append(spectrum_table(res))
    for f in BY_SETTING:
        name, k, fmt = SHOWN[f]
        b = res["by_setting"][f]
        if all(s["mean"] is None for s in b["settings"]):
            continue
        rows = []
        for s in b["settings"]:
            eff = s["against_baseline"]
            scaled = None if eff is None else {
                kk: (None if eff.get(kk) is None else k * eff[kk])
                for kk in ("mean", "ci_low", "ci_high")}
            rows.append([s["label"], str(s["n"]),
                         _f(s["mean"], fmt, k),
                         "" if scaled is None else _ci(scaled, "{:+" + fmt[2:])])
        out.append((f"By setting, {name} (against the baseline among runs, setting + seed, "
                    f"{b['dof']} dof):", ["setting", "runs", "mean", "against the baseline"],
                    rows))
    per = []
    for x in res["runs"]:
        per.append([
            x["label"], str(x["seed"]),
            _f(x["in_sequence"], "{:.1f}", 100),
            _f(x["n_measured"], "{:d}"), _f(x["bed_tau_window"], "{:.2f}"),
            _f(x["lift_p95_m"], "{:.1f}", 100),
            _f(x["oos_p99_m"], "{:.0f}", 100),
            _f(x["longest_m"], "{:.0f}", 100),
            _f(x["layer_m"], "{:.0f}", 100), _f(x["fold_m"], "{:.1f}", 100),
            ", ".join(f"{100 * p:.0f}" for p in x["oos_peaks_m"][:4])])
    out.append(("Per run:", ["setting", "seed", "in sequence (%)", "segments",
                             "bed tau (window)", "lift p95 (cm)", "oos p99 (cm)",
                             "longest (cm)", "layer U t_p / 2 (cm)", "fold (cm)",
                             "peaks (cm)"], per))
    return out


def markdown(res: dict) -> str:
    """The report as markdown tables."""
    lines = [headline(res)]
    for i, (caption, head, rows) in enumerate(tables(res)):
        if caption:
            lines += ["", caption]
        lines += ["", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        if i == 0:
            lines += ["", quantum_line(res), "", spectrum_line(res)]
    return "\n".join(lines)


def html_section(ledger: Path, from_s: float | None, include_stale: bool = False
                 ) -> tuple[str, str] | None:
    """(title, HTML) of the report for a sweep page; None where the ledger has no complete
    run with a layer order."""
    import html

    from plaiting.report.html import table_html

    try:
        res = layer_order_report(ledger, from_s=from_s, include_stale=include_stale)
    except LayerOrderError:
        return None
    if res["over_runs"]["in_sequence"]["mean"] is None:
        return None
    body = (f"<p>{html.escape(headline(res))} {html.escape(quantum_line(res))} "
            f"{html.escape(spectrum_line(res))}</p>")
    for caption, head, rows in tables(res):
        body += (f"<p>{html.escape(caption)}</p>" if caption else "") + table_html(head, rows)
    return "Layer order and dislocations", body


def main(argv=None) -> int:
    ap = Parser(prog="python -m plaiting.report.layer_order",
                description=__doc__.split("\n\n")[0])
    ap.add_argument("ledger", help="a sweep's ledger folder (results/<sweep>/)")
    ap.add_argument("--from", dest="from_s", type=float, default=None,
                    help="window start (s) of the bed order's window")
    ap.add_argument("--baseline", type=int, default=0,
                    help="which setting is the baseline, in the plan's order (default 0)")
    ap.add_argument("--include-stale", action="store_true",
                    help="count entries made by code with another trajectory fingerprint")
    ap.add_argument("--own-tow", action="store_true",
                    help="the pulled tow's figures over the tow laid after each run's start "
                         "(a fork's own laying; entries analysed for it)")
    ap.add_argument("--json", action="store_true", help="print JSON instead of markdown")
    a = ap.parse_args(argv)
    return print_report(lambda: layer_order_report(
        Path(a.ledger), from_s=a.from_s, baseline=a.baseline, include_stale=a.include_stale,
        own=a.own_tow),
        markdown, a.json, (LayerOrderError,))


if __name__ == "__main__":
    sys.exit(main())
