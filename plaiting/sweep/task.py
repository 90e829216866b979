"""One run of a sweep, in its worker: decide, run or resume, analyse, enter.

:func:`run_one` is what a sweep submits per run (:mod:`plaiting.sweep.runner` plans and
schedules; this module holds what happens inside the task). It asks again, holding the run's
writer lock (:mod:`dem.io.lock`), whether the run was entered since the plan was made; runs
it from the start or goes on from its checkpoint (:func:`resumable`); analyses the complete
file through :func:`plaiting.metrics.analyse_run` (the run file is only read; the bed budget
in the same pass over its frames) and writes its ledger entry (:mod:`plaiting.sweep.entry`)
atomically. A run's own failure is data: its row says ``status = 'failed'`` and ``error``.
Rows are the summary table's (:mod:`plaiting.sweep.summary`): :func:`base_row` for a run
not yet done, :func:`entry_row` from a ledger entry.
"""

from __future__ import annotations

import logging
import math
import os
import time
import traceback
from pathlib import Path

from plaiting.metrics import analyse_run
from plaiting.sweep.plan import RunSpec
from plaiting.sweep.summary import flatten

log = logging.getLogger("jbox")


def file_status(path: Path) -> str:
    """The run file's status attr; 'missing' or 'unreadable' when there is none."""
    import h5py

    if not path.exists():
        return "missing"
    try:
        with h5py.File(path, "r") as f:
            s = f.attrs.get("status", "unreadable")
            return s.decode() if isinstance(s, bytes) else str(s)
    except OSError:
        return "unreadable"


def file_state(path: Path) -> dict:
    """``status``, ``wall_s`` and ``stop_reason`` of a run file (what
    :func:`plaiting.sweep.entry.stopped_by_guard` reads)."""
    return {"status": file_status(path), **file_attrs(path)}


def file_attrs(path: Path) -> dict:
    import h5py

    try:
        with h5py.File(path, "r") as f:
            return {"wall_s": float(f.attrs.get("wall_s", math.nan)),
                    "stop_reason": str(f.attrs.get("stop_reason", ""))}
    except OSError:
        return {"wall_s": math.nan, "stop_reason": ""}


def resumable(path: Path, spec: RunSpec) -> bool:
    """Whether the run stopped part-way (killed: ``.partial``; interrupted: status
    ``interrupted``) with a checkpoint that ``jbox resume`` accepts (its identity and the
    frames it was made after), holding this run's planned scenario and seed: then the sweep
    goes on from the checkpoint instead of starting the run again."""
    from dem.io.reader import open_run
    from plaiting.provenance import versions
    from plaiting.scenario_stored import scenario_difference, stored_text
    from plaiting.sim import checkpoint
    from plaiting.sweep.entry import scenario_digest

    ck = Path(checkpoint.ckpt_path(str(path)))
    part = Path(str(path) + ".partial")
    src = part if part.exists() else path
    if not ck.exists() or not src.exists():
        return False
    try:
        with open_run(str(src)) as f:
            if src == path and f.attrs.get("status") != "interrupted":
                return False
            text = stored_text(f.attrs)
            if spec.scenario_sha256 and scenario_digest(text) != spec.scenario_sha256 and \
                    scenario_difference(text, spec.scenario_toml) is not None:
                return False  # another scenario, not only keys added since at defaults
            if int(f.attrs.get("seed", -1)) != spec.seed:
                return False
            checkpoint.check_identity(str(path), f, versions())
    except Exception:  # anything not resumable is run again from the start
        return False
    return True


def remove_run_files(path: Path) -> None:
    for p in (path, Path(str(path) + ".partial"), Path(str(path) + ".ckpt")):
        if p.exists():
            p.unlink()


def _mode_now(spec: RunSpec, mode: str, out_dir: str, ledger: str | None) -> str:
    """The task's mode asked again when it starts: the plan was made before the workers
    began, so the run may have been entered since (by a worker Dask took for lost and
    restarted, or by another sweep on the same folder): ``'ledger'`` when its entry is now
    valid, ``'file'`` when a complete run file of the planned run now exists, else
    ``mode``."""
    if not ledger:
        return mode
    from plaiting.sweep.fingerprint import current_fingerprint
    from plaiting.sweep.ledger import classify_one

    state = classify_one(spec, Path(ledger), Path(out_dir), current_fingerprint()).state
    if state in ("valid", "recorded"):
        log.info(f"{spec.name}: finished since the sweep was planned ({state}): not run again")
        return "ledger" if state == "valid" else "file"
    return mode


def _run_or_resume(base: str, spec: RunSpec, path: Path) -> bool:
    """Run ``spec`` into ``path``, going on from its checkpoint where :func:`resumable`
    says it can (returns True then), else from the start (replacing any file of its name)."""
    if resumable(path, spec):  # a stopped sweep loses no finished checkpoint
        from plaiting.sim.run_loop import resume

        log.info(f"{spec.name}: resuming from its checkpoint")
        resume(str(path))
        return True
    from plaiting.scenario import load
    from plaiting.sim.model import compile_model
    from plaiting.sim.run_loop import execute

    remove_run_files(path)
    execute(compile_model(load(base, list(spec.overrides))), str(path))
    return False


def _fingerprint_of_code(made_by: dict, ledger: str | None) -> str | None:
    """The fingerprint of the code that made a run file (its ``versions``), where that same
    code (:func:`plaiting.sweep.entry.same_code`: commit and libraries) made other entries
    of ``ledger`` that carry one; None where none did (the fingerprint is then unknown)."""
    from plaiting.sweep.entry import same_code
    from plaiting.sweep.ledger import read_ledger

    if not ledger or not made_by or str(made_by.get("git_commit") or "").endswith("+dirty"):
        return None
    _, entries, _ = read_ledger(Path(ledger))
    fps = {e.get("fingerprint") for e in entries.values() if e.get("fingerprint")
           and same_code(made_by, (e.get("provenance") or {}).get("run") or {})}
    return fps.pop() if len(fps) == 1 else None


def run_one(base: str, spec: RunSpec, out_dir: str, analyses: list[str], mode: str = "run",
            ledger: str | None = None) -> dict:
    """Do one run's task and return its summary row; on a worker.

    ``mode``: ``'run'`` (run it from scratch, replacing any file of its name), ``'file'``
    (its complete run file matches the plan: analyse it, run nothing) or ``'ledger'`` (its
    ledger entry is valid: read it back). A run that stopped on a stability guard is its
    outcome (:func:`plaiting.sweep.entry.stopped_by_guard`): it is analysed and entered like
    a complete one, with its status and stop reason, so that the sweep does not run it
    again. A complete run is analysed through
    :func:`plaiting.metrics.analyse_run` and entered in ``ledger`` (written
    atomically; the run file itself is only read). Never raises for a run's own failure: the
    row says ``status = 'failed'`` and ``error``.
    """
    from plaiting.sweep.entry import build_entry, run_identity, same_code, stopped_by_guard
    from plaiting.sweep.fingerprint import current_fingerprint
    from plaiting.sweep.ledger import entry_path, read_entry, write_entry

    t0 = time.perf_counter()
    path = Path(out_dir) / f"{spec.name}.h5"
    row = base_row(spec, path)
    try:
        if mode == "run":
            from dem.io.lock import writer_lock

            # held from the re-check to the run's end: a worker that Dask restarted, or a
            # second sweep on this folder, neither deletes a live run nor redoes a done one
            with writer_lock(str(path)):
                mode = _mode_now(spec, mode, out_dir, ledger)
                if mode == "run":
                    try:
                        if _run_or_resume(base, spec, path):
                            row["resumed"] = True
                    except Exception:  # a guard's stop is the run's outcome: enter it
                        if not (ledger and stopped_by_guard(file_state(path))):
                            raise
        if mode == "ledger":
            entry, why = read_entry(entry_path(Path(ledger), spec.name))
            if entry is None:
                raise RuntimeError(f"ledger entry gone: {why}")
            row.update(entry_row(entry), skipped=True, source="ledger")
            row["task_s"] = time.perf_counter() - t0
            return row
        attrs = file_state(path)
        row["status"], row["wall_s"] = attrs["status"], attrs["wall_s"]
        if row["status"] != "complete" and not (ledger and stopped_by_guard(attrs)):
            raise RuntimeError(f"run ended {row['status']}: {attrs['stop_reason']}")
        metrics = analyse_run(path, [*analyses, "bed_budget"])  # the budget in the same pass
        if mode == "run":
            fp, note = current_fingerprint(), ""
        else:  # a file made earlier: its code is known only if it is this code
            from plaiting.provenance import versions

            made_by = (run_identity(path) or {}).get("versions") or {}
            known = same_code(made_by, versions())
            fp = current_fingerprint() if known else _fingerprint_of_code(made_by, ledger)
            note = "" if known else (
                "entered from its run file; its code made other entries of this ledger, "
                "whose fingerprint it takes") if fp else (
                f"entered from a run file of jbox {made_by.get('jbox', '?')} (git "
                f"{str(made_by.get('git_commit') or '?')[:12]}): the fingerprint of the code "
                "that made it is unknown")
        entry = build_entry(spec, path, metrics, analyses, fingerprint=fp, fingerprint_note=note)
        if ledger:
            write_entry(Path(ledger), entry)
        # a stopped run's row says so (entry_row): entered, the sweep does not run it again
        row.update(entry_row(entry), source="ran" if mode == "run" else "run file")
    except Exception as exc:  # noqa: BLE001 - a run's failure is data, not a crash
        line = exc.line() if hasattr(exc, "line") else f"{type(exc).__name__}: {exc}"
        attrs = file_state(path)
        if attrs["status"] == "complete" or stopped_by_guard(attrs):
            row["status"] = attrs["status"]
            line = ("analysis or ledger entry failed: " + line if attrs["status"] == "complete"
                    else "stopped, analysis or ledger entry failed: " + line)
        else:
            row["status"] = "failed"
            row["wall_s"] = attrs["wall_s"] if path.exists() else math.nan
        row["error"] = line.replace("\n", " ")
        if os.environ.get("JBOX_SWEEP_DEBUG"):
            row["error"] += " | " + traceback.format_exc().replace("\n", " | ")
    row["task_s"] = time.perf_counter() - t0
    return row


def entry_row(entry: dict) -> dict:
    """The summary-table columns of a ledger entry: status, wall time, digest, fingerprint,
    every scalar metric and the tilt statistics at the default threshold."""
    from plaiting.analysis.tilt_stats import DEFAULT_THRESHOLD_DEG, tilt_stats
    from plaiting.sweep.entry import entry_tilt

    t, deg = entry_tilt(entry)
    row = {"status": entry.get("status", ""), "wall_s": entry.get("wall_s", math.nan),
           "scenario_sha256": entry.get("scenario_sha256", ""),
           "fingerprint": entry.get("fingerprint") or ""}
    row["wall_s"] = math.nan if row["wall_s"] is None else float(row["wall_s"])
    if row["status"] != "complete" and entry.get("stop_reason"):
        row["error"] = "stopped, entered: " + str(entry["stop_reason"])
    row.update(flatten(entry.get("metrics") or {}))
    row.update(flatten(tilt_stats(t, deg, DEFAULT_THRESHOLD_DEG), "tilt."))
    return row


def base_row(spec: RunSpec, path: Path) -> dict:
    row = {"index": spec.index, "name": spec.name, "file": path.name, "seed": spec.seed,
           "status": "pending", "skipped": False, "source": "", "wall_s": math.nan,
           "task_s": math.nan, "error": ""}
    for k, v in spec.params.items():
        row[f"param.{k}"] = v
    return row


__all__ = ["run_one", "resumable", "file_status", "file_attrs", "file_state", "remove_run_files",
           "entry_row", "base_row"]
