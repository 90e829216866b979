"""Stored analyses: written beside the run file, and used only while they match it.

A complete run file is never opened for writing again (HDF5 does not survive a kill or a full
disk in the middle of a change: the whole file can become unreadable). So ``jbox analyse
--store`` (and a sweep) writes the analysis beside the run, as ``RUN.h5.analysis.json``:
the text is made in memory, the free space checked for it, written to
``RUN.h5.analysis.json.tmp``, synced and renamed over the old one, so a kill or a full disk at
any moment leaves the run file bit for bit as it was and the stored analysis either the old
one or the new one, whole.

The file says what it analysed (:func:`identity`): the run file's status and steps, its
number of frames and the digest of its frame index, and its attribute digests. A stored
analysis is used (:func:`stored_metrics`) only while the run file still has that identity;
after a resume, a re-run or an edit it is ignored and the metrics are computed again. An
``/analysis`` group inside an old run file (written by earlier versions) is never used: it
does not say what it analysed. Layout::

    {"format": "jbox-analysis", "version": 1,
     "analysed": {identity}, "metrics": {the keys of 'jbox analyse --json'}}
"""

from __future__ import annotations

import json
import os

import h5py

from dem.io.atomic import write_bytes_atomic
from dem.io.digests import frames_digest
from dem.io.diskspace import ensure_free

FORMAT, VERSION = "jbox-analysis", 1
SUFFIX = ".analysis.json"


def analysis_path(run_path: str | os.PathLike) -> str:
    """Where the analysis of ``run_path`` is stored: ``RUN.h5.analysis.json``."""
    return os.fspath(run_path) + SUFFIX


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def identity(f: h5py.File) -> dict:
    """What an analysis of the open run file ``f`` analysed: status, steps, frames (count
    and index digest) and the attribute digests (empty where the schema has none)."""
    a = f.attrs
    return {"status": _text(a.get("status", "")), "steps": int(a.get("steps", 0)),
            "n_frames": int(f["frames/time_s"].shape[0]), "frames_sha256": frames_digest(f),
            "meta_sha256": _text(a.get("meta_sha256", "")),
            "attrs_sha256": _text(a.get("attrs_sha256", ""))}


def identity_of(run_path: str | os.PathLike) -> dict | None:
    """:func:`identity` of the run file at ``run_path``; None when it cannot be read."""
    try:
        with h5py.File(os.fspath(run_path), "r") as f:
            return identity(f)
    except (OSError, KeyError, ValueError, TypeError):
        return None


def write_analysis(run_path: str | os.PathLike, metrics: dict, of: dict | None = None) -> str:
    """Store ``metrics`` of the run file at ``run_path`` beside it; returns the path written.

    ``of``: the run's :func:`identity` when the metrics were computed (default: read now;
    call under the run's writer lock so that no resume changes it meanwhile). Raises
    :class:`dem.io.diskspace.DiskFullError` (nothing written) when it does not fit.
    """
    run_path = os.fspath(run_path)
    of = of if of is not None else identity_of(run_path)
    if of is None:
        from dem.io.reader import RunFileError

        raise RunFileError(run_path, "it cannot be read to store its analysis")
    data = json.dumps({"format": FORMAT, "version": VERSION, "analysed": of,
                       "metrics": metrics}, sort_keys=True).encode()
    dest = analysis_path(run_path)
    ensure_free(os.path.dirname(os.path.abspath(dest)), len(data), "the stored analysis")
    write_bytes_atomic(dest, data)
    return dest


def read_stored(run_path: str | os.PathLike) -> dict | None:
    """The stored analysis document of ``run_path`` (format checked), or None."""
    try:
        with open(analysis_path(run_path), "rb") as fh:
            doc = json.loads(fh.read())
    except (OSError, ValueError, RecursionError):
        return None
    ok = (isinstance(doc, dict) and doc.get("format") == FORMAT
          and doc.get("version") == VERSION and isinstance(doc.get("analysed"), dict)
          and isinstance(doc.get("metrics"), dict))
    return doc if ok else None


def stored_metrics(run_path: str | os.PathLike, analyses, always=()) -> dict | None:
    """The stored metrics of ``run_path`` when they cover ``analyses`` (and ``always``) and
    the run file is still the one they analysed; else None (then compute them)."""
    doc = read_stored(run_path)
    if doc is None or doc["analysed"] != identity_of(run_path):
        return None
    m = doc["metrics"]
    return m if set(analyses) | set(always) <= set(m) else None


__all__ = ["analysis_path", "identity", "identity_of", "write_analysis", "read_stored",
           "stored_metrics"]
