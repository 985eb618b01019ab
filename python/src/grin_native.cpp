// grin._native: a thin pybind11 layer over lib/ (no VTK here; see shared/DEPENDENCIES.md).
//
// Scenes are loaded and validated by grin::parseScene / grin::loadScene; rays are traced by
// grin::Tracer::traceAll with the GIL released. Results come back as flat numpy arrays: all
// points of all rays concatenated, with offsets[k]..offsets[k+1] the points of ray k (the same
// layout as a vtkCellArray's offsets). The Python side (grin/__init__.py) wraps them.
#include <pybind11/functional.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "grin/adjoint.h"
#include "grin/error.h"
#include "grin/flow/flow_grid.h"
#include "grin/io/picture.h"
#include "grin/flow/schlieren.h"
#include "grin/light/photon_tracer.h"
#include "grin/media/analytic.h"
#include "grin/media/dense.h"
#include "grin/media/gas.h"
#include "grin/media/vdb.h"
#include "grin/medium.h"
#include "grin/scene.h"
#include "grin/settings.h"
#include "grin/tracer.h"

namespace py = pybind11;

namespace {

using ScenePtr = std::shared_ptr<grin::Scene>;
using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Thrown through TBB to stop a trace whose progress callback raised.
struct ProgressAborted {};

/// A native progress callback over the Python one: it takes the GIL, and an exception the Python
/// callback raises is kept in `error` and stops the run (ProgressAborted); the caller re-raises
/// it. Without a Python callback it still lets Ctrl-C stop the run: CPython runs signal handlers
/// only on the main thread, which takes part in the run (TBB's calling thread), so there, at
/// each report, it takes the GIL and runs them (PyErr_CheckSignals); the KeyboardInterrupt they
/// raise stops the run as a callback's exception does.
template <typename Int>
std::function<void(Int, Int)> progressCallback(const py::object& progress, std::exception_ptr& error) {
  if (progress.is_none()) {
    const std::thread::id caller = std::this_thread::get_id();
    return [caller, &error](Int, Int) {
      if (std::this_thread::get_id() != caller) return;
      py::gil_scoped_acquire gil;
      if (error) throw ProgressAborted{};
      if (PyErr_CheckSignals() != 0) {
        error = std::make_exception_ptr(py::error_already_set());
        throw ProgressAborted{};
      }
    };
  }
  return [&progress, &error](Int done, Int total) {
    py::gil_scoped_acquire gil;
    if (error) throw ProgressAborted{};
    try {
      progress(done, total);
    } catch (...) {
      error = std::current_exception();
      throw ProgressAborted{};
    }
  };
}

// New arrays always get explicit strides: pybind11 2.10 computes default strides from the dtype's
// item size, which it reads at the NumPy 1.x offset of PyArray_Descr; under NumPy 2 that gives 0.
template <typename T>
py::array_t<T> vector1(py::ssize_t n) {
  return py::array_t<T>({n}, {static_cast<py::ssize_t>(sizeof(T))});
}
template <typename T>
py::array_t<T> rows3(py::ssize_t n) {
  const auto size = static_cast<py::ssize_t>(sizeof(T));
  return py::array_t<T>({n, py::ssize_t{3}}, {3 * size, size});
}

py::array_t<double> vec3Array(const std::vector<grin::Vec3>& v) {
  py::array_t<double> a = rows3<double>(static_cast<py::ssize_t>(v.size()));
  double* p = a.mutable_data();
  for (std::size_t i = 0; i < v.size(); ++i) {
    p[3 * i] = v[i].x;
    p[3 * i + 1] = v[i].y;
    p[3 * i + 2] = v[i].z;
  }
  return a;
}

/// An (N, 3) array of doubles from `obj`; ValueError naming `what` otherwise.
Array points3(const py::handle& obj, const char* what) {
  Array a;
  try {
    a = Array::ensure(obj);
  } catch (const py::error_already_set&) {
    a = Array();
  }
  if (!a) throw py::value_error(std::string(what) + " must be an array of numbers");
  if (a.ndim() != 2 || a.shape(1) != 3)
    throw py::value_error(std::string(what) + " must have shape (N, 3), got " +
                          std::string(py::str(py::tuple(py::cast(std::vector<py::ssize_t>(
                              a.shape(), a.shape() + a.ndim()))))));
  return a;
}

/// ValueError naming the first row whose origin is not finite or whose direction is not a finite,
/// non-zero vector (such a ray has no start: the tracer would end it as an invalid seed).
void checkRays(const Array& origins, const Array& directions) {
  const double* o = origins.data();
  const double* d = directions.data();
  auto row = [](const double* p) {
    std::ostringstream s;
    s << "(" << p[0] << ", " << p[1] << ", " << p[2] << ")";
    return s.str();
  };
  for (py::ssize_t i = 0; i < origins.shape(0); ++i) {
    const double* p = o + 3 * i;
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2]))
      throw py::value_error("origins[" + std::to_string(i) + "] = " + row(p) + ": must be finite numbers");
    const double* u = d + 3 * i;
    const double len = std::hypot(u[0], u[1], u[2]);  // no underflow (1e-300) or overflow (1e200)
    if (!std::isfinite(u[0]) || !std::isfinite(u[1]) || !std::isfinite(u[2]) || !(len > 0) || !std::isfinite(len))
      throw py::value_error("directions[" + std::to_string(i) + "] = " + row(u) +
                            ": must be a finite vector of non-zero length");
  }
}

/// A direction row as the tracer takes it: as given, or, when its length is beyond 1e+-100 (its
/// square would underflow or overflow), scaled by a power of two (exactly) to a length near 1.
grin::Vec3 directionRow(const double* u) {
  const grin::Vec3 v(u[0], u[1], u[2]);
  const double len = std::hypot(u[0], u[1], u[2]);
  if (len >= 1e-100 && len <= 1e100) return v;
  const int e = std::ilogb(std::fmax(std::fabs(u[0]), std::fmax(std::fabs(u[1]), std::fabs(u[2]))));
  return {std::ldexp(u[0], -e), std::ldexp(u[1], -e), std::ldexp(u[2], -e)};
}

grin::TraceSettings overrideSettings(grin::TraceSettings s, const grin::Box& bounds,
                                     const std::optional<std::string>& integrator,
                                     std::optional<double> step, std::optional<double> tolerance,
                                     std::optional<std::int64_t> maxSteps,
                                     std::optional<double> maxPropagation) {
  // The keywords' names are the defaults of grin::OverrideNames; a bad value is a ValueError.
  try {
    return grin::applyOverrides(s, bounds, {integrator, step, tolerance, maxSteps, maxPropagation});
  } catch (const grin::Error& e) {
    throw py::value_error(e.what());
  }
}

py::dict trace(const ScenePtr& scene, const py::object& originsObj, const py::object& directionsObj,
               const py::object& wavelengthsObj, const std::optional<std::string>& integrator,
               std::optional<double> step, std::optional<double> tolerance,
               std::optional<std::int64_t> maxSteps, std::optional<double> maxPropagation,
               int threads, const py::object& progress, bool record) {
  if (!scene) throw py::value_error("scene must be a grin scene");
  const Array origins = points3(originsObj, "origins");
  const Array directions = points3(directionsObj, "directions");
  const py::ssize_t N = origins.shape(0);
  if (directions.shape(0) != N)
    throw py::value_error("directions must have as many rows as origins (" + std::to_string(N) +
                          "), got " + std::to_string(directions.shape(0)));
  checkRays(origins, directions);
  if (threads < 0) throw py::value_error("threads: must be >= 0 (0: all cores)");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable(done, total) or None");

  std::vector<grin::Seed> seeds(static_cast<std::size_t>(N));
  {
    const double* o = origins.data();
    const double* d = directions.data();
    for (py::ssize_t i = 0; i < N; ++i) {
      seeds[i].origin = {o[3 * i], o[3 * i + 1], o[3 * i + 2]};
      seeds[i].direction = directionRow(d + 3 * i);
    }
  }
  if (!wavelengthsObj.is_none()) {
    Array w;
    try {
      w = Array::ensure(wavelengthsObj);
    } catch (const py::error_already_set&) {
      w = Array();
    }
    if (!w) throw py::value_error("wavelengths must be a number or an array of numbers");
    const bool scalar = w.ndim() == 0;
    if (!scalar && !(w.ndim() == 1 && w.shape(0) == N))
      throw py::value_error("wavelengths must be a number or have shape (" + std::to_string(N) + ",)");
    const double* p = w.data();
    for (py::ssize_t i = 0; i < N; ++i) {
      const double v = scalar ? p[0] : p[i];
      if (!(v > 0) || !std::isfinite(v))
        throw py::value_error("wavelengths: must be finite numbers > 0 (nanometres)");
      seeds[i].wavelength = v;
    }
  }

  grin::TraceSettings settings =
      overrideSettings(scene->settings, scene->bounds, integrator, step, tolerance, maxSteps, maxPropagation);
  settings.record = record;
  const grin::Tracer tracer(scene->world(), scene->bounds, settings);

  std::exception_ptr callbackError;
  const auto report = progressCallback<std::size_t>(progress, callbackError);

  std::vector<grin::RayPath> paths;
  {
    py::gil_scoped_release nogil;
    try {
      paths = tracer.traceAll(seeds, threads, report);
    } catch (const ProgressAborted&) {
    }
  }
  if (callbackError) std::rethrow_exception(callbackError);

  std::size_t M = 0;
  for (const auto& p : paths) M += p.r.size();
  const auto m = static_cast<py::ssize_t>(M);
  auto points = rows3<double>(m), dir = rows3<double>(m);
  auto n = vector1<double>(m), L = vector1<double>(m), s = vector1<double>(m), t = vector1<double>(m);
  auto offsets = vector1<std::int64_t>(N + 1), steps = vector1<std::int64_t>(N),
       curved = vector1<std::int64_t>(N), straight = vector1<std::int64_t>(N),
       rejected = vector1<std::int64_t>(N), evaluations = vector1<std::int64_t>(N);
  auto reasons = vector1<std::int32_t>(N);
  auto events = vector1<std::int32_t>(m);
  auto endIndex = vector1<double>(N), endL = vector1<double>(N), endS = vector1<double>(N),
       endT = vector1<double>(N);
  auto endPoints = rows3<double>(N), endDir = rows3<double>(N);
  {
    double *P = points.mutable_data(), *D = dir.mutable_data(), *pn = n.mutable_data(),
           *pL = L.mutable_data(), *ps = s.mutable_data(), *pt = t.mutable_data(),
           *pe = endIndex.mutable_data(), *eL = endL.mutable_data(), *eS = endS.mutable_data(),
           *eT = endT.mutable_data(), *eP = endPoints.mutable_data(), *eD = endDir.mutable_data();
    std::int64_t *po = offsets.mutable_data(), *pst = steps.mutable_data(),
                 *pc = curved.mutable_data(), *pl = straight.mutable_data(),
                 *pr = rejected.mutable_data(), *pv = evaluations.mutable_data();
    std::int32_t* pw = reasons.mutable_data();
    std::int32_t* pev = events.mutable_data();
    py::gil_scoped_release nogil;
    std::size_t j = 0;
    po[0] = 0;
    for (std::size_t k = 0; k < paths.size(); ++k) {
      const grin::RayPath& p = paths[k];
      for (std::size_t i = 0; i < p.r.size(); ++i, ++j) {
        P[3 * j] = p.r[i].x;
        P[3 * j + 1] = p.r[i].y;
        P[3 * j + 2] = p.r[i].z;
        D[3 * j] = p.dir[i].x;
        D[3 * j + 1] = p.dir[i].y;
        D[3 * j + 2] = p.dir[i].z;
        pn[j] = p.n[i];
        pL[j] = p.L[i];
        ps[j] = p.s[i];
        pt[j] = p.t[i];
        pev[j] = i < p.event.size() ? p.event[i] : 0;
      }
      po[k + 1] = static_cast<std::int64_t>(j);
      pw[k] = static_cast<std::int32_t>(p.reason);
      pst[k] = p.steps + p.straightSegments;
      pc[k] = p.steps;
      pl[k] = p.straightSegments;
      pr[k] = p.rejected;
      pv[k] = p.evaluations;
      pe[k] = p.endIndex;
      eL[k] = p.end.L;
      eS[k] = p.end.s;
      eT[k] = p.end.t;
      const double Tn = norm(p.end.T);
      const grin::Vec3 u = Tn > 0 ? p.end.T / Tn : grin::Vec3();
      for (int c = 0; c < 3; ++c) {
        eP[3 * k + c] = p.end.r[c];
        eD[3 * k + c] = u[c];
      }
    }
  }
  py::dict out;
  out["points"] = points;
  out["offsets"] = offsets;
  out["n"] = n;
  out["L"] = L;
  out["s"] = s;
  out["t"] = t;
  out["direction"] = dir;
  out["surface_event"] = events;
  out["reasons"] = reasons;
  out["steps"] = steps;
  out["curved_steps"] = curved;
  out["straight_segments"] = straight;
  out["rejected"] = rejected;
  out["evaluations"] = evaluations;
  out["end_index"] = endIndex;
  out["end_points"] = endPoints;
  out["end_direction"] = endDir;
  out["end_L"] = endL;
  out["end_s"] = endS;
  out["end_t"] = endT;
  return out;
}

py::dict settingsDict(const grin::TraceSettings& s) {
  py::dict d;
  d["integrator"] = std::string(grin::integratorName(s.integrator));
  d["step"] = s.step;
  d["tolerance"] = s.tolerance;
  d["min_step"] = s.minStep;
  d["max_step"] = s.maxStep;
  d["max_steps"] = s.maxSteps;
  d["max_propagation"] = s.maxPropagation;
  d["boundary_tolerance"] = s.boundaryTolerance;
  return d;
}

py::array_t<double> image2(const std::vector<double>& v, int nx, int ny) {
  const auto d = static_cast<py::ssize_t>(sizeof(double));
  py::array_t<double> a({py::ssize_t(ny), py::ssize_t(nx)}, {py::ssize_t(nx) * d, d});
  std::copy(v.begin(), v.end(), a.mutable_data());
  return a;
}

py::tuple vec3Tuple(const grin::Vec3& v) { return py::make_tuple(v.x, v.y, v.z); }

/// A medium built in Python (grin.Medium.from_array), handed to scenes by name. It keeps the
/// block of n it was made from (double), which grin.trace_gradient differentiates.
struct PyMedium {
  grin::MediumPtr medium;
  std::string warning;  ///< what building it warned of (grin::pruneWarning), or empty
  std::vector<double> n;            ///< n[(k * ny + j) * nx + i]
  std::array<int, 3> dims{0, 0, 0}; ///< nx, ny, nz
  grin::Vec3 origin;
  grin::Vec3 spacing{1, 1, 1};  ///< (dx, dy, dz)
  double background = 1;
  double reference = 1;  ///< the grid stores n - reference (its edge layer's guard reads it)
  grin::GridKernel kernel = grin::GridKernel::Tricubic;
  grin::GridEdge edge = grin::GridEdge::Background;  ///< what the grid holds beyond the block
};
using PyMediumPtr = std::shared_ptr<PyMedium>;

/// An index block (nz, ny, nx) of doubles as a grid medium (deviation storage, vdb.h).
PyMediumPtr mediumFromIndex(const py::array_t<double, py::array::c_style | py::array::forcecast>& n,
                            const std::vector<double>& origin, const std::vector<double>& spacing,
                            const std::string& interpolation, std::optional<double> background,
                            double tolerance, std::optional<double> reference,
                            const std::string& edge, double relativeTolerance) {
  if (n.ndim() != 3) throw py::value_error("values must be a 3-d array [k, j, i]");
  if (origin.size() != 3) throw py::value_error("origin must have 3 numbers");
  if (spacing.size() != 1 && spacing.size() != 3)
    throw py::value_error("spacing must be a number or 3 numbers (dx, dy, dz)");
  const grin::Vec3 h = spacing.size() == 1 ? grin::Vec3(spacing[0], spacing[0], spacing[0])
                                           : grin::Vec3(spacing[0], spacing[1], spacing[2]);
  grin::VdbInterpolation interp;
  if (!grin::parseInterpolation(interpolation, interp))
    throw py::value_error("interpolation: unknown \"" + interpolation + "\" (known: trilinear, tricubic)");
  grin::DenseToGridOptions o;
  if (!grin::parseGridEdge(edge, o.edge))
    throw py::value_error("edge: unknown \"" + edge + "\" (known: linear, clamp, background)");
  const std::array<int, 3> dims{int(n.shape(2)), int(n.shape(1)), int(n.shape(0))};
  std::vector<double> v(n.data(), n.data() + n.size());
  if (background && !std::isfinite(*background))
    throw py::value_error("background: must be a finite number (or None: the index at the grid's edge)");
  o.relativeTolerance = relativeTolerance;
  std::string warning;
  o.warning = &warning;
  if (background) o.background = *background;
  o.tolerance = tolerance;
  if (reference) o.reference = *reference;
  py::gil_scoped_release nogil;
  auto grid = grin::indexGridFromDense(v, dims, {origin[0], origin[1], origin[2]}, h, o, "values");
  auto out = std::make_shared<PyMedium>();
  out->medium = std::make_shared<grin::VdbMedium>(grid, interp, "values");
  out->warning = warning;
  out->background = std::isnan(o.background) ? v[0] : o.background;
  out->reference = std::isnan(o.reference) ? out->background : o.reference;
  out->edge = o.edge;
  out->n = std::move(v);
  out->dims = dims;
  out->origin = {origin[0], origin[1], origin[2]};
  out->spacing = h;
  out->kernel = interp == grin::VdbInterpolation::Trilinear ? grin::GridKernel::Trilinear : grin::GridKernel::Tricubic;
  return out;
}

/// n from what a block holds (lib/grin/media/gas.h): one arithmetic with the VTK filters.
py::array_t<double> indexFromField(const py::array_t<double, py::array::c_style | py::array::forcecast>& values,
                                   const std::string& quantity, double K, py::object pressure,
                                   double gasConstant) {
  if (values.ndim() != 3) throw py::value_error("values must be a 3-d array [k, j, i]");
  grin::FieldToIndex o;
  if (!grin::parseFieldQuantity(quantity, o.quantity))
    throw py::value_error("quantity must be \"n\", \"density\" or \"temperature\", got \"" + quantity + "\"");
  o.K = K;
  o.gasConstant = gasConstant;
  const std::array<int, 3> dims{int(values.shape(2)), int(values.shape(1)), int(values.shape(0))};
  // Read where numpy holds them and returned without a copy (a 500^3 block is 1 GB a copy).
  py::array_t<double, py::array::c_style | py::array::forcecast> pa;
  bool haveArray = false;
  if (py::isinstance<py::float_>(pressure) || py::isinstance<py::int_>(pressure)) {
    o.pressure = pressure.cast<double>();
  } else {
    pa = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(pressure);
    if (!pa || pa.size() != values.size()) throw py::value_error("pressure must be a number or an array like values");
    haveArray = true;
  }
  auto n = std::make_unique<std::vector<double>>();
  {
    py::gil_scoped_release nogil;
    *n = grin::indexFromField(values.data(), std::size_t(values.size()), haveArray ? pa.data() : nullptr,
                              haveArray ? std::size_t(pa.size()) : 0, dims, o, "values");
  }
  double* data = n->data();
  py::capsule owner(n.get(), [](void* p) { delete static_cast<std::vector<double>*>(p); });
  n.release();
  return py::array_t<double>({values.shape(0), values.shape(1), values.shape(2)}, data, owner);
}

/// Where a flow grid lies and which arrays it holds (grin/flow/flow_grid.h): grin.vtk builds
/// its image data from this and the dict's images, as the grin program's flow.vti is built.
py::dict flowGridDict(const grin::flow::FlowGrid& g) {
  py::dict d;
  d["shape"] = py::make_tuple(g.ny, g.nx);
  d["origin"] = py::make_tuple(g.origin.x, g.origin.y, g.origin.z);
  d["spacing"] = py::make_tuple(g.dx, g.dy);
  d["direction"] = py::make_tuple(g.u.x, g.v.x, g.d.x, g.u.y, g.v.y, g.d.y, g.u.z, g.v.z, g.d.z);
  py::list arrays;
  for (const auto& a : g.arrays) {
    py::tuple keys(a.keys.size());
    for (std::size_t k = 0; k < a.keys.size(); ++k) keys[k] = a.keys[k];
    arrays.append(py::make_tuple(a.name, keys, a.units));
  }
  d["arrays"] = arrays;
  d["active_scalars"] = g.activeScalars;
  return d;
}

/// grin::flow::computeFlow on the scene's world with the "schlieren" section of `text`.
py::dict flowImages(const ScenePtr& scene, const std::string& text, int threads, const py::object& progress) {
  if (!scene) throw py::value_error("scene must be a grin scene");
  if (threads < 0) throw py::value_error("threads: must be >= 0 (0: all cores)");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable(done, total) or None");
  grin::flow::FlowSpec spec;
  grin::flow::FlowImages im;
  std::exception_ptr callbackError;
  const auto report = progressCallback<std::size_t>(progress, callbackError);
  {
    py::gil_scoped_release nogil;
    spec = grin::flow::parseFlowSpec(text, scene->file, scene->bounds, scene->unitMeters);
    const grin::Tracer tracer(scene->world(), scene->bounds, scene->settings);
    try {
      im = grin::flow::computeFlow(tracer, spec, threads, report);
    } catch (const ProgressAborted&) {
    }
  }
  if (callbackError) std::rethrow_exception(callbackError);
  const int nx = im.nx, ny = im.ny;
  py::dict d;
  const grin::flow::FlowGrid beam = grin::flow::beamGrid(im, spec), screen = grin::flow::screenGrid(im, spec);
  for (const auto* g : {&beam, &screen})
    for (const auto& a : g->arrays)
      for (const auto& key : a.keys)
        if (const std::vector<double>* v = grin::flow::flowImage(im, key)) d[key.c_str()] = image2(*v, g->nx, g->ny);
  const auto f = static_cast<py::ssize_t>(sizeof(float));
  py::array_t<float> rgb({py::ssize_t(ny), py::ssize_t(nx), py::ssize_t(3)}, {py::ssize_t(nx) * 3 * f, 3 * f, f});
  std::copy(im.color.begin(), im.color.end(), rgb.mutable_data());
  d["color_schlieren"] = rgb;
  std::vector<double> valid(im.valid.begin(), im.valid.end());
  d["valid"] = image2(valid, nx, ny);
  d["exit_points"] = vec3Array(im.exitPoint);
  d["exit_directions"] = vec3Array(im.exitDirection);
  d["reference_index"] = im.n0;
  d["exit_plane_distance"] = im.exitDistance;
  d["pixel_size"] = py::make_tuple(im.pixelWidth, im.pixelHeight);
  d["fringe_spacing"] = im.fringeSpacing;
  d["wavelength"] = spec.beam.wavelength;
  d["rays_lost"] = im.raysLost;
  d["curved_steps"] = im.trace.steps;
  py::dict grids;
  grids["beam"] = flowGridDict(beam);
  grids["screen"] = flowGridDict(screen);
  d["grids"] = grids;
  return d;
}

/// A figure of an image (ny, nx; row 0 at -v, the bottom) as grin_vtk writes flow images: title,
/// picture, colour bar with its ends and units. (h, w, 3) uint8, row 0 at the top.
py::array_t<std::uint8_t> figurePy(const py::array_t<double, py::array::c_style | py::array::forcecast>& values,
                                   const std::string& title, const std::string& bar, double lo, double hi,
                                   const std::string& units, int scale) {
  if (values.ndim() != 2) throw py::value_error("values must be a 2-d array (ny, nx)");
  grin::ColourBar b;
  if (bar == "grey") b = grin::ColourBar::Grey;
  else if (bar == "viridis") b = grin::ColourBar::Viridis;
  else throw py::value_error("bar must be \"grey\" or \"viridis\", got \"" + bar + "\"");
  if (!(std::isfinite(lo) && std::isfinite(hi) && hi > lo)) throw py::value_error("lo and hi must be finite, lo < hi");
  const int ny = int(values.shape(0)), nx = int(values.shape(1));
  if (scale < 1) scale = std::max(1, 480 / std::max(1, nx));
  std::vector<double> v(values.data(), values.data() + values.size());
  const grin::RGBImage img = grin::figure(grin::picture(v, nx, ny, lo, hi, b, scale), title, b, lo, hi, units);
  py::array_t<std::uint8_t> out({py::ssize_t(img.height), py::ssize_t(img.width), py::ssize_t(3)},
                                {py::ssize_t(img.width) * 3, py::ssize_t(3), py::ssize_t(1)});
  std::copy(img.rgb.begin(), img.rgb.end(), out.mutable_data());
  return out;
}

py::dict budgetDict(const grin::EnergyBudget& b) {
  py::dict d;
  d["source"] = b.source;
  d["photons"] = b.photons;
  d["emitted"] = b.emitted;
  d["received"] = b.received;
  d["absorbed_surfaces"] = b.absorbedSurfaces;
  d["absorbed_media"] = b.absorbedMedia;
  d["escaped"] = b.escaped;
  d["terminated"] = b.terminated;
  d["roulette_killed"] = b.rouletteKilled;
  d["roulette_gained"] = b.rouletteGained;
  d["relative_imbalance"] = b.relativeImbalance();
  return d;
}

/// The processes of a run (grin::ProcessShare) over a Python object with `rank`, `ranks`,
/// `allgather(bytes) -> [bytes]` and optionally `gather(bytes) -> [bytes]` (the ParaView plugin's
/// over vtkMultiProcessController, grin.vtk). The exchanges take the GIL; an exception they
/// raise becomes a grin::Error with its message (the run stops on this process).
grin::ProcessShare pythonShare(const py::object& share) {
  grin::ProcessShare s;
  if (share.is_none()) return s;
  s.rank = share.attr("rank").cast<int>();
  s.ranks = share.attr("ranks").cast<int>();
  if (s.ranks < 1 || s.rank < 0 || s.rank >= s.ranks)
    throw py::value_error("share: rank must be in [0, ranks) and ranks >= 1");
  auto call = [](py::object fn) {
    return [fn](const std::string& mine) {
      py::gil_scoped_acquire gil;
      try {
        std::vector<std::string> out;
        for (const py::handle& b : fn(py::bytes(mine))) out.push_back(b.cast<std::string>());
        return out;
      } catch (py::error_already_set& e) {
        throw grin::Error(std::string("process exchange: ") + e.what());
      } catch (const py::cast_error& e) {
        throw grin::Error(std::string("process exchange: not a list of bytes: ") + e.what());
      }
    };
  };
  s.allgather = call(share.attr("allgather"));
  if (py::hasattr(share, "gather") && !share.attr("gather").is_none()) s.gather = call(share.attr("gather"));
  return s;
}

/// Forward photon tracing from the scene's sources to its receivers (grin::renderPhotons).
py::dict render(const ScenePtr& scene, std::int64_t photons, std::optional<std::uint64_t> seed,
                int threads, const py::object& progress, const py::object& share) {
  if (!scene) throw py::value_error("scene must be a grin scene");
  if (photons <= 0) throw py::value_error("photons: must be > 0");
  if (threads < 0) throw py::value_error("threads: must be >= 0 (0: all cores)");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable(done, total) or None");
  grin::PhotonSettings settings;
  settings.photons = photons;
  settings.seed = seed ? *seed : scene->randomSeed;
  settings.threads = threads;
  settings.storePhotons = false;
  settings.share = pythonShare(share);
  std::exception_ptr callbackError;
  settings.progress = progressCallback<std::int64_t>(progress, callbackError);
  grin::RenderResult result;
  {
    py::gil_scoped_release nogil;
    try {
      result = grin::renderPhotons(*scene, settings);
    } catch (const ProgressAborted&) {
    }
  }
  if (callbackError) std::rethrow_exception(callbackError);

  py::list receivers;
  for (const grin::ReceiverImage& r : result.receivers) {
    const grin::ReceiverSpec& sp = r.spec;
    py::dict d;
    d["name"] = sp.name;
    d["irradiance"] = image2(r.irradiance, sp.nx, sp.ny);
    d["illuminance"] = image2(r.illuminance, sp.nx, sp.ny);
    d["sigma"] = image2(r.sigma, sp.nx, sp.ny);
    d["origin"] = vec3Tuple(sp.origin());
    d["u"] = vec3Tuple(sp.u);
    d["v"] = vec3Tuple(sp.v);
    d["spacing"] = py::make_tuple(sp.pixelWidth(), sp.pixelHeight());
    d["center"] = vec3Tuple(sp.center);
    d["size"] = py::make_tuple(sp.width, sp.height);
    d["power"] = r.power;
    d["power_on_grid"] = r.powerOnGrid;
    d["hits"] = r.hits;
    d["pixel_area_m2"] = r.pixelAreaM2;
    receivers.append(d);
  }
  py::list budgets;
  for (const grin::EnergyBudget& b : result.budgets) budgets.append(budgetDict(b));
  py::dict stats;
  stats["photons"] = result.stats.photons;
  stats["traces"] = result.stats.traces;
  stats["steps"] = result.stats.steps;
  stats["straight_segments"] = result.stats.straightSegments;
  stats["surface_events"] = result.stats.surfaceEvents;
  stats["surfaces_met_from_unexpected_side"] = result.stats.mediumMismatches;
  stats["evaluations"] = result.stats.evaluations;
  stats["seconds"] = result.stats.seconds;
  py::dict out;
  out["receivers"] = receivers;
  out["budgets"] = budgets;
  out["total"] = budgetDict(result.total());
  out["stats"] = stats;
  out["seed"] = settings.seed;
  return out;
}

/// Rows of an optional (N, 3) or (N,) array of loss weights (None: zeros).
std::vector<double> weightRows(const py::object& obj, py::ssize_t N, int cols, const char* name) {
  std::vector<double> out(std::size_t(N) * cols, 0.0);
  if (obj.is_none()) return out;
  Array a;
  try {
    a = Array::ensure(obj);
  } catch (const py::error_already_set&) {
    a = Array();
  }
  const bool ok = a && (cols == 1 ? (a.ndim() == 1 && a.shape(0) == N)
                                  : (a.ndim() == 2 && a.shape(0) == N && a.shape(1) == cols));
  if (!ok)
    throw py::value_error(std::string(name) + " must have shape (" + std::to_string(N) +
                          (cols == 1 ? ",)" : ", " + std::to_string(cols) + ")"));
  std::copy(a.data(), a.data() + a.size(), out.begin());
  for (double v : out)
    if (!std::isfinite(v)) throw py::value_error(std::string(name) + ": must be finite numbers");
  return out;
}

/// grin::traceGradient over the scene's medium `name` (an in-memory grid, given as `given`, or an
/// analytic parabolic fiber), with the scene's box and trace settings.
py::dict traceGradientPy(const ScenePtr& scene, const std::string& name, const py::object& given,
                         const py::object& originsObj, const py::object& directionsObj,
                         const py::object& dEndPoint, const py::object& dEndDirection,
                         const py::object& dOpticalPath, std::optional<double> step,
                         std::optional<std::int64_t> maxSteps, std::optional<double> maxPropagation,
                         int threads, const py::object& nOverride, const py::object& misfitObj,
                         const py::object& progress) {
  if (!scene) throw py::value_error("scene must be a grin scene");
  if (threads < 0) throw py::value_error("threads: must be >= 0 (0: all cores)");
  if (!progress.is_none() && !PyCallable_Check(progress.ptr()))
    throw py::type_error("progress must be callable(done, total) or None");
  const Array origins = points3(originsObj, "origins");
  const Array directions = points3(directionsObj, "directions");
  const py::ssize_t N = origins.shape(0);
  if (directions.shape(0) != N)
    throw py::value_error("directions must have as many rows as origins (" + std::to_string(N) +
                          "), got " + std::to_string(directions.shape(0)));
  checkRays(origins, directions);
  int index = -1;
  for (std::size_t i = 0; i < scene->mediumNames.size(); ++i)
    if (scene->mediumNames[i] == name) index = int(i);
  if (index < 0) {
    std::string names;
    for (const auto& m : scene->mediumNames) names += (names.empty() ? "\"" : ", \"") + m + "\"";
    throw py::value_error("medium: the scene has no medium named \"" + name + "\" (it has " + names + ")");
  }
  // The other media must be homogeneous (glass, air around the field): their n is a constant.
  std::vector<double> indices(scene->media.size(), 0.0);
  for (std::size_t i = 0; i < scene->media.size(); ++i) {
    if (int(i) == index) continue;
    auto* h = dynamic_cast<const grin::HomogeneousMedium*>(scene->media[i].get());
    if (!h)
      throw py::value_error("trace_gradient: medium \"" + scene->mediumNames[i] + "\" (" +
                            scene->media[i]->kind() + ") is neither the one differentiated (\"" + name +
                            "\") nor homogeneous");
    indices[i] = h->n();
  }
  grin::TraceSettings ts = overrideSettings(scene->settings, scene->bounds, std::nullopt, step, std::nullopt, maxSteps,
                                            maxPropagation);
  if (ts.integrator != grin::IntegratorType::Sharma)
    throw py::value_error(std::string("trace_gradient: the scene's integrator is \"") +
                          grin::integratorName(ts.integrator) +
                          "\"; gradients are taken through fixed Sharma steps (\"integrator\": \"sharma\")");
  std::unique_ptr<grin::DiffMedium> diff;
  const grin::Medium* med = scene->media[std::size_t(index)].get();
  if (auto* p = dynamic_cast<const grin::ParabolicMedium*>(med)) {
    diff = std::make_unique<grin::DiffParabolic>(p->n0(), p->g(), p->origin(), p->axis());
  } else if (auto* q = dynamic_cast<const grin::PolynomialMedium*>(med)) {
    const auto& c = q->coefficients();
    const double k[7] = {c.n0, c.nr2, c.nr4, c.nr6, c.nz1, c.nz2, c.nz3};
    diff = std::make_unique<grin::DiffPolynomial>(k, q->origin(), q->axis());
  } else {
    PyMediumPtr pm;
    if (!given.is_none()) pm = py::cast<PyMediumPtr>(given);
    if (!pm || pm->medium.get() != med || pm->n.empty())
      throw py::value_error("medium: \"" + name + "\" (" + med->kind() +
                            ") has no gradient: in-memory grids (grin.Medium.from_array, handed to the "
                            "scene as media=), the parabolic fiber and the polynomial are differentiated");
    std::vector<double> n = pm->n;
    if (!nOverride.is_none()) {
      const Array a = Array::ensure(nOverride);
      if (!a || a.size() != py::ssize_t(n.size()))
        throw py::value_error("values must have the shape of the medium's block (" +
                              std::to_string(pm->dims[2]) + ", " + std::to_string(pm->dims[1]) + ", " +
                              std::to_string(pm->dims[0]) + ")");
      n.assign(a.data(), a.data() + a.size());
      for (double v : n)
        if (!(v > 0) || !std::isfinite(v)) throw py::value_error("values: n must be finite and > 0 everywhere");
    }
    diff = std::make_unique<grin::DiffGrid>(std::move(n), pm->dims[0], pm->dims[1], pm->dims[2], pm->origin,
                                            pm->spacing, pm->background, pm->kernel, pm->edge, pm->reference);
  }
  grin::GradientSettings gs;
  gs.step = ts.step;
  gs.maxSteps = ts.maxSteps;
  gs.maxPropagation = ts.maxPropagation;
  gs.box = scene->bounds;
  gs.threads = threads;
  gs.geometry = scene->geometry;
  gs.indices = indices;
  gs.differentiated = index;
  gs.ambient = scene->ambient;
  std::vector<grin::GradientRay> rays(static_cast<std::size_t>(N));
  for (py::ssize_t i = 0; i < N; ++i) {
    rays[i].origin = {origins.data()[3 * i], origins.data()[3 * i + 1], origins.data()[3 * i + 2]};
    rays[i].direction = directionRow(directions.data() + 3 * i);
  }
  std::vector<grin::RayLossWeights> weights;
  const bool any = !dEndPoint.is_none() || !dEndDirection.is_none() || !dOpticalPath.is_none();
  if (any) {
    const auto p = weightRows(dEndPoint, N, 3, "d_end_point");
    const auto d = weightRows(dEndDirection, N, 3, "d_end_direction");
    const auto l = weightRows(dOpticalPath, N, 1, "d_optical_path");
    weights.resize(std::size_t(N));
    for (py::ssize_t i = 0; i < N; ++i) {
      weights[i].endPoint = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
      weights[i].endDirection = {d[3 * i], d[3 * i + 1], d[3 * i + 2]};
      weights[i].opticalPath = l[i];
    }
  }
  // A misfit of each ray's end state (ExitMisfit): the seeds come from the end state as each
  // ray ends, so the loss and its gradient cost one forward pass.
  grin::ExitMisfit misfit;
  if (!misfitObj.is_none()) {
    if (any) throw py::value_error("give either misfit or the d_* arrays, not both");
    const py::dict md = py::cast<py::dict>(misfitObj);
    auto rows = [&](const char* key, int cols, bool required) {
      if (!md.contains(key)) {
        if (required) throw py::value_error(std::string("misfit: missing \"") + key + "\"");
        return std::vector<double>(std::size_t(N) * cols, 0.0);
      }
      return weightRows(md[key], N, cols, (std::string("misfit[\"") + key + "\"]").c_str());
    };
    const auto basis = rows("basis", 6, true), measured = rows("measured", 2, true);
    const auto w = rows("weights", 1, true);
    const bool opd = md.contains("opd_weights");
    const auto plane = rows("opd_plane", 1, opd), target = rows("opd", 1, opd), wL = rows("opd_weights", 1, false);
    misfit.n0 = md.contains("n0") ? py::cast<double>(md["n0"]) : 1.0;
    if (!(misfit.n0 > 0) || !std::isfinite(misfit.n0)) throw py::value_error("misfit[\"n0\"]: must be a number > 0");
    misfit.rays.resize(std::size_t(N));
    for (py::ssize_t i = 0; i < N; ++i) {
      grin::ExitMisfit::Ray& q = misfit.rays[std::size_t(i)];
      const double* b = basis.data() + 6 * i;
      q.a1 = {b[0], b[1], b[2]};
      q.a2 = {b[3], b[4], b[5]};
      q.m1 = measured[2 * i];
      q.m2 = measured[2 * i + 1];
      q.w = w[i];
      q.o0 = rays[i].origin;
      q.d0 = grin::normalize(rays[i].direction);
      q.plane = plane[i];
      q.opd = target[i];
      q.wL = wL[i];
    }
  }
  std::exception_ptr callbackError;
  gs.progress = progressCallback<std::size_t>(progress, callbackError);
  grin::GradientResult r;
  {
    py::gil_scoped_release nogil;
    try {
      if (misfitObj.is_none()) {
        r = grin::traceGradient(*diff, gs, rays, weights);
      } else {
        const grin::RaySeedFn seed = std::cref(misfit);
        r = grin::traceGradientSeeded(*diff, gs, rays, seed);
      }
    } catch (const ProgressAborted&) {
    }
  }
  if (callbackError) std::rethrow_exception(callbackError);
  std::vector<grin::Vec3> ep(rays.size()), ed(rays.size());
  auto L = vector1<double>(N), S = vector1<double>(N);
  auto valid = vector1<bool>(N);
  auto reasons = vector1<std::int32_t>(N);
  auto steps = vector1<std::int64_t>(N);
  auto events = vector1<std::int32_t>(N);
  for (py::ssize_t i = 0; i < N; ++i) {
    const grin::GradientRayEnd& e = r.ends[std::size_t(i)];
    ep[i] = e.r;
    ed[i] = e.direction;
    L.mutable_data()[i] = e.L;
    S.mutable_data()[i] = e.s;
    valid.mutable_data()[i] = e.valid;
    reasons.mutable_data()[i] = e.reason;
    steps.mutable_data()[i] = e.steps;
    events.mutable_data()[i] = e.surfaceEvents;
  }
  auto g = vector1<double>(py::ssize_t(r.gradient.size()));
  std::copy(r.gradient.begin(), r.gradient.end(), g.mutable_data());
  py::dict d;
  d["end_points"] = vec3Array(ep);
  d["end_directions"] = vec3Array(ed);
  d["optical_paths"] = L;
  d["arc_lengths"] = S;
  d["valid"] = valid;
  d["reasons"] = reasons;
  d["steps"] = steps;
  d["surface_events"] = events;
  d["gradient"] = g;
  if (!r.rayLoss.empty()) {
    auto rl = vector1<double>(N);
    std::copy(r.rayLoss.begin(), r.rayLoss.end(), rl.mutable_data());
    d["ray_loss"] = rl;
  }
  d["parameter_names"] = diff->parameterNames();
  d["recomputed_steps"] = r.recomputedSteps;
  d["peak_states"] = r.peakStates;
  d["state_bytes"] = r.stateBytes;
  d["seconds"] = r.seconds;
  return d;
}

}  // namespace

PYBIND11_MODULE(_native, m) {
  m.doc() = "grin's compiled core: scenes and the curved-ray tracer (no VTK).";

  // grin::Error (a scene's file + field message) -> grin.GrinError, a RuntimeError.
  py::register_exception<grin::Error>(m, "GrinError", PyExc_RuntimeError);

  py::class_<grin::Scene, std::shared_ptr<grin::Scene>>(m, "Scene")
      .def_static(
          "load",
          [](const std::string& path, std::optional<std::uint64_t> randomSeed, bool seedsGiven) {
            grin::SceneContext context;
            context.seedsGiven = seedsGiven;
            return std::make_shared<grin::Scene>(
                grin::parseScene(grin::readSceneFile(path), path, randomSeed, context));
          },
          py::arg("path"), py::arg("random_seed") = py::none(), py::arg("seeds_given") = false,
          py::call_guard<py::gil_scoped_release>())
      .def_static(
          "from_json",
          [](const std::string& text, const std::string& label,
             std::optional<std::uint64_t> randomSeed, const py::dict& media,
             const std::string& defaultMedium, std::optional<std::vector<double>> defaultBounds,
             bool seedsGiven) {
            grin::SceneContext context;
            for (const auto& item : media) {
              const std::string name = py::cast<std::string>(item.first);
              if (!py::isinstance<PyMedium>(item.second))
                throw py::type_error("media[\"" + name + "\"] must be a grin.Medium");
              context.media.emplace_back(name, py::cast<PyMediumPtr>(item.second)->medium);
            }
            context.defaultMedium = defaultMedium;
            if (defaultBounds) {
              if (defaultBounds->size() != 6)
                throw py::value_error("default_bounds must be 6 numbers (min xyz, max xyz)");
              const auto& b = *defaultBounds;
              context.defaultBounds = grin::Box{{b[0], b[1], b[2]}, {b[3], b[4], b[5]}};
            }
            context.seedsGiven = seedsGiven;
            py::gil_scoped_release nogil;
            return std::make_shared<grin::Scene>(grin::parseScene(text, label, randomSeed, context));
          },
          py::arg("text"), py::arg("label") = "<string>", py::arg("random_seed") = py::none(),
          py::arg("media") = py::dict(), py::arg("default_medium") = "",
          py::arg("default_bounds") = py::none(), py::arg("seeds_given") = false)
      .def_property_readonly("file", [](const grin::Scene& s) { return s.file; })
      .def_property_readonly("name", [](const grin::Scene& s) { return s.name; })
      .def_property_readonly("medium_kind", [](const grin::Scene& s) { return s.medium->kind(); })
      .def_property_readonly("random_seed", [](const grin::Scene& s) { return s.randomSeed; })
      .def_property_readonly("bounds",
                             [](const grin::Scene& s) {
                               return vec3Array({s.bounds.lo, s.bounds.hi});
                             })
      .def_property_readonly("seed_origins",
                             [](const grin::Scene& s) {
                               std::vector<grin::Vec3> v;
                               for (const auto& x : s.seeds) v.push_back(x.origin);
                               return vec3Array(v);
                             })
      .def_property_readonly("seed_directions",
                             [](const grin::Scene& s) {
                               std::vector<grin::Vec3> v;
                               for (const auto& x : s.seeds) v.push_back(x.direction);
                               return vec3Array(v);
                             })
      .def_property_readonly("seed_wavelengths",
                             [](const grin::Scene& s) {
                               auto a = vector1<double>(static_cast<py::ssize_t>(s.seeds.size()));
                               for (std::size_t i = 0; i < s.seeds.size(); ++i)
                                 a.mutable_data()[i] = s.seeds[i].wavelength;
                               return a;
                             })
      .def_property_readonly("settings", [](const grin::Scene& s) { return settingsDict(s.settings); })
      .def(
          "index",
          [](const grin::Scene& s, const py::object& pts, double wavelength) {
            const Array a = points3(pts, "points");
            auto out = vector1<double>(a.shape(0));
            const double* p = a.data();
            double* o = out.mutable_data();
            const py::ssize_t n = a.shape(0);
            py::gil_scoped_release nogil;
            for (py::ssize_t i = 0; i < n; ++i)
              o[i] = s.medium->index({p[3 * i], p[3 * i + 1], p[3 * i + 2]}, wavelength);
            return out;
          },
          py::arg("points"), py::arg("wavelength") = 550.0,
          "n at each row of an (N, 3) array; NaN where the medium has no valid index.");

  py::class_<PyMedium, PyMediumPtr>(m, "Medium")
      .def_readonly("warning", &PyMedium::warning)
      .def_property_readonly("kind", [](const PyMedium& p) { return p.medium->kind(); })
      .def_property_readonly("memory_bytes", [](const PyMedium& p) { return p.medium->memoryBytes(); })
      .def_property_readonly("active_voxels",
                             [](const PyMedium& p) -> std::uint64_t {
                               auto* v = dynamic_cast<const grin::VdbMedium*>(p.medium.get());
                               return v ? v->activeVoxelCount() : 0;
                             })
      .def_property_readonly("reference",
                             [](const PyMedium& p) {
                               auto* v = dynamic_cast<const grin::VdbMedium*>(p.medium.get());
                               return v ? v->reference() : 0.0;
                             })
      .def_property_readonly("background",
                             [](const PyMedium& p) {
                               auto* v = dynamic_cast<const grin::VdbMedium*>(p.medium.get());
                               return v ? v->background() : NAN;
                             })
      .def(
          "index",
          [](const PyMedium& p, const py::object& pts, double wavelength) {
            const Array a = points3(pts, "points");
            auto out = vector1<double>(a.shape(0));
            for (py::ssize_t i = 0; i < a.shape(0); ++i)
              out.mutable_data()[i] =
                  p.medium->index({a.data()[3 * i], a.data()[3 * i + 1], a.data()[3 * i + 2]}, wavelength);
            return out;
          },
          py::arg("points"), py::arg("wavelength") = 550.0);
  m.def("medium_from_index", &mediumFromIndex, py::arg("n"), py::arg("origin"), py::arg("spacing"),
        py::arg("interpolation") = "tricubic", py::arg("background") = py::none(),
        py::arg("tolerance") = 1e-7, py::arg("reference") = py::none(),
        py::arg("edge") = "linear", py::arg("relative_tolerance") = grin::kRelativeTolerance,
        "A grid medium from n (nz, ny, nx) at origin + (i dx, j dy, k dz) (spacing: one number or "
        "(dx, dy, dz)); .warning says what "
        "pruning costs when it is large.");
  m.def("index_from_field", &indexFromField, py::arg("values"), py::arg("quantity") = "n",
        py::arg("K") = grin::kAirGladstoneDale, py::arg("pressure") = grin::kStandardPressure,
        py::arg("gas_constant") = grin::kAirGasConstant,
        "n from a block of the index, a density (Gladstone-Dale) or a temperature (ideal gas, then "
        "Gladstone-Dale), as lib/grin/media/gas.h computes it for every face.");
  m.def("air_gladstone_dale", &grin::airGladstoneDale, py::arg("wavelength"),
        "Gladstone-Dale constant of dry air (m^3/kg) at a vacuum wavelength in nm (Edlen 1966).");
  m.def("figure", &figurePy, py::arg("values"), py::arg("title"), py::arg("bar") = "grey", py::arg("lo") = 0.0,
        py::arg("hi") = 1.0, py::arg("units") = "", py::arg("scale") = 0,
        "A figure of an image (ny, nx; row 0 the bottom): title, picture, colour bar with its ends "
        "and units, as the grin program writes flow images; (h, w, 3) uint8, row 0 at the top.");
  m.def("flow_images", &flowImages, py::arg("scene"), py::arg("text"), py::arg("threads") = 0,
        py::arg("progress") = py::none(),
        "Flow images of the scene's \"schlieren\" section (lib/grin/flow/schlieren.h).");

  m.def("trace", &trace, py::arg("scene"), py::arg("origins"), py::arg("directions"),
        py::arg("wavelengths") = py::none(), py::arg("integrator") = py::none(),
        py::arg("step") = py::none(), py::arg("tolerance") = py::none(),
        py::arg("max_steps") = py::none(), py::arg("max_propagation") = py::none(),
        py::arg("threads") = 0, py::arg("progress") = py::none(), py::arg("record") = true,
        "Traces rays through the scene's medium and box; returns a dict of flat numpy arrays.");

  m.def("trace_gradient", &traceGradientPy, py::arg("scene"), py::arg("medium"), py::arg("given"),
        py::arg("origins"), py::arg("directions"), py::arg("d_end_point") = py::none(),
        py::arg("d_end_direction") = py::none(), py::arg("d_optical_path") = py::none(),
        py::arg("step") = py::none(), py::arg("max_steps") = py::none(),
        py::arg("max_propagation") = py::none(), py::arg("threads") = 0,
        py::arg("n") = py::none(), py::arg("misfit") = py::none(), py::arg("progress") = py::none(),
        "End states of the rays and d loss / d (values of the medium), the discrete adjoint of the "
        "trace (lib/grin/adjoint.h).");

  m.def("render", &render, py::arg("scene"), py::arg("photons") = 100000,
        py::arg("seed") = py::none(), py::arg("threads") = 0, py::arg("progress") = py::none(),
        py::arg("share") = py::none(),
        "Traces photons from the scene's sources; returns receivers (irradiance W/m^2, "
        "illuminance lux, one-sigma noise, (ny, nx) arrays with their grid), the energy budget "
        "per source and in total, and counts. The result depends on the seed only. share: the "
        "processes of a split run (rank, ranks, allgather, gather; the result whole on rank 0).");

  m.def(
      "read_vdb",
      [](const std::string& path, const std::string& gridName) {
        grin::DenseIndexBlock block;
        {
          py::gil_scoped_release nogil;
          const openvdb::FloatGrid::Ptr grid = grin::readVdbGrid(path, gridName);
          block = grin::denseActiveBlock(*grid, path + ": grid '" + gridName + "'");
        }
        const py::ssize_t nx = block.dims[0], ny = block.dims[1], nz = block.dims[2];
        py::dict d;
        if (block.reference != 0) {  // a deviation grid (vdb.h): n in double, the stored dn
          py::array_t<double> values({nz, ny, nx});
          py::array_t<float> dn({nz, ny, nx});
          for (std::size_t i = 0; i < block.values.size(); ++i) {
            values.mutable_data()[i] = block.reference + double(block.values[i]);
            dn.mutable_data()[i] = block.values[i];
          }
          d["values"] = values;
          d["dn"] = dn;
        } else {
          const auto f = static_cast<py::ssize_t>(sizeof(float));
          py::array_t<float> values({nz, ny, nx}, {ny * nx * f, nx * f, f});
          std::copy(block.values.begin(), block.values.end(), values.mutable_data());
          d["values"] = values;
        }
        d["reference"] = block.reference;
        d["origin"] = py::make_tuple(block.origin.x, block.origin.y, block.origin.z);
        const grin::Vec3& h = block.spacing;
        if (h.y == h.x && h.z == h.x) d["spacing"] = h.x;
        else d["spacing"] = py::make_tuple(h.x, h.y, h.z);
        d["background"] = block.background;
        d["active_voxels"] = block.activeVoxels;
        return d;
      },
      py::arg("path"), py::arg("grid") = "n",
      "Reads an index grid (a FloatGrid) from a .vdb file over its active box padded by two "
      "voxels: a dict with values (nz, ny, nx) float32 (float64 n, with the stored float32 "
      "deviation dn, for a grid that stores n - reference), reference, origin (world position of values[0, 0, "
      "0]), spacing (a number; (dx, dy, dz) for box voxels), background and active_voxels. Errors "
      "name the file and the grid.");

  py::dict reasons;
  for (int k = 0; k < grin::kTerminationCount; ++k)
    reasons[py::int_(k)] = std::string(grin::terminationName(static_cast<grin::Termination>(k)));
  m.attr("TERMINATION_NAMES") = reasons;
}
