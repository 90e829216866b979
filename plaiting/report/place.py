"""A report is built in a temporary folder and put in place only when it is complete.

``jbox report ... -o OUT`` writes every file into ``OUT.partial/`` first (under OUT's writer
lock, :func:`plaiting.outputs.claim`); a kill, a full disk or a failing analysis there leaves
OUT as it was (absent, or the previous report) and never a half-written ``index.html``. When
the report is complete the folder is renamed to OUT in one step (OUT absent or an empty
folder). Into a folder that already holds files (``--force`` over an older report, or a
folder of the user's own) the files are moved one at a time with ``index.html`` taken away
first and put back last, so an ``index.html`` that is there is always a whole page.
A stale ``OUT.partial`` of a killed report is removed when the next report starts.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

from plaiting.errors import InputError

INDEX = "index.html"


def partial_of(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


def _trash_of(out: Path) -> Path:
    return out.with_name(out.name + ".old")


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
    tmp, trash = partial_of(out), _trash_of(out)
    _clear(tmp, out)
    _clear(trash, out)
    tmp.mkdir()
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    put_in_place(tmp, out)


def put_in_place(tmp: Path, out: Path) -> None:
    """Move the complete report ``tmp`` to ``out`` (see the module docstring)."""
    try:
        os.rename(tmp, out)  # out absent, or an empty folder: one step
        return
    except OSError:
        if not out.is_dir():
            raise
    trash = _trash_of(out)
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
