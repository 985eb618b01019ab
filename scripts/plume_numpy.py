"""The heated plume's flow images from numpy, with no scene or grid file written.

The density comes from scripts/make_plume.py's model as a numpy array, becomes an in-memory
medium by grin.Medium.from_array (n = 1 + K rho, the arithmetic of `grin convert -K`), and the
scene is data/scenes/plume_schlieren.json with its medium replaced by that array. The images
are the same as the file route's (make_plume.py -> grin convert -> grin schlieren) where the
voxels are the same: tests/python/test_flow_python.py checks that equality.

    .venv/bin/python scripts/plume_numpy.py out/plume_numpy [--voxel 0.5]

Writes images.npz (every array of Scene.schlieren()) and schlieren.png, shadowgraph.png,
bos_x.png, interferogram.png into the folder, which must not exist yet.
"""
import argparse
import json
import pathlib
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))

import grin  # noqa: E402
import make_plume  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("output", help="folder to create")
    ap.add_argument("--voxel", type=float, default=0.5, help="voxel size (mm)")
    a = ap.parse_args()
    out = pathlib.Path(a.output)
    if out.exists():
        sys.exit(f"plume_numpy: {out} exists already; give a new folder")

    h = a.voxel
    rho, dims = make_plume.density_grid(h)
    medium = grin.Medium.from_array(rho, origin=make_plume.LO, spacing=h, quantity="density", K=2.26e-4,
                                    interpolation="tricubic")

    scene_json = json.loads((ROOT / "data/scenes/plume_schlieren.json").read_text())
    scene_json["medium"] = "field"
    scene = grin.Scene.from_json(scene_json, media={"field": medium})
    images = scene.schlieren()

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True)
    np.savez_compressed(out / "images.npz", **{k: np.asarray(v) for k, v in images.items()
                                               if isinstance(v, np.ndarray)})
    # Titles, colour bars with units, the axes in the scene's mm on the beam plane.
    (w, hgt), (nx, ny) = scene_json["schlieren"]["beam"]["size"], scene_json["schlieren"]["beam"]["pixels"]
    for name, key, cmap, title, units in (
            ("schlieren", "schlieren", "gray", "knife-edge schlieren", "I/I0"),
            ("shadowgraph", "shadowgraph", "gray", "shadowgraph (ray counts)", "I/I0"),
            ("bos_x", "bos_px_x", "RdBu", "BOS displacement x", "camera pixels"),
            ("interferogram", "interferogram", "gray", "interferogram (infinite fringe)", "I/I0")):
        v = np.asarray(images[key], dtype=float)
        fig, axes = plt.subplots(figsize=(5, 6))
        im = axes.imshow(v, origin="lower", cmap=cmap, extent=(-w / 2, w / 2, -hgt / 2, hgt / 2))
        axes.set_title(f"plume from numpy: {title}")
        axes.set_xlabel("u (mm)")
        axes.set_ylabel("v (mm)")
        fig.colorbar(im, ax=axes, label=units)
        fig.savefig(out / f"{name}.png", dpi=100)
        plt.close(fig)
    print(f"plume_numpy: wrote {out}/images.npz and schlieren, shadowgraph, bos_x, interferogram .png "
          f"({dims[0]} x {dims[1]} x {dims[2]} points, voxel {h} mm, no scene or grid file)")


if __name__ == "__main__":
    main()
