"""`grin bench reconstruct [-o DIR] [--quick]`: ray-deflection tomography of phantoms made here,
from views that grin traces through them (docs/benchmarks.md, "Reconstruction").

Phantoms on the box [-1, 1]^3 (scene units):
  weak    a heated round jet: density 1.2 kg/m^3 less a Gaussian deficit of 0.3 kg/m^3 whose
          width grows along y (the jet's axis);
  strong  a glycerol-water jet in water with a sharp front: n rises from 1.333 by 0.1 inside a
          tilted cylinder, the front a tanh 0.15 wide (5 voxels of 64, 2.3 of 32): rays that
          graze it bend by up to 0.26 rad (5% by more than 0.23) and seem to come from up to 0.27
          (4 voxels of 32) beside their straight line at the field's far face, so straight lines
          misplace what they see;
  lens    a GRIN lens: n = 1.0 + 0.02 (1 - r^2 / R^2)^2 inside a sphere of radius R = 0.7.
The views are parallel beams (telecentric BOS cameras) of m x m rays around the y axis, spread
over 180 degrees, traced by grin.trace through the phantom sampled on a grid twice as fine as
the reconstruction's (tricubic, Sharma steps of a tenth of its voxel): the reconstruction never
sees the kernel or grid that made its data. Noise: a BOS camera whose pixel is the beam's pixel
and whose background is Z_B behind the field reads the displacement Z_B eps; Gaussian noise of
0.1 pixel on it is 0.1 pixel / Z_B on eps, Z_B set per phantom so that the largest
displacement is 3 pixels.
Each reconstruction runs in a process of its own, which reports its peak memory.
"""

import argparse
import json
import math
import multiprocessing as mp
import pathlib
import resource
import sys
import time

import numpy as np

K = 2.26e-4
BG_RHO = 1.2


def phantom(name, pts):
    """(values, quantity, background) at points (..., 3)."""
    x, y, z = pts[..., 0], pts[..., 1], pts[..., 2]
    if name == "weak":
        w = 0.25 + 0.1 * (y + 1)
        rho = BG_RHO - 0.3 * np.exp(-((x - 0.1) ** 2 + (z + 0.05) ** 2) / w ** 2) * np.exp(-(y / 0.8) ** 4)
        return rho, "density", BG_RHO
    if name == "strong":
        n_bg = 1.333
        # a cylinder along (0.3, 1, 0), radius 0.35, ending smoothly at |y| = 0.75
        a = np.array([0.3, 1.0, 0.0]) / math.hypot(0.3, 1.0)
        p = np.stack([x - 0.05, y, z + 0.1], axis=-1)
        along = p @ a
        r = np.linalg.norm(p - along[..., None] * a, axis=-1)
        front = 0.15
        inside = 0.5 * (1 - np.tanh((r - 0.35) / (0.5 * front))) * 0.5 * (1 - np.tanh((np.abs(along) - 0.75) / 0.1))
        return n_bg + 0.1 * inside, "n", n_bg
    if name == "lens":
        r2 = x ** 2 + y ** 2 + z ** 2
        R = 0.7
        return 1.0 + 0.02 * np.clip(1 - r2 / R ** 2, 0, None) ** 2, "n", 1.0
    raise ValueError(name)


def grid_values(name, n):
    from .tomography import Grid
    g = Grid.from_box([[-1.0] * 3, [1.0] * 3], 2.0 / (n - 1))
    v, q, bg = phantom(name, g.points())
    v = np.array(v)
    v[~g.interior()] = bg
    return g, v, q, bg


def render_views(name, n_rec, n_views, m, threads=0):
    """Views traced by grin through the phantom on a grid twice as fine as the reconstruction's."""
    import grin
    g, v, q, bg = grid_values(name, 2 * (n_rec - 1) + 1)
    n0 = float(grin.tomography._Quantity(q, K, 101325.0, grin.AIR_GAS_CONSTANT).n(np.float64(bg)))
    med = grin.Medium.from_array(v, origin=g.origin, spacing=g.spacing, quantity=q, K=K,
                                 interpolation="tricubic", background=n0, tolerance=0,
                                 edge="background")
    scene = grin.Scene.from_json({"bounds": {"min": [-2.0] * 3, "max": [2.0] * 3}, "medium": "field",
                                  "integrator": {"type": "sharma", "step": g.spacing / 5,
                                                 "max_steps": 10000000}},
                                 media={"field": med}, seeds_given=True)
    views = []
    for k in range(n_views):
        th = math.pi * (k + 0.5) / n_views
        d = np.array([math.sin(th), 0.0, math.cos(th)])
        u = np.array([math.cos(th), 0.0, -math.sin(th)])
        vv = np.cross(d, u)
        a = 2.0 * ((np.arange(m) + 0.5) / m - 0.5)
        X, Y = np.meshgrid(a, a)
        O = X.ravel()[:, None] * u + Y.ravel()[:, None] * vv - 1.9 * d
        D = np.tile(d, (len(O), 1))
        p = grin.trace(scene, O, D, record=False, threads=threads)
        ok = p.reasons == 1
        views.append({"origins": O[ok], "directions": D[ok], "exit_directions": p.end_direction[ok],
                      "name": f"{th * 180 / math.pi:.1f} deg"})
    return views, n0


def add_noise(views, pixel, pixels_noise, peak_pixels, seed):
    """Gaussian noise of `pixels_noise` BOS pixels on the deflections, the background placed so
    that the largest deflection reads `peak_pixels` pixels."""
    from .tomography import perpendicular_basis
    peak = max(float(np.max(np.linalg.norm(v["exit_directions"] - v["directions"], axis=1))) for v in views)
    zb = peak_pixels * pixel / peak
    sigma = pixels_noise * pixel / zb
    rng = np.random.default_rng(seed)
    out = []
    for v in views:
        e1, e2 = perpendicular_basis(v["directions"])
        n = rng.normal(0, sigma, (len(e1), 2))
        e = v["exit_directions"] + n[:, :1] * e1 + n[:, 1:] * e2
        out.append(dict(v, exit_directions=e / np.linalg.norm(e, axis=1)[:, None]))
    return out, {"background_distance": zb, "sigma_rad": sigma, "peak_deflection_rad": peak}


def _run(args):
    """In a process of its own: one reconstruction; its error, time and peak memory."""
    import grin
    name, n_rec, views, model, settings, threads = args
    g, truth, q, bg = grid_values(name, n_rec)
    t = time.perf_counter()
    try:
        med = grin.reconstruct(views, [[-1.0] * 3, [1.0] * 3], g.spacing, quantity=q, background=bg,
                               K=K, model=model, threads=threads, **settings)
    except Exception as e:  # reported in the table, not hidden
        return {"error": f"{type(e).__name__}: {e}"}
    secs = time.perf_counter() - t
    err = float(np.linalg.norm(med.values - truth) / np.linalg.norm(truth - bg))
    return {"rel_l2": err, "seconds": secs,
            "peak_memory_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "iterations": sum(lv["iterations"] for lv in med.levels),
            "evaluations": sum(lv["evaluations"] for lv in med.levels),
            "final_loss": med.history[-1]["loss"], "levels": med.levels}


def run_isolated(job):
    ctx = mp.get_context("spawn")
    with ctx.Pool(1) as pool:
        return pool.apply(_run, (job,))


# Regularisation per phantom and model (docs/inverse.md). Smooth fields: the smoothness R1, a
# trace of it against noise-free data and one that balances 0.1-pixel noise (chosen on the weak
# phantom at 32^3: 0.01, 0.03 and 0.1 gave 4.1%, 3.8% and 9.4%). The sharp-fronted strong jet:
# total variation, its weight chosen per model on its 32^3 grid from 8 views of 64 x 64 rays
# (straight: 1e-3, 2e-3, 3e-3, 1e-2 gave 8.5%, 8.3%, 8.6%, 9.8%; curved: 1e-3, 2e-3 gave 4.5%,
# 3.7%: 2e-3 is the best tried for both; the noisy weights are not tuned), and the curved model on the
# tricubic kernel, whose truth the data fit six times better than the trilinear one's (the curved
# misfit of the phantom's own grid values, 48 x 48 rays: 0.0007 against 0.0046; straight lines 0.023).
SMOOTH = {"noiseless": {"smoothness": 1e-5}, "noisy": {"smoothness": 3e-2}}
SETTINGS = {
    "weak": {"straight": SMOOTH, "curved": SMOOTH},
    "lens": {"straight": SMOOTH, "curved": SMOOTH},
    "strong": {"straight": {"noiseless": {"smoothness": 0.0, "total_variation": 2e-3},
                            "noisy": {"smoothness": 0.0, "total_variation": 1e-2}},
               "curved": {"noiseless": {"smoothness": 0.0, "total_variation": 2e-3,
                                        "interpolation": "tricubic"},
                          "noisy": {"smoothness": 0.0, "total_variation": 1e-2,
                                    "interpolation": "tricubic"}}},
}


def main(argv=None):
    p = argparse.ArgumentParser(prog="grin bench reconstruct")
    p.add_argument("-o", "--output", default="out/bench", help="output folder (reconstruct.json, PNG charts)")
    p.add_argument("--quick", action="store_true", help="a 16^3 grid from 4 views of 24 x 24 rays")
    p.add_argument("--grid", type=int, help="points per axis (default 64, quick 16)")
    p.add_argument("--views", type=int, help="views (default 8, quick 4)")
    p.add_argument("--rays", type=int, help="rays per view and axis (default 128, quick 24)")
    p.add_argument("--iterations", type=int, help="L-BFGS-B iterations per level (default 150, quick 60)")
    p.add_argument("--curved-iterations", type=int,
                   help="curved model: iterations after the straight model's (default 15, quick 10)")
    p.add_argument("--phantoms", default="weak,strong,lens")
    p.add_argument("--models", default="straight,curved")
    p.add_argument("--noise", default="0,0.1", help="BOS noise levels in pixels")
    p.add_argument("--views-sweep", default=None, help="view counts for the error-against-views chart "
                   "(default 2,4,8,16; quick 2,4; none to skip)")
    p.add_argument("--sweep-phantom", default="strong", help="the phantom of the views sweep")
    p.add_argument("--threads", type=int, default=0)
    a = p.parse_args(argv)
    n = a.grid or (16 if a.quick else 64)
    nv = a.views or (4 if a.quick else 8)
    m = a.rays or (24 if a.quick else 128)
    its = a.iterations or (60 if a.quick else 150)
    cits = a.curved_iterations or (10 if a.quick else 15)
    sweep = a.views_sweep or ("2,4" if a.quick else "2,4,8,16")
    sweep = [] if sweep == "none" else [int(s) for s in sweep.split(",")]
    out = pathlib.Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    import grin
    have_curved = hasattr(grin, "trace_gradient")
    models = [s for s in a.models.split(",") if s]
    results = {"grid": n, "views": nv, "rays_per_view": m * m, "iterations_per_level": its,
               "curved_iterations": cits,
               "rows": [], "sweep": []}
    print(f"grin bench reconstruct: {n}^3 grid, {nv} views of {m} x {m} rays, {its} iterations per level")
    print(f"{'phantom':8} {'model':9} {'noise px':>8} {'rel L2':>8} {'seconds':>8} {'peak MB':>8} {'iters':>6}")
    for name in [x for x in a.phantoms.split(",") if x]:
        t = time.perf_counter()
        views, n0 = render_views(name, n, nv, m, a.threads)
        t_render = time.perf_counter() - t
        for noise in (float(s) for s in a.noise.split(",")):
            vs, info = (views, {}) if noise == 0 else add_noise(views, 2.0 / m, noise, 3.0, seed=1)
            for model in models:
                if model == "curved" and not have_curved:
                    r = {"error": "grin.trace_gradient is not in this build"}
                else:
                    st = dict(SETTINGS[name][model]["noiseless" if noise == 0 else "noisy"], iterations=its)
                    if model == "curved":
                        st.update(iterations=cits, initial=("straight", its))
                    r = run_isolated((name, n, vs, model, st, a.threads))
                r.update(phantom=name, model=model, noise_pixels=noise, render_seconds=t_render, **info)
                results["rows"].append(r)
                if "error" in r:
                    print(f"{name:8} {model:9} {noise:8.2f}  {r['error']}")
                else:
                    print(f"{name:8} {model:9} {noise:8.2f} {r['rel_l2']:8.4f} {r['seconds']:8.1f} "
                          f"{r['peak_memory_mb']:8.0f} {r['iterations']:6d}")
                sys.stdout.flush()
    for k in sweep:
        name = a.sweep_phantom
        views, _ = render_views(name, n, k, m, a.threads)
        for model in models:
            if model == "curved" and not have_curved:
                continue
            st = dict(SETTINGS[name][model]["noiseless"], iterations=its)
            if model == "curved":
                st.update(iterations=cits, initial=("straight", its))
            r = run_isolated((name, n, views, model, st, a.threads))
            r.update(phantom=name, model=model, n_views=k)
            results["sweep"].append(r)
            print(f"sweep {name} {model:9} views {k:3d}: " +
                  (r["error"] if "error" in r else f"rel L2 {r['rel_l2']:.4f}, {r['seconds']:.1f} s"))
            sys.stdout.flush()
    (out / "reconstruct.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    print(f"wrote {out / 'reconstruct.json'}")
    if results["sweep"]:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(figsize=(6, 4), dpi=110)
        for model in models:
            rows = [r for r in results["sweep"] if r["model"] == model and "rel_l2" in r]
            if rows:
                ax.loglog([r["n_views"] for r in rows], [r["rel_l2"] for r in rows], "o-", label=f"{model} rays")
        ax.set_xlabel("number of views (parallel beams over 180 degrees)")
        ax.set_ylabel("relative L2 error of the field (dimensionless)")
        ax.set_title(f"{a.sweep_phantom} phantom, {n}^3 grid, {m} x {m} rays per view, no noise", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(out / "reconstruct_views.png")
        print(f"wrote {out / 'reconstruct_views.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
