#include "grin/geometry/mesh.h"

#include <cctype>
#include <assimp/Importer.hpp>
#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <cctype>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include "grin/error.h"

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
// Assimp 5.2's PLY reader sizes its vertex array by the first "vertex" element and its face array
// by the first "face" or "tristrips" element, and writes the instances of any later element of
// the same kind into those arrays at their own positions, past the end when the later element is
// longer: a heap overflow inside Assimp (found by fuzz/fuzz_mesh.cpp; ASan's allocator saw the
// overwritten chunk headers only later, valgrind sees the writes; `grin trace` died with SIGSEGV
// on a 20-line PLY, tests/data/ply_two_face_elements.ply). So a PLY header may declare one
// element of each kind. The element lines are read as Assimp reads them: after spaces at a
// line's start, the words "element" and the name, each ended by a space or the line's end
// (any of \n, \r, \f and \0 ends a line here). `head` is the text before end_header.
void checkPlyElements(const std::string& head, const std::string& path) {
  int vertexLine = 0, faceLine = 0, line = 0;
  std::string faceName;
  std::size_t at = 0;
  auto isBreak = [](char c) { return c == '\n' || c == '\r' || c == '\f' || c == '\0'; };
  while (at < head.size()) {
    std::size_t end = at;
    while (end < head.size() && !isBreak(head[end])) ++end;
    ++line;
    // The words of this line.
    std::string words[2];
    std::size_t k = at;
    for (std::string& w : words) {
      while (k < end && (head[k] == ' ' || head[k] == '\t')) ++k;
      while (k < end && head[k] != ' ' && head[k] != '\t') w += head[k++];
    }
    if (words[0] == "element") {
      const std::string& name = words[1];
      if (name == "vertex") {
        if (vertexLine)
          throw Error(path + ": not a readable PLY file: its header declares a second vertex element (lines " +
                      std::to_string(vertexLine) + " and " + std::to_string(line) +
                      "); a mesh has one vertex element and one face element");
        vertexLine = line;
      } else if (name == "face" || name == "tristrips") {
        if (faceLine)
          throw Error(path + ": not a readable PLY file: its header declares a second face element (\"" + faceName +
                      "\" at line " + std::to_string(faceLine) + ", \"" + name + "\" at line " + std::to_string(line) +
                      "); a mesh has one vertex element and one face element");
        faceLine = line;
        faceName = name;
      }
    }
    // The next line (\r\n is one break).
    at = end + 1;
    if (end + 1 < head.size() && head[end] == '\r' && head[end + 1] == '\n') at = end + 2;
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
    // The reader takes "end_header" only as a whole word at the start of a line (not
    // "end_headerloat", a second hang the fuzzer found). grin takes it only as a whole line:
    // spaces or tabs may follow it, then \n or \r. Two more hangs from fuzzing had end_header
    // followed by a vertical tab (which std::isspace counts as a space:
    // tests/data/ply_end_header_vertical_tab.ply) and end_header as the last bytes of the file
    // after two properties of unknown types (tests/data/ply_end_header_at_end_of_file.ply).
    auto endHeader = [&head]() -> std::size_t {
      for (std::size_t at = head.find("end_header"); at != std::string::npos; at = head.find("end_header", at + 1)) {
        std::size_t line = at;
        while (line > 0 && (head[line - 1] == ' ' || head[line - 1] == '\t')) --line;
        const bool starts = line > 0 && (head[line - 1] == '\n' || head[line - 1] == '\r');
        std::size_t after = at + 10;
        while (after < head.size() && (head[after] == ' ' || head[after] == '\t')) ++after;
        const bool ends = after < head.size() && (head[after] == '\n' || head[after] == '\r');
        if (starts && ends) return at;
      }
      return std::string::npos;
    };
    // Assimp takes the magic word in any case and after empty lines ("plY" and "\nply": a fifth
    // hang from fuzzing skipped these checks, tests/data/ply_magic_mixed_case.ply); here after
    // any run of spaces, line ends and \0.
    std::size_t magic = 0;
    while (magic < head.size() && (std::isspace(static_cast<unsigned char>(head[magic])) || head[magic] == '\0')) ++magic;
    auto lower = [&head](std::size_t i) { return std::tolower(static_cast<unsigned char>(head[i])); };
    if (head.size() >= magic + 3 && lower(magic) == 'p' && lower(magic + 1) == 'l' && lower(magic + 2) == 'y') {
      const std::size_t end = endHeader();
      if (end == std::string::npos)
        throw Error(path + ": not a readable PLY file: its header has no end_header line (within its first 64 KiB)");
      checkPlyElements(head.substr(0, end), path);
    }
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
    const double th = M_PI * i / rings;
    for (int j = 0; j < segments; ++j) {
      const double ph = 2 * M_PI * j / segments;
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
      const double ph = 2 * M_PI * j / segments;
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

}  // namespace grin
