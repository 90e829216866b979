"""The ``jbox report`` command: which report a set of inputs asks for, and its parser.

:func:`write_report` picks the kind from its inputs: one run file (a run page, see
:mod:`plaiting.report.run_pages`), several run files (a comparison page and one page per
run), or one sweep folder: a results ledger, a sweep folder with a ledger, or an older one with
only a summary table (:mod:`plaiting.report.sweep_pages`).
``plaiting.cli.build_parser`` calls :func:`add_report_parser` with its subparsers object.
Bad input raises :class:`~plaiting.errors.InputError` (exit 2, one line) before anything is
written. The report is built in ``OUT.partial/`` under OUT's writer lock and put in place
when complete (:mod:`plaiting.report.place`), so a kill never leaves a half-written page.
"""

from __future__ import annotations

from pathlib import Path

from plaiting.analysis.tilt_stats import DEFAULT_THRESHOLD_DEG
from plaiting.errors import InputError
from plaiting.outputs import check_new_output, claim
from plaiting.report.place import building
from plaiting.report.run_pages import check_run_file, write_run_report, write_runs_report
from plaiting.sweep.ledger import find_ledger
from plaiting.sweep.runner import SUMMARY_CSV, SUMMARY_PARQUET

REPORT_DESCRIPTION = """\
Write a self-contained HTML report (OUT/index.html) with PNG figures and the numbers behind
them (OUT/report.json). One run file: box snapshots coloured by lay time, bed tilt and inner
gap against time, bulk density along the centreline, residence-time distribution, layer-order
offsets. A sweep's results ledger (results/<sweep>, or a sweep folder, which names its
ledger; no run file is read), or an older sweep folder with only summary.csv: tilt statistics
per parameter value (mean |tilt|, spread, fraction of time beyond --threshold, time to first
exceedance) with 95 % t-intervals over seeds, and which parameter moves tilt most. Several
run files: a comparison table and one page per run. Bed tilt is in degrees, positive when the
outer-wall side of the outlet bed is higher."""


def write_report(inputs: list[str], output: str, *, threshold_deg: float = DEFAULT_THRESHOLD_DEG,
                 times: list[float] | None = None, force: bool = False,
                 include_stale: bool = False, from_s: float | None = None) -> dict:
    """Write OUT/index.html (+ PNGs, report.json) for run files or one sweep folder (a
    results ledger, or a sweep folder: its ledger when it has one)."""
    paths = [Path(p) for p in inputs]
    for p in paths:
        if not p.exists():
            raise InputError("input not found", str(p), "give run files (RUN.h5) or a sweep "
                             "folder")
    dirs = [p for p in paths if p.is_dir()]
    if dirs and len(paths) > 1:
        raise InputError("a sweep folder must be the only input", str(dirs[0]),
                         "report one sweep folder at a time, or give run files")
    ledger = find_ledger(dirs[0]) if dirs else None
    if dirs and ledger is None and not ((dirs[0] / SUMMARY_PARQUET).exists()
                                        or (dirs[0] / SUMMARY_CSV).exists()):
        raise InputError("folder has no sweep ledger and no sweep summary", str(dirs[0]),
                         "give a results ledger (results/<sweep>) or a folder written by "
                         "'jbox sweep'")
    out = Path(output)
    if (out / "index.html").exists() and not force:
        raise InputError("report exists", f"-o {output}", "choose another folder or add --force")
    check_new_output(output, paths, force=force, folder=True)
    if not dirs:
        for p in paths:  # every input whole and readable before the folder is made
            check_run_file(p)
    with claim(output), building(out) as tmp:
        if dirs:
            from plaiting.report.sweep_pages import write_sweep_report

            info = write_sweep_report(dirs[0], tmp, threshold_deg, ledger=ledger,
                                      include_stale=include_stale, from_s=from_s)
        elif len(paths) == 1:
            info = write_run_report(paths[0], tmp, threshold_deg, times)
        else:
            info = write_runs_report(paths, tmp, threshold_deg, times)
    info["index"] = str(out / Path(info["index"]).relative_to(tmp))
    return info


def cmd_report(args) -> int:
    if args.threshold <= 0:
        raise InputError("threshold must be positive", f"--threshold {args.threshold}",
                         "give a tilt in degrees, e.g. 5")
    if args.from_s is not None and args.from_s < 0:
        raise InputError("the window's start must be >= 0", f"--from {args.from_s}",
                         "give a time in s, e.g. 150")
    info = write_report(args.inputs, args.output, threshold_deg=args.threshold,
                        times=args.times, force=args.force,
                        include_stale=args.include_stale, from_s=args.from_s)
    if not args.quiet:
        print(f"{info['kind']} report: {info['n_figures']} figures -> {info['index']}")
        for line in info.get("summary", [])[:6]:
            print("  " + line)
    return 0


def add_report_parser(sub) -> None:
    """Register the ``report`` subcommand on ``sub`` (from add_subparsers)."""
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
    r.add_argument("--include-stale", action="store_true",
                   help="sweep: count ledger entries made by code with another trajectory "
                        "fingerprint in the statistics (default: list them, leave them out)")
    r.add_argument("--from", dest="from_s", type=float, metavar="S",
                   help="sweep: tilt statistics over the frames at t >= S only (a fork's first "
                        "seconds are its parent's trajectory: e.g. the tilt-answer sweep's "
                        "150)")
    r.set_defaults(func=cmd_report)


__all__ = ["write_report", "cmd_report", "add_report_parser"]
