"""Ray-deflection tomography (grin.reconstruct, grin.bos): the straight-ray model against the
closed form of a Gaussian phase object, its adjoint against its forward evaluation (dot-product
test), against curved rays in a weak field, a small phantom recovered from its own exit
directions, and the BOS helper's geometry against the thin-object closed form."""
import math

import numpy as np
import pytest

import grin
from grin.bos import bos_view
from grin.tomography import Grid, StraightRayModel, check_views, perpendicular_basis

K = 2.26e-4
BG = 1.2                  # kg/m^3, the air around the field
N0 = 1 + K * BG
BOX = np.array([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]])


def parallel_view(theta, m, width=1.8, back=1.8):
    """m x m parallel rays across the box, along (sin theta, 0, cos theta)."""
    d = np.array([math.sin(theta), 0.0, math.cos(theta)])
    u = np.array([math.cos(theta), 0.0, -math.sin(theta)])
    v = np.cross(d, u)
    a = np.linspace(-width / 2, width / 2, m)
    X, Y = np.meshgrid(a, a)
    O = X.ravel()[:, None] * u + Y.ravel()[:, None] * v - back * d
    return O, np.tile(d, (len(O), 1))


def blob(grid, amp, s=0.35, c=(0.2, 0.0, -0.1)):
    P = grid.points()
    r2 = sum((P[..., a] - c[a]) ** 2 for a in range(3))
    rho = BG - amp * np.exp(-r2 / s ** 2)
    rho[~grid.interior()] = BG
    return rho


def test_straight_model_deflection_of_a_gaussian_phase_object_matches_the_closed_form():
    # n = n0 + A exp(-(x^2 + y^2)/s^2) exp(-z^2/s_z^2): eps = -(2 A W / (n0 s^2)) (x, y) g,
    # W = sqrt(pi) s_z, dOPL = A W g (docs/flow-imaging.md). Rays through cell centres, where the
    # trilinear kernel's gradient is the central difference: second order in h.
    h = 2 / 32
    g = Grid.from_box(BOX, h)
    P = g.points()
    A, s, sz = 1e-4, 0.3, 0.3
    dn = A * np.exp(-(P[..., 0] ** 2 + P[..., 1] ** 2) / s ** 2 - P[..., 2] ** 2 / sz ** 2)
    x = -1 + h * (np.arange(2, 30) + 0.5)
    y0 = -1 + h * 19.5
    O = np.stack([x, np.full_like(x, y0), np.full_like(x, -1.5)], axis=1)
    D = np.tile([0.0, 0.0, 1.0], (len(x), 1))
    m = StraightRayModel(g, O, D, 1.0)
    e = m.deflection(dn)
    eps = e[:, :1] * m.e1 + e[:, 1:] * m.e2
    W = math.sqrt(math.pi) * sz
    gauss = np.exp(-(x ** 2 + y0 ** 2) / s ** 2)
    ex, ey = -(2 * A * W / s ** 2) * x * gauss, -(2 * A * W / s ** 2) * y0 * gauss
    assert np.max(np.abs(eps[:, 0] - ex)) < 0.01 * np.max(np.abs(ex))
    assert np.max(np.abs(eps[:, 1] - ey)) < 0.02 * np.max(np.abs(ey))
    assert np.max(np.abs(m.optical_path(dn) - A * W * gauss)) < 0.01 * A * W


def test_straight_model_matrix_is_the_adjoint_of_its_direct_evaluation():
    # <A x, y> = <x, A^T y>, with A x evaluated without the matrix (the trilinear gradient from
    # the 8 corner values at each sample point), on random fields and weights.
    g = Grid.from_box(BOX, 2 / 12)
    rng = np.random.default_rng(3)
    O = rng.uniform(-1.5, 1.5, (200, 3))
    D = rng.normal(size=(200, 3))
    m = StraightRayModel(g, O, D, N0)
    assert m.A.nnz > 0
    for _ in range(3):
        x = rng.normal(size=g.size)
        y = rng.normal(size=2 * len(O))
        lhs = float(np.dot(m.deflection_direct(x).ravel(), y))
        rhs = float(np.dot(x, m.A.T @ y))
        assert abs(lhs - rhs) <= 1e-12 * (abs(lhs) + np.linalg.norm(x) * np.linalg.norm(y))


def test_straight_model_is_the_same_for_any_thread_count():
    # The rows are held in a fixed number of blocks and A^T r sums them in block order, so the
    # products do not depend on how many threads compute them; a small chunk makes many blocks.
    g = Grid.from_box(BOX, 2 / 10)
    rng = np.random.default_rng(5)
    O = rng.uniform(-1.5, 1.5, (300, 3))
    D = rng.normal(size=(300, 3))
    x = rng.normal(size=g.size)
    r = rng.normal(size=(300, 2))
    p = rng.normal(size=300)
    runs = [StraightRayModel(g, O, D, N0, chunk=16, threads=t) for t in (1, 2, 3)]
    assert len(runs[0]._A) == StraightRayModel.BLOCKS
    for m in runs[1:]:
        assert np.array_equal(m.deflection(x), runs[0].deflection(x))
        assert np.array_equal(m.optical_path(x), runs[0].optical_path(x))
        assert np.array_equal(m.deflection_adjoint(r), runs[0].deflection_adjoint(r))
        assert np.array_equal(m.optical_path_adjoint(p), runs[0].optical_path_adjoint(p))
    # and the blocks' adjoint is the transpose of the whole matrix
    assert np.allclose(runs[1].deflection_adjoint(r), runs[0].A.T @ r.ravel(), rtol=0, atol=1e-12 * np.abs(r).sum())


def test_straight_and_curved_rays_agree_in_a_weak_field():
    # The same grid (trilinear, the straight model's kernel): the exact curved rays of grin.trace
    # and the straight-line integrals (exact on each voxel piece) differ by the ray's own bending,
    # of order A, and by the Sharma steps' error where grad n jumps at voxel faces (0.11% at a
    # step of h/16, 0.018% at h/64): at a density deficit of 0.01 kg/m^3 (dn ~ 2e-6), 0.3%.
    h = 2 / 16
    g = Grid.from_box(BOX, h)
    rho = blob(g, 0.01)
    O, D = parallel_view(0.4, 15)
    m = StraightRayModel(g, O, D, N0)
    e = m.deflection(K * (rho - BG))
    med = grin.Medium.from_array(rho, origin=BOX[0], spacing=h, quantity="density",
                                 interpolation="trilinear", background=N0, tolerance=0,
                                 edge="background")
    scene = grin.Scene.from_json({"bounds": {"min": [-2.2] * 3, "max": [2.2] * 3},
                                  "medium": "field",
                                  "integrator": {"type": "sharma", "step": h / 16}},
                                 media={"field": med}, seeds_given=True)
    p = grin.trace(scene, O, D, record=False)
    assert np.all(p.reasons == 1)
    c = np.stack([np.einsum("nx,nx->n", p.end_direction, m.e1),
                  np.einsum("nx,nx->n", p.end_direction, m.e2)], axis=1)
    assert np.max(np.abs(e)) > 1e-6
    assert np.linalg.norm(c - e) < 0.003 * np.linalg.norm(e)


def straight_views(grid, rho, n_views, m):
    views = []
    for k in range(n_views):
        O, D = parallel_view(math.pi * k / n_views, m, width=2.2)
        sm = StraightRayModel(grid, O, D, N0)
        e = sm.deflection(K * (rho - BG))
        views.append({"origins": O, "directions": D,
                      "exit_directions": D + e[:, :1] * sm.e1 + e[:, 1:] * sm.e2})
    return views


def test_reconstruct_straight_recovers_a_small_phantom():
    # 16^3 grid, 8 views of 24 x 24 rays made by the straight model itself: the field comes back
    # within 1.5% in 40 iterations (relative L2 of the deviation from the background; measured
    # 0.5%).
    h = 2 / 16
    g = Grid.from_box(BOX, h)
    rho = blob(g, 0.3)
    seen = []
    med = grin.reconstruct(straight_views(g, rho, 8, 24), BOX, h, quantity="density",
                           background=BG, model="straight", smoothness=1e-6, iterations=40,
                           bounds=(0, None), progress=seen.append)
    assert med.values.shape == g.shape and med.quantity == "density" and med.spacing == h
    err = np.linalg.norm(med.values - rho) / np.linalg.norm(rho - BG)
    assert err < 0.015, err
    assert seen and seen[-1]["loss"] < 1e-3 * seen[0]["loss"]
    assert [h_["level"] for h_ in med.history] == sorted(h_["level"] for h_ in med.history)
    # the result is a medium: rays can be traced through it
    assert med.index(np.array([[0.2, 0.0, -0.1]]))[0] < N0


def test_reconstruct_keeps_bounds():
    h = 2 / 10
    g = Grid.from_box(BOX, h)
    rho = blob(g, 0.3)
    med = grin.reconstruct(straight_views(g, rho, 4, 12), BOX, h, background=BG, model="straight",
                           iterations=30, bounds=(1.0, 1.3), schedule=[1])
    assert med.values.min() >= 1.0 - 1e-12 and med.values.max() <= 1.3 + 1e-12


def test_views_are_checked_with_the_view_and_field_named():
    O, D = parallel_view(0.0, 3)
    good = {"origins": O, "directions": D, "exit_directions": D}
    check_views([good])
    with pytest.raises(ValueError, match=r"views\[1\]: missing field 'exit_directions'"):
        check_views([good, {"origins": O, "directions": D}])
    with pytest.raises(ValueError, match=r"views\[0\].directions: 9 rows, origins has 8"):
        check_views([{"origins": O[:8], "directions": D, "exit_directions": D[:8]}])
    bad = D.copy()
    bad[4] = 0
    with pytest.raises(ValueError, match=r"views\[0\].exit_directions\[4\] is not a direction"):
        check_views([{"origins": O, "directions": D, "exit_directions": bad}])
    with pytest.raises(ValueError, match=r"views\[0\]: unknown field 'exit_direction'"):
        check_views([{"origins": O, "directions": D, "exit_direction": D}])
    with pytest.raises(ValueError, match="model must be"):
        grin.reconstruct([good], BOX, 0.5, model="bent")
    with pytest.raises(ValueError, match="must contain the background"):
        grin.reconstruct([good], BOX, 0.5, background=1.2, bounds=(1.3, None))
    # Box voxels are not reconstructed: said so, not a TypeError from float().
    with pytest.raises(ValueError, match=r"spacing: one number \(cubic voxels\).*\(0.5, 0.5, 1.0\)"):
        grin.reconstruct([good], BOX, (0.5, 0.5, 1.0))
    with pytest.raises(ValueError, match="spacing must be > 0"):
        grin.reconstruct([good], BOX, -1)


def test_perpendicular_basis_is_orthonormal():
    d = np.random.default_rng(1).normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1)[:, None]
    e1, e2 = perpendicular_basis(d)
    for a, b in ((e1, d), (e2, d), (e1, e2)):
        assert np.max(np.abs(np.einsum("nx,nx->n", a, b))) < 1e-14
    assert np.allclose(np.linalg.norm(e1, axis=1), 1) and np.allclose(np.linalg.norm(e2, axis=1), 1)


@pytest.mark.parametrize("camera", [math.inf, 7.0])
def test_bos_view_inverts_the_thin_object_geometry(camera):
    # A thin deflector at the mid-plane turns the ray of pixel q (from the pinhole P, or along d
    # for a telecentric camera) at X_m into the direction t; it lands on the background at
    # B = X_m + t Z_B / (t . d). The image shift in pixels, (B - B0) (Z_C - Z_E/2)/(Z_C + Z_B)
    # per pixel (docs/flow-imaging.md), handed to bos_view must give back t.
    c, d, u = np.array([0.1, -0.2, -1.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
    v = np.cross(d, u)
    nx, ny, w, h = 6, 4, 1.2, 0.8
    zE, zB = 2.0, 5.0
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    q = c + (w * ((ix + 0.5) / nx - 0.5))[..., None] * u + (h * ((iy + 0.5) / ny - 0.5))[..., None] * v
    if math.isinf(camera):
        d0 = np.broadcast_to(d, q.shape)
        Xm = q + 0.5 * zE * d
        scale = 1.0
    else:
        P = c + d * (0.5 * zE - camera)
        d0 = (q - P) / np.linalg.norm(q - P, axis=-1)[..., None]
        Xm = P + (q - P) * camera / (camera - 0.5 * zE)
        scale = (camera - 0.5 * zE) / (camera + zB)
    B0 = Xm + d0 * (zB / d0[..., 2:3])
    rng = np.random.default_rng(7)
    t = d0 + rng.normal(0, 1e-3, d0.shape)
    t /= np.linalg.norm(t, axis=-1)[..., None]
    B = Xm + t * (zB / t[..., 2:3])
    px = (B - B0) @ u * scale / (w / nx)
    py = (B - B0) @ v * scale / (h / ny)
    view = bos_view(px, py, center=c, direction=d, u=u, size=(w, h), exit_distance=zE,
                    background_distance=zB, camera_distance=camera)
    assert np.allclose(view["origins"], q.reshape(-1, 3), atol=1e-14)
    assert np.allclose(view["directions"], d0.reshape(-1, 3), atol=1e-14)
    assert np.max(np.abs(view["exit_directions"] - t.reshape(-1, 3))) < 1e-13
    # on the background plane in scene units: the same
    view2 = bos_view((B - B0) @ u, (B - B0) @ v, center=c, direction=d, u=u, size=(w, h),
                     exit_distance=zE, background_distance=zB, camera_distance=camera,
                     units="background")
    assert np.max(np.abs(view2["exit_directions"] - t.reshape(-1, 3))) < 1e-13


def test_bos_view_rejects_bad_geometry_and_drops_missing_pixels():
    z = np.zeros((2, 3))
    kw = dict(center=(0, 0, 0), direction=(0, 0, 1), u=(1, 0, 0), size=(1, 1), exit_distance=2)
    with pytest.raises(ValueError, match="background_distance"):
        bos_view(z, z, background_distance=0.5, **kw)
    with pytest.raises(ValueError, match="camera_distance"):
        bos_view(z, z, background_distance=3, camera_distance=0.9, **kw)
    with pytest.raises(ValueError, match="one shape"):
        bos_view(z, z[:1], background_distance=3, **kw)
    zz = z.copy()
    zz[1, 2] = np.nan
    assert len(bos_view(zz, z, background_distance=3, **kw)["origins"]) == 5


def test_curved_and_straight_losses_and_gradients_agree_in_a_weak_field():
    # The data term of both models at the same weak field and the same rays: the curved one
    # through grin.trace_gradient (two calls), the straight one through the matrix. In a weak
    # field the rays barely bend, so both the misfits and their gradients with respect to n
    # must agree to the models' quadrature difference (< 1%).
    from grin.tomography import _Quantity, _curved_data_term
    h = 2 / 12
    g = Grid.from_box(BOX, h)
    rho = blob(g, 0.01)
    O, D = parallel_view(0.7, 12)
    rng = np.random.default_rng(5)
    E = D + rng.normal(0, 1e-6, D.shape)           # "measured": undeflected plus a little noise
    e1, e2 = perpendicular_basis(D)
    meas = np.stack([np.einsum("nx,nx->n", E, e1), np.einsum("nx,nx->n", E, e2)], axis=1)
    W = np.ones(len(O))
    qty = _Quantity("density", K, 101325.0, 287.05)
    term = _curved_data_term(g, O, D, W, e1, e2, meas, 1.0, np.zeros(len(O), bool), None, 1.0, 1.0,
                             qty, "density", K, 101325.0, 287.05, BG, N0, "trilinear", h / 16,
                             None, 550.0, 0)
    f_c, g_c = term(rho)
    sm = StraightRayModel(g, O, D, N0)
    res = sm.deflection(K * (rho - BG)) - meas
    f_s = float(np.sum(res * res))
    g_s = (sm.A.T @ (2 * res.ravel())).reshape(g.shape)
    assert f_s > 0 and abs(f_c - f_s) < 0.01 * f_s
    inner = g.interior()
    assert np.linalg.norm((g_c - g_s)[inner]) < 0.01 * np.linalg.norm(g_s[inner])
