"""What each of ``jbox``'s own commands does: run, resume, analyse, bench, record, view,
state, export, tilt-noise and keys (the others live beside their packages: ``validate``,
``sweep``, ``report``, ``model1d``, ``continuum``, ``towline``).

Each ``cmd_*`` takes the parsed arguments of :func:`plaiting.cli.build_parser` and returns an
exit status; it raises :class:`~plaiting.errors.InputError` (exit 2) before it touches any
output, and :func:`plaiting.cli.main` turns what it raises into one line. Outputs are claimed
(:func:`plaiting.outputs.claim`) for the length of the command, so two commands never write
one file.
"""

from __future__ import annotations

import json
import os
import sys

from dem.io.reader import open_run
from plaiting.errors import InputError
from plaiting.metrics_text import format_metrics
from plaiting.outputs import check_new_output, claim, remove_run_side_files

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
    return _ended(args, args.output, res, f"{res.status}: {res.steps} steps, "
                  f"{res.sim_time_s:.2f} s simulated in {res.wall_s:.1f} s -> {res.path}")


def _ended(args, out: str, res, line: str) -> int:
    """The end of a run or resume: its line printed (unless -q) and logged; the exit status
    (an interrupted run's line says whether it can go on)."""
    end = _logged(line)
    if not args.quiet:
        print(end)
    return _interrupted(out, res.sim_time_s) if res.status == "interrupted" else 0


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
    return _ended(args, run, res, f"{res.status}: resumed to step {res.steps}, "
                  f"{res.sim_time_s:.2f} s simulated -> {res.path}")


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
