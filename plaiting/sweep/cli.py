"""The ``jbox sweep`` command; :func:`add_sweep_parser` registers it.

``plaiting.cli.build_parser`` calls ``add_sweep_parser(sub)`` with its subparsers object.
Bad input raises :class:`~plaiting.errors.InputError` (exit 2, one line).
"""

from __future__ import annotations

import sys

SWEEP_DESCRIPTION = """\
Run a parameter sweep over seeds on Dask: one HDF5 run file per run in DIR, named by its
parameters and seed, a summary table (DIR/summary.csv, DIR/summary.parquet: one row per run
with parameters, seed, status, wall time, error and the metrics) and, for every finished run,
a small JSON entry in the results ledger (the sweep file's 'ledger' folder, --ledger, else
DIR/ledger; meant to be committed): scenario digest, seed, analyses, per-frame tilt, level,
gap, pull force and nip speed, provenance, trajectory fingerprint. Every run's scenario is
validated before any run starts. Re-running skips runs whose ledger entry matches the planned
scenario digest and seed (even with the run file gone), runs again those whose entry is stale
(made by code whose trajectories differ: another fingerprint) and refuses, naming them, runs
whose entry or run file holds another scenario or seed (--redo-changed runs them again). A
failing run is recorded and does not stop the sweep. --check lists every run as valid, stale,
recorded (a complete run file not yet entered), differs or missing, and runs nothing. By
default a local cluster of N single-threaded worker processes; with --scheduler, an existing
Dask scheduler (its workers must see DIR, the ledger and the base scenario at the same
paths)."""

def cmd_sweep(args) -> int:
    from plaiting.sweep.plan import load_sweep
    from plaiting.sweep.runner import check_sweep, run_sweep

    plan = load_sweep(args.sweep)
    if args.dry_run:
        for r in plan.runs:
            print(f"{r.index:4d}  {r.name}.h5  " + " ".join(r.overrides))
        print(f"{len(plan.runs)} runs validated")
        return 0
    if args.check:
        from plaiting.sweep.ledger import check_lines, read_ledger
        from plaiting.sweep.progress import cost_left

        led, verdicts = check_sweep(plan, args.output, args.ledger, detail=True)
        print("\n".join(check_lines(verdicts, led)))
        left = [v for v in verdicts if v.state in ("missing", "stale", "differs")]
        print(cost_left(len(left), sum("being written (" in v.why for v in left),
                        read_ledger(led)[1] if led.is_dir() else {}))
        return 0
    progress = not args.quiet and sys.stderr.isatty()
    res = run_sweep(plan, args.output, workers=args.workers, scheduler=args.scheduler,
                    progress=progress, ledger=args.ledger, redo_changed=args.redo_changed,
                    keep_stale=args.keep_stale)
    if not args.quiet:
        entered = f", {res.n_entered} entered from run files" if res.n_entered else ""
        print(f"{len(res.rows)} runs: {res.n_run} run, {res.n_skipped} skipped (in the "
              f"ledger){entered}, {res.n_failed} failed, in {res.wall_s:.1f} s -> "
              f"{res.out_dir}/summary.csv, ledger {res.ledger}")
        for r in res.rows:
            if r["status"] != "complete":
                print(f"  failed: {r['name']}: {r['error']}")
    return 1 if res.n_failed else 0


def add_sweep_parser(sub) -> None:
    """Register the ``sweep`` subcommand on ``sub`` (from add_subparsers)."""
    s = sub.add_parser("sweep", help="run a parameter sweep over seeds on Dask",
                       description=SWEEP_DESCRIPTION)
    s.add_argument("sweep", help="sweep file (scenarios/sweeps/*.toml)")
    s.add_argument("-o", "--output", required=True, metavar="DIR",
                   help="folder for the run files and the summary (created if missing)")
    s.add_argument("--workers", type=int, metavar="N",
                   help="local worker processes (default: the machine's cores, at most the "
                        "number of runs)")
    s.add_argument("--scheduler", metavar="ADDRESS",
                   help="use an existing Dask scheduler (tcp://host:8786) instead of a local "
                        "cluster")
    s.add_argument("--dry-run", action="store_true",
                   help="validate and list the runs, run nothing")
    s.add_argument("--ledger", metavar="LEDGER",
                   help="results ledger folder (default: the sweep file's 'ledger', else "
                        "DIR/ledger)")
    s.add_argument("--check", action="store_true",
                   help="list each run as valid, stale, recorded, differs or missing against "
                        "the ledger and this code; run nothing, write nothing")
    s.add_argument("--redo-changed", action="store_true",
                   help="run again the runs whose ledger entry or run file holds another "
                        "scenario or seed (default: refuse, naming them)")
    s.add_argument("--keep-stale", action="store_true",
                   help="skip runs whose entry matches but was made by code with another "
                        "trajectory fingerprint (default: run them again)")
    s.set_defaults(func=cmd_sweep)




__all__ = ["add_sweep_parser", "cmd_sweep"]
