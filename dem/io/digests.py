"""Digests of a run file: what its checksums cover, and what "the same run" means.

HDF5's earliest file format (the one runs write, so that a killed run stays readable)
checksums no metadata, so the run file carries its own:

- ``meta_sha256`` (:func:`meta_digest`, schema 2 on): the attributes fixed for the run (root,
  ``/geometry``, ``/tow``; not the ones the run updates, :data:`MUTABLE_ATTRS`).
- ``attrs_sha256`` (:func:`attrs_digest`, schema 3 on): every attribute of every object in the
  file (status, steps, wall time, guards, the tables' attributes...), all but the two digests
  themselves, so nothing a command reports can be edited or flipped into a different fact.

Both are rewritten at every flush and at close. :func:`frames_digest` identifies the frames
a file holds (its frame index, up to a given frame): a checkpoint and a stored analysis
record it, and are used only beside a file whose frames still digest the same.
"""

from __future__ import annotations

import hashlib

import h5py
import numpy as np

DIGEST_ATTRS = ("meta_sha256", "attrs_sha256")
# root attributes the run updates as it goes; "tables" lists the small groups it has written
MUTABLE_ATTRS = ("status", "stop_reason", "guards", "wall_s", "steps", "tables",
                 *DIGEST_ATTRS)
FRAME_INDEX = ("time_s", "step", "start", "count")


def _value(v) -> object:
    return v.tolist() if isinstance(v, np.ndarray | np.generic) else v


def meta_digest(f: h5py.File) -> str:
    """SHA-256 of the attributes fixed for the run (root, /geometry, /tow; not
    :data:`MUTABLE_ATTRS`): a flipped byte in, say, the stored scenario would otherwise pass
    as a different run. Unchanged since schema 2, so old files check as they did."""
    h = hashlib.sha256()
    for group in ("/", "geometry", "tow"):
        g = f[group] if group in f else None
        if g is None:
            continue
        for k in sorted(g.attrs):
            if group == "/" and k in MUTABLE_ATTRS:
                continue
            h.update(f"{group}/{k}={_value(g.attrs[k])!r};".encode())
    return h.hexdigest()


def attrs_digest(f: h5py.File) -> str:
    """SHA-256 of every attribute of every group and dataset (names sorted), but the two
    digests: what a command reports of a run (its status, steps, wall time, guards) is
    covered like its scenario."""
    names: list[str] = []
    f.visit(names.append)
    h = hashlib.sha256()
    for name in ["/", *sorted(names)]:
        obj = f[name]
        for k in sorted(obj.attrs):
            if name == "/" and k in DIGEST_ATTRS:
                continue
            h.update(f"{name}/{k}={_value(obj.attrs[k])!r};".encode())
    return h.hexdigest()


def frames_digest(f: h5py.File, n_frames: int | None = None) -> str:
    """SHA-256 of the frame index (time, step, start, count) of the first ``n_frames`` frames
    (None: all): which frames a file held when a checkpoint or an analysis was made."""
    fr = f["frames"]
    n = fr["time_s"].shape[0] if n_frames is None else int(n_frames)
    h = hashlib.sha256(f"frames={n};".encode())
    for k in FRAME_INDEX:
        a = np.ascontiguousarray(fr[k][:n])
        h.update(f"{k}:{a.dtype.str}:".encode())
        h.update(a.tobytes())
    return h.hexdigest()


__all__ = ["meta_digest", "attrs_digest", "frames_digest", "MUTABLE_ATTRS", "DIGEST_ATTRS"]
