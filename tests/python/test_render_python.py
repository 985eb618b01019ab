"""Photon runs through Python: grin.render (numpy receiver images, energy budget), the VTK layer
(grin.vtk.receiver_to_image_data, grin.vtk.Receiver), against the inverse-square law."""
import json

import numpy as np
import pytest

import grin

SCENE = {"units": "m", "bounds": {"min": [-3, -3, -3], "max": [3, 3, 3]},
         "medium": {"type": "homogeneous", "n": 1},
         "objects": [{"name": "plane", "surface": "receiver",
                      "shape": {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, 1]}}],
         "sources": [{"type": "point", "position": [0, 0, 0], "power": 2}],
         "receivers": [{"name": "screen", "object": "plane", "u": [1, 0, 0], "size": [2, 1],
                        "pixels": [12, 6]}],
         "seed": 5}


@pytest.fixture(scope="module")
def scene():
    return grin.Scene.from_json(SCENE)


def test_render_gives_irradiance_by_the_inverse_square_law(scene):
    r = grin.render(scene, 200000, threads=2)
    assert len(r.receivers) == 1
    rec = r.receiver("screen")
    assert rec.irradiance.shape == (6, 12) == rec.sigma.shape == rec.illuminance.shape
    assert rec.spacing == pytest.approx((2 / 12, 1 / 6))
    c = rec.pixel_centers()
    assert c[0, 0] == pytest.approx((-1 + 1 / 12, -0.5 + 1 / 12, 1.0))
    assert np.allclose(c[..., 2], 1.0)
    r2 = (c ** 2).sum(axis=2)
    exact = 2.0 / (4 * np.pi) / r2 ** 1.5  # I cos(theta) / r^2, I = P / 4 pi
    z = (rec.irradiance - exact) / rec.sigma
    assert (z ** 2).mean() < 1.6
    # The plane, clipped to the box (a 6 x 6 square at distance 1), takes the fraction
    # 4 atan(a^2 / (d sqrt(2 a^2 + d^2))) / (4 pi) of the 2 W (a = 3, d = 1); the budget closes
    t = r.total
    f = 4 * np.arctan(9 / np.sqrt(19)) / (4 * np.pi)
    assert t["emitted"] == pytest.approx(2.0)
    assert t["received"] == pytest.approx(2 * f, abs=2 * 4 * np.sqrt(f * (1 - f) / 200000))
    assert abs(t["relative_imbalance"]) < 1e-12
    assert rec.power == pytest.approx(t["received"])


def test_render_depends_on_the_seed_not_the_threads(scene):
    a = grin.render(scene, 20000, threads=1)
    b = grin.render(scene, 20000, threads=2)
    c = grin.render(scene, 20000, seed=6)
    assert a.seed == 5 and c.seed == 6
    assert np.array_equal(a.receivers[0].irradiance, b.receivers[0].irradiance)
    assert not np.array_equal(a.receivers[0].irradiance, c.receivers[0].irradiance)


def test_render_errors_and_progress(scene):
    seen = []
    grin.render(scene, 20000, progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1] == (20000, 20000)

    def stop(done, total):
        raise KeyboardInterrupt("stop")
    with pytest.raises(KeyboardInterrupt):
        grin.render(scene, 200000, progress=stop)
    with pytest.raises(ValueError):
        grin.render(scene, 0)
    no_light = dict({k: v for k, v in SCENE.items() if k != "sources"},
                    seeds=[{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}])
    with pytest.raises(grin.GrinError, match="source"):
        grin.render(grin.Scene.from_json(no_light), 100)


def test_receiver_as_vtk_image_data(tmp_path, scene):
    pytest.importorskip("vtkmodules")
    import grin.vtk
    rec = grin.render(scene, 20000).receivers[0]
    img = grin.vtk.receiver_to_image_data(rec)
    assert img.GetDimensions() == (12, 6, 1)
    for iy, ix in [(0, 0), (3, 7), (5, 11)]:
        pid = ix + 12 * iy
        assert img.GetPoint(pid) == pytest.approx(tuple(rec.pixel_centers()[iy, ix]))
        assert img.GetPointData().GetArray("Irradiance").GetTuple1(pid) == rec.irradiance[iy, ix]

    path = tmp_path / "scene.json"
    path.write_text(json.dumps(SCENE))
    alg = grin.vtk.Receiver()
    alg.SetFileName(path)
    alg.SetNumberOfPhotons(20000)
    alg.Update()
    out = alg.GetOutput()
    assert out.GetNumberOfPoints() == 72
    assert alg.LastResult.total["emitted"] == pytest.approx(2.0)
    got = np.array([out.GetPointData().GetArray("Irradiance").GetTuple1(i) for i in range(72)])
    assert np.array_equal(got, rec.irradiance.ravel())  # same seed, same photons
    alg.SetReceiverName("nowhere")
    alg.Update()
    assert isinstance(alg.LastError, KeyError)
