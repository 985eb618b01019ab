"""grin.trace_gradient: d loss / d (the values of a grin.Medium.from_array block), in n, density
and temperature, against central differences of the end states it returns; the parabolic
fiber's parameters against the closed form; bits against the thread count; the example of
docs/inverse.md; clear errors."""
import numpy as np
import pytest

import grin

N, H = 9, 0.1
BOX = {"min": [0.05, 0.05, 0.05], "max": [0.75, 0.75, 0.75]}


def field(rng):
    k, j, i = np.meshgrid(*(np.arange(N),) * 3, indexing="ij")
    x, y, z = ((a - N / 2) / N for a in (i, j, k))
    return np.exp(-5 * (x * x + 2 * y * y + z * z)) + 0.1 * rng.uniform(-1, 1, (N, N, N))


def scene_for(medium):
    return grin.Scene.from_json({"bounds": BOX, "medium": "field",
                                 "integrator": {"type": "sharma", "step": 0.031}},
                                media={"field": medium}, seeds_given=True)


def rays(rng, count):
    o = np.column_stack([rng.uniform(0.25, 0.55, count), rng.uniform(0.25, 0.55, count),
                         np.full(count, 0.06)])
    d = np.column_stack([rng.uniform(-0.3, 0.3, count), rng.uniform(-0.3, 0.3, count), np.ones(count)])
    return o, d


def loss(g, wp, wd, wl):
    return float(np.sum(wp * g.end_points) + np.sum(wd * g.end_directions) + np.sum(wl * g.optical_paths))


def central_difference_errors(values, gradient, pick, eps, loss_at):
    """Per voxel of `pick` (flat indices): |central difference of loss_at(values) - gradient|,
    relative to the gradient there, floored at 1e-3 of the largest gradient."""
    scale = np.abs(gradient).max()
    errs = []
    for flat in pick:
        idx = np.unravel_index(flat, values.shape)
        up, down = values.copy(), values.copy()
        up[idx] += eps
        down[idx] -= eps
        fd = (loss_at(up) - loss_at(down)) / (2 * eps)
        errs.append(abs(fd - gradient[idx]) / max(abs(gradient[idx]), 1e-3 * scale))
    return errs


@pytest.mark.parametrize("quantity,interpolation", [("n", "tricubic"), ("n", "trilinear"),
                                                     ("density", "tricubic"), ("temperature", "trilinear")])
def test_gradient_equals_central_differences(quantity, interpolation):
    rng = np.random.default_rng(5)
    f = field(rng)
    K = 2.26e-4
    if quantity == "n":
        values, eps = 1.2 + 0.05 * f, 1e-6
    elif quantity == "density":  # kg/m^3, n - 1 about 3e-4, a strong field for air (K = 2.26e-4)
        values, eps = 1.2 + 400 * f, 1e-3
    else:  # kelvin: a hot plume
        values, eps = 300 + 600 * f, 1e-2

    def make(v):
        return scene_for(grin.Medium.from_array(v, spacing=H, quantity=quantity, K=K,
                                                interpolation=interpolation, tolerance=0))

    o, d = rays(rng, 12)
    wp, wd, wl = rng.uniform(-1, 1, (12, 3)), rng.uniform(-1, 1, (12, 3)), rng.uniform(-1, 1, 12)
    g = grin.trace_gradient(make(values), o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl)
    assert g.valid.all() and (g.reasons == 1).all()
    assert g.gradient.shape == values.shape
    reached = np.flatnonzero(g.gradient)
    pick = rng.choice(reached, 12, replace=False)
    errs = central_difference_errors(values, g.gradient, pick, eps,
                                     lambda v: loss(grin.trace_gradient(make(v), o, d), wp, wd, wl))
    assert np.median(errs) < 1e-5, errs


def test_threads_bitwise_and_forward_results():
    rng = np.random.default_rng(6)
    m = grin.Medium.from_array(1.2 + 0.05 * field(rng), spacing=H)
    sc = scene_for(m)
    o, d = rays(rng, 200)
    w = rng.uniform(-1, 1, (200, 3))
    a = grin.trace_gradient(sc, o, d, d_end_point=w, threads=1)
    b = grin.trace_gradient(sc, o, d, d_end_point=w, threads=2)
    assert np.array_equal(a.gradient, b.gradient) and np.array_equal(a.end_points, b.end_points)
    # The end states are grin.trace's, to the difference of its float kernel (docs/inverse.md).
    p = grin.trace(sc, o, d, record=False)
    assert np.abs(p.end_points - a.end_points).max() < 1e-6
    assert np.abs(p.end_L - a.optical_paths).max() < 1e-6
    assert np.allclose(np.linalg.norm(a.end_directions, axis=1), 1)


def test_progress_counts_the_rays_and_changes_nothing():
    """progress(done, total): counts that never fall, the last one every ray; the result bit for
    bit the same as without it; an exception it raises stops the run and comes out."""
    rng = np.random.default_rng(7)
    m = grin.Medium.from_array(1.2 + 0.05 * field(rng), spacing=H)
    sc = scene_for(m)
    o, d = rays(rng, 300)
    w = rng.uniform(-1, 1, (300, 3))
    seen = []
    a = grin.trace_gradient(sc, o, d, d_end_point=w, progress=lambda done, total: seen.append((done, total)))
    b = grin.trace_gradient(sc, o, d, d_end_point=w)
    assert np.array_equal(a.gradient, b.gradient) and np.array_equal(a.end_points, b.end_points)
    assert seen and seen[-1] == (300, 300)
    assert all(t == 300 for _, t in seen) and all(x <= y for (x, _), (y, _) in zip(seen, seen[1:]))

    class Stop(Exception):
        pass

    def stop(done, total):
        raise Stop(done)

    with pytest.raises(Stop):
        grin.trace_gradient(sc, o, d, d_end_point=w, progress=stop)
    with pytest.raises(TypeError, match="progress"):
        grin.trace_gradient(sc, o, d, d_end_point=w, progress=3)


def test_parabolic_fiber_parameters_closed_form():
    # Parallel to the axis at x0: x(Z) = x0 cos(g gamma Z), gamma = 1 / sqrt(1 - g^2 x0^2).
    n0, g, Z, x0 = 1.5, 0.3, 7.0, 0.5
    sc = grin.Scene.from_json({"bounds": {"min": [-3, -3, 0], "max": [3, 3, Z]},
                               "medium": {"type": "parabolic", "n0": n0, "g": g},
                               "integrator": {"type": "sharma", "step": 0.002}}, seeds_given=True)
    r = grin.trace_gradient(sc, [[x0, 0, 0]], [[0, 0, 1]], d_end_point=[[1, 0, 0]], medium="ambient")
    gam = 1 / np.sqrt(1 - g * g * x0 * x0)
    assert r.end_points[0, 0] == pytest.approx(x0 * np.cos(g * gam * Z), rel=1e-10)
    assert r.gradient["g"] == pytest.approx(-x0 * Z * gam ** 3 * np.sin(g * gam * Z), rel=1e-9)
    assert abs(r.gradient["n0"]) < 1e-9


def test_inverse_md_example_runs():
    # The example of docs/inverse.md, "Gradients", as it stands there: the misfit falls.
    import pathlib
    import re
    text = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "inverse.md").read_text()
    section = text[text.index("## Gradients"):]
    code = re.search(r"```python\n(.*?)```", section[section.index("A steepest-descent fit"):], re.S).group(1)
    env = {}
    exec(compile(code, "docs/inverse.md", "exec"), env)
    losses = env["losses"]
    assert losses[0] > 0 and all(b < a for a, b in zip(losses, losses[1:])), losses
    assert losses[-1] < 0.5 * losses[0]


def test_inverse_md_lens_design_runs():
    # The GRIN rod of docs/inverse.md: the spot is smallest where the rod is a quarter pitch long,
    # to the aberration of the parabolic profile (gamma) across the beam.
    import pathlib
    import re
    text = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "inverse.md").read_text()
    section = text[text.index("### Lens design"):]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    env = {}
    exec(compile(code, "docs/inverse.md", "exec"), env)
    g, Z, x0 = env["g1"], env["Z"], env["x0"]
    quarter = np.pi / (2 * Z)
    gamma = 1 / np.sqrt(1 - g * g * x0.max() ** 2)
    assert quarter / gamma <= g <= quarter


def test_polynomial_coefficients_equal_central_differences():
    base = {"n0": 1.6, "nr2": -0.08, "nr4": 0.004, "nr6": -1e-4, "nz1": 0.002, "nz2": -3e-4, "nz3": 1e-5}

    def rod(c):
        return grin.Scene.from_json({"bounds": {"min": [-1, -1, 0], "max": [1, 1, 4]},
                                     "medium": dict({"type": "polynomial"}, **c),
                                     "integrator": {"type": "sharma", "step": 0.01}}, seeds_given=True)

    rng = np.random.default_rng(9)
    o = np.column_stack([rng.uniform(-0.4, 0.4, 6), rng.uniform(-0.4, 0.4, 6), np.zeros(6)])
    d = np.column_stack([rng.uniform(-0.1, 0.1, 6), rng.uniform(-0.1, 0.1, 6), np.ones(6)])
    wp, wd, wl = rng.uniform(-1, 1, (6, 3)), rng.uniform(-1, 1, (6, 3)), rng.uniform(-1, 1, 6)
    g = grin.trace_gradient(rod(base), o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl,
                            medium="ambient")
    assert g.valid.all() and set(g.gradient) == set(base)
    # Steps that move n by about 1e-7 where the rays go (rho^2 < 0.3, z < 4).
    steps = {"n0": 1e-7, "nr2": 4e-7, "nr4": 2e-6, "nr6": 1e-5, "nz1": 3e-8, "nz2": 6e-9, "nz3": 1.5e-9}
    for name, value in base.items():
        eps = steps[name]
        up, down = dict(base), dict(base)
        up[name] = value + eps
        down[name] = value - eps
        fd = (loss(grin.trace_gradient(rod(up), o, d, medium="ambient"), wp, wd, wl) -
              loss(grin.trace_gradient(rod(down), o, d, medium="ambient"), wp, wd, wl)) / (2 * eps)
        assert g.gradient[name] == pytest.approx(fd, rel=1e-5, abs=1e-7 * abs(fd) + 1e-9), name


@pytest.mark.parametrize("quantity", ["n", "density", "temperature"])
def test_values_override_is_a_new_medium(quantity):
    # values= traces the medium with other values: bitwise what a Medium and Scene built from
    # them give (with the same background, n outside the block).
    rng = np.random.default_rng(10)
    f = field(rng)
    base = {"n": 1.2 + 0.05 * f, "density": 1.2 + 400 * f, "temperature": 300 + 600 * f}[quantity]
    other = base * (1 + 0.01 * rng.uniform(-1, 1, base.shape))

    def make(v):
        return scene_for(grin.Medium.from_array(v, spacing=H, quantity=quantity, tolerance=0,
                                                background=1.0002))

    o, d = rays(rng, 10)
    w = rng.uniform(-1, 1, (10, 3))
    a = grin.trace_gradient(make(base), o, d, d_end_direction=w, values=other)
    b = grin.trace_gradient(make(other), o, d, d_end_direction=w)
    assert np.array_equal(a.gradient, b.gradient) and np.array_equal(a.end_points, b.end_points)
    with pytest.raises(ValueError, match="values must have the shape"):
        grin.trace_gradient(make(base), o, d, values=other[:-1])


def test_errors_name_the_argument():
    rng = np.random.default_rng(7)
    sc = scene_for(grin.Medium.from_array(1.2 + 0.05 * field(rng), spacing=H))
    o, d = rays(rng, 3)
    with pytest.raises(ValueError, match=r"d_end_point must have shape \(3, 3\)"):
        grin.trace_gradient(sc, o, d, d_end_point=np.zeros((2, 3)))
    with pytest.raises(ValueError, match="either loss or the d_"):
        grin.trace_gradient(sc, o, d, d_end_point=np.zeros((3, 3)), loss=lambda r: (0, None, None, None))
    with pytest.raises(ValueError, match='no medium named "nope"'):
        grin.trace_gradient(sc, o, d, medium="nope")
    adaptive = grin.Scene.from_json({"bounds": BOX, "medium": "field",
                                     "integrator": {"type": "adaptive"}},
                                    media={"field": grin.Medium.from_array(np.ones((3, 3, 3)))},
                                    seeds_given=True)
    with pytest.raises(ValueError, match='integrator is "adaptive"'):
        grin.trace_gradient(adaptive, o, d)


@pytest.mark.parametrize("shape", [
    {"shape": {"type": "sphere", "center": [0.4, 0.4, 0.42], "radius": 0.16}},
    {"shape": {"type": "box", "center": [0.4, 0.4, 0.4], "size": [0.5, 0.5, 0.2]}},
    {"mesh": {"generate": "sphere", "center": [0.4, 0.4, 0.42], "radius": 0.16, "rings": 12,
              "segments": 16}},
    # Narrow in x: rays that enter through the bottom meet a side face beyond the critical angle
    # (53 degrees from glass 1.5 into the field's 1.2) and are totally reflected.
    {"shape": {"type": "box", "center": [0.4, 0.4, 0.4], "size": [0.16, 0.6, 0.5]}}],
    ids=["sphere", "box", "mesh", "tir"])
def test_gradient_through_refracting_surfaces(shape):
    # A glass object in the field: each ray refracts in and out (Snell's law with the field's n at
    # the crossing, the landing on the curved or flat face held), and the gradient still equals
    # central differences.
    rng = np.random.default_rng(8)
    values = 1.2 + 0.05 * field(rng)

    def make(v):
        m = grin.Medium.from_array(v, spacing=H, tolerance=0)
        return grin.Scene.from_json({"bounds": BOX, "medium": "field",
                                     "media": {"glass": {"type": "homogeneous", "n": 1.5}},
                                     "objects": [dict(shape, name="lens", inside="glass")],
                                     "integrator": {"type": "sharma", "step": 0.031}},
                                    media={"field": m}, seeds_given=True)

    o, d = rays(rng, 12)
    wp, wd, wl = rng.uniform(-1, 1, (12, 3)), rng.uniform(-1, 1, (12, 3)), rng.uniform(-1, 1, 12)
    g = grin.trace_gradient(make(values), o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl)
    assert g.valid.all() and (g.surface_events >= 2).sum() >= 6
    # The same paths as grin.trace (its float kernel and straight segments in the glass apart).
    p = grin.trace(make(values), o, d)
    assert np.abs(p.end_points - g.end_points).max() < 1e-5
    if shape.get("shape", {}).get("size", [0])[0] == 0.16:  # the TIR case: grin.trace's event 3 too
        assert 3 in p.surface_event and (g.surface_events == 3).any()
    # Voxels upstream of the object (k <= 2, z <= 0.2): their gradient flows back through both
    # crossings, the landings and the normal's turn with the landing point included.
    upstream = np.zeros(values.shape, bool)
    upstream[:3] = True
    reached = np.flatnonzero((g.gradient != 0) & upstream)
    pick = rng.choice(reached, 12, replace=False)
    errs = central_difference_errors(values, g.gradient, pick, 1e-6,
                                     lambda v: loss(grin.trace_gradient(make(v), o, d), wp, wd, wl))
    assert np.median(errs) < 1e-5, errs


@pytest.mark.parametrize("edge", ["linear", "clamp", "background"])
@pytest.mark.parametrize("interpolation", ["trilinear", "tricubic"])
def test_faces_match_trace_and_central_differences(edge, interpolation):
    # Rays within a voxel of the block's faces, in a box wider than the block: their stencils
    # read the layer that the medium's edge mode stores beyond the faces. trace_gradient reads
    # the same layer, so its end points are grin.trace's (to the float storage, as inside), and
    # its gradient on the face voxels equals central differences.
    rng = np.random.default_rng(9)
    values = 1.2 + 0.05 * field(rng)
    L = (N - 1) * H
    box = {"min": [-1.5 * H] * 3, "max": [L + 1.5 * H] * 3}

    def make(v):
        m = grin.Medium.from_array(v, spacing=H, interpolation=interpolation, edge=edge,
                                   background=1.2, tolerance=0)
        return grin.Scene.from_json({"bounds": box, "medium": "field",
                                     "integrator": {"type": "sharma", "step": 0.031}},
                                    media={"field": m}, seeds_given=True)

    count = 8
    across = np.array([-0.6, 0.3, N - 1.4, N - 0.3])[np.arange(count) % 4] * H
    along = rng.uniform(0.2, 0.6, count) * L
    o = np.column_stack([np.full(count, -1.4 * H), np.where(np.arange(count) < 4, across, along),
                         np.where(np.arange(count) < 4, along, across)])
    d = np.column_stack([np.ones(count), rng.uniform(-0.04, 0.04, count), rng.uniform(-0.04, 0.04, count)])
    wp, wd, wl = rng.uniform(-1, 1, (count, 3)), rng.uniform(-1, 1, (count, 3)), rng.uniform(-1, 1, count)
    sc = make(values)
    g = grin.trace_gradient(sc, o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl)
    p = grin.trace(sc, o, d, record=False)
    assert g.valid.all() and (g.reasons == 1).all()
    assert np.abs(p.end_points - g.end_points).max() < 1e-6 * H
    assert np.abs(p.end_L - g.optical_paths).max() < 1e-6 * H

    rim = np.zeros(values.shape, bool)
    for a in range(3):
        s = [slice(None)] * 3
        for side in (0, 1, N - 2, N - 1):
            s[a] = side
            rim[tuple(s)] = True
    reached = np.flatnonzero((g.gradient != 0) & rim)
    pick = rng.choice(reached, 10, replace=False)
    errs = central_difference_errors(values, g.gradient, pick, 1e-6,
                                     lambda v: loss(grin.trace_gradient(make(v), o, d), wp, wd, wl))
    assert np.median(errs) < 1e-5, errs


@pytest.mark.parametrize("with_opd", [False, True])
def test_misfit_in_one_pass_equals_its_derivatives_given(with_opd):
    # The misfit computed as each ray ends (one forward pass) against the same loss written out:
    # its value from a first trace, its derivatives handed back as d_* arrays (two passes).
    # Both differentiate the same discrete trace, so they agree to rounding; and the misfit's
    # gradient against central differences of its own value.
    rng = np.random.default_rng(9)
    values = 1.2 + 0.05 * field(rng)

    def make(v):
        return scene_for(grin.Medium.from_array(v, spacing=H, interpolation="tricubic", tolerance=0))

    o, d = rays(rng, 40)
    d = d / np.linalg.norm(d, axis=1)[:, None]
    a = np.stack([np.cross(d, [0.0, 1.0, 0.0]), np.cross(d, [1.0, 0.0, 0.0])], axis=1)
    a /= np.linalg.norm(a, axis=2)[:, :, None]
    meas = rng.normal(0, 0.05, (40, 2))
    w = rng.uniform(0.5, 1.5, 40)
    misfit = {"basis": a, "measured": meas, "weights": w}
    Z = np.full(40, 0.8)
    n0 = 1.2
    if with_opd:
        misfit.update(opd_weights=rng.uniform(0.5, 1.5, 40), opd_plane=Z, opd=rng.normal(0, 0.01, 40), n0=n0)

    def written_out(res):
        e = res.end_directions
        r = np.einsum("nkx,nx->nk", a, e) - meas
        val = np.sum(w[:, None] * r * r, axis=1)
        du = np.einsum("nk,nkx->nx", 2 * w[:, None] * r, a)
        dp = dl = None
        if with_opd:
            wl = misfit["opd_weights"]
            cos = np.einsum("nx,nx->n", d, e)
            rest = Z - np.einsum("nx,nx->n", d, res.end_points - o)
            rp = res.optical_paths + n0 * rest / cos - n0 * Z - misfit["opd"]
            val = val + wl * rp * rp
            gL = 2 * wl * rp
            dl = gL
            dp = (-gL * n0 / cos)[:, None] * d
            du = du + (-gL * n0 * rest / cos ** 2)[:, None] * d
        return val, dp, du, dl

    one = grin.trace_gradient(make(values), o, d, misfit=misfit)
    assert one.valid.all() and (one.reasons == 1).all()
    val, dp, du, dl = written_out(one)
    assert np.allclose(one.ray_loss, val, rtol=1e-13, atol=1e-16)
    assert one.loss == pytest.approx(float(np.sum(val)), rel=1e-13)
    two = grin.trace_gradient(make(values), o, d, d_end_point=dp, d_end_direction=du, d_optical_path=dl)
    scale = np.abs(two.gradient).max()
    assert scale > 0
    assert np.max(np.abs(one.gradient - two.gradient)) <= 1e-12 * scale
    # bits against the thread count
    assert np.array_equal(grin.trace_gradient(make(values), o, d, misfit=misfit, threads=1).gradient,
                          grin.trace_gradient(make(values), o, d, misfit=misfit, threads=2).gradient)
    errs = central_difference_errors(values, one.gradient,
                                     rng.choice(np.flatnonzero(one.gradient), 6, replace=False), 1e-6,
                                     lambda v: grin.trace_gradient(make(v), o, d, misfit=misfit).loss)
    assert np.median(errs) < 1e-5, errs


def test_misfit_errors_name_the_key():
    rng = np.random.default_rng(10)
    sc = scene_for(grin.Medium.from_array(1.2 + 0.05 * field(rng), spacing=H))
    o, d = rays(rng, 3)
    good = {"basis": np.zeros((3, 2, 3)), "measured": np.zeros((3, 2)), "weights": np.ones(3)}
    with pytest.raises(ValueError, match=r"misfit\['basis'\] must have shape \(3, 2, 3\)"):
        grin.trace_gradient(sc, o, d, misfit=dict(good, basis=np.zeros((3, 3))))
    with pytest.raises(ValueError, match='missing "weights"'):
        grin.trace_gradient(sc, o, d, misfit={k: v for k, v in good.items() if k != "weights"})
    with pytest.raises(ValueError, match=r'misfit\["measured"\] must have shape \(3, 2\)'):
        grin.trace_gradient(sc, o, d, misfit=dict(good, measured=np.zeros(3)))
    with pytest.raises(ValueError, match='missing "opd_plane"'):
        grin.trace_gradient(sc, o, d, misfit=dict(good, opd_weights=np.ones(3)))
    with pytest.raises(ValueError, match="misfit alone"):
        grin.trace_gradient(sc, o, d, misfit=good, d_end_direction=np.ones((3, 3)))
