"""The ``jbox sweep`` and ``jbox report`` commands; :func:`add_sweep_parsers` registers both.

``plaiting.cli.build_parser`` calls ``add_sweep_parsers(sub)`` with its subparsers object.
Bad input raises :class:`~plaiting.errors.InputError` (exit 2, one line).
"""

from __future__ import annotations

import sys

from plaiting.errors import InputError

SWEEP_DESCRIPTION = """\
Run a parameter sweep over seeds on Dask: one HDF5 run file per run in DIR, named by its
parameters and seed, and a summary table (DIR/summary.csv, DIR/summary.parquet: one row per
run with parameters, seed, status, wall time, error and the metrics). Every run's scenario is
validated before any run starts. Re-running the same command skips runs whose file is
complete and redoes missing, failed or interrupted ones; a failing run is recorded and does
not stop the sweep. By default a local cluster of N single-threaded worker processes; with
--scheduler, an existing Dask scheduler (its workers must see DIR and the base scenario at the
same paths)."""

REPORT_DESCRIPTION = """\
Write a self-contained HTML report (OUT/index.html) with PNG figures and the numbers behind
them (OUT/report.json). One run file: box snapshots coloured by lay time, bed tilt and inner
gap against time, bulk density along the centreline, residence-time distribution, layer-order
offsets. A sweep folder (with summary.parquet or summary.csv): tilt statistics per parameter
value (mean |tilt|, spread, fraction of time beyond --threshold, time to first exceedance)
with 95 % t-intervals over seeds, and which parameter moves tilt most. Several run files: a
comparison table and one page per run. Bed tilt is in degrees, positive when the outer-wall
side of the outlet bed is higher."""


def cmd_sweep(args) -> int:
    from plaiting.sweep import run_sweep
    from plaiting.sweep_file import load_sweep

    plan = load_sweep(args.sweep)
    if args.dry_run:
        for r in plan.runs:
            print(f"{r.index:4d}  {r.name}.h5  " + " ".join(r.overrides))
        print(f"{len(plan.runs)} runs validated")
        return 0
    progress = not args.quiet and sys.stderr.isatty()
    res = run_sweep(plan, args.output, workers=args.workers, scheduler=args.scheduler,
                    progress=progress)
    if not args.quiet:
        print(f"{len(res.rows)} runs: {res.n_run} run, {res.n_skipped} skipped (complete), "
              f"{res.n_failed} failed, in {res.wall_s:.1f} s -> {res.out_dir}/summary.csv")
        for r in res.rows:
            if r["status"] != "complete":
                print(f"  failed: {r['name']}: {r['error']}")
    return 1 if res.n_failed else 0


def cmd_report(args) -> int:
    from plaiting.report import write_report

    if args.threshold <= 0:
        raise InputError("threshold must be positive", f"--threshold {args.threshold}",
                         "give a tilt in degrees, e.g. 5")
    info = write_report(args.inputs, args.output, threshold_deg=args.threshold,
                        times=args.times, force=args.force)
    if not args.quiet:
        print(f"{info['kind']} report: {info['n_figures']} figures -> {info['index']}")
        for line in info.get("summary", [])[:6]:
            print("  " + line)
    return 0


def add_sweep_parsers(sub) -> None:
    """Register the ``sweep`` and ``report`` subcommands on ``sub`` (from add_subparsers)."""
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
    s.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    s.set_defaults(func=cmd_sweep)

    r = sub.add_parser("report", help="HTML report of a run, several runs or a sweep",
                       description=REPORT_DESCRIPTION)
    r.add_argument("inputs", nargs="+", metavar="RUN.h5|DIR",
                   help="one or more run files, or one sweep folder")
    r.add_argument("-o", "--output", required=True, metavar="OUT",
                   help="report folder (index.html, PNGs, report.json)")
    r.add_argument("--threshold", type=float, default=5.0, metavar="DEG",
                   help="tilt threshold in degrees for exceedance statistics (default 5)")
    r.add_argument("--times", type=float, nargs="+", metavar="S",
                   help="snapshot times in s (default: four spread over the run)")
    r.add_argument("--force", action="store_true", help="overwrite an existing report")
    r.add_argument("--quiet", action="store_true", help="no summary")
    r.set_defaults(func=cmd_report)


__all__ = ["add_sweep_parsers", "cmd_sweep", "cmd_report"]
