"""Index grids through Python: grin.read_vdb (numpy), grin.vtk.index_grid_to_image_data and the
grin.vtk.VdbReader algorithm, on a grid of the parabolic fiber made by `grin convert`."""
import math
import subprocess

import numpy as np
import pytest

import grin

from conftest import ROOT

N0, G = 1.5, 0.512076  # data/scenes/fiber.json


@pytest.fixture(scope="module")
def fiber_vdb(tmp_path_factory, grin_exe):
    out = tmp_path_factory.mktemp("vdb") / "fiber.vdb"
    subprocess.run([str(grin_exe), "convert", str(ROOT / "data" / "scenes" / "fiber.json"),
                    "-o", str(out), "--voxel-size", "0.04", "--region", "-0.6", "-0.6", "0",
                    "0.6", "0.6", "0.4", "--min-index", "1.45"],
                   check=True, stdout=subprocess.DEVNULL)
    return out


def profile(x, y):
    return np.maximum(1.45, N0 * np.sqrt(np.maximum(0.0, 1 - G * G * (x * x + y * y))))


def test_read_vdb_gives_the_profile_at_world_positions(fiber_vdb):
    g = grin.read_vdb(fiber_vdb)
    assert g.values.dtype == np.float32 and g.values.ndim == 3
    nx, ny, nz = g.dimensions
    assert g.values.shape == (nz, ny, nx)
    assert g.spacing == pytest.approx(0.04, abs=1e-12)
    assert g.background == pytest.approx(1.45, abs=1e-6)
    assert 0 < g.active_voxels < nx * ny * nz
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    x = g.origin[0] + g.spacing * i
    y = g.origin[1] + g.spacing * j
    z = g.origin[2] + g.spacing * k
    # The region and the converter's margin of two voxels beyond it (the tricubic stencil's reach).
    inside = (z > -0.08 - 1e-9) & (z < 0.4 + 0.08 + 1e-9)
    err = np.abs(g.values - profile(x, y))[inside]
    assert err.max() < 1e-6  # float storage
    # Beyond the margin the grid holds its background
    assert np.all(g.values[~inside] == np.float32(g.background))


def test_read_vdb_errors_name_file_and_grid(tmp_path, fiber_vdb):
    with pytest.raises(grin.GrinError, match="density"):
        grin.read_vdb(fiber_vdb, "density")
    missing = tmp_path / "nothing.vdb"
    with pytest.raises(grin.GrinError, match="nothing.vdb"):
        grin.read_vdb(missing)
    corrupt = tmp_path / "corrupt.vdb"
    corrupt.write_bytes(b"not a vdb file at all" * 10)
    with pytest.raises(grin.GrinError, match="corrupt.vdb"):
        grin.read_vdb(corrupt)


def test_image_data_and_reader_algorithm(fiber_vdb):
    pytest.importorskip("vtkmodules")
    import grin.vtk
    g = grin.read_vdb(fiber_vdb)
    img = grin.vtk.index_grid_to_image_data(g)
    assert img.GetDimensions() == g.dimensions
    assert img.GetOrigin() == pytest.approx(g.origin)
    assert img.GetSpacing() == pytest.approx((g.spacing,) * 3)
    arr = img.GetPointData().GetArray("n")
    # VTK point id i + nx (j + ny k) is values[k, j, i] at origin + spacing (i, j, k)
    nx, ny, nz = g.dimensions
    for (i, j, k) in [(0, 0, 0), (nx // 2, ny // 2, 3), (nx - 1, 2, nz - 1)]:
        pid = i + nx * (j + ny * k)
        assert arr.GetTuple1(pid) == pytest.approx(float(g.values[k, j, i]), abs=0)
        assert img.GetPoint(pid) == pytest.approx(
            tuple(o + g.spacing * c for o, c in zip(g.origin, (i, j, k))))

    reader = grin.vtk.VdbReader()
    reader.SetFileName(fiber_vdb)
    reader.Update()
    out = reader.GetOutput()
    assert out.GetDimensions() == g.dimensions
    assert out.GetPointData().GetArray("n").GetNumberOfTuples() == g.values.size
    center = out.FindPoint(0.0, 0.0, 0.2)
    assert out.GetPointData().GetArray("n").GetTuple1(center) == pytest.approx(N0, abs=1e-6)

    bad = grin.vtk.VdbReader()
    bad.SetFileName(fiber_vdb)
    bad.SetGridName("density")
    bad.Update()
    assert isinstance(bad.LastError, grin.GrinError)
    assert math.isclose(bad.GetOutput().GetNumberOfPoints(), 0)
