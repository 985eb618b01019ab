// The scene format: valid scenes build what they say; malformed ones are rejected by name.
#include <catch2/catch.hpp>

#include <cmath>
#include <string>

#include "grin/error.h"
#include "grin/scene.h"
#include "grin/settings.h"

using namespace grin;

namespace {
const std::string kBox = R"("bounds": {"min": [-1, -1, 0], "max": [1, 1, 10]})";
const std::string kMedium = R"("medium": {"type": "parabolic", "n0": 1.5, "g": 0.5})";
const std::string kSeeds = R"("seeds": [{"type": "fan", "origin": [0, 0, 0], "direction": [0, 0, 1], "half_angle_deg": 10, "count": 5}])";

std::string scene(const std::string& a, const std::string& b, const std::string& c,
                  const std::string& extra = "") {
  return "{" + a + "," + b + "," + c + extra + "}";
}

std::string errorOf(const std::string& text) {
  try {
    parseScene(text, "s.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "(accepted)";
}
}  // namespace

TEST_CASE("a valid scene builds its medium, box and seeds", "[scene]") {
  const Scene s = parseScene(scene(kBox, kMedium, kSeeds, R"(, "integrator": {"type": "adaptive", "tolerance": 1e-9, "max_steps": 50})"));
  CHECK(s.medium->kind() == "parabolic");
  CHECK(s.seeds.size() == 5);
  CHECK(s.settings.integrator == IntegratorType::Adaptive);
  CHECK(s.settings.tolerance == 1e-9);
  CHECK(s.settings.maxSteps == 50);
  // The fan spans +-10 degrees about +z.
  CHECK(std::acos(normalize(s.seeds.front().direction).z) * 180 / kPi == Approx(10));
  CHECK(normalize(s.seeds[2].direction).z == Approx(1));
}

TEST_CASE("grid and random seeds", "[scene]") {
  const std::string grid = R"("seeds": [{"type": "grid", "center": [0, 0, 1], "direction": [0, 0, 1], "u": [1, 0, 0], "width": 1, "height": 0.5, "nx": 4, "ny": 3}])";
  const Scene g = parseScene(scene(kBox, kMedium, grid));
  REQUIRE(g.seeds.size() == 12);
  CHECK(g.seeds.front().origin.x == Approx(-0.5));
  CHECK(g.seeds.back().origin.y == Approx(0.25));
  const std::string cone = R"("seeds": [{"type": "random_cone", "origin": [0, 0, 1], "direction": [0, 0, 1], "half_angle_deg": 5, "count": 100}])";
  const Scene a = parseScene(scene(kBox, kMedium, cone), "c", 7);
  const Scene b = parseScene(scene(kBox, kMedium, cone), "c", 7);
  const Scene c = parseScene(scene(kBox, kMedium, cone), "c", 8);
  CHECK(a.seeds[42].direction.x == b.seeds[42].direction.x);
  CHECK(a.seeds[42].direction.x != c.seeds[42].direction.x);
  for (const Seed& sd : a.seeds) CHECK(normalize(sd.direction).z >= std::cos(5 * kPi / 180) - 1e-12);
}

TEST_CASE("malformed scenes are rejected with the file, the field and the fault", "[scene][errors]") {
  struct Bad { std::string text, message; };
  const Bad cases[] = {
      {"{ not json", "s.json: /: not valid JSON"},
      {"[1, 2]", "s.json: /: must be an object"},
      {scene(kMedium, kSeeds, R"("x": 1)"), "s.json: /: unknown field \"x\""},
      {"{" + kMedium + "," + kSeeds + "}", "s.json: /: missing required field \"bounds\""},
      {scene(R"("bounds": {"min": [0, 0], "max": [1, 1, 1]})", kMedium, kSeeds), "s.json: /bounds/min: must be an array of 3 numbers"},
      {scene(R"("bounds": {"min": [0, 0, 0], "max": [1, -1, 1]})", kMedium, kSeeds), "s.json: /bounds/max: must exceed /bounds/min"},
      {scene(kBox, R"("medium": {"type": "parabolic", "n0": -1.5, "g": 0.5})", kSeeds), "s.json: /medium/n0: must be a number > 0, got -1.5"},
      {scene(kBox, R"("medium": {"type": "parabolic", "n0": "1.5", "g": 0.5})", kSeeds), "s.json: /medium/n0: must be a number, got \"1.5\""},
      {scene(kBox, R"("medium": {"type": "parabolic", "n0": 1.5})", kSeeds), "s.json: /medium: missing required field \"g\""},
      {scene(kBox, R"("medium": {"type": "parabolic", "n0": 1.5, "g": 0.5, "axis": [0, 0, 0]})", kSeeds), "s.json: /medium/axis: must be a non-zero vector"},
      {scene(kBox, R"("medium": {"type": "glass"})", kSeeds), "s.json: /medium/type: unknown medium type \"glass\""},
      {scene(kBox, R"("medium": {"type": "homogeneous", "n": 0})", kSeeds), "s.json: /medium/n: must be a number > 0"},
      {scene(kBox, R"("medium": {"type": "luneburg", "radius": 1, "centre": [0, 0, 0]})", kSeeds), "s.json: /medium: unknown field \"centre\""},
      {scene(kBox, R"("medium": {"type": "exponential", "ns": 1.0003, "scale_height": -8})", kSeeds), "s.json: /medium/scale_height: must be a number > 0"},
      {scene(kBox, kMedium, R"("seeds": [])"), "s.json: /seeds: must produce at least one ray"},
      {scene(kBox, kMedium, R"("seeds": [{"type": "fan", "origin": [0, 0, 0], "direction": [0, 0, 1], "half_angle_deg": 10, "count": 0}])"), "s.json: /seeds/0/count: must be between 1 and"},
      {scene(kBox, kMedium, R"("seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 0]}]}])"), "s.json: /seeds/0/rays/0/direction: must be a non-zero vector"},
      {scene(kBox, kMedium, R"("seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1], "wavelength": -5}]}])"), "s.json: /seeds/0/rays/0/wavelength: must be a number > 0"},
      {scene(kBox, kMedium, R"("seeds": [{"type": "laser"}])"), "s.json: /seeds/0/type: unknown seed type \"laser\""},
      {scene(kBox, kMedium, kSeeds, R"(, "integrator": {"type": "rk45"})"), "s.json: /integrator/type: unknown integrator \"rk45\""},
      {scene(kBox, kMedium, kSeeds, R"(, "integrator": {"step": 0})"), "s.json: /integrator/step: must be a number > 0"},
      {scene(kBox, kMedium, kSeeds, R"(, "integrator": {"max_steps": 2.5})"), "s.json: /integrator/max_steps: must be a whole number"},
  };
  for (const Bad& b : cases) {
    const std::string got = errorOf(b.text);
    INFO("scene: " << b.text << "\nmessage: " << got);
    CHECK(got.find(b.message) == 0);
  }
}

TEST_CASE("a missing scene file is named", "[scene][errors]") {
  try {
    loadScene("/nonexistent/scene.json");
    FAIL("accepted a missing file");
  } catch (const Error& e) {
    CHECK(std::string(e.what()) == "/nonexistent/scene.json: cannot open the scene file: no such file");
  }
}

TEST_CASE("the shipped scenes load", "[scene]") {
  for (const char* name : {"fiber.json", "luneburg.json", "mirage.json", "glass_sphere.json", "stepped_fiber.json"}) {
    INFO(name);
    const Scene s = loadScene(std::string(GRIN_DATA_DIR) + "/scenes/" + name);
    CHECK(!s.seeds.empty());
  }
}

TEST_CASE("overrides of the trace settings are checked as the scene file's values are", "[scene][errors]") {
  const Box box{{-1, -1, 0}, {1, 1, 10}};
  const OverrideNames cli{"--integrator", "--step", "--tolerance", "--max-steps", "--max-propagation"};
  auto faultOf = [&](const TraceOverrides& o) {
    try {
      applyOverrides(TraceSettings{}, box, o, cli);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(accepted)");
  };
  // The same fault as the file's, after the caller's name for the setting instead of the pointer.
  const std::string file = errorOf(scene(kBox, kMedium, kSeeds, R"(, "integrator": {"type": "rk45"})"));
  const std::string prefix = "s.json: /integrator/type: ";
  REQUIRE(file.rfind(prefix, 0) == 0);
  CHECK(faultOf({std::string("rk45")}) == "--integrator: " + file.substr(prefix.size()));
  const std::string fileStep = errorOf(scene(kBox, kMedium, kSeeds, R"(, "integrator": {"step": 1e-300})"));
  REQUIRE(fileStep.rfind("s.json: /integrator/step: a step of 1e-300", 0) == 0);
  TraceOverrides tiny;
  tiny.step = 1e-300;
  CHECK(faultOf(tiny) == "--step: " + fileStep.substr(std::string("s.json: /integrator/step: ").size()));

  // The list of names is every integrator, each name parsing back to it.
  std::string names = integratorNames();
  for (IntegratorType t : kIntegrators) {
    IntegratorType back = IntegratorType::Euler;
    CHECK(integratorFault(integratorName(t), back).empty());
    CHECK(back == t);
    CHECK(names.find(integratorName(t)) != std::string::npos);
  }
  CHECK(names == "euler, rk4, sharma, symplectic, adaptive");

  TraceOverrides o;
  o.step = std::nan("");
  CHECK(faultOf(o) == "--step: must be a finite number > 0, got nan");
  o = {};
  o.tolerance = INFINITY;
  CHECK(faultOf(o) == "--tolerance: must be a finite number > 0, got inf");
  o = {};
  o.maxSteps = 0;
  CHECK(faultOf(o) == "--max-steps: must be between 1 and 1000000000000, got 0");
  o.maxSteps = kMaxStepsLimit + 1;
  CHECK(faultOf(o) == "--max-steps: must be between 1 and 1000000000000, got 1000000000001");
  CHECK_THAT(errorOf(scene(kBox, kMedium, kSeeds, R"(, "integrator": {"max_steps": 1000000000001})")),
             Catch::StartsWith("s.json: /integrator/max_steps: must be between 1 and 1000000000000"));
  o = {};
  o.maxPropagation = std::nan("");
  CHECK(faultOf(o) == "--max-propagation: must be a number > 0, got nan");

  // Given values replace the scene's, the others stay.
  TraceSettings base;
  base.minStep = 1e-9;
  const TraceSettings s = applyOverrides(base, box, {std::string("adaptive"), 0.25, 1e-7, kMaxStepsLimit, INFINITY});
  CHECK(s.integrator == IntegratorType::Adaptive);
  CHECK(s.step == 0.25);
  CHECK(s.tolerance == 1e-7);
  CHECK(s.maxSteps == kMaxStepsLimit);
  CHECK(s.maxPropagation == INFINITY);
  CHECK(s.minStep == 1e-9);
  CHECK(applyOverrides(base, box, {}).step == base.step);
}
