"""grin's results as VTK data, with whatever VTK Python is installed (PyPI vtk, ParaView's, ...).

grin._native never links VTK (two VTK builds in one process crash): this module hands numpy
arrays to the VTK that Python already has. VTK is imported on first use only.

    pd = grin.vtk.paths_to_polydata(paths)   # vtkPolyData, the arrays of the C++ writer
    mesh = grin.vtk.to_pyvista(paths)        # needs pyvista
    tracer = grin.vtk.RayTracer()            # a VTK algorithm: seed points in, polylines out
    img = grin.vtk.index_grid_to_image_data(grin.read_vdb("fiber.vdb"))   # vtkImageData, array n
    reader = grin.vtk.VdbReader()            # a VTK source: a .vdb index grid as image data

The polydata holds one polyline per ray (a ray of one point: a line from the point to itself, as
the C++ writer does), point arrays RefractiveIndex, OpticalPathLength, ArcLength, RayParameter
(double) and Direction (double, 3 components), and cell arrays SeedIds (vtkIdType),
ReasonForTermination (int) and NumberOfSteps (vtkIdType).
"""

import os

import numpy as np

POINT_ARRAYS = {"RefractiveIndex": "n", "OpticalPathLength": "L", "ArcLength": "s",
                "RayParameter": "t", "Direction": "direction"}
CELL_ARRAYS = ("SeedIds", "ReasonForTermination", "NumberOfSteps")


def _vtk():
    from vtkmodules import vtkCommonCore, vtkCommonDataModel
    from vtkmodules.util import numpy_support
    return vtkCommonCore, vtkCommonDataModel, numpy_support


def _lines(offsets):
    """Connectivity and offsets of the polylines; rays of one point become a degenerate line."""
    offsets = np.asarray(offsets, dtype=np.int64)
    counts = np.diff(offsets)
    single = counts == 1
    conn = np.arange(offsets[-1], dtype=np.int64)
    if single.any():
        conn = np.insert(conn, offsets[1:][single], offsets[:-1][single])
    cell_offsets = np.concatenate([[0], np.cumsum(np.where(single, 2, counts))]).astype(np.int64)
    return conn, cell_offsets


def paths_to_polydata(paths, seed_ids=None):
    """vtkPolyData of the traced rays (a grin.Paths); seed_ids replaces 0..N-1 in SeedIds."""
    core, dm, ns = _vtk()

    def make(cls, name, values, components=1):
        # The same array classes as the C++ writer (vtkDoubleArray, vtkIdTypeArray, vtkIntArray),
        # filled through a numpy view of their own memory.
        a = cls()
        a.SetName(name)
        a.SetNumberOfComponents(components)
        values = np.asarray(values)
        a.SetNumberOfTuples(len(values))
        if len(values):
            view = ns.vtk_to_numpy(a)
            view[...] = values.reshape(view.shape)
        return a

    pd = dm.vtkPolyData()
    pts = core.vtkPoints()
    pts.SetDataTypeToDouble()
    pts.SetData(make(core.vtkDoubleArray, "Points", np.asarray(paths.points).reshape(-1, 3), 3))
    pd.SetPoints(pts)

    conn, cell_offsets = _lines(paths.offsets)
    cells = dm.vtkCellArray()
    cells.SetData(make(core.vtkIdTypeArray, "offsets", cell_offsets),
                  make(core.vtkIdTypeArray, "connectivity", conn))
    pd.SetLines(cells)

    pdata = pd.GetPointData()
    for name, field in POINT_ARRAYS.items():
        values = getattr(paths, field)
        pdata.AddArray(make(core.vtkDoubleArray, name, values, 3 if name == "Direction" else 1))
    if getattr(paths, "surface_event", None) is not None:
        pdata.AddArray(make(core.vtkIntArray, "SurfaceEvent", paths.surface_event))
    pdata.SetActiveScalars("RefractiveIndex")

    n = len(paths.offsets) - 1
    ids = np.arange(n) if seed_ids is None else np.asarray(seed_ids)
    if ids.shape != (n,):
        raise ValueError(f"seed_ids must have shape ({n},), got {ids.shape}")
    cdata = pd.GetCellData()
    cdata.AddArray(make(core.vtkIdTypeArray, "SeedIds", ids))
    cdata.AddArray(make(core.vtkIntArray, "ReasonForTermination", paths.reasons))
    cdata.AddArray(make(core.vtkIdTypeArray, "NumberOfSteps", paths.steps))
    return pd


def to_pyvista(paths):
    """pyvista.PolyData of the traced rays; ImportError when pyvista is not installed."""
    try:
        import pyvista
    except ImportError as e:
        raise ImportError("grin.vtk.to_pyvista needs pyvista (pip install pyvista)") from e
    return pyvista.wrap(paths_to_polydata(paths))


class _AlgorithmMixin:
    """What grin's VTK algorithms share: properties that mark the algorithm modified when they
    change, a scene or data file name, GetOutput, and errors reported through VTK and kept in
    LastError (RequestData / RequestInformation then return 0)."""

    def _set(self, attr, value):
        if getattr(self, attr) != value:
            setattr(self, attr, value)
            self.Modified()

    def SetFileName(self, path):
        self._set("_file", None if path is None else os.fspath(path))

    def GetFileName(self):
        return self._file

    def GetOutput(self, port=0):
        """The output data object (as GetOutput of a C++ algorithm)."""
        return self.GetOutputDataObject(port)

    def _fail(self, e):
        self.LastError = e
        from vtkmodules.vtkCommonCore import vtkOutputWindow
        vtkOutputWindow.GetInstance().DisplayErrorText(
            f"grin.vtk.{type(self).__name__}: {e}\n")
        return 0


def _algorithm_base():
    from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
    return VTKPythonAlgorithmBase


def index_grid_to_image_data(grid):
    """vtkImageData of a grin.IndexGrid: point array 'n' (float), origin and spacing in world
    units, point (i, j, k) at origin + spacing * (i, j, k) (as the C++ vtkGrinVDBReader)."""
    core, dm, ns = _vtk()
    img = dm.vtkImageData()
    img.SetDimensions(*grid.dimensions)
    img.SetOrigin(*grid.origin)
    img.SetSpacing(grid.spacing, grid.spacing, grid.spacing)
    arr = ns.numpy_to_vtk(np.ascontiguousarray(grid.values).ravel(), deep=True,
                          array_type=core.VTK_FLOAT)
    arr.SetName("n")
    img.GetPointData().SetScalars(arr)
    return img


def receiver_to_image_data(receiver):
    """vtkImageData of a grin.ReceiverImage, as the C++ writer makes it (`grin render`'s VTI):
    nx x ny x 1 points on the pixel centres, origin pixel (0, 0), spacing the pixel size,
    direction matrix (u, v, u x v), point arrays Irradiance [W/m^2], Illuminance [lux] and
    PhotonNoise (one sigma of Irradiance)."""
    core, dm, ns = _vtk()
    ny, nx = receiver.shape
    img = dm.vtkImageData()
    img.SetDimensions(nx, ny, 1)
    img.SetOrigin(*receiver.origin)
    img.SetSpacing(receiver.spacing[0], receiver.spacing[1], 1.0)
    u, v = np.asarray(receiver.u, float), np.asarray(receiver.v, float)
    n = np.cross(u, v)
    img.SetDirectionMatrix(u[0], v[0], n[0], u[1], v[1], n[1], u[2], v[2], n[2])
    for name, values in (("Irradiance", receiver.irradiance), ("Illuminance", receiver.illuminance),
                         ("PhotonNoise", receiver.sigma)):
        arr = ns.numpy_to_vtk(np.ascontiguousarray(values, dtype=np.float64).ravel(), deep=True,
                              array_type=core.VTK_DOUBLE)
        arr.SetName(name)
        img.GetPointData().AddArray(arr)
    img.GetPointData().SetActiveScalars("Irradiance")
    return img


_LAZY = {"RayTracer": lambda: _make_ray_tracer(), "VdbReader": lambda: _make_vdb_reader(),
         "Receiver": lambda: _make_receiver()}


def __getattr__(name):
    # The algorithms derive from VTK's VTKPythonAlgorithmBase: build each class on first access
    # so that importing grin.vtk does not import VTK.
    if name in _LAZY:
        cls = _LAZY[name]()
        globals()[name] = cls
        return cls
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _make_receiver():
    Base = _algorithm_base()

    class Receiver(_AlgorithmMixin, Base):
        """Photon-mapped irradiance on a scene's receiver as vtkImageData (a VTK source).

        Properties: FileName (the scene JSON, with sources and receivers), NumberOfPhotons
        (default 100000), Seed (None: the scene's), NumberOfThreads (0: all cores; the image
        does not depend on it), ReceiverName (None: the first). The output is
        grin.vtk.receiver_to_image_data of that receiver; the run's energy budget is kept in
        LastResult. On failure it reports the error through VTK, keeps it in LastError and
        returns 0.
        """

        def __init__(self):
            Base.__init__(self, nInputPorts=0, nOutputPorts=1, outputType="vtkImageData")
            self._file = None
            self._photons = 100000
            self._seed = None
            self._threads = 0
            self._receiver = None
            self.LastError = None
            self.LastResult = None

        def SetNumberOfPhotons(self, n):
            self._set("_photons", int(n))

        def GetNumberOfPhotons(self):
            return self._photons

        def SetSeed(self, seed):
            self._set("_seed", None if seed is None else int(seed))

        def GetSeed(self):
            return self._seed

        def SetNumberOfThreads(self, n):
            self._set("_threads", int(n))

        def GetNumberOfThreads(self):
            return self._threads

        def SetReceiverName(self, name):
            self._set("_receiver", name or None)

        def GetReceiverName(self):
            return self._receiver

        def RequestData(self, request, inInfo, outInfo):
            _, dm, _ = _vtk()
            import grin
            self.LastError = None
            try:
                if not self._file:
                    raise ValueError("Receiver: no scene file (SetFileName)")
                scene = grin.Scene.load(self._file)
                result = grin.render(scene, self._photons, seed=self._seed, threads=self._threads,
                                     progress=lambda done, total: self.UpdateProgress(done / total))
                if not result.receivers:
                    raise grin.GrinError(f"{self._file}: the scene has no receiver")
                rec = (result.receivers[0] if self._receiver is None
                       else result.receiver(self._receiver))
                self.LastResult = result
                out = dm.vtkImageData.GetData(outInfo)
                out.ShallowCopy(receiver_to_image_data(rec))
            except Exception as e:  # reported through VTK, as a C++ filter would
                return self._fail(e)
            return 1

    Receiver.__module__ = __name__
    Receiver.__qualname__ = "Receiver"
    return Receiver


def _make_vdb_reader():
    Base = _algorithm_base()

    class VdbReader(_AlgorithmMixin, Base):
        """Reads an index grid from a .vdb file as vtkImageData (point array 'n').

        Properties: FileName, GridName (default 'n'). The extent, origin and spacing are known
        after RequestInformation (the file is read once per change of file, grid or mtime).
        On failure it reports the error through VTK, keeps it in LastError and returns 0.
        """

        def __init__(self):
            Base.__init__(self, nInputPorts=0, nOutputPorts=1, outputType="vtkImageData")
            self._file = None
            self._grid_name = "n"
            self._cache = None
            self._key = None
            self.LastError = None

        def SetGridName(self, name):
            self._set("_grid_name", name or "n")

        def GetGridName(self):
            return self._grid_name

        def _read(self):
            import grin
            if not self._file:
                raise ValueError("VdbReader: no file (SetFileName)")
            if not os.path.exists(self._file):
                raise grin.GrinError(f"{self._file}: no such file")
            key = (self._file, self._grid_name, os.stat(self._file).st_mtime_ns)
            if key != self._key:
                self._cache = grin.read_vdb(self._file, self._grid_name)
                self._key = key
            return self._cache

        def RequestInformation(self, request, inInfo, outInfo):
            from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp
            self.LastError = None
            try:
                g = self._read()
            except Exception as e:
                return self._fail(e)
            info = outInfo.GetInformationObject(0)
            nx, ny, nz = g.dimensions
            info.Set(sddp.WHOLE_EXTENT(), 0, nx - 1, 0, ny - 1, 0, nz - 1)
            info.Set(_vtk()[1].vtkDataObject.ORIGIN(), *g.origin)
            info.Set(_vtk()[1].vtkDataObject.SPACING(), g.spacing, g.spacing, g.spacing)
            return 1

        def RequestData(self, request, inInfo, outInfo):
            _, dm, _ = _vtk()
            try:
                g = self._read()
            except Exception as e:
                return self._fail(e)
            out = dm.vtkImageData.GetData(outInfo)
            out.ShallowCopy(index_grid_to_image_data(g))
            return 1

    VdbReader.__module__ = __name__
    VdbReader.__qualname__ = "VdbReader"
    return VdbReader


def _make_ray_tracer():
    Base = _algorithm_base()

    class RayTracer(_AlgorithmMixin, Base):
        """Traces a ray from every point of the input through a grin scene's medium and box.

        Input port 0: any vtkDataSet whose points are the ray origins, with a 3-component point
        array 'Direction' and optionally 'Wavelength' (nm). Output: vtkPolyData polylines with
        the arrays of grin.vtk.paths_to_polydata; SeedIds are the input point ids.

        Properties (after vtkStreamTracer's where they mean the same; None/-1: the scene's own):
        FileName (the scene JSON), IntegratorType (EULER, RK4, ADAPTIVE (like RUNGE_KUTTA45:
        error-controlled), SHARMA, SYMPLECTIC, or a name), InitialIntegrationStep (arc length;
        the fixed step, or the first one if adaptive), MaximumError (adaptive tolerance),
        MaximumNumberOfSteps, MaximumPropagation (arc length), NumberOfThreads (0: all cores).
        On failure RequestData reports the error through VTK, keeps it in LastError and returns 0.
        """

        EULER, RK4, ADAPTIVE, SHARMA, SYMPLECTIC = 0, 1, 2, 3, 4
        _NAMES = {0: "euler", 1: "rk4", 2: "adaptive", 3: "sharma", 4: "symplectic"}

        def __init__(self):
            Base.__init__(self, nInputPorts=1, inputType="vtkDataSet", nOutputPorts=1,
                          outputType="vtkPolyData")
            self._file = None
            self._integrator = -1
            self._step = None
            self._error = None
            self._max_steps = None
            self._max_propagation = None
            self._threads = 0
            self._scene = None
            self._scene_key = None
            self.LastError = None

        # -- properties ------------------------------------------------------------------
        def SetIntegratorType(self, kind):
            if isinstance(kind, str):
                names = {v: k for k, v in self._NAMES.items()}
                if kind.lower() not in names:
                    raise ValueError(f"unknown integrator {kind!r} (known: {', '.join(names)})")
                kind = names[kind.lower()]
            if kind != -1 and kind not in self._NAMES:
                raise ValueError(f"IntegratorType must be -1 or one of {sorted(self._NAMES)}")
            self._set("_integrator", int(kind))

        def GetIntegratorType(self):
            return self._integrator

        def SetInitialIntegrationStep(self, step):
            self._set("_step", None if step is None else float(step))

        def GetInitialIntegrationStep(self):
            return self._step

        def SetMaximumError(self, tolerance):
            self._set("_error", None if tolerance is None else float(tolerance))

        def GetMaximumError(self):
            return self._error

        def SetMaximumNumberOfSteps(self, n):
            self._set("_max_steps", None if n is None else int(n))

        def GetMaximumNumberOfSteps(self):
            return self._max_steps

        def SetMaximumPropagation(self, length):
            self._set("_max_propagation", None if length is None else float(length))

        def GetMaximumPropagation(self):
            return self._max_propagation

        def SetNumberOfThreads(self, n):
            self._set("_threads", int(n))

        def GetNumberOfThreads(self):
            return self._threads

        # -- pipeline --------------------------------------------------------------------
        def _load_scene(self):
            import grin
            if not self._file:
                raise ValueError("RayTracer: no scene file (SetFileName)")
            key = (self._file, os.stat(self._file).st_mtime_ns)
            if key != self._scene_key:
                self._scene = grin.Scene.load(self._file)
                self._scene_key = key
            return self._scene

        def RequestData(self, request, inInfo, outInfo):
            _, dm, ns = _vtk()
            import grin
            self.LastError = None
            try:
                scene = self._load_scene()
                data = dm.vtkDataSet.GetData(inInfo[0])
                n = data.GetNumberOfPoints()
                if n and isinstance(data, dm.vtkPointSet):
                    origins = ns.vtk_to_numpy(data.GetPoints().GetData()).astype(np.float64)
                else:
                    origins = np.array([data.GetPoint(i) for i in range(n)],
                                       dtype=np.float64).reshape(n, 3)
                dirs = data.GetPointData().GetArray("Direction")
                if dirs is None or dirs.GetNumberOfComponents() != 3:
                    raise ValueError("RayTracer: the input needs a 3-component point array "
                                     "'Direction'")
                directions = ns.vtk_to_numpy(dirs).astype(np.float64).reshape(n, 3)
                wl = data.GetPointData().GetArray("Wavelength")
                wavelengths = None if wl is None else ns.vtk_to_numpy(wl).astype(np.float64)
                paths = grin.trace(
                    scene, origins, directions, wavelengths,
                    integrator=None if self._integrator == -1 else self._NAMES[self._integrator],
                    step=self._step, tolerance=self._error, max_steps=self._max_steps,
                    max_propagation=self._max_propagation, threads=self._threads)
                out = dm.vtkPolyData.GetData(outInfo)
                out.ShallowCopy(paths_to_polydata(paths))
            except Exception as e:  # reported through VTK, as a C++ filter would
                return self._fail(e)
            return 1

    RayTracer.__module__ = __name__
    RayTracer.__qualname__ = "RayTracer"
    return RayTracer
