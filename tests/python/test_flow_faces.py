"""One flow-image result from every face: `grin schlieren` (flow.vti, shadowgraph.vti),
grin.Scene.schlieren() and the VTK/ParaView filter grin.vtk.Schlieren give the same arrays on grids
at the same place in world coordinates (the beam grid on the exit plane, the shadowgraph screen
behind it); Gladstone-Dale K at the beam's wavelength; progress; no artefact where a plume leaves
the data block."""
import json
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkImageData
from vtkmodules.vtkIOXML import vtkXMLImageDataReader, vtkXMLImageDataWriter

import grin
import grin.vtk

K = 2.26e-4                              # m^3/kg, given explicitly to every face
SHIFT = np.array([3.0, -2.0, 5.0])       # the field far from the origin
ORIGIN = tuple(np.array([-0.5, -0.5, 0.0]) + SHIFT)
H, DIMS = 0.025, (41, 41, 41)            # nx, ny, nz
LO, HI = SHIFT + [-0.4, -0.4, 0.05], SHIFT + [0.4, 0.4, 0.95]
PIXELS = (24, 16)


def density():
    z, y, x = np.meshgrid(*(ORIGIN[a] + H * np.arange(DIMS[a]) for a in (2, 1, 0)), indexing="ij")
    x, y, z = x - SHIFT[0], y - SHIFT[1], z - SHIFT[2]
    return 1.2 - 0.05 * np.exp(-((x - 0.05) ** 2 + y ** 2) / 0.02 - (z - 0.5) ** 2 / 0.03)


def scene(medium=None, wavelength=532):
    s = {"bounds": {"min": list(LO), "max": list(HI)},
         "integrator": {"type": "sharma", "step": 0.01},
         "schlieren": {"beam": {"pixels": list(PIXELS), "wavelength": wavelength},
                       "reference_index": 1.0 + K * 1.2, "shadowgraph": {"distance": 30, "bin": 4},
                       "knife_edge": {"focal_length": 500, "source_image": 0.5},
                       "interferogram": {"fringe_spacing": 0.1, "fringe_angle_deg": 30}}}
    if medium is not None:
        s["medium"] = medium
    return s


def image(rho):
    img = vtkImageData()
    img.SetOrigin(*ORIGIN)
    img.SetSpacing(H, H, H)
    img.SetDimensions(*DIMS)
    arr = numpy_to_vtk(np.ascontiguousarray(rho, dtype=np.float64).ravel(), deep=True)
    arr.SetName("density")
    img.GetPointData().AddArray(arr)
    return img


def read_vti(path):
    r = vtkXMLImageDataReader()
    r.SetFileName(str(path))
    r.Update()
    out = vtkImageData()
    out.DeepCopy(r.GetOutput())
    return out


def arrays(img):
    pd = img.GetPointData()
    return {pd.GetArrayName(i): vtk_to_numpy(pd.GetArray(i)) for i in range(pd.GetNumberOfArrays())}


def geometry(img):
    m = img.GetDirectionMatrix()
    return (img.GetDimensions(), img.GetOrigin(), img.GetSpacing(),
            tuple(m.GetElement(i, j) for i in range(3) for j in range(3)))


def test_cli_python_and_vtk_give_one_result_in_world_coordinates(tmp_path, grin_exe):
    rho = density()
    img = image(rho)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(tmp_path / "field.vti"))
    w.SetInputData(img)
    assert w.Write() == 1
    res = subprocess.run([str(grin_exe), "convert", str(tmp_path / "field.vti"), "-o",
                          str(tmp_path / "field.vdb"), "-K", str(K), "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    (tmp_path / "s.json").write_text(json.dumps(scene({"type": "vdb", "file": "field.vdb"})))
    res = subprocess.run([str(grin_exe), "schlieren", str(tmp_path / "s.json"), "-o", str(tmp_path / "out"),
                          "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    cli = [read_vti(tmp_path / "out" / "flow.vti"), read_vti(tmp_path / "out" / "shadowgraph.vti")]

    medium = grin.Medium.from_array(rho, ORIGIN, H, quantity="density", K=K)
    f = grin.Scene.from_json(scene("field"), media={"field": medium}).schlieren()
    py = [grin.vtk.flow_images_to_image_data(f, grid=g) for g in ("beam", "screen")]

    schl = grin.vtk.Schlieren()
    schl.SetInputDataObject(0, img)
    schl.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "density")
    schl.SetQuantity("density")
    schl.SetGladstoneDale(K)
    schl.SetSceneJSON(scene())
    schl.Update()
    assert schl.LastError is None, schl.LastError
    filt = [schl.GetOutputDataObject(0), schl.GetOutputDataObject(1)]

    # Where the grids lie: the beam grid on the exit plane z = HI_z, its points at the pixel
    # centres of the beam (the box's -z face); the screen 30 behind, bin 4 x 4 pixels a point.
    px, py_ = (HI[0] - LO[0]) / PIXELS[0], (HI[1] - LO[1]) / PIXELS[1]
    assert np.allclose(cli[0].GetOrigin(), [LO[0] + px / 2, LO[1] + py_ / 2, HI[2]], atol=1e-12)
    assert np.allclose(cli[0].GetSpacing(), [px, py_, 1], atol=1e-14)
    assert np.allclose(cli[1].GetOrigin(), [LO[0] + 2 * px, LO[1] + 2 * py_, HI[2] + 30], atol=1e-12)
    assert cli[1].GetDimensions() == (PIXELS[0] // 4, PIXELS[1] // 4, 1)

    names = {0: {"Deflection", "ExitShift", "DeltaOPL", "Interferogram", "InterferogramFiniteFringe",
                 "Schlieren", "ColorSchlieren", "BOSDisplacement", "BOSDisplacementPixels",
                 "ShadowgraphJacobian", "Background", "WarpedBackground", "Valid"},
             1: {"Shadowgraph", "ShadowgraphNoise", "RayCounts"}}
    for k in (0, 1):
        a = arrays(cli[k])
        assert set(a) == names[k]
        for other in (py[k], filt[k]):
            assert geometry(other) == geometry(cli[k])
            b = arrays(other)
            assert set(b) == names[k]
            for name in a:
                assert a[name].dtype == b[name].dtype, name
                assert np.array_equal(a[name], b[name], equal_nan=True), name
    # Not trivially equal: the plume deflects, every ray arrived, the screen counted them.
    d = arrays(cli[0])
    assert np.nanmax(np.abs(d["Deflection"][:, 0])) > 1e-6 and d["Valid"].min() == 1
    assert arrays(cli[1])["RayCounts"].sum() > 0.9 * PIXELS[0] * PIXELS[1]


def edlen_gladstone_dale(nm):
    """Edlen (1966) standard air (15 C, 101325 Pa, dry) over its density: (n - 1) / rho."""
    s2 = (1000.0 / nm) ** 2
    n1 = 1e-8 * (8342.13 + 2406030.0 / (130.0 - s2) + 15997.0 / (38.9 - s2))
    return n1 / (101325.0 / (287.05 * 288.15))


def test_schlieren_filter_takes_gladstone_dale_at_the_beams_wavelength():
    rho = density()
    schl = grin.vtk.Schlieren()
    schl.SetInputDataObject(0, image(rho))
    schl.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "density")
    schl.SetQuantity("density")
    for nm in (532, 633):
        schl.SetSceneJSON(scene(wavelength=nm))
        schl.Update()
        assert schl.LastError is None, schl.LastError
        k = edlen_gladstone_dale(nm)
        # The background n is 1 + K rho at values[0, 0, 0], computed in double.
        assert schl._medium.reference == pytest.approx(1 + k * rho[0, 0, 0], abs=1e-13)
    assert abs(edlen_gladstone_dale(532) / edlen_gladstone_dale(589.3) - 1) > 3e-3  # not the 589 nm K
    schl.SetGladstoneDale(K)           # given: used whatever the wavelength
    schl.Update()
    assert schl._medium.reference == pytest.approx(1 + K * rho[0, 0, 0], abs=1e-13)
    # numpy: the beam's wavelength given to from_array.
    m = grin.Medium.from_array(rho, ORIGIN, H, quantity="density", wavelength=532)
    assert m.reference == pytest.approx(1 + edlen_gladstone_dale(532) * rho[0, 0, 0], abs=1e-13)


def test_schlieren_progress_rises_to_every_ray_and_a_raise_stops_it():
    medium = grin.Medium.from_array(density(), ORIGIN, H, quantity="density", K=K)
    sc = grin.Scene.from_json(scene("field"), media={"field": medium})
    calls = []
    f = sc.schlieren(progress=lambda done, total: calls.append((done, total)))
    n = PIXELS[0] * PIXELS[1]
    assert calls and calls[-1] == (n, n)
    assert all(b[0] >= a[0] for a, b in zip(calls, calls[1:]))
    assert np.array_equal(f["eps_x"], sc.schlieren()["eps_x"], equal_nan=True)

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sc.schlieren(progress=stop)
    with pytest.raises(TypeError, match="progress"):
        sc.schlieren(progress=3)


def column_scene(edge):
    """A warm column along y (a plume that leaves the data block through its top and bottom
    faces): density 1.2 - 0.05 g(x, z), g Gaussian, the same at every y; n = 1 + K rho."""
    h = 0.025
    z, y, x = np.meshgrid(np.arange(0, 1 + 1e-9, h), np.arange(-0.5, 0.5 + 1e-9, h),
                          np.arange(-0.5, 0.5 + 1e-9, h), indexing="ij")
    rho = 1.2 - 0.05 * np.exp(-x ** 2 / 0.01 - (z - 0.5) ** 2 / 0.02)
    m = grin.Medium.from_array(rho, (-0.5, -0.5, 0.0), h, quantity="density", K=K, edge=edge)
    return grin.Scene.from_json(
        {"medium": "field", "integrator": {"type": "sharma", "step": 0.01},
         "schlieren": {"beam": {"pixels": [40, 40]}, "reference_index": 1 + K * 1.2}},
        media={"field": m}, default_bounds=m.bounds)


def test_a_plume_leaving_the_data_block_shows_no_deflection_at_its_faces():
    # The column is the same at every y: eps_y = 0 and every row of eps_x is the middle one, up
    # to the top and bottom rows, whose rays run within half a pixel of the block's faces.
    f = column_scene("linear").schlieren()
    ex, ey = f["eps_x"], f["eps_y"]
    assert np.all(f["valid"] == 1)
    scale = np.abs(ex).max()
    assert scale > 1e-6
    assert np.abs(ey).max() < 1e-3 * scale
    assert np.abs(ex - ex[20]).max() < 1e-3 * scale
    for key in ("bos_px_y", "shift_y"):
        assert np.abs(f[key]).max() < 1e-3 * np.abs(f[key.replace("_y", "_x")]).max(), key
    # With the background read beyond the faces (edge="background") the same column bends the
    # rays of the top and bottom rows toward the faces: the artefact the edge layer removes.
    g = column_scene("background").schlieren()
    assert np.abs(g["eps_y"][[0, -1]]).max() > 0.05 * scale


def test_the_vtk_filter_reports_progress_through_vtk():
    schl = grin.vtk.Schlieren()
    schl.SetInputDataObject(0, image(density()))
    schl.SetInputArrayToProcess(0, 0, 0, vtkDataObject.FIELD_ASSOCIATION_POINTS, "density")
    schl.SetQuantity("density")
    s = scene()
    s["schlieren"]["beam"]["pixels"] = [200, 150]
    schl.SetSceneJSON(s)
    seen = []
    schl.AddObserver("ProgressEvent", lambda o, e: seen.append(o.GetProgress()))
    schl.Update()
    assert schl.LastError is None, schl.LastError
    # Beyond VTK's own 0 and 1: the rays traced, rising.
    inside = [p for p in seen if 0 < p < 1]
    assert len(inside) >= 3 and inside == sorted(inside)
    assert seen[-1] == 1.0
