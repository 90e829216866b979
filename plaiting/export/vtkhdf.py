"""A run file as a time-dependent VTKHDF file, for ParaView (and any VTK reader).

The run file's ragged frames (``start``/``count`` rows per frame) map straight onto VTKHDF's
time-dependent layout, where every step names the offsets of its rows in flat arrays. The
output is a ``PartitionedDataSetCollection`` (VTKHDF 2.2) with two blocks:

``tow``
    PolyData, one line cell per segment (its two end points, z = 0), per frame. Cell data:
    ``seg_id`` (tow order), ``laid_time_s`` (NaN for the segment still in the
    nozzle), ``arc_length_m`` (of the segment centre), ``angle_rad``,
    ``velocity_m_per_s`` (3 components, z = 0) and, when the run stored contacts,
    ``contact_force_N`` (net contact force on the segment, 3 components) and
    ``contact_force_sum_N`` (sum of the contact force magnitudes on it, what force-chain
    pictures colour by), ``radius_m`` (the capsule radius, half the tow thickness). Point
    data: ``laid_time_s`` (of the point's segment), so a point rendering colours the same,
    and ``radius_m``, which ParaView's Tube filter takes as the tube radius ("Vary Radius: By
    Absolute Scalar" on ``radius_m``) to draw every segment as the capsule it is.
``walls``
    PolyData, one polyline cell per wall part (the wall faces of ``/geometry/walls``), cell
    data ``part_index``; static: every step points at the same rows.

Rows are written frame by frame, so memory stays at one frame whatever the run's length.
Only h5py and numpy are needed to write; a VTK reader (``vtkHDFReader``, ParaView's VTKHDF
reader) reads it.
"""

from __future__ import annotations

import os

import h5py
import numpy as np

from dem.io.runfile import read_contacts

VERSION = (2, 2)
TOPOLOGIES = ("Vertices", "Lines", "Polygons", "Strips")  # VTKHDF PolyData order


def _ext(g: h5py.Group, name: str, tail: tuple = (), dtype=np.float64, chunk: int = 8192):
    return g.create_dataset(name, shape=(0, *tail), maxshape=(None, *tail), dtype=dtype,
                            chunks=(chunk, *tail))


def _append(ds: h5py.Dataset, values) -> None:
    values = np.asarray(values, dtype=ds.dtype)
    n = ds.shape[0]
    if len(values):
        ds.resize(n + len(values), axis=0)
        ds[n:] = values


def _type_attr(g: h5py.Group, name: str) -> None:
    # VTK reads Type as a fixed-length ASCII string
    g.attrs.create("Type", np.bytes_(name), dtype=h5py.string_dtype("ascii", len(name)))


def _polydata_group(root: h5py.Group, name: str, index: int) -> h5py.Group:
    g = root.create_group(name, track_order=True)
    g.attrs["Version"] = np.array(VERSION, dtype=np.int64)
    g.attrs["Index"] = np.int64(index)
    _type_attr(g, "PolyData")
    return g


def _steps(g: h5py.Group, times: np.ndarray) -> h5py.Group:
    s = g.create_group("Steps")
    s.attrs["NSteps"] = np.int64(len(times))
    s.create_dataset("Values", data=np.asarray(times, dtype=np.float64))
    return s


def _segment_ends(pos: np.ndarray, ang: np.ndarray, ell: float) -> np.ndarray:
    """(n, 2) centres and (n,) angles -> (2n, 3) end points, the -l/2 end first."""
    half = 0.5 * ell * np.column_stack([np.cos(ang), np.sin(ang)])
    ends = np.empty((2 * len(pos), 3))
    ends[0::2, :2] = pos - half
    ends[1::2, :2] = pos + half
    ends[:, 2] = 0.0
    return ends


def _contact_forces(f: h5py.File, index: int, seg_id: np.ndarray) -> tuple[np.ndarray, ...]:
    """Net contact force (n, 3) and sum of force magnitudes (n,) on each segment of a frame."""
    c = read_contacts(f, index)
    n = len(seg_id)
    net = np.zeros((n, 3))
    mag = np.zeros(n)
    if c is None or len(c["a"]) == 0 or n == 0:
        return net, mag
    a, b = c["a"], c["b"]
    force = c["force_N"].astype(np.float64)  # on b by a
    fabs = np.hypot(force[:, 0], force[:, 1])
    for ids, sign in ((b, 1.0), (a, -1.0)):
        row = np.searchsorted(seg_id, ids)
        ok = (ids >= 0) & (row < n)
        ok[ok] &= seg_id[row[ok]] == ids[ok]  # walls (negative ids) and pulled ids drop out
        for d in range(2):
            np.add.at(net[:, d], row[ok], sign * force[ok, d])
        np.add.at(mag, row[ok], fabs[ok])
    return net, mag


def _per_segment(values: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """``values[ids]``, NaN for ids past the tow record (the segment still in the nozzle)."""
    out = np.full(len(ids), np.nan)
    ok = ids < len(values)
    out[ok] = values[ids[ok]]
    return out


def export_vtkhdf(run_path: str, out_path: str, *, frames: slice | None = None) -> dict:
    """Write run file ``run_path`` as VTKHDF ``out_path`` (written to ``.partial``, renamed).

    ``frames``: which of the run's frames to export (default all). Returns a summary:
    ``n_frames``, ``n_segment_rows`` (line cells over all frames), ``contacts`` (bool),
    ``path``, ``bytes``.
    """
    tmp = out_path + ".partial"
    with h5py.File(run_path, "r") as f, h5py.File(tmp, "w") as o:
        fr = f["frames"]
        n_all = fr["time_s"].shape[0]
        pick = np.arange(n_all)[frames if frames is not None else slice(None)]
        times = fr["time_s"][:][pick]
        starts, counts = fr["start"][:][pick], fr["count"][:][pick]
        ell = float(f["tow"].attrs["segment_length_m"])
        radius = 0.5 * float(f["tow"].attrs["thickness_m"])  # the capsules' radius, m
        laid = f["tow/laid_time_s"][:]
        with_contacts = "contacts" in f
        n_steps = len(pick)

        root = o.create_group("VTKHDF", track_order=True)
        root.attrs["Version"] = np.array(VERSION, dtype=np.int64)
        _type_attr(root, "PartitionedDataSetCollection")
        tow = _polydata_group(root, "tow", 0)
        walls = _polydata_group(root, "walls", 1)
        asm = root.create_group("Assembly", track_order=True)  # VTK walks it in creation order
        asm["tow"] = h5py.SoftLink("/VTKHDF/tow")
        asm["walls"] = h5py.SoftLink("/VTKHDF/walls")

        # -- tow: one part per step, rows appended frame by frame ----------------------
        n_pts = _ext(tow, "NumberOfPoints", dtype=np.int64, chunk=256)
        pts = _ext(tow, "Points", (3,))
        topo = {}
        for t in TOPOLOGIES:
            g = tow.create_group(t)
            topo[t] = {k: _ext(g, k, dtype=np.int64, chunk=256 if k.startswith("Number")
                               else 8192)
                       for k in ("NumberOfCells", "NumberOfConnectivityIds", "Connectivity",
                                 "Offsets")}
        cd = tow.create_group("CellData")
        pd = tow.create_group("PointData")
        cells = {"seg_id": _ext(cd, "seg_id", dtype=np.int32),
                 "laid_time_s": _ext(cd, "laid_time_s"),
                 "arc_length_m": _ext(cd, "arc_length_m"),
                 "angle_rad": _ext(cd, "angle_rad"),
                 "velocity_m_per_s": _ext(cd, "velocity_m_per_s", (3,)),
                 "radius_m": _ext(cd, "radius_m")}
        if with_contacts:
            cells["contact_force_N"] = _ext(cd, "contact_force_N", (3,))
            cells["contact_force_sum_N"] = _ext(cd, "contact_force_sum_N")
        points = {"laid_time_s": _ext(pd, "laid_time_s"), "radius_m": _ext(pd, "radius_m")}
        row = 0
        for i, fi in enumerate(pick):
            s, n = int(starts[i]), int(counts[i])
            ids = fr["seg_id"][s : s + n]
            pos = fr["position_m"][s : s + n].astype(np.float64)
            ang = fr["angle_rad"][s : s + n].astype(np.float64)
            vel = fr["velocity_m_per_s"][s : s + n].astype(np.float64)
            _append(n_pts, [2 * n])
            _append(pts, _segment_ends(pos, ang, ell))
            for t in TOPOLOGIES:
                m = n if t == "Lines" else 0
                _append(topo[t]["NumberOfCells"], [m])
                _append(topo[t]["NumberOfConnectivityIds"], [2 * m])
                _append(topo[t]["Connectivity"], np.arange(2 * m))  # ids local to the step
                _append(topo[t]["Offsets"], np.arange(0, 2 * m + 1, 2))
            _append(cells["seg_id"], ids)
            _append(cells["laid_time_s"], _per_segment(laid, ids))
            _append(cells["arc_length_m"], (ids + 0.5) * ell)
            _append(cells["angle_rad"], ang)
            _append(cells["velocity_m_per_s"], np.column_stack([vel, np.zeros(n)]))
            _append(cells["radius_m"], np.full(n, radius))
            if with_contacts:
                net, mag = _contact_forces(f, int(fi), ids)
                _append(cells["contact_force_N"], net)
                _append(cells["contact_force_sum_N"], mag)
            _append(points["laid_time_s"], np.repeat(_per_segment(laid, ids), 2))
            _append(points["radius_m"], np.full(2 * n, radius))
            row += n
        rows = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64) \
            if n_steps else np.zeros(0, np.int64)
        st = _steps(tow, times)
        st.create_dataset("PartOffsets", data=np.arange(n_steps, dtype=np.int64))
        st.create_dataset("NumberOfParts", data=np.ones(n_steps, dtype=np.int64))
        st.create_dataset("PointOffsets", data=2 * rows)
        zero = np.zeros(n_steps, dtype=np.int64)
        st.create_dataset("CellOffsets", data=np.column_stack([zero, rows, zero, zero]))
        st.create_dataset("ConnectivityIdOffsets",
                          data=np.column_stack([zero, 2 * rows, zero, zero]))
        for name, grp in (("CellDataOffsets", cells), ("PointDataOffsets", points)):
            g = st.create_group(name)
            for k in grp:
                g.create_dataset(k, data=rows if name == "CellDataOffsets" else 2 * rows)

        # -- walls: one part, every step points at it --------------------------------
        parts = sorted(f["geometry/walls"].items(), key=lambda kv: int(kv[1].attrs["part_index"]))
        wpts = [np.asarray(ds[:], dtype=np.float64) for _, ds in parts]
        sizes = np.array([len(p) for p in wpts], dtype=np.int64)
        allp = np.zeros((int(sizes.sum()), 3))
        if len(wpts):
            allp[:, :2] = np.concatenate(wpts)
        walls.create_dataset("NumberOfPoints", data=[len(allp)])
        walls.create_dataset("Points", data=allp)
        for t in TOPOLOGIES:
            g = walls.create_group(t)
            m = len(sizes) if t == "Lines" else 0
            g.create_dataset("NumberOfCells", data=[m])
            g.create_dataset("NumberOfConnectivityIds", data=[int(sizes.sum()) if m else 0])
            g.create_dataset("Connectivity", data=np.arange(int(sizes.sum()) if m else 0,
                                                            dtype=np.int64))
            g.create_dataset("Offsets", data=np.concatenate([[0], np.cumsum(sizes)])
                             if m else [0])
        wcd = walls.create_group("CellData")
        wcd.create_dataset("part_index",
                           data=[int(ds.attrs["part_index"]) for _, ds in parts])
        walls.attrs["part_names"] = ",".join(name for name, _ in parts)
        ws = _steps(walls, times)
        for k in ("PartOffsets", "PointOffsets"):
            ws.create_dataset(k, data=zero)
        ws.create_dataset("NumberOfParts", data=np.ones(n_steps, dtype=np.int64))
        for k in ("CellOffsets", "ConnectivityIdOffsets"):
            ws.create_dataset(k, data=np.zeros((n_steps, 4), dtype=np.int64))
        wcdo = ws.create_group("CellDataOffsets")
        wcdo.create_dataset("part_index", data=zero)
    os.replace(tmp, out_path)
    return {"path": out_path, "n_frames": int(n_steps), "n_segment_rows": int(row),
            "contacts": bool(with_contacts), "bytes": os.path.getsize(out_path)}
