"""Fields from numpy (grin.Medium.from_array) and scenes without files (Scene.from_json with
media=...): the same ray paths and flow images, bit for bit, as the .vti -> grin convert -> .vdb +
scene JSON route; clear errors for bad arrays; the ideal-gas route; flow images as numpy."""
import json
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import numpy_to_vtk
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkIOXML import vtkXMLImageDataWriter

import grin

K = 2.26e-4                      # air, m^3/kg
ORIGIN, H, DIMS = (-0.5, -0.5, 0.0), 0.025, (41, 41, 41)   # nx, ny, nz


def plume_density():
    """A warm plume's density deficit (kg/m^3) on the grid, values[k, j, i]."""
    nx, ny, nz = DIMS
    z, y, x = np.meshgrid(*(ORIGIN[a] + H * np.arange(DIMS[a]) for a in (2, 1, 0)), indexing="ij")
    return 1.2 - 0.05 * np.exp(-((x - 0.05) ** 2 + y ** 2) / 0.02 - (z - 0.5) ** 2 / 0.03)


def scene_dict(medium):
    return {
        "bounds": {"min": [-0.4, -0.4, 0.05], "max": [0.4, 0.4, 0.95]},
        "medium": medium,
        "integrator": {"type": "sharma", "step": 0.01},
        "seeds": [{"type": "grid", "center": [0, 0, 0.05], "direction": [0, 0, 1], "u": [1, 0, 0],
                   "width": 0.6, "height": 0.6, "nx": 7, "ny": 5}],
        "schlieren": {"beam": {"pixels": [24, 16]}, "reference_index": 1.0 + K * 1.2,
                      "shadowgraph": {"distance": 30}, "knife_edge": {"focal_length": 500,
                                                                       "source_image": 0.5}},
    }


def write_vti(path, rho):
    img = vtkImageData()
    img.SetOrigin(*ORIGIN)
    img.SetSpacing(H, H, H)
    img.SetDimensions(*DIMS)
    arr = numpy_to_vtk(np.ascontiguousarray(rho, dtype=np.float64).ravel(), deep=True)
    arr.SetName("density")
    img.GetPointData().AddArray(arr)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    assert w.Write() == 1


def test_numpy_field_matches_the_vdb_file_route_bit_for_bit(tmp_path, grin_exe):
    rho = plume_density()
    write_vti(tmp_path / "plume.vti", rho)
    res = subprocess.run([str(grin_exe), "convert", str(tmp_path / "plume.vti"), "-o",
                          str(tmp_path / "plume.vdb"), "-K", str(K), "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    (tmp_path / "scene.json").write_text(json.dumps(scene_dict({"type": "vdb", "file": "plume.vdb"})))
    from_file = grin.Scene.load(tmp_path / "scene.json")

    # Any dtype / layout: a Fortran-ordered copy holds the same numbers.
    medium = grin.Medium.from_array(np.asfortranarray(rho), ORIGIN, H, quantity="density", K=K)
    assert medium.reference == pytest.approx(1 + K * rho[0, 0, 0], abs=0)
    in_memory = grin.Scene.from_json(scene_dict("field"), media={"field": medium})

    a, b = from_file.trace(), in_memory.trace()
    assert np.array_equal(a.points, b.points) and np.array_equal(a.L, b.L)
    assert np.array_equal(a.offsets, b.offsets)
    fa, fb = from_file.schlieren(), in_memory.schlieren()
    for key in ("eps_x", "eps_y", "dopl", "schlieren", "shadowgraph", "bos_x"):
        assert np.array_equal(fa[key], fb[key], equal_nan=True), key
    # The plume (lighter than its surroundings) bends rays away from its axis at x = 0.05.
    eps = fb["eps_x"]
    assert eps.shape == (16, 24) and np.nanmax(np.abs(eps)) > 1e-6
    assert np.all(np.isfinite(eps))


def test_bad_arrays_are_clear_errors():
    good = np.full((3, 4, 5), 1.0003)
    with pytest.raises(ValueError, match=r"3-d array .* got shape \(4, 5\)"):
        grin.Medium.from_array(good[0])
    bad = good.copy()
    bad[1, 2, 3] = np.nan
    with pytest.raises(ValueError, match=r"values\[1, 2, 3\] = nan: not a finite number"):
        grin.Medium.from_array(bad)
    bad = good.copy()
    bad[2, 0, 1] = -1.0
    with pytest.raises(ValueError, match=r"values\[2, 0, 1\] .* not > 0"):
        grin.Medium.from_array(bad)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        grin.Medium.from_array(np.zeros((2, 2, 2)), quantity="temperature")
    with pytest.raises(ValueError, match="quantity must be"):
        grin.Medium.from_array(good, quantity="pressure")
    with pytest.raises(ValueError, match="spacing"):
        grin.Medium.from_array(good, spacing=0)
    with pytest.raises(TypeError, match="real numbers"):
        grin.Medium.from_array(good.astype(complex))
    with pytest.raises(TypeError, match="grin.Medium"):
        grin.Scene.from_json(scene_dict("field"), media={"field": good})
    with pytest.raises(grin.GrinError, match='no medium named "other"'):
        grin.Scene.from_json(scene_dict("other"), media={"field": grin.Medium.from_array(good)})


def test_temperature_through_the_ideal_gas_law_and_gladstone_dale():
    # Air at 300 K and 101325 Pa: rho = p / (R T), n = 1 + K rho, everywhere in the block.
    T = np.full((6, 6, 6), 300.0)
    T[3, 3, 3] = 350.0
    m = grin.Medium.from_array(T, (0, 0, 0), 0.1, quantity="temperature")
    n_far = 1 + grin.AIR_GLADSTONE_DALE * 101325.0 / (grin.AIR_GAS_CONSTANT * 300.0)
    n_hot = 1 + grin.AIR_GLADSTONE_DALE * 101325.0 / (grin.AIR_GAS_CONSTANT * 350.0)
    got = m.index(np.array([[0.0, 0.0, 0.0], [0.3, 0.3, 0.3], [5.0, 5.0, 5.0]]))
    # The grid keeps n - background in float: the digits of the perturbation survive.
    assert got[0] == pytest.approx(n_far, abs=1e-12)
    assert got[1] - n_far == pytest.approx(n_hot - n_far, rel=1e-6)
    assert got[2] == pytest.approx(n_far, abs=1e-12)
    assert m.active_voxels == 1


def test_schlieren_from_python_gaussian_phase_object():
    # The closed form of docs/method.md section 7 at the strongest deflection, x = s / sqrt(2).
    n0, A, s, sz = 1.000293, 1e-5, 0.2, 0.12
    scene = grin.Scene.from_json({
        "bounds": {"min": [-0.6, -0.6, 0], "max": [0.6, 0.6, 1.2]},
        "medium": {"type": "gaussian", "n0": n0, "amplitude": A, "sigma": s, "sigma_z": sz,
                   "origin": [0, 0, 0.6]},
        "integrator": {"step": 0.005},
        "schlieren": {"beam": {"pixels": [60, 60]}, "reference_index": n0},
    })
    f = scene.schlieren()
    W = np.sqrt(np.pi) * sz
    px = 1.2 / 60
    x = -0.6 + (np.arange(60) + 0.5) * px
    X, Y = np.meshgrid(x, x)
    g = np.exp(-(X ** 2 + Y ** 2) / s ** 2)
    eps = -2 * A * W / (n0 * s ** 2) * X * g
    assert np.max(np.abs(f["eps_x"] - eps)) < 1e-3 * np.max(np.abs(eps))
    assert np.max(np.abs(f["dopl"] - A * W * g)) < 1e-3 * A * W
    assert f["color_schlieren"].shape == (60, 60, 3)
    assert f["rays_lost"] == 0


def test_vtk_algorithms_take_the_field_on_port_0(tmp_path):
    """grin.vtk.FieldRayTracer / Schlieren: the field as vtkImageData on port 0 gives the same
    paths and images as the numpy route; the medium is rebuilt only when the input changes."""
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkPolyData
    from vtkmodules.util.numpy_support import numpy_to_vtk as to_vtk
    import grin.vtk

    rho = plume_density()
    img = vtkImageData()
    img.SetOrigin(*ORIGIN)
    img.SetSpacing(H, H, H)
    img.SetDimensions(*DIMS)
    arr = to_vtk(rho.ravel(), deep=True)
    arr.SetName("rho")
    img.GetPointData().AddArray(arr)
    scene_file = tmp_path / "scene.json"
    scene_file.write_text(json.dumps(scene_dict("field")))
    medium = grin.Medium.from_array(rho, ORIGIN, H, quantity="density", K=K)
    scene = grin.Scene.from_json(scene_dict("field"), media={"field": medium})

    seeds = vtkPolyData()
    o, d, _ = scene.seeds
    pts = vtkPoints()
    pts.SetData(to_vtk(o, deep=True))
    seeds.SetPoints(pts)
    darr = to_vtk(d, deep=True)
    darr.SetName("Direction")
    seeds.GetPointData().AddArray(darr)

    tracer = grin.vtk.FieldRayTracer()
    tracer.SetInputDataObject(0, img)
    tracer.SetSourceData(seeds)
    tracer.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "rho")
    tracer.SetQuantity("density")
    tracer.SetGladstoneDale(K)
    tracer.SetFileName(scene_file)
    tracer.Update()
    assert tracer.LastError is None, tracer.LastError
    from vtkmodules.util.numpy_support import vtk_to_numpy
    got = vtk_to_numpy(tracer.GetOutput().GetPoints().GetData())
    assert np.array_equal(got, scene.trace().points)

    schl = grin.vtk.Schlieren()
    schl.SetInputDataObject(0, img)
    schl.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "rho")
    schl.SetQuantity("density")
    schl.SetGladstoneDale(K)
    schl.SetFileName(scene_file)
    schl.Update()
    assert schl.LastError is None, schl.LastError
    out = schl.GetOutput()
    assert out.GetDimensions() == (24, 16, 1)
    eps = vtk_to_numpy(out.GetPointData().GetArray("Deflection"))[:, 0].reshape(16, 24)
    assert np.array_equal(eps, scene.schlieren()["eps_x"])
    assert schl.MediumBuilds == 1
    schl.SetNumberOfThreads(1)
    schl.Update()
    assert schl.MediumBuilds == 1      # a property that leaves the field alone
    arr.Modified()                     # the field's values changed in place
    schl.Update()
    assert schl.MediumBuilds == 2


def test_field_tracer_without_scene_files_and_with_the_fields_box(tmp_path, grin_exe):
    """FieldRayTracer with the scene as JSON text that names no medium and no box (the field's
    are the defaults) and no seeds (port 1 gives them) traces the .vdb + scene file route's
    paths bit for bit; with nothing on port 1 it traces the scene's seeds; a rectilinear grid of
    the same points, resampled at the same spacing, gives the same rays to rounding."""
    from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkRectilinearGrid
    from vtkmodules.util.numpy_support import numpy_to_vtk as to_vtk, vtk_to_numpy
    import grin.vtk

    rho = plume_density()
    write_vti(tmp_path / "plume.vti", rho)
    res = subprocess.run([str(grin_exe), "convert", str(tmp_path / "plume.vti"), "-o",
                          str(tmp_path / "plume.vdb"), "-K", str(K), "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    box = {"min": list(ORIGIN), "max": [ORIGIN[a] + H * (DIMS[a] - 1) for a in range(3)]}
    full = scene_dict({"type": "vdb", "file": "plume.vdb"})
    full["bounds"] = box
    (tmp_path / "scene.json").write_text(json.dumps(full))
    from_file = grin.Scene.load(tmp_path / "scene.json")
    expected = from_file.trace()

    img = vtkImageData()
    img.SetOrigin(*ORIGIN)
    img.SetSpacing(H, H, H)
    img.SetDimensions(*DIMS)
    arr = to_vtk(np.ascontiguousarray(rho).ravel(), deep=True)
    arr.SetName("rho")
    img.GetPointData().AddArray(arr)
    o, d, w = from_file.seeds
    seeds = grin.vtk._seed_points(o, d, w)

    def tracer_for(field, scene, with_seeds):
        t = grin.vtk.FieldRayTracer()
        t.SetInputDataObject(0, field)
        if with_seeds:
            t.SetSourceData(seeds)
        t.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "rho")
        t.SetQuantity("density")
        t.SetGladstoneDale(K)
        t.SetResampleSpacing(H)
        t.SetSceneJSON(scene)
        t.Update()
        assert t.LastError is None, t.LastError
        return vtk_to_numpy(t.GetOutput().GetPoints().GetData())

    bare = {"integrator": {"type": "sharma", "step": 0.01}}
    assert np.array_equal(tracer_for(img, bare, True), expected.points)
    with_own_seeds = dict(bare, seeds=full["seeds"])
    assert np.array_equal(tracer_for(img, with_own_seeds, False), expected.points)

    rg = vtkRectilinearGrid()
    rg.SetDimensions(*DIMS)
    for a, setter in enumerate((rg.SetXCoordinates, rg.SetYCoordinates, rg.SetZCoordinates)):
        setter(to_vtk(ORIGIN[a] + H * np.arange(DIMS[a]), deep=True))
    rg.GetPointData().AddArray(arr)
    got = tracer_for(rg, bare, True)
    assert got.shape == expected.points.shape
    assert np.max(np.abs(got - expected.points)) < 1e-9
