"""grin render with cameras, end to end: the camera's files exist, the VTI's radiance (read with
VTK) matches the analytic radiance of a diffuse plane under a point source,
L = rho I cos(theta) / (pi d^2) in W/(m^2 sr) whatever the scene's length unit, and bad camera
fields are named by file and pointer."""

import json
import math
import subprocess

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLImageDataReader


def write_scene(path, units="m", scale=1.0, camera=None):
    s = scale
    cam = camera or {"name": "top", "position": [0, 0, 2 * s], "look_at": [0, 0, 0], "fov_deg": 1,
                     "resolution": [3, 3], "samples": 1, "jitter": False}
    scene = {
        "units": units,
        "bounds": {"min": [-2 * s, -2 * s, -1 * s], "max": [2 * s, 2 * s, 3 * s]},
        "medium": {"type": "homogeneous", "n": 1},
        "objects": [{"name": "floor", "surface": "diffuse", "albedo": 0.5,
                     "shape": {"type": "plane", "point": [0, 0, 0], "normal": [0, 0, 1]}}],
        "sources": [{"type": "point", "position": [0, 0, 1 * s], "power": 4 * math.pi,
                     "distribution": {"type": "isotropic"}}],
        "cameras": [cam],
    }
    path.write_text(json.dumps(scene))


def radiance(vti):
    r = vtkXMLImageDataReader()
    r.SetFileName(str(vti))
    r.Update()
    return vtk_to_numpy(r.GetOutput().GetPointData().GetArray("Radiance"))


def test_camera_outputs_and_analytic_radiance(tmp_path, grin_exe):
    # I = 1 W/sr at 1 length unit over the plane: E = 1 / d^2 with d in metres.
    for units, metres in (("m", 1.0), ("mm", 1e-3)):
        scene = tmp_path / f"plane_{units}.json"
        write_scene(scene, units)
        out = tmp_path / units
        subprocess.run([grin_exe, "render", scene, "-o", out, "--photons", "20000", "-q"], check=True)
        for name in ("top.exr", "top.vti", "top.png", "top_parts.png", "summary.json"):
            assert (out / name).stat().st_size > 0, name
        L = radiance(out / "top.vti")
        expected = 0.5 / math.pi * 1.0 / metres**2  # rho E / pi straight below the source
        assert np.allclose(L, expected, rtol=1e-3), (units, L, expected)
        cam = json.loads((out / "summary.json").read_text())["cameras"][0]
        assert cam["name"] == "top" and cam["resolution"] == [3, 3]
        assert cam["shadow_lights"] == 1
        assert math.isclose(cam["mean_radiance_W_m2_sr"]["total"], L.mean(), rel_tol=1e-6)
        assert cam["mean_radiance_W_m2_sr"]["direct"] > 0.99 * cam["mean_radiance_W_m2_sr"]["total"]


def test_bad_camera_named(tmp_path, grin_exe):
    scene = tmp_path / "bad.json"
    write_scene(scene, camera={"position": [0, 0, 2], "look_at": [0, 0, 0], "fov_deg": 200})
    r = subprocess.run([grin_exe, "render", scene, "-o", tmp_path / "o"], capture_output=True, text=True)
    assert r.returncode != 0
    assert "bad.json: /cameras/0/fov_deg: must be in (0, 180)" in r.stderr
    assert not (tmp_path / "o").exists()
