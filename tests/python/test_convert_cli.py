"""grin convert end to end: an analytic medium to .vdb, a VTK density image (.vti) to an index
grid through Gladstone-Dale (n = 1 + K rho), the grid back to .vti; and the bad inputs, each a
clear error naming the file and the field, a non-zero exit and no output file."""
import json
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import numpy_to_vtk, vtk_to_numpy
from vtkmodules.vtkCommonDataModel import vtkImageData
from vtkmodules.vtkIOXML import vtkXMLImageDataReader, vtkXMLImageDataWriter

import grin

N0, G = 1.5, 0.5          # parabolic profile n = n0 sqrt(1 - g^2 (x^2 + y^2)), axis z
CLAD = 1.45               # --min-index: n below this is clamped (the cladding)
K = 2.26e-4               # Gladstone-Dale constant of air, m^3/kg
ORIGIN, SPACING, DIMS = (0.1, -0.2, 0.3), 0.05, (12, 10, 8)  # the density image


def run(grin_exe, *args):
    return subprocess.run([str(grin_exe), "convert", *map(str, args), "-q"],
                          capture_output=True, text=True)


def fiber_scene(path):
    path.write_text(json.dumps({
        "bounds": {"min": [-0.6, -0.6, 0.0], "max": [0.6, 0.6, 0.3]},
        "medium": {"type": "parabolic", "n0": N0, "g": G},
        "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}],
    }))


def density(x, y, z):
    """A smooth density blob (kg/m^3), 1.2 far away."""
    return 1.2 + 0.3 * np.exp(-((x - 0.35) ** 2 + y ** 2 + (z - 0.45) ** 2) / 0.02)


def image_points():
    nx, ny, nz = DIMS
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    return (ORIGIN[0] + SPACING * i, ORIGIN[1] + SPACING * j, ORIGIN[2] + SPACING * k)


def write_density_vti(path, rho=None, name="density"):
    """A VTK-written image with a point array `name` (x fastest, VTK's order)."""
    if rho is None:
        rho = density(*image_points())
    img = vtkImageData()
    img.SetDimensions(*DIMS)
    img.SetOrigin(*ORIGIN)
    img.SetSpacing(SPACING, SPACING, SPACING)
    arr = numpy_to_vtk(np.ascontiguousarray(rho, dtype=np.float64).ravel(), deep=True)
    arr.SetName(name)
    img.GetPointData().AddArray(arr)
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    assert w.Write() == 1
    return rho


def read_vti(path):
    r = vtkXMLImageDataReader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def test_analytic_medium_to_vdb(tmp_path, grin_exe):
    scene = tmp_path / "fiber.json"
    fiber_scene(scene)
    out = tmp_path / "fiber.vdb"
    h = 0.04
    res = run(grin_exe, scene, "-o", out, "--voxel-size", h, "--min-index", CLAD)
    assert res.returncode == 0, res.stderr
    g = grin.read_vdb(out)
    assert g.spacing == pytest.approx(h, abs=1e-15)
    assert g.background == np.float32(CLAD)  # n at the region's corner, clamped
    nx, ny, nz = g.dimensions
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    x, y, z = (g.origin[a] + g.spacing * idx for a, idx in enumerate((i, j, k)))
    rho2 = x * x + y * y
    exact = np.where(rho2 * G * G < 1, N0 * np.sqrt(np.maximum(0, 1 - G * G * rho2)), 0.0)
    exact = np.maximum(exact, CLAD)
    # Voxel centres in the region and the margin of two voxels beyond it on every side (the
    # tricubic stencil's reach: the grid is the medium up to the region's faces).
    inside = (z > -2 * h - 1e-9) & (z < 0.3 + 2 * h + 1e-9)
    # Values at voxel centres: the formula rounded to float (one rounding, half an ulp).
    err = np.abs(g.values[inside].astype(np.float64) - exact[inside])
    assert err.max() <= 0.5 * np.spacing(np.float32(N0)) * 1.0001
    assert np.all(g.values[~inside] == np.float32(CLAD))
    # Active voxels exactly where n differs from the background (beyond the 1e-7 tolerance):
    # inside the core, where n0 sqrt(1 - g^2 a^2) = 1.45: a disk of radius a per slice.
    a2 = (1 - (CLAD / N0) ** 2) / G ** 2
    differs = inside & (np.abs(exact - CLAD) > 1e-7)
    assert g.active_voxels == int(differs.sum())
    assert np.all(rho2[differs] < a2)
    slices = int(np.floor(0.3 / h + 1e-9)) + 1 + 4  # z = -2h, ..., 0.28 + 2h
    assert g.active_voxels == pytest.approx(np.pi * a2 / h ** 2 * slices, rel=0.05)


def test_analytic_medium_to_box_voxels(tmp_path, grin_exe):
    """--voxel-size dx dy dz: voxel (i, j, k) at (i dx, j dy, k dz) holds n there, as a cubic grid's
    voxels do; three equal sizes are the cubic grid, bit for bit."""
    scene = tmp_path / "fiber.json"
    fiber_scene(scene)
    h = (0.04, 0.05, 0.03)
    out = tmp_path / "box.vdb"
    res = run(grin_exe, scene, "-o", out, "--voxel-size", *h, "--min-index", CLAD)
    assert res.returncode == 0, res.stderr
    g = grin.read_vdb(out)
    assert g.spacing == pytest.approx(h, abs=1e-15)
    nx, ny, nz = g.dimensions
    k, j, i = np.meshgrid(np.arange(nz), np.arange(ny), np.arange(nx), indexing="ij")
    x, y, z = (g.origin[a] + h[a] * idx for a, idx in enumerate((i, j, k)))
    # Voxel indices are whole multiples of each axis's size (index 0 at the world origin).
    assert np.allclose(np.asarray(g.origin) / h, np.round(np.asarray(g.origin) / h), atol=1e-9)
    rho2 = x * x + y * y
    exact = np.maximum(N0 * np.sqrt(np.maximum(0, 1 - G * G * rho2)), CLAD)
    inside = (z > -2 * h[2] - 1e-9) & (z < 0.3 + 2 * h[2] + 1e-9)
    err = np.abs(g.values[inside].astype(np.float64) - exact[inside])
    assert err.max() <= 0.5 * np.spacing(np.float32(N0)) * 1.0001
    # The region and its margin of two voxels per axis: z from -2 dz to 0.3 + 2 dz.
    assert nz - 4 >= int(np.floor(0.3 / h[2] + 1e-9)) + 1 + 4

    # One size, or three equal ones (also comma-separated): the same grid and file contents.
    one, three = tmp_path / "one.vdb", tmp_path / "three.vdb"
    assert run(grin_exe, scene, "-o", one, "--voxel-size", 0.04).returncode == 0
    assert run(grin_exe, scene, "-o", three, "--voxel-size", "0.04,0.04,0.04").returncode == 0
    a, b = grin.read_vdb(one), grin.read_vdb(three)
    assert b.spacing == a.spacing == pytest.approx(0.04, abs=1e-15)
    assert a.origin == b.origin and np.array_equal(a.values, b.values)

    # Two sizes are neither cubic nor box voxels: named, no output.
    bad = tmp_path / "two.vdb"
    res = run(grin_exe, scene, "-o", bad, "--voxel-size", 0.04, 0.05)
    assert res.returncode != 0 and "--voxel-size" in res.stderr and "three" in res.stderr, res.stderr
    assert not bad.exists()


@pytest.fixture
def density_vti(tmp_path):
    path = tmp_path / "flow.vti"
    rho = write_density_vti(path)
    return path, rho


def test_vti_density_to_vdb_gladstone_dale_and_back(tmp_path, grin_exe, density_vti):
    vti, rho = density_vti
    vdb = tmp_path / "flow.vdb"
    res = run(grin_exe, vti, "-o", vdb, "-K", K, "--background", 1.0)
    assert res.returncode == 0, res.stderr
    g = grin.read_vdb(vdb)
    # The grid's transform is the image's: same spacing; image point (i, j, k) is voxel
    # (i, j, k), read back three voxels in: the layer the edge "linear" stores around the image,
    # and the two the reader pads the active box by.
    assert g.spacing == pytest.approx(SPACING, abs=1e-15)
    assert g.background == 1.0
    nx, ny, nz = DIMS
    assert g.dimensions == (nx + 6, ny + 6, nz + 6)
    assert np.allclose(g.origin, np.asarray(ORIGIN) - 3 * SPACING, rtol=0, atol=1e-12)
    n = g.values[3:-3, 3:-3, 3:-3]
    # n = 1 + K rho, stored as its deviation from the background (1 here) in float: read back
    # in double as background + stored value (weak fields keep float's seven digits).
    assert g.reference == 1.0
    expect = 1.0 + ((1.0 + K * rho) - 1.0).astype(np.float32).astype(np.float64)
    assert np.array_equal(n, expect)
    assert np.max(np.abs(n - (1.0 + K * rho)) / (K * rho)) < 1e-7  # relative to the perturbation
    # Every point, and every voxel of the layer around them, differs from the background 1.
    assert g.active_voxels == (nx + 2) * (ny + 2) * (nz + 2)
    assert np.all(g.values[:2] == 1.0) and np.all(g.values[-2:] == 1.0)
    # The layer continues the image linearly: on the face x = -1, 2 n(0) - n(1).
    n64 = 1.0 + K * rho
    layer = g.values[3:-3, 3:-3, 2]
    assert np.max(np.abs(layer - (2 * n64[..., 0] - n64[..., 1]))) < 1e-7 * K * rho.max()

    # .vdb -> .vti: the values, origin and spacing come back (over the padded active box).
    back = tmp_path / "back.vti"
    res = run(grin_exe, vdb, "-o", back)
    assert res.returncode == 0, res.stderr
    img = read_vti(back)
    assert img.GetSpacing() == pytest.approx((SPACING,) * 3, abs=1e-15)
    assert img.GetDimensions() == (nx + 6, ny + 6, nz + 6)
    assert np.allclose(img.GetOrigin(), np.asarray(ORIGIN) - 3 * SPACING, rtol=0, atol=1e-12)
    vals = vtk_to_numpy(img.GetPointData().GetArray("n")).reshape(nz + 6, ny + 6, nx + 6)
    assert np.array_equal(vals[3:-3, 3:-3, 3:-3], expect)
    assert np.array_equal(vals, g.values)

    # --reference none stores n itself in float, as before weak-field storage.
    vdb_n = tmp_path / "flow_n.vdb"
    res = run(grin_exe, vti, "-o", vdb_n, "-K", K, "--background", 1.0, "--reference", "none")
    assert res.returncode == 0, res.stderr
    g = grin.read_vdb(vdb_n)
    assert g.reference == 0.0 and g.values.dtype == np.float32
    assert np.array_equal(g.values[3:-3, 3:-3, 3:-3], (1.0 + K * rho).astype(np.float32))


def edlen_air_K(nm):
    """Dry air's Gladstone-Dale constant at a vacuum wavelength: Edlen's (1966) standard air
    (15 degC, 101325 Pa) refractivity over that air's density."""
    s2 = (1000.0 / nm) ** 2
    return 1e-8 * (8342.13 + 2406030.0 / (130.0 - s2) + 15997.0 / (38.9 - s2)) / (101325.0 / (287.05 * 288.15))


def test_vti_density_with_air_at_a_wavelength(tmp_path, grin_exe, density_vti):
    """--wavelength NM: n = 1 + K rho with dry air's K at that wavelength (the K grin schlieren's
    beam and Medium.from_array(wavelength=) take), instead of -K."""
    vti, rho = density_vti
    assert edlen_air_K(589.3) == pytest.approx(2.2623e-4, abs=1e-8)   # the tabulated value
    out = tmp_path / "air532.vdb"
    res = run(grin_exe, vti, "-o", out, "--wavelength", 532, "--background", 1.0)
    assert res.returncode == 0, res.stderr
    n = grin.read_vdb(out).values[3:-3, 3:-3, 3:-3]
    K532 = edlen_air_K(532)
    # n - 1 stored in float: to 1e-7 of K rho, where K at 589 nm would be 0.13% off.
    assert np.max(np.abs(n - (1.0 + K532 * rho)) / (K532 * rho)) < 1e-7
    assert abs(edlen_air_K(589.3) / K532 - 1) > 1e-3
    # Blue light bends more: K at 450 nm exceeds K at 532 nm by Edlen's dispersion.
    assert edlen_air_K(450) > K532 > edlen_air_K(589.3)
    # The same grid as -K given that number, bit for bit; and the default message says the K.
    byk = tmp_path / "byk.vdb"
    assert run(grin_exe, vti, "-o", byk, "-K", repr(K532), "--background", 1.0).returncode == 0
    assert np.array_equal(grin.read_vdb(byk).values, grin.read_vdb(out).values)
    said = subprocess.run([str(grin_exe), "convert", str(vti), "-o", str(tmp_path / "said.vdb"),
                           "--wavelength", "532"], capture_output=True, text=True)
    assert said.returncode == 0 and f"{K532:.6g}" in said.stdout and "532 nm" in said.stdout, said.stdout

    # Both, neither, or a wavelength Edlen's formula does not cover: named, no output.
    bad = tmp_path / "bad.vdb"
    for args, words in ((["-K", K, "--wavelength", 532], ["--wavelength", "--gladstone-dale"]),
                        ([], ["-K", "--wavelength"]),
                        (["--wavelength", 100], ["--wavelength", "200"]),
                        (["--wavelength", "nan"], ["--wavelength"])):
        res = run(grin_exe, vti, "-o", bad, *args)
        assert res.returncode != 0 and all(w in res.stderr for w in words), (args, res.stderr)
        assert not bad.exists()
    # A scene has no density: --wavelength is for a .vti.
    scene = tmp_path / "fiber.json"
    fiber_scene(scene)
    res = run(grin_exe, scene, "-o", bad, "--voxel-size", 0.1, "--wavelength", 532)
    assert res.returncode != 0 and "--wavelength" in res.stderr and ".vti" in res.stderr, res.stderr
    assert not bad.exists()


def outputs(folder, keep):
    return sorted(p.name for p in folder.iterdir() if p.name not in keep)


def test_bad_inputs_are_clear_errors_and_leave_no_output(tmp_path, grin_exe, density_vti):
    vti, _ = density_vti
    keep = {vti.name}
    out = tmp_path / "out.vdb"

    res = run(grin_exe, tmp_path / "missing.vti", "-o", out, "-K", K)
    assert res.returncode != 0
    assert "missing.vti" in res.stderr and "no such file" in res.stderr
    assert outputs(tmp_path, keep) == []

    res = run(grin_exe, vti, "-o", out, "-K", K, "--array", "pressure")
    assert res.returncode != 0
    assert "flow.vti" in res.stderr and '"pressure"' in res.stderr and '"density"' in res.stderr
    assert outputs(tmp_path, keep) == []

    for bad_k in ("0", "-1"):
        res = run(grin_exe, vti, "-o", out, "-K", bad_k)
        assert res.returncode != 0
        assert ("-K" in res.stderr or "--gladstone-dale" in res.stderr) and "> 0" in res.stderr, res.stderr
        assert outputs(tmp_path, keep) == []

    # A density that makes n = 1 + K rho <= 0: the file, the array and the point are named.
    neg = tmp_path / "negative.vti"
    rho = density(*image_points())
    rho[3, 4, 5] = -1e4
    write_density_vti(neg, rho)
    keep.add(neg.name)
    res = run(grin_exe, neg, "-o", out, "-K", K)
    assert res.returncode != 0
    assert "negative.vti" in res.stderr and '"density"' in res.stderr
    assert "(5, 4, 3)" in res.stderr and "refractive index" in res.stderr
    assert outputs(tmp_path, keep) == []

    # .vdb input: missing file, missing grid.
    res = run(grin_exe, tmp_path / "none.vdb", "-o", tmp_path / "x.vti")
    assert res.returncode != 0 and "none.vdb" in res.stderr
    assert outputs(tmp_path, keep) == []

    # An existing output is never replaced without --overwrite.
    out.write_bytes(b"user data")
    keep.add(out.name)
    res = run(grin_exe, vti, "-o", out, "-K", K)
    assert res.returncode != 0
    assert "out.vdb" in res.stderr and "--overwrite" in res.stderr
    assert out.read_bytes() == b"user data"
    assert outputs(tmp_path, keep) == []
    res = run(grin_exe, vti, "-o", out, "-K", K, "--overwrite")
    assert res.returncode == 0, res.stderr
    assert grin.read_vdb(out).spacing == pytest.approx(SPACING)

    res = run(grin_exe, out, "-o", tmp_path / "x.vti", "--grid", "density")
    assert res.returncode != 0
    assert "out.vdb" in res.stderr and '"density"' in res.stderr and '"n"' in res.stderr
    assert outputs(tmp_path, keep) == []


def test_an_input_that_is_not_a_regular_file_is_named_as_such(tmp_path, grin_exe):
    """A FIFO (a reader would block on it), a link to /dev/zero (it never ends) and a folder, of
    each input kind, are refused before they are opened, and not called missing."""
    import os
    for ext, extra in ((".json", ["--voxel-size", 1]), (".vti", ["-K", K]), (".vdb", [])):
        out = tmp_path / ("o.vti" if ext == ".vdb" else "o.vdb")
        fifo, zero, folder = (tmp_path / (n + ext) for n in ("fifo", "zero", "folder"))
        os.mkfifo(fifo)
        zero.symlink_to("/dev/zero")
        folder.mkdir()
        for path, said in ((fifo, "is not a regular file"), (zero, "is not a regular file"), (folder, "is a folder")):
            res = subprocess.run([str(grin_exe), "convert", str(path), "-o", str(out), *map(str, extra), "-q"],
                                 capture_output=True, text=True, timeout=60)
            assert res.returncode == 1, res.stderr
            assert res.stderr.startswith("grin: error: " + str(path) + ": " + said), res.stderr
            assert "no such file" not in res.stderr
            assert not out.exists()
        assert fifo.is_fifo() and zero.is_symlink() and folder.is_dir()  # left as they were
        for p in (fifo, zero):
            p.unlink()
        folder.rmdir()


def test_a_scene_whose_ambient_medium_is_homogeneous_is_refused_and_objects_media_are_named(tmp_path, grin_exe):
    """convert voxelizes the ambient medium only: a homogeneous one would be a grid of one value,
    and media inside objects are left out with a warning."""
    scene = tmp_path / "s.json"
    ball = {"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
            "media": {"glass": {"type": "homogeneous", "n": 1.5}},
            "medium": {"type": "homogeneous", "n": 1.33},
            "objects": [{"name": "ball", "shape": {"type": "sphere", "radius": 0.5}, "inside": "glass"}],
            "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -0.9], "direction": [0, 0, 1]}]}]}
    scene.write_text(json.dumps(ball))
    res = subprocess.run([str(grin_exe), "convert", str(scene), "-o", str(tmp_path / "o.vdb"), "--voxel-size", "0.5"],
                         capture_output=True, text=True)
    assert res.returncode == 1
    assert str(scene) in res.stderr and "/medium" in res.stderr and "homogeneous (n = 1.33)" in res.stderr
    assert not (tmp_path / "o.vdb").exists()
    # A graded ambient medium is voxelized; the glass inside the ball is said to be left out.
    scene.write_text(json.dumps(dict(ball, medium={"type": "parabolic", "n0": N0, "g": G})))
    res = subprocess.run([str(grin_exe), "convert", str(scene), "-o", str(tmp_path / "o.vdb"), "--voxel-size", "0.5"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "warning" in res.stderr and "only the ambient medium" in res.stderr and 'other media ("glass")' in res.stderr


def test_images_and_values_a_grid_cannot_hold_are_refused(tmp_path, grin_exe, density_vti):
    vti, rho = density_vti
    keep = {vti.name}
    out = tmp_path / "out.vdb"

    def refused(args, *words, code=None):
        res = run(grin_exe, *args)
        assert res.returncode != 0 and res.returncode < 128, res.stderr
        if code is not None:
            assert res.returncode == code, res.stderr
        for w in words:
            assert w in res.stderr, res.stderr
        assert outputs(tmp_path, keep) == []

    # A direction matrix turns the image; a grid is axis-aligned, so it is refused, not dropped.
    img = read_vti(vti)
    img.SetDirectionMatrix(0, -1, 0, 1, 0, 0, 0, 0, 1)  # 90 degrees about z
    turned = tmp_path / "turned.vti"
    w = vtkXMLImageDataWriter()
    w.SetFileName(str(turned))
    w.SetInputData(img)
    assert w.Write() == 1
    keep.add(turned.name)
    assert read_vti(turned).GetDirectionMatrix().GetElement(0, 1) == -1  # the file keeps it
    refused((turned, "-o", out, "-K", K), "turned.vti", "direction matrix", "axis-aligned")

    # A spacing below what OpenVDB's transforms take, an origin that loses the voxels: named.
    for name, spacing, origin, words in (("tiny.vti", 1e-30, ORIGIN, ("Spacing 1e-30", "smallest voxel")),
                                         ("far.vti", SPACING, (1e300, 0, 0), ("Origin 1e+300", "axis x"))):
        bad = tmp_path / name
        img = read_vti(vti)
        img.SetSpacing(spacing, spacing, spacing)
        img.SetOrigin(*origin)
        w = vtkXMLImageDataWriter()
        w.SetFileName(str(bad))
        w.SetInputData(img)
        assert w.Write() == 1
        keep.add(name)
        refused((bad, "-o", out, "-K", K), name, *words)

    # n = 1 + K rho of 1e39 stored as n itself would be inf in float.
    huge = tmp_path / "huge.vti"
    write_density_vti(huge, np.full_like(rho, 1e39))
    keep.add(huge.name)
    refused((huge, "-o", out, "-K", 1, "--reference", "none"), "huge.vti", "float storage")

    # A NaN tolerance would compare false and drop every voxel.
    for opt in ("--tolerance", "--relative-tolerance"):
        refused((vti, "-o", out, "-K", K, opt, "nan"), opt, "finite number >= 0", code=105)
    refused((vti, "-o", out, "-K", K, "--edge", "mirror"), "--edge", code=105)


def test_from_array_refuses_a_spacing_a_grid_cannot_hold():
    with pytest.raises(ValueError, match=r"values: spacing 1e-310 is below the smallest voxel"):
        grin.Medium.from_array(np.full((3, 3, 3), 1.5), spacing=1e-310)
    with pytest.raises(ValueError, match=r"values: origin 1e\+300 \(axis x\)"):
        grin.Medium.from_array(np.full((3, 3, 3), 1.5), origin=(1e300, 0, 0), spacing=0.1)
