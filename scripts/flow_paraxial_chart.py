"""Where the paraxial line integral departs from exact curved rays, as the perturbation grows.

The weak phase object of docs/method.md section 7, n = n0 + A exp(-(x^2 + y^2)/s^2) exp(-(z - zc)^2/sz^2),
crossed by a parallel beam along z. Its classical (paraxial, straight-line) images are closed
forms: eps_x = -(2 A W / (n0 s^2)) x g, dOPL = A W g, shadowgraph I/I0 = 1 + D_eff (2 A W / (n0 s^2))
g (2 - 2 r^2/s^2), g = exp(-r^2/s^2), W = sqrt(pi) sz. grin traces every ray on its curved path;
this prints and charts the largest difference between the two over the beam, relative to the
largest closed-form value, against A/n0.

    .venv/bin/python scripts/flow_paraxial_chart.py [-o out/flow_paraxial]
"""
import argparse
import json
import pathlib

import numpy as np

import grin

N0, S, SZ, ZC, HALF, D = 1.000293, 0.2, 0.12, 0.6, 0.6, 10.0


def run(A, pixels=61):
    scene = grin.Scene.from_json({
        "bounds": {"min": [-HALF, -HALF, 0], "max": [HALF, HALF, 2 * ZC]},
        "medium": {"type": "gaussian", "n0": N0, "amplitude": A, "sigma": S, "sigma_z": SZ,
                   "origin": [0, 0, ZC]},
        "integrator": {"type": "adaptive", "tolerance": 1e-11, "step": 0.002},
        "schlieren": {"beam": {"pixels": [pixels, 3], "size": [2 * HALF, 3 * 2 * HALF / pixels]},
                      "reference_index": N0, "shadowgraph": {"distance": D}},
    })
    f = scene.schlieren()
    x = -HALF + (np.arange(pixels) + 0.5) * 2 * HALF / pixels
    g = np.exp(-x ** 2 / S ** 2)
    W = np.sqrt(np.pi) * SZ
    k = 2 * A * W / (N0 * S ** 2)
    deff = D + 2 * ZC - ZC
    model = {"deflection": -k * x * g, "dOPL": A * W * g,
             "shadowgraph": deff * k * g * (2 - 2 * x ** 2 / S ** 2)}
    exact = {"deflection": f["eps_x"][1], "dOPL": f["dopl"][1],
             "shadowgraph": f["shadowgraph_jacobian"][1] - 1}
    out = {}
    for key in model:
        diff = np.nan_to_num(np.abs(exact[key] - model[key]), nan=np.inf)
        out[key] = float(np.max(diff) / np.max(np.abs(model[key])))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("-o", "--output", default="out/flow_paraxial")
    a = ap.parse_args()
    amps = [1e-6, 1e-5, 1e-4, 3e-4, 1e-3, 3e-3, 1e-2, 3e-2]
    rows = []
    print(f"{'A/n0':>10} {'deflection':>12} {'dOPL':>12} {'shadowgraph':>12}   (relative difference, exact vs paraxial)")
    for A in amps:
        r = run(A)
        rows.append({"A_over_n0": A / N0, **r})
        print(f"{A / N0:10.3g} {r['deflection']:12.3e} {r['dOPL']:12.3e} {r['shadowgraph']:12.3e}")
    out = pathlib.Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    (out / "paraxial.json").write_text(json.dumps({"object": {"n0": N0, "s": S, "sz": SZ, "D": D},
                                                   "rows": rows}, indent=2) + "\n")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for key, mark in (("deflection", "o-"), ("dOPL", "s-"), ("shadowgraph", "^-")):
        ax.loglog([r["A_over_n0"] for r in rows], [max(r[key], 1e-16) for r in rows], mark, label=key)
    ax.set_xlabel("perturbation A / n0")
    ax.set_ylabel("max |exact - paraxial| / max |paraxial|")
    ax.set_title(f"Gaussian phase object, s = {S}, W = {np.sqrt(np.pi) * SZ:.3f}, D = {D}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "paraxial.png", dpi=120)
    print(f"wrote {out / 'paraxial.png'} and {out / 'paraxial.json'}")


if __name__ == "__main__":
    main()
