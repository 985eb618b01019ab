/// @file seeds.h
/// @brief The rays `grin trace` traces: a scene file's "seeds" (docs/scene-format.md) as rays.
#pragma once

#include <cstdint>
#include <vector>

#include "grin/tracer.h"

namespace grin {

class Field;

/// Every ray of the "seeds" list in order: "rays" as given, a "fan" in a plane, a "grid" across
/// a direction, a "random_cone" whose draw j depends on (randomSeed, its index) only. At most
/// 2e7 rays in all.
std::vector<Seed> seedsFromJson(const Field& list, std::uint64_t randomSeed);

}  // namespace grin
