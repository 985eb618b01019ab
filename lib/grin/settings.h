/// @file settings.h
/// @brief The trace settings a caller may replace after a scene is read (the command line's
/// options, grin.trace's keywords, vtkGrinRayTracer's parameters), each value checked as the
/// scene file's own is, in one place for every caller.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "grin/tracer.h"

namespace grin {

/// The most steps per ray a scene or an override may ask for.
constexpr std::int64_t kMaxStepsLimit = INT64_C(1000000000000);

/// Every integrator, in the order their names are listed to users (integratorName gives each).
constexpr IntegratorType kIntegrators[] = {IntegratorType::Euler, IntegratorType::RK4, IntegratorType::Sharma,
                                           IntegratorType::Symplectic, IntegratorType::Adaptive};
/// Every integrator's name, joined by `separator`: "euler, rk4, sharma, symplectic, adaptive".
std::string integratorNames(const char* separator = ", ");
/// Sets `out` to the integrator named `name`, as parseIntegrator; returns why `name` names no
/// integrator (empty if it names one).
std::string integratorFault(const std::string& name, IntegratorType& out);

/// Replacements for a scene's trace settings; an empty value keeps the scene's.
struct TraceOverrides {
  std::optional<std::string> integrator;  ///< a name of integratorNames()
  std::optional<double> step;             ///< arc length (the first step if adaptive)
  std::optional<double> tolerance;        ///< adaptive: local error per unit arc length
  std::optional<std::int64_t> maxSteps;
  std::optional<double> maxPropagation;   ///< arc length (inf: no limit)
};

/// What the caller calls each setting, so that a message names what the user gave.
struct OverrideNames {
  std::string integrator = "integrator", step = "step", tolerance = "tolerance",
              maxSteps = "max_steps", maxPropagation = "max_propagation";
};

/// `settings` with `overrides` applied for a scene in `box`. Throws grin::Error "NAME: why" (NAME
/// from `names`) for an unknown integrator, a step that is not finite and > 0 or fails
/// stepFault (scene.h, defined in settings.cpp beside these checks), a tolerance that is not finite and > 0, max steps outside 1 to kMaxStepsLimit, or a
/// maximum propagation that is not > 0.
TraceSettings applyOverrides(TraceSettings settings, const Box& box, const TraceOverrides& overrides,
                             const OverrideNames& names = {});

class Field;
/// A scene's "integrator" (docs/scene-format.md) over the defaults in `s`, with the checks of
/// applyOverrides for the settings both take (a step that suits `box`, the integrator's name).
void traceSettingsFromJson(const Field& f, TraceSettings& s, const Box& box);

}  // namespace grin
