"""grin._native through the grin package: scenes, numpy round trips, the exact skew ray of the
parabolic fiber (docs/method.md section 3), errors as exceptions, the GIL, thread independence."""

import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

import grin

N0, G = 1.5, 0.5

FIBER = {
    "bounds": {"min": [-2, -2, 0], "max": [2, 2, 30]},
    "medium": {"type": "parabolic", "n0": N0, "g": G},
    "integrator": {"type": "sharma", "step": 0.01, "tolerance": 1e-11},
    "seeds": [{"type": "rays", "rays": [
        {"origin": [0.3, 0.0, 0.0], "direction": [0.0, 0.15, 1.0]},
        {"origin": [0.0, -0.2, 0.0], "direction": [0.1, 0.05, 1.0]}]}],
}

WATER = {
    "bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
    "medium": {"type": "homogeneous", "n": 1.33},
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [1, 0, 0]}]}],
}


def exact(r0, d0, t):
    """Parabolic fiber n^2 = n0^2 (1 - g^2 rho^2) along z, in the reduced parameter t."""
    n = N0 * math.sqrt(1 - G * G * (r0[0] ** 2 + r0[1] ** 2))
    T0 = np.asarray(d0, dtype=float) / np.linalg.norm(d0) * n
    W = N0 * G
    c, s = np.cos(W * t), np.sin(W * t)
    return np.stack([r0[0] * c + T0[0] / W * s, r0[1] * c + T0[1] / W * s, r0[2] + T0[2] * t],
                    axis=1)


@pytest.fixture(scope="module")
def fiber():
    return grin.Scene.from_json(json.dumps(FIBER))


def test_the_compiled_module_is_there_and_links_no_vtk():
    assert grin._native is not None, f"grin._native did not import: {grin._native_error}"
    # In a fresh interpreter: importing and using grin loads no VTK library and no VTK module.
    code = ("import sys, grin, json; s = grin.Scene.from_json(json.dumps(%r)); s.trace();"
            "maps = open('/proc/self/maps').read();"
            "assert 'libvtk' not in maps, 'a VTK library is mapped';"
            "assert not any(m.startswith('vtk') for m in sys.modules), 'vtk imported'") % WATER
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ.copy())


def test_scene_from_json_and_load_agree(tmp_path, fiber):
    path = tmp_path / "fiber.json"
    path.write_text(json.dumps(FIBER))
    loaded = grin.Scene.load(path)
    assert loaded.file == str(path)
    assert fiber.file == "<string>"
    assert fiber.medium_kind == "parabolic"
    np.testing.assert_array_equal(loaded.bounds, [[-2, -2, 0], [2, 2, 30]])
    o, d, w = loaded.seeds
    np.testing.assert_array_equal(o, [[0.3, 0, 0], [0, -0.2, 0]])
    np.testing.assert_array_equal(d, [[0, 0.15, 1], [0.1, 0.05, 1]])
    np.testing.assert_array_equal(w, [550.0, 550.0])
    assert loaded.settings["integrator"] == "sharma"
    assert loaded.settings["step"] == 0.01
    assert grin.Scene.from_json(FIBER).settings == fiber.settings  # a dict works too


def test_index_follows_the_profile(fiber):
    p = np.array([[0, 0, 5], [0.3, 0.4, 1], [3, 0, 0]])
    n = fiber.index(p)
    assert n[0] == pytest.approx(N0, abs=1e-15)
    assert n[1] == pytest.approx(N0 * math.sqrt(1 - G * G * 0.25), abs=1e-14)
    assert math.isnan(n[2])  # n^2 < 0 there: no valid index


@pytest.mark.parametrize("integrator", ["sharma", "adaptive"])
def test_points_lie_on_the_exact_skew_ray(fiber, integrator):
    paths = fiber.trace(integrator=integrator)
    assert len(paths) == 2
    o, d, _ = fiber.seeds
    for k in range(2):
        ray = paths[k]
        assert len(ray) > 100
        err = np.linalg.norm(ray.points - exact(o[k], d[k], ray.t), axis=1).max()
        assert err < 1e-8, f"ray {k}: worst distance from the exact ray {err}"
        rho2 = ray.points[:, 0] ** 2 + ray.points[:, 1] ** 2
        np.testing.assert_allclose(ray.n, N0 * np.sqrt(1 - G * G * rho2), rtol=0, atol=1e-13)
        assert ray.reason == 1  # left the box (through z = 30: the ray stays near the axis)
        assert ray.points[-1, 2] == pytest.approx(30, abs=1e-8)


def test_numpy_round_trip_in_a_homogeneous_medium():
    scene = grin.Scene.from_json(WATER)
    origins = np.array([[0, 0, 0], [0.5, 0.5, 0], [-0.9, 0, 0.2]])
    directions = np.array([[1, 0, 0], [0, 0, -2], [3, 4, 0]])
    paths = grin.trace(scene, origins, directions)
    assert len(paths) == 3
    assert paths.offsets.shape == (4,) and paths.offsets[0] == 0
    assert paths.offsets[-1] == len(paths.points) == len(paths.n) == len(paths.t)
    assert paths.points.shape == paths.direction.shape == (len(paths.points), 3)
    unit = directions / np.linalg.norm(directions, axis=1)[:, None]
    # the third leaves through y = 1 after a length of 1 / 0.8 = 1.25
    exits = np.array([[1, 0, 0], [0.5, 0.5, -1], [-0.9 + 1.25 * 0.6, 1.0, 0.2]])
    for k, ray in enumerate(paths):
        np.testing.assert_array_equal(ray.points[0], origins[k])
        np.testing.assert_allclose(ray.direction, np.broadcast_to(unit[k], ray.direction.shape),
                                   atol=1e-15)
        np.testing.assert_allclose(ray.points[-1], exits[k], atol=1e-9)
        length = np.linalg.norm(exits[k] - origins[k])
        assert ray.s[-1] == pytest.approx(length, abs=1e-9)
        assert ray.L[-1] == pytest.approx(1.33 * length, abs=1e-9)  # L = n s
        assert ray.t[-1] == pytest.approx(length / 1.33, abs=1e-9)  # dt = ds / n
        assert np.all(ray.n == 1.33)
        assert ray.reason == 1
    assert paths.reasons.dtype == np.int32 and list(paths.reasons) == [1, 1, 1]
    np.testing.assert_allclose(paths.end_points, exits, atol=1e-9)


def test_inputs_of_any_layout_and_type_are_converted():
    scene = grin.Scene.from_json(WATER)
    o = np.asfortranarray([[0, 0, 0], [0, 0, 0.5]])
    d = np.array([[1, 0, 0, 9], [0, 1, 0, 9]], dtype=np.float32)[:, :3]  # a strided view
    a = grin.trace(scene, o, d)
    b = grin.trace(scene, [[0, 0, 0], [0, 0, 0.5]], [(1, 0, 0), (0, 1, 0)])
    np.testing.assert_array_equal(a.points, b.points)
    np.testing.assert_allclose(a.end_points, [[1, 0, 0], [0, 1, 0.5]], atol=1e-12)
    c = grin.trace(scene, np.array([[0, 0, 0]], dtype=np.int32), np.array([[0, 0, -1]], dtype=np.int8))
    np.testing.assert_allclose(c.end_points, [[0, 0, -1]], atol=1e-12)


def test_wavelengths_scalar_array_and_default():
    scene = grin.Scene.from_json(WATER)
    o, d = np.zeros((2, 3)), np.eye(3)[:2]
    for w in (None, 633.0, [450.0, 650.0]):
        assert len(grin.trace(scene, o, d, w)) == 2
    with pytest.raises(ValueError, match="wavelengths"):
        grin.trace(scene, o, d, [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="wavelengths"):
        grin.trace(scene, o, d, -5.0)


def test_invalid_seeds_keep_one_point_each():
    scene = grin.Scene.from_json(WATER)
    paths = grin.trace(scene, [[5, 0, 0], [6, 0, 0]], [[1, 0, 0], [0, 1, 0]])
    assert list(paths.reasons) == [2, 2]  # outside the box
    assert list(np.diff(paths.offsets)) == [1, 1]
    # A zero direction is no ray at all: refused, naming the row (test_scene_memory.py).
    with pytest.raises(ValueError, match=r"directions\[1\] = \(0, 0, 0\)"):
        grin.trace(scene, [[5, 0, 0], [0, 0, 0]], [[1, 0, 0], [0, 0, 0]])


def test_settings_overrides_change_the_trace(fiber):
    o, d, _ = fiber.seeds
    base = grin.trace(fiber, o, d)
    capped = grin.trace(fiber, o, d, max_steps=10)
    assert list(capped.reasons) == [5, 5] and list(capped.steps) == [10, 10]
    short = grin.trace(fiber, o, d, max_propagation=1.0)
    assert list(short.reasons) == [4, 4]
    np.testing.assert_allclose(short.end_s, [1.0, 1.0], atol=1e-9)
    coarse = grin.trace(fiber, o, d, step=0.1)
    assert coarse.steps[0] < base.steps[0] / 5
    unrecorded = grin.trace(fiber, o, d, record=False)
    assert len(unrecorded.points) == 0
    np.testing.assert_allclose(unrecorded.end_points, base.end_points, atol=0)


def test_scene_errors_are_grin_errors_naming_the_field(tmp_path):
    assert issubclass(grin.GrinError, RuntimeError)
    bad = json.loads(json.dumps(FIBER))
    bad["medium"]["n0"] = -1.5
    with pytest.raises(grin.GrinError, match=r"^<string>: /medium/n0: must be a number > 0"):
        grin.Scene.from_json(json.dumps(bad))
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    with pytest.raises(grin.GrinError, match=r"bad\.json: /medium/n0: must be a number > 0"):
        grin.Scene.load(path)
    bad = json.loads(json.dumps(FIBER))
    bad["integrator"]["typo"] = 1
    with pytest.raises(grin.GrinError, match=r'/integrator: unknown field "typo"'):
        grin.Scene.from_json(bad)
    with pytest.raises(grin.GrinError, match="not valid JSON"):
        grin.Scene.from_json("{\"bounds\": ", label="broken.json")
    with pytest.raises(grin.GrinError, match="cannot open"):
        grin.Scene.load(tmp_path / "missing.json")


@pytest.mark.parametrize("origins, directions, message", [
    (np.zeros((3, 2)), np.zeros((3, 3)), r"origins must have shape \(N, 3\), got \(3, 2\)"),
    (np.zeros(3), np.zeros((1, 3)), r"origins must have shape \(N, 3\)"),
    (np.zeros((2, 3)), np.zeros((3, 3)), "directions must have as many rows as origins"),
    (np.zeros((2, 3)), np.zeros((2, 3, 1)), r"directions must have shape \(N, 3\)"),
    ([["a", "b", "c"]], np.zeros((1, 3)), "origins must be an array of numbers"),
])
def test_bad_arrays_raise_value_error(origins, directions, message):
    scene = grin.Scene.from_json(WATER)
    with pytest.raises(ValueError, match=message):
        grin.trace(scene, origins, directions)


def test_bad_settings_raise():
    scene = grin.Scene.from_json(WATER)
    o, d = np.zeros((1, 3)), np.eye(3)[:1]
    with pytest.raises(ValueError, match="unknown integrator"):
        grin.trace(scene, o, d, integrator="leapfrog")
    for kw in ({"step": 0.0}, {"tolerance": -1.0}, {"max_steps": 0}, {"threads": -1}):
        with pytest.raises(ValueError):
            grin.trace(scene, o, d, **kw)
    with pytest.raises(TypeError):
        grin.trace(scene, o, d, progress=42)
    with pytest.raises(TypeError):
        grin.trace("scene.json", o, d)


def many_rays(n):
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    origins = np.stack([0.4 * np.cos(a), 0.4 * np.sin(a), np.zeros(n)], axis=1)
    directions = np.stack([0.1 * np.sin(a), -0.05 * np.cos(a), np.ones(n)], axis=1)
    return origins, directions


def test_same_result_on_one_and_two_threads(fiber):
    o, d = many_rays(64)
    one = grin.trace(fiber, o, d, threads=1, integrator="adaptive", tolerance=1e-10)
    two = grin.trace(fiber, o, d, threads=2, integrator="adaptive", tolerance=1e-10)
    for f in grin.Paths._fields:
        np.testing.assert_array_equal(getattr(one, f), getattr(two, f), err_msg=f)


def test_progress_is_reported_and_its_errors_propagate(fiber):
    o, d = many_rays(200)
    seen = []
    grin.trace(fiber, o, d, threads=2, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (200, 200)
    assert all(t == 200 for _, t in seen)
    assert [k for k, _ in seen] == sorted(k for k, _ in seen)

    class Stop(Exception):
        pass

    def stop(done, total):
        raise Stop(f"{done}/{total}")

    with pytest.raises(Stop):
        grin.trace(fiber, o, d, threads=2, progress=stop)


def test_the_gil_is_released_while_rays_are_traced():
    # A long trace (no points recorded: little memory) on one thread, while a Python thread
    # spins. Had the trace kept the GIL, the spinner could not run in the middle of it.
    scene = grin.Scene.from_json({
        "bounds": {"min": [-2, -2, 0], "max": [2, 2, 1e9]},
        "medium": {"type": "parabolic", "n0": N0, "g": G},
        "integrator": {"type": "rk4", "step": 0.001, "max_steps": 100000},
        "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}]})
    rays = 8
    while True:
        o, d = many_rays(rays)
        t0 = time.perf_counter()
        grin.trace(scene, o, d, threads=1, record=False)
        if time.perf_counter() - t0 > 0.4 or rays > 4096:
            break
        rays *= 2
    o, d = many_rays(rays)
    stop = threading.Event()
    ticks = []

    def spin():
        while not stop.is_set():
            ticks.append(time.perf_counter())

    th = threading.Thread(target=spin)
    th.start()
    try:
        t0 = time.perf_counter()
        paths = grin.trace(scene, o, d, threads=1, record=False)
        t1 = time.perf_counter()
    finally:
        stop.set()
        th.join()
    assert list(paths.reasons) == [5] * rays
    span = t1 - t0
    assert span > 0.2
    middle = [t for t in ticks if t0 + 0.25 * span < t < t1 - 0.25 * span]
    assert len(middle) > 1000, f"{len(middle)} spins in the middle of a {span:.2f} s trace"


def test_no_rays_give_empty_paths():
    scene = grin.Scene.from_json(WATER)
    paths = grin.trace(scene, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    assert len(paths) == 0 and list(paths.offsets) == [0]
    assert paths.points.shape == (0, 3) and paths.reasons.shape == (0,)
