// Checks before a run: options that must be finite, and the memory a run needs,
// estimated before it starts: a run that would not fit is refused with the field that asks for
// the memory and the estimate, not ended by bad_alloc.
#pragma once

#include <CLI/CLI.hpp>

#include <cerrno>
#include <cctype>
#include <climits>
#include <cmath>
#include <cstdlib>
#include <cstdio>
#include <string>
#include <vector>

#include "grin/error.h"
#include "grin/settings.h"

namespace grin::apps {

/// The command line's names of the trace settings it may replace (grin::applyOverrides says
/// them in its messages).
inline const OverrideNames kOptionNames{"--integrator", "--step", "--tolerance", "--max-steps", "--max-propagation"};

/// A number > 0 and finite (CLI11's PositiveNumber lets NaN and inf through).
inline const CLI::Validator kFinitePositive(
    [](std::string& s) -> std::string {
      // strtod, not stod: stod calls a number that underflows (4.9e-324) "not a number".
      char* end = nullptr;
      errno = 0;
      const double v = s.empty() ? 0.0 : std::strtod(s.c_str(), &end);
      if (s.empty() || end != s.c_str() + s.size() || std::isspace(static_cast<unsigned char>(s[0])))
        return "not a number: " + s;
      if (!std::isfinite(v) || !(v > 0)) return "must be a finite number > 0, got " + s;
      return {};
    },
    "NUMBER > 0");

/// A number >= 0 and finite. CLI11's NonNegativeNumber lets NaN through (a NaN tolerance compares
/// false and drops every voxel), and its range error prints the largest double in 309 digits.
inline const CLI::Validator kFiniteNonNegative(
    [](std::string& s) -> std::string {
      char* end = nullptr;
      const double v = s.empty() ? 0.0 : std::strtod(s.c_str(), &end);
      if (s.empty() || end != s.c_str() + s.size() || std::isspace(static_cast<unsigned char>(s[0])) ||
          !std::isfinite(v) || !(v >= 0))
        return "must be a finite number >= 0, got " + s;
      return {};
    },
    "NUMBER >= 0");

/// A whole number from 1 to INT64_MAX (CLI11's messages print it as a float or clamp it).
inline const CLI::Validator kPositiveWhole(
    [](std::string& s) -> std::string {
      errno = 0;
      char* end = nullptr;
      const long long v = std::strtoll(s.c_str(), &end, 10);
      if (s.empty() || *end != '\0') return "must be a whole number, got " + s;
      if (errno == ERANGE) return "must be at most 9223372036854775807, got " + s;
      if (v < 1) return "must be at least 1, got " + s;
      return {};
    },
    "WHOLE NUMBER >= 1");

/// A whole number from `lo` to `hi`, said in those words (CLI11's own ranges print the largest
/// double in 309 digits).
inline CLI::Validator wholeBetween(long long lo, long long hi) {
  return CLI::Validator(
      [lo, hi](std::string& s) -> std::string {
        errno = 0;
        char* end = nullptr;
        const long long v = std::strtoll(s.c_str(), &end, 10);
        if (s.empty() || *end != '\0') return "must be a whole number, got " + s;
        if (errno == ERANGE || v < lo || v > hi)
          return "must be a whole number from " + std::to_string(lo) + " to " + std::to_string(hi) + ", got " + s;
        return {};
      },
      std::to_string(lo) + " .. " + std::to_string(hi));
}

/// A random seed: a whole number from 0 to INT64_MAX.
inline const CLI::Validator kSeedValue(
    [](std::string& s) -> std::string {
      errno = 0;
      char* end = nullptr;
      const long long v = std::strtoll(s.c_str(), &end, 10);
      if (s.empty() || *end != '\0') return "must be a whole number, got " + s;
      if (errno == ERANGE || v < 0) return "must be between 0 and 9223372036854775807, got " + s;
      return {};
    },
    "0 .. 2^63-1");

/// Default of --max-memory, in GB.
constexpr double kDefaultMaxMemoryGB = 4.0;

inline void addMaxMemoryOption(CLI::App* c, double& gb) {
  c->add_option("--max-memory", gb, "refuse runs estimated to need more memory than this, in GB")
      ->check(kFinitePositive)
      ->capture_default_str();
}

/// One large allocation: the field (JSON pointer or option) that sizes it, bytes, what it is.
struct MemoryItem {
  std::string field;
  double bytes;
  std::string what;
};

inline std::string gigabytes(double bytes) {
  char s[32];
  std::snprintf(s, sizeof s, "%.3g GB", bytes / 1e9);
  return s;
}

/// Throws grin::Error naming `file`, the largest item's field and the total if the items need
/// more than `maxGB`.
inline void checkMemory(const std::string& file, const std::vector<MemoryItem>& items, double maxGB) {
  double total = 0;
  const MemoryItem* big = nullptr;
  for (const MemoryItem& m : items) {
    total += m.bytes;
    if (!big || m.bytes > big->bytes) big = &m;
  }
  if (!big || total <= maxGB * 1e9) return;
  char need[32];
  std::snprintf(need, sizeof need, "%.0f", total / 1e9 + 1);
  const bool option = big->field.rfind("--", 0) == 0;
  throw Error((option ? "" : file + ": ") + big->field + ": the run would need about " + gigabytes(total) +
              " of memory (" + big->what + ": " + gigabytes(big->bytes) + "), more than --max-memory " +
              gigabytes(maxGB * 1e9) + "; pass --max-memory " + need + " to allow it");
}

}  // namespace grin::apps
