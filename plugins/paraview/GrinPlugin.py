"""grin's ray tracer as a ParaView filter: a Python plugin for ParaView 5.11 (docs/paraview.md).

The filter is grin.vtk.RayTracer (python/grin/vtk.py) with ParaView's server-manager decorators:
seed points with a 'Direction' point array (and optionally 'Wavelength', nm) in, the polylines
of `grin trace` out. It runs on ParaView's own VTK (`vtkmodules` as ParaView ships it) and
grin's compiled module grin._native, which never links VTK: one VTK in the process.

Where grin is found: if `import grin` fails, this file adds <repository>/python and
<build>/python to sys.path, <build> being $GRIN_BUILD_DIR or <repository>/build
(scripts/setup builds grin._native there, for CPython 3.11 like Debian's python3).

Loading: ParaView 5.11's Python-plugin loader imports inspect.getargspec, gone in Python 3.11,
so run this before LoadPlugin (load_grin.py next to this file does both):

    import inspect; inspect.getargspec = inspect.getfullargspec
    from paraview.simple import LoadPlugin
    LoadPlugin(".../plugins/paraview/GrinPlugin.py", ns=globals())
    tracer = GrinRayTracer(Input=seeds, SceneFileName="data/scenes/fiber.json")
    rays = GrinFieldRayTracer(Input=field, Source=seeds, Quantity=1)   # the medium from the pipeline
    grid = GrinVDBReader(FileName="fiber.vdb", GridName="n")   # or File > Open a .vdb
    light = GrinReceiver(SceneFileName="data/scenes/fiber_led.json", NumberOfPhotons=100000)
"""
import os
import sys

paraview_plugin_name = "GrinPlugin"
paraview_plugin_version = "0.1"


def _find_grin():
    try:
        import grin  # noqa: F401  (installed, or already on sys.path)
        import grin._native  # noqa: F401
        return
    except ImportError:
        pass
    # The real path: a plugins/ folder linked elsewhere still finds its checkout.
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.realpath(__file__))))
    build = os.environ.get("GRIN_BUILD_DIR") or os.path.join(root, "build")
    for path in (os.path.join(build, "python"), os.path.join(root, "python")):
        if path not in sys.path:
            sys.path.insert(0, path)
    for name in [m for m in sys.modules if m == "grin" or m.startswith("grin.")]:
        del sys.modules[name]  # a half-found package from the failed import above


_find_grin()

import grin.vtk  # noqa: E402
from paraview.util.vtkAlgorithm import smdomain, smhint, smproperty, smproxy  # noqa: E402

_Base = grin.vtk.RayTracer


def _positive_or_none(value):
    return float(value) if value and float(value) > 0 else None


@smproxy.filter(name="GrinRayTracer", label="Grin Ray Tracer")
@smhint.xml('<ShowInMenu category="grin" />')
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
class GrinRayTracer(_Base):
    """Traces a curved ray from every input point through a grin scene (grin.vtk.RayTracer).

    Input points need a 3-component point array 'Direction'; 'Wavelength' (nm) is optional.
    Output: one polyline per input point, with point arrays RefractiveIndex,
    OpticalPathLength, ArcLength, RayParameter, Direction and cell arrays SeedIds (the input
    point id), ReasonForTermination and NumberOfSteps. A 0 (or "Scene") parameter keeps the
    scene file's own setting.
    """

    def __init__(self):
        _Base.__init__(self)

    @smproperty.stringvector(name="SceneFileName", default_values="")
    @smdomain.filelist()
    @smhint.filechooser(extensions="json", file_description="grin scene (JSON)")
    def SetSceneFileName(self, path):
        """The grin scene (JSON): medium, bounding box and default integrator settings."""
        self.SetFileName(path or None)

    @smproperty.xml("""
        <IntVectorProperty name="IntegratorType" command="SetIntegratorTypeIndex"
                           number_of_elements="1" default_values="-1">
          <EnumerationDomain name="enum">
            <Entry value="-1" text="Scene's own"/>
            <Entry value="0" text="Euler"/>
            <Entry value="1" text="Runge-Kutta 4"/>
            <Entry value="2" text="Adaptive RKN6(4)"/>
            <Entry value="3" text="Sharma RKN4"/>
            <Entry value="4" text="Symplectic (Yoshida 4)"/>
          </EnumerationDomain>
          <Documentation>The integrator; Adaptive is error-controlled (MaximumError).</Documentation>
        </IntVectorProperty>""")
    def SetIntegratorTypeIndex(self, kind):
        self.SetIntegratorType(int(kind))

    @smproperty.doublevector(name="InitialIntegrationStep", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetInitialIntegrationStepValue(self, step):
        """Arc length of a step at the seed (adaptive: the first); 0: the scene's."""
        self.SetInitialIntegrationStep(_positive_or_none(step))

    @smproperty.doublevector(name="MaximumError", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetMaximumErrorValue(self, tolerance):
        """Adaptive integrator: local error per unit arc length; 0: the scene's."""
        self.SetMaximumError(_positive_or_none(tolerance))

    @smproperty.intvector(name="MaximumNumberOfSteps", default_values=0)
    @smdomain.intrange(min=0)
    def SetMaximumNumberOfStepsValue(self, n):
        """Steps per ray; 0: the scene's."""
        self.SetMaximumNumberOfSteps(int(n) if int(n) > 0 else None)

    @smproperty.doublevector(name="MaximumPropagation", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetMaximumPropagationValue(self, length):
        """Arc length per ray; 0: the scene's."""
        self.SetMaximumPropagation(_positive_or_none(length))

    @smproperty.intvector(name="NumberOfThreads", default_values=0)
    @smdomain.intrange(min=0)
    def SetNumberOfThreadsValue(self, n):
        """Threads for tracing (0: all cores); the paths do not depend on it."""
        self.SetNumberOfThreads(int(n))


class _FieldProperties:
    """The field's properties shared by Grin Field Ray Tracer and Grin Schlieren (ParaView
    side of grin.vtk's _FieldMixin): the array drop-down, Quantity, K, Pressure, Tolerance,
    Interpolation, ResampleSpacing, and the scene as a file or JSON text. ParaView reads a
    proxy's properties from the class's own __dict__, so _with_field_properties copies them in."""

    @smproperty.xml("""
        <StringVectorProperty name="SelectInputScalars" command="SetInputArrayToProcess"
                              number_of_elements="5" element_types="0 0 0 0 2" animateable="0">
          <ArrayListDomain name="array_list" attribute_type="Scalars" input_domain_name="input_array">
            <RequiredProperties><Property name="Input" function="Input"/></RequiredProperties>
          </ArrayListDomain>
          <Documentation>The point array holding the field.</Documentation>
        </StringVectorProperty>""")
    def SetInputArrayToProcess(self, idx, port, connection, field, name):
        return self._field_base.SetInputArrayToProcess(self, idx, port, connection, field, name)

    @smproperty.stringvector(name="SceneFileName", default_values="")
    @smdomain.filelist()
    @smhint.filechooser(extensions="json", file_description="grin scene (JSON)")
    def SetSceneFileName(self, path):
        """The scene (JSON); its medium is "field" by default, its box the field's."""
        if path:
            self.SetFileName(path)
        elif self.GetFileName():
            self.SetFileName(None)

    @smproperty.stringvector(name="SceneJSON", default_values="")
    def SetSceneJSONText(self, text):
        """The scene as JSON text, when no SceneFileName is given (empty: the field alone)."""
        if not self.GetFileName():
            self.SetSceneJSON(text or None)

    @smproperty.xml("""
        <IntVectorProperty name="Quantity" command="SetQuantityIndex" number_of_elements="1"
                           default_values="0">
          <EnumerationDomain name="enum">
            <Entry value="0" text="Refractive index n"/>
            <Entry value="1" text="Density (Gladstone-Dale)"/>
            <Entry value="2" text="Temperature (ideal gas, Gladstone-Dale)"/>
          </EnumerationDomain>
          <Documentation>What the array holds.</Documentation>
        </IntVectorProperty>""")
    def SetQuantityIndex(self, i):
        self.SetQuantity(("n", "density", "temperature")[int(i)])

    @smproperty.doublevector(name="GladstoneDale", default_values=2.26e-4)
    def SetGladstoneDaleValue(self, K):
        """K in n = 1 + K rho (1/density units; air 2.26e-4 m^3/kg at 589 nm,
        grin.air_gladstone_dale(nm) at another wavelength)."""
        self.SetGladstoneDale(K)

    @smproperty.doublevector(name="Pressure", default_values=101325.0)
    def SetPressureValue(self, p):
        """Temperature fields: the gas pressure (Pa)."""
        self.SetPressure(p)

    @smproperty.doublevector(name="Tolerance", default_values=1e-7)
    def SetToleranceValue(self, t):
        """Voxels whose n differs from the background by no more are not stored."""
        self.SetTolerance(t)

    @smproperty.xml("""
        <IntVectorProperty name="Interpolation" command="SetInterpolationIndex"
                           number_of_elements="1" default_values="1">
          <EnumerationDomain name="enum">
            <Entry value="0" text="Trilinear"/>
            <Entry value="1" text="Tricubic"/>
          </EnumerationDomain>
        </IntVectorProperty>""")
    def SetInterpolationIndex(self, i):
        self.SetInterpolation(("trilinear", "tricubic")[int(i)])

    @smproperty.doublevector(name="ResampleSpacing", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetResampleSpacingValue(self, h):
        """Non-image fields: voxel size of the resampling (0: 100 points along the longest side)."""
        self.SetResampleSpacing(h)


def _with_field_properties(cls):
    for name, value in _FieldProperties.__dict__.items():
        # A class's own definition (Grin Schlieren's GladstoneDale) stays.
        if callable(value) and not name.startswith("__") and name not in cls.__dict__:
            setattr(cls, name, value)
    return cls


_FieldTracer = grin.vtk.FieldRayTracer


@smproxy.filter(name="GrinFieldRayTracer", label="Grin Field Ray Tracer")
@smhint.xml('<ShowInMenu category="grin" />')
@smproperty.input(name="Source", port_index=1)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smdomain.xml('<InputArrayDomain name="input_array" attribute_type="point" number_of_components="1"/>')
@_with_field_properties
class GrinFieldRayTracer(_FieldTracer):
    """Curved rays through a field from the pipeline, as Stream Tracer takes its vector field
    (grin.vtk.FieldRayTracer): Input is the field (image data, or any data set, resampled), its
    point array chosen in the drop-down holding n, a density or a temperature; Source the seed
    points with a 'Direction' point array (optional: the scene's seeds). Output: the polylines
    of Grin Ray Tracer. The scene (file or JSON text) gives the rest; its medium is "field" and
    its box the field's unless it says otherwise."""

    _field_base = _FieldTracer

    def __init__(self):
        _FieldTracer.__init__(self)

    @smproperty.xml("""
        <IntVectorProperty name="IntegratorType" command="SetIntegratorTypeIndex"
                           number_of_elements="1" default_values="-1">
          <EnumerationDomain name="enum">
            <Entry value="-1" text="Scene's own"/>
            <Entry value="0" text="Euler"/>
            <Entry value="1" text="Runge-Kutta 4"/>
            <Entry value="2" text="Adaptive RKN6(4)"/>
            <Entry value="3" text="Sharma RKN4"/>
            <Entry value="4" text="Symplectic (Yoshida 4)"/>
          </EnumerationDomain>
        </IntVectorProperty>""")
    def SetIntegratorTypeIndex(self, kind):
        self.SetIntegratorType(int(kind))

    @smproperty.doublevector(name="InitialIntegrationStep", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetInitialIntegrationStepValue(self, step):
        """Arc length of a step at the seed (adaptive: the first); 0: the scene's."""
        self.SetInitialIntegrationStep(_positive_or_none(step))

    @smproperty.doublevector(name="MaximumPropagation", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetMaximumPropagationValue(self, length):
        """Arc length per ray; 0: the scene's."""
        self.SetMaximumPropagation(_positive_or_none(length))

    @smproperty.intvector(name="NumberOfThreads", default_values=0)
    @smdomain.intrange(min=0)
    def SetNumberOfThreadsValue(self, n):
        """Threads for tracing (0: all cores); the paths do not depend on it."""
        self.SetNumberOfThreads(int(n))


_Reader = grin.vtk.VdbReader


@smproxy.reader(name="GrinVDBReader", label="Grin VDB Reader",
                extensions="vdb", file_description="OpenVDB index grid (grin)")
class GrinVDBReader(_Reader):
    """An index grid (a FloatGrid) of a .vdb file as image data with the point array 'n':
    dense over the grid's active box padded by two voxels, in world units (grin.vtk.VdbReader).
    """

    def __init__(self):
        _Reader.__init__(self)

    @smproperty.stringvector(name="FileName")
    @smdomain.filelist()
    @smhint.filechooser(extensions="vdb", file_description="OpenVDB index grid")
    def SetFileName(self, path):
        """The .vdb file."""
        _Reader.SetFileName(self, path or None)

    @smproperty.stringvector(name="GridName", default_values="n")
    def SetGridName(self, name):
        """The grid to read (a FloatGrid of refractive index)."""
        _Reader.SetGridName(self, name)


_Receiver = grin.vtk.Receiver


@smproxy.source(name="GrinReceiver", label="Grin Receiver")
@smhint.xml('<ShowInMenu category="grin" />')
class GrinReceiver(_Receiver):
    """Photon-mapped irradiance on a receiver of a grin scene (grin.vtk.Receiver): image data on
    the receiver's pixel grid with point arrays Irradiance [W/m^2], Illuminance [lux] and
    PhotonNoise. The image depends on the seed and the photon count only."""

    def __init__(self):
        _Receiver.__init__(self)

    @smproperty.stringvector(name="SceneFileName", default_values="")
    @smdomain.filelist()
    @smhint.filechooser(extensions="json", file_description="grin scene (JSON)")
    def SetSceneFileName(self, path):
        """The grin scene (JSON) with sources and receivers."""
        _Receiver.SetFileName(self, path or None)

    @smproperty.intvector(name="NumberOfPhotons", default_values=100000)
    @smdomain.intrange(min=1)
    def SetNumberOfPhotonsValue(self, n):
        """Photons emitted by all sources together."""
        _Receiver.SetNumberOfPhotons(self, int(n))

    @smproperty.intvector(name="Seed", default_values=-1)
    def SetSeedValue(self, seed):
        """Random seed; -1: the scene's."""
        _Receiver.SetSeed(self, None if int(seed) < 0 else int(seed))

    @smproperty.stringvector(name="ReceiverName", default_values="")
    def SetReceiverNameValue(self, name):
        """The receiver to show (empty: the scene's first)."""
        _Receiver.SetReceiverName(self, name or None)

    @smproperty.intvector(name="NumberOfThreads", default_values=0)
    @smdomain.intrange(min=0)
    def SetNumberOfThreadsValue(self, n):
        """Threads (0: all cores); the image does not depend on it."""
        _Receiver.SetNumberOfThreads(self, int(n))


_Schlieren = grin.vtk.Schlieren


@smproxy.filter(name="GrinSchlieren", label="Grin Schlieren")
@smhint.xml('<ShowInMenu category="grin" />')
@smproperty.input(name="Input", port_index=0)
@smdomain.datatype(dataTypes=["vtkDataSet"], composite_data_supported=False)
@smdomain.xml('<InputArrayDomain name="input_array" attribute_type="point" number_of_components="1"/>')
@_with_field_properties
class GrinSchlieren(_Schlieren):
    """Flow images of a field from the pipeline (grin.vtk.Schlieren, docs/flow-imaging.md): the
    input's point array (the index n, a density, or a temperature) becomes a sparse grid medium
    named "field" in the scene; a parallel beam crosses it on exact curved rays. Output port 0:
    the beam grid on the exit plane (Deflection, ExitShift, DeltaOPL, Interferogram,
    InterferogramFiniteFringe, Schlieren, ColorSchlieren, BOSDisplacement,
    BOSDisplacementPixels, ShadowgraphJacobian, Background, WarpedBackground, Valid); port 1: the
    shadowgraph screen (Shadowgraph, ShadowgraphNoise, RayCounts); both in world coordinates,
    as flow.vti and shadowgraph.vti of `grin schlieren`. Data sets other than image data are
    resampled (ResampleSpacing)."""

    _field_base = _Schlieren

    def __init__(self):
        _Schlieren.__init__(self)

    @smproperty.doublevector(name="GladstoneDale", default_values=0.0)
    @smdomain.doublerange(min=0.0)
    def SetGladstoneDaleValue(self, K):
        """K in n = 1 + K rho (1/density units); 0: dry air's at the beam's wavelength
        (grin.air_gladstone_dale)."""
        self.SetGladstoneDale(float(K) if K and float(K) > 0 else None)

    @smproperty.intvector(name="NumberOfThreads", default_values=0)
    @smdomain.intrange(min=0)
    def SetNumberOfThreadsValue(self, n):
        """Threads (0: all cores); the images do not depend on it."""
        self.SetNumberOfThreads(int(n))
