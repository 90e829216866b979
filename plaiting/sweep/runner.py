"""Parameter sweeps over seeds on Dask: one run file per run, one ledger entry per finished run.

``run_sweep(plan, out_dir)`` takes a validated :class:`~plaiting.sweep.plan.SweepPlan`, asks
the results ledger (:mod:`plaiting.sweep.ledger`) what it already holds, and runs the rest,
each in its own worker process (a ``LocalCluster(n_workers, threads_per_worker=1,
processes=True)`` by default, or an existing scheduler given by address; workers must see
``out_dir``, the ledger and the base scenario at the same paths). A worker loads and compiles
its scenario, calls :func:`plaiting.sim.run_loop.execute` (signal handlers are only installed in a
main thread, so a worker thread is safe), analyses the file
(:func:`plaiting.metrics.analyse_run`; the run file is only read) and writes the
run's ledger entry (:mod:`plaiting.sweep.entry`): the task, :mod:`plaiting.sweep.task`.

Output folder::

    DIR/<name>.h5        one run file per run, <name> from the parameters and seed
    DIR/summary.csv      one row per run (plaiting.sweep.summary): the varied parameters,
    DIR/summary.parquet    seed, status, source, the tilt statistics, every scalar metric
    DIR/sweep.json       the sweep file's text, the base scenario, parameter keys, every run's
                           name and scenario digest, the ledger's folder
    LEDGER/<name>.json   the run's entry; LEDGER/sweep.json the plan (see plaiting.sweep.ledger)

Which runs run: a run whose ledger entry matches its planned scenario digest and seed, made by
code with this code's trajectory fingerprint, is skipped, even with its run file gone; a
complete run file of the planned digest and seed without an entry is analysed and entered; a
run whose entry or complete file holds another scenario or seed is refused before anything is
written (``redo_changed`` runs it again); a stale entry (another fingerprint) is run again
(``keep_stale`` keeps it); a run stopped part-way (killed or interrupted) whose checkpoint
holds its planned scenario and seed goes on from that checkpoint (:func:`resumable`);
anything else (missing, failed, a stop without a usable checkpoint) is run. Each task asks
again when it starts, holding the run's writer lock (:mod:`dem.io.lock`) to its end: a
run entered since the plan was made (by a worker Dask took for lost and restarted, or by
a second sweep on the folder) is read back, not run again, and a run another process is
writing fails its row, naming that process, with its files left alone. A
failing run is a row with ``status = 'failed'`` and its error; it never stops the sweep. A
run a stability guard stopped is its outcome: entered with its stop reason and not run
again (:func:`plaiting.sweep.entry.stopped_by_guard`); any other failure gets no entry.
Runs start seed by seed (every setting of the first seed, then of the next), so a
sweep stopped part-way holds whole seeds: paired comparisons of every setting. The summary
is rewritten after every finished run, so an interrupted sweep leaves a
table of what finished, and every finished run's entry.
"""

from __future__ import annotations

import logging
import os
import signal
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

from plaiting.errors import InputError
from plaiting.sweep.plan import RunSpec, SweepPlan
from plaiting.sweep.summary import SUMMARY_CSV, SUMMARY_PARQUET, read_summary, write_summary
from plaiting.sweep.task import base_row, resumable, run_one

SWEEP_JSON = "sweep.json"
log = logging.getLogger("jbox")


@dataclass
class SweepResult:
    """What a sweep did: the summary rows and the counts (runs run, skipped as already in
    the ledger, entered from complete run files, failed), and the ledger folder."""

    out_dir: Path
    rows: list[dict]
    n_run: int
    n_skipped: int
    n_failed: int
    wall_s: float
    ledger: Path | None = None
    n_entered: int = 0
    states: dict = field(default_factory=dict)  # the runs' states before the sweep


def _write_plan(out_dir: Path, plan: SweepPlan, ledger: Path) -> None:
    """``sweep.json`` in the sweep folder and in the ledger (written atomically)."""
    from plaiting.sweep.ledger import PLAN_FILE, plan_info, write_json_atomic

    write_json_atomic(out_dir / SWEEP_JSON,
                      plan_info(plan, os.path.relpath(ledger, out_dir), in_ledger=False))
    write_json_atomic(ledger / PLAN_FILE, plan_info(plan, ".", in_ledger=True))


# --- client side -----------------------------------------------------------------------------

def _client(workers: int | None, scheduler: str | None):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout="15s"), None
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(f"cannot reach the Dask scheduler ({type(exc).__name__})",
                             f"--scheduler {scheduler}",
                             "check the address (tcp://host:8786) and that it is running"
                             ) from None
    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                           dashboard_address=":0", silence_logs=logging.ERROR)
    return Client(cluster), cluster


def check_out_dir(out: str | Path) -> Path:
    """The sweep folder, checked (not created): InputError when it cannot be used."""
    d = Path(out)
    if d.exists() and not d.is_dir():
        raise InputError("output is not a folder", f"-o {out}", "give a folder for the sweep")
    parent = d.parent if str(d.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("output's parent folder does not exist", f"-o {out}",
                         "create it first")
    if not os.access(d if d.exists() else parent, os.W_OK):
        raise InputError("output folder is not writable", f"-o {out}", "choose another")
    return d


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def ledger_dir(plan: SweepPlan, out_dir: Path, ledger: str | Path | None) -> Path:
    """The ledger folder: ``ledger`` (``--ledger``), else the sweep file's, else
    ``OUT/ledger``; checked (not created): InputError when it cannot be used."""
    where = f"--ledger {ledger}" if ledger else f"{plan.path}, sweep.ledger" if plan.ledger \
        else f"-o {out_dir}"
    d = Path(ledger).resolve() if ledger else plan.ledger or (Path(out_dir) / "ledger")
    if d.exists() and not d.is_dir():
        raise InputError("ledger is not a folder", f"{where} ({d})", "give a folder")
    up = d  # the folders up to the first that exists are made when the sweep starts
    while not up.exists():
        up = up.parent
    if not up.is_dir() or not os.access(up, os.W_OK):
        raise InputError("ledger folder is not writable", f"{where} ({d})",
                         f"choose another ({up} is not a writable folder)")
    return d


def _with_digests(plan: SweepPlan) -> SweepPlan:
    from dataclasses import replace

    from plaiting.sweep.plan import validate_run, with_identity

    if all(r.scenario_sha256 for r in plan.runs):
        return plan
    runs = [r if r.scenario_sha256 else with_identity(r, validate_run(plan, r))
            for r in plan.runs]
    return replace(plan, runs=runs)


def check_sweep(plan: SweepPlan, out_dir: str | Path, ledger: str | Path | None = None,
                detail: bool = False):
    """(ledger folder, verdicts): what the ledger and the sweep folder hold for each run of
    ``plan`` against this code (see :func:`plaiting.sweep.ledger.classify`); runs nothing
    and writes nothing. ``detail``: a missing run's phrase also says what its files in the
    sweep folder show (being written, resumable from, :func:`plaiting.sweep.progress.in_flight`)."""
    from plaiting.sweep.fingerprint import current_fingerprint
    from plaiting.sweep.ledger import classify
    from plaiting.sweep.progress import annotate

    d = check_out_dir(out_dir)
    led = ledger_dir(plan, d, ledger)
    plan = _with_digests(plan)
    verdicts = classify(plan, led, d if d.is_dir() else None, current_fingerprint())
    if detail and d.is_dir():
        verdicts = annotate(verdicts, {r.name: r for r in plan.runs}, d, resumable)
    return led, verdicts


def _refuse_changed(verdicts, led: Path) -> None:
    bad = [v for v in verdicts if v.state == "differs"]
    if not bad:
        return
    names = ", ".join(f"{v.name} ({v.why})" for v in bad[:3]) + (
        f" and {len(bad) - 3} more" if len(bad) > 3 else "")
    raise InputError(f"{len(bad)} of {len(verdicts)} runs were made from another scenario, "
                     "seed or start state than the sweep plans", f"{names}; ledger {led}",
                     "add --redo-changed to run them again (replacing their run files and, "
                     "when done, their entries), or restore the sweep file; "
                     "jbox sweep --check lists every run")


def start_order(runs: list[RunSpec], seeds: list[int]) -> list[RunSpec]:
    """The order runs start in: seed by seed (every setting of the first seed, then of the
    next), so a sweep stopped part-way holds whole seeds (paired comparisons of every
    setting), not whole settings."""
    return sorted(runs, key=lambda s: (seeds.index(s.seed) if s.seed in seeds else len(seeds),
                                       s.index))


def run_sweep(plan: SweepPlan, out_dir: str | Path, *, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              ledger: str | Path | None = None, redo_changed: bool = False,
              keep_stale: bool = False) -> SweepResult:
    """Run every run of ``plan`` that the ledger does not hold; see the module docstring.

    ``ledger``: the ledger folder (default: the sweep file's ``ledger``, else
    ``OUT/ledger``). ``redo_changed``: redo runs whose entry or run file holds another
    scenario or seed (default: refuse, naming them, before anything is written).
    ``keep_stale``: skip runs whose entry matches but whose trajectory fingerprint is not this
    code's (default: redo them).
    """
    from distributed import as_completed
    from tqdm import tqdm

    t0 = time.perf_counter()
    if workers is not None and workers < 1:
        raise InputError("--workers must be at least 1", f"--workers {workers}", "give N >= 1")
    d = check_out_dir(out_dir).resolve()
    plan = _with_digests(plan)
    led, verdicts = check_sweep(plan, d, ledger)
    if not redo_changed:
        _refuse_changed(verdicts, led)
    mode = {}
    for spec, v in zip(plan.runs, verdicts, strict=True):
        mode[spec.index] = {"valid": "ledger", "stale": "ledger" if keep_stale else "run",
                            "recorded": "file"}.get(v.state, "run")
        if v.state == "stale":
            log.warning("stale: %s: %s%s", v.name, v.why,
                        " (kept: --keep-stale)" if keep_stale else " (run again)")
        elif v.state == "differs":
            log.warning("differs: %s: %s (%s)", v.name, v.why,
                        "run again" if redo_changed else "refused")
    todo = start_order([s for s in plan.runs if mode[s.index] != "ledger"],
                       list(plan.sweep.seed_list))
    n_workers = min(workers or os.cpu_count() or 1, max(1, len(todo)))
    # before the folder: bad input (an unreachable scheduler) touches nothing
    client, cluster = _client(n_workers, scheduler) if todo else (None, None)
    futures, rows = {}, {}
    old_term = None
    if threading.current_thread() is threading.main_thread():
        # SIGTERM as Ctrl-C: cancel what is left, write the summary, close the cluster
        old_term = signal.signal(signal.SIGTERM, _raise_interrupt)
    n_failed = 0
    try:
        d.mkdir(exist_ok=True)
        led.mkdir(parents=True, exist_ok=True)
        _write_plan(d, plan, led)
        analyses = list(plan.sweep.analyses)
        rows = {spec.index: base_row(spec, d / f"{spec.name}.h5") for spec in plan.runs}
        for spec in plan.runs:
            if mode[spec.index] == "ledger":  # a JSON read: no worker needed
                rows[spec.index] = run_one(str(plan.base), spec, str(d), analyses, "ledger",
                                           str(led))
                n_failed += rows[spec.index]["status"] != "complete"
        for k, spec in enumerate(todo):
            fut = client.submit(run_one, str(plan.base), spec, str(d), analyses,
                                mode[spec.index], str(led), pure=False,
                                priority=len(todo) - k,  # the workers take them in this order
                                key=f"jbox-run-{spec.index}-{spec.name}-{time.time_ns()}")
            futures[fut] = spec
        write_summary(d, list(rows.values()))
        n_skip = len(plan.runs) - len(todo)
        bar = tqdm(total=len(futures), unit="run", desc="sweep", file=sys.stderr,
                   disable=not progress or not futures)
        bar.set_postfix_str(f"{n_skip} in the ledger, skipped")
        for fut in as_completed(futures) if futures else ():
            spec = futures[fut]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - a lost worker: record, go on
                row = rows[spec.index]
                row.update(status="failed", error=f"worker lost: {type(exc).__name__}: {exc}")
            rows[spec.index] = row
            n_failed += row["status"] != "complete"
            bar.update(1)
            bar.set_postfix_str(f"{n_skip} skipped, {n_failed} failed")
            write_summary(d, list(rows.values()))
        bar.close()
    except KeyboardInterrupt:
        for fut in futures:
            fut.cancel()
        if rows and d.is_dir():
            write_summary(d, list(rows.values()))
        raise
    finally:
        if old_term is not None:
            signal.signal(signal.SIGTERM, old_term)
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    write_summary(d, list(rows.values()))
    from plaiting.sweep.fingerprint import current_fingerprint

    fp = current_fingerprint()
    for r in rows.values():
        if r.get("source") == "ran" and r.get("fingerprint") and r["fingerprint"] != fp:
            log.warning("%s: its worker's trajectory fingerprint %s differs from this "
                        "process's %s (workers run other code?)", r["name"], r["fingerprint"], fp)
    by_state = {v.state: 0 for v in verdicts}
    for v in verdicts:
        by_state[v.state] += 1
    return SweepResult(d, sorted(rows.values(), key=lambda r: r["index"]),
                       sum(1 for r in rows.values() if r.get("source") == "ran"
                           or (mode[r["index"]] == "run" and r["status"] != "complete")),
                       n_skip, n_failed, time.perf_counter() - t0, ledger=led,
                       n_entered=sum(1 for r in rows.values() if r.get("source") == "run file"),
                       states=by_state)


__all__ = ["run_sweep", "check_sweep", "start_order", "write_summary", "read_summary",
           "SweepResult", "SUMMARY_CSV", "SUMMARY_PARQUET", "SWEEP_JSON"]
