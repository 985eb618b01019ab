"""The heated plume's flow images from a ParaView pipeline, without any scene or grid file.

Run in pvpython (or pvbatch), headless:

    scripts/pv pvpython scripts/plume_paraview.py out/plume_pv [--voxel 0.5] [--pixels 240 315]

(scripts/pv finds pvpython, system-wide or unpacked into .paraview/, and sets its Python path;
GRIN_PARAVIEW_PYTHONPATH, if set, is put first on sys.path).
The pipeline: a Programmable Source makes the plume's density field (scripts/make_plume.py's
model, in memory) -> Grin Schlieren (plugins/paraview/GrinPlugin.py) with the scene given as JSON
text: data/scenes/plume_schlieren.json without its "medium" (the field is the medium, "field")
-> the beam grid with its images (port 0) and the shadowgraph screen (port 1). It writes
OUT/flow.vti (every image as an array), OUT/shadowgraph.vti and PNG figures (title, colour bar,
units; grin.vtk.write_figure, as `grin schlieren` draws them): schlieren.png, shadowgraph.png (the
noise-free Jacobian irradiance), bos_x.png, bos_y.png (camera pixels), bos_warped.png,
interferogram.png, and summary.json (what was run, the medium's active voxels).
The images equal those of `grin convert` + `grin schlieren` on the same voxels bit for bit
(tests/paraview/plugin_pipeline.py checks that).
"""
import os
import sys

if os.environ.get("GRIN_PARAVIEW_PYTHONPATH"):
    sys.path.insert(0, os.environ["GRIN_PARAVIEW_PYTHONPATH"])

import argparse  # noqa: E402
import json  # noqa: E402
import runpy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
K_AIR = 2.26e-4  # m^3/kg, as scripts/demo converts the plume


def plume_scene(pixels=None):
    """The plume scene as a dict, its "medium" left to the field."""
    with open(os.path.join(ROOT, "data", "scenes", "plume_schlieren.json"), encoding="utf-8") as f:
        scene = json.load(f)
    del scene["medium"]
    if pixels:
        scene["schlieren"]["beam"]["pixels"] = list(pixels)
    return scene


def run(out_dir, voxel=0.5, pixels=None):
    """Builds and runs the pipeline; returns (the output vtkImageData, the filter's proxy)."""
    loaded = runpy.run_path(os.path.join(ROOT, "plugins", "paraview", "load_grin.py"))
    GrinSchlieren = loaded["GrinSchlieren"]
    from paraview import servermanager
    from paraview.simple import ProgrammableSource

    # The field: the plume's density, made in the pipeline (a CFD reader + Resample To Image
    # would stand here in practice).
    import numpy as np
    sys.path.insert(0, os.path.join(ROOT, "scripts"))
    import make_plume
    dims = [int(round((make_plume.HI[i] - make_plume.LO[i]) / voxel)) + 1 for i in range(3)]
    source = ProgrammableSource(OutputDataSetType="vtkImageData")
    source.ScriptRequestInformation = (
        "executive = self.GetExecutive()\n"
        "info = executive.GetOutputInformation(0)\n"
        f"info.Set(executive.WHOLE_EXTENT(), 0, {dims[0] - 1}, 0, {dims[1] - 1}, 0, {dims[2] - 1})\n"
        f"info.Set(vtk.vtkDataObject.SPACING(), {voxel}, {voxel}, {voxel})\n"
        f"info.Set(vtk.vtkDataObject.ORIGIN(), *{list(make_plume.LO)})\n")
    source.Script = (
        "import sys\n"
        f"sys.path.insert(0, {os.path.join(ROOT, 'scripts')!r})\n"
        "import make_plume\n"
        f"self.GetOutput().ShallowCopy(make_plume.plume_image({voxel}))\n")

    images = GrinSchlieren(Input=source, SceneJSON=json.dumps(plume_scene(pixels)),
                           Quantity=1, GladstoneDale=K_AIR, Interpolation=1)
    images.SelectInputScalars = ["POINTS", "density"]
    img = servermanager.Fetch(images)
    algo = images.GetClientSideObject()
    if algo.LastError is not None or img is None or img.GetNumberOfPoints() == 0:
        raise SystemExit(f"plume_paraview: the pipeline failed: {algo.LastError}")

    # Files: the beam grid with every image, and PNGs to look at
    os.makedirs(out_dir, exist_ok=True)
    from paraview.simple import OutputPort, SaveData
    SaveData(os.path.join(out_dir, "flow.vti"), proxy=images)
    SaveData(os.path.join(out_dir, "shadowgraph.vti"), proxy=OutputPort(images, 1))  # the screen
    from vtkmodules.util.numpy_support import vtk_to_numpy
    import grin.vtk
    nx, ny, _ = img.GetDimensions()
    pd = img.GetPointData()
    get = lambda name: vtk_to_numpy(pd.GetArray(name))  # noqa: E731

    def png(name, values, title, bar, lo, hi, units):
        grin.vtk.write_figure(os.path.join(out_dir, name), np.asarray(values).reshape(ny, nx), title, bar,
                              lo, hi, units)

    png("schlieren.png", get("Schlieren"), "knife-edge schlieren", "grey", 0.0, 2.0, "I/I0")
    png("shadowgraph.png", get("ShadowgraphJacobian"), "shadowgraph (1 / det J)", "grey", 0.0, 2.0, "I/I0")
    bos = get("BOSDisplacementPixels")
    m = float(np.nanmax(np.abs(bos[:, :2])))
    m = m if m > 0 else 1.0
    png("bos_x.png", bos[:, 0], "BOS displacement x", "viridis", -m, m, "camera px")
    png("bos_y.png", bos[:, 1], "BOS displacement y", "viridis", -m, m, "camera px")
    png("bos_warped.png", get("WarpedBackground"), "BOS background as seen", "grey", 0.0, 1.0, "grey")
    png("interferogram.png", get("Interferogram"), "interferogram (infinite fringe)", "grey", 0.0, 1.0, "I/I0")
    summary = {"pipeline": "ProgrammableSource (plume density) -> GrinSchlieren",
               "voxel_mm": voxel, "pixels": [nx, ny], "K": K_AIR,
               "medium_builds": algo.MediumBuilds,
               "files": ["flow.vti", "shadowgraph.vti", "schlieren.png", "shadowgraph.png", "bos_x.png", "bos_y.png",
                         "bos_warped.png", "interferogram.png"]}
    with open(os.path.join(out_dir, "summary.json"), "w", encoding="utf-8") as f:
        json.dump(summary, f, indent=2)
    return img, images


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("output")
    ap.add_argument("--voxel", type=float, default=0.5, help="voxel size of the field (mm)")
    ap.add_argument("--pixels", type=int, nargs=2, help="beam pixels (default: the scene's 240 x 315)")
    a = ap.parse_args()
    img, _ = run(a.output, a.voxel, a.pixels)
    nx, ny, _ = img.GetDimensions()
    print(f"plume_paraview: {nx} x {ny} beam pixels -> {a.output}/flow.vti and PNGs")


if __name__ == "__main__":
    main()
