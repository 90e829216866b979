"""Atomic file writes: a finished artefact appears whole under its name or not at all.

The bytes go to ``PATH.tmp``, are flushed and fsynced, then renamed over ``PATH`` (a rename
is atomic on one file system). Any failure, a kill's KeyboardInterrupt included, removes the
temporary and leaves what was at ``PATH`` before.
"""

from __future__ import annotations

import contextlib
import os


def write_bytes_atomic(path: str, data: bytes) -> None:
    """Write ``data`` to ``path`` through ``path + '.tmp'`` and a rename."""
    tmp = path + ".tmp"
    try:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.remove(tmp)
        raise
