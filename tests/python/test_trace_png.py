"""grin trace --png-plane: a fan of rays in the y-z plane, seen in y-z, spreads over the picture;
seen in the default plane of a box longest along z and next along x it is one line."""
import json
import subprocess

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOImage import vtkPNGReader

SCENE = {"bounds": {"min": [-1, -0.9, 0], "max": [1, 0.9, 3]},
         "medium": {"type": "parabolic", "n0": 1.5, "g": 0.5, "axis": [0, 0, 1]},
         "integrator": {"type": "rk4", "step": 0.01},
         "seeds": [{"type": "fan", "origin": [0, 0, 0], "direction": [0, 0, 1], "normal": [1, 0, 0],
                    "half_angle_deg": 20, "count": 9}]}


def ray_rows(path):
    """The picture rows that hold a ray's colour (neither white, grey frame nor black text), in
    the left 80% of the image (the plot, not the colour bar)."""
    r = vtkPNGReader()
    r.SetFileName(str(path))
    r.Update()
    w, h, _ = r.GetOutput().GetDimensions()
    rgb = vtk_to_numpy(r.GetOutput().GetPointData().GetScalars()).reshape(h, w, -1)[::-1, : int(0.8 * w), :3]
    rgb = rgb.astype(int)
    coloured = (rgb.max(axis=2) - rgb.min(axis=2)) > 30
    return np.flatnonzero(coloured.any(axis=1)), h


def test_png_plane_shows_a_fan_in_its_own_plane(tmp_path, grin_exe):
    (tmp_path / "s.json").write_text(json.dumps(SCENE))
    for args, name in (([], "default.png"), (["--png-plane", "zy"], "zy.png")):
        res = subprocess.run([str(grin_exe), "trace", str(tmp_path / "s.json"), "-o", str(tmp_path / "o.vtp"),
                              "--png", str(tmp_path / name), "--overwrite", "-q", *args],
                             capture_output=True, text=True)
        assert res.returncode == 0, res.stderr
    rows, h = ray_rows(tmp_path / "default.png")
    assert rows.max() - rows.min() <= 3          # x up: the fan (x = 0) is one line
    rows, h = ray_rows(tmp_path / "zy.png")
    # y up, z across: the fan's outer rays (launched at +-20 degrees, bent back by the graded
    # index, about 0.55 from the axis at z = 3 in a box 1.8 high) lie far apart.
    assert rows.max() - rows.min() > 0.3 * h
