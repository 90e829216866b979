"""Run files given on a report's command line, each over a window of its frames.

The tilt reports (``python -m plaiting.report.tilt_answer``, ``...bed_budget``,
``...lever_check``) take run files as ``RUN.h5@T0:T1`` (a window of its own, seconds) or
``RUN.h5`` over ``--from``/``--to``, and most of them a results ledger beside them
(``--ledger DIR``). This module holds that shared part of their arguments: the parse of one
``RUN.h5@T0:T1`` (:func:`parse_run_window`), the arguments (:func:`add_window_args`) and the
runs they name (:func:`run_windows`). Bad input is an InputError naming the argument.
"""

from __future__ import annotations

import argparse
import os

from plaiting.errors import InputError


def parse_run_window(text: str, where: str) -> tuple[str, float, float]:
    """``RUN.h5@T0:T1`` -> (path, t0, t1); an InputError naming ``where`` otherwise."""
    path, sep, win = text.rpartition("@")
    if not sep:
        raise InputError(f"'{text}' has no window", where, "write RUN.h5@T0:T1 (seconds)")
    try:
        t0, t1 = (float(x) for x in win.split(":"))
    except ValueError:
        raise InputError(f"'{win}' is not a window T0:T1", where,
                         "write RUN.h5@T0:T1 with two numbers (seconds)") from None
    if not t1 > t0:
        raise InputError(f"the window {win} ends before it starts", where, "give T0 < T1")
    if not os.path.exists(path):
        raise InputError(f"{path} does not exist", where, "give a complete run file (RUN.h5)")
    return path, t0, t1


def add_window_args(ap: argparse.ArgumentParser, ledger_help: str) -> None:
    """The run files (``RUN.h5[@T0:T1]``, any number), ``--ledger DIR``, ``--from`` and
    ``--to`` (s; ``t_from``, ``t_to``)."""
    ap.add_argument("runs", nargs="*", metavar="RUN.h5[@T0:T1]",
                    help="complete run files, each over its own window RUN.h5@T0:T1 (s) or "
                    "over --from/--to")
    ap.add_argument("--ledger", default=None, help=ledger_help)
    ap.add_argument("--from", dest="t_from", type=float, default=None,
                    help="window start (s; default: the fill's end)")
    ap.add_argument("--to", dest="t_to", type=float, default=None, help="window end (s)")


def run_windows(a: argparse.Namespace) -> list[tuple[str, float | None, float | None]]:
    """(path, t0, t1) per run file of :func:`add_window_args`' arguments: its own window
    where it gives one, else --from/--to. InputError where neither run files nor a ledger
    are given, or a window does not parse."""
    if not a.runs and not a.ledger:
        raise InputError("no run files and no ledger", "runs",
                         "give run files or --ledger DIR (a sweep's results ledger)")
    return [parse_run_window(text, "RUN.h5@T0:T1") if "@" in text
            else (text, a.t_from, a.t_to) for text in a.runs]


__all__ = ["parse_run_window", "add_window_args", "run_windows"]
