"""The tables of a variant sweep's answer (:mod:`plaiting.report.variant_effects`): per
setting over seeds, each setting against the baseline with its noise and verdict, the
shared-trajectory lines, per run; as markdown (the command's output and docs/results.md) or
as (headers, rows) for the sweep page."""

from __future__ import annotations

import math

from plaiting.report.tilt_answer_text import num as _f


def _ci(c: dict, fmt: str, k: float = 1.0) -> str:
    if c.get("mean") is None:
        return "n/a"
    s = _f(k * c["mean"], fmt)
    if c.get("ci_low") is not None:
        s += f" ({_f(k * c['ci_low'], fmt)} to {_f(k * c['ci_high'], fmt)})"
    return s


def _verdict(c: dict, size: str = "") -> str:
    v = c["verdict"] or "n/a"
    if v == "no effect of that size":
        v = f"no effect of {size}" if size else v
    return v + (f", ~{c['seeds_needed']} seeds" if v == "unresolved" and c["seeds_needed"]
                else "")


def setting_table(res: dict) -> tuple[list[str], list[list[str]]]:
    """(headers, rows): each setting over its seeds (95 % t intervals)."""
    rows = []
    for s in res["settings"]:
        o = s["over_seeds"]
        rows.append([s["label"], f"{s['done']} of {s['planned']}",
                     _ci(o["mean_deg"], "{:+.2f}"), _ci(o["abs_mean_deg"], "{:.2f}"),
                     _ci(o["frac_beyond"], "{:.0f}", 100), _ci(o["v_over_u"], "{:.2f}"),
                     _ci(o["bed_tau"], "{:.2f}")])
    return (["setting", "seeds", "mean tilt (°)", "mean abs tilt (°)", "beyond 5° (%)",
             "V / U", "bed order tau"], rows)


def paired_table(res: dict) -> tuple[list[str], list[list[str]]]:
    """(headers, rows): each setting against the baseline: the reported effect (its basis in
    ``noise``), then mean |tilt| paired by seed on the runs' time noise and over seeds."""
    rows = []
    for s in res["settings"]:
        a = s.get("against_baseline")
        if not a:
            continue
        m = a["abs_mean_deg"]
        rows.append([s["label"], str(len(s["per_seed"])), _ci(a["mean_deg"], "{:+.2f}"),
                     _ci(m, "{:+.2f}"), _ci(a["frac_beyond"], "{:+.0f}", 100),
                     _ci(a["bed_tau"], "{:+.2f}"), m["noise"] or "n/a",
                     f"{_verdict(m, '1°')}; {_verdict(a['frac_beyond'], '5 points')}",
                     _ci(m["pooled"] or {}, "{:+.2f}"), _ci(m["t_over_seeds"] or {}, "{:+.2f}")])
    return (["setting", "runs", "mean tilt (°)", "mean abs tilt (°)", "beyond 5° (points)",
             "bed order tau", "noise", "verdict (abs tilt; beyond 5°)",
             "abs tilt, paired on time noise (°)", "abs tilt, t over seeds (°)"], rows)


def shared_lines(res: dict) -> list[str]:
    """Sentences: whether the runs share a trajectory, and the runs' mean tilt with it."""
    sh = res.get("shared_trajectory")
    if not sh:
        return []
    d, e = sh["decompose"], sh["ensemble"]
    out = []
    if d["f_time"] is not None:
        out.append(
            f"Shared trajectory ({sh['n_runs']} runs on one clock, {sh['from_s']:g}–"
            f"{sh['to_s']:g} s, {d['block_s']:g} s blocks): F of the blocks "
            f"{d['f_time']:.1f} (p {d['p_time']:.2g}); {_f(d['shared_fraction'], '{:.0%}')} of "
            "a block mean's variance is common to every run. A difference of settings over "
            "the window cancels it, so the effects above take their noise from the spread "
            "among runs about setting + seed where that has "
            f"{res['among_min_dof']} or more degrees of freedom; a run's own block SE counts "
            "it and overstates that noise.")
    sn = (res.get("among_runs_noise") or {}).get("mean_deg") or {}
    if sn.get("seed_f") is not None:
        out.append(f"Do the seeds themselves differ (mean tilt, beyond the settings)? F "
                   f"{sn['seed_f']:.2f} (p {sn['seed_p']:.2g}) on the among-runs noise "
                   f"({sn['dof']} dof).")
    out += noise_lines(res) + pull_speed_lines(res)
    if e["mean"] is not None:
        lad = " / ".join(_f(v, "{:.2f}") for v in e["se_by_block_s"].values())
        ind = e["as_if_independent"] or {}
        out.append(
            f"Mean tilt over the runs, with the shared trajectory's time noise: "
            f"{_ci(e, '{:+.2f}')}° (SE {_f(e['se'], '{:.2f}')}, {e['n_blocks']} blocks; SE at "
            f"2.5 / 5 / 10 / 20 s blocks {lad}); as if the runs shared nothing: "
            f"{_ci(ind, '{:+.2f}')}°.")
    sp = sh["spread"]
    if sp["t0_s"]:
        out.append(f"The runs' {sp['block_s']:g} s block means by block start (s), the mean "
                   "over the runs / the sd among them: " + "; ".join(
                       f"{t0:g}: {_f(m, '{:+.1f}')} / {_f(v, '{:.1f}')}"
                       for t0, m, v in zip(sp["t0_s"], sp["mean"], sp["sd_among"],
                                           strict=True)) + ".")
    return out


def pull_speed_lines(res: dict) -> list[str]:
    """A sentence per statistic: every run's figure against its V / U, with the setting
    whose runs carry the link most named (the link without it)."""
    out = []
    labels = {s["index"]: s["label"] for s in res["settings"]}
    for st, name in (("mean_deg", "mean tilt"), ("abs_mean_deg", "mean |tilt|")):
        a = (res.get("against_v_over_u") or {}).get(st) or {}
        if a.get("r") is None:
            continue
        w = [(k, v) for k, v in (a.get("without") or {}).items() if v.get("r") is not None]
        most = min(w, key=lambda kv: abs(kv[1]["r"])) if w else None
        tail = (f"; without {labels.get(int(most[0]), most[0])}'s runs r "
                f"{most[1]['r']:+.2f} (p {most[1]['p']:.2g}, {most[1]['n']} runs)"
                if most else "")
        out.append(f"Over runs, {name} against V / U (it differs by setting and seed; "
                   f"under a level loop the controller sets it): r {a['r']:+.2f} "
                   f"(p {a['p']:.2g}, {a['n']} runs), "
                   f"{a['slope']:+.2f} ± {a['slope_se']:.2f}° per unit of V / U{tail}.")
        q = (res.get("at_equal_v_over_u") or {}).get(st) or {}
        g, eff = q.get("per_unit_v_over_u"), q.get("effects") or {}
        parts = "; ".join(f"{labels.get(int(k), k)} {_ci(e, '{:+.2f}')}°"
                          for k, e in eff.items() if e.get("ci_low") is not None)
        if g and parts:
            out.append(f"At equal V / U ({name}; setting + seed + one line in V / U for all "
                       f"settings, {q['dof']} dof; {g['slope']:+.2f}° per unit, "
                       f"{g['ci_low']:+.2f} to {g['ci_high']:+.2f}): {parts}. It assumes "
                       "the pull speed acts alike under every setting.")
    return out


def noise_lines(res: dict) -> list[str]:
    """A sentence per statistic: each setting's own spread about setting + seed, and whether
    one noise fits them all (the among-runs intervals assume it)."""
    out = []
    labels = {s["index"]: s["label"] for s in res["settings"]}
    for st, name, fmt in (("abs_mean_deg", "mean |tilt|", "{:.2f}°"),
                          ("frac_beyond", "frames beyond 5°", "{:.3f}")):
        sn = (res.get("among_runs_noise") or {}).get(st) or {}
        by = sn.get("by_setting") or {}
        if sn.get("equal_noise_p") is None:
            continue
        parts = "; ".join(
            f"{labels.get(int(k), k)} {_f(math.sqrt(b['s2']), fmt)} ({b['dof']:.1f} dof)"
            for k, b in by.items() if b.get("s2") is not None)
        out.append(f"Each setting's own spread about setting + seed ({name}, sd): {parts}. "
                   f"One noise for all (Bartlett): p {sn['equal_noise_p']:.2g}; the test is "
                   "conservative and weak at a few seeds (it sees one setting 3x noisier "
                   "about half the time at 8 seeds, hardly ever at 4), so read the spreads "
                   "and the t over seeds beside the effects.")
    return out


BUDGET_LABELS = {"rise_inner_share": "the bend's delivery: inner half's share",
                 "lift_inner_share": "the nip's lift: inner half's share",
                 "crossing_fraction": "crossing the mid-line, inner to outer, per unit lift"}


def budget_table(res: dict) -> tuple[list[str], list[list[str]]] | None:
    """Per setting, its mean of each bed-budget figure over the runs that carry one, and
    its effect against the baseline among runs (setting + seed; None without budgets)."""
    b = res.get("budget") or {}
    if not any(v.get("n_runs") for v in b.values()):
        return None
    heads = ["setting", *(BUDGET_LABELS[k] for k in b)]
    rows = []
    for s in res["settings"]:
        row = [s["label"]]
        for v in b.values():
            m = v["by_setting"].get(s["index"]) or {}
            e = v["effects"].get(s["index"])
            cell = f"{_f(m.get('mean'), '{:.3f}')} (n {m.get('n', 0)})"
            if e is not None and e.get("ci_low") is not None:
                cell += f"; {_ci(e, '{:+.3f}')} ({e['dof']} dof)"
            row.append(cell)
        rows.append(row)
    return heads, rows


def budget_lines(res: dict) -> list[str]:
    """The bed budget's table with its heading, or nothing when no entry carries one."""
    t = budget_table(res)
    if t is None:
        return []
    n = max(v.get("n_runs") or 0 for v in res["budget"].values())
    return [f"The bed's budget by setting ({n} runs carry it; mean over them, and the "
            "difference from the baseline among runs, setting + seed; "
            "docs/bed_budget.md):", "", *_md(t), ""]


def run_table(res: dict) -> tuple[list[str], list[list[str]]]:
    """(headers, rows): every run's own figures over the window."""
    rows = []
    for s in res["settings"]:
        for r in s["per_seed"]:
            rows.append([s["label"], str(r["seed"]),
                         f"{_f(r['from_s'], '{:g}')}–{_f(r['to_s'], '{:g}')}",
                         f"{_f(r['mean_deg'])} ± {_f(r['mean_deg_se'], '{:.2f}')}",
                         _f(r["abs_mean_deg"], "{:.2f}"), _f(r["frac_beyond"], "{:.0%}"),
                         _f(r["v_over_u"], "{:.2f}"), _f(r["bend_inner_share"], "{:.2f}"),
                         _f(r["bed_tau"], "{:.2f}")])
    return (["setting", "seed", "window (s)", "mean tilt (°)", "mean abs tilt (°)",
             "beyond 5°", "V / U", "bend inner share", "bed order tau"], rows)


def headline(res: dict) -> str:
    """One sentence: the window, the estimator and the runs done and left."""
    pr = res["progress"]
    win = f"t >= {res['from_s']:g} s" if res["from_s"] is not None else "every frame"
    if res["to_s"] is not None:
        win += f", t <= {res['to_s']:g} s"
    return (f"{res['estimator']} estimator, {win}; {pr['done']} of {pr['planned']} planned "
            "runs done" + (f", {pr['left']} left: ~{pr['wall_h_left']:.1f} h of one worker at "
                           f"the median {pr['median_wall_s_per_run'] / 60:.0f} min per run so "
                           "far (half that with two workers on two free cores)"
                           if pr["wall_h_left"] is not None and pr["left"] else "") + ".")


def _md(table: tuple[list[str], list[list[str]]]) -> list[str]:
    head, rows = table
    return ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)] + \
        ["| " + " | ".join(r) + " |" for r in rows]


def markdown(res: dict) -> str:
    """The result of :func:`variant_effects` as markdown tables."""
    lines = [f"Ledger {res['ledger']}, " + headline(res), "", *_md(setting_table(res)), "",
             "(Over the seeds of one fork state: these intervals leave out the trajectory the "
             "runs share, below.)", "",
             "Against the baseline, paired by seed (95 % interval; the noise, in its column: "
             "the spread among runs about setting + seed where that has "
             f"{res['among_min_dof']} or more degrees of freedom, else the runs' time noise):", "",
             *_md(paired_table(res)), "", *shared_lines(res), "", *budget_lines(res),
             "Per run:", "", *_md(run_table(res))]
    return "\n".join(lines + [f"- {n}" for n in res["notes"]])
