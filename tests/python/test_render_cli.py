"""grin render end to end: outputs exist and say what the run did (the VTI read with VTK, its
irradiance against the analytic E = I cos(theta) / r^2 of a point source in vacuum); bad input
names the file and field; nothing is overwritten without --overwrite."""

import json
import math
import subprocess

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLImageDataReader


def write_scene(path, power=2.0):
    scene = {
        "units": "m",
        "bounds": {"min": [-2, -2, -2], "max": [2, 2, 2]},
        "medium": {"type": "homogeneous", "n": 1},
        "objects": [{"name": "screen", "surface": "receiver",
                     "shape": {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, 1]}}],
        "sources": [{"type": "point", "position": [0, 0, 0], "power": power,
                     "distribution": {"type": "isotropic"}}],
        "receivers": [{"name": "screen", "object": "screen", "u": [1, 0, 0],
                       "size": [1, 1], "pixels": [4, 4]}],
    }
    path.write_text(json.dumps(scene))


def test_outputs_and_summary(tmp_path, grin_exe):
    scene = tmp_path / "point.json"
    write_scene(scene)
    out = tmp_path / "out"
    subprocess.run([grin_exe, "render", scene, "-o", out, "--photons", "200000", "-q"], check=True)
    for name in ("screen.exr", "screen.vti", "screen.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    s = json.loads((out / "summary.json").read_text())
    assert s["photons"] == 200000
    b = s["energy_budget_total"]
    assert abs(b["emitted_W"] - 2.0) < 1e-12
    assert abs(b["relative_imbalance"]) < 1e-12
    # The VTI: pixel centres from origin and spacing, irradiance against the inverse-square law.
    r = vtkXMLImageDataReader()
    r.SetFileName(str(out / "screen.vti"))
    r.Update()
    img = r.GetOutput()
    assert img.GetDimensions() == (4, 4, 1)
    assert np.allclose(img.GetOrigin(), (-0.375, -0.375, 1.0))
    assert np.allclose(img.GetSpacing()[:2], (0.25, 0.25))
    E = vtk_to_numpy(img.GetPointData().GetArray("Irradiance"))
    sigma = vtk_to_numpy(img.GetPointData().GetArray("PhotonNoise"))
    for k in range(16):
        x, y, _ = img.GetPoint(k)
        r2 = x * x + y * y + 1.0
        expected = 2.0 / (4 * math.pi) / r2 * (1.0 / math.sqrt(r2))  # I cos(theta) / r^2
        # Pixel-centre value: the pixel average differs by < 1% here; allow 5 sigma on top.
        assert abs(E[k] - expected) < 5 * sigma[k] + 0.01 * expected, (k, E[k], expected)


def test_no_overwrite_without_asking(tmp_path, grin_exe):
    scene = tmp_path / "point.json"
    write_scene(scene)
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").write_text("mine")
    r = subprocess.run([grin_exe, "render", scene, "-o", out, "--photons", "1000", "-q"],
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert "summary.json: exists; pass --overwrite" in r.stderr
    assert (out / "summary.json").read_text() == "mine"
    assert not (out / "screen.exr").exists()  # nothing written before the check
    subprocess.run([grin_exe, "render", scene, "-o", out, "--photons", "1000", "-q", "--overwrite"],
                   check=True)
    assert json.loads((out / "summary.json").read_text())["photons"] == 1000


def test_malformed_source_names_file_and_field(tmp_path, grin_exe):
    scene = tmp_path / "bad.json"
    write_scene(scene, power=-1)
    r = subprocess.run([grin_exe, "render", scene, "-o", tmp_path / "o"], capture_output=True, text=True)
    assert r.returncode != 0
    assert f"{scene}: /sources/0/power: must be a number > 0, got -1" in r.stderr
    assert not (tmp_path / "o").exists()


def test_scene_without_sources_is_refused(tmp_path, grin_exe):
    scene = tmp_path / "rays.json"
    scene.write_text(json.dumps({
        "bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]}, "medium": {"type": "homogeneous", "n": 1},
        "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]}))
    r = subprocess.run([grin_exe, "render", scene, "-o", tmp_path / "o"], capture_output=True, text=True)
    assert r.returncode != 0
    assert "/sources: the scene has no light sources" in r.stderr


def test_compare_reports_agreement_of_two_seeds(tmp_path, grin_exe):
    scene = tmp_path / "point.json"
    write_scene(scene)
    for seed in ("1", "2"):
        subprocess.run([grin_exe, "render", scene, "-o", tmp_path / seed, "--photons", "100000",
                        "--seed", seed, "-q"], check=True)
    js = tmp_path / "cmp.json"
    subprocess.run([grin_exe, "compare", tmp_path / "1" / "screen.exr", tmp_path / "2" / "screen.exr",
                    "--json", js, "--png", tmp_path / "cmp.png"], check=True, capture_output=True)
    c = json.loads(js.read_text())
    # Two independent runs of the same scene differ by photon noise only: chi2/dof near 1
    # (16 pixels: its standard deviation is sqrt(2/16) = 0.35).
    assert 0.1 < c["reduced_chi2"] < 2.5
    assert c["relative_L2"] < 2.5 * c["expected_noise_L2"]
    assert (tmp_path / "cmp.png").stat().st_size > 0
