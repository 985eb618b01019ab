"""Objects whose faces coincide: crossing the coincident faces is one event, from the medium
before the first of them to the medium after the last (docs/scene-format.md, objects).

Two routes to one physics: the stepped fiber with every shell's end caps in the same two planes
(flush, as a user models it) and the shipped model, whose inner shells are 2 um shorter a level
so that no caps coincide, must give one receiver image within photon noise. Two mesh cylinders
of one length (sharing their cap planes) must pass a ray across both caps at once, to Snell's
closed form, and end every ray quickly."""
import copy
import json

import numpy as np
import pytest

import grin
from conftest import ROOT

SCENES = ROOT / "data" / "scenes"


def stepped(flush, ambient=None):
    d = json.loads((SCENES / "stepped_fiber_air.json").read_text())
    if flush:
        longest = max(o["shape"]["length"] for o in d["objects"] if o["shape"]["type"] == "cylinder")
        for o in d["objects"]:
            if o["shape"]["type"] == "cylinder":
                o["shape"]["length"] = longest
    if ambient is not None:
        d["media"]["air"]["n"] = ambient
    return d


def ring_profile(rec, edges):
    """Power [W] and its variance in rings about the receiver's centre."""
    c = rec.pixel_centers()
    rho = np.hypot(c[..., 0], c[..., 1])
    area = rec.spacing[0] * rec.spacing[1] * 1e-6  # mm^2 -> m^2
    k = np.digitize(rho, edges) - 1
    ok = (k >= 0) & (k < len(edges) - 1)
    p = np.bincount(k[ok], (rec.irradiance * area)[ok], len(edges) - 1)
    v = np.bincount(k[ok], ((rec.sigma * area) ** 2)[ok], len(edges) - 1)
    return p, v


def test_flush_stepped_fiber_gives_the_gap_models_image_within_photon_noise():
    # In a cladding of the outer shell's index less 0.0025 (n 1.45), so that the end faces
    # reflect alike in both models: the gap model's face is a stack of index steps of 0.005
    # (each reflecting ~1e-6), the flush one a single step. (In air they differ by physics:
    # 1 -> 1.4975 reflects 3.97% at normal incidence, 1 -> 1.4525 -> ... -> 1.4975 3.40%.)
    photons = 200000
    flush = grin.render(grin.Scene.from_json(stepped(True, 1.45), label="flush"), photons, seed=1, threads=2)
    gap = grin.render(grin.Scene.from_json(stepped(False, 1.45), label="gap"), photons, seed=2, threads=2)
    for r in (flush, gap):
        assert r.stats["surfaces_met_from_unexpected_side"] == 0
        assert abs(r.total["relative_imbalance"]) < 1e-12
        assert r.total["terminated"] == 0
    ra, rb = flush.receiver("receiver"), gap.receiver("receiver")
    var = ra.sigma ** 2 + rb.sigma ** 2
    m = var > 0
    chi2 = ((ra.irradiance - rb.irradiance)[m] ** 2 / var[m]).mean()
    assert 0.8 < chi2 < 1.2, chi2
    edges = np.arange(0, 1.5001, 0.05)
    pa, va = ring_profile(ra, edges)
    pb, vb = ring_profile(rb, edges)
    m = (va + vb) > 0
    chi2r = ((pa - pb)[m] ** 2 / (va + vb)[m]).mean()
    assert chi2r < 1.8, chi2r
    assert abs(ra.power - rb.power) < 4 * np.sqrt(va.sum() + vb.sum())


def test_flush_stepped_fiber_in_air_crosses_each_end_face_as_one_event():
    photons = 20000
    flush = grin.render(grin.Scene.from_json(stepped(True), label="flush"), photons, seed=1, threads=2)
    gap = grin.render(grin.Scene.from_json(stepped(False), label="gap"), photons, seed=1, threads=2)
    assert flush.stats["surfaces_met_from_unexpected_side"] == 0
    assert flush.total["terminated"] == 0
    # The gap model crosses ten caps at each end where the flush one crosses one.
    assert flush.stats["straight_segments"] < gap.stats["straight_segments"] - 15 * photons


MESH_PAIR = {
    "name": "two generated mesh cylinders of one length", "units": "mm",
    "bounds": {"min": [-1, -1, -1], "max": [1, 1, 1.5]},
    "media": {"air": {"type": "homogeneous", "n": 1.0}, "glass": {"type": "homogeneous", "n": 1.5},
              "high": {"type": "homogeneous", "n": 2.0}},
    "medium": "air",
    "objects": [
        {"name": "outer", "mesh": {"generate": "cylinder", "center": [0, 0, 0], "axis": [0, 0, 1],
                                   "radius": 0.6, "length": 1, "segments": 64},
         "inside": "glass", "outside": "air"},
        {"name": "inner", "mesh": {"generate": "cylinder", "center": [0, 0, 0], "axis": [0, 0, 1],
                                   "radius": 0.3, "length": 1, "segments": 64},
         "inside": "high", "outside": "glass"},
        {"name": "receiver", "shape": {"type": "plane", "point": [0, 0, 1.2], "normal": [0, 0, 1]},
         "surface": "receiver"}],
    "sources": [{"name": "led", "type": "led", "center": [0, 0, -0.8], "normal": [0, 0, 1],
                 "radius": 0.5, "power": 1.0}],
    "receivers": [{"object": "receiver", "u": [1, 0, 0], "size": [2, 2], "pixels": [32, 32]}],
    "seeds": [{"type": "grid", "center": [0, 0, -0.9], "direction": [0.1, 0.05, 1], "u": [1, 0, 0],
               "width": 1.0, "height": 1.0, "nx": 7, "ny": 7}],
    "integrator": {"type": "sharma", "step": 0.05},
}


def snell(d, n1, n2):
    """Refraction of unit d through a plane of normal z, from n1 into n2."""
    t = d[:2] * (n1 / n2)
    return np.array([t[0], t[1], np.sqrt(1 - t @ t)])


@pytest.mark.parametrize("kind", ["mesh", "shape"])
def test_a_ray_crosses_two_coincident_caps_at_once_into_the_inner_medium(kind):
    d = copy.deepcopy(MESH_PAIR)
    if kind == "shape":  # the same cylinders as analytic shapes: the same closed form
        for o in d["objects"][:2]:
            g = o.pop("mesh")
            o["shape"] = {"type": "cylinder", "center": g["center"], "axis": g["axis"],
                          "radius": g["radius"], "length": g["length"]}
    paths = grin.Scene.from_json(d, label=kind).trace(threads=1)
    u = np.array([0.1, 0.05, 1.0])
    u /= np.linalg.norm(u)
    checked = {1.5: 0, 2.0: 0}
    for k in range(len(paths)):
        ray = paths[k]
        assert ray.reason in (1, 9), (k, ray.reason)  # left the box or received: no max_steps
        p0 = ray.points[0]
        # Where the ray meets the bottom face z = -0.5 and where it would meet the top face in
        # the medium it entered: inside the inner polygon or clearly in the annulus, all the way.
        a = p0 + u * ((-0.5 - p0[2]) / u[2])
        for n, lo, hi in ((2.0, 0.0, 0.28), (1.5, 0.32, 0.58)):
            v = snell(u, 1.0, n)
            b = a + v * (1.0 / v[2])
            ra, rb = np.hypot(*a[:2]), np.hypot(*b[:2])
            if not (lo <= ra <= hi and lo <= rb <= hi):
                continue
            # Air -> n at the bottom caps, n -> air at the top caps: two refractions, each one
            # event, and inside only the index n.
            ev = paths.surface_event[paths.offsets[k]:paths.offsets[k + 1]]
            assert list(ev[ev != 0]) == [1, 1, 7], (k, list(ev[ev != 0]))
            inside = (ray.points[:, 2] > -0.5 + 1e-9) & (ray.points[:, 2] < 0.5 - 1e-9)
            assert np.all(ray.n[inside] == n)
            # Back in air along the incoming direction, displaced as Snell puts it.
            c = b + u * ((1.2 - b[2]) / u[2])
            assert np.abs(ray.points[-1] - c).max() < 1e-9, (k, ray.points[-1], c)
            assert np.abs(ray.direction[-1] - u).max() < 1e-12
            checked[n] += 1
    assert checked[2.0] >= 4 and checked[1.5] >= 4, checked


def test_two_mesh_cylinders_of_one_length_render_quickly_with_nothing_terminated():
    r = grin.render(grin.Scene.from_json(MESH_PAIR, label="mesh pair"), 20000, seed=3, threads=2)
    assert r.stats["surfaces_met_from_unexpected_side"] == 0
    assert r.total["terminated"] == 0
    assert abs(r.total["relative_imbalance"]) < 1e-12
    # A photon crosses the two caps, the side walls a few times and the receiver: far from the
    # million events of a ray flipping between the media.
    assert r.stats["straight_segments"] < 20 * 20000


def test_mesh_caps_closer_than_the_landing_tolerance_but_not_one_surface_end_every_ray():
    # The inner cylinder 2e-11 shorter: its caps lie 1e-11 inside the outer's (more than the
    # 1e-12 of the box diagonal that makes one surface, less than the tolerance of a landing).
    # Each object is met once at one point, so no ray goes back and forth between the caps.
    d = copy.deepcopy(MESH_PAIR)
    d["objects"][1]["mesh"]["length"] = 1 - 2e-11
    paths = grin.Scene.from_json(d, label="near").trace(threads=1)
    assert all(r.reason in (1, 9) for r in paths)
    assert paths.steps.max() < 20
