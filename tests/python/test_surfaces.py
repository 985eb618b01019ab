"""Scenes with surfaces through Python: a glass slab's textbook shift, events marked per point."""

import math

import numpy as np

import grin

SLAB = {
    "bounds": {"min": [-20, -20, -5], "max": [20, 20, 5]},
    "media": {"air": {"type": "homogeneous", "n": 1.0}, "glass": {"type": "homogeneous", "n": 1.5}},
    "medium": "air",
    "objects": [{"name": "slab", "shape": {"type": "box", "center": [0, 0, 0], "size": [20, 20, 2]},
                 "inside": "glass", "outside": "air"}],
    "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -4], "direction": [0, 0, 1]}]}],
}


def test_slab_shift_and_events():
    scene = grin.Scene.from_json(SLAB)
    angles = np.array([0.1, 0.3, 0.5, 0.7])
    origins = np.tile([0.0, 0.0, -4.0], (len(angles), 1))
    dirs = np.stack([np.sin(angles), np.zeros_like(angles), np.cos(angles)], axis=1)
    paths = grin.trace(scene, origins, dirs)
    for k, a in enumerate(angles):
        ray = paths[k]
        ev = paths.surface_event[paths.offsets[k]:paths.offsets[k + 1]]
        assert list(ev[ev != 0]) == [1, 1]  # refracted in, refracted out
        b = math.asin(math.sin(a) / 1.5)
        d0 = dirs[k]
        q = paths.end_points[k] - origins[k]
        shift = np.linalg.norm(q - d0 * q.dot(d0))
        assert abs(shift - 2 * math.sin(a - b) / math.cos(b)) < 1e-12
        assert np.allclose(paths.end_direction[k], d0, atol=1e-14)
        assert ray.n.max() == 1.5
    pd = paths.to_vtk()
    arr = pd.GetPointData().GetArray("SurfaceEvent")
    assert arr is not None and arr.GetNumberOfTuples() == len(paths.points)
