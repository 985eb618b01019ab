"""`grin bench gradient [-o DIR] [--quick]`: figures of grin.trace_gradient (docs/benchmarks.md,
"Gradients"), written to DIR/gradient.json and DIR/gradient.png:

  1. the gradient against central finite differences: relative error, median over voxels drawn
     among those the rays reach, on a heated-jet phantom (tricubic and trilinear);
  2. the cost of the adjoint: the CPU time of trace_gradient with a loss (forward + reverse
     sweep) over that of the same call without one (its forward pass alone), and over grin.trace;
  3. peak memory at 100 and at 10 000 steps per ray (each in a fresh process: ru_maxrss).

Each figure is printed as it is measured.
"""
import argparse
import json
import pathlib
import resource
import subprocess
import sys
import time

import numpy as np

import grin


def jet(N, amplitude=2e-3):
    """n of a round heated jet along y through the middle of the block (lighter: lower n)."""
    k, j, i = np.meshgrid(*(np.arange(N),) * 3, indexing="ij")
    x, z = (i - (N - 1) / 2) / N, (k - (N - 1) / 2) / N
    y = j / N
    r2 = x * x + z * z
    return 1.0003 - amplitude * np.exp(-r2 / (0.02 + 0.03 * y))


def scene(N, h, values, interpolation, step):
    m = grin.Medium.from_array(values, spacing=h, interpolation=interpolation, tolerance=0)
    L = (N - 1) * h
    sc = grin.Scene.from_json({"bounds": {"min": [h, h, h], "max": [L - h] * 3}, "medium": "field",
                               "integrator": {"type": "sharma", "step": step}},
                              media={"field": m}, seeds_given=True)
    return sc, L


def beam(N, h, L, nx):
    """nx x nx parallel rays along +z over the middle 80% of the block."""
    u = np.linspace(0.1 * L, 0.9 * L, nx)
    X, Y = np.meshgrid(u, u)
    o = np.column_stack([X.ravel(), Y.ravel(), np.full(X.size, 1.01 * h)])
    d = np.tile([0.02, 0.01, 1.0], (X.size, 1))
    return o, d


def fd_error(interpolation, N, voxels, seed=3):
    rng = np.random.default_rng(seed)
    h = 1.0 / N
    values = jet(N)
    sc, L = scene(N, h, values, interpolation, 0.4 * h)
    o, d = beam(N, h, L, 16)
    wp, wd, wl = (rng.uniform(-1, 1, (len(o), 3)), rng.uniform(-1, 1, (len(o), 3)),
                  rng.uniform(-1, 1, len(o)))
    g = grin.trace_gradient(sc, o, d, d_end_point=wp, d_end_direction=wd, d_optical_path=wl)

    def loss(v):
        s, _ = scene(N, h, v, interpolation, 0.4 * h)
        r = grin.trace_gradient(s, o, d)
        return np.sum(wp * r.end_points) + np.sum(wd * r.end_directions) + np.sum(wl * r.optical_paths)

    reached = np.flatnonzero(g.gradient)
    pick = rng.choice(reached, min(voxels, len(reached)), replace=False)
    scale = np.abs(g.gradient).max()
    eps = 1e-7
    errs = []
    for flat in pick:
        idx = np.unravel_index(flat, values.shape)
        up, down = values.copy(), values.copy()
        up[idx] += eps
        down[idx] -= eps
        fd = (loss(up) - loss(down)) / (2 * eps)
        errs.append(abs(fd - g.gradient[idx]) / max(abs(g.gradient[idx]), 1e-3 * scale))
    errs = np.array(errs)
    return {"interpolation": interpolation, "N": N, "rays": len(o), "voxels": len(errs),
            "errors": sorted(float(e) for e in errs),
            "median_relative_error": float(np.median(errs)), "p90": float(np.quantile(errs, 0.9)),
            "max": float(errs.max())}


def cpu_time(fn):
    t0 = time.process_time()
    fn()
    return time.process_time() - t0


def cost(N, nx, interpolation, threads, repeats):
    """CPU seconds (process_time: on a shared machine, less sensitive to the other processes than
    wall time) of the three calls, interleaved `repeats` times; the least of each."""
    h = 1.0 / N
    sc, L = scene(N, h, jet(N), interpolation, 0.5 * h)
    o, d = beam(N, h, L, nx)
    w = np.random.default_rng(1).uniform(-1, 1, (len(o), 3))
    t = {"fwd": [], "full": [], "trace": []}
    for _ in range(repeats):
        t["fwd"].append(cpu_time(lambda: grin.trace_gradient(sc, o, d, threads=threads)))
        t["full"].append(cpu_time(lambda: grin.trace_gradient(sc, o, d, d_end_direction=w, threads=threads)))
        t["trace"].append(cpu_time(lambda: grin.trace(sc, o, d, record=False, threads=threads)))
    fwd, full, tr = min(t["fwd"]), min(t["full"]), min(t["trace"])
    steps = int(grin.trace_gradient(sc, o, d).steps.sum())
    return {"N": N, "rays": len(o), "interpolation": interpolation, "threads": threads,
            "steps": steps, "forward_s": fwd, "forward_and_adjoint_s": full, "grin_trace_s": tr,
            "adjoint_over_forward": (full - fwd) / fwd, "total_over_forward": full / fwd,
            "total_over_grin_trace": full / tr, "repeats": repeats}


def memory_child(steps_per_ray):
    """Runs in a fresh process: peak RSS (MB) after setup and after trace_gradient."""
    N = 32
    h = 1.0 / N
    L = (N - 1) * h
    step = (L - 2 * h) / steps_per_ray
    sc, L = scene(N, h, jet(N), "tricubic", step)
    o, d = beam(N, h, L, 32)
    d = np.tile([0.0, 0.0, 1.0], (len(o), 1))
    w = np.ones((len(o), 3))
    grin.trace_gradient(sc, o[:2], d[:2], d_end_point=w[:2], threads=2)  # the arena, once
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    r = grin.trace_gradient(sc, o, d, d_end_point=w, threads=2)
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"steps_per_ray": int(np.median(r.steps)), "rays": len(o),
                      "peak_rss_before_mb": before, "peak_rss_after_mb": after,
                      "recomputed_steps": r.recomputed_steps, "peak_states": r.peak_states,
                      "state_bytes": r.state_bytes}))


def chart(out, path):
    """Left: each sampled voxel's relative error against finite differences; right: the CPU time
    of the adjoint over its forward pass, and the peak memory at 100 and 10 000 steps per ray."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(10, 4), dpi=110)
    for r in out["finite_differences"]:
        e = np.maximum(np.array(r["errors"]), 1e-16)
        a1.semilogy(np.arange(1, len(e) + 1), e, "o", ms=3,
                    label=f"{r['interpolation']} {r['N']}^3 (median {r['median_relative_error']:.1e})")
    a1.axhline(1e-5, color="k", ls="--", lw=0.8, label="target 1e-5")
    a1.set_xlabel("sampled voxel (sorted by error)")
    a1.set_ylabel("|gradient - finite difference| / |gradient| (dimensionless)")
    a1.set_title("trace_gradient against central differences", fontsize=10)
    a1.legend(fontsize=8)
    a1.grid(True, which="both", alpha=0.3)
    labels = [f"{r['interpolation']}\n{r['N']}^3" for r in out["cost"]]
    a2.bar(np.arange(len(labels)), [r["adjoint_over_forward"] for r in out["cost"]], color="C0")
    a2.axhline(2.0, color="k", ls="--", lw=0.8, label="target 2")
    a2.legend(fontsize=8, loc="upper right")
    a2.set_xticks(np.arange(len(labels)), labels)
    a2.set_ylabel("adjoint CPU time / forward CPU time (ratio)")
    a2.set_title("cost of the reverse sweep; memory per ray", fontsize=10)
    mem = out["memory"]
    if mem:
        txt = "\n".join(f"{m['steps_per_ray']} steps/ray: peak {m['peak_rss_after_mb']:.0f} MB" for m in mem)
        a2.text(0.5, 0.04, txt, transform=a2.transAxes, ha="center", va="bottom", fontsize=8,
                bbox={"facecolor": "white", "alpha": 0.85, "edgecolor": "none"})
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(prog="grin bench gradient")
    ap.add_argument("--quick", action="store_true", help="16^3 finite differences, 32^3 cost, one repeat")
    ap.add_argument("-o", "--output", default="out/bench", help="output folder (gradient.json, gradient.png)")
    ap.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.memory_child:
        memory_child(a.memory_child)
        return
    out = {"finite_differences": [], "cost": [], "memory": []}
    for interp in ("tricubic", "trilinear"):
        r = fd_error(interp, 16 if a.quick else 32, 10 if a.quick else 40)
        out["finite_differences"].append(r)
        print(f"finite differences, {interp} {r['N']}^3, {r['rays']} rays, {r['voxels']} voxels: "
              f"median relative error {r['median_relative_error']:.2e}, 90% {r['p90']:.2e}, "
              f"max {r['max']:.2e}", flush=True)
    for N, nx in ((32, 32),) if a.quick else ((64, 128),):
        for interp in ("tricubic", "trilinear"):
            r = cost(N, nx, interp, 1, 1 if a.quick else 5)
            out["cost"].append(r)
            print(f"cost, {interp} {N}^3, {r['rays']} rays, {r['steps']} steps, 1 thread, CPU time: "
                  f"forward {r['forward_s']:.3f} s, forward + adjoint {r['forward_and_adjoint_s']:.3f} s "
                  f"(adjoint {r['adjoint_over_forward']:.2f}x the forward; the whole "
                  f"{r['total_over_grin_trace']:.2f}x grin.trace's {r['grin_trace_s']:.3f} s)", flush=True)
    for n in (100, 10000):
        p = subprocess.run([sys.executable, "-m", "grin.bench_gradient", "--memory-child", str(n)], check=True,
                           capture_output=True, text=True)
        r = json.loads(p.stdout)
        out["memory"].append(r)
        print(f"memory, {r['rays']} rays of {r['steps_per_ray']} steps: peak RSS "
              f"{r['peak_rss_after_mb']:.1f} MB ({r['peak_rss_before_mb']:.1f} MB before the call; "
              f"{r['recomputed_steps']} steps recomputed; at most {r['peak_states']} states of "
              f"{r['state_bytes']} bytes held by a ray)", flush=True)
    d = pathlib.Path(a.output)
    d.mkdir(parents=True, exist_ok=True)
    (d / "gradient.json").write_text(json.dumps(out, indent=1) + "\n")
    chart(out, d / "gradient.png")
    print(f"wrote {d / 'gradient.json'} and {d / 'gradient.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
