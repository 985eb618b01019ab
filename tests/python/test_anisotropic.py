"""Fields on grids of box voxels (dx, dy, dz), the usual CFD case: a weak Gaussian phase object
deflects a beam as the paraxial closed form says and as on cubic voxels; numpy, a .vti through
grin convert and VTK image data give the same grid and the same rays; trace_gradient equals
central differences on such a grid; bad spacings are named."""
import importlib
import subprocess

import numpy as np
import pytest

import grin

# n = n0 + dn exp(-(x^2 + y^2) / s^2) exp(-(z - zc)^2 / sz^2), as tests/python/test_grid_faces.py.
AIR_N0, DN, S, SZ, ZC, HALF, VOX = 1.000293, 1e-5, 0.5, 0.4, 1.2, 1.6, 0.02


def phase_points(h):
    ax, ay = np.arange(-HALF, HALF + 1e-9, h[0]), np.arange(-HALF, HALF + 1e-9, h[1])
    az = np.arange(0, 2 * ZC + 1e-9, h[2])
    z, y, x = np.meshgrid(az, ay, ax, indexing="ij")
    n = AIR_N0 + DN * np.exp(-(x * x + y * y) / S ** 2 - (z - ZC) ** 2 / SZ ** 2)
    return ((n - 1) / grin.AIR_GLADSTONE_DALE).astype(np.float32)


def phase_object(h):
    return grin.Medium.from_array(phase_points(h), (-HALF, -HALF, 0.0), h, quantity="density")


def deflection(m, pixels=81):
    """eps_x along the middle row (y = 0) and eps_y along the middle column (x = 0)."""
    scene = grin.Scene.from_json({
        "medium": "field", "integrator": {"step": 0.01},
        "schlieren": {"beam": {"pixels": [pixels, pixels]}, "reference_index": AIR_N0},
    }, media={"field": m})
    f = scene.schlieren()
    mid = pixels // 2
    return f["eps_x"][mid], f["eps_y"][:, mid]


def paraxial(pixels=81):
    px = 2 * HALF / pixels
    x = -HALF + (np.arange(pixels) + 0.5) * px
    return -2 * DN * np.sqrt(np.pi) * SZ / (AIR_N0 * S ** 2) * x * np.exp(-x * x / S ** 2)


@pytest.fixture(scope="module")
def cubic():
    return deflection(phase_object((VOX, VOX, VOX)))


@pytest.mark.parametrize("h", [(VOX, VOX, 2 * VOX), (2 * VOX, VOX, VOX), (VOX, 1.25 * VOX, 2 * VOX)])
def test_phase_object_on_box_voxels_deflects_as_on_cubes_and_the_closed_form(h, cubic):
    m = phase_object(h)
    assert m.spacing == h
    assert np.allclose(m.bounds[1], [HALF, HALF, 2 * ZC], atol=1e-9)
    ex, ey = deflection(m)
    eps = paraxial()
    peak = np.max(np.abs(eps))
    # The paraxial form within 1% of its peak, as on cubic voxels (test_grid_faces.py); the two
    # grids within their interpolation errors of each other, along either transverse axis.
    assert np.max(np.abs(ex - eps)) / peak < 0.01
    assert np.max(np.abs(ey - eps)) / peak < 0.01
    assert np.max(np.abs(ex - cubic[0])) / peak < 0.005
    assert np.max(np.abs(ey - cubic[1])) / peak < 0.005


def test_spacing_of_one_number_is_the_cubic_grid_bit_for_bit():
    v = phase_points((0.1, 0.1, 0.1))
    a = grin.Medium.from_array(v, (-HALF, -HALF, 0.0), 0.1, quantity="density")
    b = grin.Medium.from_array(v, (-HALF, -HALF, 0.0), [0.1, 0.1, 0.1], quantity="density")
    assert a.spacing == 0.1 and b.spacing == (0.1, 0.1, 0.1)
    o = np.column_stack([np.linspace(-1, 1, 9), np.zeros(9), np.zeros(9)])
    d = np.tile([0.1, 0.05, 1.0], (9, 1))
    pa = grin.trace(grin.Scene.from_json({"medium": "field"}, media={"field": a}), o, d)
    pb = grin.trace(grin.Scene.from_json({"medium": "field"}, media={"field": b}), o, d)
    assert np.array_equal(pa.points, pb.points)


def write_vti(path, values, origin, spacing, name="density"):
    vtk = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util import numpy_support
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter
    nz, ny, nx = values.shape
    img = vtk.vtkImageData()
    img.SetDimensions(nx, ny, nz)
    img.SetOrigin(*origin)
    img.SetSpacing(*spacing)
    arr = numpy_support.numpy_to_vtk(values.ravel(), deep=True)
    arr.SetName(name)
    img.GetPointData().AddArray(arr)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    assert w.Write() == 1
    return img


def test_vti_of_box_voxels_converts_and_traces_as_numpy(tmp_path, grin_exe):
    h = (0.04, 0.04, 0.08)
    rho = phase_points(h).astype(np.float64)
    origin = (-HALF, -HALF, 0.0)
    img = write_vti(tmp_path / "flow.vti", rho, origin, h)
    out = subprocess.run([str(grin_exe), "convert", str(tmp_path / "flow.vti"), "-o", str(tmp_path / "flow.vdb"),
                          "-K", repr(grin.AIR_GLADSTONE_DALE)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "voxel 0.04 x 0.04 x 0.08" in out.stdout
    g = grin.read_vdb(tmp_path / "flow.vdb")
    assert g.spacing == pytest.approx(h, abs=1e-15)
    # The three routes to the grid (numpy, grin convert, VTK image data) trace the same rays.
    m = grin.Medium.from_array(rho, origin, h, quantity="density")
    media = {"numpy": m}
    gvtk = importlib.import_module("grin.vtk")
    media["vtk"] = gvtk.image_data_to_medium(img, "density", "density")
    o = np.column_stack([np.linspace(-1, 1, 11), np.full(11, 0.3), np.full(11, 0.01)])
    d = np.tile([0.0, 0.0, 1.0], (11, 1))
    box = {"min": [-HALF, -HALF, 0.0], "max": [HALF, HALF, 2 * ZC]}
    ref = grin.trace(grin.Scene.from_json({"bounds": box, "medium": {"type": "vdb", "file": str(tmp_path / "flow.vdb")}}),
                     o, d)
    for name, med in media.items():
        p = grin.trace(grin.Scene.from_json({"bounds": box, "medium": "field"}, media={"field": med}), o, d)
        assert np.array_equal(p.points, ref.points), name
    # Deflected, and back: .vdb -> .vti keeps the spacing per axis.
    assert np.abs(ref.end_points[:, 0] - o[:, 0]).max() > 1e-7
    subprocess.run([str(grin_exe), "convert", str(tmp_path / "flow.vdb"), "-o", str(tmp_path / "back.vti")],
                   check=True, capture_output=True)
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader
    r = vtkXMLImageDataReader()
    r.SetFileName(str(tmp_path / "back.vti"))
    r.Update()
    assert r.GetOutput().GetSpacing() == pytest.approx(h, abs=1e-15)
    # grin.read_vdb's block as image data, and the VTK reader, keep it too.
    assert gvtk.index_grid_to_image_data(g).GetSpacing() == pytest.approx(h, abs=1e-15)
    reader = gvtk.VdbReader()
    reader.SetFileName(str(tmp_path / "flow.vdb"))
    reader.Update()
    assert reader.GetOutput().GetSpacing() == pytest.approx(h, abs=1e-15)


N, H3 = 9, (0.1, 0.07, 0.13)


@pytest.mark.parametrize("interpolation", ["tricubic", "trilinear"])
def test_trace_gradient_on_box_voxels_equals_central_differences(interpolation):
    rng = np.random.default_rng(8)
    k, j, i = np.meshgrid(*(np.arange(N),) * 3, indexing="ij")
    x, y, z = ((a - N / 2) / N for a in (i, j, k))
    values = 1.2 + 0.05 * (np.exp(-5 * (x * x + 2 * y * y + z * z)) + 0.1 * rng.uniform(-1, 1, (N, N, N)))
    box = {"min": [0.05, 0.04, 0.07], "max": [0.75, 0.52, 0.97]}

    def scene(v):
        m = grin.Medium.from_array(v, spacing=H3, tolerance=0, interpolation=interpolation)
        return grin.Scene.from_json({"bounds": box, "medium": "field",
                                     "integrator": {"type": "sharma", "step": 0.029}}, media={"field": m})

    count = 10
    o = np.column_stack([rng.uniform(0.25, 0.55, count), rng.uniform(0.15, 0.4, count), np.full(count, 0.08)])
    d = np.column_stack([rng.uniform(-0.3, 0.3, count), rng.uniform(-0.3, 0.3, count), np.ones(count)])
    wp, wd, wl = rng.uniform(-1, 1, (count, 3)), rng.uniform(-1, 1, (count, 3)), rng.uniform(-1, 1, count)

    def loss(g):
        return float(np.sum(wp * g.end_points) + np.sum(wd * g.end_directions) + np.sum(wl * g.optical_paths))

    sc = scene(values)
    g = grin.trace_gradient(sc, o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl)
    assert g.valid.all() and (g.reasons == 1).all()
    # The adjoint's forward pass (double kernel) is grin.trace's (float storage) on these voxels.
    p = grin.trace(sc, o, d, record=False)
    assert np.abs(p.end_points - g.end_points).max() < 1e-6
    reached = np.flatnonzero(g.gradient)
    scale = np.abs(g.gradient).max()
    errs = []
    eps = 1e-6
    for flat in rng.choice(reached, 12, replace=False):
        idx = np.unravel_index(flat, values.shape)
        up, down = values.copy(), values.copy()
        up[idx] += eps
        down[idx] -= eps
        fd = (loss(grin.trace_gradient(scene(up), o, d)) - loss(grin.trace_gradient(scene(down), o, d))) / (2 * eps)
        errs.append(abs(fd - g.gradient[idx]) / max(abs(g.gradient[idx]), 1e-3 * scale))
    assert np.median(errs) < 1e-5, errs


@pytest.mark.parametrize("spacing,words", [
    ((0.1, 0.2), "a number or three numbers"),
    ((0.1, 0.0, 0.1), "finite and > 0 on every axis"),
    ((0.1, np.nan, 0.1), "finite and > 0 on every axis"),
    ("wide", "a number or three numbers"),
    (-1.0, "a finite number > 0"),
])
def test_bad_spacing_is_named(spacing, words):
    with pytest.raises(ValueError, match="spacing") as e:
        grin.Medium.from_array(np.full((3, 3, 3), 1.5), spacing=spacing)
    assert words in str(e.value)


def test_vti_with_a_non_positive_spacing_is_named(tmp_path, grin_exe):
    write_vti(tmp_path / "bad.vti", np.ones((3, 3, 3)), (0, 0, 0), (0.1, -0.1, 0.1))
    out = subprocess.run([str(grin_exe), "convert", str(tmp_path / "bad.vti"), "-o", str(tmp_path / "bad.vdb"),
                          "-K", "2e-4"], capture_output=True, text=True)
    assert out.returncode != 0
    assert "bad.vti: Spacing (0.1, -0.1, 0.1) must be finite and > 0 on every axis" in out.stderr
    assert not (tmp_path / "bad.vdb").exists()
