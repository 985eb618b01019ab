"""The ParaView plugin in pvbatch under mpiexec (docs/paraview.md): seeds split over the
processes (RedistributeDataSet), each process traces its piece with GrinRayTracer, SaveData
writes the distributed result as .pvtp (a piece per process). Rank 0 reads it back and checks
that every seed's polyline is there once, bitwise equal to grin.trace of that seed in one
process. The receiver (GrinReceiver) runs too; its image on rank 0 equals grin.render's.

Run by ctest: mpiexec -n 2 pvbatch plugin_mpi.py OUT_DIR, with PYTHONPATH holding
plugins/paraview/mpi (the getargspec patch for every process) and ParaView's Python files.
"""
import os
import sys

if os.environ.get("GRIN_PARAVIEW_PYTHONPATH"):
    sys.path.insert(0, os.environ["GRIN_PARAVIEW_PYTHONPATH"])

import runpy  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
OUT = sys.argv[1] if len(sys.argv) > 1 else "."
os.makedirs(OUT, exist_ok=True)
loaded = runpy.run_path(os.path.join(ROOT, "plugins", "paraview", "load_grin.py"))
GrinRayTracer, GrinReceiver = loaded["GrinRayTracer"], loaded["GrinReceiver"]
import numpy as np  # noqa: E402
from paraview import simple  # noqa: E402
from vtkmodules.vtkParallelCore import vtkMultiProcessController  # noqa: E402
from vtkmodules.util.numpy_support import vtk_to_numpy  # noqa: E402

import grin  # noqa: E402

failures = []


def check(ok, what):
    print(("ok    " if ok else "FAIL  ") + what)
    if not ok:
        failures.append(what)


ranks = vtkMultiProcessController.GetGlobalController().GetNumberOfProcesses()
check(ranks >= 2, "pvbatch runs %d processes" % ranks)
RAYS = 40
SCENE = os.path.join(ROOT, "data", "scenes", "fiber.json")
line = simple.Line(Point1=[-0.4, 0, 0], Point2=[0.4, 0, 0], Resolution=RAYS - 1)
direction = simple.Calculator(Input=line, ResultArrayName="Direction", Function="0.1*jHat + kHat",
                              ResultArrayType="Double")
# One vertex cell per seed (the line is a single cell), then split the cells over the processes.
vertices = simple.MaskPoints(Input=direction, OnRatio=1, MaximumNumberofPoints=10 * RAYS,
                             GenerateVertices=1, SingleVertexPerCell=1)
split = simple.RedistributeDataSet(Input=vertices)
tracer = GrinRayTracer(Input=split, SceneFileName=SCENE, IntegratorType=3, NumberOfThreads=1)
out = os.path.join(OUT, "plugin_mpi.pvtp")
simple.SaveData(out, proxy=tracer)

# Seeds per process: every process traced its own share.
info = tracer.GetDataInformation()
check(info.GetNumberOfCells() == RAYS, "%d polylines over all processes" % info.GetNumberOfCells())
ids = simple.servermanager.Fetch(simple.ProcessIdScalars(Input=tracer))
owner = ids.GetPointData().GetArray("ProcessId")
starts = vtk_to_numpy(ids.GetLines().GetOffsetsArray())[:-1]
conn0 = vtk_to_numpy(ids.GetLines().GetConnectivityArray())
owner = vtk_to_numpy(owner)[conn0[starts]] if owner is not None else None
counts = [int((owner == k).sum()) for k in range(ranks)] if owner is not None else []
check(len(counts) == ranks and min(counts) > 0, "polylines traced per process: %s" % counts)
pieces = sorted(os.listdir(os.path.join(OUT, "plugin_mpi")))
check(len(pieces) == ranks, "SaveData wrote a piece per process: %s" % pieces)

# Read back (in this process) against grin.trace of each seed, by its start point.
from vtkmodules.vtkIOXML import vtkXMLPPolyDataReader  # noqa: E402
r = vtkXMLPPolyDataReader()
r.SetFileName(out)
r.Update()
pd = r.GetOutput()
check(pd.GetNumberOfCells() == RAYS, "the .pvtp holds %d polylines" % pd.GetNumberOfCells())
scene = grin.Scene.load(SCENE)
xs = np.linspace(-0.4, 0.4, RAYS)
pts = vtk_to_numpy(pd.GetPoints().GetData())
conn = vtk_to_numpy(pd.GetLines().GetConnectivityArray())
offs = vtk_to_numpy(pd.GetLines().GetOffsetsArray())
lines = [pts[conn[offs[c]:offs[c + 1]]] for c in range(pd.GetNumberOfCells())]
# The reference: each polyline's own start (the Line source's points are float32) traced alone.
origins = np.array([p[0] for p in lines])
ref = grin.trace(scene, origins, np.tile([0.0, 0.1, 1.0], (len(lines), 1)), integrator="sharma", threads=1)
ref_pts = np.asarray(ref.points).reshape(-1, 3)
ref_off = np.asarray(ref.offsets)
found = set(int(np.argmin(np.abs(xs - p[0, 0]))) for p in lines)
equal = sum(int(np.array_equal(ref_pts[ref_off[c]:ref_off[c + 1]], p)) for c, p in enumerate(lines))
check(len(found) == RAYS, "every seed's polyline once (%d of %d)" % (len(found), RAYS))
check(equal == RAYS, "%d of %d polylines bitwise equal to grin.trace in one process" % (equal, RAYS))

# The receiver: the image of rank 0 (every process renders it whole; see docs/paraview.md).
light = GrinReceiver(SceneFileName=os.path.join(ROOT, "data", "scenes", "fiber_led.json"),
                     NumberOfPhotons=20000, NumberOfThreads=1)
img = simple.servermanager.Fetch(light)
E = vtk_to_numpy(img.GetPointData().GetArray("Irradiance"))
want = grin.render(grin.Scene.load(os.path.join(ROOT, "data", "scenes", "fiber_led.json")), 20000,
                   threads=1).receivers[0]
check(np.array_equal(E, np.asarray(want.irradiance).ravel()),
      "GrinReceiver under mpiexec: the image equals grin.render's bitwise")
if failures:  # (on success the script ends normally: pvbatch then finalizes MPI on every process)
    sys.exit(1)
