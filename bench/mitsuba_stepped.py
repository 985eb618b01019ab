"""Mitsuba 3's particle tracer on a grin scene of homogeneous cylinders in air.

Run by `grin bench limits` with .bench-venv/bin/python (scripts/bench-venv) on
data/scenes/stepped_fiber_air.json:

    mitsuba_stepped.py SCENE.json OUT.json --paths N --threads T

The scene's cylinders become closed Mitsuba shapes (an open `cylinder` and two `disk` caps, one
dielectric BSDF with the shell's index inside and the medium outside it as exterior), its LED a
one-sided Lambertian `area` emitter on a `disk` of the same radius and power, its receiver a
rectangle of the receiver's size with a dark diffuse BSDF (reflectance RHO) seen by a
distant pinhole camera at 70 degrees to its normal (its lines of sight miss the fiber). The
particle tracer (`ptracer`, max_depth -1, Russian roulette off, as grin traces every photon to
its end) connects every photon that reaches the plane to the camera, so the image is RHO / pi
times the irradiance: the received power is pi / RHO times the image summed over the pixel area.

Writes OUT.json: paths traced, seconds of the first render (with Dr.Jit's kernel compilation) and
of five more (the kernel cached), paths per second of the best of those, and the received power.
"""
import argparse
import json
import math
import os
import sys
import time

RHO = 0.05  # the receiver's albedo: light it sends back to the fiber is RHO of what it gets


def build(scene, rr_depth):
    import mitsuba as mi

    T = mi.ScalarTransform4f
    media = scene["media"]
    ambient = scene["medium"]

    def index(name):
        m = media[name]
        if m.get("type") != "homogeneous":
            raise ValueError(f"medium {name!r}: only homogeneous media have a Mitsuba twin")
        return float(m["n"])

    d = {"type": "scene"}
    receiver = None
    for k, o in enumerate(scene["objects"]):
        s = o["shape"]
        if s["type"] == "cylinder":
            if [float(a) for a in s["axis"]] != [0.0, 0.0, 1.0]:
                raise ValueError(f"object {o['name']!r}: only cylinders along z are translated")
            cx, cy, cz = (float(v) for v in s["center"])
            r, half = float(s["radius"]), 0.5 * float(s["length"])
            bsdf = {"type": "dielectric", "int_ior": index(o["inside"]),
                    "ext_ior": index(o.get("outside", ambient))}
            d[f"side{k}"] = {"type": "cylinder", "p0": [cx, cy, cz - half], "p1": [cx, cy, cz + half],
                             "radius": r, "bsdf": bsdf}
            d[f"top{k}"] = {"type": "disk", "bsdf": bsdf,
                            "to_world": T().translate([cx, cy, cz + half]).scale([r, r, 1])}
            d[f"bottom{k}"] = {"type": "disk", "bsdf": bsdf, "flip_normals": True,
                               "to_world": T().translate([cx, cy, cz - half]).scale([r, r, 1])}
        elif s["type"] == "plane" and o.get("surface") == "receiver":
            receiver = o
        else:
            raise ValueError(f"object {o['name']!r}: shape {s['type']!r} has no Mitsuba twin here")
    rec = scene["receivers"][0]
    if receiver is None or rec["object"] != receiver["name"]:
        raise ValueError("the scene needs one receiver plane")
    pz = float(receiver["shape"]["point"][2])
    sx, sy = (float(v) for v in rec["size"])
    px, py = (int(v) for v in rec["pixels"])
    # Its face towards the fiber (-z) is the one that reflects.
    d["receiver"] = {"type": "rectangle", "flip_normals": True, "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": RHO}},
                     "to_world": T().translate([0, 0, pz]).scale([0.5 * sx, 0.5 * sy, 1])}
    led = scene["sources"][0]
    if led.get("distribution", {}).get("type") != "lambertian":
        raise ValueError("only a Lambertian LED has a Mitsuba twin here")
    c = [float(v) for v in led["center"]]
    rl, power = float(led["radius"]), float(led["power"])
    radiance = power / (math.pi * math.pi * rl * rl)  # P = L pi A for a Lambertian disk
    d["led"] = {"type": "disk", "to_world": T().translate(c).scale([rl, rl, 1]),
                "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}}}
    # A distant pinhole camera (the particle tracer needs a sensor it can connect to; the
    # orthographic one cannot be), 70 degrees off the plane's normal so that its lines of sight
    # miss the fiber: each pixel sees s^2 / cos(theta) of the plane (s its side at the plane).
    theta, dist, width = math.radians(70.0), 1000.0, 1.07 * max(sx, sy)
    cam = [dist * math.sin(theta), 0.0, pz - dist * math.cos(theta)]
    d["camera"] = {"type": "perspective", "fov_axis": "x",
                   "fov": math.degrees(2 * math.atan(0.5 * width / dist)),
                   "to_world": T().look_at(origin=cam, target=[0, 0, pz], up=[0, 1, 0]),
                   "film": {"type": "hdrfilm", "width": px, "height": py, "rfilter": {"type": "box"},
                            "pixel_format": "rgb"},
                   "sampler": {"type": "independent", "sample_count": 1}}
    footprint = (width / px) ** 2 / math.cos(theta)
    d["integrator"] = {"type": "ptracer", "max_depth": -1, "rr_depth": rr_depth, "hide_emitters": True}
    return d, (px, py, footprint)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("scene")
    ap.add_argument("out")
    ap.add_argument("--paths", type=int, default=200000)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="llvm_ad_rgb")
    ap.add_argument("--rr-depth", type=int, default=1 << 30,
                    help="Russian roulette from this depth (default: never; Mitsuba's own default is 5)")
    a = ap.parse_args()
    os.environ.setdefault("DRJIT_LIBLLVM_PATH", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1")
    import drjit as dr
    import mitsuba as mi
    mi.set_variant(a.variant)
    dr.set_thread_count(a.threads)
    with open(a.scene) as f:
        scene = json.load(f)
    d, (px, py, pixelArea) = build(scene, a.rr_depth)
    spp = max(1, round(a.paths / (px * py)))  # ptracer traces spp x pixels light paths
    s = mi.load_dict(d)
    times, images = [], []
    # The first render compiles Dr.Jit's kernels; the timed figure is the best of the next five
    # (grin's side of the comparison is the best of five runs too).
    for seed in range(6):
        t0 = time.perf_counter()
        img = mi.render(s, spp=spp, seed=seed)
        dr.eval(img)
        arr = img.numpy()
        times.append(time.perf_counter() - t0)
        images.append(arr)
    paths = spp * px * py
    received = [float(math.pi / RHO * im[..., 0].sum() * pixelArea) for im in images]
    out = {"renderer": "mitsuba " + mi.__version__, "variant": mi.variant(), "integrator": "ptracer",
           "threads": a.threads, "paths": paths, "spp": spp, "seconds_first": times[0],
           "seconds": min(times[1:]), "paths_per_second": paths / min(times[1:]),
           "seconds_each": times[1:], "timed_runs": len(times) - 1,
           "received_power": received[1], "received_power_first": received[0],
           "receiver_albedo": RHO, "rr_depth": a.rr_depth}
    with open(a.out, "w") as f:
        json.dump(out, f, indent=2)
    print(json.dumps(out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
