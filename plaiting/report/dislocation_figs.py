"""Report figure for dislocations: layer order, lift depth, out-of-sequence lengths, tension.

One figure (``dislocations.png``, up to four panels) and a few summary lines, from the metrics of
``jbox analyse`` (``layer_order`` with its bed-order keys, ``tension``): Kendall's tau of laid
time against depth in the outlet bed (and in the inlet section) per frame; the lift depth of
pulled segments; the out-of-sequence length distribution with the two quanta the study group
named (the scrumple length measured in the same run and the tow laid per arm sweep U t_p / 2)
marked; and the pull-force spectrum with the arm, sweep and fold frequencies marked. Only
the panels with data are drawn (the others are named in the page's notes, with the reason),
and a summary line about something the run did not measure says so, and why.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from plaiting.report.html import fmt, img, mpl, not_measured, save_figure

ANALYSES = ["layer_order", "tension", "scrumple", "bed_tilt", "pillowing"]
FIGURE = "dislocations.png"


def _order_why(lo: dict) -> str | None:
    bo = lo.get("bed_order") or {}
    if any(v is not None for v in bo.get("bed_tau_series") or []):
        return None
    return "spatial layer order: " + bo.get("reason", "no outlet bed measured")


def _order_panel(ax, lo: dict) -> None:
    bo = lo.get("bed_order") or {}
    t, tau = bo.get("series_t") or [], bo.get("bed_tau_series") or []
    ax.plot(t, [np.nan if v is None else v for v in tau], ".", ms=3,
            label="outlet bed, or behind the tow front")
    it = bo.get("inlet_tau_series") or []
    if any(v is not None for v in it):
        ax.plot(t, [np.nan if v is None else v for v in it], ".", ms=3, label="inlet section")
    ax.axhline(1.0, color="grey", lw=0.8, ls=":")
    ax.set_ylim(-1.05, 1.05)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.set_title(f"bed tau {fmt(lo.get('bed_kendall_tau'))}, inverted pairs "
                 f"{fmt(lo.get('inverted_pair_fraction'))}", fontsize=9)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("Kendall tau (depth vs laid time; 1 = plug)")


def _lift_why(lo: dict) -> str | None:
    ld = lo.get("lift_depth_m") or {}
    if (ld.get("histogram") or {}).get("counts"):
        return None
    return "lift depth: " + ld.get("reason", "nothing pulled from the bed")


def _lift_panel(ax, lo: dict) -> None:
    ld = lo.get("lift_depth_m") or {}
    h = ld["histogram"]
    e = np.array(h["edges_m"], float)
    ax.bar(e[:-1] * 100, h["counts"], width=np.diff(e) * 100, align="edge")
    ax.set_title(f"lift depth mean {fmt(ld.get('mean'), unit='m')}, p95 "
                 f"{fmt(ld.get('p95'), unit='m')}", fontsize=9)
    ax.set_xlabel("depth below the bed surface when last in the bed (cm)")
    ax.set_ylabel("pulled segments")


def _oos_why(lo: dict) -> str | None:
    if (lo.get("out_of_sequence_m") or {}).get("counts"):
        return None
    return "out-of-sequence lengths: none longer than one segment"


def _oos_panel(ax, lo: dict) -> None:
    oo = lo.get("out_of_sequence_m") or {}
    e = np.array(oo["edges_m"], float)
    ax.bar(e[:-1], oo["counts"], width=np.diff(e), align="edge")
    ax.set_xscale("log")
    for key, colour, label in (("scrumple_length_m", "tab:red", "scrumple length"),
                               ("plaiting_layer_length_m", "tab:green", "U t_p / 2")):
        q = lo.get(key)
        if q:
            ax.axvline(q, color=colour, ls="--", lw=1.2, label=f"{label} {q:.3g} m")
    for p in (oo.get("peaks_m") or [])[:3]:
        ax.axvline(p, color="k", ls=":", lw=0.8)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.set_title(f"{fmt(oo.get('fraction_in_sequence'))} in sequence; peaks (dotted) "
                 + ", ".join(f"{p:.3g}" for p in (oo.get('peaks_m') or [])[:3]) + " m",
                 fontsize=9)
    ax.set_xlabel("out-of-sequence length (m of laid tow)")
    ax.set_ylabel("pulled segments")


def _tension_why(tn: dict) -> str | None:
    if tn.get("spectrum_hz") and tn.get("mean_N") is not None:
        return None
    return "tension: " + tn.get("reason", "no pull force")


def _tension_panel(ax, tn: dict) -> None:
    f, p = tn.get("spectrum_hz") or [], tn.get("spectrum_N2_per_hz") or []
    ax.loglog(f[1:], p[1:], lw=0.8)
    for k, colour in (("arm_hz", "tab:green"), ("sweep_hz", "tab:olive"),
                      ("fold_hz", "tab:red")):
        e = (tn.get("expected_frequencies") or {}).get(k)
        if e:
            ax.axvline(e["expected_hz"], color=colour, ls="--", lw=1,
                       label=f"{k[:-3]} {e['expected_hz']:.3g} Hz")
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=7)
    ax.set_title(f"pull force {fmt(tn.get('mean_N'), unit='N')} ± "
                 f"{fmt(tn.get('std_N'), unit='N')}, {tn.get('n_spikes', 0)} spikes",
                 fontsize=9)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("pull force PSD (N²/Hz)")


def _order_line(lo: dict) -> str:
    if lo.get("bed_kendall_tau") is None:
        why = lo.get("bed_kendall_tau_reason") or (lo.get("bed_order") or {}).get(
            "reason", "not measured: no outlet bed")
        return f"Spatial layer order in the outlet bed: {not_measured(why)}."
    ld, oo = lo.get("lift_depth_m") or {}, lo.get("out_of_sequence_m") or {}
    q = oo.get("quantiles_m") or {}
    return (f"Spatial layer order: outlet bed Kendall tau {fmt(lo.get('bed_kendall_tau'))} "
            f"(inverted pairs {fmt(lo.get('inverted_pair_fraction'))}); lift depth mean "
            f"{fmt(ld.get('mean'), unit='m')}, p95 {fmt(ld.get('p95'), unit='m')}; "
            f"out-of-sequence length p50 {fmt(q.get('p50'), unit='m')}, p95 "
            f"{fmt(q.get('p95'), unit='m')} (quanta: scrumple "
            f"{fmt(lo.get('scrumple_length_m'), unit='m')}, U t_p/2 "
            f"{fmt(lo.get('plaiting_layer_length_m'), unit='m')}).")


def _tension_line(tn: dict) -> str:
    if tn.get("mean_N") is None:
        return f"Pull force: {not_measured(tn.get('reason', 'no pull force'))}."
    pf = tn.get("pillow_force_ratio") or {}
    peaks = (tn.get("peak_frequencies_hz") or [])[:4]
    line = (f"Pull force {fmt(tn.get('mean_N'), unit='N')}, std "
            f"{fmt(tn.get('std_N'), unit='N')}")
    line += ("; spectral peaks " + ", ".join(f"{x:.3g}" for x in peaks) + " Hz" if peaks
             else "; no spectral peak")
    if pf.get("ratio") is not None:
        line += (f"; in pillows / outside {fmt(pf.get('ratio'))} (shifted-events 5-95 %: "
                 f"{fmt(pf.get('null_p05'))}-{fmt(pf.get('null_p95'))})")
    return line + "."


PANELS = (  # (why there is no data or None, draw, which metrics)
    (_order_why, _order_panel, "layer_order"),
    (_lift_why, _lift_panel, "layer_order"),
    (_oos_why, _oos_panel, "layer_order"),
    (_tension_why, _tension_panel, "tension"),
)


def fig_dislocations(m: dict, out: Path) -> tuple[list[str], list[str], tuple[str, str] | None]:
    """Write the figure with the panels that have data (none: no figure, no section); returns
    (notes for the panels left out, summary lines, (section title, section html) or None)."""
    notes: list[str] = []
    drawn = []
    for why, draw, key in PANELS:
        obj = m.get(key) or {}
        reason = why(obj)
        if reason is None:
            drawn.append((draw, obj))
        else:
            notes.append(reason)
    lines = [_order_line(m.get("layer_order") or {}), _tension_line(m.get("tension") or {})]
    if not drawn:
        return notes, lines, None
    plt = mpl()
    cols = min(2, len(drawn))
    rows = (len(drawn) + 1) // 2
    fig, axs = plt.subplots(rows, cols, figsize=(5 * cols, 3.5 * rows), squeeze=False)
    for ax, (draw, obj) in zip(axs.flat, drawn, strict=False):
        draw(ax, obj)
    for ax in list(axs.flat)[len(drawn):]:
        ax.set_visible(False)  # an odd count leaves one cell: not an empty panel
    save_figure(fig, out / FIGURE)
    section = ("Dislocations: layer order, lift depth, pull-off tension",
               "<p>Panels with data among: order of laid time with depth (1: earliest-laid on "
               "top of the outlet bed, latest on top of the inlet); lift depth of pulled "
               "segments; out-of-sequence lengths (dashed lines the two quanta, dotted the "
               "distribution's peaks); the pull-force spectrum.</p>"
               + img(out / FIGURE, "layer order, lift depth, out-of-sequence lengths, tension"))
    return notes, lines, section
