#include "grin/settings.h"

#include <cmath>
#include <sstream>

#include "grin/error.h"
#include "grin/io/field.h"
#include "grin/scene.h"

namespace grin {

std::string stepFault(double step, const Box& box) {
  const double diag = norm(box.extent());
  if (step >= 1e-12 * diag && step <= diag) return {};
  std::ostringstream m;
  m << "a step of " << step << " is " << (step > diag ? "longer than the diagonal " : "below 1e-12 of the diagonal ")
    << diag << " of /bounds (allowed: " << 1e-12 * diag << " to " << diag << ")";
  return m.str();
}

namespace {

std::string number(double v) {
  std::ostringstream m;
  m << v;
  return m.str();
}

}  // namespace

TraceSettings applyOverrides(TraceSettings s, const Box& box, const TraceOverrides& o,
                             const OverrideNames& names) {
  if (o.integrator) {
    const std::string fault = integratorFault(*o.integrator, s.integrator);
    if (!fault.empty()) throw Error(names.integrator + ": " + fault);
  }
  if (o.step) {
    if (!(*o.step > 0) || !std::isfinite(*o.step))
      throw Error(names.step + ": must be a finite number > 0, got " + number(*o.step));
    const std::string fault = stepFault(*o.step, box);
    if (!fault.empty()) throw Error(names.step + ": " + fault);
    s.step = *o.step;
  }
  if (o.tolerance) {
    if (!(*o.tolerance > 0) || !std::isfinite(*o.tolerance))
      throw Error(names.tolerance + ": must be a finite number > 0, got " + number(*o.tolerance));
    s.tolerance = *o.tolerance;
  }
  if (o.maxSteps) {
    if (*o.maxSteps < 1 || *o.maxSteps > kMaxStepsLimit)
      throw Error(names.maxSteps + ": must be between 1 and " + std::to_string(kMaxStepsLimit) + ", got " +
                  std::to_string(*o.maxSteps));
    s.maxSteps = *o.maxSteps;
  }
  if (o.maxPropagation) {
    if (!(*o.maxPropagation > 0))
      throw Error(names.maxPropagation + ": must be a number > 0, got " + number(*o.maxPropagation));
    s.maxPropagation = *o.maxPropagation;
  }
  return s;
}

void traceSettingsFromJson(const Field& f, TraceSettings& s, const Box& box) {
  f.allowOnly({"type", "step", "tolerance", "min_step", "max_step", "max_steps",
               "max_propagation", "boundary_tolerance"});
  if (f.has("type")) {
    const std::string fault = integratorFault(f.at("type").string(), s.integrator);
    if (!fault.empty()) f.at("type").fail(fault);
  }
  if (f.has("step")) {
    s.step = f.at("step").positive();
    const std::string fault = stepFault(s.step, box);
    if (!fault.empty()) f.at("step").fail(fault);
  }
  if (f.has("tolerance")) s.tolerance = f.at("tolerance").positive();
  if (f.has("min_step")) s.minStep = f.at("min_step").positive();
  if (f.has("max_step")) s.maxStep = f.at("max_step").positive();
  if (f.has("max_steps")) s.maxSteps = f.at("max_steps").integer(1, kMaxStepsLimit);
  if (f.has("max_propagation")) s.maxPropagation = f.at("max_propagation").positive();
  if (f.has("boundary_tolerance")) s.boundaryTolerance = f.at("boundary_tolerance").positive();
  if (s.minStep > s.maxStep) f.fail("min_step is larger than max_step");
}


}  // namespace grin
