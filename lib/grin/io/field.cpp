#include "grin/io/field.h"

#include <cmath>
#include <filesystem>
#include <set>

#include "grin/error.h"

namespace grin {
namespace {

using json = nlohmann::json;

/// The first `n` bytes of s at most, never cutting a UTF-8 character in two (the scene text is
/// valid UTF-8, as the parser checks; a cut inside a character made the message's own dump throw).
std::string cut(const std::string& s, std::size_t n) {
  if (s.size() <= n) return s;
  while (n > 0 && (static_cast<unsigned char>(s[n]) & 0xC0) == 0x80) --n;
  return s.substr(0, n);
}

/// A value as JSON text for a message (invalid UTF-8 replaced, never an exception).
std::string dumpForMessage(const json& j) { return j.dump(-1, ' ', false, json::error_handler_t::replace); }

/// Appends a short text of `j` to `out`, stopping once `out` is longer than `limit`.
void brief(const json& j, std::string& out, std::size_t limit) {
  if (out.size() > limit) return;
  if (j.is_array() || j.is_object()) {
    out += j.is_array() ? '[' : '{';
    bool first = true;
    for (auto it = j.begin(); it != j.end() && out.size() <= limit; ++it, first = false) {
      if (!first) out += ',';
      if (j.is_object()) out += dumpForMessage(json(cut(it.key(), limit))) + ":";
      brief(*it, out, limit);
    }
    out += j.is_array() ? ']' : '}';
  } else if (j.is_string()) {
    out += dumpForMessage(json(cut(j.get_ref<const std::string&>(), limit)));
  } else {
    out += dumpForMessage(j);
  }
}

/// Builds the JSON document like nlohmann's own parser, and also refuses duplicate keys and
/// nesting deeper than kMaxJsonDepth, naming the JSON pointer of the fault.
class DocumentSax {
 public:
  explicit DocumentSax(json& root) : mDom(root, false) {}
  const std::string& error() const { return mError; }

  bool null() { return value(mDom.null()); }
  bool boolean(bool v) { return value(mDom.boolean(v)); }
  bool number_integer(json::number_integer_t v) { return value(mDom.number_integer(v)); }
  bool number_unsigned(json::number_unsigned_t v) { return value(mDom.number_unsigned(v)); }
  bool number_float(json::number_float_t v, const json::string_t& s) { return value(mDom.number_float(v, s)); }
  bool string(json::string_t& v) { return value(mDom.string(v)); }
  bool binary(json::binary_t& v) { return value(mDom.binary(v)); }
  bool start_object(std::size_t n) { return open(true) && mDom.start_object(n); }
  bool key(json::string_t& k) {
    Frame& f = mStack.back();
    f.key = k;
    if (!f.keys.insert(k).second) return fail("duplicate key \"" + cut(k, 60) + "\" (a key may appear once)");
    return mDom.key(k);
  }
  bool end_object() { mStack.pop_back(); return value(mDom.end_object()); }
  bool start_array(std::size_t n) { return open(false) && mDom.start_array(n); }
  bool end_array() { mStack.pop_back(); return value(mDom.end_array()); }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) {
    std::string what = e.what();
    const auto close = what.find("] ");
    if (what.rfind("[json.exception.", 0) == 0 && close != std::string::npos) what = what.substr(close + 2);
    if (e.id == 406) return fail(what + " (a number must fit in a double)");
    return fail("not valid JSON: " + what);
  }

 private:
  struct Frame {
    bool object;
    std::set<std::string> keys;
    std::string key;
    std::size_t index = 0;
  };
  std::string pointer() const {
    std::string p;
    for (const Frame& f : mStack) p += "/" + (f.object ? cut(f.key, 60) : std::to_string(f.index));
    return p.empty() ? "/" : p;
  }
  bool fail(const std::string& what) {
    if (mError.empty()) mError = pointer() + ": " + what;
    return false;
  }
  bool open(bool object) {
    if (mStack.size() >= kMaxJsonDepth)
      return fail("nested deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    mStack.push_back({object, {}, {}, 0});
    return true;
  }
  bool value(bool ok) {
    if (!mStack.empty() && !mStack.back().object) ++mStack.back().index;
    return ok;
  }

  nlohmann::detail::json_sax_dom_parser<json> mDom;
  std::vector<Frame> mStack;
  std::string mError;
};

}  // namespace

json readJsonDocument(const std::string& text, const std::string& label) {
  json j;
  DocumentSax sax(j);
  if (!json::sax_parse(text, &sax)) throw Error(label + ": " + sax.error());
  return j;
}

std::string describe(const json& j) {
  std::string s;
  brief(j, s, 60);
  if (s.size() > 60) s = cut(s, 57) + "...";
  return s;
}

void Field::fail(const std::string& what) const {
  throw Error(mFile + ": " + (mPtr.empty() ? "/" : mPtr) + ": " + what);
}

Field Field::at(const std::string& key) const {
  requireObject();
  if (!mJ.contains(key)) fail("missing required field \"" + key + "\"");
  return Field(mJ.at(key), mPtr + "/" + key, mFile, mInputs);
}

void Field::requireObject() const {
  if (!mJ.is_object()) fail("must be an object, got " + describe(mJ));
}

void Field::allowOnly(std::initializer_list<const char*> allowed) const {
  requireObject();
  std::set<std::string> ok(allowed.begin(), allowed.end());
  for (auto it = mJ.begin(); it != mJ.end(); ++it) {
    if (!ok.count(it.key())) {
      std::string list;
      for (const auto& k : ok) list += (list.empty() ? "" : ", ") + k;
      fail("unknown field \"" + it.key() + "\" (allowed here: " + list + ")");
    }
  }
}

double Field::number() const {
  if (!mJ.is_number()) fail("must be a number, got " + describe(mJ));
  const double v = mJ.get<double>();
  if (!std::isfinite(v)) fail("must be finite");
  return v;
}

double Field::positive() const {
  const double v = number();
  if (!(v > 0)) fail("must be a number > 0, got " + describe(mJ));
  return v;
}

double Field::nonNegative() const {
  const double v = number();
  if (!(v >= 0)) fail("must be a number >= 0, got " + describe(mJ));
  return v;
}

std::int64_t Field::integer(std::int64_t lo, std::int64_t hi) const {
  if (!mJ.is_number_integer() && !mJ.is_number_unsigned())
    fail("must be a whole number, got " + describe(mJ));
  if (mJ.is_number_unsigned() && mJ.get<std::uint64_t>() > std::uint64_t(INT64_MAX))
    fail("must be between " + std::to_string(lo) + " and " + std::to_string(hi) + ", got " +
         std::to_string(mJ.get<std::uint64_t>()));
  const std::int64_t v = mJ.get<std::int64_t>();
  if (v < lo || v > hi)
    fail("must be between " + std::to_string(lo) + " and " + std::to_string(hi) + ", got " +
         std::to_string(v));
  return v;
}

std::string Field::string() const {
  if (!mJ.is_string()) fail("must be a string, got " + describe(mJ));
  return mJ.get<std::string>();
}

Vec3 Field::vec3() const {
  if (!mJ.is_array() || mJ.size() != 3) fail("must be an array of 3 numbers, got " + describe(mJ));
  Vec3 v;
  for (int i = 0; i < 3; ++i) v[i] = at(std::size_t(i)).number();
  return v;
}

Vec3 Field::direction() const {
  const Vec3 v = vec3();
  const double top = std::fmax(std::fabs(v.x), std::fmax(std::fabs(v.y), std::fabs(v.z)));
  if (!(top > 0)) fail("must be a non-zero vector");
  const double length = norm(v);
  // A length that overflows or underflows a double (components near 1e200 or 1e-200): the
  // same direction scaled to a largest component of 1, which normalises.
  if (!std::isfinite(length) || !(length > 0)) return Vec3(v.x / top, v.y / top, v.z / top);
  return v;
}

const nlohmann::json& Field::array() const {
  if (!mJ.is_array()) fail("must be an array, got " + describe(mJ));
  return mJ;
}

std::string Field::inputPath() const {
  std::filesystem::path p = string();
  if (p.is_relative() && mFile != "<string>") p = std::filesystem::path(mFile).parent_path() / p;
  if (mInputs) mInputs->push_back(p.string());
  return p.string();
}

}  // namespace grin
