"""Loads plugins/paraview/GrinPlugin.py into ParaView (pvpython/pvbatch, headless) and runs
Line source -> Calculator (Direction) -> grin Ray Tracer -> SaveData (.vtp); reads the file back
and checks the polylines and arrays against the exact parabolic rays of data/scenes/fiber.json.

Run by ctest (tests/CMakeLists.txt): pvpython plugin_pipeline.py OUT_DIR, with GRIN_BUILD_DIR
the build holding grin._native and, where ParaView's Python files are not installed system-wide,
GRIN_PARAVIEW_PYTHONPATH their folder (put first on sys.path, ahead of Debian's python3-vtk9).
Exits non-zero on the first failed check.
"""
import os
import sys

if os.environ.get("GRIN_PARAVIEW_PYTHONPATH"):
    sys.path.insert(0, os.environ["GRIN_PARAVIEW_PYTHONPATH"])

import math  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(OUT, exist_ok=True)
failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


# The shipped loader: the getargspec workaround for ParaView 5.11 on Python 3.11, then LoadPlugin
import runpy  # noqa: E402
loaded = runpy.run_path(os.path.join(ROOT, "plugins", "paraview", "load_grin.py"))
check("GrinRayTracer" in loaded, "load_grin.py loads the plugin, which defines GrinRayTracer")
if failures:
    sys.exit(1)
GrinRayTracer = loaded["GrinRayTracer"]
from paraview.simple import Calculator, Line, SaveData, UpdatePipeline  # noqa: E402

# Seeds: 9 points across the fiber's entrance face, Direction (0, 0.1, 1)
RAYS = 9
line = Line(Point1=[-0.4, 0, 0], Point2=[0.4, 0, 0], Resolution=RAYS - 1)
direction = Calculator(Input=line, ResultArrayName="Direction", Function="0.1*jHat + kHat")
tracer = GrinRayTracer(Input=direction,
                       SceneFileName=os.path.join(ROOT, "data", "scenes", "fiber.json"),
                       IntegratorType=3)  # Sharma, at the scene's step 0.02
out = os.path.join(OUT, "plugin_fiber.vtp")
if os.path.exists(out):
    os.remove(out)
SaveData(out, proxy=tracer)
check(os.path.isfile(out), "SaveData wrote " + out)

# One VTK in the process: ParaView's, not Debian's C++ libvtk 9.1 nor a PyPI wheel
import vtkmodules  # noqa: E402
import grin._native  # noqa: E402,F401
with open("/proc/self/maps") as f:
    maps = f.read()
check("libvtkCommonCore-9.1.so" not in maps and ".venv" not in vtkmodules.__file__,
      "only ParaView's VTK is loaded (vtkmodules from " + os.path.dirname(vtkmodules.__file__) + ")")

# Read the file back with ParaView's VTK and check it
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader  # noqa: E402
from vtkmodules.vtkCommonCore import vtkIdList  # noqa: E402
reader = vtkXMLPolyDataReader()
reader.SetFileName(out)
reader.Update()
pd = reader.GetOutput()
check(pd.GetNumberOfLines() == RAYS, "%d polylines, one per seed (%d)" % (pd.GetNumberOfLines(), RAYS))
pdata, cdata = pd.GetPointData(), pd.GetCellData()
for name in ("RefractiveIndex", "OpticalPathLength", "ArcLength", "RayParameter", "Direction"):
    check(pdata.GetArray(name) is not None, "point array " + name)
for name in ("SeedIds", "ReasonForTermination", "NumberOfSteps"):
    check(cdata.GetArray(name) is not None, "cell array " + name)
if failures:
    sys.exit(1)
check(pdata.GetArray("Direction").GetNumberOfComponents() == 3, "Direction has 3 components")

# Each polyline against the exact ray of the parabolic fiber n^2 = n0^2 (1 - g^2 rho^2) of
# fiber.json, from its own first point and direction, at the end point's t (docs/method.md section 3):
# x(t) = x0 cos Wt + Tx0/W sin Wt (same for y), z = z0 + Tz0 t, W = n0 g, T0 = n(r0) u0.
n0, g = 1.5, 0.512076
W = n0 * g
worst = 0.0
ids = vtkIdList()
for k in range(pd.GetNumberOfLines()):
    pd.GetCellPoints(k, ids)
    first, last = ids.GetId(0), ids.GetId(ids.GetNumberOfIds() - 1)
    r0 = pd.GetPoint(first)
    expected = (-0.4 + 0.8 * k / (RAYS - 1), 0.0, 0.0)
    check(max(abs(a - b) for a, b in zip(r0, expected)) < 1e-7,  # Line makes float points
          "ray %d starts at its seed" % k)
    check(cdata.GetArray("SeedIds").GetTuple1(k) == k, "ray %d: SeedIds %d" % (k, k))
    check(cdata.GetArray("ReasonForTermination").GetTuple1(k) == 1, "ray %d left the box" % k)
    u0 = pdata.GetArray("Direction").GetTuple3(first)
    norm_u = math.sqrt(sum(c * c for c in u0))
    check(abs(norm_u - 1) < 1e-12 and abs(u0[1] / u0[2] - 0.1) < 1e-6,
          "ray %d: Direction at the seed is the unit (0, 0.1, 1)" % k)
    n_start = n0 * math.sqrt(1 - g * g * (r0[0] ** 2 + r0[1] ** 2))
    check(abs(pdata.GetArray("RefractiveIndex").GetTuple1(first) - n_start) < 1e-12,
          "ray %d: RefractiveIndex at the seed is the fiber's n" % k)
    T0 = [n_start * c for c in u0]
    t = pdata.GetArray("RayParameter").GetTuple1(last)
    ex = (r0[0] * math.cos(W * t) + T0[0] / W * math.sin(W * t),
          r0[1] * math.cos(W * t) + T0[1] / W * math.sin(W * t),
          r0[2] + T0[2] * t)
    end = pd.GetPoint(last)
    worst = max(worst, math.sqrt(sum((a - b) ** 2 for a, b in zip(end, ex))))
# Sharma (4th order) at step 0.02 over 12.5 mm: far inside 1e-7 of the exact ray.
check(worst < 1e-7, "end points within %.2e of the exact rays (< 1e-7)" % worst)

# A scene that does not load: the filter fails and its output is empty
bad = GrinRayTracer(Input=direction,
                    SceneFileName=os.path.join(ROOT, "tests", "data", "bad_medium.json"))
UpdatePipeline(proxy=bad)
check(bad.GetDataInformation().GetNumberOfPoints() == 0, "a bad scene gives an empty output")

# The .vdb reader: a grid of the fiber (z in [0, 0.5]) made by `grin convert`, read as image
# data, every point in the region against the parabolic profile at its world position (clamped
# at the cladding's 1.45, which is also the background)
import subprocess  # noqa: E402
GrinVDBReader = loaded.get("GrinVDBReader")
check(GrinVDBReader is not None, "the plugin defines GrinVDBReader")
build = os.environ.get("GRIN_BUILD_DIR") or os.path.join(ROOT, "build")
vdb = os.path.join(OUT, "plugin_fiber.vdb")
if os.path.exists(vdb):
    os.remove(vdb)
subprocess.run([os.path.join(build, "bin", "grin"), "convert",
                os.path.join(ROOT, "data", "scenes", "fiber.json"), "-o", vdb,
                "--voxel-size", "0.05", "--region", "-0.6", "-0.6", "0", "0.6", "0.6", "0.5",
                "--min-index", "1.45"], check=True, stdout=subprocess.DEVNULL)
if GrinVDBReader is not None:
    from paraview import servermanager  # noqa: E402
    grid = GrinVDBReader(FileName=vdb, GridName="n")
    img = servermanager.Fetch(grid)
    check(img is not None and img.GetNumberOfPoints() > 0 and img.GetPointData().GetArray("n") is not None,
          "GrinVDBReader gives image data with the point array n")
    if img is not None and img.GetNumberOfPoints() > 0:
        check(abs(img.GetSpacing()[0] - 0.05) < 1e-12, "spacing is the voxel size 0.05")
        arr = img.GetPointData().GetArray("n")
        worst = 0.0
        for i in range(0, img.GetNumberOfPoints(), 7):
            x, y, z = img.GetPoint(i)
            if not (-1e-9 <= z <= 0.5 + 1e-9):
                continue  # the padding beyond the region holds the background
            exact = max(1.45, n0 * math.sqrt(max(0.0, 1 - g * g * (x * x + y * y))))
            worst = max(worst, abs(arr.GetTuple1(i) - exact))
        check(worst < 1e-6, "n at the image points equals the fiber's profile (%.1e, float storage)" % worst)
    missing = GrinVDBReader(FileName=vdb, GridName="density")
    UpdatePipeline(proxy=missing)
    check(missing.GetDataInformation().GetNumberOfPoints() == 0, "a missing grid gives an empty output")

# The receiver source: a point source of 1 W under a receiving plane; the image's total power
# against the budget, its grid on the plane
GrinReceiver = loaded.get("GrinReceiver")
check(GrinReceiver is not None, "the plugin defines GrinReceiver")
if GrinReceiver is not None:
    import json  # noqa: E402
    scene_file = os.path.join(OUT, "receiver_scene.json")
    with open(scene_file, "w") as f:
        json.dump({"units": "m", "bounds": {"min": [-3, -3, -3], "max": [3, 3, 3]},
                   "medium": {"type": "homogeneous", "n": 1},
                   "objects": [{"name": "plane", "surface": "receiver",
                                "shape": {"type": "plane", "point": [0, 0, 1], "normal": [0, 0, 1]}}],
                   "sources": [{"type": "point", "position": [0, 0, 0], "power": 1}],
                   "receivers": [{"object": "plane", "u": [1, 0, 0], "size": [2, 2],
                                  "pixels": [10, 10]}]}, f)
    from paraview import servermanager  # noqa: E402
    light = GrinReceiver(SceneFileName=scene_file, NumberOfPhotons=40000, Seed=3)
    img = servermanager.Fetch(light)
    ok = img is not None and img.GetNumberOfPoints() == 100
    check(ok, "GrinReceiver gives a 10 x 10 image")
    if ok:
        E = img.GetPointData().GetArray("Irradiance")
        check(E is not None and img.GetPointData().GetArray("PhotonNoise") is not None,
              "arrays Irradiance and PhotonNoise")
        total = sum(E.GetTuple1(i) for i in range(100)) * 0.2 * 0.2
        # The 2 x 2 square at distance 1 subtends 4 atan(1 / sqrt(3)) / (4 pi) = 1/6 of the sphere
        check(abs(total - 1.0 / 6.0) < 0.01, "power on the grid %.4f W = 1/6 W of the source" % total)
        check(abs(img.GetPoint(0)[2] - 1.0) < 1e-12 and abs(img.GetPoint(0)[0] + 0.9) < 1e-12,
              "pixel (0, 0) centred at (-0.9, -0.9, 1)")

# A field from the pipeline: ParaView's Wavelet (image data) read as a density (n = 1 + K rho)
# by Grin Schlieren; the beam's deflection must equal, bit for bit, the numpy route through
# grin.Medium.from_array + Scene.from_json, and the medium is built once until the input changes.
GrinSchlieren = loaded.get("GrinSchlieren")
check(GrinSchlieren is not None, "the plugin defines GrinSchlieren")
if GrinSchlieren is not None:
    import json  # noqa: E402
    import numpy as np  # noqa: E402
    from paraview import servermanager  # noqa: E402
    from paraview.simple import Wavelet  # noqa: E402
    from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
    import grin  # noqa: E402
    import grin.vtk  # noqa: E402
    flow_scene = os.path.join(OUT, "wavelet_schlieren.json")
    with open(flow_scene, "w") as f:
        json.dump({"bounds": {"min": [-8, -8, -8], "max": [8, 8, 8]}, "medium": "field",
                   "integrator": {"step": 0.25},
                   "schlieren": {"beam": {"center": [0, 0, -8], "size": [16, 16], "pixels": [16, 12]}}}, f)
    wavelet = Wavelet()
    schl = GrinSchlieren(Input=wavelet, SceneFileName=flow_scene, Quantity=1, GladstoneDale=1e-6)
    schl.SelectInputScalars = ["POINTS", "RTData"]
    img = servermanager.Fetch(schl)
    ok = img is not None and img.GetNumberOfPoints() == 16 * 12
    check(ok, "GrinSchlieren gives a 16 x 12 beam image")
    if ok:
        eps = vtk_to_numpy(img.GetPointData().GetArray("Deflection"))[:, 0].reshape(12, 16)
        field = servermanager.Fetch(wavelet)
        medium = grin.vtk.image_data_to_medium(field, "RTData", "density", K=1e-6)
        with open(flow_scene) as f:
            direct = grin.Scene.from_json(f.read(), media={"field": medium}).schlieren()
        check(np.array_equal(eps, direct["eps_x"]), "Deflection equals the numpy route bit for bit")
        check(np.nanmax(np.abs(eps)) > 1e-6, "the field deflects the beam (max %.3g rad)" % np.nanmax(np.abs(eps)))
        # In world coordinates: the beam grid on the exit plane z = 8 at the pixel centres, the
        # shadowgraph screen (D = 0, bin 4) on port 1.
        check(np.allclose(img.GetOrigin(), [-8 + 0.5, -8 + 16 / 24, 8], atol=1e-12),
              "the beam grid lies on the exit plane (origin %s)" % (img.GetOrigin(),))
        screen = servermanager.Fetch(schl, idx=1)
        ok = screen is not None and screen.GetDimensions() == (4, 3, 1)
        check(ok, "port 1 is the 4 x 3 shadowgraph screen")
        if ok:
            check(all(screen.GetPointData().GetArray(n) is not None
                      for n in ("Shadowgraph", "ShadowgraphNoise", "RayCounts")),
                  "the screen holds Shadowgraph, ShadowgraphNoise and RayCounts")
            check(np.allclose(screen.GetOrigin(), [-8 + 2, -8 + 8 / 3, 8], atol=1e-12),
                  "the screen lies on the exit plane (D = 0) (origin %s)" % (screen.GetOrigin(),))
        algo = schl.GetClientSideObject()
        builds = algo.MediumBuilds
        schl.NumberOfThreads = 1  # a property that does not touch the field
        servermanager.Fetch(schl)
        check(algo.MediumBuilds == builds, "the medium is not rebuilt when the field did not change")
        schl.GladstoneDale = 2e-6
        servermanager.Fetch(schl)
        check(algo.MediumBuilds == builds + 1, "and rebuilt when K changes")

# The field from the pipeline under the tracer: Grin Field Ray Tracer (the Wavelet as a density
# on port 0, seeds on port 1, the scene as JSON text with neither medium nor box) must give the
# paths of the file route, Wavelet -> .vti -> `grin convert` -> .vdb + scene file -> Grin Ray
# Tracer, bit for bit (the same voxels; the image's extent starts at 0, so the same transform).
GrinFieldRayTracer = loaded.get("GrinFieldRayTracer")
check(GrinFieldRayTracer is not None, "the plugin defines GrinFieldRayTracer")
if GrinFieldRayTracer is not None:
    import json  # noqa: E402
    import numpy as np  # noqa: E402
    from paraview import servermanager  # noqa: E402
    from paraview.simple import Wavelet  # noqa: E402
    from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402
    wave = Wavelet(WholeExtent=[0, 20, 0, 20, 0, 20], Center=[10, 10, 10])
    vti = os.path.join(OUT, "wavelet.vti")
    vdb = os.path.join(OUT, "wavelet.vdb")
    for f in (vti, vdb):
        if os.path.exists(f):
            os.remove(f)
    SaveData(vti, proxy=wave)
    subprocess.run([os.path.join(build, "bin", "grin"), "convert", vti, "-o", vdb, "-K", "1e-5",
                    "--array", "RTData", "-q"], check=True)
    wave_scene = os.path.join(OUT, "wavelet_rays.json")
    with open(wave_scene, "w") as f:
        json.dump({"bounds": {"min": [0, 0, 0], "max": [20, 20, 20]},
                   "medium": {"type": "vdb", "file": vdb, "interpolation": "tricubic"},
                   "integrator": {"type": "rk4", "step": 0.1},
                   "seeds": [{"type": "rays", "rays": [{"origin": [10, 10, 0], "direction": [0, 0, 1]}]}]}, f)
    wline = Line(Point1=[3, 4, 0], Point2=[17, 15, 0], Resolution=6)
    wseeds = Calculator(Input=wline, ResultArrayName="Direction", Function="0.05*iHat + kHat")
    by_file = servermanager.Fetch(GrinRayTracer(Input=wseeds, SceneFileName=wave_scene))
    field_rays = GrinFieldRayTracer(Input=wave, Source=wseeds, Quantity=1, GladstoneDale=1e-5,
                                    SceneJSON=json.dumps({"integrator": {"type": "rk4", "step": 0.1}}))
    field_rays.SelectInputScalars = ["POINTS", "RTData"]
    by_field = servermanager.Fetch(field_rays)
    ok = by_field is not None and by_field.GetNumberOfLines() == 7
    check(ok, "GrinFieldRayTracer gives 7 polylines from a field on Input and seeds on Source")
    if ok:
        a = vtk_to_numpy(by_file.GetPoints().GetData())
        b = vtk_to_numpy(by_field.GetPoints().GetData())
        check(a.shape == b.shape and np.array_equal(a, b),
              "GrinFieldRayTracer's paths equal the .vdb + scene file route's bit for bit")
        d = vtk_to_numpy(by_field.GetPointData().GetArray("Direction"))
        check(np.ptp(d[:, 1]) > 1e-4, "the field bends the rays (direction y spread %.2g)" % np.ptp(d[:, 1]))
        algo = field_rays.GetClientSideObject()
        builds = algo.MediumBuilds
        field_rays.MaximumPropagation = 10.0
        servermanager.Fetch(field_rays)
        check(algo.MediumBuilds == builds, "the tracer's medium is not rebuilt for a tracer property")
        field_rays.Tolerance = 1e-3
        servermanager.Fetch(field_rays)
        check(algo.MediumBuilds == builds + 1, "and rebuilt when the tolerance changes")

# A field on box voxels (spacing 1 x 1.25 x 0.8, as CFD grids are), read by ParaView's .vti
# reader: Grin Field Ray Tracer takes it as it is (no resampling) and gives the paths of the file
# route through `grin convert` of the same .vti, bit for bit.
if GrinFieldRayTracer is not None:
    from paraview.simple import XMLImageDataReader  # noqa: E402
    from vtkmodules.util.numpy_support import numpy_to_vtk  # noqa: E402
    from vtkmodules.vtkCommonDataModel import vtkImageData  # noqa: E402
    from vtkmodules.vtkIOXML import vtkXMLImageDataWriter  # noqa: E402
    box_vti = os.path.join(OUT, "box_voxels.vti")
    box_vdb = os.path.join(OUT, "box_voxels.vdb")
    for f in (box_vti, box_vdb):
        if os.path.exists(f):
            os.remove(f)
    nx, ny, nz, hs = 21, 17, 26, (1.0, 1.25, 0.8)
    zz, yy, xx = np.meshgrid(np.arange(nz) * hs[2], np.arange(ny) * hs[1], np.arange(nx) * hs[0], indexing="ij")
    rho = 80 * np.exp(-((xx - 10) ** 2 + 0.5 * (yy - 9) ** 2 + 0.3 * (zz - 10) ** 2) / 30)
    im = vtkImageData()
    im.SetDimensions(nx, ny, nz)
    im.SetSpacing(*hs)
    arr = numpy_to_vtk(rho.ravel(), deep=True)
    arr.SetName("rho")
    im.GetPointData().AddArray(arr)
    wr = vtkXMLImageDataWriter()
    wr.SetFileName(box_vti)
    wr.SetInputData(im)
    wr.Write()
    subprocess.run([os.path.join(build, "bin", "grin"), "convert", box_vti, "-o", box_vdb, "-K", "1e-5",
                    "--array", "rho", "-q"], check=True)
    box_scene = os.path.join(OUT, "box_voxels_rays.json")
    with open(box_scene, "w") as f:
        json.dump({"bounds": {"min": [0, 0, 0], "max": [20, 20, 20]},
                   "medium": {"type": "vdb", "file": box_vdb, "interpolation": "tricubic"},
                   "integrator": {"type": "rk4", "step": 0.1}}, f)
    by_file = servermanager.Fetch(GrinRayTracer(Input=wseeds, SceneFileName=box_scene))
    box_rays = GrinFieldRayTracer(Input=XMLImageDataReader(FileName=[box_vti]), Source=wseeds, Quantity=1,
                                  GladstoneDale=1e-5,
                                  SceneJSON=json.dumps({"integrator": {"type": "rk4", "step": 0.1}}))
    box_rays.SelectInputScalars = ["POINTS", "rho"]
    by_field = servermanager.Fetch(box_rays)
    ok = by_field is not None and by_field.GetNumberOfLines() == 7
    check(ok, "GrinFieldRayTracer traces a field of box voxels (7 polylines)")
    if ok:
        a = vtk_to_numpy(by_file.GetPoints().GetData())
        b = vtk_to_numpy(by_field.GetPoints().GetData())
        check(a.shape == b.shape and np.array_equal(a, b),
              "on box voxels its paths equal the grin convert + scene file route's bit for bit")
        d = vtk_to_numpy(by_field.GetPointData().GetArray("Direction"))
        check(np.ptp(d[:, 0]) > 1e-4, "the field bends the rays (direction x spread %.2g)" % np.ptp(d[:, 0]))

# scripts/plume_paraview.py: the plume's flow images from a pipeline with no scene or grid file
# equal `grin convert` + `grin schlieren` on the same voxels, bit for bit.
plume_mod = runpy.run_path(os.path.join(ROOT, "scripts", "plume_paraview.py"), run_name="plume_paraview")
pv_dir = os.path.join(OUT, "plume_pv")
img, _ = plume_mod["run"](pv_dir, voxel=2.0, pixels=(24, 30))
missing = [f for f in ("flow.vti", "schlieren.png", "shadowgraph.png", "bos_x.png", "interferogram.png")
           if not os.path.isfile(os.path.join(pv_dir, f))]  # (the builtin all() is shadowed here)
check(not missing, "plume_paraview.py wrote flow.vti and the PNGs (missing: %s)" % missing)
cli_dir = os.path.join(OUT, "plume_cli")
os.makedirs(cli_dir, exist_ok=True)
sys.path.insert(0, os.path.join(ROOT, "scripts"))
import make_plume  # noqa: E402
from vtkmodules.vtkIOXML import vtkXMLImageDataReader, vtkXMLImageDataWriter  # noqa: E402
w = vtkXMLImageDataWriter()
w.SetFileName(os.path.join(cli_dir, "plume.vti"))
w.SetInputData(make_plume.plume_image(2.0))
w.Write()
grin_exe = os.path.join(build, "bin", "grin")
subprocess.run([grin_exe, "convert", os.path.join(cli_dir, "plume.vti"), "-o",
                os.path.join(cli_dir, "plume.vdb"), "-K", "2.26e-4", "--overwrite", "-q"], check=True)
cli_scene = plume_mod["plume_scene"]((24, 30))
cli_scene["medium"] = {"type": "vdb", "file": os.path.join(cli_dir, "plume.vdb"), "interpolation": "tricubic"}
with open(os.path.join(cli_dir, "scene.json"), "w") as f:
    json.dump(cli_scene, f)
subprocess.run([grin_exe, "schlieren", os.path.join(cli_dir, "scene.json"), "-o", os.path.join(cli_dir, "out"),
                "--overwrite", "-q"], check=True)
r = vtkXMLImageDataReader()
r.SetFileName(os.path.join(cli_dir, "out", "flow.vti"))
r.Update()
cli = r.GetOutput().GetPointData()
check(img.GetOrigin() == r.GetOutput().GetOrigin() and img.GetSpacing() == r.GetOutput().GetSpacing(),
      "plume_paraview.py's beam grid lies where grin schlieren's does")
for name in [cli.GetArrayName(i) for i in range(cli.GetNumberOfArrays())]:
    got = img.GetPointData().GetArray(name)
    x = vtk_to_numpy(got) if got is not None else None
    y = vtk_to_numpy(cli.GetArray(name))
    check(x is not None and x.shape == y.shape and np.array_equal(x, y, equal_nan=True),
          "plume_paraview.py's %s equals grin schlieren's bit for bit" % name)
check(np.nanmax(np.abs(vtk_to_numpy(img.GetPointData().GetArray("Deflection")))) > 1e-5,
      "the plume deflects the beam")

print("%d failed checks" % len(failures))
sys.exit(1 if failures else 0)
