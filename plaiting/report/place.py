"""A report is built in a temporary folder and put in place only when it is complete.

``jbox report ... -o OUT`` writes every file into a build folder first (under OUT's writer
lock, :func:`plaiting.outputs.claim`); a kill, a full disk or a failing analysis there leaves
OUT as it was (absent, or the previous report) and never a half-written ``index.html``. When
OUT does not exist the build folder is ``OUT.partial/`` beside it, renamed to OUT in one step
when complete. Into a folder that exists (``--force`` over an older report, an empty folder,
or a folder of the user's own such as ``.``) the build folder is ``OUT/.report.partial/``
and the files are moved from it one at a time, ``index.html`` taken away first and put back
last, so an ``index.html`` that is there is always a whole page. A stale build folder of a
killed report is removed when the next report starts.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from plaiting.errors import InputError

INDEX = "index.html"


INNER = ".report.partial"  # the build folder inside an existing OUT
TRASH = ".report.old"  # what a report moved into OUT replaces, removed at the end


def partial_of(out: Path) -> Path:
    """The build folder of ``out``: beside it while it does not exist, else inside it."""
    out = Path(os.path.abspath(out))
    return out / INNER if out.is_dir() else out.with_name(out.name + ".partial")


def _clear(p: Path, out: Path) -> None:
    """Remove a stale build folder of ``out`` (ours by its name); refuse anything else."""
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    elif os.path.lexists(p):
        raise InputError(f"{p.name} is in the way of the report", f"-o {out}",
                         f"move {p} away (the report is built there first)")


@contextlib.contextmanager
def building(out: Path) -> Iterator[Path]:
    """``with building(out) as tmp:`` write the report into ``tmp``; on a normal exit it is
    put in place as ``out``, on an exception ``tmp`` is removed and ``out`` left as it was.
    Call under ``out``'s writer lock."""
    out = Path(os.path.abspath(out))
    tmp = partial_of(out)
    _clear(tmp, out)
    if out.is_dir():
        _clear(out / TRASH, out)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    put_in_place(tmp, out)


def put_in_place(tmp: Path, out: Path) -> None:
    """Move the complete report ``tmp`` to ``out`` (see the module docstring)."""
    if tmp.parent != out:  # out absent: one step
        os.rename(tmp, out)
        return
    trash = out / TRASH
    trash.mkdir()
    if os.path.lexists(out / INDEX):  # from here on no page points at half-moved figures
        os.rename(out / INDEX, trash / INDEX)
    for entry in sorted(os.listdir(tmp), key=lambda n: n == INDEX):  # index.html last
        dest = out / entry
        if os.path.lexists(dest):
            os.rename(dest, trash / f"{entry}.{len(os.listdir(trash))}")
        os.rename(tmp / entry, dest)
    os.rmdir(tmp)
    shutil.rmtree(trash, ignore_errors=True)


__all__ = ["building", "put_in_place", "partial_of"]
