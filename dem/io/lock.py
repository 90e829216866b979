"""One writer per output: an exclusive advisory lock held for the life of a write.

A run (and a resume, a recording, an analysis stored into a run file) takes
:func:`writer_lock` on its output before it touches anything of that name: the lock file
``<output>.lock`` beside it is locked with ``fcntl.flock(LOCK_EX | LOCK_NB)`` and holds the
holder's pid as text. A second writer on the same output gets :class:`LockedError` at
once, naming that pid, instead of deleting the first one's ``.partial`` under it. The lock
goes with the process: a killed writer's lock is released by the kernel, so a stale lock
file never blocks (it is simply locked again). The holder deletes the lock file when it
lets go; a writer that locked a file another writer then deleted notices (the path no
longer names the inode it locked) and locks again, so two writers never both hold it.
Within one process the lock is re-entrant (a command that holds it may call a run that
takes it again): flock itself would refuse a second open file description of the same
process.

flock is advisory and local: it does not guard against programs that do not take it, and
on some network file systems it is not shared between machines.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator


class LockedError(Exception):
    """The output is being written by another process (``pid``, or None when unknown)."""

    def __init__(self, path: str, pid: int | None) -> None:
        self.path, self.pid = path, pid
        holder = f"process {pid}" if pid else "another process"
        super().__init__(f"{path} is being written by {holder}")


def lock_path(output: str) -> str:
    return str(output) + ".lock"


def _holder(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None


_HELD: dict[str, list[int]] = {}  # lock path -> [fd, depth] held by this process


def acquire(output: str) -> int:
    """Lock ``output`` for writing; returns the lock's file descriptor (see :func:`release`).

    Raises LockedError when another process holds it.
    """
    path = os.path.abspath(lock_path(output))
    if path in _HELD:
        _HELD[path][1] += 1
        return _HELD[path][0]
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            pid = _holder(fd)
            os.close(fd)
            raise LockedError(str(output), pid) from None
        try:  # the holder may have deleted the file between our open and our lock
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)
    os.ftruncate(fd, 0)
    with contextlib.suppress(OSError):  # the pid is for messages: a full disk still locks
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    _HELD[path] = [fd, 1]
    return fd


def release(output: str, fd: int) -> None:
    """Let go (the outermost release deletes the lock file while still holding it)."""
    path = os.path.abspath(lock_path(output))
    held = _HELD.get(path)
    if held is not None and held[0] == fd:
        held[1] -= 1
        if held[1] > 0:
            return
        del _HELD[path]
    with contextlib.suppress(OSError):
        if os.path.samestat(os.fstat(fd), os.stat(path)):
            os.remove(path)
    os.close(fd)


@contextlib.contextmanager
def writer_lock(output: str) -> Iterator[None]:
    """``with writer_lock(out):`` hold the output's lock for the block."""
    fd = acquire(output)
    try:
        yield
    finally:
        release(output, fd)


__all__ = ["LockedError", "acquire", "release", "writer_lock", "lock_path"]
