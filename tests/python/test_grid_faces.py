"""The faces of a grid medium and the edge of its stored voxels (docs/vdb.md): inside the box of
the data, a grid gives the field the data describe, up to the faces. A fiber voxelized by
grin convert exits where the analytic fiber does; a block of a linear field deflects every ray
by the same angle, its top and bottom rows included; a weak phase object keeps the paraxial
closed form where its field falls below the pruning tolerance."""
import json
import subprocess
import warnings

import numpy as np
import pytest

import grin
from conftest import ROOT


def fiber_scene(medium=None):
    d = json.loads((ROOT / "data" / "scenes" / "fiber.json").read_text())
    if medium is not None:
        d["medium"] = medium
    return grin.Scene.from_json(d, label="fiber.json")


def test_converted_fiber_exits_where_the_analytic_fiber_does(tmp_path, grin_exe):
    vdb = tmp_path / "fiber.vdb"
    res = subprocess.run([str(grin_exe), "convert", str(ROOT / "data" / "scenes" / "fiber.json"), "-o",
                          str(vdb), "--voxel-size", "0.02", "--min-index", "1.45", "-q"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    exact = fiber_scene().trace(threads=1)
    grid = fiber_scene({"type": "vdb", "file": str(vdb), "interpolation": "tricubic"}).trace(threads=1)
    assert len(exact) == len(grid) == 24
    # Every ray leaves through the far face z = 12.5, where the stencil reads the converter's
    # margin: the grid's error there is its error inside (a few 1e-6 mm at h = 0.02).
    assert np.all(np.abs(grid.end_points[:, 2] - 12.5) < 1e-9)
    # 1.2e-5 mm measured (5.1e-4 when the stencil read the background beyond z = 12.5).
    err = np.abs(grid.end_points - exact.end_points).max()
    assert err < 2e-5, err
    # The arc lengths and directions at the exit agree as well.
    assert np.abs(grid.end_s - exact.end_s).max() < 2e-5
    assert np.abs(grid.end_direction - exact.end_direction).max() < 2e-5
    # The same grid stored 0.5 mm beyond the faces (--region): the faces are then far from any
    # stencil, and the exits are the same bit for bit: what is left is the grid's interior error.
    wide = tmp_path / "wide.vdb"
    res = subprocess.run([str(grin_exe), "convert", str(ROOT / "data" / "scenes" / "fiber.json"), "-o",
                          str(wide), "--voxel-size", "0.02", "--min-index", "1.45", "--region",
                          "-0.6", "-0.6", "-0.5", "0.6", "0.6", "13", "-q"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    far = fiber_scene({"type": "vdb", "file": str(wide), "interpolation": "tricubic"}).trace(threads=1)
    assert np.array_equal(far.end_points, grid.end_points)
    # The margin: n on the far face equals the analytic n (to float), not a blend with the
    # background 1.45 that lies beyond the stored voxels.
    g = grin.read_vdb(vdb)
    pts = np.array([[0.0, 0.0, 12.5], [0.1, 0.2, 12.49], [-0.2, 0.0, 0.0]])
    n_exact = fiber_scene().index(pts)
    n_grid = fiber_scene({"type": "vdb", "file": str(vdb), "interpolation": "tricubic"}).index(pts)
    assert np.abs(n_grid - n_exact).max() < 1e-5
    assert g.background == np.float32(1.45)


# A block of a linear field: n = N0 + GY * y over y in [-0.5, 0.5], x in [-0.5, 0.5], z in [0, 1].
N0, GY, H = 1.0003, 1e-4, 0.05


def linear_block(**kwargs):
    z, y, x = np.meshgrid(np.arange(0, 1 + 1e-9, H), np.arange(-0.5, 0.5 + 1e-9, H),
                          np.arange(-0.5, 0.5 + 1e-9, H), indexing="ij")
    n = N0 + GY * y
    m = grin.Medium.from_array(n, (-0.5, -0.5, 0.0), H, **kwargs)
    return m, grin.Scene.from_json({"medium": "field", "integrator": {"type": "sharma", "step": 0.01}},
                                   media={"field": m}, default_bounds=m.bounds, seeds_given=True)


def deflections(scene):
    """T_y gained by parallel rays along z at y from the bottom face to the top face."""
    ys = np.array([-0.5, -0.499, -0.49, -0.47, -0.3, 0.0, 0.3, 0.47, 0.49, 0.499, 0.4999])
    o = np.stack([np.zeros_like(ys), ys, np.zeros_like(ys)], axis=1)
    d = np.tile([0.0, 0.0, 1.0], (len(ys), 1))
    p = grin.trace(scene, o, d, threads=1)
    # dT/ds = grad n exactly (T = n dr/ds): a constant gradient gives T_y = GY * s.
    ty = p.end_direction[:, 1] * p.end_index
    return ys, ty, p.end_s


def test_linear_field_block_has_no_spurious_deflection_at_its_faces():
    _, scene = linear_block()
    ys, ty, s = deflections(scene)
    assert np.all(np.abs(ty - GY * s) < 1e-3 * GY * s), ty / (GY * s) - 1
    # n itself is the linear field up to the faces and one voxel beyond (the stored layer).
    pts = np.array([[0.1, y, z] for y in (-0.5, -0.49, 0.5, 0.499) for z in (0.0, 0.3, 1.0)])
    assert np.abs(scene.index(pts) - (N0 + GY * pts[:, 1])).max() < 1e-9


def test_background_edge_bends_the_field_inside_the_block():
    # The stencil reads the background (n at values[0, 0, 0] = N0 - GY / 2) past the faces:
    # rays near the top and bottom faces are deflected the wrong way, and every ray loses part
    # of its deflection in the last voxel before the faces z = 0 and z = 1, where n bends
    # toward the background too. Asked for, it is still there.
    _, scene = linear_block(edge="background")
    ys, ty, s = deflections(scene)
    near = np.abs(np.abs(ys) - 0.5) < H
    assert np.abs(ty - GY * s)[near].max() > 0.1 * GY
    assert np.all(np.abs(ty - GY * s) > 1e-3 * GY * s)


def test_clamp_edge_repeats_the_edge_value():
    m, scene = linear_block(edge="clamp")
    # One voxel beyond the top face the grid holds the edge value; on the face, the data.
    # (The grid stores n - 1.00025 in float: 1e-4 to 6e-12.)
    assert scene.index(np.array([[0.0, 0.5 + H, 0.5]]))[0] == pytest.approx(N0 + GY * 0.5, abs=1e-10)
    assert scene.index(np.array([[0.0, 0.5, 0.5]]))[0] == pytest.approx(N0 + GY * 0.5, abs=1e-10)
    with pytest.raises(ValueError, match="edge: unknown"):
        linear_block(edge="mirror")


# A weak Gaussian phase object of air: n = n0 + dn exp(-rho^2 / s^2) exp(-(z - zc)^2 / sz^2).
AIR_N0, S, SZ, ZC, HALF, VOX = 1.000293, 0.5, 0.4, 1.2, 1.6, 0.02


def phase_object(dn, **kwargs):
    K = grin.AIR_GLADSTONE_DALE
    ax = np.arange(-HALF, HALF + 1e-9, VOX)
    az = np.arange(0, 2 * ZC + 1e-9, VOX)
    z, y, x = np.meshgrid(az, ax, ax, indexing="ij")
    n = AIR_N0 + dn * np.exp(-(x * x + y * y) / S ** 2 - (z - ZC) ** 2 / SZ ** 2)
    rho = ((n - 1) / K).astype(np.float32)  # a flow solver's float32 density
    m = grin.Medium.from_array(rho, (-HALF, -HALF, 0.0), VOX, quantity="density", K=K, **kwargs)
    return m, rho


def paraxial_error(dn, m, pixels=81):
    scene = grin.Scene.from_json({
        "medium": "field", "integrator": {"step": 0.01},
        "schlieren": {"beam": {"pixels": [pixels, 3]}, "reference_index": AIR_N0},
    }, media={"field": m}, default_bounds=m.bounds)
    f = scene.schlieren()
    # The beam covers the box's cross-section; its middle row lies on y = 0.
    px = 2 * HALF / pixels
    x = -HALF + (np.arange(pixels) + 0.5) * px
    W = np.sqrt(np.pi) * SZ
    eps = -2 * dn * W / (AIR_N0 * S ** 2) * x * np.exp(-x * x / S ** 2)
    got = f["eps_x"][1]
    return np.max(np.abs(got - eps)) / np.max(np.abs(eps))


@pytest.mark.parametrize("dn", [1e-6, 1e-5, 1e-4])
def test_weak_phase_object_holds_the_paraxial_closed_form_at_the_defaults(dn):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the defaults prune without a warning
        m, _ = phase_object(dn)
    err = paraxial_error(dn, m)
    assert err < 0.01, err


def test_pruning_a_weak_field_coarsely_warns_and_costs_accuracy():
    # The relative tolerance switched off: the absolute 1e-7 is a tenth of this field.
    with pytest.warns(UserWarning, match="leaves a step of up to that size"):
        m, _ = phase_object(1e-6, relative_tolerance=np.inf)
    assert paraxial_error(1e-6, m) > 0.02
