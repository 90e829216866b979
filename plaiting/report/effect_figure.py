"""Each setting's effect on the tilt against its baseline, with its 95 % interval, as one
figure: what a variant sweep answers, at a glance.

    python -m plaiting.report.effect_figure results/<sweep> --from 260 [--to T]
        [--estimator mass|grid|mass_domed] [--baseline I] [--include-stale] [-o effects.png]

From :func:`plaiting.report.variant_effects.variant_effects` over the ledger alone. One
panel per statistic (mean tilt, mean |tilt|, share of frames beyond 5 degrees); per setting
two intervals: the effect among runs (setting + seed; the verdict's basis) and the same at
equal V / U (setting + seed + one line in V / U over all runs, where the runs allow it). The
band is the size a verdict is judged by (+-1 degree, +-5 points): an interval inside it
rules out an effect of that size, one clear of zero is an effect. The title says how many
runs of the plan are in and over which window. The ledger is only read.
"""

from __future__ import annotations

import sys
from pathlib import Path

from plaiting.cli_help import Parser
from plaiting.report.html import mpl, no_data, save_figure

PANELS = (("mean_deg", "mean tilt (deg)", 1.0), ("abs_mean_deg", "mean |tilt| (deg)", 1.0),
          ("frac_beyond", "frames beyond 5 deg (points)", 100.0))
BAND = {"mean_deg": 1.0, "abs_mean_deg": 1.0, "frac_beyond": 5.0}  # in the panel's units


def intervals(res: dict, stat: str) -> list[dict]:
    """Per non-baseline setting of a :func:`variant_effects` result: its label and the
    reported effect (``among``) and the effect at equal V / U (``at_v``), each as
    {"mean", "ci_low", "ci_high"} or None."""
    at = ((res.get("at_equal_v_over_u") or {}).get(stat) or {}).get("effects") or {}
    out = []
    for s in res["settings"]:
        if "against_baseline" not in s:
            continue
        e = s["against_baseline"][stat]
        a = at.get(s["index"]) or at.get(str(s["index"]))
        out.append({"label": s["label"], "seeds": e.get("n"),
                    "among": e if e.get("ci_low") is not None else None,
                    "at_v": a if a and a.get("ci_low") is not None else None})
    return out


def effect_figure(res: dict, path: Path) -> Path:
    """Write the figure of a :func:`variant_effects` result to ``path`` (PNG)."""
    plt = mpl()
    rows = {st: intervals(res, st) for st, _, _ in PANELS}
    n = max(1, max(len(v) for v in rows.values()))
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 0.55 * n + 1.6),
                             sharey=True, squeeze=False)
    for ax, (st, title, k) in zip(axes[0], PANELS, strict=True):
        ax.axvspan(-BAND[st], BAND[st], color="0.92", zorder=0)
        ax.axvline(0.0, color="0.5", lw=0.8)
        for j, r in enumerate(rows[st]):
            for e, dy, style, name in ((r["among"], -0.12, "o", "among runs"),
                                       (r["at_v"], 0.12, "s", "at equal V / U")):
                if e is None:
                    continue
                ax.errorbar(k * e["mean"], j + dy, fmt=style, ms=4, capsize=2,
                            xerr=[[k * (e["mean"] - e["ci_low"])],
                                  [k * (e["ci_high"] - e["mean"])]],
                            color="C0" if style == "o" else "C1",
                            label=name if j == 0 else None)
        if not any(r["among"] or r["at_v"] for r in rows[st]):
            no_data(ax, "no interval yet")
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=8)
    labels = [r["label"].replace(", ", "\n") + f"\n({r['seeds']} seeds)"
              for r in rows[PANELS[0][0]]]
    axes[0][0].set_yticks(range(len(labels)), labels)
    axes[0][0].invert_yaxis()
    handles, names = axes[0][1].get_legend_handles_labels()
    if handles:
        fig.legend(handles, names, fontsize=8, loc="lower center", ncol=2, frameon=False)
    p = res.get("progress") or {}
    lo, hi = res.get("from_s"), res.get("to_s")
    win = f"{'start' if lo is None else f'{lo:g}'}-{'end' if hi is None else f'{hi:g}'} s"
    fig.suptitle(f"Each setting minus the baseline, 95 % intervals ({p.get('done')} of "
                 f"{p.get('planned')} runs, window {win}, {res.get('estimator')} estimator; "
                 "grey: the size a verdict is judged by)", fontsize=9)
    fig.tight_layout(rect=(0, 0.07, 1, 1))
    path = Path(path)
    save_figure(fig, path, tight=False)
    return path


def main(argv=None) -> int:
    from plaiting.report.variant_effects import VariantError, add_effect_args, effects_of_args

    ap = Parser(prog="python -m plaiting.report.effect_figure",
                description=__doc__.split("\n\n")[0])
    add_effect_args(ap)
    ap.add_argument("-o", "--out", default="effects.png", help="the PNG to write")
    a = ap.parse_args(argv)
    out = Path(a.out)
    if out.is_dir() or not out.parent.is_dir():
        why = "is a folder" if out.is_dir() else "is in a folder that does not exist"
        print(f"error: -o: {a.out} {why}; give a PNG file's path in an existing folder",
              file=sys.stderr)
        return 2
    try:
        res = effects_of_args(a)
    except VariantError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(effect_figure(res, out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
