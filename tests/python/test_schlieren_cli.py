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
