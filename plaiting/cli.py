"""The ``jbox`` command line: run, resume, state, analyse, export, keys, record, view,
validate, sweep, report, bench, model1d, continuum, towline.

Exit codes: 0 ok, 2 bad input (one line ``error: <what> (<where>): <how to fix>``, no
traceback, no output touched; an unknown command names the nearest), 1 failure (a stability
guard, an internal error; ``--debug`` shows the traceback), 130 interrupted, 141 when the
reader of stdout went away (``jbox analyse RUN | head``), without a traceback. ``--debug``,
``-v``, ``-q`` and ``--log FILE`` work before or after the command; messages go through the
standard ``logging`` module (the ``jbox`` logger, see :mod:`plaiting.runlog`), and the end,
interrupt, resume and error lines reach the ``--log`` file too. Help texts show every
default. An interrupt is one line (exit 130) saying whether ``jbox resume`` can continue the
run. Run files are read through :func:`dem.io.reader.open_run`, so a damaged or foreign one is
exit 2 and ``error: <file> is not a readable jbox run file (...)``.

This module is the grammar (:func:`build_parser`) and the dispatch (:func:`main`); what each
of jbox's own commands does is in :mod:`plaiting.cli_commands`.
"""

from __future__ import annotations

import os
import signal
import sys

from plaiting.startup import interrupted_at_start as _interrupted_at_start

# a program (python -m plaiting.cli, or the jbox script) takes Ctrl-C from its first line
# (plaiting/__init__.py installs this before this file is compiled; again here for a
# runner that imports this module directly); a library import leaves the handler alone
if __name__ == "__main__" or os.path.basename(sys.argv[0]) == "jbox":
    signal.signal(signal.SIGINT, _interrupted_at_start)

import argparse  # noqa: E402

from dem.io.reader import RunFileError  # noqa: E402
from plaiting.cli_commands import (  # noqa: E402
    TILT_HELP,
    _err,
    _load_model,  # noqa: F401  (the loader the tests and runners take from here)
    analyse_file,  # noqa: F401  (jbox's one analysis entry, imported from here)
    cmd_analyse,
    cmd_bench,
    cmd_export,
    cmd_keys,
    cmd_record,
    cmd_resume,
    cmd_run,
    cmd_state,
    cmd_tilt_noise,
    cmd_view,
)
from plaiting.cli_help import Parser, VersionAction, add_common  # noqa: E402
from plaiting.errors import InputError, StabilityError  # noqa: E402
from plaiting.sim.checkpoint import CheckpointError  # noqa: E402

RUN_DESCRIPTION = """\
Run a scenario to an HDF5 run file (written as RUN.h5.partial, renamed when it closes).
The scenario is validated first: a bad key or value, or a step that cannot be stable, is one
line on stderr and nothing is written. On a terminal a progress bar shows sim time, segments,
steps/s and an ETA from the recent throughput; every --status-every seconds of wall time a
status line (sim time, segments, steps/s, ETA, the guard closest to its limit) is logged, on
stderr off a terminal (batch jobs) and in the --log file. Ctrl-C or SIGTERM closes the file
as 'interrupted'; 'jbox resume' continues it."""

VIEW_DESCRIPTION = """\
Open a Rerun recording in the viewer. Given a run file, the recording is made first, next to
it as RUN.rrd (reused when newer than the run file), and the command says where it is. Where
no viewer can start (no display), it prints the command that opens the recording."""

BENCH_DESCRIPTION = """\
Segment-steps per second of the full run loop against bare pymunk space.step on the same
pre-filled scene, at each segment count: what the loop's writers, guards and updaters cost."""

EXPORT_DESCRIPTION = """\
Write a run file as a VTKHDF file (time-dependent, one step per stored frame) for ParaView
and other VTK readers. Block 'tow': one line cell per segment with cell fields seg_id,
laid_time_s, arc_length_m, angle_rad, velocity_m_per_s and, when the run stored contacts
(outputs.contacts = true), contact_force_N (net) and contact_force_sum_N, and radius_m (the
capsule radius); point fields laid_time_s and radius_m. Block 'walls': the wall faces, static.
With --fields, also RUN.fields.vtkhdf: the coarse-grained density and velocity of 'jbox
analyse --only fields' (Gaussian kernel, averaged over the steady window) as an image on its
grid, the kernel width and the window as field data; open it beside RUN.vtkhdf.
Open RUN.vtkhdf in ParaView and colour by a field; the time slider steps through the frames.
To draw the tow as tubes: Filters > Tube, Scalars radius_m, Vary Radius 'By Absolute Scalar'
(docs/cli.md, 'Looking at runs')."""


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="jbox", description="2D DEM of a plaited tow in a J-box.")
    p.add_argument("--version", action=VersionAction)
    add_common(p, top=True)
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)

    r = sub.add_parser("run", help="run a scenario to an HDF5 run file",
                       description=RUN_DESCRIPTION)
    r.add_argument("scenario", help="scenario TOML file")
    r.add_argument("-o", "--output", required=True, help="run file to write (RUN.h5)")
    r.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="override a scenario value (repeatable), validated like the file")
    r.add_argument("--seed", type=int, help="random seed (same as --set run.seed=N)")
    r.add_argument("--sim-time", type=float, help="simulated seconds (run.sim_time_s)")
    r.add_argument("--rerun", metavar="RUN.rrd", help="also record a Rerun recording")
    r.add_argument("--status-every", type=float, default=30.0, metavar="S",
                   help="wall seconds between status lines (0: none)")
    r.add_argument("--force", action="store_true", help="overwrite existing outputs")
    r.set_defaults(func=cmd_run)

    rs = sub.add_parser("resume", help="continue an interrupted or killed run from its last "
                        "checkpoint", description=(
                            "Continue an interrupted run, or a killed one (RUN.h5.partial), "
                            "from its last checkpoint (RUN.h5.ckpt, written every "
                            "run.checkpoint_interval_s of simulated time) to the scenario's "
                            "end. It ends with the same numbers as a run never stopped."))
    rs.add_argument("run", help="run file (RUN.h5, or RUN.h5.partial of a killed run)")
    rs.add_argument("--status-every", type=float, default=30.0, metavar="S",
                    help="wall seconds between status lines (0: none)")
    rs.set_defaults(func=cmd_resume)

    a = sub.add_parser("analyse", help="metrics of a run file", description=(
        "Metrics of a run: mass_balance, stability, run, and the process analysers. "
        + TILT_HELP + ". The run file is only read (also with --store)."))
    a.add_argument("run", help="run file (RUN.h5)")
    a.add_argument("--json", action="store_true", help="print JSON")
    a.add_argument("--only", nargs="+", metavar="NAME", help="only these analysers")
    a.add_argument("--store", action="store_true",
                   help="store the results beside the run file, as RUN.h5.analysis.json "
                        "(reports and sweeps reuse them while they match the run file; the "
                        "run file itself is never written)")
    a.add_argument("--no-write", action="store_true", help=argparse.SUPPRESS)  # the default
    a.set_defaults(func=cmd_analyse)

    st = sub.add_parser("state", help="write a run's packed state to start other runs from",
                        description=(
                            "Write the full state of a run at one of its checkpoints (every "
                            "body, joint, rest angle and set, the arm's phase, the puller's "
                            "grip, the controllers, the random streams) to a small "
                            ".jbxstate file; a scenario starts from it with run.start_state "
                            "(docs/states.md). RUN is a run file whose run kept its states "
                            "(run.keep_states = true) or still has its checkpoint "
                            "(interrupted or killed), or a RUN.h5.ckpt file itself."))
    st.add_argument("run", help="run file (RUN.h5) or checkpoint (RUN.h5.ckpt)")
    st.add_argument("-o", "--output", required=True, help="state file to write (.jbxstate)")
    st.add_argument("--at", type=float, metavar="T", help="the state at t = T s (default: "
                    "the latest the run has)")
    st.add_argument("--force", action="store_true", help="overwrite an existing output")
    st.set_defaults(func=cmd_state)

    e = sub.add_parser("export", help="write a run file as VTKHDF for ParaView",
                       description=EXPORT_DESCRIPTION)
    e.add_argument("run", help="run file (RUN.h5)")
    e.add_argument("-o", "--output", metavar="RUN.vtkhdf",
                   help="file to write (default: the run file's name with .vtkhdf)")
    e.add_argument("--force", action="store_true", help="overwrite an existing output")
    e.add_argument("--fields", action="store_true", help="add the coarse-grained density and "
                   "velocity grid (one more pass over the steady window's frames)")
    e.set_defaults(func=cmd_export)

    tn = sub.add_parser("tilt-noise", help="noise floor and bias of the bed tilt estimators",
                        description=(
                            "Noise floor and bias of the bed tilt estimators (grid, mass, "
                            "mass_domed) on beds of known tilt built from the run's own "
                            "frames after the fill: moved by 7 mm, lifted and sheared by "
                            "known angles, lifted and cut flat at known angles "
                            "(docs/tilt_estimator.md). The run file is only read."))
    tn.add_argument("run", help="run file (RUN.h5)")
    tn.add_argument("--from-s", type=float, default=None, metavar="S",
                    help="first frame time (default: the end of the fill)")
    tn.add_argument("--every", type=int, default=1, metavar="N", help="every N-th frame")
    tn.add_argument("--json", action="store_true", help="print JSON")
    tn.set_defaults(func=cmd_tilt_noise)

    k = sub.add_parser("keys", help="every scenario key with unit, default, range, meaning",
                       description="Every scenario key with its unit, default, allowed range "
                       "and meaning, generated from the scenario schema (the same table as "
                       "docs/scenario-keys.md).")
    k.add_argument("section", nargs="?", help="only this section (jbox, tow, emitter, ...)")
    k.add_argument("--markdown", action="store_true", help="print the Markdown of the doc")
    k.set_defaults(func=cmd_keys)

    rc = sub.add_parser("record", help="make a Rerun recording from a run file",
                        description="Replay a run file (finished, interrupted, or a killed "
                        "run's .partial) into a Rerun recording: every stored frame, the "
                        "per-step series and the solver health; with --overlays also the bed "
                        "surface, tilt line and inner gap of every frame.")
    rc.add_argument("run", help="run file (RUN.h5, or a killed run's RUN.h5.partial)")
    rc.add_argument("-o", "--output", required=True, help="recording to write (RUN.rrd)")
    rc.add_argument("--overlays", action="store_true",
                    help="compute bed surface, tilt line and inner gap for every frame")
    rc.add_argument("--force", action="store_true", help="overwrite an existing recording")
    rc.set_defaults(func=cmd_record)

    v = sub.add_parser("view", help="open a recording (or a run file) in the Rerun viewer",
                       description=VIEW_DESCRIPTION)
    v.add_argument("path", help="RUN.rrd, or RUN.h5 (recorded next to it first)")
    v.set_defaults(func=cmd_view)

    from plaiting.continuum.cli import add_continuum_parser
    from plaiting.model1d.cli import add_model1d_parser
    from plaiting.report.cli import add_report_parser
    from plaiting.sweep.cli import add_sweep_parser
    from plaiting.towline.cli import add_towline_parser
    from plaiting.validation.cli import add_validate_parser

    add_validate_parser(sub)
    add_sweep_parser(sub)
    add_report_parser(sub)
    add_model1d_parser(sub)
    add_continuum_parser(sub)
    add_towline_parser(sub)

    b = sub.add_parser("bench", help="throughput of the run loop against bare space.step",
                       description=BENCH_DESCRIPTION)
    b.add_argument("--json", action="store_true", help="print JSON")
    b.add_argument("--sizes", type=int, nargs="+", default=[1000, 2000, 5000, 10000, 20000],
                   help="segment counts to measure")
    b.add_argument("--steps", type=int, default=625,
                   help="steps timed per measurement (625: one frame interval of the "
                        "default scenario)")
    b.add_argument("--scene", metavar="STATE", help="instead: steady pull-off from a shipped "
                   "packed state (plant_regime = plant_regime_settled), its own scenario run "
                   "for --sim-time s")
    b.add_argument("--sim-time", type=float, default=2.0, help="with --scene: simulated "
                   "seconds to time")
    b.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                   help="with --scene: override a scenario value (a solver rung)")
    b.set_defaults(func=cmd_bench)
    for sp in sub.choices.values():
        add_common(sp, top=False)
    return p


def main(argv: list[str] | None = None) -> int:
    from plaiting import provenance
    from plaiting.runlog import configure

    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    program = signal.getsignal(signal.SIGINT) is _interrupted_at_start
    if program:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # caught below from here
    provenance.COMMAND_LINE = " ".join(["jbox", *argv])
    try:
        configure(args.verbose, args.quiet, args.log)
    except OSError as exc:
        sys.stderr.write(f"error: cannot open the log file ({exc.strerror}) (--log {args.log}):"
                         " choose a writable path\n")
        return 2
    try:
        code = _dispatch(args)
        sys.stdout.flush()  # here, so a reader gone away is seen by the handler below
        return code
    except BrokenPipeError:
        return _reader_gone()
    finally:
        if program:  # the command is over: a Ctrl-C while exiting must not change its status
            signal.signal(signal.SIGINT, signal.SIG_IGN)


def _reader_gone() -> int:
    """The reader of stdout closed it (``jbox analyse RUN | head``): stop quietly, exit 141
    as a program stopped by SIGPIPE does. stdout is pointed at /dev/null so the interpreter's
    flush at exit finds no pipe to complain about."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError):  # no file descriptor behind stdout (a captured stream)
        pass
    return 141


def _dispatch(args) -> int:
    """Run the command; its errors as one line and an exit status."""
    try:
        return int(args.func(args) or 0)
    except (InputError, RunFileError, CheckpointError) as exc:
        if args.debug:
            raise
        _err(exc.line())
        return 2
    except StabilityError as exc:
        if args.debug:
            raise
        _err(exc.line() + " (frames written so far are kept)")
        return 1
    except KeyboardInterrupt:
        if args.command == "sweep":  # its runs checkpoint on their own, and the ledger keeps
            _err("error: interrupted (jbox sweep): its finished runs are in the ledger; run "
                 "the same command again and each unfinished run goes on from its last "
                 "checkpoint ('jbox sweep ... --check' lists them)")
        else:
            _err(f"error: interrupted (jbox {args.command}): no checkpoint yet, so it cannot "
                 "be resumed; run the command again")
        return 130


if __name__ == "__main__":
    sys.exit(main())
