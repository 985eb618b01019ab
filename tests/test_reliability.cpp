// Hostile input (docs/bad-inputs.md): cases that could crash, hang, run out of memory or give
// wrong physics with exit 0; each must be a grin::Error naming the file and field.
#include <catch2/catch.hpp>

#include <openvdb/openvdb.h>
#include <openvdb/io/Stream.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <malloc.h>
#include <signal.h>
#include <sys/wait.h>
#include <sys/stat.h>
#include <unistd.h>

#include "grin/error.h"
#include "grin/file.h"
#include "grin/media/vdb.h"
#include "grin/scene.h"

using namespace grin;
namespace fs = std::filesystem;

namespace {

const std::string kSeeds =
    R"("seeds": [{"type": "rays", "rays": [{"origin": [0, 0, -9], "direction": [0, 0, 1]}]}])";

std::string errorOf(const std::string& text) {
  try {
    parseScene(text, "s.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "(accepted)";
}

std::string ballScene(const std::string& geometry, const std::string& extra = "") {
  return R"({"bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]},
    "media": {"glass": {"type": "homogeneous", "n": 1.5}},
    "medium": {"type": "linear_n2", "n0": 1.0, "a": [0, 0.01, 0]},
    "objects": [{"name": "ball", "shape": {"type": "sphere", "radius": 5}, "inside": "glass"})" +
         extra + "]," + geometry + kSeeds + "}";
}

struct TempDir {
  fs::path path;
  TempDir() {
    path = fs::temp_directory_path() / ("grin_reliability_" + std::to_string(::getpid()));
    fs::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path, ec);
  }
  std::string file(const std::string& name) const { return (path / name).string(); }
};

template <class F>
double secondsOf(F&& f) {
  const auto t0 = std::chrono::steady_clock::now();
  f();
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

TEST_CASE("deep nesting is refused on input, not dumped into a message", "[scene][errors][reliability]") {
  const std::string deep = std::string(100000, '[') + std::string(100000, ']');
  CHECK_THAT(errorOf(deep), Catch::StartsWith("s.json: /0/0/0/") && Catch::Contains("nested deeper than 64"));
  CHECK_THAT(errorOf(R"({"description": )" + deep + "}"),
             Catch::StartsWith("s.json: /description/0/0") && Catch::Contains("nested deeper"));
  // Just within the limit the value is parsed, and the message about it is short.
  const std::string ok = std::string(60, '[') + std::string(60, ']');
  const std::string msg = errorOf(R"({"name": )" + ok + "}");
  CHECK_THAT(msg, Catch::StartsWith("s.json: /name: must be a string, got [[[["));
  CHECK(msg.size() < 120);
  // A huge value is described in a few characters.
  std::string big = "[0";
  for (int i = 0; i < 1000000; ++i) big += ",0";
  CHECK(errorOf(R"({"name": )" + big + "]}").size() < 120);
}

TEST_CASE("a message that shortens a value never cuts a UTF-8 character in two", "[scene][errors][reliability]") {
  // (fuzzing): a 2-byte character across the 60-byte cut of a string, a key and the described
  // value made the message's own JSON dump throw ("incomplete UTF-8 string", no file or field).
  for (int pad = 55; pad <= 62; ++pad) {
    const std::string text = std::string(static_cast<std::size_t>(pad), 'a') + "\u00e9\u00e9bc";
    const std::string whole = "\"" + text + "\"";
    INFO(pad);
    CHECK_THAT(errorOf(whole), Catch::StartsWith("s.json: /: must be an object, got \"aaa"));
    CHECK_THAT(errorOf(R"({"name": [)" + whole + "]}"), Catch::StartsWith("s.json: /name: must be a string"));
    CHECK_THAT(errorOf("{" + whole + ": 1}"), Catch::StartsWith("s.json: /: unknown field \"aaa"));
    CHECK_THAT(errorOf(R"({"bounds": {"min": [0, 0, 0], )" + whole + ": 1, " + whole + ": 2}}"),
               Catch::StartsWith("s.json: /bounds/aaa") && Catch::Contains("duplicate key"));
  }
}

TEST_CASE("JSON faults name the field: overflow, duplicate keys, huge integers", "[scene][errors][reliability]") {
  CHECK_THAT(errorOf(R"({"bounds": {"min": [1e400, 0, 0]}})"),
             Catch::StartsWith("s.json: /bounds/min/0: number overflow parsing '1e400'"));
  CHECK_THAT(errorOf(R"({"bounds": {"min": [0, 0, 0], "min": [1, 1, 1]}})"),
             Catch::StartsWith("s.json: /bounds/min: duplicate key \"min\""));
  CHECK_THAT(errorOf(R"({"seed": 1, "seed": 2})"), Catch::StartsWith("s.json: /seed: duplicate key"));
  CHECK_THAT(errorOf(ballScene("") .replace(1, 0, R"("seed": 18446744073709551615, )")),
             Catch::StartsWith("s.json: /seed: must be between 0 and") &&
                 Catch::Contains("got 18446744073709551615"));
  CHECK_THAT(errorOf("{\"a\": 1} x"), Catch::StartsWith("s.json: /: not valid JSON"));
}

TEST_CASE("a geometry cell that overflows the cell index or the mask is refused", "[scene][geometry][errors][reliability]") {
  // The default cell and a fine one build the mask around the ball.
  REQUIRE_NOTHROW(parseScene(ballScene(""), "s.json"));
  const Scene fine = parseScene(ballScene(R"("geometry": {"cell": 0.05},)"), "s.json");
  CHECK(fine.geometry->maskCells() > 0);
  // 1e-12 overflowed floor(p / cell) -> int: a mask of 0 cells, rays through the ball (exit 0).
  CHECK_THAT(errorOf(ballScene(R"("geometry": {"cell": 1e-12},)")),
             Catch::StartsWith("s.json: /geometry/cell: a cell of 1e-12 is too small") &&
                 Catch::Contains("overflow"));
  // 1e-4 ran for ever; now refused at once.
  double s = secondsOf([&] {
    CHECK_THAT(errorOf(ballScene(R"("geometry": {"cell": 1e-4},)")),
               Catch::StartsWith("s.json: /geometry/cell: a cell of 0.0001 makes the surface mask examine") &&
                   Catch::Contains("\"ball\""));
  });
  CHECK(s < 5);
  // Mesh triangles count too.
  s = secondsOf([&] {
    // The ball alone examines (10 / 0.018)^3 = 1.7e8 cells; the mesh's large triangles pass 2e8.
    CHECK_THAT(errorOf(ballScene(R"("geometry": {"cell": 0.018},)",
                                 R"(, {"name": "m", "mesh": {"generate": "sphere", "radius": 7, "rings": 4, "segments": 4}})")),
               Catch::Contains("/geometry/cell") && Catch::Contains("\"m\""));
  });
  CHECK(s < 5);
}

TEST_CASE("scene files that are folders, endless or huge are refused", "[scene][errors][reliability]") {
  TempDir dir;
  auto errorOfLoad = [](const std::string& path) -> std::string {
    try {
      loadScene(path);
    } catch (const Error& e) {
      return e.what();
    }
    return "(accepted)";
  };
  CHECK_THAT(errorOfLoad(dir.path.string()), Catch::Contains("is a folder, not a scene file"));
  CHECK_THAT(errorOfLoad("/dev/zero"), Catch::StartsWith("/dev/zero: larger than 64 MB"));
}

TEST_CASE("a dispersion law that drives the index to zero or below is refused", "[scene][errors][reliability]") {
  auto scene = [](const std::string& dispersion) {
    return R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
      "media": {"glass": {"type": "homogeneous", "n": 1.5, "dispersion": )" + dispersion + R"(}},
      "medium": "glass", )" + kSeeds + "}";
  };
  // Cauchy: Delta(lambda) - Delta(587.6 nm) = B (1/lambda^2 - 1/0.5876^2), lambda in um.
  // B = 0.004 is a crown glass: accepted.
  CHECK(errorOf(scene(R"({"law": "cauchy", "B": 0.004})")) == "(accepted)");
  // B = -5: n(380 nm) = 1.5 - 5 (6.925 - 2.896) < 0 everywhere.
  CHECK_THAT(errorOf(scene(R"({"law": "cauchy", "B": -5})")),
             Catch::StartsWith("s.json: /media/glass/dispersion: the law makes the index") &&
                 Catch::Contains("at 380 nm") && Catch::Contains("must stay positive"));
  // B = 2: n(700 nm) = 1.5 + 2 (2.041 - 2.896) < 0, the red end only (n(620 nm) = 0.91).
  CHECK_THAT(errorOf(scene(R"({"law": "cauchy", "B": 2})")), Catch::Contains("at 700 nm"));
  // The ambient medium given inline is checked too, with a graded base.
  CHECK_THAT(errorOf(R"({"bounds": {"min": [-1, -1, -1], "max": [1, 1, 1]},
      "medium": {"type": "linear_n2", "n0": 1.0, "a": [0, 0.01, 0], "dispersion": {"law": "cauchy", "B": -1}}, )" +
                     kSeeds + "}"),
             Catch::StartsWith("s.json: /medium/dispersion: the law makes the index"));
}

TEST_CASE("a truncated .vdb is a clean error at every length", "[vdb][errors][reliability]") {
  openvdb::initialize();
  TempDir dir;
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  for (int i = 0; i < 2000; ++i) g->tree().setValue(openvdb::Coord(i % 40, i % 7, i % 13), 1.2f + 1e-4f * i);
  writeVdbGrid(g, dir.file("good.vdb"));
  std::ifstream in(dir.file("good.vdb"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  REQUIRE(readVdbGridFromBytes(bytes.data(), bytes.size(), "good.vdb", "n")->activeVoxelCount() ==
          g->activeVoxelCount());
  int errors = 0, cuts = 0;
  for (std::size_t n = 0; n < bytes.size(); n += 1 + n / 50, ++cuts) {
    const std::string cut = bytes.substr(0, n);
    try {
      readVdbGridFromBytes(cut.data(), cut.size(), "cut.vdb", "n");
    } catch (const Error& e) {
      ++errors;
      CHECK_THAT(e.what(), Catch::StartsWith("cut.vdb: not a readable .vdb file"));
    }
  }
  CHECK(errors == cuts);
  // Through the file reader: an 8-byte file and a folder.
  std::ofstream(dir.file("eight.vdb"), std::ios::binary) << bytes.substr(0, 8);
  CHECK_THROWS_WITH(readVdbGrid(dir.file("eight.vdb"), "n"),
                    Catch::Contains("eight.vdb: not a readable .vdb file") && Catch::Contains("truncated"));
  CHECK_THROWS_WITH(readVdbGrid(dir.path.string(), "n"), Catch::Contains("is a folder"));
}

namespace {
/// Bytes in use by this process's heap (glibc's allocator: arenas and mmapped blocks).
std::size_t heapInUse() {
  const struct mallinfo2 m = mallinfo2();
  return m.uordblks + m.hblkhd;
}
/// Resident set size in bytes (/proc/self/statm).
std::size_t residentBytes() {
  std::ifstream in("/proc/self/statm");
  std::size_t pages = 0, resident = 0;
  in >> pages >> resident;
  return resident * std::size_t(::sysconf(_SC_PAGESIZE));
}
}  // namespace

TEST_CASE("reading corrupt .vdb files does not grow the process", "[vdb][errors][reliability]") {
  // OpenVDB 10's root node leaks a child whose topology read throws (about 130 kB with what
  // lies under it); grin checks the topology before the library reads it (vdb_guard.cpp).
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  // Four root children (4096 voxels apart), each with a few leaves.
  for (int c = 0; c < 4; ++c)
    for (int i = 0; i < 30; ++i) g->tree().setValue(openvdb::Coord(4096 * c + 9 * i, i, 2 * i), 1.2f + 1e-3f * i);
  std::ostringstream os;
  openvdb::io::Stream(os).write(openvdb::GridCPtrVec{g});
  const std::string bytes = os.str();
  const std::uint64_t before = vdbTopologyChecks();
  REQUIRE(readVdbGridFromBytes(bytes.data(), bytes.size(), "good.vdb", "n")->activeVoxelCount() == 120);
  CHECK(vdbTopologyChecks() == before + 1);  // the check ran, and passed a valid file
  // Every cut of the file from the start of its tree on is a corrupt file that throws.
  auto sweep = [&] {
    int errors = 0;
    for (std::size_t n = bytes.size() / 4; n < bytes.size(); n += 1 + bytes.size() / 160) {
      const std::string cut = bytes.substr(0, n);
      try {
        readVdbGridFromBytes(cut.data(), cut.size(), "cut.vdb", "n");
      } catch (const Error&) {
        ++errors;
      }
    }
    return errors;
  };
  sweep();  // the allocator's own first-use growth
  const std::size_t heap0 = heapInUse(), rss0 = residentBytes();
  int errors = 0;
  for (int round = 0; round < 3; ++round) errors += sweep();
  const double heapGrowth = double(heapInUse()) - double(heap0);
  const double rssGrowth = double(residentBytes()) - double(rss0);
  INFO("corrupt files read: " << errors << ", heap growth " << heapGrowth << " B, RSS growth " << rssGrowth << " B");
  REQUIRE(errors > 300);  // 3 rounds of about 120 cuts
#if defined(__SANITIZE_ADDRESS__)
  // AddressSanitizer's allocator is not malloc's (mallinfo reads nothing) and it holds freed
  // blocks in quarantine, so the process grows without a leak; under it LeakSanitizer checks
  // the leaks at exit instead.
  (void)heapGrowth;
  (void)rssGrowth;
#else
  // A leak of a root child per file would be tens of MB; the bound is a few pages per file.
  CHECK(heapGrowth < 64.0 * 1024);
  CHECK(rssGrowth < 4.0 * 1024 * 1024);
#endif

  // What the library would take without a throw and leak: two root children at one origin.
  const openvdb::Coord a(0, 0, 0);
  auto two = openvdb::FloatGrid::create(1.0f);
  two->setName("n");
  two->tree().setValue(a, 2.0f);
  two->tree().setValue(openvdb::Coord(4096, 0, 0), 2.0f);
  std::ostringstream os2;
  openvdb::io::Stream(os2).write(openvdb::GridCPtrVec{two});
  std::string dup = os2.str();
  const std::int32_t far[3] = {4096, 0, 0};
  const std::string farBytes(reinterpret_cast<const char*>(far), 12);
  const auto at = dup.rfind(farBytes);  // the root child's origin (the metadata's bbox comes first)
  REQUIRE(at != std::string::npos);
  dup.replace(at, 12, std::string(12, '\0'));
  CHECK_THROWS_WITH(readVdbGridFromBytes(dup.data(), dup.size(), "dup.vdb", "n"),
                    Catch::Contains("dup.vdb: not a readable .vdb file") &&
                        Catch::Contains("two root children at (0, 0, 0)"));
}

TEST_CASE("a zip block longer than its buffer is refused before it is read", "[vdb][errors][reliability]") {
  // As the blosc case below, zip-compressed: the leaf's one value, 4 bytes, is the file's last
  // block, stored raw (zip of 4 bytes is longer): the int64 size -4, then the float. OpenVDB 10
  // reads a raw block of any declared size into the buffer before it compares the sizes.
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  g->tree().setValue(openvdb::Coord(3, 3, 3), 1.5f);
  std::ostringstream os(std::ios::binary);
  {
    openvdb::io::Stream out(os);
    out.setCompression(openvdb::io::COMPRESS_ZIP | openvdb::io::COMPRESS_ACTIVE_MASK);
    out.write(openvdb::GridCPtrVec{g});
  }
  const std::string bytes = os.str();
  auto int64 = [](std::int64_t v) { return std::string(reinterpret_cast<const char*>(&v), 8); };
  const float value = 1.5f;
  const std::string valueBytes(reinterpret_cast<const char*>(&value), 4);
  REQUIRE(bytes.size() > 12);
  const std::size_t at = bytes.size() - 12;
  REQUIRE(bytes.substr(at, 8) == int64(-4));
  REQUIRE(bytes.substr(bytes.size() - 4) == valueBytes);
  const std::uint64_t before = vdbGuardCalls();
  CHECK(readVdbGridFromBytes(bytes.data(), bytes.size(), "zip.vdb", "n")->tree().getValue(openvdb::Coord(3, 3, 3)) == 1.5f);
  CHECK(vdbGuardCalls() > before);  // grin's checked reader ran in OpenVDB's place
  const std::string hostile = bytes.substr(0, at) + int64(-24) + valueBytes + std::string(20, '\x7f');
  CHECK_THROWS_WITH(readVdbGridFromBytes(hostile.data(), hostile.size(), "hostile.vdb", "n"),
                    Catch::StartsWith("hostile.vdb: not a readable .vdb file") &&
                        Catch::Contains("a zip block declares 24 raw bytes where the grid expects 4"));
  // A compressed size far beyond zlib's bound for the buffer.
  const std::string huge = bytes.substr(0, at) + int64(std::int64_t(1) << 40) + valueBytes;
  CHECK_THROWS_WITH(readVdbGridFromBytes(huge.data(), huge.size(), "huge.vdb", "n"),
                    Catch::Contains("compressed bytes where the grid expects 4"));
}

TEST_CASE("a blosc block longer than its buffer is refused before it is read", "[vdb][errors][reliability]") {
  // One active voxel in a leaf of background voxels: with active-mask compression the leaf stores
  // only that value, 4 bytes, as the file's last block: the int64 size 20, then blosc's 16-byte
  // header and the float (blosc copies a block this small).
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  g->tree().setValue(openvdb::Coord(3, 3, 3), 1.5f);
  std::ostringstream os(std::ios::binary);
  {
    openvdb::io::Stream out(os);
    out.setCompression(openvdb::io::COMPRESS_BLOSC | openvdb::io::COMPRESS_ACTIVE_MASK);
    out.write(openvdb::GridCPtrVec{g});
  }
  const std::string bytes = os.str();
  const std::uint64_t before = vdbGuardCalls();
  REQUIRE(readVdbGridFromBytes(bytes.data(), bytes.size(), "good.vdb", "n")->activeVoxelCount() == 1);
  CHECK(vdbGuardCalls() > before);  // grin's checked reader ran in OpenVDB's place

  auto int64 = [](std::int64_t v) { return std::string(reinterpret_cast<const char*>(&v), 8); };
  const float value = 1.5f;
  const std::string valueBytes(reinterpret_cast<const char*>(&value), 4);
  REQUIRE(bytes.size() > 28);
  const std::size_t at = bytes.size() - 28;
  REQUIRE(bytes.substr(at, 8) == int64(20));
  REQUIRE(bytes.substr(bytes.size() - 4) == valueBytes);
  // The same block stored raw (size -4, then the float) is the format's other form: it reads.
  const std::string raw = bytes.substr(0, at) + int64(-4) + valueBytes;
  const auto rawGrid = readVdbGridFromBytes(raw.data(), raw.size(), "raw.vdb", "n");
  CHECK(rawGrid->tree().getValue(openvdb::Coord(3, 3, 3)) == 1.5f);
  // A raw block that says 24 bytes: OpenVDB 10 copies them into the 4-byte buffer, then
  // compares the sizes. The guard compares first.
  const std::string hostile = bytes.substr(0, at) + int64(-24) + valueBytes + std::string(20, '\x7f');
  CHECK_THROWS_WITH(readVdbGridFromBytes(hostile.data(), hostile.size(), "hostile.vdb", "n"),
                    Catch::StartsWith("hostile.vdb: not a readable .vdb file") &&
                        Catch::Contains("declares 24 raw bytes where the grid expects 4"));
  // A compressed size far beyond the buffer is refused before anything is allocated.
  const std::string huge = bytes.substr(0, at) + int64(std::int64_t(1) << 60) + bytes.substr(at + 8);
  CHECK_THROWS_WITH(readVdbGridFromBytes(huge.data(), huge.size(), "huge.vdb", "n"),
                    Catch::Contains("compressed bytes where the grid expects 4"));
  // A blosc header that declares more than the buffer holds.
  std::string lying = bytes;
  lying[at + 8 + 4] = 8;  // the header's uncompressed size: 8 bytes, not 4
  CHECK_THROWS_WITH(readVdbGridFromBytes(lying.data(), lying.size(), "lying.vdb", "n"),
                    Catch::Contains("uncompressed bytes where the grid expects 4") ||
                        Catch::Contains("corrupt header"));
}

TEST_CASE("a .vdb length field longer than the file is refused before it is allocated", "[vdb][errors][reliability]") {
  // OpenVDB 10 allocates a metadata string, a grid's name and type, a transform's type and the
  // list of grid descriptors at the length or count the file declares before it reads them
  // (up to 4 GB from a 32-bit field). grin's guard compares each with what is left of the file.
  openvdb::initialize();
  TempDir dir;
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  for (int i = 0; i < 50; ++i) g->tree().setValue(openvdb::Coord(i, 2 * i, 3), 1.2f + 1e-3f * i);
  writeVdbGrid(g, dir.file("good.vdb"));
  std::ifstream in(dir.file("good.vdb"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::uint64_t before = vdbHeaderGuardCalls();
  REQUIRE(readVdbGridFromBytes(bytes.data(), bytes.size(), "good.vdb", "n")->activeVoxelCount() == 50);
  // The file's metadata, the grid count, the descriptor, the grid's metadata, the transform.
  CHECK(vdbHeaderGuardCalls() >= before + 5);

  auto u32 = [](std::uint32_t v) { return std::string(reinterpret_cast<const char*>(&v), 4); };
  auto lengthOf = [&](const std::string& s) { return u32(std::uint32_t(s.size())) + s; };
  // The offset of a field written as a 32-bit length and its text.
  auto find = [&](const std::string& text) {
    const auto at = bytes.find(lengthOf(text));
    REQUIRE(at != std::string::npos);
    return at;
  };
  auto withLength = [&](std::size_t at, std::uint32_t length) {
    return bytes.substr(0, at) + u32(length) + bytes.substr(at + 4);
  };
  auto refused = [&](const std::string& file, const std::string& words) {
    CHECK_THROWS_WITH(readVdbGridFromBytes(file.data(), file.size(), "bad.vdb", "n"),
                      Catch::StartsWith("bad.vdb: not a readable .vdb file") && Catch::Contains(words));
  };
  const std::uint32_t huge = 0xF0000000u;  // 3.75 GiB
  const std::string gridType = openvdb::FloatGrid::gridType();
  // A grid's name and type name in its descriptor.
  const std::size_t descriptor = find("n");
  REQUIRE(bytes.substr(descriptor + 5, 4 + gridType.size()) == lengthOf(gridType));
  refused(withLength(descriptor, huge), "a grid's name declares 4026531840 bytes where");
  refused(withLength(descriptor + 5, huge), "a grid's type name declares 4026531840 bytes");
  // The grid count, just before the first descriptor: 2^31 - 1 grids.
  refused(withLength(descriptor - 4, 0x7FFFFFFFu), "the grid count (2147483647 grids) declares");
  refused(withLength(descriptor - 4, 0x80000000u), "a negative grid count");
  // A metadata item's name, type name and value.
  const std::size_t name = find("file_compression");
  refused(withLength(name, huge), "metadata item");
  refused(withLength(name, huge), "(its name) declares 4026531840 bytes");
  const std::size_t type = name + 4 + 16;
  REQUIRE(bytes.substr(type, 10) == lengthOf("string"));
  refused(withLength(type, huge), "(its type name) declares 4026531840 bytes");
  refused(withLength(type + 10, huge), "of type \"string\" declares 4026531840 bytes");
  // A fixed-size value whose declared length is not its type's: OpenVDB would read 8 bytes and
  // then take the rest of the value for the next item's name.
  const std::size_t count = find("file_voxel_count");
  REQUIRE(bytes.substr(count + 4 + 16, 9) == lengthOf("int64"));
  refused(withLength(count + 4 + 16 + 9, 100), "of type \"int64\" declares 100 bytes; its type has 8");
  // The delayed-load table OpenVDB writes into a grid's metadata (an item a leaf), whose reader
  // sizes two tables by its count.
  const std::size_t delayed = find("__delayedload") + 4 + 13;
  refused(withLength(delayed + 4, huge), "\"__delayedload\" (mask");
  refused(withLength(delayed, 4), "holds");  // its parts are longer than its declared value
  // The transform's type name.
  const std::size_t transform = find(openvdb::math::UniformScaleMap::mapType());
  refused(withLength(transform, huge), "a grid's transform type name declares 4026531840 bytes");
}

TEST_CASE("a .vdb of one huge constant tile is refused at once, not densified", "[vdb][errors][reliability]") {
  openvdb::initialize();
  auto g = openvdb::FloatGrid::create(1.0f);
  g->setName("n");
  // One active tile of the root's children: 4096^3 voxels of n = 1.5 in a background of 1.
  g->tree().addTile(3, openvdb::Coord(0), 1.5f, true);
  const double s = secondsOf([&] {
    CHECK_THROWS_WITH(VdbMedium(g, VdbInterpolation::Trilinear, "big.vdb"),
                      Catch::StartsWith("big.vdb: tiles of constant index") && Catch::Contains("4096 x 4096 x 4096"));
  });
  CHECK(s < 5);
  // A small tile (one internal node, 128^3) still builds, its faces in the mask.
  auto small = openvdb::FloatGrid::create(1.0f);
  small->tree().addTile(2, openvdb::Coord(0), 1.5f, true);
  VdbMedium m(small, VdbInterpolation::Trilinear, "small.vdb");
  IndexSample in, out;
  REQUIRE(m.eval(Vec3(64, 64, 64), in));
  REQUIRE(m.eval(Vec3(-10, 64, 64), out));
  CHECK(in.n == Approx(1.5));
  CHECK(out.n == Approx(1.0));
}

TEST_CASE("meshes are checked as placed: finite, not degenerate, closed and outward", "[scene][geometry][errors][reliability]") {
  TempDir dir;
  auto meshScene = [&](const std::string& mesh, const std::string& media = R"(, "inside": "glass")") {
    return R"({"bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]},
      "media": {"glass": {"type": "homogeneous", "n": 1.5}}, "medium": {"type": "homogeneous", "n": 1},
      "objects": [{"name": "m", "mesh": )" + mesh + media + "}]," + kSeeds + "}";
  };
  auto load = [&](const std::string& text) -> std::string {
    std::ofstream(dir.file("s.json")) << text;
    try {
      loadScene(dir.file("s.json"));
    } catch (const Error& e) {
      return e.what();
    }
    return "(accepted)";
  };
  const std::string tetra = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n";
  std::ofstream(dir.file("out.obj")) << tetra << "f 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
  std::ofstream(dir.file("in.obj")) << tetra << "f 1 2 3\nf 1 4 2\nf 1 3 4\nf 2 4 3\n";
  std::ofstream(dir.file("open.obj")) << tetra << "f 1 3 2\nf 1 2 4\nf 1 4 3\n";
  CHECK(load(meshScene(R"({"file": "out.obj"})")) == "(accepted)");
  CHECK_THAT(load(meshScene(R"({"file": "in.obj"})")),
             Catch::Contains("s.json: /objects/0/mesh: the mesh is wound inward"));
  CHECK_THAT(load(meshScene(R"({"file": "open.obj"})")),
             Catch::Contains("s.json: /objects/0/mesh: the mesh is not closed: 3 edges"));
  // Without media on either side (a receiver, say) an open mesh is fine.
  CHECK(load(meshScene(R"({"file": "open.obj"})", R"(, "surface": "absorber")")) == "(accepted)");
  CHECK_THAT(load(meshScene(R"({"file": "out.obj", "scale": 1e300})")),
             Catch::Contains("s.json: /objects/0/mesh/scale:") && Catch::Contains("(after scale and translate)"));
  CHECK_THAT(load(meshScene(R"({"generate": "cylinder", "radius": 1e-300, "length": 1})")),
             Catch::Contains("s.json: /objects/0/mesh/generate:") && Catch::Contains("degenerate"));
  CHECK_THAT(load(meshScene(R"({"generate": "sphere", "radius": 1, "rings": 100000, "segments": 100000})")),
             Catch::Contains("s.json: /objects/0/mesh/segments:") && Catch::Contains("quads"));
}

TEST_CASE("nonsense numbers are errors naming the field", "[scene][errors][reliability]") {
  const std::string box = R"("bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]}, "medium": {"type": "homogeneous", "n": 1})";
  const std::string rays = R"(, "seeds": [{"type": "rays", "rays": [{"origin": [0, 0, 0], "direction": [0, 0, 1]}]}])";
  CHECK_THAT(errorOf("{" + box + rays + R"(, "integrator": {"step": 1e-300}})"),
             Catch::StartsWith("s.json: /integrator/step: a step of 1e-300 is below 1e-12 of the diagonal"));
  CHECK_THAT(errorOf("{" + box + rays + R"(, "integrator": {"step": 1e300}})"),
             Catch::StartsWith("s.json: /integrator/step: a step of 1e+300 is longer than the diagonal"));
  CHECK(stepFault(0.01, Box{{0, 0, 0}, {1, 1, 1}}).empty());
  CHECK_THAT(errorOf("{" + box + R"(, "seeds": [{"type": "fan", "origin": [0, 0, 0], "direction": [0, 0, 1], "half_angle_deg": 1, "count": 100000000}]})"),
             Catch::StartsWith("s.json: /seeds/0/count: must be between 1 and 20000000"));
  const std::string screen = R"(, "objects": [{"name": "screen", "surface": "receiver", "shape": {"type": "disk", "center": [0, 0, 9], "normal": [0, 0, -1], "radius": 6}}])";
  const std::string led = R"({"type": "led", "center": [0, 0, 0], "normal": [0, 0, 1], "radius": 1, "power": 1.7e308})";
  CHECK_THAT(errorOf("{" + box + screen + R"(, "sources": [)" + led + "," + led + "]}"),
             Catch::StartsWith("s.json: /sources/1/power: the sources' powers add up"));
  CHECK_THAT(errorOf("{" + box + screen + R"(, "sources": [{"type": "led", "center": [0, 0, 0], "normal": [0, 0, 1], "radius": 1e300, "power": 1}]})"),
             Catch::StartsWith("s.json: /sources/0/radius: is larger than the diagonal"));
  CHECK_THAT(errorOf("{" + box + screen + R"(, "sources": [{"type": "point", "position": [0, 0, 0], "power": 1}],
                     "receivers": [{"object": "screen", "size": [1e-300, 1]}]})"),
             Catch::StartsWith("s.json: /receivers/0/size/0: must be between 1e-9 and 1e9 times"));
}

TEST_CASE("every shipped scene loads from a fresh clone, or says how to make what it needs", "[scene][reliability]") {
  int scenes = 0;
  for (const auto& e : fs::directory_iterator(std::string(GRIN_DATA_DIR) + "/scenes")) {
    if (e.path().extension() != ".json") continue;
    ++scenes;
    INFO(e.path());
    const std::string text = [&] {
      std::ifstream in(e.path());
      return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    }();
    try {
      loadScene(e.path().string());
    } catch (const Error& err) {
      // Only a grid made by a command may be missing, and the message gives the command.
      CHECK(text.find("\"made_by\"") != std::string::npos);
      CHECK_THAT(err.what(), Catch::Contains("no such file; make it with: grin convert"));
    }
  }
  CHECK(scenes >= 10);
  // The mesh scene: the prism from its OBJ file, closed and outward.
  const Scene prism = loadScene(std::string(GRIN_DATA_DIR) + "/scenes/prism_mesh.json");
  REQUIRE(prism.geometry);
  CHECK(prism.geometry->triangleCount() == 8);
}

namespace {

/// Every path under `d`, relative, sorted.
std::vector<std::string> listing(const fs::path& d) {
  std::vector<std::string> out;
  std::error_code ec;
  if (!fs::exists(d, ec)) return out;
  for (const auto& e : fs::recursive_directory_iterator(d)) out.push_back(fs::relative(e.path(), d).string());
  std::sort(out.begin(), out.end());
  return out;
}

bool writeText(const std::string& tmp, const std::string& text) {
  std::ofstream f(tmp, std::ios::binary);
  f << text;
  return static_cast<bool>(f);
}

}  // namespace

TEST_CASE("an output set makes nothing during the work, and all of it or nothing at the end", "[files][reliability]") {
  TempDir dir;
  const fs::path out = dir.path / "run" / "deep";
  const std::string a = (out / "a.txt").string(), b = (out / "b.txt").string();

  SECTION("checked outputs exist only once written, and appear together at commit") {
    OutputSet set(false);
    set.add(a);
    set.add(b);
    set.check();
    CHECK(listing(dir.path).empty());  // no folder, no temporary, no probe left
    writeAtomically(a, "the file", [](const std::string& t) { return writeText(t, "A"); });
    CHECK_FALSE(fs::exists(a));  // a temporary until commit
    CHECK(fs::exists(out));
    writeAtomically(b, "the file", [](const std::string& t) { return writeText(t, "B"); });
    set.commit();
    CHECK(listing(out) == std::vector<std::string>{"a.txt", "b.txt"});
  }
  SECTION("a set given up after one of two writes leaves neither, nor the folders it made") {
    {
      OutputSet set(false);
      set.add(a);
      set.add(b);
      set.check();
      writeAtomically(a, "the file", [](const std::string& t) { return writeText(t, "A"); });
      CHECK_THROWS_AS(writeAtomically(b, "the file", [](const std::string&) -> bool {
                        throw Error("failed in the middle");
                      }),
                      Error);
    }
    CHECK(listing(dir.path).empty());
  }
  SECTION("an unwritable place is refused at the check, before any work") {
    OutputSet set(false);
    set.add("/proc/grin_not_writable/x.png");
    CHECK_THROWS_WITH(set.check(), Catch::Contains("/proc/grin_not_writable/x.png") &&
                                       Catch::Contains("cannot create a file in /proc"));
  }
  SECTION("SIGTERM in the middle of a write removes the temporaries and the folders made") {
    const pid_t child = ::fork();
    REQUIRE(child >= 0);
    if (child == 0) try {
      OutputSet set(false);
      set.add(a);
      set.add(b);
      set.check();
      writeAtomically(a, "the file", [](const std::string& t) { return writeText(t, "A"); });
      writeAtomically(b, "the file", [](const std::string& t) {
        writeText(t, std::string(1 << 20, 'B'));
        ::raise(SIGTERM);  // the handler removes what exists, then the process dies of it
        return true;
      });
      ::_exit(3);  // not reached
    } catch (...) {
      ::_exit(4);  // never back into the test runner from the child
    }
    int status = 0;
    REQUIRE(::waitpid(child, &status, 0) == child);
    CHECK(WIFSIGNALED(status));
    CHECK(WTERMSIG(status) == SIGTERM);
    CHECK(listing(dir.path).empty());
  }
}

TEST_CASE("an output set replaces only regular files and takes only file names that fit", "[files][reliability]") {
  TempDir dir;
  const std::string fifo = dir.file("f.vtp");
  REQUIRE(::mkfifo(fifo.c_str(), 0644) == 0);
  const std::string link = dir.file("null.vtp");
  fs::create_symlink("/dev/null", link);
  for (const std::string& target : {fifo, link}) {
    // The rename at commit would have turned a FIFO, or /dev/null through the link, into a file.
    OutputSet set(true);
    set.add(target);
    CHECK_THROWS_WITH(set.check(), Catch::Contains(target) && Catch::Contains("is not a regular file"));
  }
  CHECK(fs::is_fifo(fs::symlink_status(fifo)));
  CHECK(fs::is_symlink(fs::symlink_status(link)));
  {
    OutputSet set(false);
    set.add(dir.file("newdir/"));  // a folder's name: the PNG beside it would be "newdir/.png"
    CHECK_THROWS_WITH(set.check(), Catch::Contains("names a folder"));
  }
  {
    OutputSet set(false);
    set.add(dir.file(std::string(300, 'r') + ".exr"));  // failed at the rename, after the work
    CHECK_THROWS_WITH(set.check(), Catch::Contains("the file name is too long (304 bytes"));
  }
  CHECK_THROWS_WITH(requireRegularFile(fifo, "an EXR image"), Catch::Contains("is not a regular file"));
  CHECK_THROWS_WITH(requireRegularFile(dir.path.string(), "an EXR image"), Catch::Contains("is a folder"));
  CHECK_THROWS_WITH(requireRegularFile(dir.file("none"), "an EXR image"), Catch::Contains("no such file"));
  CHECK_THROWS_WITH(requireRegularFile(link, "an EXR image"), Catch::Contains("is not a regular file"));
}

TEST_CASE("spectrum weights are relative, even where their sum overflows", "[scene][light][reliability]") {
  auto weights = [](const std::string& w) {
    const Scene s = parseScene(R"({"bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]},
        "medium": {"type": "homogeneous", "n": 1},
        "sources": [{"type": "point", "position": [0, 0, 0], "power": 1,
                     "spectrum": {"wavelengths": [500, 600, 700], "weights": )" + w + "}}]}",
                               "s.json");
    return s.sources.at(0).spectrum.weights;
  };
  // A sum of inf made every weight 0: every photon carried 0 W.
  const std::vector<double> big = weights("[1e308, 1e308, 5e307]");
  REQUIRE(big.size() == 3);
  CHECK(big[0] == Approx(0.4).epsilon(1e-15));
  CHECK(big[1] == Approx(0.4).epsilon(1e-15));
  CHECK(big[2] == Approx(0.2).epsilon(1e-15));
  CHECK(weights("[2, 2, 1]") == std::vector<double>{0.4, 0.4, 0.2});  // as before, bit for bit
}

TEST_CASE("a direction whose length overflows is still its direction", "[scene][reliability]") {
  // [1e200, 1e200, 0] normalised to zero (an invalid seed): it is the direction [1, 1, 0].
  const Scene s = parseScene(R"({"bounds": {"min": [-8, -8, -10], "max": [8, 8, 12]},
      "medium": {"type": "homogeneous", "n": 1},
      "seeds": [{"type": "fan", "origin": [0, 0, 0], "direction": [1e200, 1e200, 0], "count": 2,
                 "half_angle_deg": 1}]})",
                             "s.json");
  for (const Seed& seed : s.seeds) {
    const Vec3 d = normalize(seed.direction);
    CHECK(std::isfinite(d.x));
    CHECK(d.x + d.y == Approx(std::sqrt(2.0)).epsilon(1e-3));  // within the fan's 1 degree
  }
}
