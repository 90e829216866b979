"""Opening a run file without trusting it: every reader of run files goes through here.

:func:`open_run` opens a run file (or a killed run's ``.partial``) read-only and checks it
before anyone reads a number from it: the file is HDF5; its ``schema_version`` is one this
build reads (:data:`READABLE_SCHEMAS`); every group and dataset of the layout is there with
consistent lengths; the frame index is whole (``start + count`` within the rows, frames
contiguous and in step order, segment ids ascending within each frame); the per-segment
``/tow`` arrays cover every id (schema 2 on); and, with ``verify``, every dataset reads back
in full, which makes HDF5 check the Fletcher-32 checksum of every chunk written with one
(schema 2 on), so a flipped byte in a data region is an error here, not a wrong number
later. The attributes are checked against their digests (:mod:`dem.io.digests`): the ones
fixed for the run against ``meta_sha256`` (schema 2 on), every attribute against
``attrs_sha256`` (schema 3 on); a missing digest is damage, never a check skipped. Every
dataset the file promises (schema 3: ``series_names``, ``with_contacts``, ``tables``) must be
there, and the attributes a command reports must be what the writer writes (``status`` one
of its four words, ``steps`` a count, ``wall_s`` a duration, ``guards`` a JSON object). Any
failure is one :class:`RunFileError`: what is wrong, and how to fix it.

A killed run's partial whose last commit was cut short has a journal beside it
(:mod:`dem.io.journal`): it is opened through the journal, read-only, so the reader sees that
commit whole and writes nothing; opened "r+" (a writer), the journal is applied first.

What cannot be checked: HDF5's earliest file format (the one runs write, so that a killed
run stays readable) has no checksums on its own structures; a flipped byte there shows as
an unreadable object, or lands where nothing is read (the numbers are then the same).
Schema 1 files have no checksums at all; in schema 2 files the attributes the run updates
(status, steps, wall time, guards) are outside the checksum, so a plausible edit of those
reads as a fact there.
"""

from __future__ import annotations

import json
import math
import os
import tomllib

import h5py
import numpy as np

from dem.io.digests import attrs_digest, meta_digest
from dem.io.journal import JournaledFile, JournalError, has_journal, open_overlay
from dem.io.runfile import FRAME_STATS, OPTIONAL_ROW_DATASETS, ROW_DATASETS, SCHEMA_VERSION

READABLE_SCHEMAS = (1, 2, 3)
assert SCHEMA_VERSION in READABLE_SCHEMAS
FRAME_INDEX = ("time_s", "step", "start", "count")
TOW_ARRAYS = ("laid_time_s", "arc_length_m", "pulled_time_s", "rest_angle_rad")
READ_BLOCK_ROWS = 1 << 20  # rows read at a time when verifying (bounded memory)
FIX = "give a run file written by 'jbox run' (a killed run's RUN.h5.partial works)"
DAMAGED_FIX = "re-run the scenario, or restore the file"
STATUSES = ("running", "complete", "interrupted", "failed")


class RunFileError(Exception):
    """A file that is not a readable run file; :meth:`line` is the one-line message."""

    def __init__(self, path: str, what: str, fix: str = FIX) -> None:
        self.path, self.what, self.fix = str(path), what, fix
        super().__init__(self.line())

    def line(self) -> str:
        return f"error: {self.path} is not a readable jbox run file ({self.what}): {self.fix}"


def resolve(path: str) -> str:
    """``path``, or its ``.partial`` when only that exists (a killed run)."""
    path = str(path)
    if not os.path.lexists(path) and os.path.exists(path + ".partial"):
        return path + ".partial"
    return path


def _short(exc: BaseException, n: int = 60) -> str:
    text = str(exc).split("(", 1)[-1] if "(" in str(exc) else str(exc)
    text = " ".join(text.replace(")", " ").split())
    return text if len(text) <= n else text[: n - 3] + "..."


def open_run(path: str, mode: str = "r", *, verify: bool = True) -> h5py.File:
    """Open and check a run file (see the module docstring); raises RunFileError.

    ``mode``: "r", or "r+" for a writer that appends to the file (resume, analysis).
    ``verify``: read every dataset once (checksums); off only for quick status looks.
    """
    path = resolve(path)
    if not os.path.exists(path):
        raise RunFileError(path, "no such file", "check the path")
    if os.path.isdir(path):
        raise RunFileError(path, "it is a directory", "give the run file (RUN.h5) inside it")
    try:
        # a commit a kill cut short (a journal beside the file): a writer redoes it first,
        # a reader reads through it
        if mode != "r" and has_journal(path):
            JournaledFile(path, "r+").close()
        src = open_overlay(path) if mode == "r" else path
        if isinstance(src, JournaledFile):
            size, head = src.size, src.read(8)
            src.seek(0)
        else:
            size = os.path.getsize(path)
            with open(path, "rb") as fh:
                head = fh.read(8)
    except JournalError as exc:
        raise RunFileError(path, f"{_short(exc)}", DAMAGED_FIX) from None
    except OSError as exc:
        raise RunFileError(path, f"cannot read it: {_short(exc)}", "check its permissions"
                           ) from None
    if size == 0:
        raise RunFileError(path, "the file is empty")
    if head != b"\x89HDF\r\n\x1a\n":
        raise RunFileError(path, "not an HDF5 file")
    try:
        f = h5py.File(src, mode)
    except OSError as exc:
        raise RunFileError(path, f"damaged or truncated HDF5: {_short(exc)}") from None
    try:
        check(f, path, verify=verify)
    except RunFileError:
        f.close()
        raise
    except (OSError, KeyError, ValueError, TypeError, IndexError, RuntimeError) as exc:
        f.close()
        raise RunFileError(path, f"damaged: {exc.__class__.__name__} {_short(exc)}") from None
    return f


def schema_of(f: h5py.File, path: str) -> int:
    """The file's schema version, refused unless this build reads it."""
    if "schema_version" not in f.attrs:
        raise RunFileError(path, "no schema_version attribute, so not written by jbox")
    v = f.attrs["schema_version"]
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(()).item()
    if isinstance(v, bool | np.bool_) or not isinstance(v, int | np.integer) \
            or int(v) not in READABLE_SCHEMAS:
        v = v.item() if isinstance(v, np.generic) else v
        shown = repr(v.decode() if isinstance(v, bytes) else v)[:24]
        raise RunFileError(path, f"schema_version {shown}; this build reads "
                           + ", ".join(map(str, READABLE_SCHEMAS)),
                           "read it with the jbox version that wrote it")
    return int(v)


def _need(f: h5py.File, path: str, name: str) -> h5py.Dataset:
    obj = f.get(name)
    if not isinstance(obj, h5py.Dataset):
        raise RunFileError(path, f"dataset /{name} is missing (the file is damaged)")
    return obj


def _read_all(ds: h5py.Dataset) -> None:
    for s in range(0, ds.shape[0] if ds.shape else 1, READ_BLOCK_ROWS):
        ds[s : s + READ_BLOCK_ROWS] if ds.shape else ds[()]


def check(f: h5py.File, path: str, *, verify: bool = True) -> None:
    """Check an open run file's layout, index and (``verify``) checksums."""
    schema = schema_of(f, path)
    _check_digests(f, path, schema)
    _check_reported(f, path)
    for attr in ("status", "scenario_toml"):
        if attr not in f.attrs:
            raise RunFileError(path, f"attribute '{attr}' is missing")
    text = f.attrs["scenario_toml"]
    text = text.decode() if isinstance(text, bytes) else text
    if not isinstance(text, str):
        raise RunFileError(path, "attribute 'scenario_toml' is not text")
    try:
        tomllib.loads(text)
    except (tomllib.TOMLDecodeError, ValueError, RecursionError):
        raise RunFileError(path, "its stored scenario is not valid TOML (damaged)") from None
    for group in ("geometry", "tow", "frames", "series"):
        if not isinstance(f.get(group), h5py.Group):
            raise RunFileError(path, f"group /{group} is missing")
    frames = {k: _need(f, path, f"frames/{k}") for k in FRAME_INDEX + ROW_DATASETS}
    frames.update({k: _need(f, path, f"frames/{k}") for k in OPTIONAL_ROW_DATASETS
                   if k in f["frames"]})  # a compressible web's thickness
    stats = {k: _need(f, path, f"frames/{k}") for k in FRAME_STATS}
    n_frames = frames["time_s"].shape[0]
    n_rows = frames["seg_id"].shape[0]
    for k, ds in {**frames, **stats}.items():
        want = n_rows if k in ROW_DATASETS + OPTIONAL_ROW_DATASETS else n_frames
        if ds.shape[:1] != (want,):
            raise RunFileError(path, f"/frames/{k} has {ds.shape[0] if ds.shape else 0} rows, "
                               f"not {want}")
    start = frames["start"][:].astype(np.int64)
    count = frames["count"][:].astype(np.int64)
    step = frames["step"][:]
    _check_index(path, "frames", start, count, n_rows)
    if n_frames and np.any(np.diff(step) < 0):  # equal: an interrupt's frame after a frame
        raise RunFileError(path, "frame steps are not ascending (damaged index)")
    seg = frames["seg_id"][:].astype(np.int64)
    if n_rows:
        # ids ascend within every frame: a drop is allowed only where a frame starts
        drops = np.flatnonzero(np.diff(seg) <= 0) + 1
        if not np.isin(drops, start[count > 0]).all():
            raise RunFileError(path, "segment ids are not ascending within a frame (damaged)")
    tow = {k: _need(f, path, f"tow/{k}") for k in TOW_ARRAYS}
    n_tow = {ds.shape[0] for ds in tow.values()}
    if len(n_tow) != 1:
        raise RunFileError(path, "the /tow arrays differ in length")
    if schema >= 2 and n_frames and count[-1] > 0:
        last = seg[start[-1] : start[-1] + count[-1]]
        if int(last.max()) >= n_tow.pop():
            raise RunFileError(path, "the /tow arrays do not cover every segment id")
    _need(f, path, "series/time_s")
    if schema >= 3:
        _check_promised(f, path)
    series = [ds for ds in f["series"].values() if isinstance(ds, h5py.Dataset)]
    if len({ds.shape[0] for ds in series}) != 1:
        raise RunFileError(path, "the /series arrays differ in length")
    if "contacts" in f:
        c = f["contacts"]
        cs, cc = _need(f, path, "contacts/start"), _need(f, path, "contacts/count")
        if cs.shape[0] != n_frames or cc.shape[0] != n_frames:
            raise RunFileError(path, "/contacts has another number of frames than /frames")
        n_c = _need(f, path, "contacts/a").shape[0]
        _check_index(path, "contacts", cs[:].astype(np.int64), cc[:].astype(np.int64), n_c)
        for k in ("b", "point_m", "normal", "force_N"):
            if _need(f, path, f"contacts/{k}").shape[0] != n_c:
                raise RunFileError(path, f"/contacts/{k} has another length than /contacts/a")
        del c
    if verify:
        _verify(f, path)


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _check_digests(f: h5py.File, path: str, schema: int) -> None:
    """The attribute checksums: present where the schema has them, and matching."""
    for name, since, fn in (("meta_sha256", 2, meta_digest), ("attrs_sha256", 3, attrs_digest)):
        if name not in f.attrs:
            if schema >= since:
                raise RunFileError(path, f"its attribute checksum {name} is missing (the file "
                                   "is damaged or was edited)", DAMAGED_FIX)
            continue
        if _text(f.attrs[name]) != fn(f):
            raise RunFileError(path, "its attributes fail their checksum (the file is damaged "
                               "or was edited)", DAMAGED_FIX)


def _check_reported(f: h5py.File, path: str) -> None:
    """The root attributes commands report: what the writer writes, or damage."""
    a = f.attrs
    if "status" in a and _text(a["status"]) not in STATUSES:
        raise RunFileError(path, f"attribute 'status' is {_text(a['status'])[:20]!r}, not one of "
                           + ", ".join(STATUSES), DAMAGED_FIX)
    if "steps" in a:
        v = a["steps"]
        if not isinstance(v, int | np.integer) or isinstance(v, bool | np.bool_) or int(v) < 0:
            raise RunFileError(path, "attribute 'steps' is not a count of steps", DAMAGED_FIX)
    if "wall_s" in a:
        v = a["wall_s"]
        if not isinstance(v, float | int | np.floating | np.integer) or not (
                math.isfinite(float(v)) and float(v) >= 0):
            raise RunFileError(path, "attribute 'wall_s' is not a duration", DAMAGED_FIX)
    for name in ("guards", "versions", "series_names", "tables"):
        if name not in a:
            continue
        try:
            v = json.loads(_text(a[name]))
        except (ValueError, RecursionError):
            v = None
        want = list if name == "series_names" else dict
        if not isinstance(v, want):
            raise RunFileError(path, f"attribute '{name}' is not JSON of the expected kind "
                               "(damaged)", DAMAGED_FIX)


def _check_promised(f: h5py.File, path: str) -> None:
    """Schema 3: every dataset the file says it holds is there."""
    for name in json.loads(_text(f.attrs.get("series_names", "[]"))):
        _need(f, path, f"series/{name}")
    if bool(f.attrs.get("with_contacts", False)) and "contacts" not in f:
        raise RunFileError(path, "group /contacts is missing (the run recorded contacts)")
    for table, columns in json.loads(_text(f.attrs.get("tables", "{}"))).items():
        for col in columns:
            _need(f, path, f"{table}/{col}")


def _check_index(path: str, group: str, start: np.ndarray, count: np.ndarray, n: int) -> None:
    """Ragged index: rows of item i are [start[i], start[i] + count[i]), contiguous, in n."""
    if not len(start):
        return
    if np.any(count < 0) or np.any(start < 0) or int(start[0]) != 0:
        raise RunFileError(path, f"negative or shifted /{group} index (damaged)")
    if int(start[-1]) + int(count[-1]) > n:
        raise RunFileError(path, f"/{group} index points past its {n} rows (damaged)")
    if np.any(start[1:] != start[:-1] + count[:-1]):
        raise RunFileError(path, f"/{group} index is not contiguous (damaged)")


def _verify(f: h5py.File, path: str) -> None:
    """Read every dataset once: HDF5 checks each chunk's checksum (where written with one)."""
    bad: list[str] = []

    def visit(name: str, obj) -> None:
        if isinstance(obj, h5py.Dataset) and not bad:
            try:
                _read_all(obj)
            except OSError:
                bad.append(name)

    f.visititems(visit)
    if bad:
        raise RunFileError(path, f"data of /{bad[0]} fails its checksum or cannot be read "
                           "(the file is damaged)", DAMAGED_FIX)


__all__ = ["RunFileError", "READABLE_SCHEMAS", "open_run", "check", "schema_of", "resolve"]
