"""grin trace end to end, checked from Python: the VTP read with the VTK that pip installed,
its points against the exact skew ray of the parabolic fiber (docs/method.md section 3)."""

import json
import math
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

N0, G = 1.5, 0.5


def exact(r0, d0, t):
    """Parabolic fiber n^2 = n0^2 (1 - g^2 rho^2) along z, in the reduced parameter t."""
    n = N0 * math.sqrt(1 - G * G * (r0[0] ** 2 + r0[1] ** 2))
    T0 = np.asarray(d0) / np.linalg.norm(d0) * n
    W = N0 * G
    c, s = np.cos(W * t), np.sin(W * t)
    x = r0[0] * c + T0[0] / W * s
    y = r0[1] * c + T0[1] / W * s
    z = r0[2] + T0[2] * t
    return np.stack([x, y, z], axis=1)


def write_scene(path, integrator="sharma"):
    scene = {
        "bounds": {"min": [-2, -2, 0], "max": [2, 2, 30]},
        "medium": {"type": "parabolic", "n0": N0, "g": G},
        "integrator": {"type": integrator, "step": 0.01, "tolerance": 1e-11},
        "seeds": [{"type": "rays", "rays": [
            {"origin": [0.3, 0.0, 0.0], "direction": [0.0, 0.15, 1.0]},
            {"origin": [0.0, -0.2, 0.0], "direction": [0.1, 0.05, 1.0]}]}],
    }
    path.write_text(json.dumps(scene))


def read(vtp):
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(vtp))
    reader.Update()
    return reader.GetOutput()


@pytest.mark.parametrize("integrator", ["sharma", "adaptive"])
def test_points_lie_on_the_exact_skew_ray(tmp_path, grin_exe, integrator):
    scene = tmp_path / "fiber.json"
    write_scene(scene, integrator)
    out = tmp_path / "paths.vtp"
    subprocess.run([grin_exe, "trace", scene, "-o", out, "-q"], check=True)
    pd = read(out)
    assert pd.GetNumberOfLines() == 2
    pts = vtk_to_numpy(pd.GetPoints().GetData())
    t = vtk_to_numpy(pd.GetPointData().GetArray("RayParameter"))
    n = vtk_to_numpy(pd.GetPointData().GetArray("RefractiveIndex"))
    ids = vtk_to_numpy(pd.GetCellData().GetArray("SeedIds"))
    assert list(ids) == [0, 1]
    lines = pd.GetLines()
    conn = vtk_to_numpy(lines.GetConnectivityArray())
    offs = vtk_to_numpy(lines.GetOffsetsArray())
    seeds = [((0.3, 0.0, 0.0), (0.0, 0.15, 1.0)), ((0.0, -0.2, 0.0), (0.1, 0.05, 1.0))]
    for k, (r0, d0) in enumerate(seeds):
        idx = conn[offs[k]:offs[k + 1]]
        err = np.linalg.norm(pts[idx] - exact(r0, d0, t[idx]), axis=1).max()
        assert err < 1e-8, f"ray {k}: worst distance from the exact ray {err}"
        rho2 = pts[idx, 0] ** 2 + pts[idx, 1] ** 2
        assert np.allclose(n[idx], N0 * np.sqrt(1 - G * G * rho2), rtol=0, atol=1e-13)
    assert np.isfinite(pts).all()


def test_existing_output_is_not_overwritten_without_asking(tmp_path, grin_exe):
    scene = tmp_path / "fiber.json"
    write_scene(scene)
    out = tmp_path / "paths.vtp"
    out.write_text("precious")
    r = subprocess.run([grin_exe, "trace", scene, "-o", out], capture_output=True, text=True)
    assert r.returncode != 0
    assert "exists; pass --overwrite" in r.stderr
    assert out.read_text() == "precious"


def test_malformed_scene_names_file_and_field(tmp_path, grin_exe):
    scene = tmp_path / "bad.json"
    scene.write_text(json.dumps({"bounds": {"min": [0, 0, 0], "max": [1, 1, 1]},
                                 "medium": {"type": "luneburg", "radius": "big"},
                                 "seeds": []}))
    out = tmp_path / "paths.vtp"
    r = subprocess.run([grin_exe, "trace", scene, "-o", out], capture_output=True, text=True)
    assert r.returncode != 0
    assert f"{scene}: /medium/radius: must be a number" in r.stderr
    assert not out.exists()
