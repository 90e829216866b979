"""Free disk space, checked before a write rather than discovered half-way through one.

HDF5 does not recover from a write that fails for lack of space: the file's end-of-address
moves past its real end and the whole file becomes unreadable, every flushed frame with it.
So writers ask :func:`ensure_free` for the bytes a write can take (an upper bound) plus
:data:`RESERVE_BYTES` kept for closing the file, and stop cleanly on
:class:`DiskFullError` while the file on disk is still whole. It is an ``OSError`` with
``errno.ENOSPC``, like the real one, so one handler serves both. (The run writer's HDF5
writes go through a journal, :mod:`dem.io.journal`, so there a write that fails for lack of
space fails the commit and leaves the file at the last one, whole; the check still stops a
run cleanly, with its message, before that.)
"""

from __future__ import annotations

import errno
import os

RESERVE_BYTES = 256 * 1024  # metadata and closing writes, on top of each write's own bound


class DiskFullError(OSError):
    """Not enough free space for the next write (errno ENOSPC)."""

    def __init__(self, folder: str, need: int, free: int, what: str) -> None:
        super().__init__(errno.ENOSPC, f"disk full: {what} needs {need / 1e6:.2f} MB, "
                         f"{free / 1e6:.2f} MB free in {folder}")
        self.folder, self.need, self.free_bytes = folder, need, free


def free_bytes(folder: str) -> int:
    """Bytes an unprivileged writer may still use in ``folder``'s file system."""
    st = os.statvfs(folder)
    return st.f_bavail * st.f_frsize


def ensure_free(folder: str, nbytes: int, what: str) -> None:
    """Raise DiskFullError unless ``nbytes`` + the reserve fit in ``folder``."""
    need = int(nbytes) + RESERVE_BYTES
    free = free_bytes(folder)
    if free < need:
        raise DiskFullError(folder, need, free, what)


def is_disk_full(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT)


__all__ = ["DiskFullError", "ensure_free", "free_bytes", "is_disk_full", "RESERVE_BYTES"]
