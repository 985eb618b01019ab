"""The graded fiber as a real rod in air: its analytic cylinder and a fine mesh of it
are two routes to the same physics. Rays totally reflected at the side wall just before the end
face must cross that face; the receiver images of the two routes must agree within photon noise,
and no surface may be met from an unexpected side."""
import json

import numpy as np
import pytest

import grin
from conftest import ROOT

SCENES = ROOT / "data" / "scenes"


def load(name, **integrator):
    d = json.loads((SCENES / name).read_text())
    d["integrator"].update(integrator)
    return grin.Scene.from_json(d, label=name)


def test_the_issue_rays_cross_the_end_face_as_the_mesh_rod_does():
    # The two seeds of the issue are totally reflected 5e-3 and 1e-2 before the end face.
    shape = load("graded_fiber_air.json").trace(threads=1)
    mesh = load("graded_fiber_air_mesh.json").trace(threads=1)
    def events(paths, k):
        e = paths.surface_event[paths.offsets[k]:paths.offsets[k + 1]]
        return e[e != 0]

    for k in range(2):
        a, b = shape[k], mesh[k]
        # Both end on the receiver in air (n = 1 there), after the same events.
        assert a.reason == b.reason == 9
        assert a.n[-1] == b.n[-1] == 1.0
        ea, eb = events(shape, k), events(mesh, k)
        assert list(ea) == list(eb)
        assert 1 in ea and 3 in ea  # refracted (the end face) and totally reflected
        # The mesh's facet normals differ from the cylinder's by up to pi / 1024: each total
        # reflection may turn the ray by twice that, over at most 7.2 mm to the receiver.
        tirs = int((ea == 3).sum())
        assert np.abs(a.points[-1] - b.points[-1]).max() < tirs * 2 * np.pi / 1024 * 7.2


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


def test_analytic_and_mesh_rods_give_one_image_within_photon_noise():
    photons = 100000
    # Independent photons (two seeds), so that the difference is noise alone.
    a = grin.render(load("graded_fiber_air.json", step=0.05), photons, seed=1, threads=2)
    b = grin.render(load("graded_fiber_air_mesh.json", step=0.05), photons, seed=2, threads=2)
    for r in (a, b):
        assert r.stats["surfaces_met_from_unexpected_side"] == 0
        assert abs(r.total["relative_imbalance"]) < 1e-12
    ra, rb = a.receiver("receiver"), b.receiver("receiver")
    # Pixels: chi2 per degree of freedom of the difference near 1.
    var = ra.sigma ** 2 + rb.sigma ** 2
    m = var > 0
    chi2 = ((ra.irradiance - rb.irradiance)[m] ** 2 / var[m]).mean()
    assert 0.8 < chi2 < 1.2, chi2
    # Rings of 0.05 mm: the radial profile (where the cap fault showed as 12% in some rings).
    edges = np.arange(0, 1.5001, 0.05)
    pa, va = ring_profile(ra, edges)
    pb, vb = ring_profile(rb, edges)
    m = (va + vb) > 0
    chi2r = ((pa - pb)[m] ** 2 / (va + vb)[m]).mean()
    assert chi2r < 1.8, chi2r
    # And the total power within its noise.
    assert abs(ra.power - rb.power) < 4 * np.sqrt(va.sum() + vb.sum())
