"""The grid medium's SIMD kernels (two tricubic stencils in one pass of eight-lane AVX vectors;
four in sixteen-lane AVX-512 ones, for rays traced in lanes) against the portable one
(GRIN_SIMD=none) and against rays traced one at a time (GRIN_LANES=off), end to end: the same
photons onto the same receiver and the same traced rays, byte for byte. Each SIMD lane does the
portable kernel's operations in its order, so no bit may differ. The traced rays' points are
written in full, so one sum reassociated in the kernel changes the file (it does: tried); the
receiver bins photons into pixels, so there only an error beyond rounding shows, and the
photons' step count."""
import json
import os
import pathlib
import subprocess

import pytest


def cpu_has(flag):
    try:
        text = pathlib.Path("/proc/cpuinfo").read_text()
    except OSError:
        return False
    return any(line.startswith("flags") and f" {flag} " in line + " " for line in text.splitlines())


def cpu_has_avx():
    return cpu_has("avx")


def run(grin_exe, env_simd, *args, lanes=None):
    env = dict(os.environ)
    env.pop("GRIN_SIMD", None)
    env.pop("GRIN_LANES", None)
    if env_simd:
        env["GRIN_SIMD"] = env_simd
    if lanes:
        env["GRIN_LANES"] = lanes
    return subprocess.run([str(grin_exe), *map(str, args), "-q"], env=env, check=True,
                          capture_output=True, text=True)


@pytest.fixture(scope="module")
def grid_scenes(tmp_path_factory, grin_exe):
    d = tmp_path_factory.mktemp("simd")
    # The parabolic fiber (n0 1.5, g 0.5, clad 1.45) voxelized at 0.03: a tricubic grid whose
    # long Sharma steps (a fiftieth of a pitch, 8 voxels) land in a new cell at every stage.
    analytic = d / "fiber.json"
    analytic.write_text(json.dumps({
        "bounds": {"min": [-0.6, -0.6, 0.0], "max": [0.6, 0.6, 3.0]},
        "medium": {"type": "parabolic", "n0": 1.5, "g": 0.5},
        "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}],
    }))
    vdb = d / "fiber.vdb"
    run(grin_exe, None, "convert", analytic, "-o", vdb, "--voxel-size", "0.03", "--min-index", "1.45")
    medium = {"type": "vdb", "file": str(vdb), "interpolation": "tricubic"}
    common = {"units": "mm", "bounds": {"min": [-0.6, -0.6, 0.0], "max": [0.6, 0.6, 3.0]},
              "medium": medium, "integrator": {"type": "sharma", "step": 0.25}}
    render = d / "render.json"
    render.write_text(json.dumps({
        **common,
        "objects": [{"name": "receiver", "surface": "receiver",
                     "shape": {"type": "plane", "point": [0, 0, 2.9], "normal": [0, 0, 1]}}],
        "sources": [{"name": "led", "type": "led", "center": [0, 0, 0.05], "normal": [0, 0, 1],
                     "radius": 0.1, "power": 0.001,
                     "distribution": {"type": "cone", "half_angle_deg": 15}}],
        "receivers": [{"name": "receiver", "object": "receiver", "u": [1, 0, 0],
                       "size": [1.0, 1.0], "pixels": [32, 32]}],
    }))
    trace = d / "trace.json"
    trace.write_text(json.dumps({
        **common,
        "seeds": [{"type": "grid", "center": [0, 0, 0.05], "direction": [0.05, 0.02, 1], "u": [1, 0, 0],
                   "width": 0.6, "height": 0.6, "nx": 7, "ny": 7}],
    }))
    return d, render, trace


@pytest.mark.skipif(not cpu_has_avx(), reason="no AVX here: the portable kernel is the only one")
def test_avx_grid_kernel_gives_the_portable_kernels_photons_bit_for_bit(grid_scenes, grin_exe):
    d, render, _ = grid_scenes
    outs = {}
    for simd in ("none", None):
        out = d / f"render_{simd or 'avx'}"
        run(grin_exe, simd, "render", render, "-o", out, "--photons", "20000", "--threads", "2")
        outs[simd] = out
    a, b = outs["none"], outs[None]
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert sa["curved_steps"] == sb["curved_steps"] > 20000 * 5
    assert sa["receivers"][0]["hits"] == sb["receivers"][0]["hits"] > 1000
    for name in ("receiver.exr", "receiver.vti"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name


@pytest.mark.skipif(not cpu_has_avx(), reason="no AVX here: the portable kernel is the only one")
def test_avx_grid_kernel_traces_the_portable_kernels_rays_bit_for_bit(grid_scenes, grin_exe):
    d, _, trace = grid_scenes
    files = []
    for simd in ("none", None):
        out = d / f"trace_{simd or 'avx'}.vtp"
        run(grin_exe, simd, "trace", trace, "-o", out, "--no-png", "--compression", "none")
        files.append(out.read_bytes())
    assert len(files[0]) > 10000
    assert files[0] == files[1]


@pytest.mark.skipif(not cpu_has("avx512f"), reason="no AVX-512F here: rays are traced one at a time")
def test_rays_in_lanes_trace_the_one_at_a_time_rays_bit_for_bit(grid_scenes, grin_exe):
    # grin trace steps eight rays' runs together on the tricubic grid (four points a kernel
    # call); one ray at a time (GRIN_LANES=off) and the portable kernel must give the same file.
    d, _, trace = grid_scenes
    files = []
    for simd, lanes in (("none", None), (None, "off"), (None, None), ("avx512", "on")):
        out = d / f"trace_lanes_{simd}_{lanes}.vtp"
        run(grin_exe, simd, "trace", trace, "-o", out, "--no-png", "--compression", "none", "--threads", "2",
            lanes=lanes)
        files.append(out.read_bytes())
    assert len(files[0]) > 10000
    assert all(f == files[0] for f in files[1:])


@pytest.mark.parametrize("name,value", [("GRIN_SIMD", "off"), ("GRIN_SIMD", "AVX"), ("GRIN_LANES", "0")])
def test_unknown_simd_switch_values_are_clear_errors(grid_scenes, grin_exe, name, value):
    d, _, trace = grid_scenes
    out = d / f"trace_bad_{name}_{value}.vtp"
    env = dict(os.environ, **{name: value})
    r = subprocess.run([str(grin_exe), "trace", str(trace), "-o", str(out), "-q"], env=env,
                       capture_output=True, text=True)
    assert r.returncode == 2
    assert name in r.stderr and f'"{value}"' in r.stderr
    assert ("none" in r.stderr) if name == "GRIN_SIMD" else ("off" in r.stderr)
    assert not out.exists()

