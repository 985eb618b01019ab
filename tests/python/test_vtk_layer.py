"""grin.vtk with the VTK that pip installed: polydata with the C++ writer's arrays, the RayTracer
algorithm in a pipeline, pyvista when present."""

import json
import subprocess
import sys

import numpy as np
import pytest

import grin
import grin.vtk

vtk_to_numpy = pytest.importorskip("vtkmodules.util.numpy_support").vtk_to_numpy

N0, G = 1.5, 0.5
SCENE = {
    "bounds": {"min": [-2, -2, 0], "max": [2, 2, 30]},
    "medium": {"type": "parabolic", "n0": N0, "g": G},
    "integrator": {"type": "sharma", "step": 0.01},
    "seeds": [{"type": "rays", "rays": [
        {"origin": [0.3, 0.0, 0.0], "direction": [0.0, 0.15, 1.0]},
        {"origin": [0.0, -0.2, 0.0], "direction": [0.1, 0.05, 1.0]},
        {"origin": [9.0, 0.0, 0.0], "direction": [0.0, 0.0, 1.0]}]}],  # outside: one point
}


def test_importing_grin_vtk_does_not_import_vtk():
    code = "import sys, grin.vtk; assert not any(m.startswith('vtk') for m in sys.modules)"
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.fixture(scope="module")
def scene():
    return grin.Scene.from_json(SCENE)


@pytest.fixture(scope="module")
def paths(scene):
    return scene.trace()


def cells_of(pd):
    conn = vtk_to_numpy(pd.GetLines().GetConnectivityArray())
    offs = vtk_to_numpy(pd.GetLines().GetOffsetsArray())
    return [conn[offs[k]:offs[k + 1]] for k in range(len(offs) - 1)]


def test_polydata_holds_the_arrays_of_the_cpp_writer(paths):
    pd = grin.vtk.paths_to_polydata(paths)
    M = len(paths.points)
    assert pd.GetNumberOfPoints() == M and pd.GetNumberOfLines() == 3 == pd.GetNumberOfCells()
    assert pd.GetPoints().GetData().GetClassName() == "vtkDoubleArray"
    np.testing.assert_array_equal(vtk_to_numpy(pd.GetPoints().GetData()), paths.points)
    pdata, cdata = pd.GetPointData(), pd.GetCellData()
    names = [pdata.GetArrayName(i) for i in range(pdata.GetNumberOfArrays())]
    assert sorted(names) == sorted(["RefractiveIndex", "OpticalPathLength", "ArcLength",
                                    "RayParameter", "Direction", "SurfaceEvent"])
    assert pdata.GetArray("SurfaceEvent").GetClassName() == "vtkIntArray"
    for name, field in [("RefractiveIndex", "n"), ("OpticalPathLength", "L"), ("ArcLength", "s"),
                        ("RayParameter", "t"), ("Direction", "direction")]:
        a = pdata.GetArray(name)
        assert a.GetClassName() == "vtkDoubleArray"
        assert a.GetNumberOfComponents() == (3 if name == "Direction" else 1)
        np.testing.assert_array_equal(vtk_to_numpy(a), getattr(paths, field))
    assert pdata.GetScalars().GetName() == "RefractiveIndex"
    cnames = [cdata.GetArrayName(i) for i in range(cdata.GetNumberOfArrays())]
    assert sorted(cnames) == ["NumberOfSteps", "ReasonForTermination", "SeedIds"]
    assert cdata.GetArray("SeedIds").GetClassName() == "vtkIdTypeArray"
    assert cdata.GetArray("ReasonForTermination").GetClassName() == "vtkIntArray"
    assert cdata.GetArray("NumberOfSteps").GetClassName() == "vtkIdTypeArray"
    assert list(vtk_to_numpy(cdata.GetArray("SeedIds"))) == [0, 1, 2]
    assert list(vtk_to_numpy(cdata.GetArray("ReasonForTermination"))) == [1, 1, 2]
    assert list(vtk_to_numpy(cdata.GetArray("NumberOfSteps"))) == list(paths.steps)
    cells = cells_of(pd)
    for k in range(2):
        assert list(cells[k]) == list(range(paths.offsets[k], paths.offsets[k + 1]))
    # The seed outside the box has one point: a line from it to itself, as the C++ writer does.
    assert list(cells[2]) == [paths.offsets[2]] * 2


def test_polydata_survives_a_vtp_round_trip(tmp_path, paths):
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPolyDataWriter
    w = vtkXMLPolyDataWriter()
    w.SetFileName(str(tmp_path / "p.vtp"))
    w.SetInputData(paths.to_vtk())
    assert w.Write() == 1
    r = vtkXMLPolyDataReader()
    r.SetFileName(str(tmp_path / "p.vtp"))
    r.Update()
    back = r.GetOutput()
    np.testing.assert_array_equal(vtk_to_numpy(back.GetPointData().GetArray("RayParameter")),
                                  paths.t)
    assert back.GetNumberOfLines() == 3


def seeds_polydata(origins, directions, wavelengths=None):
    from vtkmodules.util.numpy_support import numpy_to_vtk
    from vtkmodules.vtkCommonCore import vtkPoints
    from vtkmodules.vtkCommonDataModel import vtkPolyData
    pd = vtkPolyData()
    pts = vtkPoints()
    pts.SetData(numpy_to_vtk(np.asarray(origins, dtype=float), deep=1))
    pd.SetPoints(pts)
    d = numpy_to_vtk(np.asarray(directions, dtype=float), deep=1)
    d.SetName("Direction")
    pd.GetPointData().AddArray(d)
    if wavelengths is not None:
        w = numpy_to_vtk(np.asarray(wavelengths, dtype=float), deep=1)
        w.SetName("Wavelength")
        pd.GetPointData().AddArray(w)
    return pd


def test_ray_tracer_runs_in_a_pipeline(tmp_path, scene):
    from vtkmodules.vtkFiltersCore import vtkAppendPolyData
    from vtkmodules.vtkCommonExecutionModel import vtkTrivialProducer
    path = tmp_path / "fiber.json"
    path.write_text(json.dumps(SCENE))
    origins, directions, _ = scene.seeds
    producer = vtkTrivialProducer()
    producer.SetOutput(seeds_polydata(origins[:2], directions[:2], [500.0, 600.0]))
    tracer = grin.vtk.RayTracer()
    tracer.SetFileName(path)
    tracer.SetInputConnection(producer.GetOutputPort())
    downstream = vtkAppendPolyData()  # any consumer: the output flows on through the pipeline
    downstream.AddInputConnection(tracer.GetOutputPort())
    downstream.Update()
    assert tracer.LastError is None
    out = downstream.GetOutput()
    expect = grin.trace(scene, origins[:2], directions[:2])
    assert out.GetNumberOfLines() == 2
    np.testing.assert_array_equal(vtk_to_numpy(out.GetPoints().GetData()), expect.points)
    np.testing.assert_array_equal(
        vtk_to_numpy(out.GetPointData().GetArray("OpticalPathLength")), expect.L)

    # Properties reach the tracer, and changing one re-executes the pipeline.
    tracer.SetMaximumNumberOfSteps(7)
    downstream.Update()
    out = downstream.GetOutput()
    assert list(vtk_to_numpy(out.GetCellData().GetArray("ReasonForTermination"))) == [5, 5]
    assert list(vtk_to_numpy(out.GetCellData().GetArray("NumberOfSteps"))) == [7, 7]
    tracer.SetMaximumNumberOfSteps(None)
    tracer.SetMaximumPropagation(2.0)
    tracer.SetIntegratorType(tracer.ADAPTIVE)
    tracer.SetMaximumError(1e-10)
    tracer.SetInitialIntegrationStep(0.05)
    tracer.Update()
    out = tracer.GetOutput()
    s = vtk_to_numpy(out.GetPointData().GetArray("ArcLength"))
    assert s.max() == pytest.approx(2.0, abs=1e-9)
    assert list(vtk_to_numpy(out.GetCellData().GetArray("ReasonForTermination"))) == [4, 4]
    adaptive = grin.trace(scene, origins[:2], directions[:2], integrator="adaptive",
                          tolerance=1e-10, step=0.05, max_propagation=2.0)
    np.testing.assert_array_equal(vtk_to_numpy(out.GetPoints().GetData()), adaptive.points)
    tracer.SetIntegratorType("rk4")
    assert tracer.GetIntegratorType() == tracer.RK4
    with pytest.raises(ValueError):
        tracer.SetIntegratorType("leapfrog")


def test_ray_tracer_reports_errors(tmp_path, scene):
    origins, directions, _ = scene.seeds
    from vtkmodules.vtkCommonCore import vtkObject
    vtkObject.GlobalWarningDisplayOff()
    try:
        tracer = grin.vtk.RayTracer()
        tracer.SetInputDataObject(seeds_polydata(origins, directions))
        bad = dict(SCENE, medium={"type": "parabolic", "n0": -1, "g": G})
        path = tmp_path / "bad.json"
        path.write_text(json.dumps(bad))
        tracer.SetFileName(path)
        tracer.Update()
        assert isinstance(tracer.LastError, grin.GrinError)
        assert "/medium/n0" in str(tracer.LastError)

        no_dir = seeds_polydata(origins, directions)
        no_dir.GetPointData().RemoveArray("Direction")
        good = tmp_path / "good.json"
        good.write_text(json.dumps(SCENE))
        tracer.SetFileName(good)
        tracer.SetInputDataObject(no_dir)
        tracer.Update()
        assert "Direction" in str(tracer.LastError)
    finally:
        vtkObject.GlobalWarningDisplayOn()


def test_to_pyvista(paths):
    pv = pytest.importorskip("pyvista")
    mesh = paths.to_pyvista()
    assert isinstance(mesh, pv.PolyData)
    np.testing.assert_array_equal(mesh.point_data["RefractiveIndex"], paths.n)
    assert mesh.n_lines == 3
