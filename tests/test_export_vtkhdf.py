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
