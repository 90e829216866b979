"""A ledger entry: what one finished run of a sweep gave, small enough to commit.

An entry is one JSON object (``ledger_version`` 1), built by :func:`build_entry` from a
complete run file and its metrics, so that everything a sweep report or a tilt study needs
survives the run file being deleted:

- identity: ``name`` (the run's sweep point and seed, as its run file's stem), ``index``,
  ``params`` (the swept values), ``seed``, ``overrides`` and ``scenario_sha256``: the SHA-256
  of the validated scenario text the run file stores (``scenario_toml``, every default
  filled in), so two runs match only if they ran the same scenario; ``start_state_sha256``:
  the SHA-256 of the packed state file the run started from ('' when it started empty), as
  its run file records it;
- what ran: ``status``, ``stop_reason``, ``steps``, ``sim_time_s``, ``wall_s`` (the run's own
  wall time), ``run_file`` (its name in the sweep folder; it may be gone);
- ``fingerprint``: the trajectory fingerprint of the code that made the run
  (:mod:`plaiting.sweep.fingerprint`), or None with ``fingerprint_note`` when that code is not
  known (a run file made by another version, entered later);
- ``provenance``: the run file's ``versions`` (jbox, git commit, every library, python,
  platform, command, when) and who entered it (jbox and commit, when);
- ``analyses``: the analysers asked for; ``metrics``: the result of
  :func:`plaiting.metrics.analyse_run` (the keys of ``jbox analyse --json``)
  without the per-frame series moved to ``series``;
- ``series`` (per frame; units in the names): ``bed_tilt`` (``t_s``, ``deg``, ``height_m``:
  tilt and level of the outlet bed, NaN -> null where none is measured), ``inner_gap``
  (``t_s``, ``fraction_of_outlet``, ``fraction_of_bend``, ``max_m``), ``frames`` (``t_s`` of
  every frame; over the interval up to each frame: mean ``pull_force_N`` and
  ``nip_speed_m_per_s`` from the pulled length; at the frame: ``arm_x_m``, ``n_segments`` and,
  where the run file has the walls' load, ``<part>_normal_N`` and ``<part>_shear_N``),
  and the controllers' logs as the run file holds them (``level_control``: time, level, nip
  speed; ``controller``: time, measured tilt, speed ratio) where the run had them, and
  ``bed_budget`` (per interval between frames, from entries made by this version on: the
  outlet bed's rise, lift and mid-line crossing by half, :mod:`plaiting.analysis.bed_budget`).

:func:`entry_row` turns an entry into a row of the sweep's summary table.
"""

from __future__ import annotations

import hashlib
import math
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from plaiting.jsonsafe import float_list, json_safe

LEDGER_VERSION = 1
# metric paths moved into entry["series"][group][name]
MOVED_SERIES = {
    ("bed_tilt", "deg_series_t"): ("bed_tilt", "t_s"),
    ("bed_tilt", "deg_series"): ("bed_tilt", "deg"),
    ("bed_tilt", "height_series_m"): ("bed_tilt", "height_m"),
    ("inner_gap", "series_t"): ("inner_gap", "t_s"),
    ("inner_gap", "fraction_of_outlet_series"): ("inner_gap", "fraction_of_outlet"),
    ("inner_gap", "fraction_of_bend_series"): ("inner_gap", "fraction_of_bend"),
    ("inner_gap", "max_m_series"): ("inner_gap", "max_m"),
}
CONTROL_TABLES = ("level_control", "controller")
# provenance keys that say nothing about the code (compared when a run file is entered later)
NOT_CODE = ("command_line", "created_utc", "platform")


def scenario_digest(text: str) -> str:
    """SHA-256 (hex) of a stored scenario's text."""
    return hashlib.sha256(text.encode()).hexdigest()


def canonical_digest(text: str) -> str:
    """SHA-256 (hex) of a stored scenario with every key at its default left out (and the
    sections that leave empty): two texts have the same canonical digest exactly when
    :func:`plaiting.scenario_stored.scenario_difference` finds none, so a scenario stored by a
    version that knew more keys (at their defaults) is the same scenario."""
    import json

    from plaiting.scenario_stored import section_defaults, stored_scenario_tables

    out = {}
    for sec, table in stored_scenario_tables(text).items():
        if not isinstance(table, dict):
            out[sec] = table
            continue
        d = section_defaults(sec)
        kept = {k: v for k, v in table.items() if not (k in d and v == d[k])}
        if kept:
            out[sec] = kept
    return hashlib.sha256(json.dumps(out, sort_keys=True, default=str).encode()).hexdigest()


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def stopped_by_guard(attrs: dict) -> bool:
    """Whether a run ended on a stability guard (``attrs``: its run file's ``status`` and
    ``stop_reason``): the box overfilled, the tow escaped, the solver blew up. The same code,
    scenario and seed stop there again, so the stop is the run's outcome, to be entered as
    it is. An interrupted or killed run, or one that failed on anything else (a full disk),
    is not."""
    return attrs.get("status") == "failed" and "stability guard '" in str(
        attrs.get("stop_reason") or "")


def done_run(ident: dict | None) -> bool:
    """Whether a run file (its :func:`run_identity`) holds a finished run: complete, or
    stopped by a guard (:func:`stopped_by_guard`)."""
    return ident is not None and (ident["status"] == "complete" or stopped_by_guard(ident))


def run_identity(path: str | Path) -> dict | None:
    """``{'status', 'stop_reason', 'scenario_sha256', 'seed', 'start_state_sha256',
    'versions'}`` of a run file ('' for a run started empty); None when it is
    missing or cannot be read (a half-written file, not HDF5)."""
    import json

    import h5py

    p = Path(path)
    if not p.is_file():
        return None
    try:
        with h5py.File(p, "r") as f:
            a = f.attrs
            try:
                vers = json.loads(_text(a.get("versions", "{}")))
            except ValueError:
                vers = {}
            return {"status": _text(a.get("status", "")),
                    "stop_reason": _text(a.get("stop_reason", "")),
                    "scenario_sha256": scenario_digest(_text(a.get("scenario_toml", ""))),
                    "seed": int(a["seed"]) if "seed" in a else None,
                    "start_state_sha256": _text(a.get("start_state_sha256", "")),
                    "versions": vers, "scenario_toml": _text(a.get("scenario_toml", ""))}
    except (OSError, KeyError, ValueError):
        return None


def same_code(made_by: dict, now: dict) -> bool:
    """Whether two ``versions`` dicts name the same jbox, commit and libraries."""
    keys = (set(made_by) | set(now)) - set(NOT_CODE)
    return bool(made_by.get("git_commit")) and all(made_by.get(k) == now.get(k) for k in keys)


def step_at_frames(series_t_s: np.ndarray, frame_t_s: np.ndarray) -> np.ndarray:
    """Index (F,) of the logged step at (or just before) each frame time; frames are written
    after their step."""
    return np.clip(np.searchsorted(series_t_s, frame_t_s + 1e-9, side="right") - 1, 0,
                   len(series_t_s) - 1)


def frame_series(f) -> dict:
    """Per-frame pull force, nip speed, arm position, segment count and the walls' load of
    an open run file.

    The run loop logs ``/series`` every step; a frame's pull force is the mean over the steps
    since the previous frame (N), its nip speed the pulled length over that time (m/s). The
    walls' load, where the file has it (``/frames/wall_load_N``): ``<part>_normal_N`` and
    ``<part>_shear_N`` of each wall part at the frame's step (:mod:`dem.wall_load`).
    """
    from dem.io.runfile import read_wall_load

    t_fr = f["frames/time_s"][:].astype(np.float64)
    out = {"t_s": float_list(t_fr)}
    for part, load in (read_wall_load(f) or {}).items():
        out[f"{part}_normal_N"] = float_list(load[:, 0])
        out[f"{part}_shear_N"] = float_list(load[:, 1])
    s = f["series"] if "series" in f else None
    if s is None or "time_s" not in s or not len(t_fr) or not s["time_s"].shape[0]:
        return out
    t = s["time_s"][:]
    k = step_at_frames(t, t_fr)
    lo = np.concatenate([[0], k[:-1] + 1])
    if "pull_force_N" in s:
        c = np.concatenate([[0.0], np.cumsum(s["pull_force_N"][:].astype(np.float64))])
        n = np.maximum(k + 1 - lo, 1)
        out["pull_force_N"] = float_list((c[k + 1] - c[lo]) / n)
    if "pulled_m" in s:
        pulled = s["pulled_m"][:].astype(np.float64)
        t0 = np.concatenate([[0.0], t[k[:-1]]])
        p0 = np.concatenate([[0.0], pulled[k[:-1]]])
        dt = t[k] - t0
        with np.errstate(invalid="ignore", divide="ignore"):
            out["nip_speed_m_per_s"] = float_list(np.where(dt > 0, (pulled[k] - p0) / dt,
                                                           np.nan))
    for name in ("arm_x_m", "n_segments"):
        if name in s:
            out[name] = float_list(s[name][:][k])
    return out


def _tables(f) -> dict:
    out = {}
    for name in CONTROL_TABLES:
        if name in f and hasattr(f[name], "keys"):
            out[name] = {k: float_list(f[name][k][:]) for k in f[name]
                         if getattr(f[name][k], "ndim", 0) == 1}
    return out


def split_series(metrics: dict) -> tuple[dict, dict]:
    """``metrics`` without the per-frame series of :data:`MOVED_SERIES`, and those series
    grouped as ``{group: {name: list}}``."""
    kept = {k: (dict(v) if isinstance(v, dict) else v) for k, v in metrics.items()}
    series: dict[str, dict] = {}
    for (sec, key), (group, name) in MOVED_SERIES.items():
        sect = kept.get(sec)
        if isinstance(sect, dict) and key in sect:
            val = sect.pop(key)
            series.setdefault(group, {})[name] = val if val is not None else []
    return kept, series


def build_entry(spec, run_path: str | Path, metrics: dict, analyses: list[str], *,
                fingerprint: str | None, fingerprint_note: str = "") -> dict:
    """The ledger entry of the complete run file at ``run_path`` (see the module docstring).

    ``spec``: the run's :class:`~plaiting.sweep.plan.RunSpec`; ``metrics``: its
    ``analyse_run`` result (with ``bed_budget`` among them its budget series is taken from
    there, without it read from the file again; either way not kept in ``metrics``);
    ``fingerprint``: of the code that made the run (None: unknown, said in
    ``fingerprint_note``).
    """
    import json

    import h5py

    from plaiting.analysis.bed_budget import as_lists, run_file_series
    from plaiting.provenance import git_commit, jbox_version

    p = Path(run_path)
    with h5py.File(p, "r") as f:
        a = f.attrs
        stored = _text(a.get("scenario_toml", ""))
        try:
            made_by = json.loads(_text(a.get("versions", "{}")))
        except ValueError:
            made_by = {}
        kept, series = split_series(metrics)
        series["frames"] = frame_series(f)
        series.update(_tables(f))
        # the process analysers' one-pass budget where the metrics carry it, else the frames
        budget = kept.pop("bed_budget", None)
        series["bed_budget"] = as_lists(
            budget["series"] if isinstance(budget, dict) and budget.get("series") is not None
            else run_file_series(f))
        run = metrics.get("run") or {}
        entry = {
            "ledger_version": LEDGER_VERSION,
            "name": spec.name, "index": spec.index, "params": dict(spec.params),
            "seed": int(a.get("seed", spec.seed)), "overrides": list(spec.overrides),
            "scenario_sha256": scenario_digest(stored),
            "scenario_toml": stored,  # to tell a newer version's keys at their defaults
            "start_state_sha256": _text(a.get("start_state_sha256", "")),
            "status": _text(a.get("status", "")), "stop_reason": _text(a.get("stop_reason", "")),
            "steps": int(a.get("steps", 0)), "sim_time_s": run.get("sim_time_s"),
            "wall_s": float(a.get("wall_s", math.nan)), "run_file": p.name,
            "fingerprint": fingerprint, "fingerprint_note": fingerprint_note,
            "provenance": {"run": made_by,
                           "entered_by": {"jbox": jbox_version(), "git_commit": git_commit() or "",
                                          "utc": datetime.now(UTC).isoformat(timespec="seconds")}},
            "analyses": list(analyses),
            "metrics": kept,
            "series": series,
        }
    return json_safe(entry)


def entry_tilt(entry: dict) -> tuple[list, list]:
    """(t_s, deg) of an entry's bed-tilt series (empty lists when it has none)."""
    bt = (entry.get("series") or {}).get("bed_tilt") or {}
    return list(bt.get("t_s") or []), list(bt.get("deg") or [])


def entry_metrics(entry: dict) -> dict:
    """An entry's metrics with the moved series put back (the ``analyse_run`` result)."""
    m = {k: (dict(v) if isinstance(v, dict) else v) for k, v in (entry.get("metrics") or {}
                                                                   ).items()}
    ser = entry.get("series") or {}
    for (sec, key), (group, name) in MOVED_SERIES.items():
        if isinstance(m.get(sec), dict) and name in (ser.get(group) or {}):
            m[sec][key] = ser[group][name]
    return m


__all__ = ["LEDGER_VERSION", "build_entry", "scenario_digest", "canonical_digest",
           "run_identity", "same_code", "frame_series", "step_at_frames", "split_series",
           "entry_tilt", "entry_metrics", "MOVED_SERIES", "stopped_by_guard", "done_run"]
