"""Outputs are claimed before they are written: nothing a user has is lost to a new command.

Every command that writes a file checks it first (:func:`check_new_output`): an ``-o`` that
is a directory, in a missing or read-only folder, the same file as one of the command's
inputs (``os.path.samefile``: also another name of it), or that exists and is not a regular
file (a character or block device such as ``/dev/null``, a FIFO, a socket: replacing one
would take it from every other program that uses it) is refused whatever ``--force``
says; an existing output is refused without ``--force``, and for a run so are a killed
run's ``RUN.h5.partial`` and ``RUN.h5.ckpt``, which ``jbox resume`` can still continue.
While it writes, the command holds the output's writer lock (:func:`claim`, see
:mod:`dem.io.lock`), so a second command on the same output is refused, naming the first
one's pid, instead of deleting its files.
"""

from __future__ import annotations

import contextlib
import os
import stat
from collections.abc import Iterable, Iterator
from pathlib import Path

from dem.io.lock import LockedError, writer_lock
from plaiting.errors import InputError

RUN_SIDE_FILES = (".partial", ".ckpt")  # what a killed run leaves beside RUN.h5
SPECIAL = ((stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
           (stat.S_ISFIFO, "a FIFO"), (stat.S_ISSOCK, "a socket"))


def special_kind(path: str | Path) -> str | None:
    """What ``path`` is when it exists and is neither a regular file, a directory nor a
    symlink (a link itself is replaced by --force, never its target); else None."""
    try:
        mode = os.lstat(path).st_mode
    except (OSError, ValueError):
        return None
    return next((what for test, what in SPECIAL if test(mode)), None)


def _same(a: str | Path, b: str | Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_new_output(path: str, inputs: Iterable[str | Path] = (), *, force: bool = False,
                     flag: str = "-o", run_file: bool = False, folder: bool = False) -> None:
    """Refuse an output that cannot or must not be written (InputError, exit 2).

    ``run_file``: the output is a run file, so its ``.partial`` and ``.ckpt`` count as
    existing too. ``folder``: the output is a folder (a report), which may exist.
    """
    p = Path(path)
    where = f"{flag} {path}"
    for src in inputs:
        if src is not None and (_same(p, src) or (run_file and _same(f"{p}.partial", src))):
            raise InputError("output is the same file as an input", f"{where}, input {src}",
                             "write to another name (--force never overwrites an input)")
    for name in [p, *(Path(f"{p}{s}") for s in RUN_SIDE_FILES if run_file)]:
        kind = special_kind(name)
        if kind:
            raise InputError(f"output is {kind}, not a regular file",
                             where if name == p else f"{where}, {name}",
                             "give a file name (--force replaces regular files only)")
    if p.is_dir() and not folder:
        raise InputError("output is a directory", where, "give a file name, e.g. "
                         f"{p / 'run.h5'}" if run_file else "give a file name")
    if folder and p.exists() and not p.is_dir():
        raise InputError("output is not a folder", where, "give a folder")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise InputError("output folder does not exist", where, "create the folder first")
    if not os.access(parent, os.W_OK):
        raise InputError("output folder is not writable", where, "choose a writable folder")
    if force or folder:
        return
    left = [s for s in RUN_SIDE_FILES if run_file and os.path.lexists(f"{p}{s}")]
    if left:
        raise InputError(f"a stopped run's {p.name}{left[0]} exists", where,
                         f"continue it with 'jbox resume {path}', or start afresh with --force"
                         if os.path.lexists(f"{p}.ckpt") else
                         "it stopped before its first checkpoint, so it cannot be resumed: "
                         "add --force to start afresh, or choose another name")
    if os.path.lexists(p):
        raise InputError("output exists", where, "choose another name or add --force")


def remove_run_side_files(path: str) -> None:
    """``--force``: drop a stopped run's ``.partial`` and ``.ckpt`` (under the lock)."""
    for s in RUN_SIDE_FILES:
        with contextlib.suppress(FileNotFoundError):
            os.remove(f"{path}{s}")


@contextlib.contextmanager
def claim(path: str, flag: str = "-o") -> Iterator[None]:
    """Hold ``path``'s writer lock for the block; another holder is an InputError."""
    try:
        lock = writer_lock(str(path))
        lock.__enter__()
    except LockedError as exc:
        holder = f"process {exc.pid}" if exc.pid else "another process"
        raise InputError(f"output is being written by {holder}", f"{flag} {path}",
                         "wait for it to finish, or choose another name") from None
    try:
        yield
    finally:
        lock.__exit__(None, None, None)


__all__ = ["check_new_output", "claim", "remove_run_side_files", "RUN_SIDE_FILES"]
