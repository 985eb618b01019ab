/// @file field.h
/// @brief The JSON reader of scene files and the value every type is parsed from.
///
/// A scene file is read once into a JSON document (readJsonDocument: duplicate keys and deep
/// nesting refused); each type then parses its own part from a Field, the value with the JSON
/// pointer that reached it, next to its class (e.g. Camera::fromJson in light/camera.cpp), so that
/// every message names the file, the pointer and the allowed keys:
///   fiber.json: /medium/n0: must be a number > 0, got -1.5
#pragma once

#include <nlohmann/json.hpp>

#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include "grin/vec3.h"

namespace grin {

/// Nesting deeper than this is refused on input (scenes need fewer than 10 levels).
constexpr std::size_t kMaxJsonDepth = 64;

/// Parses `text` like nlohmann's own parser, also refusing duplicate keys and nesting deeper
/// than kMaxJsonDepth. Throws grin::Error "label: /pointer: what" naming the fault.
nlohmann::json readJsonDocument(const std::string& text, const std::string& label);

/// A short text of a value for a message (at most 60 characters): a value is never dumped whole
/// (it may be huge or deeply nested).
std::string describe(const nlohmann::json& j);

/// A JSON value with the pointer that reached it, so that errors name the field, and the list of
/// files the scene reads (Scene::inputFiles), to which the parsers of meshes and grids add.
class Field {
 public:
  using json = nlohmann::json;
  Field(const json& j, std::string pointer, const std::string& file,
        std::vector<std::string>* inputs = nullptr)
      : mJ(j), mPtr(std::move(pointer)), mFile(file), mInputs(inputs) {}
  /// The same place holding another value (a copy of this one with fields taken out).
  Field with(const json& j) const { return Field(j, mPtr, mFile, mInputs); }

  [[noreturn]] void fail(const std::string& what) const;
  const json& value() const { return mJ; }
  const std::string& file() const { return mFile; }
  const std::string& pointer() const { return mPtr; }

  bool has(const std::string& key) const { return mJ.is_object() && mJ.contains(key); }
  Field at(const std::string& key) const;
  Field at(std::size_t i) const {
    return Field(mJ.at(i), mPtr + "/" + std::to_string(i), mFile, mInputs);
  }

  void requireObject() const;
  /// Rejects keys outside `allowed` (a typo should not silently become a default).
  void allowOnly(std::initializer_list<const char*> allowed) const;

  double number() const;
  double positive() const;
  double nonNegative() const;
  std::int64_t integer(std::int64_t lo, std::int64_t hi) const;
  std::string string() const;
  Vec3 vec3() const;
  /// A non-zero vector (not normalised: one whose length overflows or underflows a double comes
  /// back scaled to a largest component of 1).
  Vec3 direction() const;
  const json& array() const;

  double numberOr(const std::string& key, double dflt) const { return has(key) ? at(key).number() : dflt; }
  double positiveOr(const std::string& key, double dflt) const { return has(key) ? at(key).positive() : dflt; }
  Vec3 vec3Or(const std::string& key, const Vec3& dflt) const { return has(key) ? at(key).vec3() : dflt; }
  Vec3 directionOr(const std::string& key, const Vec3& dflt) const { return has(key) ? at(key).direction() : dflt; }

  /// This string field as a path: a relative one is read from the scene file's folder (as given
  /// for scene text, labelled "<string>"). The path is noted as an input of the scene.
  std::string inputPath() const;

 private:
  const json& mJ;
  std::string mPtr;
  const std::string& mFile;
  std::vector<std::string>* mInputs;
};

}  // namespace grin
