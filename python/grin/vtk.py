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


def _need_vtk():
    """Imports VTK on first use (importing grin.vtk does not), or says what to install."""
    try:
        import vtkmodules  # noqa: F401  (any VTK Python: PyPI's vtk, ParaView's, Debian's python3-vtk9)
    except ImportError as e:
        raise ImportError(
            "grin.vtk needs a VTK Python and none is importable here: install one with "
            "`pip install vtk` (or `pip install 'grin[vtk]'`), or run under ParaView's pvpython / "
            f"pvbatch, which bring their own (the import failed with: {e})") from e


def _vtk():
    _need_vtk()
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
    _need_vtk()
    from vtkmodules.util.vtkAlgorithm import VTKPythonAlgorithmBase
    return VTKPythonAlgorithmBase


def index_grid_to_image_data(grid):
    """vtkImageData of a grin.IndexGrid: point array 'n' (float), origin and spacing in world
    units, point (i, j, k) at origin + spacing * (i, j, k) (as the C++ vtkGrinVDBReader)."""
    core, dm, ns = _vtk()
    img = dm.vtkImageData()
    img.SetDimensions(*grid.dimensions)
    img.SetOrigin(*grid.origin)
    img.SetSpacing(*np.broadcast_to(np.asarray(grid.spacing, dtype=float), 3))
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


class ControllerShare:
    """The processes of a split run (grin.render's `share`, docs/mpi.md) over VTK's
    vtkMultiProcessController (pvbatch and pvserver under mpiexec): rank, ranks and an
    allgather of bytes (the controller's AllGather of the lengths, then AllGatherV of the
    bytes). No gather: every process gets the whole result, as ParaView's pieces of an image
    source each expect."""

    def __init__(self, controller):
        self.controller = controller
        self.rank = controller.GetLocalProcessId()
        self.ranks = controller.GetNumberOfProcesses()
        self.gather = None

    def allgather(self, mine):
        core, _, ns = _vtk()
        length = core.vtkIdTypeArray()
        length.InsertNextValue(len(mine))
        lengths = core.vtkIdTypeArray()
        self.controller.AllGather(length, lengths)
        sizes = [int(lengths.GetValue(k)) for k in range(self.ranks)]
        send = core.vtkUnsignedCharArray()
        send.SetNumberOfTuples(len(mine))
        if mine:
            ns.vtk_to_numpy(send)[:] = np.frombuffer(mine, dtype=np.uint8)
        recv = core.vtkUnsignedCharArray()
        self.controller.AllGatherV(send, recv)
        data = ns.vtk_to_numpy(recv).tobytes() if sum(sizes) else b""
        if len(data) != sum(sizes):
            raise RuntimeError(f"allgather: {len(data)} bytes, not {sum(sizes)}")
        out, at = [], 0
        for n in sizes:
            out.append(data[at:at + n])
            at += n
        return out


def controller_share(controller=None):
    """A ControllerShare over `controller` (default: VTK's global controller) when it runs
    several processes; else None (one process: nothing to share)."""
    if controller is None:
        try:
            from vtkmodules.vtkParallelCore import vtkMultiProcessController
        except ImportError:
            return None
        controller = vtkMultiProcessController.GetGlobalController()
    if controller is None or controller.GetNumberOfProcesses() <= 1:
        return None
    return ControllerShare(controller)


_LAZY = {"RayTracer": lambda: _make_ray_tracer(), "VdbReader": lambda: _make_vdb_reader(),
         "Receiver": lambda: _make_receiver(), "FieldRayTracer": lambda: _make_field_tracer(),
         "Schlieren": lambda: _make_schlieren()}


def resample_to_image(data, spacing=0.0, maximum_dimension=100):
    """Any vtkDataSet on uniform voxels (vtkResampleToImage), as the C++ filters resample a field
    (grin_vtk/field.h): voxel size `spacing`, or maximum_dimension points along the longest side;
    points outside the data set take the value at the first point inside."""
    from vtkmodules.vtkFiltersCore import vtkResampleToImage
    b = data.GetBounds()
    ext = [b[2 * a + 1] - b[2 * a] for a in range(3)]
    if data.GetNumberOfPoints() == 0 or max(ext) <= 0:
        raise ValueError("the field data set is empty")
    h = float(spacing) if spacing and spacing > 0 else max(ext) / (int(maximum_dimension) - 1)
    dims = [max(2, int(np.floor(e / h * (1 + 1e-12))) + 1) for e in ext]
    r = vtkResampleToImage()
    r.SetInputDataObject(data)
    r.SetUseInputBounds(False)
    r.SetSamplingBounds(*[v for a in range(3) for v in (b[2 * a], b[2 * a] + h * (dims[a] - 1))])
    r.SetSamplingDimensions(*dims)
    r.Update()
    _, dm, ns = _vtk()
    img = dm.vtkImageData()
    img.DeepCopy(r.GetOutput())
    img.SetSpacing(h, h, h)
    pd = img.GetPointData()
    mask = pd.GetArray("vtkValidPointMask")
    if mask is not None:
        valid = ns.vtk_to_numpy(mask) != 0
        if not valid.any():
            raise ValueError("no resampled point lies inside the field data set")
        first = int(np.argmax(valid))
        for i in range(pd.GetNumberOfArrays()):
            a = pd.GetArray(i)
            if a is None or a is mask:
                continue
            v = ns.vtk_to_numpy(a)
            v[~valid] = v[first]
    return img


def image_data_to_medium(image, array=None, quantity="n", **kwargs):
    """grin.Medium from a vtkImageData point array (the active scalars when array is None).

    The image's spacing may differ per axis (box voxels); other data sets are resampled first
    (resample_to_image, with kwargs resample_spacing and resample_maximum_dimension); quantity
    and kwargs as grin.Medium.from_array (K, pressure: a number or the name of a second point
    array, gas_constant, tolerance, ...).
    """
    import grin
    _, dm, ns = _vtk()
    if not image.IsA("vtkImageData"):
        image = resample_to_image(image, kwargs.pop("resample_spacing", 0.0),
                                  kwargs.pop("resample_maximum_dimension", 100))
    kwargs.pop("resample_spacing", None)
    kwargs.pop("resample_maximum_dimension", None)
    pd = image.GetPointData()
    arr = pd.GetScalars() if array is None else pd.GetArray(array)
    if arr is None:
        names = [pd.GetArrayName(i) for i in range(pd.GetNumberOfArrays())]
        raise ValueError(f"the field has no point array {array!r} (arrays: {names})")
    if arr.GetNumberOfComponents() != 1:
        raise ValueError(f"point array {arr.GetName()!r} has {arr.GetNumberOfComponents()} "
                         "components; the field must be scalar")
    sp = image.GetSpacing()
    if not all(s > 0 for s in sp):
        raise ValueError(f"the field's spacing must be > 0 on every axis, got {sp}")
    # Spacings within 1e-9 of dx are dx (one spacing, cubic voxels), as the C++ filters take them.
    h = [sp[0]] + [s if abs(s - sp[0]) > 1e-9 * sp[0] else sp[0] for s in sp[1:]]
    nx, ny, nz = image.GetDimensions()
    values = ns.vtk_to_numpy(arr).reshape(nz, ny, nx)
    p = kwargs.get("pressure")
    if isinstance(p, str):
        parr = pd.GetArray(p)
        if parr is None:
            raise ValueError(f"the field has no pressure point array {p!r}")
        kwargs["pressure"] = ns.vtk_to_numpy(parr).reshape(nz, ny, nx)
    ext = image.GetExtent()
    origin = [image.GetOrigin()[a] + h[a] * ext[2 * a] for a in range(3)]
    return grin.Medium.from_array(values, origin, h[0] if h[0] == h[1] == h[2] else h, quantity, **kwargs)


class _FieldMixin:
    """The field on input port 0 (vtkImageData, array chosen with SetInputArrayToProcess(0, 0, 0,
    POINTS, name)) as a grin medium named "field" in the scene, rebuilt only when the input or
    a property changes. Properties: Quantity ("n", "density", "temperature"), GladstoneDale (K),
    Pressure (a number or a point array's name), GasConstant, Tolerance, Interpolation,
    ResampleSpacing and ResampleMaximumDimension (other data sets than image data are resampled,
    resample_to_image). The scene comes from FileName or SceneJSON (text, or none at all): the
    field is "field", the default "medium", and its box the default "bounds"."""

    def _init_field(self):
        import grin
        self._quantity = "n"
        self._K = grin.AIR_GLADSTONE_DALE
        self._pressure = 101325.0
        self._gas_constant = grin.AIR_GAS_CONSTANT
        self._tolerance = 1e-7
        self._interpolation = "tricubic"
        self._resample_spacing = 0.0
        self._resample_maximum_dimension = 100
        self._json = None
        self._medium = None
        self._medium_key = None
        self._scene = None
        self._scene_key = None
        self.MediumBuilds = 0

    def SetQuantity(self, q):
        if q not in ("n", "density", "temperature"):
            raise ValueError(f'Quantity must be "n", "density" or "temperature", got {q!r}')
        self._set("_quantity", q)

    def GetQuantity(self):
        return self._quantity

    def SetGladstoneDale(self, K):
        self._set("_K", None if K is None else float(K))

    def _field_K(self):
        return self._K

    def GetGladstoneDale(self):
        return self._K

    def SetPressure(self, p):
        self._set("_pressure", p if isinstance(p, str) else float(p))

    def GetPressure(self):
        return self._pressure

    def SetGasConstant(self, r):
        self._set("_gas_constant", float(r))

    def GetGasConstant(self):
        return self._gas_constant

    def SetTolerance(self, t):
        self._set("_tolerance", float(t))

    def GetTolerance(self):
        return self._tolerance

    def SetInterpolation(self, name):
        if name not in ("trilinear", "tricubic"):
            raise ValueError(f'Interpolation must be "trilinear" or "tricubic", got {name!r}')
        self._set("_interpolation", name)

    def GetInterpolation(self):
        return self._interpolation

    def SetResampleSpacing(self, h):
        self._set("_resample_spacing", float(h))

    def GetResampleSpacing(self):
        return self._resample_spacing

    def SetResampleMaximumDimension(self, n):
        self._set("_resample_maximum_dimension", int(n))

    def GetResampleMaximumDimension(self):
        return self._resample_maximum_dimension

    def SetSceneJSON(self, text):
        """The scene as JSON text (a str or a dict); replaces FileName."""
        if isinstance(text, dict):
            import json
            text = json.dumps(text)
        self._set("_json", text or None)
        if text:
            self._set("_file", None)

    def GetSceneJSON(self):
        return self._json

    def SetFileName(self, path):
        """The scene file; replaces SceneJSON."""
        self._set("_file", None if path is None else os.fspath(path))
        if path:
            self._set("_json", None)

    def _field(self, inInfo):
        _, dm, _ = _vtk()
        image = dm.vtkDataSet.GetData(inInfo[0])
        if image is None:
            raise ValueError("input port 0 must be the field (a vtkDataSet)")
        info = self.GetInputArrayInformation(0)
        name = info.Get(dm.vtkDataObject.FIELD_NAME()) if info.Has(dm.vtkDataObject.FIELD_NAME()) else None
        # The field's content: the array object and its MTime, and the image's geometry (a
        # pipeline may hand on a new shallow copy of unchanged data, with a new MTime).
        pd = image.GetPointData()
        arr = pd.GetScalars() if name is None else pd.GetArray(name)
        content = [(a.GetAddressAsString("vtkObject"), a.GetMTime())
                   for a in (arr, pd.GetArray(self._pressure) if isinstance(self._pressure, str) else None)
                   if a is not None]
        content = tuple(content)
        geometry = ((image.GetDimensions(), image.GetOrigin(), image.GetSpacing(), image.GetExtent())
                    if image.IsA("vtkImageData") else (image.GetMTime(), image.GetBounds()))
        K = self._field_K()
        key = (content, geometry, name, self._quantity, K, self._pressure,
               self._gas_constant, self._tolerance, self._interpolation,
               self._resample_spacing, self._resample_maximum_dimension)
        if key != self._medium_key:
            self._medium = image_data_to_medium(
                image, name, self._quantity, K=K, pressure=self._pressure,
                gas_constant=self._gas_constant, tolerance=self._tolerance,
                interpolation=self._interpolation, resample_spacing=self._resample_spacing,
                resample_maximum_dimension=self._resample_maximum_dimension)
            self._medium_key = key
            self._scene_key = None
            self.MediumBuilds += 1
        return self._medium

    def _field_scene(self, inInfo, seeds_given=False):
        import grin
        medium = self._field(inInfo)
        if self._file:
            stamp = os.stat(self._file).st_mtime_ns
            key = ("file", self._file, stamp, id(medium), seeds_given)
        else:
            key = ("json", self._json, id(medium), seeds_given)
        if key != self._scene_key:
            if self._file:
                with open(self._file, encoding="utf-8") as f:
                    text, label = f.read(), self._file
            else:
                text, label = self._json or "{}", "<SceneJSON>" if self._json else "<field>"
            self._scene = grin.Scene.from_json(text, label, media={"field": medium},
                                               default_medium="field",
                                               default_bounds=medium.bounds,
                                               seeds_given=seeds_given)
            self._scene_key = key
        return self._scene


def _seed_points(origins, directions, wavelengths):
    """vtkPolyData of seed points with Direction and Wavelength point arrays."""
    core, dm, ns = _vtk()
    pd = dm.vtkPolyData()
    pts = core.vtkPoints()
    pts.SetData(ns.numpy_to_vtk(np.ascontiguousarray(origins, dtype=np.float64), deep=True))
    pd.SetPoints(pts)
    for name, a in (("Direction", directions), ("Wavelength", wavelengths)):
        arr = ns.numpy_to_vtk(np.ascontiguousarray(a, dtype=np.float64), deep=True)
        arr.SetName(name)
        pd.GetPointData().AddArray(arr)
    return pd


def _make_field_tracer():
    Base = _algorithm_base()
    Tracer = _make_ray_tracer()

    class FieldRayTracer(_FieldMixin, Tracer):
        """grin.vtk.RayTracer with the medium from the pipeline, as vtkStreamTracer takes its
        vector field: input port 0 the field (vtkImageData), port 1 (SetSourceConnection) the
        seed points with a 'Direction' point array. The scene file gives the box and settings
        and names the field's medium "field" ("medium": "field")."""

        def __init__(self):
            Tracer.__init__(self)
            Base.__init__(self, nInputPorts=2, inputType="vtkDataSet", nOutputPorts=1,
                          outputType="vtkPolyData")
            self._init_field()

        def SetSourceConnection(self, port):
            self.SetInputConnection(1, port)

        def SetSourceData(self, data):
            self.SetInputDataObject(1, data)

        def FillInputPortInformation(self, port, info):
            info.Set(self.INPUT_REQUIRED_DATA_TYPE(), "vtkDataSet")
            if port == 1:
                info.Set(self.INPUT_IS_OPTIONAL(), 1)
            return 1

        def _load_scene(self):
            return self._scene_for_run

        def RequestData(self, request, inInfo, outInfo):
            _, dm, _ = _vtk()
            self.LastError = None
            try:
                seeds_given = inInfo[1].GetNumberOfInformationObjects() > 0
                self._scene_for_run = self._field_scene(inInfo, seeds_given)
                if not seeds_given:  # the scene's own seeds, as points with Direction
                    o, d, w = self._scene_for_run.seeds
                    if len(o) == 0:
                        raise ValueError(f'{self._scene_for_run.file}: the scene has no "seeds" and '
                                         'input port 1 (SetSourceConnection) gives none: give either')
                    self._seed_data = _seed_points(o, d, w)
            except Exception as e:
                return self._fail(e)
            if seeds_given:
                return Tracer.RequestData(self, request, inInfo[1:], outInfo)
            return Tracer.RequestData(self, request, [self._seed_data], outInfo)

    FieldRayTracer.__module__ = __name__
    FieldRayTracer.__qualname__ = "FieldRayTracer"
    return FieldRayTracer


def flow_images_to_image_data(f, scene_text=None, grid="beam"):
    """vtkImageData of a grid of grin.Scene.schlieren() results: "beam" (the beam grid on the
    exit plane, as flow.vti of `grin schlieren`) or "screen" (the shadowgraph screen, as
    shadowgraph.vti), placed in world coordinates with every array the grin program writes.
    The grid's place and arrays come from f["grids"] (lib/grin/flow/flow_grid.h); scene_text is
    not needed (kept for callers that pass it)."""
    core, dm, ns = _vtk()
    g = f["grids"][grid]
    ny, nx = g["shape"]
    img = dm.vtkImageData()
    img.SetDimensions(nx, ny, 1)
    img.SetOrigin(*g["origin"])
    img.SetSpacing(g["spacing"][0], g["spacing"][1], 1.0)
    img.SetDirectionMatrix(*g["direction"])
    n = nx * ny
    for name, keys, _units in g["arrays"]:
        if keys[0] == "color_schlieren":
            a = np.ascontiguousarray(f["color_schlieren"], dtype=np.float32).reshape(n, 3)
        elif keys[0] == "valid":
            a = np.ascontiguousarray(f["valid"], dtype=np.uint8).reshape(n)
        elif len(keys) == 2:
            a = np.zeros((n, 3))
            a[:, 0] = np.asarray(f[keys[0]]).reshape(n)
            a[:, 1] = np.asarray(f[keys[1]]).reshape(n)
        else:
            a = np.ascontiguousarray(f[keys[0]], dtype=np.float64).reshape(n)
        arr = ns.numpy_to_vtk(a, deep=True)
        arr.SetName(name)
        img.GetPointData().AddArray(arr)
    img.GetPointData().SetActiveScalars(g["active_scalars"])
    return img


def write_figure(path, values, title, bar="grey", lo=None, hi=None, units=""):
    """Writes values (ny, nx; row 0 at -v, the bottom) as a PNG figure as `grin schlieren` writes
    its images: the title, the picture (NaN red), and a colour bar ("grey" or "viridis") from lo
    to hi (None: the finite range) with its ends and units."""
    import grin
    _, dm, ns = _vtk()
    from vtkmodules.vtkIOImage import vtkPNGWriter
    v = np.asarray(values, dtype=np.float64)
    finite = v[np.isfinite(v)]
    lo = float(finite.min()) if lo is None and finite.size else (0.0 if lo is None else float(lo))
    hi = float(finite.max()) if hi is None and finite.size else (lo + 1.0 if hi is None else float(hi))
    if not hi > lo:
        hi = lo + 1.0
    rgb = grin._require_native().figure(v, title, bar, lo, hi, units)
    h, w, _ = rgb.shape
    img = dm.vtkImageData()
    img.SetDimensions(w, h, 1)
    arr = ns.numpy_to_vtk(np.ascontiguousarray(rgb[::-1]).reshape(-1, 3), deep=True)  # VTK's row 0 is the bottom
    img.GetPointData().SetScalars(arr)
    wr = vtkPNGWriter()
    wr.SetFileName(os.fspath(path))
    wr.SetInputData(img)
    wr.Write()
    if wr.GetErrorCode():
        raise OSError(f"{path}: cannot write the PNG file")


def _make_schlieren():
    Base = _algorithm_base()

    class Schlieren(_FieldMixin, _AlgorithmMixin, Base):
        """Flow images (docs/flow-imaging.md) of the field on input port 0 (vtkImageData, or any
        vtkDataSet, resampled; the array chosen with SetInputArrayToProcess). Output port 0: the
        beam grid on the exit plane, output port 1: the shadowgraph screen, both vtkImageData in
        world coordinates with the arrays of flow.vti and shadowgraph.vti of `grin schlieren`
        (one description, lib/grin/flow/flow_grid.h). The scene file (its "schlieren" section,
        box and settings) names the field's medium "field". GladstoneDale: None (the default)
        takes air's K at the beam's wavelength. NumberOfThreads: 0 uses all cores."""

        def __init__(self):
            Base.__init__(self, nInputPorts=1, inputType="vtkDataSet", nOutputPorts=2,
                          outputType="vtkImageData")
            self._file = None
            self._threads = 0
            self.LastError = None
            self._init_field()
            self._K = None

        def SetNumberOfThreads(self, n):
            self._set("_threads", int(n))

        def GetNumberOfThreads(self):
            return self._threads

        def _scene_text(self):
            if self._file:
                with open(self._file, encoding="utf-8") as f:
                    return f.read()
            return self._json or "{}"

        def _field_K(self):
            # K of air at the beam's wavelength, unless given.
            if self._K is not None:
                return self._K
            import json
            import grin
            beam = json.loads(self._scene_text()).get("schlieren", {}).get("beam", {})
            return grin.air_gladstone_dale(float(beam.get("wavelength", 550.0)))

        def RequestInformation(self, request, inInfo, outInfo):
            import json
            from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp
            self.LastError = None
            try:
                sch = json.loads(self._scene_text()).get("schlieren", {})
                nx, ny = sch.get("beam", {}).get("pixels", [128, 128])
                b = int(sch.get("shadowgraph", {}).get("bin", 4))
            except Exception as e:
                return self._fail(e)
            outInfo.GetInformationObject(0).Set(sddp.WHOLE_EXTENT(), 0, nx - 1, 0, ny - 1, 0, 0)
            outInfo.GetInformationObject(1).Set(sddp.WHOLE_EXTENT(), 0, max(1, nx // b) - 1, 0,
                                                max(1, ny // b) - 1, 0, 0)
            return 1

        def RequestUpdateExtent(self, request, inInfo, outInfo):
            # The whole field, whatever part of the beam grid is asked for.
            from vtkmodules.vtkCommonExecutionModel import vtkStreamingDemandDrivenPipeline as sddp
            info = inInfo[0].GetInformationObject(0)
            if info.Has(sddp.WHOLE_EXTENT()):
                info.Set(sddp.UPDATE_EXTENT(), *info.Get(sddp.WHOLE_EXTENT()))
            return 1

        def RequestData(self, request, inInfo, outInfo):
            _, dm, _ = _vtk()
            self.LastError = None
            try:
                scene = self._field_scene(inInfo)
                import threading
                main = threading.current_thread()

                def progress(done, total):
                    # The trace calls back from its worker threads; VTK's (and ParaView's)
                    # progress observers expect the thread that runs the pipeline.
                    if threading.current_thread() is main:
                        self.UpdateProgress(done / max(total, 1))

                f = scene.schlieren(self._threads, progress=progress)
                for port, grid in ((0, "beam"), (1, "screen")):
                    out = dm.vtkImageData.GetData(outInfo, port)
                    out.ShallowCopy(flow_images_to_image_data(f, grid=grid))
            except Exception as e:
                return self._fail(e)
            return 1

    Schlieren.__module__ = __name__
    Schlieren.__qualname__ = "Schlieren"
    return Schlieren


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
        does not depend on it), ReceiverName (None: the first), ShareProcesses (default off; on:
        the processes of VTK's global controller split the photons, each gets the whole image,
        bitwise the one-process one; field array GrinProcesses says how many). The output is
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
            self._share = False
            self.LastError = None
            self.LastResult = None

        def SetShareProcesses(self, on):
            """Whether the photons are split over the processes of VTK's global controller
            (default off: every process traces them all). Every process must then execute the
            source together; under pvbatch it does not (docs/paraview.md), so it stays off there."""
            self._set("_share", bool(on))

        def GetShareProcesses(self):
            return self._share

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
                # Under mpiexec (pvbatch, pvserver) each process traces its share of the
                # photons; every process gets the whole image (docs/mpi.md).
                share = controller_share() if self._share else None
                result = grin.render(scene, self._photons, seed=self._seed, threads=self._threads,
                                     progress=lambda done, total: self.UpdateProgress(done / total),
                                     share=share)
                if not result.receivers:
                    raise grin.GrinError(f"{self._file}: the scene has no receiver")
                rec = (result.receivers[0] if self._receiver is None
                       else result.receiver(self._receiver))
                self.LastResult = result
                out = dm.vtkImageData.GetData(outInfo)
                out.ShallowCopy(receiver_to_image_data(rec))
                core, _, _ = _vtk()
                procs = core.vtkIntArray()
                procs.SetName("GrinProcesses")  # the processes that traced the photons
                procs.InsertNextValue(share.ranks if share else 1)
                out.GetFieldData().AddArray(procs)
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
            info.Set(_vtk()[1].vtkDataObject.SPACING(), *np.broadcast_to(np.asarray(g.spacing, dtype=float), 3))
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
                data = (inInfo[0] if isinstance(inInfo[0], dm.vtkDataSet)
                        else dm.vtkDataSet.GetData(inInfo[0]))
                n = data.GetNumberOfPoints()
                if n and isinstance(data, dm.vtkPointSet):
                    origins = ns.vtk_to_numpy(data.GetPoints().GetData()).astype(np.float64)
                else:
                    origins = np.array([data.GetPoint(i) for i in range(n)],
                                       dtype=np.float64).reshape(n, 3)
                dirs = data.GetPointData().GetArray("Direction")
                if n == 0 and dirs is None:
                    # No seeds here (a process of pvbatch under mpiexec whose piece of the
                    # seeds is empty): an empty piece, with the arrays of the others.
                    dirs = ns.numpy_to_vtk(np.zeros((0, 3)))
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
