#!/usr/bin/env python3
"""grin render under mpiexec: strong and weak scaling over processes x threads, and the bytes the
processes swap (docs/benchmarks.md, section 9; docs/mpi.md).

    .venv/bin/python bench/mpi_scaling.py [-o build/bench] [--grin build/bin/grin] [--quick]

Runs data/scenes/fiber_led.json (receiver, curved rays) at 1, 2, 4 processes x 1, 2 threads:
strong scaling at a fixed photon count, weak scaling at a fixed count per process; and
data/scenes/luneburg_camera.json (240 x 180 pixels split by tiles, progressive photon passes) at
the same processes x threads, for the camera's speed-up and the bytes gathered. Every run's
images (camera EXR and PNG too) are checked bitwise against the 1 x 1 run. Prints a table, writes mpi_scaling.json and
mpi_scaling.png. More processes than cores run oversubscribed: on a machine of C cores the
figures beyond C processes x threads show the cost of sharing cores, not of MPI.
"""
import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def mpiexec(ranks):
    # --bind-to none: OpenMPI binds each process to one core by default (its threads would share it).
    cmd = [shutil.which("mpiexec") or "mpiexec", "-n", str(ranks), "--oversubscribe", "--bind-to", "none"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    return cmd


def render(grin, scene, ranks, threads, photons, out, extra=(), kinds=(".exr",)):
    shutil.rmtree(out, ignore_errors=True)
    cmd = mpiexec(ranks) + [grin, "render", scene, "-o", out, "--photons", str(photons),
                            "--threads", str(threads), "-q"] + list(extra)
    subprocess.run(cmd, check=True)
    s = json.load(open(os.path.join(out, "summary.json")))
    image = b"".join(open(os.path.join(out, f), "rb").read()
                     for f in sorted(os.listdir(out)) if f.endswith(tuple(kinds)))
    return s, image


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", default=os.path.join(ROOT, "build", "bench"))
    ap.add_argument("--grin", default=os.path.join(ROOT, "build", "bin", "grin"))
    ap.add_argument("--quick", action="store_true", help="fewer photons (for a test)")
    ap.add_argument("--parts", default="strong,weak,camera",
                    help="which runs: strong, weak, camera (comma-separated; the chart shows those run)")
    a = ap.parse_args()
    os.makedirs(a.output, exist_ok=True)
    work = tempfile.mkdtemp(prefix="grin_mpi_bench_")
    scene = os.path.join(ROOT, "data", "scenes", "fiber_led.json")
    photons = 40000 if a.quick else 400000
    per_rank = photons // 4
    cores = os.cpu_count()
    result = {"scene": scene, "cores": cores, "photons_strong": photons, "photons_per_process_weak": per_rank,
              "strong": [], "weak": []}

    parts = set(a.parts.split(","))
    print("strong scaling: %d photons, %s (%d cores)" % (photons, os.path.basename(scene), cores))
    print("%9s %8s %10s %12s %9s %16s %8s" % ("processes", "threads", "seconds", "photons/s", "speed-up",
                                             "bytes to rank 0", "bitwise"))
    ref_image, base = None, None
    for ranks, threads in [(1, 1), (2, 1), (4, 1), (1, 2), (2, 2)] if "strong" in parts else []:
        s, image = render(a.grin, scene, ranks, threads, photons, os.path.join(work, "s"))
        t = s["seconds"]["trace"]
        ref_image = ref_image or image
        base = base or t
        row = {"processes": ranks, "threads": threads, "seconds": t, "photons_per_second": photons / t,
               "speedup": base / t, "bytes_received_by_rank_0": s["processes"]["bytes_received_by_rank_0"],
               "bitwise_equal": image == ref_image}
        result["strong"].append(row)
        print("%9d %8d %10.3f %12.0f %9.2f %16.0f %8s" % (ranks, threads, t, photons / t, base / t,
                                                        row["bytes_received_by_rank_0"], row["bitwise_equal"]))

    print("\nweak scaling: %d photons per process, 1 thread each" % per_rank)
    print("%9s %10s %10s %12s %11s" % ("processes", "photons", "seconds", "photons/s", "efficiency"))
    base = None
    for ranks in (1, 2, 4) if "weak" in parts else ():
        n = per_rank * ranks
        s, _ = render(a.grin, scene, ranks, 1, n, os.path.join(work, "w"))
        t = s["seconds"]["trace"]
        base = base or t
        row = {"processes": ranks, "photons": n, "seconds": t, "photons_per_second": n / t,
               "efficiency": base / t, "bytes_received_by_rank_0": s["processes"]["bytes_received_by_rank_0"]}
        result["weak"].append(row)
        print("%9d %10d %10.3f %12.0f %11.2f" % (ranks, n, t, n / t, base / t))

    # Cameras: the pixels split by tiles, the progressive passes' photons split by batches and
    # gathered by every process (sizeof(Photon) bytes each), the pixels' values gathered on rank 0.
    cam = os.path.join(ROOT, "data", "scenes", "luneburg_camera.json")
    cam_photons = 20000 if a.quick else 100000
    passes = 2 if a.quick else 3
    result["camera"] = {"scene": cam, "photons_per_pass": cam_photons, "passes": passes, "runs": []}
    print("\ncamera: %s, %d passes of %d photons" % (os.path.basename(cam), passes, cam_photons))
    print("%9s %8s %10s %9s %10s %16s %8s" % ("processes", "threads", "cameras s", "speed-up", "eye paths",
                                            "bytes to rank 0", "bitwise"))
    ref_image, base = None, None
    for ranks, threads in [(1, 1), (2, 1), (4, 1), (1, 2), (2, 2)] if "camera" in parts else []:
        s, image = render(a.grin, cam, ranks, threads, cam_photons, os.path.join(work, "c"),
                          ["--passes", str(passes)], (".exr", ".png"))
        t = s["seconds"]["cameras"]
        ref_image = ref_image or image
        base = base or t
        c = s["cameras"][0]
        row = {"processes": ranks, "threads": threads, "seconds": t, "speedup": base / t,
               "eye_paths": c["eye_paths"], "pixels": c["resolution"][0] * c["resolution"][1],
               "bytes_received_by_rank_0": s["processes"]["bytes_received_by_rank_0"],
               "bitwise_equal": image == ref_image}
        if ranks == 1 and threads == 1:
            maps = c["photon_maps"]
            result["camera"]["stored_photons_largest_pass"] = sum(maps[m]["photons"]
                                                                  for m in ("caustic", "direct", "global"))
        result["camera"]["runs"].append(row)
        print("%9d %8d %10.3f %9.2f %10d %16.0f %8s" % (ranks, threads, t, base / t, row["eye_paths"],
                                                      row["bytes_received_by_rank_0"], row["bitwise_equal"]))
    c = result["camera"]
    two = next((r for r in c["runs"] if r["processes"] == 2 and r["threads"] == 1), None)
    if two:
        print("stored photons in the largest pass: %d; rank 0 of 2 received %.0f bytes (%.1f bytes per photon "
              "emitted in the run, pixels included)" % (c["stored_photons_largest_pass"], two["bytes_received_by_rank_0"],
                                              two["bytes_received_by_rank_0"] / (cam_photons * (passes + 1))))
    shutil.rmtree(work, ignore_errors=True)

    js = os.path.join(a.output, "mpi_scaling.json")
    with open(js, "w") as f:
        json.dump(result, f, indent=2)
    png = os.path.join(a.output, "mpi_scaling.png")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 3, figsize=(15, 4))
        for threads, mark in ((1, "o-"), (2, "s-")):
            rows = [r for r in result["strong"] if r["threads"] == threads]
            ax[0].plot([r["processes"] for r in rows], [r["speedup"] for r in rows], mark,
                       label="%d thread%s a process" % (threads, "s" if threads > 1 else ""))
        ax[0].axvline(cores, color="grey", lw=0.8, ls=":")
        ax[0].set_xlabel("processes (mpiexec -n)")
        ax[0].set_ylabel("speed-up against 1 x 1")
        ax[0].set_title("strong: %d photons (%d cores)" % (photons, cores))
        ax[0].legend()
        w = result["weak"]
        ax[1].plot([r["processes"] for r in w], [r["efficiency"] for r in w], "o-")
        ax[1].axvline(cores, color="grey", lw=0.8, ls=":")
        ax[1].set_ylim(0, 1.1)
        ax[1].set_xlabel("processes (1 thread each)")
        ax[1].set_ylabel("time(1) / time(N)")
        ax[1].set_title("weak: %d photons a process" % per_rank)
        for threads, mark in ((1, "o-"), (2, "s-")):
            rows = [r for r in result["camera"]["runs"] if r["threads"] == threads]
            ax[2].plot([r["processes"] for r in rows], [r["speedup"] for r in rows], mark,
                       label="%d thread%s a process" % (threads, "s" if threads > 1 else ""))
        ax[2].axvline(cores, color="grey", lw=0.8, ls=":")
        ax[2].set_xlabel("processes (mpiexec -n)")
        ax[2].set_ylabel("camera speed-up against 1 x 1")
        ax[2].set_title("camera: %d passes of %d photons" % (passes, cam_photons))
        ax[2].legend()
        fig.tight_layout()
        fig.savefig(png, dpi=100)
        print("wrote %s, %s" % (js, png))
    except ImportError:
        print("wrote %s (no matplotlib: no chart)" % js)
    if not all(r["bitwise_equal"] for r in result["strong"] + result["camera"]["runs"]):
        print("error: an image differs from the 1 x 1 run", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
