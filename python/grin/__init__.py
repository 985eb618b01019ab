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


def _require_native():
    if _native is None:
        raise ImportError(
            "grin._native is not built: run scripts/setup (or build with GRIN_BUILD_PYTHON=ON and "
            f"put <build>/python on sys.path); the import failed with: {_native_error}")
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


class Scene:
    """A validated scene: medium, bounding box, seeds and trace settings."""

    def __init__(self, native):
        self._native = native

    @classmethod
    def load(cls, path, random_seed=None):
        """Reads a scene file; GrinError names the file and the field on invalid input."""
        return cls(_require_native().Scene.load(str(path), random_seed))

    @classmethod
    def from_json(cls, text, label="<string>", random_seed=None):
        """Parses scene text (a str, or a dict that is turned into JSON first)."""
        if isinstance(text, dict):
            import json
            text = json.dumps(text)
        return cls(_require_native().Scene.from_json(text, label, random_seed))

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


class IndexGrid:
    """An index grid read from a .vdb file, dense over its active box padded by two voxels.

    values (nz, ny, nx) float32 with values[k, j, i] at origin + spacing * (i, j, k) (world
    units); background is n outside the grid; active_voxels counts the sparse grid's voxels.
    """

    __slots__ = ("values", "origin", "spacing", "background", "active_voxels", "file", "grid")

    def __init__(self, d, file, grid):
        self.values = d["values"]
        self.origin = tuple(d["origin"])
        self.spacing = float(d["spacing"])
        self.background = float(d["background"])
        self.active_voxels = int(d["active_voxels"])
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


def render(scene, photons=100000, *, seed=None, threads=0, progress=None):
    """Traces photons from the scene's sources to its receivers (the light of `grin render`).

    seed: the random seed (default: the scene's); the result depends on it and on `photons`
    only, never on `threads`. progress(done, total) is called now and then (an exception it
    raises stops the run and is re-raised). Returns a RenderResult.
    """
    native = scene._native if isinstance(scene, Scene) else scene
    return RenderResult(_require_native().render(native, int(photons), seed, int(threads),
                                                 progress))
