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
With ``fields=True`` (``jbox export --fields``) a second file beside it, RUN.fields.vtkhdf:
the DEM's coarse-grained fields of ``jbox analyse --only fields``
(:mod:`plaiting.analysis.fields`: Gaussian kernel, averaged over the steady window) as
VTKHDF ImageData on the analyser's node grid, z = 0: ``WholeExtent`` (0, nx - 1, 0, ny - 1,
0, 0), ``Origin`` the grid's first node, ``Spacing`` (dx, dx, dx). Point data:
``density_kg_per_m3`` (bulk density, shape (ny, nx), y the slower axis as VTKHDF orders an
image, no z axis for a flat one) and ``velocity_m_per_s`` ((ny, nx, 3), the mass-weighted
mean, z = 0, NaN where no tow reached). Field data: the kernel width ``kernel_width_m`` (W),
its cut ``kernel_cut_m`` (3 W), ``grid_spacing_m``, the averaging window ``window_s`` (first
and last frame's time), ``n_frames``, ``depth_m`` (c: the grid's mass is c dx^2 times the
sum of the density) and the analyser's ``mass_error``. One average over the window, so not
time-dependent: ParaView shows it at every step of the tow's file, opened beside it. A file
of its own rather than a block of the collection: VTK's reader (9.7) takes a flat ImageData
block of a time-dependent collection as (ny, nx) at the first step and as (steps, ny, nx)
at the others, so no one layout reads at every step, and it passes no block's field data
on. It costs one pass over the window's frames (the analyser's), hence opt-in.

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


def fields_path(out_path: str) -> str:
    """Where ``export_vtkhdf(..., fields=True)`` writes the fields: RUN.vtkhdf ->
    RUN.fields.vtkhdf."""
    stem, ext = os.path.splitext(out_path)
    return stem + ".fields" + (ext or ".vtkhdf")


def write_fields_vtkhdf(res: dict, depth_m: float, out_path: str) -> dict:
    """The coarse-grained fields ``res`` (:meth:`FieldAccumulator.result`) as a VTKHDF
    ImageData file (module docstring), written to ``.partial`` and renamed. Returns the
    grid's ``shape`` (ny, nx), ``kernel_width_m``, ``window_s`` and ``mass_kg``
    (c dx^2 times the sum of the density), ``path``, ``bytes``."""
    xs, ys = np.asarray(res["x_m"], float), np.asarray(res["y_m"], float)
    rho = np.asarray(res["density_kg_per_m3"], float)  # (ny, nx)
    vel = np.asarray(res["velocity_m_per_s"], float)  # (ny, nx, 2)
    ny, nx = rho.shape
    dx = float(res["grid_spacing_m"])
    tmp = out_path + ".partial"
    with h5py.File(tmp, "w") as o:
        g = o.create_group("VTKHDF", track_order=True)
        g.attrs["Version"] = np.array(VERSION, dtype=np.int64)
        _type_attr(g, "ImageData")
        g.attrs["WholeExtent"] = np.array([0, nx - 1, 0, ny - 1, 0, 0], dtype=np.int64)
        g.attrs["Origin"] = np.array([xs[0], ys[0], 0.0])
        g.attrs["Spacing"] = np.array([dx, dx, dx])
        g.attrs["Direction"] = np.eye(3).ravel()
        pd = g.create_group("PointData")
        # a flat image (z extent 0): (ny, nx[, 3]), as VTK's reader takes it
        pd.create_dataset("density_kg_per_m3", data=rho)
        v3 = np.zeros((ny, nx, 3))
        v3[:, :, :2] = vel
        pd.create_dataset("velocity_m_per_s", data=v3)
        fd = g.create_group("FieldData")
        fd.create_dataset("kernel_width_m", data=[float(res["width_m"])])
        fd.create_dataset("kernel_cut_m", data=[float(res["cut_m"])])
        fd.create_dataset("grid_spacing_m", data=[dx])
        fd.create_dataset("window_s", data=np.asarray(res["window_s"], float))
        fd.create_dataset("n_frames", data=[int(res["n_frames"])])
        fd.create_dataset("depth_m", data=[float(depth_m)])
        fd.create_dataset("mass_error", data=[float(res["mass_error"])])
        g.attrs["kernel"] = str(res["kernel"])
    os.replace(tmp, out_path)
    return {"path": out_path, "shape": [ny, nx], "kernel_width_m": float(res["width_m"]),
            "window_s": [float(t) for t in res["window_s"]],
            "mass_kg": float(rho.sum() * dx * dx * depth_m),
            "bytes": os.path.getsize(out_path)}


def export_vtkhdf(run_path: str, out_path: str, *, frames: slice | None = None,
                  fields: bool = False) -> dict:
    """Write run file ``run_path`` as VTKHDF ``out_path`` (written to ``.partial``, renamed).

    ``frames``: which of the run's frames to export (default all); ``fields``: write the
    coarse-grained fields beside it, to :func:`fields_path` (module docstring). Returns a
    summary: ``n_frames``, ``n_segment_rows`` (line cells over all frames), ``contacts``
    (bool), ``path``, ``bytes`` and, with ``fields``, ``fields``: the summary of
    :func:`write_fields_vtkhdf` (the second file's path, grid shape (ny, nx), kernel width,
    window, mass in kg), or the analyser's reason for having no fields.
    """
    field_info = None
    if fields:
        from plaiting.analysis.process import process_metrics
        from plaiting.geometry import JBoxGeometry

        with h5py.File(run_path, "r") as f:
            field_res = process_metrics(f, only={"fields"})["fields"]
            depth = JBoxGeometry.from_attrs(f["geometry"].attrs).depth_m
        if field_res.get("density_kg_per_m3") is None:
            field_info = {"reason": field_res.get("reason", "no fields")}
        else:
            field_info = write_fields_vtkhdf(field_res, depth, fields_path(out_path))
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
    out = {"path": out_path, "n_frames": int(n_steps), "n_segment_rows": int(row),
           "contacts": bool(with_contacts), "bytes": os.path.getsize(out_path)}
    if fields:
        out["fields"] = field_info
    return out
