"""Where a sweep report's runs come from: the results ledger, or an old sweep folder's files.

The sweep report (:mod:`plaiting.report.sweep_pages`) works on a list of run dicts (``name``,
``seed``, ``status``, ``error``, ``wall_s``, ``params``, the bed-tilt series ``t`` and
``deg``, and their ``tilt`` statistics at the report's threshold). Two sources make them:

- :func:`runs_from_ledger`: a ledger folder alone (:mod:`plaiting.sweep.ledger`), no run file
  needed. Every run the ledger's plan names is listed: ``complete`` when its entry matches
  the planned scenario digest and seed and this code's trajectory fingerprint; ``stale``
  when the fingerprint differs (left out of the statistics unless ``include_stale``, where it
  counts as complete and is named); ``stopped`` when its entry is a run a stability guard
  stopped (its outcome: named in a note, left out of the statistics); ``differs`` when the
  entry ran another scenario or seed; ``missing`` when there is no entry. Entries the plan
  does not name are named in a note.
- :func:`runs_from_folder`: a sweep folder written before the ledger (summary table + run
  files; the tilt series from each run file's stored analysis, analysed now when absent).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from plaiting.analysis.run_metrics import stored_metrics
from plaiting.analysis.tilt_stats import tilt_stats
from plaiting.metrics import analyse_run
from plaiting.sweep.runner import SWEEP_JSON, read_summary


def _num(v):
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v
    return v


def _run(name, seed, status, params, threshold, *, error="", wall_s=None, t=(), deg=(),
         reason=None, from_s: float | None = None) -> dict:
    t, deg = list(t), list(deg)
    if from_s is not None:  # the statistics' window: a fork's frames before it are its parent's
        kept = [(a, b) for a, b in zip(t, deg, strict=True) if a >= from_s - 1e-9]
        t, deg = [a for a, _ in kept], [b for _, b in kept]
    return {"name": name, "seed": seed, "status": status, "error": error,
            "wall_s": _num(wall_s) if wall_s is not None else float("nan"), "params": params,
            "t": t, "deg": deg, "tilt": tilt_stats(t, deg, threshold), "reason": reason}


def _planned_run(e: dict, p: dict) -> bool:
    """Whether entry ``e`` is the run plan row ``p`` names: the same scenario digest, seed
    and start state, or, as the sweep itself judges it, a scenario text that differs only
    by keys at their defaults (the plan's canonical digest, where the plan records one)."""
    from plaiting.sweep.entry import canonical_digest
    from plaiting.sweep.ledger import identity_of

    have = identity_of(e["scenario_sha256"], e["seed"], e.get("start_state_sha256", ""))
    want = identity_of(p.get("scenario_sha256"), p["seed"], p.get("start_state_sha256", ""))
    if have == want:
        return True
    canon = p.get("scenario_canonical_sha256")
    return bool(canon) and have[1:] == want[1:] and bool(e.get("scenario_toml")) and \
        canonical_digest(e["scenario_toml"]) == canon


def runs_from_ledger(ledger: Path, threshold: float, include_stale: bool = False,
                     from_s: float | None = None
                     ) -> tuple[list[dict], list[str], dict, list[str]]:
    """(runs, parameter keys, plan info, notes) of a ledger folder; see the module docstring.
    ``from_s``: the tilt statistics over the frames at t >= from_s (s) only."""
    from plaiting.sweep.entry import entry_tilt
    from plaiting.sweep.fingerprint import current_fingerprint
    from plaiting.sweep.ledger import read_ledger

    info, entries, bad = read_ledger(ledger)
    keys = list(info.get("parameters") or [])
    planned = info.get("runs") or [{"name": e["name"], "seed": e["seed"],
                                     "params": e.get("params") or {},
                                     "scenario_sha256": e["scenario_sha256"]}
                                    for e in sorted(entries.values(),
                                                    key=lambda e: e.get("index", 0))]
    if not keys and planned:
        keys = list(planned[0].get("params") or {})
    fp = current_fingerprint()
    runs, stale, notes, stopped = [], [], [], []
    for p in planned:
        params = {k: (p.get("params") or {}).get(k) for k in keys}
        e = entries.get(p["name"])
        if e is None:
            why = bad.get(f"{p['name']}.json", "no ledger entry")
            runs.append(_run(p["name"], p["seed"], "missing", params, threshold, error=why))
            continue
        if not _planned_run(e, p):
            runs.append(_run(p["name"], p["seed"], "differs", params, threshold,
                             error="its entry ran another scenario, seed or start state "
                             "than the plan",
                             wall_s=e.get("wall_s")))
            continue
        if e.get("status") not in (None, "", "complete"):  # a guard stopped it: its outcome
            why = str(e.get("stop_reason") or e.get("status"))
            runs.append(_run(p["name"], p["seed"], "stopped", params, threshold, error=why,
                             wall_s=e.get("wall_s")))
            stopped.append(f"{p['name']} at {float(e.get('sim_time_s') or 0):g} s: {why[:160]}")
            continue
        is_stale = e.get("fingerprint") != fp
        if is_stale:
            stale.append(p["name"])
        t, deg = entry_tilt(e)
        reason = ((e.get("metrics") or {}).get("bed_tilt") or {}).get("reason")
        runs.append(_run(p["name"], p["seed"],
                         "stale" if is_stale and not include_stale else "complete", params,
                         threshold, error="stale: made by code with another trajectory "
                         "fingerprint" if is_stale else "",
                         wall_s=e.get("wall_s"), t=t, deg=deg, reason=reason,
                         from_s=from_s))
    if from_s is not None:
        notes.append(f"Tilt statistics over the frames at t >= {from_s:g} s (--from).")
    if stale:
        notes.append(f"{len(stale)} entries are stale (made by code whose trajectory "
                     f"fingerprint differs from this code's {fp}): "
                     + ", ".join(stale[:20]) + (" ..." if len(stale) > 20 else "")
                     + ("; counted in the statistics (--include-stale)." if include_stale
                        else "; left out of the statistics (--include-stale counts them)."))
    if stopped:
        notes.append(f"{len(stopped)} runs stopped before their end (a stability guard; "
                     "entered as their outcome, left out of the statistics): "
                     + "; ".join(stopped[:10]) + (" ..." if len(stopped) > 10 else ""))
    differs = [r["name"] for r in runs if r["status"] == "differs"]
    if differs:
        notes.append(f"{len(differs)} entries ran another scenario, seed or start state than "
                     "the plan and are left out (jbox sweep --check says what differs): "
                     + ", ".join(differs[:20]) + (" ..." if len(differs) > 20 else ""))
    extra = sorted(set(entries) - {p["name"] for p in planned})
    if extra:
        notes.append(f"{len(extra)} ledger entries are not in the sweep plan and are left out: "
                     + ", ".join(extra[:20]) + (" ..." if len(extra) > 20 else ""))
    if bad:
        notes.append("Unreadable ledger files: " + ", ".join(f"{k} ({v})" for k, v in
                                                              sorted(bad.items())))
    info = {**info, "ledger": str(ledger), "fingerprint": fp}
    return runs, keys, info, notes


def complete_entries(runs: list[dict], ledger: Path) -> list[tuple[dict, dict]]:
    """(run, entry) of every ``complete`` run of :func:`runs_from_ledger`'s list, in the plan's
    order, with the ledger entry it came from."""
    from plaiting.sweep.ledger import read_ledger

    _, entries, _ = read_ledger(ledger)
    return [(r, entries[r["name"]]) for r in runs
            if r["status"] == "complete" and r["name"] in entries]


def _tilt_series(path: Path) -> tuple[list, list, str | None]:
    """(t, deg, reason) of a run file's bed tilt: its stored analysis while that matches the
    file (:func:`plaiting.analysis.run_metrics.stored_metrics`), else analysed now."""
    from dem.io.reader import RunFileError

    bt = (stored_metrics(path, ["bed_tilt"]) or {}).get("bed_tilt")
    if bt is None:
        try:
            bt = analyse_run(path, ["bed_tilt"]).get("bed_tilt", {})
        except RunFileError as exc:
            return [], [], f"unreadable run file ({exc.what})"

    def nums(v):
        return [math.nan if x is None else x for x in (v or [])]

    return nums(bt.get("deg_series_t")), nums(bt.get("deg_series")), bt.get("reason")


def runs_from_folder(d: Path, threshold: float, from_s: float | None = None
                     ) -> tuple[list[dict], list[str], dict, list[str]]:
    """(runs, parameter keys, plan info, notes) of a sweep folder without a ledger
    (``from_s`` as in :func:`runs_from_ledger`)."""
    rows = read_summary(d)
    info = json.loads((d / SWEEP_JSON).read_text()) if (d / SWEEP_JSON).exists() else {}
    keys = info.get("parameters") or [c[len("param."):] for c in (rows[0] if rows else {})
                                      if c.startswith("param.")]
    runs = []
    for r in rows:
        params = {k: _num(r.get(f"param.{k}")) for k in keys}
        t, deg, reason = [], [], None
        if r.get("status") == "complete":
            t, deg, reason = _tilt_series(d / str(r.get("file")))
        runs.append(_run(r.get("name"), _num(r.get("seed")), r.get("status"), params,
                         threshold, error=r.get("error") or "", wall_s=r.get("wall_s"),
                         t=t, deg=deg, reason=reason, from_s=from_s))
    notes = ["Read from the sweep folder's run files (it has no ledger)."]
    if from_s is not None:
        notes.append(f"Tilt statistics over the frames at t >= {from_s:g} s (--from).")
    return runs, keys, info, notes


__all__ = ["runs_from_ledger", "runs_from_folder"]
