"""Run pages of a report: one run file, or several side by side.

- one run file: a header (run file, scenario and its key dimensions, seed, status, jbox
  version and commit, when it ran, wall time), a note up front when the run is shorter than
  the box takes to fill (:mod:`plaiting.analysis.fill_time`), a summary in numbers, a box of
  definitions, then figures: snapshots of the box (:mod:`plaiting.report.snapshots`), bed
  tilt against time, the inner gap against time, bulk density (and packing fraction) along
  the centreline, the residence-time distribution and the layer-order offsets (see
  :mod:`plaiting.analysis.process` for each metric). A figure without data is left out and
  named in the notes, with the reason;
- several run files: a table of tilt statistics per run, and one run page per file.

The page pieces are in :mod:`plaiting.report.html`; which kind of report is written is
decided in :mod:`plaiting.report.cli`.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path

import numpy as np

from plaiting.analysis.run_metrics import stored_metrics
from plaiting.analysis.tilt_stats import tilt_stats
from plaiting.metrics import analyse_run
from plaiting.model1d.beside import profiles_beside
from plaiting.report import dislocation_figs
from plaiting.report.html import (
    Section,
    fmt,
    mpl,
    not_measured,
    page_html,
    save_figure,
    table_html,
    write_json,
)
from plaiting.report.page_head import DEFINITIONS, attr, fill_note, run_header
from plaiting.report.snapshots import fig_snapshots
from plaiting.scenario_stored import stored_tables, stored_text

RUN_ANALYSES = ["bed_tilt", "inner_gap", "density_profile", "residence", "layer_order"]
RUN_ANALYSES += [a for a in dislocation_figs.ANALYSES if a not in RUN_ANALYSES]


def _pct(v) -> str:
    """A fraction as a percentage: '63 %', '4.2 %', '0.31 %'."""
    if v is None or not math.isfinite(v):
        return "n/a"
    x = 100.0 * v
    return f"{x:.0f} %" if abs(x) >= 10 else f"{x:.2g} %"


# --- one run ---------------------------------------------------------------------------------

def run_metrics(path: Path, analyses: list[str] = RUN_ANALYSES) -> dict:
    """The run file's stored analysis when it covers ``analyses``, else computed now."""
    m = stored_metrics(path, analyses)
    return m if m is not None else analyse_run(path, analyses)


def _series(obj: dict, t_key: str, y_key: str) -> tuple[np.ndarray, np.ndarray]:
    t = obj.get(t_key) or []
    y = obj.get(y_key) or []
    n = min(len(t), len(y))
    to = np.array([math.nan if v is None else v for v in t[:n]], float)
    yo = np.array([math.nan if v is None else v for v in y[:n]], float)
    return to, yo


def _ylim_from_zero(ax, y: np.ndarray, floor: float) -> None:
    """A flat or small series keeps a readable axis: 0 to at least ``floor``."""
    top = float(np.nanmax(y)) if np.isfinite(y).any() else 0.0
    ax.set_ylim(0.0, max(1.15 * top, floor))


def fig_tilt(m: dict, out: Path, threshold: float) -> Section | str:
    """tilt.png, or the reason there is none."""
    bt = m.get("bed_tilt") or {}
    t, d = _series(bt, "deg_series_t", "deg_series")
    if not np.isfinite(d).any():
        return "bed tilt: " + bt.get("reason", "no outlet bed measured")
    plt = mpl()
    fig, ax = plt.subplots(figsize=(8, 2.8), layout="constrained")
    ax.plot(t, d, ".-", ms=3, lw=1)
    for s in (-threshold, threshold):
        ax.axhline(s, color="r", ls="--", lw=0.8)
    ax.axhline(0, color="0.5", lw=0.5)
    big = float(np.nanmax(np.abs(d)))
    lim = max(1.25 * big, 1.5 * threshold)
    ax.set_ylim(-lim, lim)
    ax.set_xlim(0, max(float(np.nanmax(t)), 1e-9))
    ax.set_ylabel("bed tilt (deg)\n+ outer side higher")
    ax.set_xlabel("time (s)")
    save_figure(fig, out / "tilt.png", tight=False)  # laid out by "constrained"
    return Section("Bed tilt", f"Measured in the frames with an outlet bed. Red dashed lines: "
                   f"±{threshold:g} deg, the threshold of the statistics above.",
                   out / "tilt.png", "bed tilt against time")


def fig_gap(m: dict, out: Path) -> Section | str:
    """gap.png (share of the inner wall in a gap, %; largest clearance, mm), or a reason."""
    ig = m.get("inner_gap") or {}
    t, fb = _series(ig, "series_t", "fraction_of_bend_series")
    _, mx = _series(ig, "series_t", "max_m_series")
    if not (np.isfinite(fb).any() or np.isfinite(mx).any()):
        return "inner gap: " + ig.get("reason", "no inner gap measured")
    plt = mpl()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 4.2), sharex=True, layout="constrained")
    a1.plot(t, 100 * fb, ".-", ms=3, lw=1)
    a1.set_ylim(-3, 103)
    a1.set_ylabel("inner wall of the bend\nin a gap (%)")
    a2.plot(t, 1e3 * mx, ".-", ms=3, lw=1, color="C1")
    _ylim_from_zero(a2, 1e3 * mx, 1.0)
    a2.set_ylabel("largest clearance\n(mm)")
    a2.set_xlabel("time (s)")
    save_figure(fig, out / "gap.png", tight=False)  # laid out by "constrained"
    cap = "Top: share of the bend's inner wall in a gap; bottom: the widest clearance."
    if ig.get("reason"):
        cap += f" Note: {ig['reason']}."
    return Section("Inner gap", cap, out / "gap.png", "inner gap against time")


def packing_scale(tow_attrs: dict, depth_m: float) -> float | None:
    """The no-void bulk density λ / (t c) (kg/m³) that packing fraction is measured against."""
    lam, t = tow_attrs.get("linear_density_kg_per_m"), tow_attrs.get("thickness_m")
    if not lam or not t or not depth_m:
        return None
    return float(lam) / (float(t) * float(depth_m))


def fig_density(m: dict, out: Path, rho_full: float | None,
                model: list[dict] | None = None) -> Section | str:
    """Bulk density along the centreline; ``model``: 1D profiles drawn over it
    (:func:`plaiting.model1d.beside.profiles_beside`)."""
    dp = m.get("density_profile") or {}
    if not dp.get("s_m"):
        return "density: " + dp.get("reason", "no density profile")
    plt = mpl()
    fig, ax = plt.subplots(figsize=(8, 3.0), layout="constrained")
    rho = np.array([math.nan if v is None else v for v in dp["kg_per_m3"]], float)
    ax.plot(dp["s_m"], rho, ".-", label="DEM")
    for prof, ls in zip(model or [], ("--", ":"), strict=False):
        ax.plot(prof["s_m"], prof["rho_kg_per_m3"], ls, color="C3", label=prof["label"])
    if model:
        ax.legend(fontsize=8, loc="upper left", frameon=False)
        rho = np.concatenate([rho, *[np.asarray(p["rho_kg_per_m3"], float) for p in model]])
    _ylim_from_zero(ax, rho, 1.0)
    for key, lab in (("bend_start_s_m", "bend starts"), ("outlet_start_s_m", "outlet starts")):
        if dp.get(key) is not None:
            ax.axvline(dp[key], color="0.5", ls=":")
            ax.text(dp[key], ax.get_ylim()[1], " " + lab, va="top", fontsize=8)
    if rho_full:
        sec = ax.secondary_yaxis("right", functions=(lambda r: r / rho_full,
                                                     lambda p: p * rho_full))
        sec.set_ylabel("packing fraction")
    ax.set_xlabel("distance along the centreline from the inlet top (m)")
    ax.set_ylabel("bulk density (kg/m³)")
    save_figure(fig, out / "density.png", tight=False)  # laid out by "constrained"
    cap = (f"Mean over t = {fmt(dp.get('t_from_s'))} to {fmt(dp.get('t_to_s'))} s."
           + (" Red: the 1D model's steady density (docs/model1d.md) for this run's scenario."
              if model else "")
           + (f" Right axis: packing fraction, density / {rho_full:.3g} kg/m³ (no voids)."
              if rho_full else ""))
    return Section("Density along the centreline", cap, out / "density.png",
                   "bulk density along the centreline")


def fig_residence(m: dict, out: Path) -> Section | str:
    rs = m.get("residence") or {}
    h = rs.get("histogram") or {}
    if not h.get("counts"):
        return "residence: " + rs.get("reason", "nothing pulled off")
    plt = mpl()
    fig, ax = plt.subplots(figsize=(8, 2.8), layout="constrained")
    e = np.array(h["edges_s"], float)
    ax.bar(e[:-1], h["counts"], width=np.diff(e), align="edge")
    if rs.get("mean_s") is not None:
        ax.axvline(rs["mean_s"], color="r", ls="--", lw=1)
    ax.set_xlabel("residence time (s)")
    ax.set_ylabel("segments")
    save_figure(fig, out / "residence.png", tight=False)  # laid out by "constrained"
    return Section("Residence time", f"Segments pulled off, by the time they spent in the box; "
                   f"red dashed line: the mean, {fmt(rs.get('mean_s'), unit='s')}.",
                   out / "residence.png", "residence-time distribution")


def fig_order(m: dict, out: Path) -> Section | str:
    lo = m.get("layer_order") or {}
    oh = lo.get("offset_histogram") or {}
    if not (oh.get("counts") and sum(oh["counts"])):
        return "layer order: " + (lo.get("reason") or ("no tow pulled off" if not
                                  lo.get("n_pulled") else "every block pulled in order"))
    plt = mpl()
    fig, ax = plt.subplots(figsize=(8, 2.8), layout="constrained")
    e = np.array(oh["edges_m"], float)
    ax.bar(e[:-1], oh["counts"], width=np.diff(e), align="edge")
    ax.set_xscale("log")
    ax.set_xlabel("|layer-order offset| (m of tow)")
    ax.set_ylabel("blocks")
    save_figure(fig, out / "order.png", tight=False)  # laid out by "constrained"
    return Section("Layer order", f"{lo.get('n_dislocations', 0)} out-of-order blocks; Kendall "
                   f"tau {fmt(lo.get('kendall_tau'))}. Offsets near the scrumple length mean "
                   "folds pulled out of turn, near the plaiting layer length whole layers.",
                   out / "order.png", "layer-order offsets")


def run_summary(m: dict, ts: dict, f_attrs: dict, rho_full: float | None) -> list[str]:
    mb, bt, ig, rs, lo, dp = (m.get(k) or {} for k in (
        "mass_balance", "bed_tilt", "inner_gap", "residence", "layer_order", "density_profile"))
    run = m.get("run") or {}
    lines = [
        f"Status {f_attrs.get('status')}: {fmt(run.get('sim_time_s'))} s simulated in "
        f"{fmt(run.get('wall_s'))} s wall; {fmt(mb.get('emitted_m'))} m of tow laid, "
        f"{fmt(mb.get('in_box_m'))} m in the box, {fmt(mb.get('pulled_m'))} m pulled off.",
    ]
    if ts["mean_deg"] is not None:
        first = ts["first_exceed_s"]
        lines.append(
            f"Bed tilt (measured in {ts['n_frames']:.0f} frames, the first at t = "
            f"{fmt(ts['bed_from_s'])} s): mean {fmt(ts['mean_deg'])} deg, "
            f"mean |tilt| {fmt(ts['abs_mean_deg'])} deg, std {fmt(ts['std_deg'])} deg, "
            f"largest |tilt| {fmt(ts['abs_max_deg'])} deg; beyond ±{ts['threshold_deg']:g} "
            f"deg in {100 * ts['frac_beyond']:.0f} % of those frames"
            + (f", first at t = {first:.1f} s." if first is not None else ", never."))
    else:
        lines.append("Bed tilt: " + not_measured("no outlet bed: " + bt.get(
            "reason", "run too short")) + ".")
    if ig.get("fraction_of_bend") is not None:
        mx = ig.get("max_m")
        clear = fmt(1e3 * mx, unit="mm") if mx is not None else "n/a"
        lines.append(f"Inner gap: {_pct(ig.get('fraction_of_bend'))} of the bend's inner wall "
                     f"on average, largest clearance {clear}.")
    elif ig:
        lines.append("Inner gap: " + not_measured(ig.get("reason", "no frame to measure in"))
                     + ".")
    if dp.get("bottom_kg_per_m3") is not None:
        rho = dp["bottom_kg_per_m3"]
        phi = f", packing fraction {rho / rho_full:.2f}" if rho_full else ""
        lines.append(f"Bulk density at the bottom of the J: {rho:.3g} kg/m³{phi}.")
    if rs.get("n"):
        lines.append(f"Residence: mean {fmt(rs.get('mean_s'), unit='s')}, std "
                     f"{fmt(rs.get('std_s'), unit='s')} over {rs.get('n', 0)} pulled segments; "
                     f"layer order: Kendall tau {fmt(lo.get('kendall_tau'))}, "
                     f"{_pct(lo.get('out_of_sequence_fraction'))} out of sequence.")
    elif rs:
        lines.append("Residence and layer order: "
                     + not_measured(rs.get("reason", "nothing pulled off")) + ".")
    return lines



def write_run_report(path: Path, out: Path, threshold: float, times: list[float] | None
                     ) -> dict:
    import h5py

    m = run_metrics(path)
    with h5py.File(path, "r") as f:
        attrs = {k: attr(f, k) for k in ("status", "seed", "stop_reason", "wall_s", "steps")
                 if k in f.attrs}
        scenario = stored_tables(f.attrs)
        snap, snap_note = fig_snapshots(f, out, times, scenario)
        header = run_header(path, f, scenario)
        up_front = fill_note(f, scenario, m)
        model = profiles_beside(stored_text(f.attrs), m.get("density_profile") or {})
        rho_full = packing_scale(dict(f["tow"].attrs), float(f["geometry"].attrs.get(
            "depth_m", 0.0))) if "tow" in f and "geometry" in f else None
    bt = m.get("bed_tilt") or {}
    ts = tilt_stats(bt.get("deg_series_t") or [], bt.get("deg_series") or [], threshold)
    sections = [Section("Box snapshots", "Tow segments coloured by the time they were laid; "
                        "walls in black; axes and scale bar in metres.", out / "snapshots.png",
                        "box snapshots")]
    notes = [snap_note] if snap_note else []
    for got in (fig_tilt(m, out, threshold), fig_gap(m, out), fig_density(m, out, rho_full, model),
                fig_residence(m, out), fig_order(m, out)):
        if isinstance(got, Section):
            sections.append(got)
        else:
            notes.append(got)
    d_notes, d_lines, d_section = dislocation_figs.fig_dislocations(m, out)
    if d_section is not None:  # at least one panel has data, and only those are drawn
        sections.append(Section(d_section[0], html=d_section[1]))
    notes += d_notes
    if notes:
        notes = [n.replace(": not measured: ", ": ") for n in notes]
        notes = ["Not shown, no data yet: " + "; ".join(notes) + "."]
    summary = run_summary(m, ts, attrs, rho_full) + d_lines
    figs = [s.image.name for s in sections if s.image is not None]
    if d_section is not None:
        figs.append(dislocation_figs.FIGURE)
    numbers = {"file": str(path), "attrs": attrs, "header": dict(header), "fill_note": up_front,
               "tilt_stats": ts, "snapshots": snap, "packing_scale_kg_per_m3": rho_full,
               "metrics": m}
    write_json(out / "report.json", numbers)
    (out / "index.html").write_text(page_html(
        f"jbox run report: {path.name}", summary, sections, notes, header=header,
        definitions=DEFINITIONS, fill_note=up_front))
    return {"kind": "run", "index": str(out / "index.html"), "n_figures": len(figs),
            "figures": figs, "summary": summary, "notes": notes, "fill_note": up_front}


# --- several runs ----------------------------------------------------------------------------

def write_runs_report(paths: list[Path], out: Path, threshold: float,
                      times: list[float] | None) -> dict:
    rows, per = [], []
    n_fig = 0
    for i, p in enumerate(paths):
        sub = out / f"run_{i:03d}"
        sub.mkdir(exist_ok=True)
        info = write_run_report(p, sub, threshold, times)
        n_fig += info["n_figures"]
        ts = json.loads((sub / "report.json").read_text())["tilt_stats"]
        per.append({"file": str(p), "page": f"{sub.name}/index.html", "tilt_stats": ts})
        rows.append([p.name, fmt(ts["mean_deg"]), fmt(ts["abs_mean_deg"]), fmt(ts["std_deg"]),
                     fmt(ts["frac_beyond"]), fmt(ts["first_exceed_s"])])
    links = "<ul>" + "".join(f"<li><a href='{r['page']}'>{html.escape(Path(r['file']).name)}"
                             "</a></li>" for r in per) + "</ul>"
    have = [r["tilt_stats"]["abs_mean_deg"] for r in per
            if r["tilt_stats"]["abs_mean_deg"] is not None]
    summary = [f"{len(paths)} runs; {len(have)} with an outlet bed"
               + (f": mean |tilt| from {min(have):.2f} to {max(have):.2f} deg." if have else ".")]
    sections = [("Tilt statistics per run", table_html(
        ["run", "mean tilt (deg)", "mean |tilt| (deg)", "std (deg)",
         f"fraction > {threshold:g} deg", "first exceedance (s)"], rows)), ("Run pages", links)]
    write_json(out / "report.json", {"threshold_deg": threshold, "runs": per})
    (out / "index.html").write_text(page_html("jbox report: several runs", summary, sections))
    return {"kind": "runs", "index": str(out / "index.html"), "n_figures": n_fig,
            "summary": summary}


def check_run_file(p: Path) -> None:
    """Refuse (RunFileError, exit 2) a run file that is not whole and readable."""
    from dem.io.reader import open_run

    open_run(str(p)).close()


__all__ = ["write_run_report", "write_runs_report", "run_metrics", "check_run_file"]
