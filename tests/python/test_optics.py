"""grin.optics against closed forms: a lens's paraxial focal length and back focus (the thick-lens
formula), a paraboloid mirror's perfect image (zero OPD, zero spot at f = R/2), a sphere
mirror's spherical aberration, the least-spread plane found in closed form against a scan, and a
Selfoc rod's chromatic index and period from per-coefficient laws."""
import json
import math

import numpy as np
import pytest

import grin
import grin.optics as go

N = 1.5168


def lens_scene(shape, surface="dielectric", zmin=-5.0, zmax=200.0):
    return grin.Scene.from_json(json.dumps({
        "bounds": {"min": [-45, -45, zmin], "max": [45, 45, zmax]},
        "media": {"air": {"type": "homogeneous", "n": 1}, "glass": {"type": "homogeneous", "n": N}},
        "medium": "air",
        "objects": [{"name": "lens", "shape": shape, "inside": "glass", "outside": "air", "surface": surface}],
        "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, zmin + 1], "direction": [0, 0, 1]}]}]}))


def parallel_rays(heights, z):
    h = np.asarray(heights, dtype=float)
    return np.stack([h, np.zeros_like(h), np.full_like(h, z)], axis=1), np.tile([0.0, 0.0, 1.0], (len(h), 1))


def test_lens_paraxial_focal_length_and_back_focus():
    # Biconvex R1 = 30, R2 = -50, t = 6: thick-lens power and back focal distance.
    R1, R2, t = 30.0, -50.0, 6.0
    P = (N - 1) * (1 / R1 - 1 / R2 + (N - 1) * t / (N * R1 * R2))
    bfd = (1 - (N - 1) * t / (N * R1)) / P
    sc = lens_scene({"type": "lens", "vertex": [0, 0, 0], "r1": R1, "r2": R2, "thickness": t, "diameter": 25})
    h = np.array([1e-4, -1e-4, 2e-4])
    o, d = parallel_rays(h, -4)
    p = grin.trace(sc, o, d, record=False)
    assert np.allclose(go.focal_lengths(p, h, [0, 0, 1]), 1 / P, rtol=1e-7, atol=0)
    assert np.allclose(go.axis_crossings(p, [0, 0, t], [0, 0, 1]), bfd, rtol=1e-7, atol=0)
    # Farther out the lens's spherical aberration shortens the focus.
    o, d = parallel_rays([8.0], -4)
    far = grin.trace(sc, o, d, record=False)
    assert go.axis_crossings(far, [0, 0, t], [0, 0, 1])[0] < bfd - 0.1


def test_paraboloid_mirror_perfect_image_and_sphere_aberration():
    # Concave mirror R = -100 (vertex z = 0, facing -z): the paraboloid images a parallel beam at
    # z = -50 perfectly; the sphere's rays at height h cross at -100 + 50 / cos(asin(h / 100)).
    h = np.linspace(-39, 39, 27)
    o, d = parallel_rays(h, -11)
    for k in (-1.0, 0.0):
        sc = lens_scene({"type": "lens", "vertex": [0, 0, 0], "r1": -100, "r2": None, "k1": k,
                         "thickness": 10, "diameter": 80}, surface="mirror", zmin=-12, zmax=20)
        p = grin.trace(sc, o, d, record=False)
        z = go.axis_crossings(p, [0, 0, 0], [0, 0, 1])
        keep = np.abs(h) > 0
        w = go.opd(p, [0, 0, -50], 30.0, reference=int(np.argmin(np.abs(h))))
        s, rms = go.best_focus(p, [0, 0, 0], [0, 0, 1])
        if k == -1.0:
            assert np.allclose(z[keep], -50, rtol=0, atol=1e-9)
            assert np.max(np.abs(w)) < 1e-9
            assert s == pytest.approx(-50, abs=1e-8) and rms < 1e-9
        else:
            expect = -100 + 50 / np.cos(np.arcsin(h[keep] / 100))
            assert np.allclose(z[keep], expect, rtol=0, atol=1e-9)
            # Against a sphere about the paraxial focus the marginal rays lag or lead.
            assert np.max(np.abs(w)) > 1e-3
            assert rms > 1e-3


def test_best_focus_is_the_least_spread_of_a_scan():
    sc = lens_scene({"type": "lens", "vertex": [0, 0, 0], "r1": 20, "r2": None, "thickness": 5, "diameter": 25})
    g = np.linspace(-10, 10, 21)
    X, Y = np.meshgrid(g, g)
    keep = X ** 2 + Y ** 2 <= 100
    o = np.stack([X[keep], Y[keep], np.full(keep.sum(), -4.0)], axis=1)
    p = grin.trace(sc, o, np.tile([0.0, 0, 1], (len(o), 1)), record=False)
    s, rms = go.best_focus(p, [0, 0, 0], [0, 0, 1])
    scan = np.linspace(s - 1, s + 1, 201)
    rmss = np.array([go.spot(p, [0, 0, z], [0, 0, 1]).rms for z in scan])
    assert scan[np.argmin(rmss)] == pytest.approx(s, abs=0.011)
    assert rmss.min() >= rms - 1e-12
    assert go.spot(p, [0, 0, s], [0, 0, 1]).rms == pytest.approx(rms, rel=1e-9)
    # The spot of a beam symmetric about the axis is centred on it.
    sp = go.spot(p, [0, 0, s], [0, 0, 1])
    assert np.allclose(sp.centroid[:2], 0, atol=1e-12)
    assert sp.max_radius >= sp.rms
    # A ray fan: transverse aberration odd in the pupil height, zero for the chief ray.
    h = np.linspace(-10, 10, 11)
    o, d = parallel_rays(h, -4)
    fan = grin.trace(sc, o, d, record=False)
    hh, ey = go.ray_fan(fan, h, [0, 0, s], [0, 0, 1], [1, 0, 0])
    assert np.allclose(ey, -ey[::-1], atol=1e-12) and ey[5] == 0


def test_spot_to_vtk():
    pytest.importorskip("vtkmodules")
    sc = lens_scene({"type": "lens", "vertex": [0, 0, 0], "r1": 20, "r2": None, "thickness": 5, "diameter": 25})
    o, d = parallel_rays([1.0, 2.0, 3.0], -4)
    sp = go.spot(grin.trace(sc, o, d, record=False), [0, 0, 40], [0, 0, 1])
    pd = sp.to_vtk()
    assert pd.GetNumberOfPoints() == 3 and pd.GetNumberOfVerts() == 3
    assert pd.GetPointData().GetArray("Radius").GetValue(2) == pytest.approx(math.hypot(*sp.uv[2]))


def test_chromatic_selfoc_rod():
    # n0 and g each with a Cauchy law: the index on the axis and the pitch 2 pi / g change with colour.
    sc = grin.Scene.from_json(json.dumps({
        "bounds": {"min": [-1, -1, 0], "max": [1, 1, 30]},
        "medium": {"type": "parabolic", "n0": 1.6, "g": 0.3,
                   "dispersion": {"n0": {"law": "cauchy", "B": 0.01}, "g": {"law": "cauchy", "B": 0.004}}},
        "integrator": {"type": "sharma", "step": 0.005, "max_steps": 1000000},
        "seeds": [{"type": "rays", "rays": [{"origin": [0.2, 0, 0], "direction": [0, 0, 1]}]}]}))
    ref = 0.5876 ** -2
    for nm in (450.0, 656.3):
        n0 = 1.6 + 0.01 * ((nm * 1e-3) ** -2 - ref)
        g = 0.3 + 0.004 * ((nm * 1e-3) ** -2 - ref)
        assert sc.index([[0, 0, 1]], wavelength=nm)[0] == pytest.approx(n0, rel=1e-14)
        p = grin.trace(sc, [[0.2, 0, 0]], [[0, 0, 1]], wavelengths=nm, record=False)
        # rho(z) = rho0 cos(W z), W = g / sqrt(1 - g^2 rho0^2), at the box's end z = 30.
        W = g / math.sqrt(1 - g * g * 0.04)
        assert p.end_points[0, 0] == pytest.approx(0.2 * math.cos(W * 30), abs=1e-9)


def test_trace_gradient_refuses_a_smooth_mesh():
    # Its interpolated normals have no adjoint: named, not differentiated as flat triangles.
    sc = grin.Scene.from_json(json.dumps({
        "bounds": {"min": [-1, -1, 0], "max": [1, 1, 10]},
        "medium": {"type": "parabolic", "n0": 1.5, "g": 0.3},
        "integrator": {"type": "sharma", "step": 0.01},
        "objects": [{"name": "bead", "surface": "mirror",
                     "mesh": {"generate": "sphere", "center": [0, 0, 5], "radius": 0.3, "smooth": True}}],
        "seeds": [{"type": "rays", "rays": [{"origin": [0.1, 0, 0], "direction": [0, 0, 1]}]}]}))
    with pytest.raises(grin.GrinError, match="bead.*smooth mesh"):
        grin.trace_gradient(sc, [[0.1, 0, 0]], [[0, 0, 1]], d_end_point=[[1.0, 0, 0]], medium="ambient")
