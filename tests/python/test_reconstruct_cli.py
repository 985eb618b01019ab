"""`grin reconstruct VIEWS.json -o DIR`: the field from views given as .npy files and as a
`grin schlieren` folder, its outputs (VTI, VDB, chart, reports), and bad input refused with the
file and field named and nothing left behind."""
import json
import math
import subprocess

import numpy as np
import pytest

import grin
from grin.tomography import Grid, StraightRayModel

K = 2.26e-4
BG = 1.2
BOX = [[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]
H = 2 / 11


def phantom():
    g = Grid.from_box(BOX, H)
    P = g.points()
    rho = BG - 0.3 * np.exp(-((P[..., 0] - 0.2) ** 2 + P[..., 1] ** 2 + P[..., 2] ** 2) / 0.4 ** 2)
    rho[~g.interior()] = BG
    return g, rho


def write_case(d, n_views=6, m=16):
    g, rho = phantom()
    views = []
    for k in range(n_views):
        th = math.pi * k / n_views
        dd = np.array([math.sin(th), 0, math.cos(th)])
        u = np.array([math.cos(th), 0, -math.sin(th)])
        a, b = np.meshgrid(np.linspace(-1.1, 1.1, m), np.linspace(-1.1, 1.1, m))
        o = a.reshape(-1, 1) * u + b.reshape(-1, 1) * np.cross(dd, u) - 1.9 * dd
        D = np.tile(dd, (len(o), 1))
        sm = StraightRayModel(g, o, D, 1 + K * BG)
        e = sm.deflection(K * (rho - BG))
        for name, arr in (("o", o), ("d", D), ("e", D + e[:, :1] * sm.e1 + e[:, 1:] * sm.e2)):
            np.save(d / f"v{k}_{name}.npy", arr)
        views.append({"name": f"v{k}", "origins": f"v{k}_o.npy", "directions": f"v{k}_d.npy",
                      "exit_directions": f"v{k}_e.npy"})
    np.save(d / "truth.npy", rho)
    spec = {"box": {"min": BOX[0], "max": BOX[1]}, "spacing": H, "quantity": "density",
            "background": BG, "model": "straight", "iterations": 40, "bounds": [0, None],
            "regularisation": {"smoothness": 1e-6}, "views": views, "truth": "truth.npy"}
    (d / "views.json").write_text(json.dumps(spec))
    return spec, rho


def run(exe, *args):
    return subprocess.run([str(exe), "reconstruct", *map(str, args)], capture_output=True, text=True)


def test_reconstruct_cli_writes_the_field_chart_and_reports(tmp_path, grin_exe):
    spec, rho = write_case(tmp_path)
    out = tmp_path / "out"
    r = run(grin_exe, tmp_path / "views.json", "-o", out)
    assert r.returncode == 0, r.stderr
    assert "iteration" in r.stderr  # progress on stderr
    for f in ("field.vti", "field.vdb", "convergence.png", "report.md", "report.json"):
        assert (out / f).stat().st_size > 0
    assert not list(out.glob(".~*"))
    rep = json.loads((out / "report.json").read_text())
    assert rep["model"] == "straight" and rep["rays"] == 6 * 256
    assert rep["relative_l2_error"] < 0.05
    # the .vdb holds n = 1 + K rho of the reconstruction at its points
    g = grin.read_vdb(out / "field.vdb")
    assert g.spacing == pytest.approx(H)
    vals = g.values
    k0 = [int(round((BOX[0][a] - g.origin[a]) / H)) for a in (2, 1, 0)]
    inner = vals[k0[0]:k0[0] + 12, k0[1]:k0[1] + 12, k0[2]:k0[2] + 12]
    assert inner.shape == rho.shape
    assert np.max(np.abs(inner - (1 + K * rho))) < 0.05 * K * 0.3
    # existing outputs are kept without --overwrite
    before = (out / "report.json").read_bytes()
    r = run(grin_exe, tmp_path / "views.json", "-o", out)
    assert r.returncode == 1 and "exists (give --overwrite" in r.stderr
    assert (out / "report.json").read_bytes() == before
    r = run(grin_exe, tmp_path / "views.json", "-o", out, "--overwrite", "-q", "--iterations", "2")
    assert r.returncode == 0 and r.stdout == "" and r.stderr == ""


@pytest.mark.parametrize("edit, message", [
    (lambda s: s.pop("spacing"), "views.json: /spacing: missing required field"),
    (lambda s: s.update(model="bent"), 'views.json: /model: must be "curved" or "straight"'),
    (lambda s: s["views"][1].update(exit_directions="v1_o_missing.npy"),
     "views.json: /views/1/exit_directions: "),
    (lambda s: s["views"][0].update(colour=1), "views.json: /views/0/colour: unknown field"),
    (lambda s: s.update(box={"min": [0, 0, 0], "max": [1, -1, 1]}), "views.json: /box: max must exceed min"),
    (lambda s: s.update(regularisation={"smoothness": -1}), "/regularisation/smoothness: must be >= 0"),
])
def test_reconstruct_cli_rejects_bad_input_naming_file_and_field(tmp_path, grin_exe, edit, message):
    spec, _ = write_case(tmp_path, n_views=2, m=4)
    edit(spec)
    (tmp_path / "views.json").write_text(json.dumps(spec))
    out = tmp_path / "out"
    r = run(grin_exe, tmp_path / "views.json", "-o", out)
    assert r.returncode == 1
    assert message in r.stderr, r.stderr
    assert not out.exists()


def test_reconstruct_cli_rejects_wrong_array_shapes_and_an_output_over_an_input(tmp_path, grin_exe):
    spec, _ = write_case(tmp_path, n_views=2, m=4)
    np.save(tmp_path / "v0_e.npy", np.zeros((5, 2)))
    r = run(grin_exe, tmp_path / "views.json", "-o", tmp_path / "out")
    assert r.returncode == 1
    assert "/views/0/exit_directions: " in r.stderr and "must have shape (N, 3), has (5, 2)" in r.stderr
    spec, _ = write_case(tmp_path, n_views=2, m=4)
    spec["views"][0]["origins"] = "report.json"
    (tmp_path / "report.json").write_text("{}")
    (tmp_path / "views.json").write_text(json.dumps(spec))
    r = run(grin_exe, tmp_path / "views.json", "-o", tmp_path)
    assert r.returncode == 1 and "cannot be read as .npy" in r.stderr
    assert (tmp_path / "report.json").read_text() == "{}"


def test_reconstruct_cli_reads_a_grin_schlieren_folder(tmp_path, grin_exe):
    # A weak Gaussian phase object seen by `grin schlieren`'s telecentric BOS: the view from its
    # folder (summary.json + flow.vti) has the beam's rays and, for the thin object read at the
    # mid-plane, the traced exit directions to 1% of the deflection.
    scene = {"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
             "medium": {"type": "gaussian", "n0": 1.0003, "amplitude": 1e-4, "sigma": 0.3,
                        "sigma_z": 0.05, "origin": [0, 0, 0]},
             "integrator": {"type": "sharma", "step": 0.005},
             "schlieren": {"beam": {"pixels": [16, 16], "center": [0, 0, -1], "size": [1.6, 1.6]},
                           "bos": {"distance": 40}}}
    (tmp_path / "s.json").write_text(json.dumps(scene))
    r = subprocess.run([str(grin_exe), "schlieren", str(tmp_path / "s.json"), "-o", str(tmp_path / "cam"), "-q"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    view = grin.bos_view_from_schlieren(tmp_path / "cam")
    assert len(view["origins"]) == 256
    sc = grin.Scene.load(tmp_path / "s.json")
    p = grin.trace(sc, view["origins"], view["directions"], record=False)
    defl = np.linalg.norm(p.end_direction - view["directions"], axis=1)
    assert np.max(defl) > 1e-6
    assert np.max(np.linalg.norm(view["exit_directions"] - p.end_direction, axis=1)) < 0.01 * np.max(defl)
