"""Scenes from what is in memory: an in-memory medium that is the ambient one gives the box when
the JSON has none; a scene traced with the rays given to grin.trace needs no "seeds" (asked for
only where they are traced); rays that have no start (NaN or infinite origins, zero or NaN
directions) are a ValueError naming the first bad row; Ctrl-C stops grin.trace promptly with
or without a progress callback, and grin.render."""
import json
import os
import resource
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import grin
from conftest import ROOT


def field(spacing=0.1, origin=(-0.4, -0.3, 0.2)):
    k, j, i = np.meshgrid(np.arange(7), np.arange(8), np.arange(9), indexing="ij")
    return grin.Medium.from_array(1.3 + 0.01 * k + 0.001 * i, origin=origin, spacing=spacing)


def test_the_ambient_in_memory_medium_gives_the_box():
    m = field(spacing=(0.1, 0.05, 0.2))
    sc = grin.Scene.from_json({"medium": "field"}, media={"field": m})
    assert np.array_equal(sc.bounds, m.bounds)
    assert np.allclose(sc.bounds, [[-0.4, -0.3, 0.2], [0.4, 0.05, 1.4]])
    # default_medium names it just as well; given bounds win; a medium that is not the ambient
    # one gives no box (the parser asks for "bounds").
    sc = grin.Scene.from_json({}, media={"field": m}, default_medium="field")
    assert np.array_equal(sc.bounds, m.bounds)
    box = {"min": [-1, -1, -1], "max": [1, 1, 2]}
    sc = grin.Scene.from_json({"bounds": box, "medium": "field"}, media={"field": m})
    assert np.array_equal(sc.bounds, [box["min"], box["max"]])
    with pytest.raises(grin.GrinError, match=r'/: missing required field "bounds"'):
        grin.Scene.from_json({"medium": {"type": "homogeneous", "n": 1.0}}, media={"field": m})
    # A ray along z (the gradient is mostly along it) ends on the field's own far face.
    p = grin.trace(grin.Scene.from_json(json.dumps({"medium": "field"}), media={"field": m}),
                   [[0.0, 0.0, 0.2]], [[0.0, 0.0, 1.0]])
    assert p.end_points[0, 2] == pytest.approx(1.4, abs=1e-9)


def test_explicit_rays_need_no_seeds(tmp_path, grin_exe):
    m = field()
    sc = grin.Scene.from_json({"medium": "field"}, media={"field": m})
    assert len(sc.seeds[0]) == 0
    p = grin.trace(sc, [[0.0, 0.0, 0.2]], [[0.0, 0.0, 1.0]])
    assert p.reasons[0] == 1
    # Only where the scene's own seeds are traced are they asked for, and the message says so.
    with pytest.raises(ValueError, match=r'the scene has no "seeds" to trace.*grin\.trace\(scene, origins'):
        sc.trace()
    # A file without seeds loads in Python too, and grin trace says what they are.
    scene = {"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
             "medium": {"type": "homogeneous", "n": 1.2}}
    (tmp_path / "s.json").write_text(json.dumps(scene))
    sc = grin.Scene.load(tmp_path / "s.json")
    assert grin.trace(sc, [[0, 0, 0]], [[1, 0, 0]]).end_points[0, 0] == pytest.approx(1)
    r = subprocess.run([str(grin_exe), "trace", str(tmp_path / "s.json"), "-o", str(tmp_path / "p.vtp")],
                       capture_output=True, text=True)
    assert r.returncode != 0
    assert 's.json: /: missing required field "seeds": the rays to trace' in r.stderr
    assert not (tmp_path / "p.vtp").exists()


BOX = {"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]}, "medium": {"type": "homogeneous", "n": 1.2}}


@pytest.mark.parametrize("origins,directions,words", [
    ([[0, 0, 0], [0, np.nan, 0]], [[0, 0, 1], [0, 0, 1]], r"origins\[1\] = \(0, nan, 0\): must be finite"),
    ([[0, 0, 0], [0, 0, np.inf]], [[0, 0, 1], [0, 0, 1]], r"origins\[1\] = \(0, 0, inf\): must be finite"),
    ([[0, 0, 0], [0, 0, 0], [0, 0, 0]], [[0, 0, 1], [0, 0, 1], [0, 0, 0]],
     r"directions\[2\] = \(0, 0, 0\): must be a finite vector of non-zero length"),
    ([[0, 0, 0]], [[np.nan, 0, 1]], r"directions\[0\] = \(nan, 0, 1\): must be a finite vector"),
    ([[0, 0, 0]], [[-np.inf, 0, 1]], r"directions\[0\] = \(-inf, 0, 1\)"),
])
def test_rays_without_a_start_are_named(origins, directions, words):
    sc = grin.Scene.from_json(BOX)
    with pytest.raises(ValueError, match=words):
        grin.trace(sc, origins, directions)
    m = field()
    g = grin.Scene.from_json({"medium": "field", "integrator": {"type": "sharma", "step": 0.05}},
                             media={"field": m})
    with pytest.raises(ValueError, match=words):
        grin.trace_gradient(g, origins, directions)
    # A tiny but non-zero direction is a direction.
    assert grin.trace(sc, [[0, 0, 0]], [[0, 0, 1e-300]]).reasons[0] == 1


INTERRUPTED = r"""
import sys, time, numpy as np, grin
scene = grin.Scene.load(sys.argv[1])
n = 400000
o = np.zeros((n, 3)); o[:, 0] = np.linspace(-0.3, 0.3, n); o[:, 2] = 0.0
d = np.tile([0.0, 0.05, 1.0], (n, 1))
progress = None if sys.argv[2] == "none" else (lambda done, total: None)
print("tracing", flush=True)
t0 = time.monotonic()
try:
    if sys.argv[2] == "render":
        grin.render(grin.Scene.load(sys.argv[3]), 10 ** 12, seed=1)
    elif sys.argv[2] in ("gradient", "schlieren"):
        # A GRIN block of 24^3 voxels crossed by fine Sharma steps: minutes of adjoint or beam.
        z, y, x = np.meshgrid(*(np.arange(24) * 0.1,) * 3, indexing="ij")
        m = grin.Medium.from_array(1.5 + 0.01 * x ** 2, spacing=0.1)
        beam = {"center": [1.15, 1.15, 0], "direction": [0, 0, 1], "u": [1, 0, 0],
                "size": [2, 2], "pixels": [2000, 2000]}
        field = grin.Scene.from_json({"medium": "field", "integrator": {"type": "sharma", "step": 1e-4},
                                      "schlieren": {"beam": beam}}, media={"field": m})
        if sys.argv[2] == "gradient":
            o = np.zeros((n, 3)); o[:, 0] = np.linspace(0.2, 2.1, n); o[:, 1] = 1.15
            grin.trace_gradient(field, o, np.tile([0.0, 0.0, 1.0], (n, 1)), d_end_point=np.ones((n, 3)))
        else:
            field.schlieren()
    else:
        grin.trace(scene, o, d, progress=progress, record=False, step=1e-3, integrator="rk4")
except KeyboardInterrupt:
    print(f"interrupted after {time.monotonic() - t0:.2f}", flush=True)
    sys.exit(7)
print(f"finished after {time.monotonic() - t0:.2f}", flush=True)
"""


def _cpu_seconds(pid):
    """User + system CPU time of a running process and all its threads, from /proc."""
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _children_cpu_seconds():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


@pytest.mark.parametrize("progress", ["none", "callback", "render", "gradient", "schlieren"])
def test_ctrl_c_stops_a_trace_promptly(tmp_path, progress):
    """SIGINT (Ctrl-C) a second into a trace of minutes (400 000 rays of 12 500 RK4 steps):
    KeyboardInterrupt within two seconds, with or without a progress callback; into a render of
    1e12 photons without one; and into trace_gradient of 400 000 rays and Scene.schlieren of
    2000 x 2000 rays, each ray 23 000 Sharma steps through a grid.

    "Within two seconds" is counted in the process's own CPU time from the signal to its exit,
    two seconds for each of its threads (the native code runs on every core), so that a host
    busy with other work, which stretches the wall clock, does not decide it; a wall-clock bound
    of ten times that still catches a hang."""
    scene = json.loads((ROOT / "data" / "scenes" / "fiber.json").read_text())
    (tmp_path / "fiber.json").write_text(json.dumps(scene))
    (tmp_path / "run.py").write_text(INTERRUPTED)
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    p = subprocess.Popen([sys.executable, str(tmp_path / "run.py"), str(tmp_path / "fiber.json"), progress,
                          str(ROOT / "data" / "scenes" / "fiber_led.json")],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        assert p.stdout.readline().strip() == "tracing"
        time.sleep(1.0)
        assert p.poll() is None, "the trace ended before the signal: make it longer"
        children0 = _children_cpu_seconds()
        cpu0 = _cpu_seconds(p.pid)
        sent = time.monotonic()
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=60)
        took = time.monotonic() - sent
        cpu = _children_cpu_seconds() - children0 - cpu0  # the child's CPU time after the signal
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode == 7, (out, err)
    cores = os.cpu_count() or 1
    assert cpu < 2.0 * cores, (cpu, took, out)
    assert took < 20.0 * cores, (cpu, took, out)


def test_field_ray_tracer_without_seeds_anywhere_says_so():
    """grin.vtk.FieldRayTracer traces the scene's own seeds when port 1 has none: a scene without
    them is an error naming both."""
    vtk = pytest.importorskip("vtkmodules.vtkCommonDataModel")
    from vtkmodules.util.numpy_support import numpy_to_vtk
    import importlib
    gvtk = importlib.import_module("grin.vtk")
    img = vtk.vtkImageData()
    img.SetDimensions(5, 5, 5)
    img.SetSpacing(0.1, 0.2, 0.1)
    arr = numpy_to_vtk(np.linspace(1.3, 1.4, 125), deep=True)
    arr.SetName("n")
    img.GetPointData().AddArray(arr)
    t = gvtk.FieldRayTracer()
    t.SetInputDataObject(0, img)
    t.SetInputArrayToProcess(0, 0, 0, vtk.vtkDataObject.FIELD_ASSOCIATION_POINTS, "n")
    t.SetSceneJSON({"integrator": {"type": "rk4", "step": 0.05}})
    t.Update()
    assert 'the scene has no "seeds" and input port 1 (SetSourceConnection) gives none' in str(t.LastError)
