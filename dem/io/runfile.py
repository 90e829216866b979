"""HDF5 run file: the versioned, documented layout every run writes and every tool reads.

Layout, ``schema_version`` 3 (all SI; readable with plain h5py and nothing else)::

    /                       attrs: schema_version (int), status ('running' | 'complete' |
                            'interrupted' | 'failed'), stop_reason (str), scenario_toml (str,
                            the validated scenario with every default filled in), seed (int),
                            versions (JSON str: the caller's package versions),
                            created_utc (str), checkpoint_interval_s (float: the
                            caller's checkpoint spacing), series_names (JSON list: the
                            /series datasets the file promises), with_contacts (bool),
                            tables (JSON {group: [columns]}: the tables written so far),
                            meta_sha256, attrs_sha256 (str: see dem.io.digests); at close
                            also guards (JSON), steps (int), wall_s (float)
    /geometry               attrs: the scene's geometry scalars (the caller's names, in m)
    /geometry/walls/<part>  (K, 2) float64: polyline of the wall *face* (the surface the tow
                            touches), one dataset per wall part; attr ``part_index`` (int)
    /tow                    attrs: segment_length_m, thickness_m, segment_mass_kg,
                            linear_density_kg_per_m, bending_stiffness
    /tow/laid_time_s        (S,) float64: time each segment left the feed, NaN for the one
                            still in it (S covers every id in the frames: schema 2 on)
    /tow/arc_length_m       (S,) float64: arc length of the segment centre from the tow start
    /tow/pulled_time_s      (S,) float64: time it was taken off the scene, NaN while still in it
    /tow/rest_angle_rad     (S,) float64: crimp rest angle of the joint between i-1 and i
    /frames/time_s          (F,) float64: sim time of each frame
    /frames/step            (F,) int64
    /frames/start, count    (F,) int64: frame f's segment rows are [start[f], start[f]+count[f])
    /frames/seg_id          (M,) int32: segment ids (tow order, 0 = first laid), ascending
    /frames/position_m      (M, 2) float32: segment centre
    /frames/angle_rad       (M,) float32: segment axis angle; the segment spans local x in
                            [-l/2, +l/2], its -l/2 end joined to segment id-1
    /frames/velocity_m_per_s (M, 2) float32
    /frames/thickness_m     (M,) float32 (optional: a compressible web) the segment's
                            thickness at the frame; without it every segment is
                            /tow attrs thickness_m thick (:func:`frame_thickness`)
    /frames/<stat>          (F,) float64 per-frame solver health: joint_gap_max_m,
                            overlap_p99_m, overlap_max_m, n_contacts
    /frames/wall_load_N     (F, P, 2) float64 (where the run has walls; files made before
                            it lack it): the normal and shear force the tow puts on each
                            of the P wall parts (row = part_index) over the frame's step
                            (:mod:`dem.wall_load`; :func:`read_wall_load`)
    /contacts/ (optional)   per-frame contacts, ragged like frames: start, count (F,); a, b
                            (C,) int32 (segment id, or -1 - wall part_index for a wall);
                            point_m (C, 2), normal (C, 2) (from a to b), force_N (C, 2)
                            (force on b by a)
    /series/<name>          (T,) float64 per-step scalars, one dataset per name; the names
                            are the caller's (``series_names``), time_s among them
    /controller/ (optional) the tilt controller's samples: time_s, tilt_measured_deg,
                            speed_ratio (nip speed / its base value)
    /<name>/ (optional)     any other small table the caller writes (``write_table``), e.g.
                            the level controller's time_s, level_m, nip_speed_m_per_s

Every dataset carries HDF5's Fletcher-32 checksum (and no compression, see FILTERS),
so a flipped byte in a data region is a read error (see :mod:`dem.io.reader`), not a wrong
number; the root attributes ``meta_sha256`` (the attributes fixed for the run) and
``attrs_sha256`` (every attribute, schema 3 on), rewritten at every flush and at close, do
the same for the attributes (:mod:`dem.io.digests`). Every dataset the layout promises
(``series_names``, ``/contacts`` with ``with_contacts``, each group in ``tables``) must be
there. Schema 2 files (no ``attrs_sha256``, no promise attributes) and schema 1 files (no
checksums, /tow one row short of the last frame's ids) are still read.

Per-frame and per-step datasets are chunked and resizable. The file is written under a
temporary name (``<name>.partial``) and flushed after every frame, so a killed run leaves a
readable file with every flushed frame; a finished (or interrupted) run is renamed to its
final name. HDF5 writes a flush as many separate writes, and a kill between two of them
would leave a file of two flushes (or one HDF5 will not open), so the writer writes through
a :class:`dem.io.journal.JournaledFile`: each flush is a commit, on disk whole or not at
all, and a kill during a commit leaves a journal the next reader reads through and the next
writer redoes.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import h5py
import numpy as np

from dem.io.digests import MUTABLE_ATTRS, attrs_digest, meta_digest  # noqa: F401 (re-exported)
from dem.io.journal import JournaledFile

SCHEMA_VERSION = 3  # 3: every attribute checksummed, the promised datasets named
# every dataset: checksums. No compression (its sizes and write times: docs/cli.md); the
# reason it was off (a moved chunk's old space reused before a flush that a kill never
# reaches) is gone with the journal, which puts a flush on disk whole or not at all
FILTERS = {"fletcher32": True}
ROW_DATASETS = ("seg_id", "position_m", "angle_rad", "velocity_m_per_s")  # per segment row
OPTIONAL_ROW_DATASETS = ("thickness_m",)  # per segment row, where the run has them
FRAME_STATS = ("joint_gap_max_m", "overlap_p99_m", "overlap_max_m", "n_contacts")


def _extendable(group: h5py.Group, name: str, shape_tail: tuple, dtype, chunk: int = 4096):
    return group.create_dataset(
        name,
        shape=(0, *shape_tail),
        maxshape=(None, *shape_tail),
        dtype=dtype,
        chunks=(chunk, *shape_tail),
        **FILTERS,
    )


def _touched_bytes(ds: h5py.Dataset, k: int) -> int:
    """Most new file space appending ``k`` rows to ``ds`` can take: the chunks it adds, and
    with compression every chunk it touches (a chunk whose size changes is moved)."""
    if k <= 0:
        return 0
    c = ds.chunks[0]
    n = ds.shape[0]
    row = ds.dtype.itemsize * int(np.prod(ds.shape[1:], dtype=np.int64))
    if ds.compression is None:  # checksummed chunks keep their size: rewritten in place
        chunks = -(-(n + k) // c) - (-(-n // c))
    else:
        chunks = (n + k - 1) // c - n // c + 1
    return chunks * c * row


def _append(ds: h5py.Dataset, values: np.ndarray) -> None:
    n = ds.shape[0]
    k = len(values)
    if k == 0:
        return
    ds.resize(n + k, axis=0)
    ds[n : n + k] = values


@dataclass
class WallPolyline:
    """A wall part's face as a polyline: name, index, (K, 2) points in m."""

    name: str
    index: int
    points: np.ndarray


class RunFileWriter:
    """Writes one run file incrementally; see the module docstring for the layout.

    Open with the final path; data goes to ``path + '.partial'`` until :meth:`close`, which
    renames it. Every :meth:`write_frame` is followed by a flush.
    """

    def __init__(
        self,
        path: str,
        *,
        scenario_toml: str,
        seed: int,
        versions: dict,
        geometry_attrs: dict,
        walls: list[WallPolyline],
        tow_attrs: dict,
        series_names: tuple[str, ...],
        with_contacts: bool = False,
        run_attrs: dict | None = None,
        with_thickness: bool = False,
    ) -> None:
        """``run_attrs``: more root attributes fixed for the run (e.g. its checkpoint
        interval), covered by ``meta_sha256`` like the others. ``with_thickness``: the frames
        get /frames/thickness_m (a compressible web)."""
        self.path = path
        self.tmp_path = path + ".partial"
        # default (earliest) format: no "open for write" flag, so a killed file stays readable;
        # written through a journal, so each flush reaches the disk whole; made under
        # another name and moved to tmp_path once its first commit is on disk, so a partial
        # is never an empty file
        self.jf = JournaledFile(self.tmp_path + ".new", "w")
        f = h5py.File(self.jf, "w")
        self.f = f
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["status"] = "running"
        f.attrs["stop_reason"] = ""
        f.attrs["scenario_toml"] = scenario_toml
        f.attrs["seed"] = int(seed)
        f.attrs["versions"] = json.dumps(versions, sort_keys=True)
        f.attrs["created_utc"] = versions.get("created_utc", "")
        for k, v in (run_attrs or {}).items():
            f.attrs[k] = v
        # what a reader must find (a dataset deleted later is damage, not "not recorded")
        f.attrs["series_names"] = json.dumps(list(series_names))
        f.attrs["with_contacts"] = bool(with_contacts)
        g = f.create_group("geometry")
        for k, v in geometry_attrs.items():
            g.attrs[k] = v
        wg = g.create_group("walls")
        for w in walls:
            ds = wg.create_dataset(w.name, data=np.asarray(w.points, dtype=np.float64),
                                   **FILTERS)
            ds.attrs["part_index"] = int(w.index)
        t = f.create_group("tow")
        for k, v in tow_attrs.items():
            t.attrs[k] = v
        self.tow = t
        for name in ("laid_time_s", "arc_length_m", "pulled_time_s", "rest_angle_rad"):
            _extendable(t, name, (), np.float64)
        fr = f.create_group("frames")
        self.frames = fr
        _extendable(fr, "time_s", (), np.float64, 256)
        _extendable(fr, "step", (), np.int64, 256)
        _extendable(fr, "start", (), np.int64, 256)
        _extendable(fr, "count", (), np.int64, 256)
        _extendable(fr, "seg_id", (), np.int32, 16384)
        _extendable(fr, "position_m", (2,), np.float32, 16384)
        _extendable(fr, "angle_rad", (), np.float32, 16384)
        _extendable(fr, "velocity_m_per_s", (2,), np.float32, 16384)
        if with_thickness:
            _extendable(fr, "thickness_m", (), np.float32, 16384)
        if walls:
            _extendable(fr, "wall_load_N", (max(w.index for w in walls) + 1, 2), np.float64,
                        256)
        for name in FRAME_STATS:
            _extendable(fr, name, (), np.float64, 256)
        self.contacts = None
        if with_contacts:
            c = f.create_group("contacts")
            self.contacts = c
            _extendable(c, "start", (), np.int64, 256)
            _extendable(c, "count", (), np.int64, 256)
            _extendable(c, "a", (), np.int32, 16384)
            _extendable(c, "b", (), np.int32, 16384)
            for name in ("point_m", "normal", "force_N"):
                _extendable(c, name, (2,), np.float32, 16384)
        s = f.create_group("series")
        self.series = s
        self.series_names = tuple(series_names)
        for name in self.series_names:
            _extendable(s, name, (), np.float64, 8192)
        self._n_rows = 0
        self._n_contacts = 0
        self._n_tow_written = 0
        self.flush()
        self.jf.rename(self.tmp_path)

    # -- resuming ---------------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """Lengths of the growing datasets now (what a checkpoint must truncate back to)."""
        c = {"frames": self.frames["time_s"].shape[0], "rows": self._n_rows,
             "series": self.series["time_s"].shape[0], "contacts": self._n_contacts,
             "tow": self.tow["laid_time_s"].shape[0]}
        return c

    def bytes_bound(self, n_rows: int, n_series: int, n_tow: int, n_contacts: int = 0) -> int:
        """Most disk space the next frame (``n_rows`` segment rows, ``n_contacts``), the
        ``n_series`` buffered steps and a tow of ``n_tow`` segments, then closing, can take:
        what the file can grow by, plus the commit's journal, which holds every page the
        commit changes until the file has them: the new chunks again, the tow arrays
        (rewritten whole), each partly filled last chunk (rewritten in place)."""
        fr, b = self.frames, 0
        rows = ROW_DATASETS + tuple(k for k in OPTIONAL_ROW_DATASETS if k in fr)
        for name in rows:
            b += _touched_bytes(fr[name], n_rows)
        for name, ds in fr.items():
            if name not in rows:
                b += _touched_bytes(ds, 1)
        for ds in self.series.values():
            b += _touched_bytes(ds, n_series)
        for ds in self.tow.values():  # rewritten whole, grown to n_tow
            if ds.compression is None:
                b += _touched_bytes(ds, max(n_tow - ds.shape[0], 0))
            else:  # every chunk may change size, so move
                b += -(-max(n_tow, 1) // ds.chunks[0]) * ds.chunks[0] * ds.dtype.itemsize
        if self.contacts is not None:
            for name, ds in self.contacts.items():
                b += _touched_bytes(ds, 1 if name in ("start", "count") else n_contacts)
        # the journal: the new chunks again, every partly filled last chunk, the tow
        groups = [fr, self.series] + ([self.contacts] if self.contacts else [])
        last_chunks = sum(ds.chunks[0] * ds.dtype.itemsize * int(np.prod(ds.shape[1:],
                                                                           dtype=np.int64))
                          for g in groups for ds in g.values() if ds.shape[0] % ds.chunks[0])
        tow = sum(ds.dtype.itemsize * max(n_tow, ds.shape[0], 1) for ds in self.tow.values())
        return 2 * b + tow + last_chunks

    def cut(self, counts: dict[str, int]) -> None:
        """Shrink every growing dataset back to ``counts`` (a checkpoint's, or the last
        flush's after a failed write); a shrink needs no new file space."""
        n_frames, n_rows = counts["frames"], counts["rows"]
        for name, ds in self.frames.items():
            ds.resize(n_rows if name in ROW_DATASETS + OPTIONAL_ROW_DATASETS else n_frames,
                      axis=0)
        for ds in self.series.values():
            ds.resize(counts["series"], axis=0)
        if self.contacts is not None:
            for name, ds in self.contacts.items():
                ds.resize(n_frames if name in ("start", "count") else counts["contacts"], axis=0)
        if "tow" in counts:
            for ds in self.tow.values():
                ds.resize(min(ds.shape[0], counts["tow"]), axis=0)
        self._n_rows, self._n_contacts = n_rows, counts["contacts"]

    @classmethod
    def reopen(cls, path: str, counts: dict[str, int]) -> RunFileWriter:
        """Reopen ``path + '.partial'`` for appending, cut back to ``counts`` (a checkpoint's
        :meth:`counts`): frames, rows, series and contacts written after it are dropped."""
        self = cls.__new__(cls)
        self.path = path
        self.tmp_path = path + ".partial"
        self.jf = JournaledFile(self.tmp_path, "r+")  # redoes a commit a kill cut short
        f = h5py.File(self.jf, "r+")
        self.f = f
        self.tow, self.frames, self.series = f["tow"], f["frames"], f["series"]
        self.contacts = f["contacts"] if "contacts" in f else None
        self.series_names = tuple(self.series)
        self.cut({k: v for k, v in counts.items() if k != "tow"})
        self._n_tow_written = self.tow["laid_time_s"].shape[0]
        f.attrs["status"] = "running"
        self.flush()
        return self

    # -- per-segment tow data -------------------------------------------------------------
    def write_tow(
        self,
        laid_time_s: np.ndarray,
        arc_length_m: np.ndarray,
        pulled_time_s: np.ndarray,
        rest_angle_rad: np.ndarray,
    ) -> None:
        """Write the per-segment arrays (S,) in full; S only grows between calls."""
        arrays = {
            "laid_time_s": laid_time_s,
            "arc_length_m": arc_length_m,
            "pulled_time_s": pulled_time_s,
            "rest_angle_rad": rest_angle_rad,
        }
        n = len(laid_time_s)
        for name, a in arrays.items():
            ds = self.tow[name]
            if ds.shape[0] != n:
                ds.resize(n, axis=0)
            ds[:] = np.asarray(a, dtype=np.float64)
        self._n_tow_written = n

    # -- per-frame data -------------------------------------------------------------------
    def write_frame(
        self,
        time_s: float,
        step: int,
        seg_id: np.ndarray,
        position_m: np.ndarray,
        angle_rad: np.ndarray,
        velocity_m_per_s: np.ndarray,
        stats: dict,
        contacts: dict | None = None,
        thickness_m: np.ndarray | None = None,
        wall_load_N: np.ndarray | None = None,
    ) -> None:
        """Append one frame: ids (n,), positions (n, 2), angles (n,), velocities (n, 2),
        thicknesses (n,) where the file has /frames/thickness_m, and the walls' load (P, 2)
        where it has /frames/wall_load_N (NaN when not given)."""
        fr = self.frames
        n = len(seg_id)
        _append(fr["time_s"], np.array([time_s]))
        _append(fr["step"], np.array([step]))
        _append(fr["start"], np.array([self._n_rows]))
        _append(fr["count"], np.array([n]))
        _append(fr["seg_id"], np.asarray(seg_id, dtype=np.int32))
        _append(fr["position_m"], np.asarray(position_m, dtype=np.float32).reshape(n, 2))
        _append(fr["angle_rad"], np.asarray(angle_rad, dtype=np.float32))
        _append(fr["velocity_m_per_s"], np.asarray(velocity_m_per_s, np.float32).reshape(n, 2))
        if "thickness_m" in fr:
            _append(fr["thickness_m"], np.asarray(thickness_m, dtype=np.float32).reshape(n))
        if "wall_load_N" in fr:
            shape = (1, *fr["wall_load_N"].shape[1:])
            _append(fr["wall_load_N"], np.full(shape, np.nan) if wall_load_N is None else
                    np.asarray(wall_load_N, np.float64).reshape(shape))
        for name in FRAME_STATS:
            _append(fr[name], np.array([float(stats.get(name, np.nan))]))
        self._n_rows += n
        if self.contacts is not None:
            c = self.contacts
            k = 0 if contacts is None else len(contacts["a"])
            _append(c["start"], np.array([self._n_contacts]))
            _append(c["count"], np.array([k]))
            if k:
                _append(c["a"], np.asarray(contacts["a"], np.int32))
                _append(c["b"], np.asarray(contacts["b"], np.int32))
                for name in ("point_m", "normal", "force_N"):
                    _append(c[name], np.asarray(contacts[name], np.float32).reshape(k, 2))
            self._n_contacts += k

    def write_table(self, name: str, columns: dict[str, list]) -> None:
        """Write (replace) a small group of equal-length 1-D columns, e.g. controller actions."""
        g = self.f.require_group(name)
        tables = json.loads(self.f.attrs.get("tables", "{}"))
        tables[name] = sorted({*tables.get(name, []), *columns})
        self.f.attrs["tables"] = json.dumps(tables, sort_keys=True)
        for k, v in columns.items():
            a = np.asarray(v, dtype=np.float64)
            if k in g:
                del g[k]
            g.create_dataset(k, data=a, chunks=True if a.size else None,
                             **(FILTERS if a.size else {}))

    def append_series(self, columns: dict[str, np.ndarray]) -> None:
        """Append buffered per-step scalars: every name in ``series_names``, equal lengths."""
        for name in self.series_names:
            _append(self.series[name], np.asarray(columns[name], dtype=np.float64))

    def _digests(self) -> None:
        self.f.attrs["meta_sha256"] = meta_digest(self.f)
        self.f.attrs["attrs_sha256"] = attrs_digest(self.f)

    def flush(self) -> None:
        """Write the digests, flush HDF5 and commit: on disk whole, or (a kill, a full disk)
        not at all."""
        self._digests()
        self.f.flush()
        self.jf.commit()
        self.flushed = self.counts()  # what a failed later write is cut back to
        n = self.flushed["frames"]
        self.flushed_time_s = float(self.frames["time_s"][n - 1]) if n else 0.0

    def close(self, status: str, stop_reason: str = "") -> str:
        """Mark the run's status, close and rename to the final path; returns it."""
        self.f.attrs["status"] = status
        self.f.attrs["stop_reason"] = stop_reason
        self._digests()
        self.f.flush()
        self.f.close()
        self.jf.commit()
        self.jf.close()
        os.replace(self.tmp_path, self.path)
        return self.path


def read_frame(f: h5py.File, index: int) -> dict:
    """One frame of an open run file as arrays: time_s, seg_id (n,), position_m (n, 2), ..."""
    fr = f["frames"]
    s = int(fr["start"][index])
    n = int(fr["count"][index])
    return {
        "time_s": float(fr["time_s"][index]),
        "step": int(fr["step"][index]),
        "seg_id": fr["seg_id"][s : s + n],
        "position_m": fr["position_m"][s : s + n].astype(np.float64),
        "angle_rad": fr["angle_rad"][s : s + n].astype(np.float64),
        "velocity_m_per_s": fr["velocity_m_per_s"][s : s + n].astype(np.float64),
        "thickness_m": frame_thickness(f, index),
    }


def frame_thickness(f: h5py.File, index: int) -> np.ndarray:
    """Thickness (n,) of each segment of frame ``index`` (m): /frames/thickness_m where the
    run recorded it (a compressible web), else the constant /tow attrs thickness_m."""
    fr = f["frames"]
    s = int(fr["start"][index])
    n = int(fr["count"][index])
    if "thickness_m" in fr:
        return fr["thickness_m"][s : s + n].astype(np.float64)
    return np.full(n, float(f["tow"].attrs.get("thickness_m", np.nan)))


def read_wall_load(f: h5py.File) -> dict[str, np.ndarray] | None:
    """The walls' load per frame: part name -> (F, 2) normal and shear force (N), from
    /frames/wall_load_N; None for a file made before it or without walls."""
    fr = f["frames"]
    if "wall_load_N" not in fr or "geometry" not in f or "walls" not in f["geometry"]:
        return None
    load = fr["wall_load_N"][:]
    return {name: load[:, int(ds.attrs["part_index"])]
            for name, ds in f["geometry/walls"].items()
            if int(ds.attrs["part_index"]) < load.shape[1]}


def read_contacts(f: h5py.File, index: int) -> dict | None:
    """Contacts of frame ``index`` (see layout), or None when the run did not record them."""
    if "contacts" not in f:
        return None
    c = f["contacts"]
    s = int(c["start"][index])
    n = int(c["count"][index])
    return {k: c[k][s : s + n] for k in ("a", "b", "point_m", "normal", "force_N")}
