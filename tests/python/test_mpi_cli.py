"""grin trace under mpiexec writing a parallel VTK file (docs/mpi.md): the .pvtp read back with
VTK holds the one-process run's polylines, in the same order, with the same points and arrays
bit for bit, SeedIds numbering the seeds across the pieces. Skipped without mpiexec or in a
build without MPI (tests/mpi/mpi_runs.py under ctest covers the rest)."""

import os
import pathlib
import shutil
import subprocess

import numpy as np
import pytest
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader, vtkXMLPPolyDataReader

ROOT = pathlib.Path(__file__).resolve().parents[2]


def built_with_mpi(grin_exe):
    cache = pathlib.Path(grin_exe).resolve().parents[1] / "CMakeCache.txt"
    return cache.exists() and "GRIN_MPI:BOOL=ON" in cache.read_text()


def read(reader, path):
    r = reader()
    r.SetFileName(str(path))
    r.Update()
    return r.GetOutput()


def test_pvtp_pieces_hold_the_plain_run(tmp_path, grin_exe):
    mpiexec = shutil.which("mpiexec")
    if not mpiexec or not built_with_mpi(grin_exe):
        pytest.skip("no mpiexec, or grin built without MPI")
    scene = ROOT / "data" / "scenes" / "fiber.json"
    subprocess.run([grin_exe, "trace", scene, "-o", tmp_path / "plain.vtp", "-q"], check=True)
    cmd = [mpiexec, "-n", "3", "--oversubscribe"]
    if os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    subprocess.run(cmd + [grin_exe, "trace", scene, "-o", tmp_path / "split.pvtp", "-q"], check=True)
    assert sorted(p.name for p in (tmp_path / "split").iterdir()) == [f"split_{k}.vtp" for k in range(3)]
    a = read(vtkXMLPolyDataReader, tmp_path / "plain.vtp")
    b = read(vtkXMLPPolyDataReader, tmp_path / "split.pvtp")
    assert b.GetNumberOfCells() == a.GetNumberOfCells() > 3
    assert b.GetNumberOfPoints() == a.GetNumberOfPoints()
    assert np.array_equal(vtk_to_numpy(a.GetPoints().GetData()), vtk_to_numpy(b.GetPoints().GetData()))
    for data in ("GetPointData", "GetCellData"):
        da, db = getattr(a, data)(), getattr(b, data)()
        names = [da.GetArrayName(k) for k in range(da.GetNumberOfArrays())]
        assert names == [db.GetArrayName(k) for k in range(db.GetNumberOfArrays())]
        for n in names:
            assert np.array_equal(vtk_to_numpy(da.GetArray(n)), vtk_to_numpy(db.GetArray(n))), n
    # Polylines in seed order: the same cells over the same point ids once the pieces are
    # appended (the reader offsets each piece's ids).
    ca = vtk_to_numpy(a.GetLines().GetConnectivityArray())
    cb = vtk_to_numpy(b.GetLines().GetConnectivityArray())
    assert np.array_equal(ca, cb)
