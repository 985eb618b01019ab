"""grin: light transport in media with a continuously varying refractive index.

Pure Python: charts of benchmark results (grin.charts) and the VTK layer (grin.vtk, which uses
whatever VTK Python is installed). Compiled: grin._native, a thin pybind11 layer over the C++
core (no VTK in it), wrapped here as

    scene = grin.Scene.load("fiber.json")        # or grin.Scene.from_json(text)
    paths = scene.trace()                         # the scene's own seeds
    paths = grin.trace(scene, origins, directions, wavelengths=None, integrator="rk4", ...)
    paths.points, paths.offsets, paths.n, ...     # flat numpy arrays, see Paths
    paths[k].points                               # one ray

Errors in scenes raise grin.GrinError (a RuntimeError) with the file + field message of the C++
core; bad arguments raise ValueError / TypeError.
"""

import pkgutil

# The compiled module is built into <build>/python/grin/, the pure-Python files live in python/grin/:
# let the package span every grin/ folder on sys.path (the first one found wins for each module).
__path__ = pkgutil.extend_path(__path__, __name__)

__version__ = "0.1.0"

try:
    from . import _native
except ImportError as _e:  # built without the module, or not built yet
    _native = None
    _native_error = _e

    class GrinError(RuntimeError):
        """An invalid scene (file + field + what is wrong)."""
else:
    _native_error = None
    GrinError = _native.GrinError

import numpy as _np

#: ReasonForTermination codes (the numbers of vtkStreamTracer where the meaning is the same).
TERMINATION_NAMES = {
    0: "none", 1: "left the box", 2: "invalid seed", 3: "invalid index",
    4: "maximum propagation", 5: "maximum steps", 6: "step too small",
}
if _native is not None:
    TERMINATION_NAMES = dict(_native.TERMINATION_NAMES)


# The shared libraries the compiled module links from the system, and the Debian packages that
# bring them: a pip-installed grin on a machine without them fails at the first native call with
# the package to install rather than the loader's bare "cannot open shared object file".
_SYSTEM_LIBRARIES = {
    "libopenvdb": "libopenvdb10.0 (or libopenvdb-dev)",
    "libtbb": "libtbb12 (or libtbb-dev)",
    "libblosc": "libblosc1",
    "libembree": "libembree3-3",
    "libImath": "libimath-3-1-29",
    "libOpenEXR": "libopenexr-3-1-30",
    "libboost_iostreams": "libboost-iostreams1.74.0",
}


def _missing_library_hint(error):
    text = str(error)
    if "cannot open shared object file" not in text:
        return ""
    for prefix, package in _SYSTEM_LIBRARIES.items():
        if prefix in text:
            return (f" The system library {text.split(':')[0].strip()} is missing: install the Debian "
                    f"package {package} (`apt-get install {package.split(' ')[0]}`); scripts/setup "
                    "installs every package grin needs.")
    return " A system library is missing: scripts/setup installs every package grin needs."


def _whole(value, name, lo, hi, hint=""):
    """`value` as an int from lo to hi, or ValueError naming `name` (an int of 100 bits would
    otherwise meet pybind11's overflow as an unexplained TypeError)."""
    if isinstance(value, (float, _np.floating)) and float(value).is_integer():
        value = int(value)
    if isinstance(value, bool) or not isinstance(value, (int, _np.integer)):
        raise TypeError(f"{name}: must be a whole number, got {value!r}")
    v = int(value)
    if not lo <= v <= hi:
        raise ValueError(f"{name}: must be between {lo} and {hi}{hint}, got {v}")
    return v


_INT64_MAX = 2**63 - 1
#: The most photons one render emits (grin::kMaxPhotons).
MAX_PHOTONS = 10**15


def _require_native():
    if _native is None:
        raise ImportError(
            "grin._native is not built or cannot be loaded: run scripts/setup (or build with "
            "GRIN_BUILD_PYTHON=ON and put <build>/python on sys.path); the import failed with: "
            f"{_native_error}.{_missing_library_hint(_native_error)}")
    return _native


class Ray:
    """One traced ray: views into the arrays of its Paths."""

    __slots__ = ("index", "points", "direction", "n", "L", "s", "t", "reason", "steps")

    def __init__(self, paths, k):
        a, b = int(paths.offsets[k]), int(paths.offsets[k + 1])
        self.index = k
        self.points = paths.points[a:b]
        self.direction = paths.direction[a:b]
        self.n = paths.n[a:b]
        self.L = paths.L[a:b]
        self.s = paths.s[a:b]
        self.t = paths.t[a:b]
        self.reason = int(paths.reasons[k])
        self.steps = int(paths.steps[k])

    def __len__(self):
        return len(self.points)

    def __repr__(self):
        return (f"<grin.Ray {self.index}: {len(self)} points, "
                f"{TERMINATION_NAMES.get(self.reason, self.reason)}>")


class Paths:
    """Traced rays as flat numpy arrays, all points of all rays concatenated.

    Per point (M rows): points (M, 3), direction (M, 3, unit), n (refractive index), L (optical
    path length), s (arc length), t (the ray parameter, dt = ds / n), surface_event (the
    SurfaceEvent code of each point: 0 none, 1 refracted, 2 reflected, 3 total internal
    reflection, 4 mirror, 5 absorbed, 6 diffuse, 7 received). Per ray (N rows): offsets
    (N + 1: ray k is rows offsets[k]:offsets[k + 1]), reasons (ReasonForTermination codes),
    steps (accepted curved steps + straight segments, as the VTK writer's NumberOfSteps),
    curved_steps, straight_segments, rejected, evaluations, and the final state of each ray:
    end_points (N, 3), end_direction (N, 3), end_index, end_L, end_s, end_t (these are there
    also when the trace did not record points).
    """

    _fields = ("points", "offsets", "n", "L", "s", "t", "direction", "surface_event", "reasons", "steps",
               "curved_steps", "straight_segments", "rejected", "evaluations", "end_index",
               "end_points", "end_direction", "end_L", "end_s", "end_t")

    def __init__(self, arrays):
        for f in self._fields:
            setattr(self, f, arrays[f])

    def __len__(self):
        return len(self.offsets) - 1

    def __getitem__(self, k):
        if k < 0:
            k += len(self)
        if not 0 <= k < len(self):
            raise IndexError(f"ray {k} of {len(self)}")
        return Ray(self, k)

    def __iter__(self):
        return (Ray(self, k) for k in range(len(self)))

    def __repr__(self):
        return f"<grin.Paths: {len(self)} rays, {len(self.points)} points>"

    @property
    def seed_ids(self):
        return _np.arange(len(self), dtype=_np.int64)

    def to_vtk(self):
        """vtkPolyData of polylines with the arrays of the C++ writer (see grin.vtk)."""
        from . import vtk as _vtk
        return _vtk.paths_to_polydata(self)

    def to_pyvista(self):
        """pyvista.PolyData (needs pyvista installed)."""
        from . import vtk as _vtk
        return _vtk.to_pyvista(self)


#: Gladstone-Dale constant of air at 589 nm (m^3/kg) and its specific gas constant (J/(kg K)).
AIR_GLADSTONE_DALE = 2.26e-4
AIR_GAS_CONSTANT = 287.05


def air_gladstone_dale(wavelength):
    """K of dry air (m^3/kg) at a vacuum wavelength in nm: Edlen's standard-air dispersion over
    its density (lib/grin/media/gas.h); 2.2623e-4 at 589.3 nm."""
    return _require_native().air_gladstone_dale(float(wavelength))


def _spacing3(spacing):
    """(dx, dy, dz) from one number or three; ValueError unless each is finite and > 0."""
    try:
        h = _np.asarray(spacing, dtype=_np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"spacing must be a number or three numbers (dx, dy, dz), got {spacing!r}") from None
    if h.ndim == 0:
        h = _np.repeat(h, 3)
    if h.shape != (3,):
        raise ValueError(f"spacing must be a number or three numbers (dx, dy, dz), got {spacing!r}")
    if not _np.all(_np.isfinite(h)) or not _np.all(h > 0):
        what = "a finite number > 0" if _np.ndim(spacing) == 0 else "finite and > 0 on every axis"
        raise ValueError(f"spacing must be {what}, got {spacing!r}")
    return tuple(float(x) for x in h)


class Medium:
    """A medium built in memory (a sparse grid from a numpy block), for Scene.from_json(media=...)."""

    def __init__(self, native):
        self._native = native
        self.bounds = None  #: (2, 3) the box of the block's points (from_array), or None
        self.spacing = None  #: from_array's spacing: a number, or (dx, dy, dz) when given so
        self.quantity = None  #: what from_array's values are ("n", "density", "temperature")
        self._dn_dvalue = None  # dn / d value per point (from_array), for trace_gradient
        self._shape = None
        self._field = None  # (K, pressure, gas_constant) of from_array: values -> n

    @classmethod
    def from_array(cls, values, origin=(0.0, 0.0, 0.0), spacing=1.0, quantity="n", *,
                   interpolation="tricubic", background=None, tolerance=1e-7,
                   relative_tolerance=1e-4, edge="linear", K=None, wavelength=None,
                   pressure=101325.0, gas_constant=AIR_GAS_CONSTANT, reference=None):
        """A grid medium from values[k, j, i] at origin + spacing * (i, j, k) (as grin.read_vdb gives).

        spacing: one number (cubic voxels) or three, (dx, dy, dz), for a grid whose voxels are
        boxes (values[k, j, i] at origin + (i dx, j dy, k dz)), as CFD grids often are.

        quantity: "n" (the index), "density" (n = 1 + K rho, Gladstone-Dale; K in 1/density units;
        None: dry air's at `wavelength` nm, air_gladstone_dale, or 2.26e-4 m^3/kg, air's at
        589 nm, without a wavelength: give the beam's for flow images at another one) or "temperature" (an ideal gas: rho = p / (R T) with
        pressure p, a number or an array like values, and gas_constant R; then Gladstone-Dale).
        Any dtype and memory layout; n is computed in float64. background: n outside the block
        (None: n at values[0, 0, 0]); voxels within tolerance of it, and within relative_tolerance
        times the field's largest deviation from it, are not stored (a UserWarning when the step
        that pruning leaves exceeds 1e-3 of that deviation). edge: what the interpolation reads
        beyond the block's faces: "linear" (the last two values continued: a linear field stays
        linear up to the faces), "clamp" (the edge value) or "background" (docs/vdb.md). The grid
        stores n - reference (None: the background), so weak fields keep float's seven digits.
        ValueError on a wrong shape, NaN or infinite values, n <= 0 or T <= 0.
        """
        a = _np.asarray(values)
        if _np.iscomplexobj(a) or not (_np.issubdtype(a.dtype, _np.number) or a.dtype == bool):
            raise TypeError(f"values must be real numbers, got dtype {a.dtype}")
        if a.ndim != 3:
            raise ValueError(f"values must be a 3-d array [k, j, i] (nz, ny, nx), got shape {a.shape}")
        if min(a.shape) < 1:
            raise ValueError(f"values must have at least one point on every axis, got shape {a.shape}")
        a = _np.ascontiguousarray(a, dtype=_np.float64)
        origin = [float(x) for x in origin]
        if len(origin) != 3:
            raise ValueError("origin must have 3 numbers")
        h = _spacing3(spacing)

        def first_bad(mask, what):
            k, j, i = (int(x) for x in _np.argwhere(mask)[0])
            raise ValueError(f"values[{k}, {j}, {i}] = {float(a[k, j, i])!r}: {what}")

        if not _np.all(_np.isfinite(a)):
            first_bad(~_np.isfinite(a), "not a finite number")
        if quantity not in ("n", "density", "temperature"):
            raise ValueError(f'quantity must be "n", "density" or "temperature", got {quantity!r}')
        if quantity == "temperature":
            if _np.any(a <= 0):
                first_bad(a <= 0, "a temperature must be > 0 (kelvin)")
            p = _np.broadcast_to(_np.asarray(pressure, dtype=_np.float64), a.shape)
            if not _np.all(_np.isfinite(p)) or _np.any(p <= 0):
                raise ValueError("pressure must be finite and > 0 (pascal) everywhere")
            pressure = float(p.flat[0]) if p.strides == (0, 0, 0) else _np.ascontiguousarray(p)
        if K is None:
            K = AIR_GLADSTONE_DALE if wavelength is None else air_gladstone_dale(wavelength)
        # The arithmetic is lib/grin/media/gas.h's, shared with the VTK filters.
        try:
            n = _require_native().index_from_field(a, quantity, float(K), pressure,
                                                   float(gas_constant))
        except GrinError as e:
            raise ValueError(str(e)) from None
        # dn / d value, the chain rule trace_gradient applies (the arithmetic of gas.h differentiated).
        if quantity == "n":
            dn_dvalue = 1.0
        elif quantity == "density":
            dn_dvalue = float(K)
        else:
            dn_dvalue = -float(K) * _np.asarray(pressure, dtype=_np.float64) / (float(gas_constant) * a * a)
        shape = a.shape
        nz, ny, nx = a.shape
        del a  # the float64 copy of values need not outlive n
        try:
            m = cls(_require_native().medium_from_index(
                n, origin, list(h), interpolation, background, float(tolerance), reference,
                str(edge), float(relative_tolerance)))
        except GrinError as e:
            raise ValueError(str(e)) from None
        if m._native.warning:
            import warnings
            warnings.warn(m._native.warning, UserWarning, stacklevel=2)
        m.quantity = quantity
        m._shape = shape
        m._dn_dvalue = dn_dvalue
        m._field = (float(K), pressure, float(gas_constant))
        m.bounds = _np.array([origin, [origin[0] + h[0] * (nx - 1), origin[1] + h[1] * (ny - 1),
                                       origin[2] + h[2] * (nz - 1)]])
        m.spacing = h[0] if h[0] == h[1] == h[2] and _np.ndim(spacing) == 0 else h
        return m

    kind = property(lambda self: self._native.kind)
    active_voxels = property(lambda self: self._native.active_voxels)
    memory_bytes = property(lambda self: self._native.memory_bytes)
    reference = property(lambda self: self._native.reference, doc="n = reference + stored value")
    background = property(lambda self: self._native.background)

    def index(self, points, wavelength=550.0):
        """n at each row of points (N, 3)."""
        return self._native.index(points, wavelength)

    def __repr__(self):
        return f"<grin.Medium {self.kind}: {self.active_voxels} active voxels>"


def _ambient_box(text, media, default_medium):
    """The box of the in-memory medium that a scene's JSON makes its ambient one (its "medium"
    names it, or default_medium does when there is no "medium"), when the JSON has no "bounds";
    else None (the parser then asks for "bounds")."""
    import json
    try:
        j = json.loads(text)
    except ValueError:
        return None  # the parser names the error
    if not isinstance(j, dict) or "bounds" in j:
        return None
    name = j.get("medium", default_medium)
    m = media.get(name) if isinstance(name, str) else None
    return getattr(m, "bounds", None) if isinstance(m, Medium) else None


class Scene:
    """A validated scene: medium, bounding box, seeds and trace settings."""

    def __init__(self, native, text=None, media=None):
        self._native = native
        self._text = text
        self._media = dict(media or {})  # the grin.Medium objects handed to from_json, by name

    @classmethod
    def load(cls, path, random_seed=None):
        """Reads a scene file; GrinError names the file and the field on invalid input.

        "seeds" may be left out (grin.trace takes the rays); Scene.trace then says they are needed.
        """
        if random_seed is not None:
            random_seed = _whole(random_seed, "random_seed", 0, _INT64_MAX)
        native = _require_native().Scene.load(str(path), random_seed, True)
        with open(path, encoding="utf-8") as f:
            return cls(native, f.read())

    @classmethod
    def from_json(cls, text, label="<string>", random_seed=None, media=None, *,
                  default_medium=None, default_bounds=None, seeds_given=False):
        """Parses scene text (a str, or a dict that is turned into JSON first).

        media: {name: grin.Medium} built in memory; the JSON names them like those of its "media"
        ("medium": "field", an object's "inside": "field"). What a pipeline gives besides
        (grin::SceneContext): default_medium, the ambient medium's name when the JSON has no
        "medium"; default_bounds ((min xyz), (max xyz)) when it has no "bounds". Without either,
        a scene whose ambient medium is one of `media` made by Medium.from_array takes that
        medium's box (its .bounds). "seeds" may be left out: grin.trace takes the rays, and
        Scene.trace says the seeds are needed (seeds_given is accepted and changes nothing).
        """
        if random_seed is not None:
            random_seed = _whole(random_seed, "random_seed", 0, _INT64_MAX)
        if isinstance(text, dict):
            import json
            text = json.dumps(text)
        given = {}
        for name, m in (media or {}).items():
            if not isinstance(m, Medium):
                raise TypeError(f"media[{name!r}] must be a grin.Medium, got {type(m).__name__}")
            given[str(name)] = m._native
        if default_bounds is None:
            default_bounds = _ambient_box(text, media or {}, default_medium)
        bounds = None if default_bounds is None else [float(x) for x in _np.ravel(default_bounds)]
        return cls(_require_native().Scene.from_json(text, label, random_seed, given,
                                                     default_medium or "", bounds, True), text, media)

    def schlieren(self, threads=0, progress=None):
        """Flow images of the scene's "schlieren" section (docs/flow-imaging.md) as numpy arrays.

        A dict: eps_x, eps_y (rad), shift_x, shift_y, dopl, bos_x, bos_y (scene units), bos_px_x,
        bos_px_y (camera pixels), interferogram (infinite fringe), interferogram_finite (tilted
        reference beam), schlieren, shadowgraph_jacobian, background, warped, valid (ny, nx);
        shadowgraph, shadowgraph_sigma and ray_counts on the screen grid; color_schlieren
        (ny, nx, 3); exit_points and exit_directions (N, 3); reference_index,
        exit_plane_distance, pixel_size, fringe_spacing, wavelength; grids: where the beam grid
        (on the exit plane) and the screen grid lie in world coordinates and which arrays they
        hold (grin.vtk.flow_images_to_image_data makes them vtkImageData, as flow.vti and
        shadowgraph.vti of `grin schlieren`). Row 0 is at -v. progress: None or
        callable(done, total), called now and then with the rays traced so far; an exception
        it raises stops the run and is raised here.
        """
        if self._text is None:
            raise ValueError("this scene has no JSON text to read its schlieren section from")
        return _require_native().flow_images(self._native, self._text, threads, progress)

    file = property(lambda self: self._native.file)
    name = property(lambda self: self._native.name)
    medium_kind = property(lambda self: self._native.medium_kind)
    random_seed = property(lambda self: self._native.random_seed)
    settings = property(lambda self: self._native.settings, doc="trace settings (a dict)")

    @property
    def bounds(self):
        """(2, 3): the box's min and max corners."""
        return self._native.bounds

    @property
    def seeds(self):
        """(origins (N, 3), directions (N, 3), wavelengths (N,)) of the scene's own seeds."""
        n = self._native
        return n.seed_origins, n.seed_directions, n.seed_wavelengths

    def index(self, points, wavelength=550.0):
        """n at each row of points (N, 3); NaN where the medium has no valid index."""
        return self._native.index(points, wavelength)

    def trace(self, **kwargs):
        """Traces the scene's own seeds; keyword arguments as for grin.trace."""
        o, d, w = self.seeds
        if len(o) == 0:
            raise ValueError(f'{self.file}: the scene has no "seeds" to trace: add them to the scene, '
                             'or give the rays: grin.trace(scene, origins, directions)')
        return trace(self, o, d, w, **kwargs)

    def __repr__(self):
        return f"<grin.Scene {self.file!r}: {self.medium_kind}, {len(self.seeds[0])} seeds>"


def trace(scene, origins, directions, wavelengths=None, *, integrator=None, step=None,
          tolerance=None, max_steps=None, max_propagation=None, threads=0, progress=None,
          record=True):
    """Traces one ray per row of origins (N, 3) / directions (N, 3) through scene's medium and box.

    wavelengths: None (550 nm), a number or (N,) in nanometres. integrator ("euler", "rk4",
    "sharma", "symplectic", "adaptive"), step (arc length), tolerance (adaptive), max_steps,
    max_propagation (arc length): None keeps the scene's setting. threads: 0 uses all cores; the
    result does not depend on it. progress: None or callable(done, total), called now and then
    from a worker thread (the GIL is released while rays are traced); an exception it raises
    stops the trace and propagates. record=False keeps no points, only each ray's end state.
    Returns a Paths.
    """
    native = _require_native()
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a grin.Scene, got {type(scene).__name__}")
    arrays = native.trace(scene._native, origins, directions, wavelengths, integrator, step,
                          tolerance, max_steps, max_propagation, int(threads), progress,
                          bool(record))
    return Paths(arrays)


class TraceGradient:
    """What grin.trace_gradient returns: the rays' end states and d loss / d (the medium's values).

    gradient: for a grid medium (grin.Medium.from_array) a float64 array of the values' shape
    (nz, ny, nx), d loss / d value in the quantity the values were given in (n, density or
    temperature); for an analytic medium a dict {parameter name: d loss / d parameter}
    (the parabolic fiber: "n0", "g"). gradient_n: the same with respect to n (grids: before
    the chain rule through Gladstone-Dale and the gas law). Per ray (N rows): end_points (N, 3),
    end_directions (N, 3, unit), optical_paths (N,), arc_lengths (N,), valid (N, bool: the ray
    has an end state and a gradient), reasons (N, TERMINATION_NAMES codes), steps (N,),
    surface_events (N,: refractions and reflections on the way).
    recomputed_steps: steps computed again from checkpoints (rays longer than the state store,
    lib/grin/adjoint.h); peak_states: the most states one ray held at once for its reverse
    sweep (bounded, whatever its steps), state_bytes: the bytes of one; seconds: the native
    call's time; loss: the loss callable's value, or the misfit's (None without one);
    ray_loss: each ray's misfit term (None without a misfit).
    """

    __slots__ = ("gradient", "gradient_n", "end_points", "end_directions", "optical_paths",
                 "arc_lengths", "valid", "reasons", "steps", "surface_events", "recomputed_steps",
                 "seconds", "loss", "peak_states", "state_bytes", "ray_loss")

    def __init__(self, **kw):
        for k in self.__slots__:
            setattr(self, k, kw.get(k))

    def __repr__(self):
        return (f"<grin.TraceGradient {len(self.valid)} rays, {int(_np.count_nonzero(self.valid))} valid>")


def trace_gradient(scene, origins, directions, *, d_end_point=None, d_end_direction=None,
                   d_optical_path=None, medium="field", wavelengths=None, step=None, max_steps=None,
                   max_propagation=None, threads=0, loss=None, values=None, misfit=None,
                   progress=None):
    """Traces rays as grin.trace does and differentiates a loss of their end states.

    The loss is sum_i d_end_point[i] . end_point_i + d_end_direction[i] . end_direction_i +
    d_optical_path[i] * optical_path_i, i.e. the d_* arguments are the gradient of any scalar
    loss with respect to each ray's end point (N, 3), unit end direction (N, 3) and optical path
    (N,) (None: zero). `medium` names the scene's medium to differentiate: an in-memory grid
    (grin.Medium.from_array, handed to Scene.from_json as media={name: medium}) or an analytic
    parabolic fiber (the scene's inline medium is named "ambient"); the scene's other media must
    be homogeneous, and its surfaces refract, reflect or stop the rays as grin.trace's do, with
    the branch each ray took held fixed. The discrete scheme is differentiated (fixed Sharma
    steps, the kernel, the landings on the box and on surfaces, Snell's law): the gradient
    equals finite differences of the returned end states (docs/inverse.md, "Gradients").
    wavelengths: accepted as for grin.trace (these media do not disperse). step, max_steps,
    max_propagation: None keeps the scene's. threads: 0 uses all cores; the result does not
    depend on it, bit for bit. Returns a TraceGradient (one call gives both the forward results
    and the gradient, as an optimiser needs). progress: None or callable(done, total), called
    now and then (at least every 0.1 s on each thread) with the rays done; an exception it
    raises stops the run and is raised here. Ctrl-C stops the run with or without it
    (KeyboardInterrupt), as grin.trace's.

    values: None, or an array of the shape given to from_array, in its quantity: the grid medium
    `medium` with these values instead of its own (same block, kernel, background, K, pressure),
    so that an optimiser changes the field without building a Medium and a Scene each iteration.

    loss: instead of the d_* arrays, a callable(result) -> (value, d_end_point, d_end_direction,
    d_optical_path) of the forward results (a TraceGradient without gradient; any d_* may be
    None), for a loss whose derivatives depend on the end states (a misfit): the rays are traced
    once for it, then again with its derivatives, and the result's `loss` is its value.

    misfit: instead of both, the misfit of deflectometry (and interferometry) computed in the
    native code as each ray ends, so that it and its gradient cost one forward pass: a dict of
    "basis" (N, 2, 3) vectors a1, a2, "measured" (N, 2) m1, m2 and "weights" (N,) w, for
    sum_i w_i ((a1_i . e_i - m1_i)^2 + (a2_i . e_i - m2_i)^2) over the unit end directions e_i;
    optionally "opd_weights" (N,) wL with "opd_plane" (N,) Z, "opd" (N,) and "n0": plus
    wL_i (opd_i(end) - opd_i)^2, opd_i(end) the optical path difference against n0 to the plane
    normal to the ray's initial direction d at distance Z from its origin o, the ray carried
    straight on from its end point p: L + n0 (Z - d . (p - o)) / (d . e) - n0 Z. The result's
    `ray_loss` (N,) holds each ray's term (0 for rays without an end state) and `loss` their sum.
    """
    native = _require_native()
    if misfit is not None:
        if loss is not None or d_end_point is not None or d_end_direction is not None or d_optical_path is not None:
            raise ValueError("give misfit alone, not with loss or the d_* arrays")
        if not isinstance(misfit, dict):
            raise TypeError("misfit must be a dict (basis, measured, weights[, opd_weights, opd_plane, opd, n0])")
        n_rays = len(_np.asarray(origins))
        misfit = dict(misfit)
        b = _np.asarray(misfit.get("basis"), dtype=_np.float64) if "basis" in misfit else None
        if b is None or b.shape != (n_rays, 2, 3):
            raise ValueError(f"misfit['basis'] must have shape ({n_rays}, 2, 3)")
        misfit["basis"] = _np.ascontiguousarray(b.reshape(n_rays, 6))
    if not isinstance(scene, Scene):
        raise TypeError(f"scene must be a grin.Scene, got {type(scene).__name__}")
    if loss is not None:
        if not callable(loss):
            raise TypeError("loss must be callable(result) -> (value, d_end_point, d_end_direction, "
                            "d_optical_path)")
        if d_end_point is not None or d_end_direction is not None or d_optical_path is not None:
            raise ValueError("give either loss or the d_* arrays, not both")
        kw = dict(medium=medium, wavelengths=wavelengths, step=step, max_steps=max_steps,
                  max_propagation=max_propagation, threads=threads, values=values, progress=progress)
        first = trace_gradient(scene, origins, directions, **kw)
        value, dp, du, dl = loss(first)
        out = trace_gradient(scene, origins, directions, d_end_point=dp, d_end_direction=du,
                             d_optical_path=dl, **kw)
        out.loss = float(value)
        return out
    given = scene._media.get(medium)
    if wavelengths is not None:
        n_rays = len(_np.asarray(origins))
        w = _np.asarray(wavelengths, dtype=float)
        if not (w.ndim == 0 or w.shape == (n_rays,)) or not _np.all(_np.isfinite(w)) or _np.any(w <= 0):
            raise ValueError(f"wavelengths must be a number or ({n_rays},) finite numbers > 0 (nanometres)")
    n_override = None
    dn_dvalue = None if given is None else given._dn_dvalue
    if values is not None:
        if given is None or given._shape is None:
            raise ValueError(f"values: medium {medium!r} is not a grid made by grin.Medium.from_array")
        v = _np.asarray(values, dtype=_np.float64)
        if v.shape != tuple(given._shape):
            raise ValueError(f"values must have the shape of the medium's block {tuple(given._shape)}, "
                             f"got {v.shape}")
        if not _np.all(_np.isfinite(v)):
            raise ValueError("values: must be finite numbers")
        K, pressure, gas_constant = given._field
        if given.quantity == "temperature" and _np.any(v <= 0):
            raise ValueError("values: a temperature must be > 0 (kelvin)")
        try:
            n_override = native.index_from_field(_np.ascontiguousarray(v), given.quantity, K, pressure,
                                                 gas_constant)
        except GrinError as e:
            raise ValueError(str(e)) from None
        if given.quantity == "temperature":
            dn_dvalue = -K * _np.asarray(pressure, dtype=_np.float64) / (gas_constant * v * v)
    d = native.trace_gradient(scene._native, str(medium), None if given is None else given._native,
                              origins, directions, d_end_point, d_end_direction, d_optical_path,
                              step, max_steps, max_propagation, int(threads), n_override, misfit,
                              progress)
    names = list(d["parameter_names"])
    g = d["gradient"]
    if names:
        gradient_n = gradient = {k: float(v) for k, v in zip(names, g)}
    else:
        gradient_n = g.reshape(given._shape)
        gradient = gradient_n * dn_dvalue
    return TraceGradient(gradient=gradient, gradient_n=gradient_n, end_points=d["end_points"],
                         end_directions=d["end_directions"], optical_paths=d["optical_paths"],
                         arc_lengths=d["arc_lengths"], valid=d["valid"], reasons=d["reasons"],
                         steps=d["steps"], surface_events=d["surface_events"], recomputed_steps=int(d["recomputed_steps"]),
                         seconds=float(d["seconds"]), peak_states=int(d["peak_states"]),
                         state_bytes=int(d["state_bytes"]), ray_loss=d.get("ray_loss"),
                         loss=None if "ray_loss" not in d else float(_np.sum(d["ray_loss"])))


class IndexGrid:
    """An index grid read from a .vdb file, dense over its active box padded by two voxels.

    values (nz, ny, nx) float32 with values[k, j, i] at origin + spacing * (i, j, k) (world
    units; spacing a number, or (dx, dy, dz) for a grid of box voxels); background is n outside the grid; active_voxels counts the sparse grid's voxels.
    A grid that stores n - reference (weak fields, docs/vdb.md) gives values in float64
    (reference + stored value), dn the stored float32 deviation; reference is 0 otherwise.
    """

    __slots__ = ("values", "origin", "spacing", "background", "active_voxels", "file", "grid",
                 "reference", "dn")

    def __init__(self, d, file, grid):
        self.values = d["values"]
        self.origin = tuple(d["origin"])
        s = d["spacing"]
        self.spacing = float(s) if _np.ndim(s) == 0 else tuple(float(x) for x in s)
        self.background = float(d["background"])
        self.active_voxels = int(d["active_voxels"])
        self.reference = float(d.get("reference", 0.0))
        self.dn = d.get("dn")
        self.file = file
        self.grid = grid

    @property
    def dimensions(self):
        """(nx, ny, nz): points along x, y, z (VTK's order)."""
        nz, ny, nx = self.values.shape
        return nx, ny, nz

    def __repr__(self):
        return (f"<grin.IndexGrid {self.file!r}:{self.grid} {self.dimensions} at {self.origin}, "
                f"spacing {self.spacing}>")


def read_vdb(path, grid="n"):
    """Reads index grid `grid` of a .vdb file (GrinError names the file and the grid)."""
    path = str(path)
    return IndexGrid(_require_native().read_vdb(path, grid), path, grid)


class ReceiverImage:
    """One receiver of a photon run: (ny, nx) numpy images and the grid they lie on.

    irradiance [W/m^2], illuminance [lux], sigma (one-sigma photon noise of irradiance);
    pixel (iy, ix) is centred at origin + ix * spacing[0] * u + iy * spacing[1] * v.
    power: watts received on the whole object; power_on_grid: watts that landed in a pixel.
    """

    __slots__ = ("name", "irradiance", "illuminance", "sigma", "origin", "u", "v", "spacing",
                 "center", "size", "power", "power_on_grid", "hits", "pixel_area_m2")

    def __init__(self, d):
        for k in self.__slots__:
            setattr(self, k, d[k])

    @property
    def shape(self):
        return self.irradiance.shape

    def pixel_centers(self):
        """(ny, nx, 3): the world position of every pixel centre."""
        ny, nx = self.shape
        o, u, v = (_np.asarray(a, dtype=float) for a in (self.origin, self.u, self.v))
        ix = _np.arange(nx)[None, :, None] * self.spacing[0]
        iy = _np.arange(ny)[:, None, None] * self.spacing[1]
        return o + ix * u + iy * v

    def __repr__(self):
        return f"<grin.ReceiverImage {self.name!r} {self.shape}: {self.power:.4g} W received>"


class RenderResult:
    """What grin.render returns: receivers (ReceiverImage), budgets (one dict per source:
    emitted, received, absorbed_surfaces, absorbed_media, escaped, terminated, roulette_killed,
    roulette_gained, relative_imbalance), total (the same summed), stats, seed."""

    def __init__(self, d):
        self.receivers = [ReceiverImage(r) for r in d["receivers"]]
        self.budgets = list(d["budgets"])
        self.total = dict(d["total"])
        self.stats = dict(d["stats"])
        self.seed = d["seed"]

    def receiver(self, name):
        for r in self.receivers:
            if r.name == name:
                return r
        raise KeyError(f"no receiver named {name!r} (have {[r.name for r in self.receivers]})")

    def __repr__(self):
        return (f"<grin.RenderResult {len(self.receivers)} receivers, "
                f"{self.stats['photons']} photons, seed {self.seed}>")


def render(scene, photons=100000, *, seed=None, threads=0, progress=None, share=None):
    """Traces photons from the scene's sources to its receivers (the light of `grin render`).

    seed: the random seed (default: the scene's); the result depends on it and on `photons`
    only, never on `threads`. progress(done, total) is called now and then (an exception it
    raises stops the run and is re-raised). share: the processes of a run split over several
    (docs/mpi.md), an object with `rank`, `ranks`, `allgather(bytes) -> list of bytes` (every
    process's, in rank order) and `gather(bytes)` (the same on rank 0, [] elsewhere; or None),
    called by every process together: each traces its share of the photon batches, and rank 0's
    result is bitwise the one-process result (the other processes' images are zero when there
    is a gather). grin.vtk.controller_share makes one over VTK's vtkMultiProcessController.
    Returns a RenderResult.
    """
    native = scene._native if isinstance(scene, Scene) else scene
    photons = _whole(photons, "photons", 1, MAX_PHOTONS, " (1e15)")
    if seed is not None:
        seed = _whole(seed, "seed", 0, _INT64_MAX)
    return RenderResult(_require_native().render(native, photons, seed, int(threads),
                                                 progress, share))


# Ray-deflection tomography and BOS views (pure Python over trace / trace_gradient; scipy is
# imported when a reconstruction runs). docs/inverse.md.
from .tomography import reconstruct  # noqa: E402
from .bos import bos_view, bos_view_from_schlieren  # noqa: E402
