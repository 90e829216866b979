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
import json  # noqa: E402

from dem.io.reader import RunFileError, open_run  # noqa: E402
from plaiting.cli_help import Parser, VersionAction, add_common  # noqa: E402
from plaiting.errors import InputError, StabilityError  # noqa: E402
from plaiting.metrics_text import format_metrics  # noqa: E402
from plaiting.outputs import check_new_output, claim, remove_run_side_files  # noqa: E402
from plaiting.sim.checkpoint import CheckpointError  # noqa: E402

TILT_HELP = (
    "bed tilt is in degrees, positive when the outer-wall side of the outlet bed is higher"
)


def _logged(line: str, level: str = "info") -> str:
    """``line`` into the --log file only (what the terminal gets is printed by the caller):
    the end, interrupt and error lines of a command belong in the file too. Returns it."""
    import logging

    from plaiting.runlog import log

    log.log(getattr(logging, level.upper()), line, extra={"file_only": True})
    return line


def _err(line: str) -> None:
    """An error line on stderr and in the --log file."""
    sys.stderr.write(_logged(line, "error") + "\n")


def _load_model(args):
    """The run's Model from the command's scenario, --set, --seed and --sim-time (the one
    loader, :func:`plaiting.sim.run_loop.load_model`, which plaiting.run uses too)."""
    from plaiting.sim.run_loop import load_model

    return load_model(args.scenario, list(args.set or []), seed=getattr(args, "seed", None),
                      sim_time_s=getattr(args, "sim_time", None))


def cmd_run(args) -> int:
    from plaiting.runlog import log
    from plaiting.sim.run_loop import DiskFull, execute

    model = _load_model(args)
    inputs = [args.scenario]
    # what no --force changes first; what exists is checked under the lock (a running
    # writer is named as such, not taken for a stopped run)
    check_new_output(args.output, inputs, force=True, run_file=True)
    if args.rerun:
        check_new_output(args.rerun, [*inputs, args.output], force=args.force,
                         flag="--rerun")
        if os.path.abspath(args.rerun) == os.path.abspath(args.output):
            raise InputError("--rerun is the run file", f"--rerun {args.rerun}",
                             "give the recording its own name (RUN.rrd)")
    from plaiting.sim.run_size import check_fits

    check_fits(model, args.output, f"-o {args.output}")  # before the first step
    with claim(args.output):
        # checked again under the lock: another run may have made them meanwhile
        check_new_output(args.output, inputs, force=args.force, run_file=True)
        if args.force:
            remove_run_side_files(args.output)  # a stale run of this name, not running
        recorder = None
        if args.rerun:
            from plaiting.recording.online import make_recorder

            recorder = make_recorder(args.rerun, model)
        progress = not args.quiet and sys.stderr.isatty()
        r = model.run
        log.info(f"run {args.scenario} (seed {r.seed}): {r.sim_time_s:g} s "
                 f"simulated in {model.n_steps} steps of {model.solver.dt_s * 1e3:g} ms, a "
                 f"frame every {r.frame_interval_s:g} s -> {args.output}")
        try:
            res = execute(model, args.output, progress=progress, recorder=recorder,
                          status_every_s=args.status_every)
        except KeyboardInterrupt:  # before the loop took over Ctrl-C
            return _interrupted(args.output, None)
        except DiskFull as exc:
            _err(exc.line())
            return 1
    end = _logged(f"{res.status}: {res.steps} steps, {res.sim_time_s:.2f} s simulated in "
                  f"{res.wall_s:.1f} s -> {res.path}")
    if not args.quiet:
        print(end)
    return _interrupted(args.output, res.sim_time_s) if res.status == "interrupted" else 0


def _interrupted(out: str, t_s: float | None) -> int:
    """One line for an interrupted run: can it be resumed? Returns 130."""
    from plaiting.sim import checkpoint

    when = f" at t = {t_s:.2f} s" if t_s is not None else " during start-up"
    if os.path.exists(checkpoint.ckpt_path(out)):
        _err(f"error: interrupted{when} ({out}): continue it with 'jbox resume {out}'")
    else:
        _err(f"error: interrupted{when} ({out}): no checkpoint yet, so it cannot be resumed; "
             "run it again with --force")
    return 130


def cmd_resume(args) -> int:
    from plaiting.sim import checkpoint
    from plaiting.sim.run_loop import DiskFull, current_versions, resume

    run = args.run[: -len(".partial")] if args.run.endswith(".partial") else args.run
    present = [p for p in (run, run + ".partial") if os.path.exists(p)]
    if not present:
        raise InputError("run file not found", args.run, "check the path")
    with claim(run, "run"):
        if not os.path.exists(checkpoint.ckpt_path(run)):
            raise InputError("no checkpoint to resume from", checkpoint.ckpt_path(run),
                             "the run ended complete, or stopped before its first checkpoint "
                             "(run.checkpoint_interval_s): run it again")
        path = run + ".partial" if os.path.exists(run + ".partial") else run
        with open_run(path) as f:  # whole and readable before anything is appended
            if f.attrs.get("status") == "complete" and path == run:
                raise InputError("run is already complete", run, "nothing to resume")
            checkpoint.check_identity(run, f, current_versions())
        from plaiting.runlog import log

        log.info(f"resume {run} from its last checkpoint ({checkpoint.ckpt_path(run)})")
        try:
            res = resume(run, progress=not args.quiet and sys.stderr.isatty(),
                         status_every_s=args.status_every)
        except KeyboardInterrupt:
            return _interrupted(run, None)
        except DiskFull as exc:
            _err(exc.line())
            return 1
    end = _logged(f"{res.status}: resumed to step {res.steps}, {res.sim_time_s:.2f} s "
                  f"simulated -> {res.path}")
    if not args.quiet:
        print(end)
    return _interrupted(run, res.sim_time_s) if res.status == "interrupted" else 0


def analyse_file(path: str, only: list[str] | None = None) -> dict:
    """What ``jbox analyse [--only NAME ...]`` prints, as a dict
    (:func:`plaiting.metrics.analyse_run`, the one entry point)."""
    from plaiting.metrics import analyse_run

    return analyse_run(path, only, trim=True)


def cmd_analyse(args) -> int:
    if not args.store:
        res = analyse_file(args.run, args.only)
    else:
        res = _analyse_and_store(args)
        if isinstance(res, int):
            return res
    _print_metrics(res, args.json)
    return 0


def _print_metrics(res: dict, as_json: bool) -> None:
    if as_json:
        from plaiting.jsonsafe import json_safe

        print(json.dumps(json_safe(res, finite=False), indent=2))
    else:
        print(format_metrics(res))


def _analyse_and_store(args) -> dict | int:
    """``analyse --store``: the metrics, stored beside the run file (never in it: see
    plaiting.analysis.stored); a full disk prints them, says so in one line and is exit 1."""
    from dem.io.diskspace import is_disk_full
    from plaiting.analysis.stored import analysis_path, identity_of, write_analysis

    if args.run.endswith(".partial"):
        raise InputError("cannot store the analysis of an unfinished run", args.run,
                         f"resume it first ('jbox resume {args.run[:-8]}'), or leave out "
                         "--store")
    dest = analysis_path(args.run)
    check_new_output(dest, [args.run], force=True, flag="--store")
    with claim(args.run, "run"):  # no resume changes the run while it is analysed
        res = analyse_file(args.run, args.only)
        try:
            write_analysis(args.run, res, identity_of(args.run))
        except OSError as exc:
            if not is_disk_full(exc):
                raise
            _print_metrics(res, args.json)
            sys.stderr.write(f"error: {exc.strerror or exc} ({dest}): the analysis is printed "
                             "but not stored, and the run file is unchanged; free some space "
                             "and run it again\n")
            return 1
    return res


def cmd_bench(args) -> int:
    from plaiting.bench.loop import run_bench

    if args.scene:
        from plaiting.bench.steady import bench_scene, format_scene_bench

        res = bench_scene(args.scene, args.sim_time, args.set)
        print(json.dumps(res, indent=2) if args.json else format_scene_bench(res))
        return 0
    res = run_bench(sizes=args.sizes, steps=args.steps)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        from plaiting.bench.loop import format_bench

        print(format_bench(res))
    return 0


def cmd_record(args) -> int:
    from plaiting.recording.replay import record_from_runfile

    check_new_output(args.output, [args.run], force=True)
    open_run(args.run).close()  # whole and readable before the recording is started
    with claim(args.output):
        check_new_output(args.output, [args.run], force=args.force)
        info = record_from_runfile(args.run, args.output, overlays=args.overlays)
    if not args.quiet:
        print(f"{info['n_frames']} frames -> {info['rrd_path']} ({info['bytes'] / 1e6:.1f} MB)")
    return 0


def cmd_view(args) -> int:
    from plaiting.recording.replay import view

    if not os.path.exists(args.path) and not os.path.exists(args.path + ".partial"):
        raise InputError("file not found", args.path, "give a RUN.rrd or RUN.h5")
    view(args.path)
    return 0


def cmd_state(args) -> int:
    from plaiting.provenance import versions
    from plaiting.sim import state

    src = args.run
    if not os.path.exists(src) and not os.path.exists(src + ".partial") and \
            not os.path.exists(src + ".ckpt"):
        raise InputError("run not found", src, "give a run file or its .ckpt")
    if not args.output.endswith(state.SUFFIX):
        raise InputError(f"a state file's name ends in {state.SUFFIX}", f"-o {args.output}",
                         f"name it like {os.path.splitext(args.output)[0]}{state.SUFFIX}")
    check_new_output(args.output, [src, src + ".ckpt"], force=args.force)
    with claim(args.output):
        head = state.export(src, args.output, args.at, versions(), " ".join(
            ["jbox", *sys.argv[1:]]))
    if not args.quiet:
        size = os.path.getsize(args.output) / 1e6
        print(f"state at t = {head['time_s']:g} s ({head['segments']} segments, "
              f"{size:.1f} MB) -> {args.output}")
    return 0


def cmd_export(args) -> int:
    from plaiting.export.vtkhdf import export_vtkhdf, fields_path

    open_run(args.run).close()  # whole and readable before the export is started
    out = args.output or os.path.splitext(args.run)[0] + ".vtkhdf"
    check_new_output(out, [args.run], force=True)
    with claim(out):
        check_new_output(out, [args.run], force=args.force)
        if args.fields:
            check_new_output(fields_path(out), [args.run], force=args.force, flag="--fields")
        info = export_vtkhdf(args.run, out, fields=args.fields)
    if not args.quiet:
        print(f"{info['n_frames']} frames, {info['n_segment_rows']} segment rows"
              f"{', contact forces' if info['contacts'] else ''} -> {info['path']} "
              f"({info['bytes'] / 1e6:.1f} MB); open it in ParaView (VTKHDF reader)")
        fl = info.get("fields")
        if fl and "shape" in fl:
            print(f"coarse-grained fields, {fl['shape'][1]} x {fl['shape'][0]} nodes (kernel "
                  f"{fl['kernel_width_m']:g} m, averaged {fl['window_s'][0]:g}-"
                  f"{fl['window_s'][1]:g} s) -> {fl['path']}; open it beside")
        elif fl:
            print(f"no coarse-grained fields: {fl['reason']}")
    return 0


def cmd_tilt_noise(args) -> int:
    from plaiting.analysis.common import TowShape
    from plaiting.analysis.process import fill_end_s
    from plaiting.analysis.tilt_noise import format_noise, noise_tests, steady_frames
    from plaiting.geometry import JBoxGeometry

    if args.every < 1:
        raise InputError(f"--every {args.every}", "--every", "give a whole number >= 1")
    with open_run(args.run) as f:
        if "geometry" not in f or "tow" not in f or "frames" not in f:
            raise InputError("not a J-box run with frames", args.run, "give a jbox run file")
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        tow = TowShape.from_attrs(f["tow"].attrs)
        pulled = f["tow"]["pulled_time_s"][:] if "pulled_time_s" in f["tow"] else []
        start = args.from_s if args.from_s is not None else fill_end_s(f, pulled)
        if start is None:
            raise InputError("the box never filled", args.run, "give --from-s S")
        frames = ((p, a) for _, p, a in steady_frames(f, start, args.every))
        res = noise_tests(frames, geom, tow)
    res["from_s"] = start
    if args.json:
        from plaiting.jsonsafe import json_safe

        print(json.dumps(json_safe(res, finite=False), indent=2))
    else:
        print(f"frames from t = {start:.1f} s, every {args.every}")
        print(format_noise(res))
    return 0


def cmd_keys(args) -> int:
    from plaiting.scenario import SECTIONS
    from plaiting.scenario_keys import markdown, text_table

    if args.section and args.section not in SECTIONS:
        from plaiting.errors import nearest

        raise InputError(f"unknown section '{args.section}'", "jbox keys",
                         nearest(args.section, list(SECTIONS)))
    print(markdown() if args.markdown else text_table(args.section))
    return 0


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
