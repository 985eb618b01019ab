// Checked replacements for OpenVDB 10's io::bloscFromStream and io::unzipFromStream
// (docs/fuzzing.md).
//
// OpenVDB 10.0.1 reads a blosc block in two ways: a block whose 8-byte size field is negative,
// -N, holds N raw bytes, and the library reads those N bytes into the caller's buffer before it
// compares N with the buffer's size; a corrupt or hostile .vdb thereby writes past a heap buffer
// (found by fuzz/fuzz_vdb.cpp under AddressSanitizer). A positive size is a compressed block,
// whose buffer the library allocates at the size the file declares.
//
// libopenvdb calls this function through its procedure linkage table (checked on Debian's
// libopenvdb.so.10.0.1 with objdump: every call site is `bloscFromStream@plt`), so the definition
// below, linked into the program or Python module, takes the library's place. It reads the same
// format and checks every size before anything is read or allocated. `vdbGuardCalls()` counts its
// calls so that a test can tell it is the one in use (tests/test_reliability.cpp).
//
// The second part stands in front of the readers of a file's variable-length fields. OpenVDB 10
// allocates a metadata string, a grid or type name, or the descriptor list at the length the
// file declares (a 32-bit count, up to 4 GB) before it reads a byte of it; a corrupt 37 kB .vdb
// made grin allocate gigabytes (fuzz/fuzz_vdb.cpp). MetaMap::readMeta, GridDescriptor::read,
// Transform::read and Archive::readGridCount are also called only through the PLT, so grin
// defines each: it walks the fields the reader is about to read, refuses any length longer than
// what is left of the stream, goes back to where it was and calls the library's own function
// (found with dlsym(RTLD_NEXT)). Member functions are called as free functions taking `this`
// first, which is how the Itanium C++ ABI (GCC and Clang on Linux) passes them.
//
// The third part checks a grid's tree topology before OpenVDB reads it. OpenVDB 10's RootNode
// reads each child with `new ChildT; child->readTopology(is)` and hands the child to its table
// only after the read returns: a read that throws (a truncated or corrupt file) leaks the child
// and everything under it, about 130 kB a file, so a long-lived process reading corrupt files
// grows without bound. A grid's topology follows its transform in the file (format 216 and
// later), so the Transform::read wrapper below, once the library has read the transform, walks
// the topology the same way the library is about to (root, internal nodes, their compressed
// values through the library's own io::readCompressedValues, leaf masks), owning every buffer
// it makes, and goes back; what would throw in the library throws here first, before a node
// exists. It refuses besides what the library would silently turn into a leak: two root
// children at one origin (the second replaces the first in the table), and origins that are not
// a child node's. The grid's type and half-float flag come from the GridDescriptor::read wrapper,
// which runs just before in the same thread. Trees whose nodes are not the standard 5-4-3 of a
// numeric or vector value (bool, mask, point grids) are left to the library.

#include <openvdb/io/Compression.h>
#include <openvdb/Exceptions.h>

#include <openvdb/Metadata.h>
#include <openvdb/MetaMap.h>
#include <openvdb/io/Archive.h>
#include <openvdb/io/DelayedLoadMetadata.h>
#include <openvdb/io/GridDescriptor.h>
#include <openvdb/math/Transform.h>
#include <openvdb/version.h>
#include <openvdb/util/NodeMasks.h>
#include <openvdb/io/io.h>

#include <blosc.h>
#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <istream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

static_assert(OPENVDB_LIBRARY_MAJOR_VERSION_NUMBER == 10,
              "vdb_guard.cpp replaces and wraps functions of OpenVDB 10 by their mangled names");

#include "grin/media/vdb.h"

namespace {
std::atomic<std::uint64_t> guardCalls{0};
std::atomic<std::uint64_t> headerGuardCalls{0};
std::atomic<std::uint64_t> topologyChecks{0};

[[noreturn]] void refuse(const std::string& what) { OPENVDB_THROW(openvdb::IoError, what); }

/// The library's own definition of a function that this file also defines.
template <class Fn>
Fn libraryFunction(const char* mangled) {
  void* f = dlsym(RTLD_NEXT, mangled);
  if (f == nullptr) refuse(std::string("grin's .vdb guard cannot find OpenVDB's ") + mangled);
  return reinterpret_cast<Fn>(f);
}

/// Reads ahead in a stream without consuming it: the constructor notes the position and the
/// length, the destructor goes back. Every length is checked against what is left before it is
/// skipped. A stream that cannot tell its length (a pipe) is left unchecked.
class Lookahead {
 public:
  explicit Lookahead(std::istream& is) : mIs(is) {
    const auto saved = is.exceptions();
    is.exceptions(std::ios::goodbit);
    mStart = is.tellg();
    if (mStart >= 0 && is.seekg(0, std::ios::end)) {
      mEnd = is.tellg();
      is.seekg(mStart);
    }
    mKnown = mStart >= 0 && mEnd >= mStart && is.good();
    is.clear();
    is.exceptions(saved);
    mAt = mStart;
  }
  ~Lookahead() {
    if (!mKnown) return;
    const auto saved = mIs.exceptions();
    mIs.exceptions(std::ios::goodbit);
    mIs.clear();
    mIs.seekg(mStart);
    mIs.exceptions(saved);
  }
  Lookahead(const Lookahead&) = delete;
  Lookahead& operator=(const Lookahead&) = delete;

  bool known() const { return mKnown; }
  std::uint64_t left() const { return static_cast<std::uint64_t>(mEnd - mAt); }

  /// Refuses `bytes` more than the stream holds; `what` names the field.
  void need(std::uint64_t bytes, const std::string& what) const {
    if (bytes > left()) {
      std::ostringstream msg;
      msg << what << " declares " << bytes << " bytes where " << left() << " are left in the file";
      refuse(msg.str());
    }
  }
  void skip(std::uint64_t bytes, const std::string& what) {
    need(bytes, what);
    mAt += static_cast<std::streamoff>(bytes);
  }
  template <class T>
  T read(const std::string& what) {
    need(sizeof(T), what);
    T v{};
    bytes(reinterpret_cast<char*>(&v), sizeof v);
    return v;
  }
  /// A 32-bit length and that many bytes (OpenVDB's strings and metadata values); returns the
  /// length.
  std::uint32_t lengthAndBytes(const std::string& what) {
    const auto n = read<std::uint32_t>(what);
    skip(n, what);
    return n;
  }
  std::string string(const std::string& what) {
    const auto n = read<std::uint32_t>(what);
    need(n, what);
    std::string s(n, '\0');
    bytes(s.data(), n);
    return s;
  }
  std::vector<char> block(std::uint64_t n, const std::string& what) {
    need(n, what);
    std::vector<char> b(n);
    bytes(b.data(), n);
    return b;
  }

 private:
  void bytes(char* out, std::uint64_t n) {
    const auto saved = mIs.exceptions();
    mIs.exceptions(std::ios::goodbit);
    mIs.clear();
    mIs.seekg(mAt);
    mIs.read(out, static_cast<std::streamsize>(n));
    const bool ok = static_cast<std::uint64_t>(mIs.gcount()) == n;
    mIs.clear();
    mIs.exceptions(saved);
    if (!ok) refuse("a read failure before the end of the file");
    mAt += static_cast<std::streamoff>(n);
  }

  std::istream& mIs;
  std::streamoff mStart = -1, mEnd = -1, mAt = -1;
  bool mKnown = false;
};

/// The value of an io::DelayedLoadMetadata ("__delayedload"), which its reader parses itself: a
/// count, a mask of `count` bytes and a table of `count` int64 sizes, each either raw or a blosc
/// block, within the `declared` bytes of the value.
void checkDelayedLoad(Lookahead& ahead, std::uint32_t declared, const std::string& what) {
  if (declared == 0) return;
  ahead.need(declared, what);
  const std::uint64_t before = ahead.left();
  const auto count = ahead.read<std::uint32_t>(what + " (count)");
  // A table of `count` items: raw if its size field is 0, else a blosc block of that size.
  auto table = [&](std::uint32_t bytes, std::uint64_t itemBytes, const std::string& part) {
    if (bytes == 0) {
      ahead.skip(std::uint64_t(count) * itemBytes, what + " (" + part + ")");
      return;
    }
    // The reader sizes its table by `count` and its buffer by the block's unpacked size. A table
    // holds an item a leaf node, and every leaf takes bytes of the file; OpenVDB's writer pads a
    // table of sizes (10 items unpack to 128 bytes).
    ahead.need(count, what + " (" + part + ", one byte an item at least)");
    const auto b = ahead.block(bytes, what + " (" + part + ")");
    std::size_t unpacked = 0;
    const bool valid = blosc_cbuffer_validate(b.data(), b.size(), &unpacked) == 0;
    const std::uint64_t expected = std::uint64_t(count) * itemBytes;
    if (!valid || unpacked < expected || unpacked > 2 * expected + 1024) {
      std::ostringstream msg;
      msg << what << ": the " << part << " of " << count << " items is a blosc block of " << b.size() << " bytes";
      if (valid) msg << " that unpacks to " << unpacked; else msg << " with a corrupt header";
      refuse(msg.str());
    }
  };
  using Delayed = openvdb::io::DelayedLoadMetadata;
  table(ahead.read<std::uint32_t>(what + " (mask size)"), sizeof(Delayed::MaskType), "mask");
  // The table of sizes is absent where its size field is the largest 32-bit number.
  const auto sizes = ahead.read<std::uint32_t>(what + " (sizes size)");
  if (sizes != UINT32_MAX) table(sizes, sizeof(Delayed::CompressedSizeType), "sizes");
  const std::uint64_t used = before - ahead.left();
  if (used > declared) {
    std::ostringstream msg;
    msg << what << " holds " << used << " bytes but declares " << declared;
    refuse(msg.str());
  }
  ahead.skip(declared - used, what);
}

/// What MetaMap::readMeta reads: a count, then for each item its name, its type name and its
/// value, each a 32-bit length and that many bytes. Values of fixed-size types are read at their
/// own size whatever length the file declares, so a length that differs is refused.
void checkMetaMap(Lookahead& ahead) {
  const auto count = ahead.read<std::uint32_t>("the metadata count");
  ahead.need(std::uint64_t(count) * 12, "the metadata count");
  for (std::uint32_t i = 0; i < count; ++i) {
    const std::string item = "metadata item " + std::to_string(i);
    ahead.lengthAndBytes(item + " (its name)");
    const std::string type = ahead.string(item + " (its type name)");
    const auto declared = ahead.read<std::uint32_t>(item + " (its value)");
    const std::string what = item + " of type \"" + type.substr(0, 40) + "\"";
    if (type == openvdb::io::DelayedLoadMetadata::staticTypeName()) {
      checkDelayedLoad(ahead, declared, what);
    } else if (type == openvdb::StringMetadata::staticTypeName() || !openvdb::Metadata::isRegisteredType(type)) {
      ahead.skip(declared, what);
    } else {
      const auto natural = openvdb::Metadata::createMetadata(type)->size();
      if (declared != natural) {
        std::ostringstream msg;
        msg << what << " declares " << declared << " bytes; its type has " << natural;
        refuse(msg.str());
      }
      ahead.skip(declared, what);
    }
  }
}


/// The grid whose descriptor this thread read last and whose transform it reads next.
struct PendingGrid {
  bool pending = false;
  std::string type;
  bool half = false, instance = false;
  std::int64_t gridPos = 0, blockPos = 0;  ///< where the descriptor says its grid and buffers are
};
thread_local PendingGrid tPending;

void readExactly(std::istream& is, char* out, std::size_t n, const char* what) {
  is.read(out, static_cast<std::streamsize>(n));
  if (!is.good() || static_cast<std::size_t>(is.gcount()) != n)
    refuse(std::string("the grid's tree ends inside ") + what);
}

template <class T>
T readValue(std::istream& is, const char* what) {
  T v{};
  readExactly(is, reinterpret_cast<char*>(&v), sizeof v, what);
  return v;
}

/// Walks what InternalNode<ChildT, Log2Dim>::readTopology reads (format 222 and later).
template <class ValueT, openvdb::Index Log2Dim, class Child>
void walkInternal(std::istream& is, bool half, const Child& child) {
  using Mask = openvdb::util::NodeMask<Log2Dim>;
  Mask childMask, valueMask;
  childMask.load(is);
  valueMask.load(is);
  if (!is.good()) refuse("the grid's tree ends inside an internal node's masks");
  std::unique_ptr<ValueT[]> values(new ValueT[Mask::SIZE]);
  openvdb::io::readCompressedValues(is, values.get(), Mask::SIZE, valueMask, half);
  if (!is.good()) refuse("the grid's tree ends inside an internal node's values");
  for (auto it = childMask.beginOn(); it; ++it) child();
}

template <class ValueT>
void walkTree(std::istream& is, bool half) {
  const auto bufferCount = readValue<std::int32_t>(is, "the tree's buffer count");
  (void)bufferCount;  // the library only warns about a count other than 1
  const auto background = readValue<ValueT>(is, "the root's background");
  // The internal nodes' compressed values are read relative to the background.
  const void* savedBackground = openvdb::io::getGridBackgroundValuePtr(is);
  openvdb::io::setGridBackgroundValuePtr(is, &background);
  struct Restore {
    std::istream& is;
    const void* p;
    ~Restore() { openvdb::io::setGridBackgroundValuePtr(is, p); }
  } restore{is, savedBackground};
  const auto numTiles = readValue<std::uint32_t>(is, "the root's tile count");
  const auto numChildren = readValue<std::uint32_t>(is, "the root's child count");
  for (std::uint32_t t = 0; t < numTiles; ++t) {
    char tile[3 * sizeof(std::int32_t) + sizeof(ValueT) + 1];
    readExactly(is, tile, sizeof tile, "a root tile");
  }
  constexpr int kRootChildDim = 1 << (5 + 4 + 3);
  std::vector<openvdb::Coord> origins;
  for (std::uint32_t c = 0; c < numChildren; ++c) {
    std::int32_t v[3];
    readExactly(is, reinterpret_cast<char*>(v), sizeof v, "a root child's origin");
    const openvdb::Coord origin(v[0], v[1], v[2]);
    for (int a = 0; a < 3; ++a)
      if (v[a] % kRootChildDim != 0) {
        std::ostringstream msg;
        msg << "the grid's tree has a root child at (" << v[0] << ", " << v[1] << ", " << v[2]
            << "), not a multiple of " << kRootChildDim;
        refuse(msg.str());
      }
    origins.push_back(origin);
    walkInternal<ValueT, 5>(is, half, [&] {
      walkInternal<ValueT, 4>(is, half, [&] {
        openvdb::util::NodeMask<3> leafMask;
        leafMask.load(is);
        if (!is.good()) refuse("the grid's tree ends inside a leaf's mask");
      });
    });
  }
  std::sort(origins.begin(), origins.end());
  for (std::size_t i = 1; i < origins.size(); ++i)
    if (origins[i] == origins[i - 1]) {
      std::ostringstream msg;
      msg << "the grid's tree has two root children at (" << origins[i].x() << ", " << origins[i].y()
          << ", " << origins[i].z() << ")";
      refuse(msg.str());
    }
}

/// Checks the topology at the stream's position (see the file's comment) and goes back to it.
void checkTopology(std::istream& is, const PendingGrid& grid) {
  if (grid.instance || openvdb::io::getFormatVersion(is) < openvdb::OPENVDB_FILE_VERSION_NODE_MASK_COMPRESSION)
    return;
  void (*walk)(std::istream&, bool) = nullptr;
  if (grid.type == "Tree_float_5_4_3") walk = walkTree<float>;
  else if (grid.type == "Tree_double_5_4_3") walk = walkTree<double>;
  else if (grid.type == "Tree_int32_5_4_3") walk = walkTree<std::int32_t>;
  else if (grid.type == "Tree_int64_5_4_3") walk = walkTree<std::int64_t>;
  else if (grid.type == "Tree_vec3s_5_4_3") walk = walkTree<openvdb::Vec3s>;
  else if (grid.type == "Tree_vec3d_5_4_3") walk = walkTree<openvdb::Vec3d>;
  else if (grid.type == "Tree_vec3i_5_4_3") walk = walkTree<openvdb::Vec3i>;
  if (!walk) return;
  const auto start = is.tellg();
  if (start < 0) return;  // a stream that cannot go back (a pipe): left to the library
  // io::File reads every descriptor before any grid: then the descriptor read last need not be
  // this grid's, which its offsets tell (the topology lies between the grid's start and its
  // buffers). A stream (io::Stream) writes no offsets, and reads each grid just after its
  // descriptor.
  const bool offsets = grid.blockPos > grid.gridPos;
  if (offsets && (std::int64_t(start) <= grid.gridPos || std::int64_t(start) >= grid.blockPos)) return;
  topologyChecks.fetch_add(1, std::memory_order_relaxed);
  walk(is, grid.half);
  is.clear();
  is.seekg(start);
}
}  // namespace

namespace grin {
std::uint64_t vdbGuardCalls() { return guardCalls.load(std::memory_order_relaxed); }
std::uint64_t vdbHeaderGuardCalls() { return headerGuardCalls.load(std::memory_order_relaxed); }
std::uint64_t vdbTopologyChecks() { return topologyChecks.load(std::memory_order_relaxed); }
}  // namespace grin

namespace openvdb {
OPENVDB_USE_VERSION_NAMESPACE
namespace OPENVDB_VERSION_NAME {
namespace io {

void bloscFromStream(std::istream& is, char* data, size_t numBytes) {
  guardCalls.fetch_add(1, std::memory_order_relaxed);
  std::int64_t declared = 0;
  is.read(reinterpret_cast<char*>(&declared), sizeof declared);
  if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure reading the size of a blosc block");

  auto mismatch = [&](const char* what, std::uint64_t got) {
    std::ostringstream msg;
    msg << "a blosc block declares " << got << " " << what << " where the grid expects " << numBytes;
    OPENVDB_THROW(RuntimeError, msg.str());
  };

  if (declared <= 0) {
    // Raw bytes: -declared of them, which must be exactly the caller's buffer.
    if (declared == INT64_MIN) mismatch("raw bytes", UINT64_MAX);
    const auto raw = static_cast<std::uint64_t>(-declared);
    if (raw != numBytes) mismatch("raw bytes", raw);
    if (data == nullptr) {
      is.seekg(static_cast<std::streamoff>(raw), std::ios_base::cur);
    } else {
      is.read(data, static_cast<std::streamsize>(raw));
    }
    if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure reading a raw block");
    return;
  }

  // A compressed block is never longer than its data plus blosc's header.
  const auto compressed = static_cast<std::uint64_t>(declared);
  if (compressed > static_cast<std::uint64_t>(numBytes) + BLOSC_MAX_OVERHEAD)
    mismatch("compressed bytes", compressed);
  if (data == nullptr) {
    is.seekg(static_cast<std::streamoff>(compressed), std::ios_base::cur);
    if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure skipping a blosc block");
    return;
  }
  std::unique_ptr<char[]> block(new char[compressed]);
  is.read(block.get(), static_cast<std::streamsize>(compressed));
  if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure reading a blosc block");

  std::size_t unpacked = 0;
  if (blosc_cbuffer_validate(block.get(), compressed, &unpacked) != 0)
    OPENVDB_THROW(RuntimeError, "a blosc block with a corrupt header");
  if (unpacked != numBytes) mismatch("uncompressed bytes", unpacked);
  const int got = blosc_decompress_ctx(block.get(), data, numBytes, /*numinternalthreads=*/1);
  if (got < 0 || static_cast<std::size_t>(got) != numBytes)
    OPENVDB_THROW(RuntimeError, "a blosc block does not decompress to its declared size");
}

// OpenVDB 10's io::unzipFromStream has the raw branch of bloscFromStream: a zip block whose size
// field is -N holds N raw bytes, which it reads into the caller's buffer whatever the buffer's
// size (a heap-buffer-overflow under AddressSanitizer, found by fuzz/fuzz_vdb.cpp on a grid whose
// compression flags a mutation turned to zip). The raw branch is read here, after the size is
// compared; a compressed block, never longer than zlib's bound for the buffer, goes back to the
// library's own function (zlib's uncompress writes at most the buffer).
void unzipFromStream(std::istream& is, char* data, size_t numBytes) {
  guardCalls.fetch_add(1, std::memory_order_relaxed);
  static const auto real =
      libraryFunction<void (*)(std::istream&, char*, size_t)>("_ZN7openvdb5v10_02io15unzipFromStreamERSiPcm");
  const std::streampos start = is.tellg();
  std::int64_t declared = 0;
  is.read(reinterpret_cast<char*>(&declared), sizeof declared);
  if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure reading the size of a zip block");
  auto mismatch = [&](const char* what, std::uint64_t got) {
    std::ostringstream msg;
    msg << "a zip block declares " << got << " " << what << " where the grid expects " << numBytes;
    OPENVDB_THROW(RuntimeError, msg.str());
  };
  if (declared <= 0) {
    if (declared == INT64_MIN) mismatch("raw bytes", UINT64_MAX);
    const auto raw = static_cast<std::uint64_t>(-declared);
    if (raw != numBytes) mismatch("raw bytes", raw);
    if (data == nullptr) {
      is.seekg(static_cast<std::streamoff>(raw), std::ios_base::cur);
    } else {
      is.read(data, static_cast<std::streamsize>(raw));
    }
    if (!is.good()) OPENVDB_THROW(RuntimeError, "stream failure reading a raw block");
    return;
  }
  // zlib's compressBound: what compress2 may write for numBytes bytes at most.
  const std::uint64_t n = numBytes;
  const std::uint64_t bound = n + (n >> 12) + (n >> 14) + (n >> 25) + 13;
  if (static_cast<std::uint64_t>(declared) > bound) mismatch("compressed bytes", std::uint64_t(declared));
  if (start < 0) OPENVDB_THROW(IoError, "a zip block on a stream that cannot go back to check it");
  is.seekg(start);
  real(is, data, numBytes);
}

int32_t Archive::readGridCount(std::istream& is) {
  headerGuardCalls.fetch_add(1, std::memory_order_relaxed);
  static const auto real = libraryFunction<int32_t (*)(std::istream&)>("_ZN7openvdb5v10_02io7Archive13readGridCountERSi");
  {
    Lookahead ahead(is);  // (goes back when it ends, before the library reads)
    if (ahead.known()) {
      const auto count = ahead.read<std::int32_t>("the grid count");
      // A grid is at least its descriptor: three empty strings and three offsets.
      if (count < 0) refuse("a negative grid count (" + std::to_string(count) + ")");
      ahead.need(std::uint64_t(count) * 36, "the grid count (" + std::to_string(count) + " grids)");
    }
  }
  return real(is);
}

GridBase::Ptr GridDescriptor::read(std::istream& is) {
  headerGuardCalls.fetch_add(1, std::memory_order_relaxed);
  static const auto real =
      libraryFunction<GridBase::Ptr (*)(GridDescriptor*, std::istream&)>("_ZN7openvdb5v10_02io14GridDescriptor4readERSi");
  {
    Lookahead ahead(is);
    if (ahead.known()) {
      ahead.lengthAndBytes("a grid's name");
      ahead.lengthAndBytes("a grid's type name");
      ahead.lengthAndBytes("a grid's instance parent name");
    }
  }
  tPending.pending = false;
  GridBase::Ptr grid = real(this, is);
  tPending.type = gridType();
  tPending.half = saveFloatAsHalf();
  tPending.instance = isInstance();
  tPending.gridPos = getGridPos();
  tPending.blockPos = getBlockPos();
  tPending.pending = true;
  return grid;
}

}  // namespace io

void MetaMap::readMeta(std::istream& is) {
  headerGuardCalls.fetch_add(1, std::memory_order_relaxed);
  static const auto real = libraryFunction<void (*)(MetaMap*, std::istream&)>("_ZN7openvdb5v10_07MetaMap8readMetaERSi");
  {
    Lookahead ahead(is);
    if (ahead.known()) checkMetaMap(ahead);
  }
  real(this, is);
}

namespace math {
void Transform::read(std::istream& is) {
  headerGuardCalls.fetch_add(1, std::memory_order_relaxed);
  static const auto real = libraryFunction<void (*)(Transform*, std::istream&)>("_ZN7openvdb5v10_04math9Transform4readERSi");
  {
    Lookahead ahead(is);
    if (ahead.known()) ahead.lengthAndBytes("a grid's transform type name");
  }
  real(this, is);
  if (tPending.pending) {
    tPending.pending = false;
    checkTopology(is, tPending);
  }
}
}  // namespace math

}  // namespace OPENVDB_VERSION_NAME
}  // namespace openvdb
