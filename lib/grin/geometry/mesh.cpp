#include "grin/geometry/mesh.h"

#include <cctype>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <unordered_map>
#include <tuple>
#include <stdexcept>
#include <string>
#include <vector>

#include "grin/error.h"
#include "grin/io/field.h"

namespace {
/// A failed internal check of Assimp's (below), carried through its code to loadMesh.
struct AssimpCheckFailed : std::runtime_error {
  using std::runtime_error::runtime_error;
};
}  // namespace

// Debian's Assimp 5.2 is built with its internal checks (ai_assert) on, and a failed one aborts
// the process: a malformed PLY that fails a check in the triangulation ended grin with SIGABRT
// (found by fuzz/fuzz_mesh.cpp). libassimp calls this function through its procedure linkage
// table (objdump -d on Debian's libassimp.so.5: all 1347 call sites are aiAssertViolation@plt),
// so the definition here, in grin's core, takes the library's place in every program and module
// that links the core: a failed check becomes an exception. Importer::ReadFile catches it and
// reports it as its error string (Debian's build catches std::exception there; loadMesh catches
// it too for a build that does not), so the error names the file and the check
// (tests/test_geometry.cpp, "mesh errors name the file and the fault").
namespace Assimp {
void aiAssertViolation(const char* expression, const char* file, int line);
void aiAssertViolation(const char* expression, const char* file, int line) {
  const std::string where = file ? std::filesystem::path(file).filename().string() : std::string("?");
  throw AssimpCheckFailed("Assimp's internal check failed: " + std::string(expression ? expression : "?") +
                          " at " + where + ":" + std::to_string(line));
}
}  // namespace Assimp

namespace grin {

namespace {
/// A line of a PLY header as Assimp 5.2's reader returns it: [begin, end) of the text, ended by
/// head[end] (when end < size).
struct PlyLine {
  std::size_t begin, end;
};

// Assimp 5.2 reads a PLY header line by line (IOStreamBuffer::getNextLine): a line ends at \n,
// \r, \f or \0, and a line that would begin with one of those first skips everything up to the
// next \n. So after "x\r\r" the text up to the next \n is never seen: an end_header there is lost
// and the reader never returns (a hang from fuzzing, tests/data/ply_end_header_after_cr.ply).
// grin's checks read the header through the same lines.
std::vector<PlyLine> plyLines(const std::string& head) {
  auto isEnd = [](char c) { return c == '\n' || c == '\r' || c == '\f' || c == '\0'; };
  std::vector<PlyLine> lines;
  std::size_t pos = 0;
  const std::size_t n = head.size();
  while (pos < n) {
    if (isEnd(head[pos])) {
      while (pos < n && head[pos] != '\n') ++pos;
      if (++pos >= n) break;
    }
    const std::size_t begin = pos;
    while (pos < n && !isEnd(head[pos])) ++pos;
    lines.push_back({begin, pos});
    ++pos;
  }
  return lines;
}

/// The first `count` words of a line (separated by spaces and tabs).
std::vector<std::string> plyWords(const std::string& head, const PlyLine& l, int count) {
  std::vector<std::string> words;
  std::size_t k = l.begin;
  while (static_cast<int>(words.size()) < count) {
    while (k < l.end && (head[k] == ' ' || head[k] == '\t')) ++k;
    if (k == l.end) break;
    std::string w;
    while (k < l.end && head[k] != ' ' && head[k] != '\t') w += head[k++];
    words.push_back(w);
  }
  return words;
}

// The checks of a PLY's header before Assimp reads it (Assimp 5.2's reader, found by fuzzing):
// - it must have an end_header line (without one the reader never returns): the line begins
//   with the word, spaces or tabs may follow, and \n or \r ends it (not "end_headerloat", not a
//   vertical tab after it, not the end of the file: each of those hung Assimp);
// - it may declare one vertex element and one face element ("face" or "tristrips"): Assimp makes
//   its vertex and face arrays for the first such element and writes every later one into them
//   at that element's own positions, past the end when it is longer (a heap overflow inside
//   Assimp, the heap corruption of the fuzz runs; `grin trace` died with SIGSEGV on a 20-line
//   PLY, tests/data/ply_two_face_elements.ply). Element lines are counted after leading spaces
//   too, so that no reading of them by Assimp is missed;
// - an element's count must fit in the file (each element takes at least one byte): Assimp
//   allocates the declared count first (4e9 vertices in a small file: bad_alloc).
void checkPlyHeader(const std::string& head, const std::vector<PlyLine>& lines, const std::string& path,
                    std::uintmax_t fileBytes) {
  std::size_t last = 0;  // the end_header line
  for (std::size_t i = 1; i < lines.size() && !last; ++i) {
    const PlyLine& l = lines[i];
    if (l.end - l.begin < 10 || head.compare(l.begin, 10, "end_header") != 0) continue;
    std::size_t k = l.begin + 10;
    while (k < l.end && (head[k] == ' ' || head[k] == '\t')) ++k;
    if (k == l.end && l.end < head.size() && (head[l.end] == '\n' || head[l.end] == '\r')) last = i;
  }
  if (!last)
    throw Error(path + ": not a readable PLY file: its header has no end_header line (within its first 64 KiB)");
  int vertexLine = 0, faceLine = 0;
  std::string faceName;
  for (std::size_t i = 1; i < last; ++i) {
    const PlyLine& l = lines[i];
    const int number = static_cast<int>(i) + 1;  // the line as Assimp counts it
    const std::vector<std::string> words = plyWords(head, l, 3);
    if (words.size() < 2 || words[0] != "element") continue;
    const std::string& name = words[1];
    if (words.size() == 3) {
      errno = 0;
      char* end = nullptr;
      const unsigned long long count = std::strtoull(words[2].c_str(), &end, 10);
      if (*end == '\0' && (errno == ERANGE || count > fileBytes))
        throw Error(path + ": not a readable PLY file: its header declares " + words[2] + " elements \"" + name +
                    "\" (line " + std::to_string(number) + "), more than its " + std::to_string(fileBytes) +
                    " bytes can hold");
    }
    if (name == "vertex") {
      if (vertexLine)
        throw Error(path + ": not a readable PLY file: its header declares a second vertex element (lines " +
                    std::to_string(vertexLine) + " and " + std::to_string(number) +
                    "); a mesh has one vertex element and one face element");
      vertexLine = number;
    } else if (name == "face" || name == "tristrips") {
      if (faceLine)
        throw Error(path + ": not a readable PLY file: its header declares a second face element (\"" + faceName +
                    "\" at line " + std::to_string(faceLine) + ", \"" + name + "\" at line " + std::to_string(number) +
                    "); a mesh has one vertex element and one face element");
      faceLine = number;
      faceName = name;
    }
  }
}
}  // namespace

Box TriangleMesh::bounds() const {
  Box b{{INFINITY, INFINITY, INFINITY}, {-INFINITY, -INFINITY, -INFINITY}};
  for (const Vec3& v : vertices)
    for (int i = 0; i < 3; ++i) {
      b.lo[i] = std::fmin(b.lo[i], v[i]);
      b.hi[i] = std::fmax(b.hi[i], v[i]);
    }
  return b;
}

Vec3 TriangleMesh::normal(std::size_t i) const {
  const auto& t = triangles[i];
  return normalize(cross(vertices[t[1]] - vertices[t[0]], vertices[t[2]] - vertices[t[0]]));
}

void TriangleMesh::transform(double scale, const Vec3& translate) {
  for (Vec3& v : vertices) v = v * scale + translate;
}

void TriangleMesh::setSmoothNormals(double creaseDegrees) {
  const double cosCrease = std::cos(creaseDegrees * kPi / 180);
  // Points by position (exact coordinates): an STL repeats each vertex in every triangle.
  std::map<std::tuple<double, double, double>, std::uint32_t> pointOf;
  std::vector<std::uint32_t> point(vertices.size());
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Vec3& v = vertices[i];
    point[i] = pointOf.emplace(std::make_tuple(v.x, v.y, v.z), static_cast<std::uint32_t>(pointOf.size())).first->second;
  }
  std::vector<std::vector<std::pair<std::uint32_t, int>>> around(pointOf.size());  // (triangle, corner)
  std::vector<Vec3> faceNormal(triangles.size());
  // Max's weights (N. Max, "Weights for computing vertex normals from facet normals", J. Graphics
  // Tools 4, 1999): each triangle adds e1 x e2 / (|e1|^2 |e2|^2), its two edges from the point.
  // Exact at a point whose ring of neighbours lies on a sphere through it (a lens cap's interior
  // vertices); the angle- or area-weighted means miss the tilt of the normal by a part in the
  // number of segments next to an axis, which moves a lens's paraxial focus by as much.
  std::vector<std::array<Vec3, 3>> term(triangles.size());
  for (std::size_t t = 0; t < triangles.size(); ++t) {
    faceNormal[t] = normal(t);
    for (int c = 0; c < 3; ++c) {
      around[point[triangles[t][c]]].push_back({static_cast<std::uint32_t>(t), c});
      const Vec3 e1 = vertices[triangles[t][(c + 1) % 3]] - vertices[triangles[t][c]];
      const Vec3 e2 = vertices[triangles[t][(c + 2) % 3]] - vertices[triangles[t][c]];
      term[t][c] = cross(e1, e2) / (norm2(e1) * norm2(e2));
    }
  }
  cornerNormals.assign(triangles.size(), {});
  for (std::size_t t = 0; t < triangles.size(); ++t)
    for (int c = 0; c < 3; ++c) {
      Vec3 sum;
      for (const auto& [u, cu] : around[point[triangles[t][c]]])
        if (dot(faceNormal[u], faceNormal[t]) >= cosCrease) sum += term[u][cu];
      const double l = norm(sum);
      cornerNormals[t][c] = l > 0 ? sum / l : faceNormal[t];
    }
}

Vec3 TriangleMesh::shadingNormal(std::size_t i, const Vec3& p) const {
  if (cornerNormals.empty()) return normal(i);
  const auto& t = triangles[i];
  const Vec3 &a = vertices[t[0]], &b = vertices[t[1]], &c = vertices[t[2]];
  const Vec3 n = cross(b - a, c - a);
  const double n2 = norm2(n);
  // Barycentric weights from the areas of the sub-triangles (p projected onto the plane).
  const double wb = dot(cross(p - a, c - a), n) / n2, wc = dot(cross(b - a, p - a), n) / n2;
  const Vec3 s = cornerNormals[i][0] * (1 - wb - wc) + cornerNormals[i][1] * wb + cornerNormals[i][2] * wc;
  const double l = norm(s);
  return l > 0 ? s / l : normal(i);
}

void validateMesh(const TriangleMesh& m, const std::string& label) {
  if (m.triangles.empty()) throw Error(label + ": the mesh has no triangles");
  for (std::size_t i = 0; i < m.vertices.size(); ++i)
    if (!isFinite(m.vertices[i]))
      throw Error(label + ": vertex " + std::to_string(i) + " has a coordinate that is not finite");
  const double diag = m.bounds().diagonal();
  std::size_t degenerate = 0, first = 0;
  for (std::size_t i = 0; i < m.triangles.size(); ++i) {
    const auto& t = m.triangles[i];
    for (int k = 0; k < 3; ++k)
      if (t[k] >= m.vertices.size())
        throw Error(label + ": triangle " + std::to_string(i) + " refers to a missing vertex");
    const double area2 = norm(cross(m.vertices[t[1]] - m.vertices[t[0]], m.vertices[t[2]] - m.vertices[t[0]]));
    if (!(area2 > 1e-14 * diag * diag)) {
      if (degenerate++ == 0) first = i;
    }
  }
  if (degenerate)
    throw Error(label + ": " + std::to_string(degenerate) +
                " degenerate (zero-area) triangles, the first is triangle " + std::to_string(first) +
                "; repair the mesh (e.g. remove them) and try again");
}

TriangleMesh loadMesh(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (fs::is_directory(path, ec)) throw Error(path + ": is a folder, not a mesh file");
  if (!fs::exists(path, ec)) throw Error(path + ": no such mesh file");
  if (!fs::is_regular_file(path, ec)) throw Error(path + ": not a regular file (a mesh must be a file of known length)");
  {
    // Assimp 5.2's PLY reader never returns on a header without its end_header line (it goes on
    // reading past the end of the file: found by fuzz/fuzz_mesh.cpp, a 330-byte PLY that held
    // grin forever), so a PLY's header is checked first.
    std::ifstream in(path, std::ios::binary);
    std::string head(64 * 1024, '\0');
    in.read(head.data(), static_cast<std::streamsize>(head.size()));
    head.resize(static_cast<std::size_t>(in.gcount()));
    // Assimp checks the magic word on the first line it reads, in any case ("plY" skipped these
    // checks once, and the reader hung: tests/data/ply_magic_mixed_case.ply).
    const std::vector<PlyLine> lines = plyLines(head);
    auto lower = [&head](std::size_t i) { return std::tolower(static_cast<unsigned char>(head[i])); };
    if (!lines.empty() && lines[0].end - lines[0].begin >= 3 && lower(lines[0].begin) == 'p' &&
        lower(lines[0].begin + 1) == 'l' && lower(lines[0].begin + 2) == 'y')
      checkPlyHeader(head, lines, path, fs::file_size(path, ec));
  }
  Assimp::Importer importer;
  const aiScene* scene = nullptr;
  try {
    // ValidateDataStructure runs before the other steps: Assimp's readers do not check face
    // indices, and a PLY face naming vertex 10 of 6 crashed the triangulation (found by fuzzing).
    scene = importer.ReadFile(path, aiProcess_ValidateDataStructure | aiProcess_Triangulate | aiProcess_JoinIdenticalVertices);
  } catch (const AssimpCheckFailed& e) {
    throw Error(path + ": cannot read the mesh: " + e.what());
  }
  if (!scene || !scene->mRootNode)
    throw Error(path + ": cannot read the mesh: " + importer.GetErrorString());
  TriangleMesh mesh;
  mesh.source = path;
  for (unsigned k = 0; k < scene->mNumMeshes; ++k) {
    const aiMesh* am = scene->mMeshes[k];
    const auto base = static_cast<std::uint32_t>(mesh.vertices.size());
    for (unsigned v = 0; v < am->mNumVertices; ++v)
      mesh.vertices.push_back({am->mVertices[v].x, am->mVertices[v].y, am->mVertices[v].z});
    for (unsigned f = 0; f < am->mNumFaces; ++f) {
      const aiFace& face = am->mFaces[f];
      if (face.mNumIndices != 3) continue;  // points and lines carry no surface
      mesh.triangles.push_back({base + face.mIndices[0], base + face.mIndices[1], base + face.mIndices[2]});
    }
  }
  validateMesh(mesh, path);
  return mesh;
}

TriangleMesh makeSphereMesh(const Vec3& c, double R, int rings, int segments) {
  TriangleMesh m;
  m.source = "generated sphere";
  m.vertices.push_back(c + Vec3(0, 0, R));
  for (int i = 1; i < rings; ++i) {
    const double th = kPi * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * kPi * j / segments;
      m.vertices.push_back(c + Vec3(std::sin(th) * std::cos(ph), std::sin(th) * std::sin(ph), std::cos(th)) * R);
    }
  }
  m.vertices.push_back(c + Vec3(0, 0, -R));
  const auto south = static_cast<std::uint32_t>(m.vertices.size() - 1);
  auto at = [segments](int ring, int j) { return static_cast<std::uint32_t>(1 + (ring - 1) * segments + (j % segments)); };
  for (int j = 0; j < segments; ++j) m.triangles.push_back({0, at(1, j), at(1, j + 1)});
  for (int i = 1; i < rings - 1; ++i)
    for (int j = 0; j < segments; ++j) {
      m.triangles.push_back({at(i, j), at(i + 1, j), at(i + 1, j + 1)});
      m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i, j + 1)});
    }
  for (int j = 0; j < segments; ++j) m.triangles.push_back({at(rings - 1, j), south, at(rings - 1, j + 1)});
  return m;
}

TriangleMesh makeCylinderMesh(const Vec3& c, const Vec3& axisIn, double R, double L, int segments) {
  const Vec3 a = normalize(axisIn);
  const Vec3 u = normalize(cross(a, std::fabs(a.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0)));
  const Vec3 v = cross(a, u);
  TriangleMesh m;
  m.source = "generated cylinder";
  for (double s : {-0.5, 0.5})
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * kPi * j / segments;
      m.vertices.push_back(c + a * (s * L) + (u * std::cos(ph) + v * std::sin(ph)) * R);
    }
  const auto bottom = static_cast<std::uint32_t>(m.vertices.size());
  m.vertices.push_back(c - a * (0.5 * L));
  m.vertices.push_back(c + a * (0.5 * L));
  const auto n = static_cast<std::uint32_t>(segments);
  for (std::uint32_t j = 0; j < n; ++j) {
    const std::uint32_t k = (j + 1) % n;
    m.triangles.push_back({j, k, n + k});
    m.triangles.push_back({j, n + k, n + j});
    m.triangles.push_back({bottom, k, j});
    m.triangles.push_back({bottom + 1, n + j, n + k});
  }
  return m;
}

TriangleMesh makeLensMesh(const Shape& lens, int rings, int segments) {
  const Vec3 a = lens.axis;
  const Vec3 u = normalize(cross(a, std::fabs(a.x) < 0.9 ? Vec3(1, 0, 0) : Vec3(0, 1, 0)));
  const Vec3 v = cross(a, u);
  TriangleMesh m;
  m.source = "generated lens";
  // Cap f: its vertex, then ring by ring (rho = radius i / rings) `segments` points.
  auto at = [&](int f, int ring, int j) {
    const int base = f * (1 + rings * segments);
    return static_cast<std::uint32_t>(ring == 0 ? base : base + 1 + (ring - 1) * segments + (j % segments));
  };
  for (int f = 0; f < 2; ++f) {
    m.vertices.push_back(lens.center + a * lens.lensZ(f, 0));
    for (int i = 1; i <= rings; ++i) {
      const double rho = lens.radius * i / rings;
      for (int j = 0; j < segments; ++j) {
        const double ph = 2 * kPi * j / segments;
        m.vertices.push_back(lens.center + a * lens.lensZ(f, rho) + (u * std::cos(ph) + v * std::sin(ph)) * rho);
      }
    }
  }
  // Counter-clockwise seen along +a for the front cap's fan (its outward normal is about -a),
  // reversed for the back cap.
  auto tri = [&](int f, std::uint32_t p, std::uint32_t q, std::uint32_t r) {
    if (f == 0) m.triangles.push_back({p, r, q});
    else m.triangles.push_back({p, q, r});
  };
  for (int f = 0; f < 2; ++f) {
    for (int j = 0; j < segments; ++j) tri(f, at(f, 0, 0), at(f, 1, j), at(f, 1, j + 1));
    for (int i = 1; i < rings; ++i)
      for (int j = 0; j < segments; ++j) {
        tri(f, at(f, i, j), at(f, i + 1, j), at(f, i + 1, j + 1));
        tri(f, at(f, i, j), at(f, i + 1, j + 1), at(f, i, j + 1));
      }
  }
  for (int j = 0; j < segments; ++j) {
    const std::uint32_t p0 = at(0, rings, j), p1 = at(0, rings, j + 1), q0 = at(1, rings, j), q1 = at(1, rings, j + 1);
    m.triangles.push_back({p0, p1, q1});
    m.triangles.push_back({p0, q1, q0});
  }
  return m;
}

void writeSTL(const TriangleMesh& m, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw Error(path + ": cannot write");
  out.precision(17);
  out << "solid grin\n";
  for (std::size_t i = 0; i < m.triangles.size(); ++i) {
    const Vec3 n = m.normal(i);
    out << " facet normal " << n.x << ' ' << n.y << ' ' << n.z << "\n  outer loop\n";
    for (int k = 0; k < 3; ++k) {
      const Vec3& p = m.vertices[m.triangles[i][k]];
      out << "   vertex " << p.x << ' ' << p.y << ' ' << p.z << "\n";
    }
    out << "  endloop\n endfacet\n";
  }
  out << "endsolid grin\n";
  if (!out) throw Error(path + ": write error");
}

// ---- Scene files (docs/scene-format.md, "objects") ----

namespace {
/// A generated sphere of at most this many rings x segments (2 triangles each).
constexpr double kMaxGeneratedQuads = 4e6;
}  // namespace

TriangleMesh TriangleMesh::fromJson(const Field& f) {
  f.allowOnly({"file", "generate", "center", "axis", "radius", "length", "rings", "segments", "scale",
               "translate", "smooth", "crease_angle", "vertex", "diameter", "thickness", "r1", "r2", "k1", "k2",
               "a1", "a2"});
  TriangleMesh mesh;
  if (f.has("file") && f.has("generate")) f.at("generate").fail("a mesh is read from \"file\" or generated, not both");
  // Each field belongs to one way of making the mesh: one that does not would be ignored.
  auto only = [&](const char* what, std::initializer_list<const char*> fields) {
    for (const char* k : fields)
      if (f.has(k)) f.at(k).fail(std::string("does not belong to ") + what);
  };
  const std::initializer_list<const char*> lensFields = {"vertex", "diameter", "thickness", "r1", "r2", "k1", "k2", "a1", "a2"};
  if (f.has("file")) only("a mesh read from a file", {"center", "axis", "radius", "length", "rings", "segments"});
  if (f.has("file")) only("a mesh read from a file", lensFields);
  if (f.has("generate") && f.at("generate").value() == "sphere") only("a generated sphere", {"axis", "length"});
  if (f.has("generate") && f.at("generate").value() == "sphere") only("a generated sphere", lensFields);
  if (f.has("generate") && f.at("generate").value() == "cylinder") only("a generated cylinder", {"rings"});
  if (f.has("generate") && f.at("generate").value() == "cylinder") only("a generated cylinder", lensFields);
  if (f.has("generate") && f.at("generate").value() == "lens") only("a generated lens", {"radius", "length"});
  if (f.has("crease_angle") && !f.has("smooth")) f.at("crease_angle").fail("belongs to a smooth mesh (\"smooth\": true)");
  if (f.has("file")) {
    const std::string p = f.at("file").inputPath();
    try {
      mesh = loadMesh(p);
    } catch (const Error& e) {
      f.at("file").fail(e.what());
    }
  } else if (f.has("generate")) {
    const std::string g = f.at("generate").string();
    const int segments = f.has("segments") ? static_cast<int>(f.at("segments").integer(3, 100000)) : 64;
    if (g == "sphere") {
      const int rings = f.has("rings") ? static_cast<int>(f.at("rings").integer(2, 100000)) : 32;
      if (double(rings) * segments > kMaxGeneratedQuads)
        f.at(f.has("segments") ? "segments" : "rings")
            .fail(std::to_string(rings) + " rings x " + std::to_string(segments) +
                  " segments: more than " + std::to_string(std::int64_t(kMaxGeneratedQuads)) +
                  " quads (a mesh of that many triangles belongs in a file)");
      mesh = makeSphereMesh(f.vec3Or("center", {}), f.at("radius").positive(), rings, segments);
    } else if (g == "cylinder") {
      mesh = makeCylinderMesh(f.vec3Or("center", {}), f.directionOr("axis", {0, 0, 1}),
                              f.at("radius").positive(), f.at("length").positive(), segments);
    } else if (g == "lens") {
      const int rings = f.has("rings") ? static_cast<int>(f.at("rings").integer(1, 100000)) : 32;
      if (2.0 * rings * segments > kMaxGeneratedQuads)
        f.at(f.has("segments") ? "segments" : "rings")
            .fail(std::to_string(rings) + " rings x " + std::to_string(segments) + " segments on two caps: more than " +
                  std::to_string(std::int64_t(kMaxGeneratedQuads)) + " quads");
      mesh = makeLensMesh(Shape::lensFromJson(f), rings, segments);
    } else {
      f.at("generate").fail("unknown generator \"" + g + "\" (known: sphere, cylinder, lens)");
    }
  } else {
    f.fail("needs \"file\" or \"generate\"");
  }
  if (f.has("scale") || f.has("translate"))
    mesh.transform(f.has("scale") ? f.at("scale").positive() : 1.0, f.vec3Or("translate", {}));
  // Checked as placed: a scale or a generator can make coordinates infinite or triangles vanish.
  try {
    validateMesh(mesh, f.has("file") ? f.at("file").string() : "the generated mesh");
  } catch (const Error& e) {
    (f.has("scale") ? f.at("scale") : f.has("generate") ? f.at("generate") : f.at("file"))
        .fail(std::string(e.what()) + (f.has("scale") || f.has("translate") ? " (after scale and translate)" : ""));
  }
  if (f.has("smooth")) {
    if (!f.at("smooth").value().is_boolean()) f.at("smooth").fail("must be true or false");
    if (f.at("smooth").value().get<bool>()) {
      double crease = 30;
      if (f.has("crease_angle")) {
        crease = f.at("crease_angle").number();
        if (!(crease >= 0 && crease <= 180)) f.at("crease_angle").fail("must be in [0, 180] degrees");
      }
      mesh.setSmoothNormals(crease);
    }
  }
  return mesh;
}

std::string TriangleMesh::closureFault() const {
  const TriangleMesh& m = *this;
  std::map<std::array<double, 3>, std::uint32_t> byPosition;
  std::vector<std::uint32_t> id(m.vertices.size());
  for (std::size_t i = 0; i < m.vertices.size(); ++i)
    id[i] = byPosition.emplace(std::array<double, 3>{m.vertices[i].x, m.vertices[i].y, m.vertices[i].z},
                               static_cast<std::uint32_t>(byPosition.size()))
                .first->second;
  // Directed edge -> uses; a closed, consistently wound surface has each directed edge once and
  // its reverse once.
  std::unordered_map<std::uint64_t, int> directed;
  auto key = [](std::uint32_t a, std::uint32_t b) { return (std::uint64_t(a) << 32) | b; };
  directed.reserve(3 * m.triangles.size());
  for (const auto& t : m.triangles)
    for (int k = 0; k < 3; ++k) ++directed[key(id[t[k]], id[t[(k + 1) % 3]])];
  std::size_t open = 0, flipped = 0;
  std::pair<std::uint32_t, std::uint32_t> firstOpen{}, firstFlipped{};
  for (const auto& t : m.triangles)  // in triangle order: the first fault is reproducible
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = id[t[k]], b = id[t[(k + 1) % 3]];
      const int uses = directed[key(a, b)];
      const auto back = directed.find(key(b, a));
      if (uses > 1) {
        if (flipped++ == 0) firstFlipped = {a, b};
      } else if (back == directed.end()) {
        if (open++ == 0) firstOpen = {a, b};
      }
    }
  std::vector<Vec3> at(byPosition.size());
  for (const auto& [p, i] : byPosition) at[i] = Vec3(p[0], p[1], p[2]);
  auto edgeText = [&](std::pair<std::uint32_t, std::uint32_t> e) {
    std::ostringstream s;
    s << "(" << at[e.first].x << ", " << at[e.first].y << ", " << at[e.first].z << ") to (" << at[e.second].x
      << ", " << at[e.second].y << ", " << at[e.second].z << ")";
    return s.str();
  };
  if (open)
    return "the mesh is not closed: " + std::to_string(open) + " edges belong to one triangle only, the first " +
           edgeText(firstOpen) + " (\"inside\" and \"outside\" media need a closed surface)";
  if (flipped)
    return "the mesh is not consistently wound: " + std::to_string(flipped) +
           " edges are run the same way by two triangles, the first " + edgeText(firstFlipped);
  double volume = 0;
  const Vec3 o = m.bounds().lo;
  for (const auto& t : m.triangles)
    volume += dot(m.vertices[t[0]] - o, cross(m.vertices[t[1]] - o, m.vertices[t[2]] - o)) / 6;
  const double size = norm(m.bounds().extent());
  if (!(std::fabs(volume) > 1e-12 * size * size * size))
    return "the mesh encloses no volume (signed volume " + std::to_string(volume) +
           ": a closed surface folded flat): \"inside\" and \"outside\" media need a solid";
  if (!(volume > 0))
    return "the mesh is wound inward (its triangles' normals point in: signed volume " + std::to_string(volume) +
           "); reverse the order of every triangle's vertices";
  return {};
}

}  // namespace grin
