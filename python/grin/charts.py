"""Charts of benchmark JSON written by ``grin bench``.

Usage: python -m grin.charts KIND RESULTS.json OUT.png   (KIND: integrators, stability, scaling, geometry,
       photons, vdb, vdb_speed_accuracy, limits, grid_cache)
"""

import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

STYLE = {
    "euler": dict(color="#999999", marker="v"),
    "rk4": dict(color="#1f77b4", marker="s"),
    "sharma": dict(color="#d62728", marker="*", markersize=10),
    "symplectic": dict(color="#2ca02c", marker="D"),
    "adaptive": dict(color="#9467bd", marker="o"),
}


def pareto_front(points):
    """The points no other point beats in both cost and error (lower is better in each),
    sorted by cost."""
    front, best = [], float("inf")
    for x, y in sorted(points):
        if y < best:
            front.append((x, y))
            best = y
    return front


def integrators(results, out_png):
    media = results["media"]
    fig, axes = plt.subplots(len(media), 2, figsize=(12, 4.6 * len(media)), squeeze=False)
    for row, (medium, series) in enumerate(media.items()):
        for col, (key, label) in enumerate([("seconds", "time per ray [s]"),
                                            ("evaluations", "evaluations of n and grad n per ray")]):
            ax = axes[row][col]
            for name, runs in series.items():
                pts = [(r[key], r["relative_error"]) for r in runs if r["relative_error"] > 0]
                if not pts:
                    continue
                xs, ys = zip(*sorted(pts))
                tag = name + (" (the paper's method)" if name == "sharma" else "")
                ax.loglog(xs, ys, label=tag, **STYLE.get(name, {}))
            front = pareto_front([(r[key], r["relative_error"]) for runs in series.values()
                                  for r in runs if r["relative_error"] > 0])
            if front:
                fx, fy = zip(*front)
                ax.step(fx, fy, where="post", color="k", lw=2.5, alpha=0.25,
                        label="Pareto front (every integrator)")
            ax.axhline(1e-10, color="k", lw=0.6, ls=":")
            ax.set_xlabel(label)
            ax.set_ylabel("end-point error / path length")
            ax.set_title(f"{medium}: error against {'time' if col == 0 else 'cost'}")
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize=8)
    over = results.get("overhead")
    if over:
        fig.suptitle(f"tracer overhead over bare Sharma arithmetic: {over['ratio']:.2f}x "
                     f"({over['bare_seconds_per_step'] * 1e9:.1f} ns vs "
                     f"{over['tracer_seconds_per_step'] * 1e9:.1f} ns a step)")
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def stability(results, out_png):
    """Spectral radius of each scheme's one-step matrix on x'' = -W^2 x against z = W dt (the
    linear stability theory), and how the random-ray run's traces ended."""
    panels = [k for k in ("linear_stability", "random") if k in results]
    fig, axes = plt.subplots(1, len(panels), figsize=(6.2 * len(panels), 4.6), squeeze=False)
    for ax, key in zip(axes[0], panels):
        if key == "linear_stability":
            for name, d in results[key].items():
                zs = [p[0] for p in d["spectral_radius"]]
                rho = [max(p[1] - 1, 1e-17) for p in d["spectral_radius"]]
                tag = name + (" (the paper's method)" if name == "sharma" else "")
                lim = d["theory_limit"]
                if lim and lim > 0.4:
                    tag += f", limit z = {lim:.3f}"
                ax.semilogy(zs, rho, label=tag, **STYLE.get(name, {}))
            ax.set_xlabel("z = W dt (steps per period = 2 pi / z)")
            ax.set_ylabel("spectral radius - 1 (growth per step)")
            ax.set_title("linear stability on the fiber's harmonic motion")
            ax.grid(True, which="both", lw=0.3)
            ax.legend(fontsize=7)
        else:
            rr = results[key]
            names = list(rr["reasons"].keys())
            reasons = sorted({r for v in rr["reasons"].values() for r in v})
            bottom = [0] * len(names)
            for reason in reasons:
                vals = [rr["reasons"][n].get(reason, 0) for n in names]
                ax.bar(names, vals, bottom=bottom, label=reason)
                bottom = [b + v for b, v in zip(bottom, vals)]
            ax.set_ylabel("traces")
            ax.set_title(f"{rr['rays']:,} random rays x 5 integrators: "
                         f"{rr['non_finite']} non-finite outputs")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def scaling(results, out_png):
    """Cost against ray length, against voxels crossed, and speed-up against threads."""
    fig, axes = plt.subplots(1, 3, figsize=(17, 4.6))
    ax = axes[0]
    rows = results["length"]
    for name in ("sharma", "adaptive"):
        xs = [r["length"] for r in rows]
        ys = [r[name]["seconds"] for r in rows]
        ax.loglog(xs, ys, label=name, **STYLE.get(name, {}))
    ax.set_xlabel("ray length [mm]")
    ax.set_ylabel("time per ray [s]")
    ax.set_title("cost against ray length (fiber)")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    rows = results.get("voxels", [])
    if rows:
        xs = [r["voxels_along_z"] for r in rows]
        ax.loglog(xs, [r["grid_seconds"] for r in rows], label="trilinear grid", marker="o")
        ax.loglog(xs, [r["analytic_seconds"] for r in rows], label="analytic", marker="s")
        ax.set_xlabel("voxels crossed along the fiber")
        ax.set_ylabel("time per ray [s]")
        ax.set_title("cost against voxels crossed")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8)
    ax = axes[2]
    rows = results["threads"]
    ts = [r["threads"] for r in rows]
    ax.plot(ts, [r["speedup"] for r in rows], marker="o", label="measured")
    ax.plot(ts, ts, ls=":", color="k", label="ideal")
    same = all(r["same_results"] for r in rows)
    ax.set_xlabel("threads")
    ax.set_ylabel("speed-up over 1 thread")
    ax.set_title(f"threads ({results['hardware_concurrency']} hardware): same results: {same}")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def photons(results, out_png):
    """Photons per second against threads; receiver noise against photons (1/sqrt(N))."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.6))
    ax = axes[0]
    for name in ("graded", "stepped", "stepped_air"):
        rows = [r for r in results["threads"] if r["scene"] == name]
        if not rows:
            continue
        same = all(r["same_results"] for r in rows)
        label = {"stepped": "stepped fiber (meshes)", "stepped_air": "stepped fiber in air (shapes)"}.get(
            name, f"{name} fiber")
        ax.plot([r["threads"] for r in rows], [r["photons_per_second"] for r in rows], marker="o",
                label=f"{label} (same images: {same})")
    ax.set_xlabel("threads")
    ax.set_ylabel("photons per second")
    ax.set_ylim(bottom=0)
    ax.set_title(f"photon tracing, fiber experiment ({results['hardware_concurrency']} hardware threads)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    rows = results["noise"]
    xs = [r["photons"] for r in rows]
    ys = [r["relative_noise"] for r in rows]
    ax.loglog(xs, ys, marker="o", label=f"measured (slope {results['noise_slope']:.3f})")
    ax.loglog(xs, [ys[-1] * (xs[-1] / x) ** 0.5 for x in xs], ls=":", color="k", label="1/sqrt(N)")
    ax.set_xlabel("photons")
    ax.set_ylabel("relative L2 photon noise of the receiver image")
    ax.set_title(f"1% noise: {results['photons_for_1_percent']:.3g} photons, "
                 f"{results['seconds_for_1_percent']:.1f} s")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def geometry(results, out_png):
    """Surfaces: time per ray (gated by the mask, ungated), build time, memory, against triangles."""
    rows = results["rows"]
    tris = [r["triangles"] for r in rows]
    shapes = results.get("shapes")
    fig, axes = plt.subplots(1, 4 if shapes else 3, figsize=(22 if shapes else 17, 4.6))
    ax = axes[0]
    ax.loglog(tris, [r["gated"]["seconds_per_ray"] * 1e6 for r in rows], marker="o",
              label="gated (Embree asked only near surfaces)")
    ax.loglog(tris, [r["ungated"]["seconds_per_ray"] * 1e6 for r in rows], marker="s",
              label="ungated (every step asks)")
    ax.set_xlabel("triangles")
    ax.set_ylabel("time per ray [us]")
    ax.set_title("cost of a curved ray against triangle count")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax = axes[1]
    ax.loglog(tris, [r["build_seconds"] for r in rows], marker="o", label="build (Embree BVH + mask)")
    ax.set_xlabel("triangles")
    ax.set_ylabel("seconds")
    ax.set_title("build time")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    ax = axes[2]
    mb = 1.0 / 1048576
    ax.loglog(tris, [r["memory_bytes"] * mb for r in rows], marker="o", label="total")
    if "embree_bytes" in rows[0]:
        ax.loglog(tris, [r["embree_bytes"] * mb for r in rows], marker="s",
                  label="Embree (measured by its memory monitor)")
        ax.loglog(tris, [r["embree_peak_bytes"] * mb for r in rows], ls=":", marker="^",
                  label="Embree peak during the build")
        ax.loglog(tris, [r["mesh_bytes"] * mb for r in rows], marker="v", label="grin's mesh")
    ax.set_xlabel("triangles")
    ax.set_ylabel("MB")
    ax.set_title("memory against triangle count")
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=8)
    if shapes:
        ax = axes[3]
        for layout, marker in (("spread", "o"), ("nested", "s")):
            rs = [r for r in shapes if r["layout"] == layout]
            n = [r["shapes"] for r in rs]
            ax.loglog(n, [r["hierarchy_seconds_per_segment"] * 1e9 for r in rs], marker=marker,
                      label=f"{layout}: hierarchy of boxes")
            ax.loglog(n, [r["brute_seconds_per_segment"] * 1e9 for r in rs], marker=marker, ls=":",
                      label=f"{layout}: every shape tried")
        ax.set_xlabel("analytic shapes")
        ax.set_ylabel("ns per segment (first crossing)")
        ax.set_title("segment cost against shape count", fontsize=9)
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def vdb(results, out_png):
    """Grid media: step speed, error against cost (time, evaluations) next to the analytic
    medium, the cost of one ray against the extent of a mostly constant grid, memory against
    active voxels."""
    fig, axes = plt.subplots(2, 3, figsize=(18, 9.5))
    ax = axes[0][0]
    sps = results["step_speed"]["steps_per_second"]
    names = list(sps.keys())
    vals = [sps[k] * 1e-6 for k in names]
    colors = ["#555555" if "openvdb" in k else "#d62728" if "accessor" not in k else "#f4a582"
              for k in names]
    ax.barh(names, vals, color=colors)
    ax.set_xlabel("M Sharma steps per second (one thread)")
    ax.set_title(f"grid stepping: tricubic {results['step_speed']['ratio_tricubic_vs_plain']:.2f}x, "
                 f"trilinear {results['step_speed']['ratio_trilinear_vs_plain']:.2f}x the plain "
                 "BoxSampler path", fontsize=9)
    ax.invert_yaxis()
    ax.grid(True, axis="x", lw=0.3)
    series = results.get("error_vs_cost", {}).get("series", {})
    for col, (key, label) in enumerate([("seconds", "time per ray [s]"),
                                        ("evaluations", "evaluations of n and grad n per ray")]):
        ax = axes[0][1 + col]
        for name, rows in series.items():
            pts = sorted((r[key], r["relative_error"]) for r in rows if r["relative_error"] > 0)
            if not pts:
                continue
            xs, ys = zip(*pts)
            style = dict(color="k", marker="*", markersize=9, lw=2) if name == "analytic" else dict(
                marker="o" if name.startswith("tricubic") else "s",
                ls=":" if "+grad" in name else "-" if name.startswith("tricubic") else "--")
            ax.loglog(xs, ys, label=name, **style)
        ax.set_xlabel(label)
        ax.set_ylabel("end-point error / path length")
        ax.set_title("fiber: grid versions against the analytic medium (Sharma, fixed steps)",
                     fontsize=9)
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=6, ncol=2)
    ax = axes[1][0]
    rows = [r for r in results["ray_cost"] if "refused" not in r]
    xs = [r["ray_length"] for r in rows]
    ax.loglog(xs, [r["microseconds_per_ray"] for r in rows], marker="o", label="measured, us per ray")
    ax.loglog(xs, [r["naive_fixed_steps"] for r in rows], marker="x", ls=":",
              label="fixed steps a naive tracer would take")
    ax.loglog(xs, [r["curved_steps"] for r in rows], marker="s", label="curved steps taken")
    ax.set_xlabel("ray length [mm] (lens, then a constant slab held as tiles)")
    ax.set_title("one ray against the extent of a mostly constant grid", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    ax = axes[1][1]
    mem = results["memory"]
    for r in mem:
        x = max(r["active_voxels"], 1)
        ax.loglog([x], [r["memory_bytes"] / 2 ** 20], marker="o", ls="", label=r["grid"])
    act = [max(r["active_voxels"], 1) for r in mem]
    lo, hi = min(act), max(act)
    ax.loglog([lo, hi], [4 * lo / 2 ** 20, 4 * hi / 2 ** 20], color="k", ls=":", lw=0.8,
              label="4 B per active voxel (dense float)")
    ax.set_xlabel("active voxels")
    ax.set_ylabel("memory [MB] (grid + mask + bricks)")
    ax.set_title("memory against active voxels", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    ax.legend(fontsize=7)
    ax = axes[1][2]
    ax.loglog([r["active_voxels"] for r in rows], [r["microseconds_per_ray"] for r in rows],
              marker="o")
    ax.set_xlabel("active voxels of the grid (lens + slab)")
    ax.set_ylabel("us per ray")
    ax.set_title("one ray against grid size", fontsize=9)
    ax.grid(True, which="both", lw=0.3)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def limits(results, out_png):
    """Each workload's rate per thread as a fraction of its bare loop; the 2-thread speed-up."""
    rows = results["workloads"]
    names = [r["name"] for r in rows]
    grid = results.get("grid_steps")
    fig, axes = plt.subplots(1, 3 if grid else 2, figsize=(18 if grid else 12, 5.6))
    ax = axes[0]
    fr = [100 * r["fraction_of_bare"] for r in rows]
    ax.barh(names, fr, color="#1f77b4", label="of the bare loop (curved: arc-length steps)")
    for y, (v, r) in enumerate(zip(fr, rows)):
        ax.text(v, y, f" {v:.0f}% ({r['rate_per_thread_1'] * 1e-6:.2f} M {r['unit']}/s)", va="center",
                fontsize=8)
    # Curved steps also against the bare loop in the tracer's steps of constant dt.
    fixed = [(y, 100 * r["fraction_of_bare_fixed_dt"]) for y, r in enumerate(rows)
             if r.get("fraction_of_bare_fixed_dt") is not None]
    if fixed:
        ax.plot([v for _, v in fixed], [y for y, _ in fixed], "D", color="black", ms=5, mfc="white",
                label="of the bare loop in constant dt")
    t = results.get("targets", {})
    if "render_graded_fraction" in t:
        ax.axvline(100 * t["render_graded_fraction"], ls=":", color="#d62728", label="render target")
    if "render_grid_fraction" in t:
        ax.axvline(100 * t["render_grid_fraction"], ls="-.", color="#9467bd", label="render_grid target")
    if "trace_fast_path_fraction" in t:
        ax.axvline(100 * t["trace_fast_path_fraction"], ls="--", color="#2ca02c", label="trace target")
    b = results["bare"]
    ax.set_xlabel("work per second per thread, % of the bare loop (one thread)")
    fixed_rate = b.get("sharma_fixed_dt_steps_per_second")
    ax.set_title(f"bare: Sharma {b['sharma_steps_per_second'] * 1e-6:.1f} M steps/s"
                 + (f" ({fixed_rate * 1e-6:.1f} in constant dt)" if fixed_rate else "") + ", stepped fiber "
                 f"{b['stepped_segments_per_second'] * 1e-6:.1f} M segments/s", fontsize=9)
    ax.set_xlim(0, max(110, max(fr, default=0) * 1.6))
    ax.invert_yaxis()
    ax.grid(True, axis="x", lw=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    ax = axes[1]
    sp = [r["speedup_2_threads"] for r in rows]
    ys = list(range(len(rows)))
    has_copies = all("speedup_2_copies" in r for r in rows)
    h = 0.4 if has_copies else 0.8
    ax.barh([y - (h / 2 if has_copies else 0) for y in ys], sp, height=h,
            color=["#2ca02c" if r["same_results"] else "#d62728" for r in rows], label="2 threads")
    for y, v in zip(ys, sp):
        ax.text(v, y - (h / 2 if has_copies else 0), f" {v:.2f}", va="center", fontsize=8)
    if has_copies:
        cp = [r["speedup_2_copies"] for r in rows]
        # Hatched: the copies took more CPU per unit of work than one alone (inconclusive).
        ax.barh([y + h / 2 for y in ys], cp, height=h, color="#999999",
                hatch=["//" if r.get("copies_slowed_each_other") else "" for r in rows],
                label="2 independent 1-thread copies: the host's limit (hatched: inconclusive)")
        for y, v in zip(ys, cp):
            ax.text(v, y + h / 2, f" {v:.2f}", va="center", fontsize=7, color="#555555")
    ax.set_yticks(ys)
    ax.set_yticklabels(names)
    ax.axvline(t.get("speedup_2_threads", 1.9), ls=":", color="#d62728", label="target")
    ax.set_xlim(0, 2.4)
    ax.set_xlabel("speed-up on 2 threads (green: results bitwise equal to 1 thread)")
    ax.set_title(f"{results['hardware_concurrency']} hardware threads", fontsize=9)
    ax.invert_yaxis()
    ax.grid(True, axis="x", lw=0.3)
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    if grid:
        ax = axes[2]
        sps = grid["steps_per_second"]
        plain = sps.get("openvdb_box_sampler", 0) or 1
        keys = list(sps.keys())
        ratios = [sps[k] / plain for k in keys]
        ax.barh(keys, ratios, color=["#555555" if "openvdb" in k else "#d62728" for k in keys])
        for y, (k, v) in enumerate(zip(keys, ratios)):
            ax.text(v, y, f" {v:.2f}x ({sps[k] * 1e-6:.2f} M steps/s)", va="center", fontsize=8)
        ax.axvline(t.get("tricubic_vs_plain_sampler", 5.0), ls=":", color="#d62728",
                   label="target for tricubic")
        ax.set_xlim(0, max(4.0, max(ratios) * 1.9))
        ax.set_xlabel("steps per CPU second / the plain sampler's")
        ax.set_title(f"grid steps (same ray): tricubic {grid['ratio_tricubic_vs_plain']:.2f}x "
                     f"the plain sampler", fontsize=9)
        ax.invert_yaxis()
        ax.grid(True, axis="x", lw=0.3)
        ax.legend(fontsize=8, loc="lower right")
    mi = results.get("mitsuba_stepped_air")
    if mi:
        fig.text(0.01, 0.01, f"stepped fiber in air, {mi['threads']} threads, best of {mi.get('timed_runs', 3)} each: grin "
                 f"{mi['grin_photons_per_second_2_threads']:.0f} photons/s, {mi['renderer']} "
                 f"{mi['variant']} ptracer {mi['paths_per_second']:.0f} paths/s: grin/Mitsuba "
                 f"{mi['grin_over_mitsuba']:.2f} (target 2)", fontsize=8)
        fig.tight_layout(rect=(0, 0.05, 1, 1))
    else:
        fig.tight_layout()
    fig.savefig(out_png, dpi=110)


def vdb_speed_accuracy(results, out_png):
    """The grid route's speed against its accuracy: the RMS exit-point error of the three skew
    fiber rays (z = 0 to 3 mm, against the exact ray) against curved Sharma steps per second of
    one thread (left) and against rays per second (right: the step's size counted), one line
    per interpolation and voxel size through the fixed steps, the analytic medium beside them."""
    series = results.get("error_vs_cost", {}).get("series", {})
    fig, axes = plt.subplots(1, 2, figsize=(14, 6))
    palette = ["#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b"]
    for col, ax in enumerate(axes):
        colors = {}
        for name, rows in series.items():
            if "+grad" in name:
                continue
            rows = [r for r in rows if r.get("steps_per_second", 0) > 0 and r.get("exit_error_mm", 0) > 0]
            if not rows:
                continue
            xs = [r["steps_per_second"] * 1e-6 if col == 0 else 1.0 / r["seconds"] for r in rows]
            ys = [r["exit_error_mm"] for r in rows]
            if name == "analytic":
                style = dict(color="k", marker="*", markersize=9, lw=1.5)
            else:
                h = name.split(" h ")[-1]
                colors.setdefault(h, palette[len(colors) % len(palette)])
                style = dict(color=colors[h], marker="o" if name.startswith("tricubic") else "s",
                             ls="-" if name.startswith("tricubic") else "--")
            ax.loglog(xs, ys, label=name.replace(" h ", ", h = ") + (" mm" if " h " in name else ""), **style)
            if name.startswith("tricubic") or name == "analytic":
                for x, y, r in zip(xs, ys, rows):
                    if r is rows[0] or r is rows[-1]:
                        ax.annotate(f"{r['step']:g}", (x, y), fontsize=6, textcoords="offset points",
                                    xytext=(3, 3))
        ax.set_xlabel("M curved steps per second (Sharma, fixed steps, one thread, wall clock)" if col == 0
                      else "rays per second (3 mm of fiber each, one thread, wall clock)")
        ax.set_ylabel("RMS exit-point error at z = 3 mm [mm]")
        ax.grid(True, which="both", lw=0.3)
        ax.legend(fontsize=7, ncol=2)
    axes[0].set_title("per step: the interpolation and the voxel size set the rate", fontsize=9)
    axes[1].set_title("per ray: the step (labels, mm) sets the rate; the grid sets the error floor",
                      fontsize=9)
    fig.suptitle("grid route: exit-point error against speed (clad fiber, 3 skew rays, against the exact ray)",
                 fontsize=11)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)

def grid_cache(results, out_png):
    """The grid route's cost per curved step against the grid's active voxels (log scale), per
    kernel and step length in voxels, warm (bricks built) solid and cold (the first pass,
    building them) dashed; the constant-dt bare loop as a line."""
    rows = results.get("grid_cache", {}).get("rows", [])
    fig, ax = plt.subplots(figsize=(10, 6))
    colors = {("trilinear", 12.0): "#1f77b4", ("trilinear", 0.3): "#aec7e8",
              ("tricubic", 12.0): "#d62728", ("tricubic", 0.3): "#ff9896"}
    for key, color in colors.items():
        sel = sorted((r for r in rows if (r["kernel"], r["voxels_per_step"]) == key),
                     key=lambda r: r["active_voxels"])
        if not sel:
            continue
        xs = [r["active_voxels"] for r in sel]
        ax.plot(xs, [1e9 / r["warm_steps_per_second"] for r in sel], "-o", color=color,
                label=f"{key[0]}, {key[1]:g} voxels a step, warm")
        ax.plot(xs, [1e9 / r["cold_steps_per_second"] for r in sel], "--", color=color, alpha=0.7,
                label=f"{key[0]}, {key[1]:g} voxels a step, cold (bricks built)")
    bare = results.get("grid_cache", {}).get("bare_sharma_fixed_dt_steps_per_second", 0)
    if bare > 0:
        ax.axhline(1e9 / bare, color="k", lw=1, ls=":", label="bare Sharma loop, constant dt (analytic)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("active voxels of the grid")
    ax.set_ylabel("CPU time per curved step [ns], one thread")
    ax.set_title("grid route against grid size (clad fiber, Sharma in fixed steps)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out_png, dpi=110)


CHARTS = {"integrators": integrators, "stability": stability, "scaling": scaling,
          "geometry": geometry, "photons": photons, "vdb": vdb,
          "vdb_speed_accuracy": vdb_speed_accuracy, "limits": limits,
          "grid_cache": grid_cache}


def main(argv):
    if len(argv) != 4 or argv[1] not in CHARTS:
        print(__doc__, file=sys.stderr)
        return 2
    with open(argv[2]) as f:
        results = json.load(f)
    CHARTS[argv[1]](results, argv[3])
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
