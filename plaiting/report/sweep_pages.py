"""The sweep report: tilt statistics per parameter value, with 95 % intervals over seeds.

Reads the sweep's results ledger (no run file needed) or, for a sweep folder written before
the ledger, its summary table and run files (:mod:`plaiting.report.sweep_sources`), and
computes the statistics of :mod:`plaiting.analysis.tilt_stats` at the report's threshold from
each complete run's bed-tilt series. Figures: per parameter, the statistics against its value
(marginal over the other parameters: every run with that value, whatever the others are), the
tilt series of every run grouped by parameter combination, a map of mean |tilt| over two
parameters (when there are two), and the effect of each parameter (range of its per-value
means). Runs that failed, never formed an outlet bed, are stale or missing are listed, not
silently dropped.
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from plaiting.analysis.tilt_stats import STAT_LABELS, effects, group_stats, mean_ci
from plaiting.report.html import (
    fmt,
    img,
    mpl,
    no_data,
    page_html,
    save_figure,
    table_html,
    write_json,
)
from plaiting.report.page_head import DEFINITIONS
from plaiting.report.sweep_sources import runs_from_folder, runs_from_ledger
from plaiting.sweep.plan import safe_name

PANEL_STATS = ("abs_mean_deg", "std_deg", "frac_beyond", "first_exceed_s")
MAX_SERIES_PANELS = 16


def load_runs(d: Path, threshold: float, *, ledger: Path | None = None,
              include_stale: bool = False, from_s: float | None = None
              ) -> tuple[list[dict], list[str], dict, list[str]]:
    """(runs, parameter keys, plan info, notes): from ``ledger`` when given, else from the
    sweep folder ``d`` (summary table + run files); see :mod:`plaiting.report.sweep_sources`."""
    if ledger is not None:
        return runs_from_ledger(ledger, threshold, include_stale, from_s)
    return runs_from_folder(d, threshold, from_s)


def sweep_header(d: Path, info: dict, runs: list[dict]) -> list[tuple[str, str]]:
    """Header rows of a sweep page: what was swept over what, by which jbox, when."""
    from datetime import UTC, datetime

    from plaiting.provenance import git_commit, jbox_version

    sw = info.get("sweep_toml") or ""
    params = {}
    try:
        import tomllib

        params = (tomllib.loads(sw).get("sweep") or {}).get("parameters") or {}
    except tomllib.TOMLDecodeError:
        pass
    rows = [("sweep folder", str(d))]
    if info.get("ledger"):
        rows.append(("results ledger", f"{info['ledger']} (trajectory fingerprint of this "
                     f"code: {info.get('fingerprint', '?')})"))
    if info.get("sweep_file"):
        rows.append(("sweep file", str(info["sweep_file"])))
    if info.get("base"):
        rows.append(("base scenario", f"{info['base']} (from the sweep file's folder)"))
    for k, v in params.items():
        rows.append((f"varied: {k}", ", ".join(str(x) for x in v)))
    rows.append(("seeds, runs", f"{', '.join(str(s) for s in info.get('seeds') or [])}; "
                 f"{len(runs)} runs ({info.get('mode', 'grid')})"))
    commit = git_commit()
    rows.append(("report by", f"jbox {jbox_version()}" + (f" (git {commit[:12]})" if commit
                                                          else "")))
    rows.append(("report written", datetime.now(UTC).isoformat(timespec="seconds")))
    return rows


def _combo_label(params: dict) -> str:
    return ", ".join(f"{k.split('.')[-1]}={v}" for k, v in params.items()) or "all runs"


def fig_param(runs: list[dict], key: str, groups: list[dict], out: Path, threshold: float
              ) -> str:
    plt = mpl()
    name = f"tilt_by_{safe_name(key)}.png"
    fig, axes = plt.subplots(2, 2, figsize=(9, 6.2))
    xs = [g["value"] for g in groups]
    numeric = all(isinstance(x, int | float) for x in xs)
    pos = {x: (float(x) if numeric else i) for i, x in enumerate(xs)}
    span = (max(pos.values()) - min(pos.values())) if len(pos) > 1 else 1.0
    for ax, stat in zip(axes.ravel(), PANEL_STATS, strict=True):
        ok = [r for r in runs if r["tilt"][stat] is not None]
        if not ok:
            no_data(ax, "no complete run with this statistic (short runs: no outlet bed, or "
                        "the tilt never passed the threshold)")
        jitter = np.linspace(-0.02, 0.02, max(2, len(ok))) * span
        for j, r in enumerate(ok):
            ax.plot(pos[r["params"][key]] + jitter[j % len(jitter)], r["tilt"][stat], ".",
                    color="0.6", ms=5)
        for g in groups:
            s = g[stat]
            if s["mean"] is None:
                continue
            h = s["half_width"] if s["half_width"] is not None else 0.0
            lo, hi = s["mean"] - h, s["mean"] + h
            if stat == "frac_beyond":  # a fraction: show the interval within [0, 1]
                lo, hi = max(lo, 0.0), min(hi, 1.0)
            ax.errorbar(pos[g["value"]], s["mean"], yerr=[[s["mean"] - lo], [hi - s["mean"]]],
                        fmt="o", color="C0", capsize=4, ms=6)
        ax.ticklabel_format(axis="y", useOffset=False)
        ax.set_title(STAT_LABELS[stat].replace("threshold", f"{threshold:g} deg"), fontsize=9)
        ax.set_xticks(list(pos.values()), [str(x) for x in xs])
        ax.set_xlabel(key)
    fig.suptitle(f"bed tilt against {key}: seeds (grey), mean with 95 % interval (blue)",
                 fontsize=10)
    save_figure(fig, out / name)
    return name


def _combos(runs: list[dict], keys: list[str]) -> list[tuple[tuple, list[dict]]]:
    by: dict[tuple, list[dict]] = {}
    for r in runs:
        by.setdefault(tuple(r["params"].get(k) for k in keys), []).append(r)
    return list(by.items())


def fig_series(runs: list[dict], keys: list[str], out: Path, threshold: float) -> str:
    plt = mpl()
    combos = _combos([r for r in runs if r["status"] == "complete"], keys)[:MAX_SERIES_PANELS]
    n = max(1, len(combos))
    nc = min(4, n)
    nr = math.ceil(n / nc)
    fig, axes = plt.subplots(nr, nc, figsize=(3.2 * nc, 2.4 * nr), squeeze=False, sharey=True)
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    if not combos:
        no_data(axes[0, 0], "no complete run")
    for ax, (vals, rs) in zip(axes.ravel(), combos, strict=False):
        drawn = 0
        for r in rs:
            t = np.array([math.nan if v is None else v for v in r["t"]], float)
            d = np.array([math.nan if v is None else v for v in r["deg"]], float)
            if np.isfinite(d).any():
                ax.plot(t, d, ".-", lw=0.9, ms=2, label=f"seed {r['seed']}")
                drawn += 1
        if not drawn:
            no_data(ax, "no outlet bed in these runs")
        for s in (-threshold, threshold):
            ax.axhline(s, color="r", ls="--", lw=0.6)
        ax.set_title(_combo_label(dict(zip(keys, vals, strict=True))), fontsize=8)
        ax.tick_params(labelsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("bed tilt (deg)")
    save_figure(fig, out / "tilt_series.png", dpi=100)
    return "tilt_series.png"


def fig_map(runs: list[dict], keys: list[str], out: Path) -> tuple[str, dict]:
    plt = mpl()
    k1, k2 = keys[:2]
    v1 = sorted({r["params"][k1] for r in runs}, key=str)
    v2 = sorted({r["params"][k2] for r in runs}, key=str)
    if all(isinstance(v, int | float) for v in v1 + v2):
        v1, v2 = sorted(v1), sorted(v2)
    grid = np.full((len(v2), len(v1)), np.nan)
    for i, b in enumerate(v2):
        for j, a in enumerate(v1):
            m = mean_ci([r["tilt"]["abs_mean_deg"] for r in runs
                         if r["params"][k1] == a and r["params"][k2] == b])["mean"]
            grid[i, j] = np.nan if m is None else m
    fig, ax = plt.subplots(figsize=(1.4 * len(v1) + 3, 1.0 * len(v2) + 2))
    im = ax.imshow(grid, origin="lower", cmap="magma_r", aspect="auto")
    for i in range(len(v2)):
        for j in range(len(v1)):
            ax.text(j, i, fmt(float(grid[i, j]), 2), ha="center", va="center", fontsize=9,
                    color="k" if not np.isfinite(grid[i, j]) or grid[i, j] < np.nanmax(grid) / 2
                    else "w")
    ax.set_xticks(range(len(v1)), [str(v) for v in v1])
    ax.set_yticks(range(len(v2)), [str(v) for v in v2])
    ax.set_xlabel(k1)
    ax.set_ylabel(k2)
    fig.colorbar(im, ax=ax, label="mean |tilt| (deg), mean over seeds")
    save_figure(fig, out / "tilt_map.png")
    return "tilt_map.png", {"x_key": k1, "x": v1, "y_key": k2, "y": v2,
                            "abs_mean_deg": grid.tolist()}


def fig_effects(eff: dict[str, list[dict]], out: Path) -> str:
    plt = mpl()
    fig, axes = plt.subplots(1, len(eff), figsize=(4.5 * len(eff), 2.6), squeeze=False)
    for ax, (stat, es) in zip(axes[0], eff.items(), strict=True):
        labels = [e["parameter"] for e in es]
        vals = [e["range"] if e["range"] is not None else 0.0 for e in es]
        ax.barh(labels, vals, color="C2")
        ax.invert_yaxis()
        ax.set_title("range of per-value means:\n" + STAT_LABELS[stat], fontsize=9)
        ax.tick_params(labelsize=8)
        if not any(e["range"] is not None for e in es):
            no_data(ax, "fewer than two values with data")
    save_figure(fig, out / "effects.png")
    return "effects.png"


def _ci_text(s: dict, digits: int = 3, pct: bool = False) -> str:
    """'mean [low, high]' (95 % interval); a percentage's interval kept within [0, 100]."""
    if s["mean"] is None:
        return "n/a"
    k = 100.0 if pct else 1.0
    if s["half_width"] is None:
        return f"{k * s['mean']:.{digits}g} (one run)"
    lo, hi = k * s["ci_low"], k * s["ci_high"]
    if pct:
        lo, hi = max(lo, 0.0), min(hi, 100.0)
    return f"{k * s['mean']:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def _variant_section(ledger: Path | None, info: dict, from_s: float | None,
                     sections: list, summary: list, out: Path, figs: list) -> dict | None:
    """A list-mode ledger's settings against its baseline, paired by seed
    (:mod:`plaiting.report.variant_effects`): a section with the effects' figure
    (:mod:`plaiting.report.effect_figure`, written to ``out``), a summary line per
    setting."""
    if ledger is None or info.get("mode") != "list":
        return None
    from plaiting.report.effect_figure import effect_figure
    from plaiting.report.variant_effects import variant_effects
    from plaiting.report.variant_tables import (
        budget_table,
        headline,
        paired_table,
        setting_table,
        shared_lines,
    )

    res = variant_effects(ledger, from_s=from_s)
    if len(res["settings"]) < 2:
        return res
    figs.append("setting_effects.png")
    summary.append("A list sweep: each setting changes several keys at once, so the tables "
                   "per parameter below pool the settings that share a value; the setting "
                   "against the baseline, paired by seed, is the comparison to read.")
    for s in res["settings"][1:]:
        m = s["against_baseline"]["abs_mean_deg"]
        if m["mean"] is not None and m["ci_low"] is not None:
            summary.append(f"{s['label']} against the baseline, paired by seed ({m['n']} "
                           f"seeds, noise: {m['noise']}): mean |tilt| {m['mean']:+.2f} deg "
                           f"({m['ci_low']:+.2f} to {m['ci_high']:+.2f}): {m['verdict']}.")
    sections.append(("Each setting against the baseline, paired by seed",
                     f"<p>{headline(res)} The settings fork the same state, so a difference "
                     "over the same window drops what the runs share; the noise column says "
                     "whether an interval comes from the spread among runs or from the runs' "
                     "time noise (with one seed, the two runs' time noise only).</p>"
                     + img(effect_figure(res, out / "setting_effects.png"),
                           "each setting's effect with its 95 % interval")
                     + table_html(*setting_table(res)) + table_html(*paired_table(res))
                     + "".join(f"<p>{html.escape(line)}</p>" for line in shared_lines(res))))
    bt = budget_table(res)
    if bt is not None:
        sections.append(("The bed's budget by setting",
                         "<p>Where the bend delivers the tow into the outlet bed, where the nip "
                         "lifts it and what crosses the duct's mid-line, per setting over the "
                         "runs whose entries carry it, and the difference from the baseline "
                         "among runs (docs/bed_budget.md).</p>" + table_html(*bt)))
    return res


def write_sweep_report(d: Path, out: Path, threshold: float, *, ledger: Path | None = None,
                       include_stale: bool = False, from_s: float | None = None) -> dict:
    """The sweep page of folder ``d`` (a sweep folder or a ledger) into ``out``; the runs come
    from ``ledger`` when given (no run file read), else from ``d``'s summary and run files."""
    runs, keys, info, source_notes = load_runs(d, threshold, ledger=ledger,
                                               include_stale=include_stale, from_s=from_s)
    done = [r for r in runs if r["status"] == "complete"]
    failed = [r for r in runs if r["status"] != "complete"]
    with_bed = [r for r in done if r["tilt"]["mean_deg"] is not None]
    groups = {k: group_stats(done, k) for k in keys}
    eff = {s: effects(groups, s) for s in ("abs_mean_deg", "frac_beyond")}
    figs, sections, notes = [], [], list(source_notes)
    wall = sum(r["wall_s"] for r in runs if isinstance(r["wall_s"], float)
               and math.isfinite(r["wall_s"]))

    # summary lines
    counts: dict[str, int] = {}
    for r in runs:
        counts[r["status"]] = counts.get(r["status"], 0) + 1
    summary = [f"{len(runs)} runs (" + ", ".join(f"{n} {k}" for k, n in sorted(counts.items()))
               + f"; {len(done) - len(with_bed)} complete without an outlet bed); "
               f"{wall / 60:.1f} min of run wall time in all."]
    allm = mean_ci([r["tilt"]["abs_mean_deg"] for r in with_bed])
    allf = mean_ci([r["tilt"]["frac_beyond"] for r in with_bed])
    if with_bed:
        n_ex = sum(1 for r in with_bed if r["tilt"]["exceeded"])
        nfr = [r["tilt"]["n_frames"] for r in with_bed]
        nall = [len(r["t"]) for r in with_bed]
        summary.append(f"The outlet bed was measured in {int(np.median(nfr))} of "
                       f"{int(np.median(nall))} frames per run (median); statistics below "
                       "are over those frames.")
        summary.append(f"Over the runs with a bed: mean |tilt| {_ci_text(allm)} deg (95 % "
                       f"interval over runs); |tilt| beyond {threshold:g} deg for "
                       f"{_ci_text(allf, pct=True)} % of the time; {n_ex} of {len(with_bed)} "
                       f"runs passed {threshold:g} deg at least once.")
        for stat in ("abs_mean_deg", "frac_beyond"):
            top = eff[stat][0] if eff[stat] else None
            if top and top["range"] is not None:
                k = 100.0 if stat == "frac_beyond" else 1.0
                unit = " % of the time" if stat == "frac_beyond" else " deg"
                sig = {True: "larger than", False: "within", None: "no interval for"}[
                    top.get("beyond_ci")]
                summary.append(
                    f"{STAT_LABELS[stat].capitalize()}: {top['parameter']} moves it most, by "
                    f"{k * top['range']:.3g}{unit} (from {k * top['low_mean']:.3g} at "
                    f"{top['low_value']} to {k * top['high_mean']:.3g} at {top['high_value']}; "
                    f"{sig} the 95 % intervals)"
                    + "".join(f"; {e['parameter']}: {k * e['range']:.3g}" for e in
                              eff[stat][1:] if e["range"] is not None) + ".")
        combos = [(vals, mean_ci([r["tilt"]["abs_mean_deg"] for r in rs]))
                  for vals, rs in _combos(with_bed, keys)]
        combos = [c for c in combos if c[1]["mean"] is not None]
        if len(combos) > 1:
            lo = min(combos, key=lambda c: c[1]["mean"])
            hi = max(combos, key=lambda c: c[1]["mean"])
            summary.append(f"Least tilt at {_combo_label(dict(zip(keys, lo[0], strict=True)))} "
                           f"({_ci_text(lo[1])} deg), most at "
                           f"{_combo_label(dict(zip(keys, hi[0], strict=True)))} "
                           f"({_ci_text(hi[1])} deg).")
    else:
        summary.append("No complete run formed an outlet bed, so there are no tilt statistics: "
                       "run longer (run.sim_time_s past the start of pull-off).")
    if len(done) - len(with_bed):
        notes.append("Complete runs without an outlet bed (no tilt measured; left out of the "
                     "tilt statistics): " + ", ".join(r["name"] for r in done
                                                      if r["tilt"]["mean_deg"] is None))
    if failed:
        notes.append(f"{len(failed)} runs not complete (failed, interrupted, not run yet, "
                     "stale or from another scenario): see the table at the end.")
    if with_bed and any(g["first_exceed_s"]["n"] < g["n_with_bed"] for gs in groups.values()
                        for g in gs):
        notes.append("Time to first exceedance is averaged over the runs that exceeded the "
                     "threshold (n exceeded / n with bed in the tables); the others never did.")

    # per parameter
    for k in keys:
        name = fig_param(done, k, groups[k], out, threshold)
        figs.append(name)
        rows = [[g["value"], g["n_runs"], g["n_with_bed"], _ci_text(g["n_frames"]),
                 _ci_text(g["mean_deg"]),
                 _ci_text(g["abs_mean_deg"]), _ci_text(g["std_deg"]),
                 _ci_text(g["frac_beyond"], pct=True), f"{g['n_exceeded']}/{g['n_with_bed']}",
                 _ci_text(g["first_exceed_s"])] for g in groups[k]]
        sections.append((f"Tilt against {k}", img(out / name, f"tilt statistics against {k}")
                         + table_html([k, "runs", "with bed", "bed frames per run",
                                       "mean tilt (deg)",
                                       "mean |tilt| (deg)", "std in run (deg)",
                                       f"% time > {threshold:g} deg", "exceeded",
                                       "first exceedance (s)"], rows)))
    if keys:
        figs.append(fig_effects(eff, out))
        sections.append(("Which parameter moves tilt most", img(out / figs[-1], "parameter effects")
                         + table_html(["statistic", "parameter", "range of means", "lowest at",
                                       "highest at", "beyond 95 % CI"],
                                      [[STAT_LABELS[s], e["parameter"], fmt(e["range"]),
                                        fmt(e["low_value"]), fmt(e["high_value"]),
                                        fmt(e.get("beyond_ci"))]
                                       for s, es in eff.items() for e in es])))
    tilt_map = None
    if len(keys) >= 2:
        name, tilt_map = fig_map(done, keys, out)
        figs.append(name)
        sections.append((f"Mean |tilt| over {keys[0]} and {keys[1]}",
                         img(out / name, "map of mean tilt")
                         + ("<p>Pooled over the other parameters.</p>" if len(keys) > 2
                            else "")))
    figs.append(fig_series(runs, keys, out, threshold))
    sections.append(("Tilt against time, every run", img(out / figs[-1], "tilt series per run")))
    variants = _variant_section(ledger, info, from_s, sections, summary, out, figs)
    if ledger is not None:  # the ledger's layer order (plaiting.report.layer_order)
        from plaiting.report.layer_order import html_section

        layer = html_section(ledger, from_s, include_stale)
        if layer is not None:
            sections.append(layer)
    # the varied parameters first, then the seed: which variant a row is, at a glance
    run_rows = [[*(fmt(r["params"].get(k)) for k in keys), r["seed"], r["status"],
                 fmt(r["wall_s"], 4), fmt(r["tilt"]["mean_deg"]),
                 fmt(r["tilt"]["abs_mean_deg"]), fmt(r["tilt"]["frac_beyond"]),
                 fmt(r["tilt"]["first_exceed_s"]), r["name"], r["error"][:160]] for r in runs]
    sections.append(("Every run", table_html(
        [*keys, "seed", "status", "wall (s)", "mean tilt", "mean |tilt|",
         f"fraction > {threshold:g}", "first exceedance (s)", "run file", "error"], run_rows)))
    numbers = {"sweep_dir": str(d), "threshold_deg": threshold, "parameters": keys,
               "sweep": info, "summary": summary, "notes": notes,
               "overall": {"abs_mean_deg": allm, "frac_beyond": allf},
               "groups": groups, "effects": eff, "tilt_map": tilt_map,
               "variant_effects": variants,
               "runs": [{k: r[k] for k in ("name", "seed", "status", "error", "wall_s",
                                           "params", "tilt", "t", "deg")} for r in runs]}
    write_json(out / "report.json", numbers)
    (out / "index.html").write_text(page_html(f"jbox sweep report: {d.name}", summary,
                                              sections, notes, header=sweep_header(d, info, runs),
                                              definitions=DEFINITIONS[:1]))
    return {"kind": "sweep", "index": str(out / "index.html"), "n_figures": len(figs),
            "figures": figs, "summary": summary, "notes": notes}


__all__ = ["write_sweep_report", "load_runs"]
