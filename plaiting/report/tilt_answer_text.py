"""The tilt answer as markdown tables.

Renders the dict of :func:`plaiting.report.tilt_answer.answer_set` (what ``python -m
plaiting.report.tilt_answer --json`` prints): per run, each tilt estimator's mean, SE,
interval, spread, share beyond 5 degrees, drift and SE ladder, and what the mass tilt goes
with; over runs, the mean of means, the runs on one clock (with their shared trajectory's
share) and their own parts' links and lead-lag, and the companions pooled. Angles in
degrees, r dimensionless; ``num`` is the one formatter ("n/a" for a missing figure), also
used by the other ledger reports' tables.
"""

from __future__ import annotations

import math


def num(x, fmt="{:+.2f}") -> str:
    """``x`` formatted with ``fmt``; "n/a" for None or a non-finite float."""
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        fmt.format(x)


def lead_lag_lines(ll: dict) -> list[str]:
    """A table of each lead-lag companion's pooled r at whole seconds of lag (* where its
    interval excludes zero), and a line on which way each side goes."""
    if not ll:
        return []
    first = next(iter(ll.values()))
    keep = [i for i, v in enumerate(first["lag_s"]) if abs(v - round(v)) < 1e-9]
    lines = ["", "Which leads, on the runs' own parts: r of the companion at t with the mass "
             "tilt at t + lag (positive lag: the companion leads; * its interval excludes "
             "zero; a frame's nip speed is its mean over the interval ending at the frame):",
             "", "| companion | " + " | ".join(f"{first['lag_s'][i]:+g} s" for i in keep)
             + " |", "|---|" + "---|" * len(keep)]
    for n, c in ll.items():
        lines.append(f"| {n} | " + " | ".join(
            num(c["r"][i]) + ("*" if c["goes_with"][i] else "") for i in keep) + " |")
    def at(v) -> str:
        return "none beyond its interval" if v is None else f"at {abs(v):g} s"

    for n, c in ll.items():
        lines.append(f"- {n}: strongest link while it leads {at(c['x_leads'])}; while the "
                     f"tilt leads {at(c['y_leads'])} ({c['runs']} runs).")
    return lines


def markdown(res: dict) -> str:
    """The report (:func:`plaiting.report.tilt_answer.answer_set`) as markdown: per run its
    estimators and companions, then over runs."""
    answers = res["runs"]
    lines = []
    for a in answers:
        lines += [f"### {a['run']}: {a['from_s']:g}-{a['to_s']:g} s", "",
                  "| estimator | mean | SE | 95 % interval | sd per frame | beyond 5° | "
                  "drift (°/s) | frames | SE at 2.5 / 5 / 10 / 20 s blocks |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for name, e in a["estimators"].items():
            ladder = " / ".join(num(v, "{:.2f}") for v in (e.get("se_by_block_s") or {}
                                                           ).values())
            lines.append(
                f"| {name} | {num(e['mean_deg'])}° | {num(e['se_deg'], '{:.2f}')}° | "
                f"{num(e['ci_low_deg'])} to {num(e['ci_high_deg'])}° | "
                f"{num(e['sd_deg'], '{:.1f}')}° | {num(e['frac_beyond'], '{:.0%}')} | "
                f"{num(e.get('drift_deg_per_s'), '{:+.3f}')} ± "
                f"{num(e.get('drift_se_deg_per_s'), '{:.3f}')} | {e['n_frames']} | {ladder} |")
        lines += ["", "| goes with (mass tilt) | r | 95 % interval | N eff | |",
                  "|---|---|---|---|---|"]
        for name, c in a["companions"].items():
            said = {True: "yes", False: "no"}.get(c["goes_with"], "")
            lines.append(f"| {name} | {num(c['r'])} | {num(c['ci_low'])} to {num(c['ci_high'])} "
                         f"| {num(c['n_eff'], '{:.0f}')} | {said} |")
        p = a.get("arm_phase")
        if p:
            lines.append(f"| arm phase (T {p['period_s']:g} s) | R {num(p['R'], '{:.2f}')} | "
                         f"swing {num(p['amplitude_deg'], '{:.1f}')}° at phase "
                         f"{num(p['peak_phase'], '{:.2f}')} | {num(p['n_eff'], '{:.0f}')} | "
                         f"p {num(p['p_value'], '{:.2g}')} |")
        lines.append("")
    if len(answers) > 1:
        lines += ["### over runs", "", "| estimator | mean of means | 95 % interval | runs |",
                  "|---|---|---|---|"]
        for name, c in res["pooled"].items():
            lines.append(f"| {name} | {num(c.get('mean'))}° | {num(c.get('ci_low'))} to "
                         f"{num(c.get('ci_high'))}° | {c.get('n')} |")
        for g in res["shared_over_runs"]:
            lines += ["", f"Over the {len(g['runs'])} runs of the window {g['from_s']:g}–"
                      f"{g['to_s']:g} s on one clock (forks of one state share a trajectory: "
                      "the mean of means above then counts only the runs' own noise):", "",
                      "| estimator | mean, with the shared trajectory | SE | SE at 2.5 / 5 / "
                      "10 / 20 s blocks | as if the runs shared nothing | shared trajectory: F "
                      "(p) | its share of a 5 s block mean |", "|---|---|---|---|---|---|---|"]
            for name, c in g["estimators"].items():
                e, d = c["ensemble"], c["decompose"]
                ind = e["as_if_independent"] or {}
                lad = " / ".join(num(v, "{:.2f}") for v in e["se_by_block_s"].values())
                lines.append(
                    f"| {name} | {num(e['mean'])}° ({num(e['ci_low'])} to {num(e['ci_high'])}) | "
                    f"{num(e['se'], '{:.2f}')}° | {lad} | {num(ind.get('ci_low'))} to "
                    f"{num(ind.get('ci_high'))}° | {num(d['f_time'], '{:.1f}')} "
                    f"({num(d['p_time'], '{:.2g}')}) | {num(d['shared_fraction'], '{:.0%}')} |")
            if g["companions_own"]:
                lines += ["", "| goes with (mass tilt), on the runs' own parts | r | 95 % "
                          "interval | runs | N eff | runs disagree (p) |",
                          "|---|---|---|---|---|---|"]
                for name, c in g["companions_own"].items():
                    lines.append(f"| {name} | {num(c['r'])} | {num(c['ci_low'])} to "
                                 f"{num(c['ci_high'])} | {c['runs']} | "
                                 f"{num(c['n_eff'], '{:.0f}')} | "
                                 f"{num(c['p_heterogeneity'], '{:.2g}')} |")
            lines += lead_lag_lines(g.get("lead_lag_own") or {})
        links = res["pooled_links"]
        lines += ["", "| goes with (mass tilt), pooled | r | 95 % interval | runs | N eff | "
                  "runs disagree (p) | |", "|---|---|---|---|---|---|---|"]
        for name, c in links["companions"].items():
            said = {True: "yes", False: "no"}.get(c["goes_with"], "")
            lines.append(f"| {name} | {num(c['r'])} | {num(c['ci_low'])} to {num(c['ci_high'])} "
                         f"| {c['runs']} | {num(c['n_eff'], '{:.0f}')} | "
                         f"{num(c['p_heterogeneity'], '{:.2g}')} | {said} |")
        ph = links["arm_phase"]
        lines.append(f"| arm phase (each run's period; Fisher's method) | | p "
                     f"{num(ph['p'], '{:.2g}')} | {ph['runs']} | | | |")
    return "\n".join(lines)
