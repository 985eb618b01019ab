"""grin schlieren end to end: every file written (EXR, VTI, PNG, summary.json with units), the
EXR deflection equal to the closed form of a weak Gaussian phase object, no file replaced
without --overwrite, and a bad "schlieren" field a clear error with no output."""
import json
import subprocess

import numpy as np
import pytest

N0, A, S, SZ = 1.000293, 2e-5, 0.2, 0.12


def scene(path, **flow):
    sch = {"beam": {"pixels": [32, 24]}, "reference_index": N0, "shadowgraph": {"distance": 5}}
    sch.update(flow)
    path.write_text(json.dumps({
        "bounds": {"min": [-0.6, -0.45, 0], "max": [0.6, 0.45, 1.2]},
        "medium": {"type": "gaussian", "n0": N0, "amplitude": A, "sigma": S, "sigma_z": SZ,
                   "origin": [0, 0, 0.6]},
        "integrator": {"step": 0.01},
        "schlieren": sch}))
    return path


def run(grin_exe, *args):
    return subprocess.run([str(grin_exe), "schlieren", *map(str, args)], capture_output=True, text=True)


def test_writes_every_image_and_refuses_to_overwrite(tmp_path, grin_exe):
    s = scene(tmp_path / "s.json")
    out = tmp_path / "out"
    res = run(grin_exe, s, "-o", out, "-q")
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    for name in summary["files"]:
        assert (out / name).is_file(), name
    for png in ("schlieren", "shadowgraph", "bos_x", "bos_warped", "interferogram", "color_schlieren"):
        assert (out / f"{png}.png").stat().st_size > 0
    assert summary["rays"] == 32 * 24 and summary["rays_lost"] == 0
    assert "rad" in summary["files"]["deflection.exr"]
    before = {p.name: p.stat().st_mtime_ns for p in out.iterdir()}
    res = run(grin_exe, s, "-o", out, "-q")
    assert res.returncode != 0 and "exists; pass --overwrite" in res.stderr
    assert {p.name: p.stat().st_mtime_ns for p in out.iterdir()} == before
    res = run(grin_exe, s, "-o", out, "-q", "--overwrite")
    assert res.returncode == 0, res.stderr


def test_deflection_matches_the_closed_form(tmp_path, grin_exe):
    import grin
    s = scene(tmp_path / "s.json")
    f = grin.Scene.load(s).schlieren()
    x = -0.6 + (np.arange(32) + 0.5) * 1.2 / 32
    y = -0.45 + (np.arange(24) + 0.5) * 0.9 / 24
    X, Y = np.meshgrid(x, y)
    W = np.sqrt(np.pi) * SZ
    eps = -2 * A * W / (N0 * S ** 2) * X * np.exp(-(X ** 2 + Y ** 2) / S ** 2)
    assert np.max(np.abs(f["eps_x"] - eps)) < 1e-3 * np.max(np.abs(eps))


def test_bad_schlieren_field_is_a_clear_error(tmp_path, grin_exe):
    s = scene(tmp_path / "bad.json", knife_edge={"cutoff": 1.0})
    out = tmp_path / "out"
    res = run(grin_exe, s, "-o", out)
    assert res.returncode != 0
    assert "bad.json: /schlieren/knife_edge/cutoff: must be in [0, 1)" in res.stderr
    assert not out.exists() or not any(out.iterdir())
    s = scene(tmp_path / "bad2.json", beam={"pixels": [0, 4]})
    res = run(grin_exe, s, "-o", out)
    assert res.returncode != 0 and "/schlieren/beam/pixels/0" in res.stderr


def write_ramp_png(path, nx=256, ny=8):
    """An 8-bit grey ramp across x: value (i + 0.5) / nx, as a PNG (VTK's writer)."""
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonDataModel import vtkImageData
    from vtkmodules.vtkIOImage import vtkPNGWriter
    ramp = np.round((np.arange(nx) + 0.5) / nx * 255).astype(np.uint8)
    img = vtkImageData()
    img.SetDimensions(nx, ny, 1)
    arr = numpy_to_vtk(np.tile(ramp, ny), deep=True)
    img.GetPointData().SetScalars(arr)
    w = vtkPNGWriter()
    w.SetFileName(str(path))
    w.SetInputData(img)
    w.Write()
    return ramp / 255.0


def test_bos_with_a_camera_and_a_pattern_png(tmp_path, grin_exe):
    """A BOS camera 4 in front of the mid-plane and a ramp PNG as the background: the warped
    background minus the undisturbed one is the background displacement over the ramp's width
    (the ramp's slope, to its 8-bit steps), the displacement follows the camera geometry's
    closed form, and the summary names the camera and the pattern; a missing PNG is a clear
    error with no output."""
    from vtkmodules.util.numpy_support import vtk_to_numpy
    from vtkmodules.vtkIOXML import vtkXMLImageDataReader
    write_ramp_png(tmp_path / "ramp.png")
    zb, zc, width = 2.0, 4.0, 8.0
    s = scene(tmp_path / "s.json", bos={"distance": zb, "camera_distance": zc, "pattern": "ramp.png",
                                        "pattern_size": [width, 1.0]})
    out = tmp_path / "out"
    res = run(grin_exe, s, "-o", out, "-q")
    assert res.returncode == 0, res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["bos"]["camera"] == zc and summary["bos"]["pattern"].endswith("ramp.png")
    r = vtkXMLImageDataReader()
    r.SetFileName(str(out / "flow.vti"))
    r.Update()
    pd = r.GetOutput().GetPointData()
    bos = vtk_to_numpy(pd.GetArray("BOSDisplacement"))[:, 0].reshape(24, 32)
    bos_px = vtk_to_numpy(pd.GetArray("BOSDisplacementPixels"))[:, 0].reshape(24, 32)
    warped = vtk_to_numpy(pd.GetArray("WarpedBackground")).reshape(24, 32)
    background = vtk_to_numpy(pd.GetArray("Background")).reshape(24, 32)
    # The ramp: slope 1 / width per scene unit (8-bit levels 1/255 apart, bilinear between).
    assert np.max(np.abs((warped - background) - bos / width)) < 2e-3 * np.max(np.abs(bos / width)) + 1e-6
    # Closed form (docs/flow-imaging.md): the pixel at beam-plane x0 crosses the mid-plane at
    # x_m = x0 Z_C / (Z_C - Z_E/2) and moves the background point by Z_B eps(x_m).
    ze2 = 0.6
    x0 = -0.6 + (np.arange(32) + 0.5) * 1.2 / 32
    y0 = -0.45 + (np.arange(24) + 0.5) * 0.9 / 24
    X, Y = np.meshgrid(x0 * zc / (zc - ze2), y0 * zc / (zc - ze2))
    W = np.sqrt(np.pi) * SZ
    eps = -2 * A * W / (N0 * S ** 2) * X * np.exp(-(X ** 2 + Y ** 2) / S ** 2)
    assert np.max(np.abs(bos - zb * eps)) < 0.01 * np.max(np.abs(zb * eps))
    assert np.allclose(bos_px, bos * (zc - ze2) / (zc + zb) / (1.2 / 32), rtol=0, atol=1e-12)
    # A missing pattern: the file named, nothing written.
    s2 = scene(tmp_path / "s2.json", bos={"pattern": "nope.png"})
    res = run(grin_exe, s2, "-o", tmp_path / "out2", "-q")
    assert res.returncode != 0 and "nope.png" in res.stderr and "no such file" in res.stderr
    assert not (tmp_path / "out2").exists() or not any((tmp_path / "out2").iterdir())


def test_progress_on_stderr_for_a_large_beam(tmp_path, grin_exe):
    # Into a pipe: whole lines at every tenth, rays then files, rising to the totals.
    s = scene(tmp_path / "s.json", beam={"pixels": [400, 300]})
    res = run(grin_exe, s, "-o", tmp_path / "out", "--step", "0.1")
    assert res.returncode == 0, res.stderr
    rays = [line.split() for line in res.stderr.splitlines() if line.strip().startswith("rays")]
    files = [line.split() for line in res.stderr.splitlines() if line.strip().startswith("files")]
    assert rays and rays[-1][1:] == ["120000", "/", "120000"]
    assert [int(r[1]) for r in rays] == sorted(int(r[1]) for r in rays)
    n = len(json.loads((tmp_path / "out" / "summary.json").read_text())["files"])
    assert files and files[-1][1] == files[-1][3] and int(files[-1][3]) == len(list((tmp_path / "out").iterdir()))
    assert n > 0
    quiet = run(grin_exe, s, "-o", tmp_path / "q", "--step", "0.1", "-q")
    assert quiet.returncode == 0 and quiet.stderr == ""


def test_figures_have_a_title_and_a_colour_bar(tmp_path, grin_exe):
    from vtkmodules.vtkIOImage import vtkPNGReader
    from vtkmodules.util.numpy_support import vtk_to_numpy
    s = scene(tmp_path / "s.json")
    assert run(grin_exe, s, "-o", tmp_path / "out", "-q").returncode == 0
    r = vtkPNGReader()
    r.SetFileName(str(tmp_path / "out" / "bos_x.png"))
    r.Update()
    w, h, _ = r.GetOutput().GetDimensions()
    rgb = vtk_to_numpy(r.GetOutput().GetPointData().GetScalars()).reshape(h, w, -1)[::-1]  # row 0 at the top
    # The picture (32 x 24 beam pixels, enlarged) and beside it the bar, above it the title.
    assert w > 32 * 15 + 60 and h > 24 * 15 + 20
    assert (rgb[:20].max(axis=2) < 50).any()   # dark text on white above the picture
    # Right of the picture a column runs through the whole scale: viridis's top above its bottom.
    top, bottom = (253, 231, 37), (68, 1, 84)
    found = False
    for c in range(32 * 15, w):
        col = [tuple(p[:3]) for p in rgb[:, c]]
        if top in col and bottom in col and col.index(top) < col.index(bottom):
            found = True
            break
    assert found
