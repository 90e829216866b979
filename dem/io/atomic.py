"""Atomic file writes: a finished artefact appears whole under its name or not at all.

The bytes go to a temporary in the same folder (``.NAME.<random>.tmp``, so writers of one
path never share a temporary), are flushed and fsynced, then renamed over ``PATH`` (a rename
is atomic on one file system) and the folder is fsynced (best effort). Any failure, a kill's
KeyboardInterrupt included, removes the temporary and leaves what was at ``PATH`` before; a
SIGKILL can leave a temporary, which :func:`remove_temporaries` clears.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from pathlib import Path

_UMASK = os.umask(0o022)
os.umask(_UMASK)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary beside it and a rename."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_UMASK)  # as an ordinary new file (mkstemp makes it 0600)
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    # the rename itself on disk (best effort: not every file system allows it)
    with contextlib.suppress(OSError):
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def remove_temporaries(path: str | os.PathLike, older_than_s: float = 0.0) -> None:
    """Remove the temporaries killed writers of ``path`` left, those older than
    ``older_than_s`` (0: all of them; a positive age spares a live writer's)."""
    path = Path(path)
    for old in path.parent.glob(f".{path.name}.*.tmp"):
        with contextlib.suppress(OSError):
            if time.time() - old.stat().st_mtime >= older_than_s:
                old.unlink()
