"""``jbox export``: a run file written as time-dependent VTKHDF and read back by VTK's own
reader (vtkHDFReader), compared with the run file read by plain h5py."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

vtk = pytest.importorskip("vtk")
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

from plaiting.export.vtkhdf import export_vtkhdf  # noqa: E402


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    from plaiting.cli import main
    from tests.conftest import SMALL

    d = tmp_path_factory.mktemp("export")
    scn = d / "small.toml"
    scn.write_text(SMALL)
    run = d / "run.h5"
    assert main(["run", str(scn), "-o", str(run), "--quiet",
                 "--set", "outputs.contacts=true"]) == 0
    out = d / "run.vtkhdf"
    info = export_vtkhdf(str(run), str(out))
    return run, out, info


def _read(path, step):
    r = vtk.vtkHDFReader()
    r.SetFileName(str(path))
    r.UpdateInformation()
    r.SetStep(step)
    r.Update()
    return r, r.GetOutput()


def _block(out, name):
    for b in range(out.GetNumberOfPartitionedDataSets()):
        if out.GetMetaData(b).Get(vtk.vtkCompositeDataSet.NAME()) == name:
            return out.GetPartitionedDataSet(b).GetPartition(0)
    raise KeyError(name)


def test_steps_and_times_match_the_frames(exported):
    run, out, info = exported
    r, _ = _read(out, 0)
    with h5py.File(run, "r") as f:
        times = f["frames/time_s"][:]
    steps = r.GetOutputInformation(0).Get(vtk.vtkStreamingDemandDrivenPipeline.TIME_STEPS())
    assert len(steps) == len(times) == info["n_frames"] == 8
    np.testing.assert_array_equal(np.array(steps), times)


@pytest.mark.parametrize("step", [2, 7])
def test_one_frame_points_and_fields(exported, step):
    run, out, _ = exported
    _, data = _read(out, step)
    tow = _block(data, "tow")
    with h5py.File(run, "r") as f:
        s, n = int(f["frames/start"][step]), int(f["frames/count"][step])
        ids = f["frames/seg_id"][s : s + n]
        pos = f["frames/position_m"][s : s + n]
        vel = f["frames/velocity_m_per_s"][s : s + n]
        laid = f["tow/laid_time_s"][:]
        ell = f["tow"].attrs["segment_length_m"]
    assert n > 20
    assert tow.GetNumberOfPoints() == 2 * n and tow.GetNumberOfCells() == n
    cd = tow.GetCellData()
    np.testing.assert_array_equal(vtk_to_numpy(cd.GetArray("seg_id")), ids)
    known = ids < len(laid)
    np.testing.assert_array_equal(vtk_to_numpy(cd.GetArray("laid_time_s"))[known],
                                  laid[ids[known]])
    np.testing.assert_allclose(vtk_to_numpy(cd.GetArray("velocity_m_per_s"))[:, :2], vel,
                               rtol=1e-6)
    p = vtk_to_numpy(tow.GetPoints().GetData())
    # each line cell joins its two end points; its middle is the stored centre
    np.testing.assert_allclose(0.5 * (p[0::2, :2] + p[1::2, :2]), pos, atol=1e-6)
    np.testing.assert_allclose(np.hypot(*(p[1::2, :2] - p[0::2, :2]).T), ell, rtol=1e-5)


def test_contact_force_sums_every_contact_on_its_segments(exported):
    run, out, _ = exported
    step = 7
    _, data = _read(out, step)
    tow = _block(data, "tow")
    with h5py.File(run, "r") as f:
        s, k = int(f["contacts/start"][step]), int(f["contacts/count"][step])
        a, b = f["contacts/a"][s : s + k], f["contacts/b"][s : s + k]
        force = f["contacts/force_N"][s : s + k].astype(np.float64)
    assert k > 0
    # independent of the per-segment sum: each contact counts once per segment end it has
    ends = (a >= 0).astype(int) + (b >= 0)
    expected = float(np.sum(np.hypot(*force.T) * ends))
    got = vtk_to_numpy(tow.GetCellData().GetArray("contact_force_sum_N")).sum()
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    # segment-segment forces cancel in the net sum: only the walls' push is left
    net = vtk_to_numpy(tow.GetCellData().GetArray("contact_force_N"))[:, :2].sum(axis=0)
    wall = force[a < 0].sum(axis=0) - force[b < 0].sum(axis=0)
    np.testing.assert_allclose(net, wall, atol=1e-9)


def test_walls_are_one_static_block(exported):
    run, out, _ = exported
    with h5py.File(run, "r") as f:
        n_wall_pts = sum(ds.shape[0] for ds in f["geometry/walls"].values())
        n_parts = len(f["geometry/walls"])
    for step in (0, 7):
        _, data = _read(out, step)
        walls = _block(data, "walls")
        assert walls.GetNumberOfPoints() == n_wall_pts
        assert walls.GetNumberOfCells() == n_parts
        parts = vtk_to_numpy(walls.GetCellData().GetArray("part_index"))
        assert sorted(parts) == list(range(n_parts))


def test_radius_draws_the_segments_as_tubes_of_the_tow(exported):
    run, out, _ = exported
    with h5py.File(run, "r") as f:
        r_tow = 0.5 * float(f["tow"].attrs["thickness_m"])
    _, data = _read(out, 7)
    tow = _block(data, "tow")
    for arrays in (tow.GetPointData(), tow.GetCellData()):
        np.testing.assert_array_equal(vtk_to_numpy(arrays.GetArray("radius_m")), r_tow)
    # what ParaView's Tube filter does with it: every tube point lies r from its segment's axis
    tow.GetPointData().SetActiveScalars("radius_m")
    tube = vtk.vtkTubeFilter()
    tube.SetInputData(tow)
    tube.SetVaryRadiusToVaryRadiusByAbsoluteScalar()
    tube.SetNumberOfSides(8)
    tube.Update()
    got = vtk_to_numpy(tube.GetOutput().GetPoints().GetData())
    axis = vtk_to_numpy(tow.GetPoints().GetData())
    sides = 8
    assert len(got) == sides * len(axis)  # a ring of 8 points round each segment end
    ring_centres = np.repeat(axis, sides, axis=0)
    np.testing.assert_allclose(np.linalg.norm(got - ring_centres, axis=1), r_tow, rtol=1e-4)


@pytest.fixture(scope="module")
def with_fields(exported):
    """The same run exported with the coarse-grained fields, and the analyser's own result."""
    from plaiting.analysis.process import process_metrics
    from plaiting.export.vtkhdf import fields_path

    run, out, _ = exported
    path = out.with_name("run_f.vtkhdf")
    info = export_vtkhdf(str(run), str(path), fields=True)
    with h5py.File(run, "r") as f:
        res = process_metrics(f, only={"fields"})["fields"]
    assert info["fields"]["path"] == fields_path(str(path)) == str(out.with_name(
        "run_f.fields.vtkhdf"))
    return run, info["fields"]["path"], info, res


def test_fields_are_opt_in(exported):
    from plaiting.export.vtkhdf import fields_path

    _, out, info = exported
    assert "fields" not in info
    assert not out.with_name(fields_path(out.name)).exists()


def test_fields_file_follows_the_vtkhdf_image_layout(with_fields):
    """The VTKHDF ImageData layout: Version, Type, WholeExtent (x0 x1 y0 y1 z0 z1 in node
    indices), Origin, Spacing; point arrays one value per node, y the slower axis (a flat
    image: no z axis); the analyser's kernel and window as field data."""
    run, path, info, res = with_fields
    rho = np.asarray(res["density_kg_per_m3"], float)
    ny, nx = rho.shape
    dx = res["grid_spacing_m"]
    with h5py.File(path, "r") as f:
        g = f["VTKHDF"]
        assert tuple(g.attrs["Version"]) == (2, 2)
        assert g.attrs["Type"].decode() == "ImageData"
        assert tuple(g.attrs["WholeExtent"]) == (0, nx - 1, 0, ny - 1, 0, 0)
        np.testing.assert_allclose(g.attrs["Origin"], [res["x_m"][0], res["y_m"][0], 0.0])
        np.testing.assert_allclose(g.attrs["Spacing"], [dx, dx, dx])
        assert g["PointData/density_kg_per_m3"].shape == (ny, nx)
        assert g["PointData/velocity_m_per_s"].shape == (ny, nx, 3)
        np.testing.assert_array_equal(g["PointData/density_kg_per_m3"][:], rho)
        v = g["PointData/velocity_m_per_s"][:]
        np.testing.assert_array_equal(v[..., :2], np.asarray(res["velocity_m_per_s"], float))
        assert np.all(v[..., 2] == 0.0)
        fd = g["FieldData"]
        assert fd["kernel_width_m"][0] == res["width_m"] == 2 * dx
        assert fd["kernel_cut_m"][0] == res["cut_m"]
        np.testing.assert_array_equal(fd["window_s"][:], res["window_s"])
        assert fd["n_frames"][0] == res["n_frames"] >= 1
        assert "Steps" not in g  # one average: not time-dependent
    with h5py.File(run, "r") as f:
        assert res["window_s"][1] == float(f["frames/time_s"][-1])


def test_fields_mass_is_the_analysers_and_the_segments(with_fields):
    """The density grid's mass (c dx^2 sum rho) against the analyser's grid (to rounding)
    and against the segments inside the box over the window's frames, counted from the run
    file (the kernel's discrete sampling: within the analyser's MASS_TOL, 1 %)."""
    from plaiting.analysis.common import TowShape
    from plaiting.analysis.fields import MASS_TOL
    from plaiting.geometry import AS_BUILT, JBoxGeometry

    run, path, info, res = with_fields
    with h5py.File(path, "r") as f:
        g = f["VTKHDF"]
        dx = g.attrs["Spacing"][0]
        c = g["FieldData/depth_m"][0]
        m_file = float(g["PointData/density_kg_per_m3"][:].sum() * dx * dx * c)
    with h5py.File(run, "r") as f:
        geom = JBoxGeometry.from_attrs(f["geometry"].attrs)
        tow = TowShape.from_attrs(f["tow"].attrs)
        t = f["frames/time_s"][:]
        pick = np.flatnonzero((t >= res["window_s"][0]) & (t <= res["window_s"][1]))
        counts = []
        for k in pick:
            s, n = int(f["frames/start"][k]), int(f["frames/count"][k])
            pos = f["frames/position_m"][s : s + n].astype(np.float64)
            counts.append(int(np.sum(geom.region_of(pos, **AS_BUILT) >= 0)))
    m_grid = float(np.sum(np.asarray(res["density_kg_per_m3"], float))
                   * res["grid_spacing_m"] ** 2 * geom.depth_m)
    m_segments = float(np.mean(counts)) * tow.segment_mass_kg
    assert len(pick) == res["n_frames"]
    assert c == geom.depth_m
    np.testing.assert_allclose(m_file, m_grid, rtol=1e-12)
    np.testing.assert_allclose(info["fields"]["mass_kg"], m_grid, rtol=1e-12)
    assert m_segments > 0
    assert abs(m_file - m_segments) / m_segments <= MASS_TOL


def test_vtk_reads_the_fields_image(with_fields):
    _, path, _, res = with_fields
    r = vtk.vtkHDFReader()
    r.SetFileName(str(path))
    r.Update()
    img = r.GetOutput()
    assert img.IsA("vtkImageData")
    rho = np.asarray(res["density_kg_per_m3"], float)
    assert img.GetDimensions() == (rho.shape[1], rho.shape[0], 1)
    np.testing.assert_allclose(img.GetOrigin(), [res["x_m"][0], res["y_m"][0], 0.0])
    np.testing.assert_allclose(img.GetSpacing()[:2], [res["grid_spacing_m"]] * 2)
    got = vtk_to_numpy(img.GetPointData().GetArray("density_kg_per_m3"))
    np.testing.assert_array_equal(got, rho.ravel())  # VTK's point order: x fastest
    v = vtk_to_numpy(img.GetPointData().GetArray("velocity_m_per_s"))
    np.testing.assert_array_equal(v[:, :2],
                                  np.asarray(res["velocity_m_per_s"], float).reshape(-1, 2))
    fd = img.GetFieldData()
    assert fd.GetArray("kernel_width_m").GetValue(0) == res["width_m"]
    np.testing.assert_array_equal(vtk_to_numpy(fd.GetArray("window_s")), res["window_s"])


def test_cli_export_fields_writes_both_files(exported, tmp_path, capsys):
    from plaiting.cli import main

    run, _, _ = exported
    out = tmp_path / "cli.vtkhdf"
    assert main(["export", str(run), "-o", str(out), "--fields"]) == 0
    said = capsys.readouterr().out
    assert out.exists() and (tmp_path / "cli.fields.vtkhdf").exists()
    assert "cli.fields.vtkhdf" in said and "kernel 0.02 m" in said
    # an existing fields file is refused like any output, and --force overwrites it
    (tmp_path / "other.fields.vtkhdf").write_text("x")
    assert main(["export", str(run), "-o", str(tmp_path / "other.vtkhdf"), "--fields"]) == 2
    assert main(["export", str(run), "-o", str(tmp_path / "other.vtkhdf"), "--fields",
                 "--force"]) == 0
