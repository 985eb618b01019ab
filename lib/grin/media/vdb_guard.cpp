// A checked replacement for OpenVDB 10's io::bloscFromStream (docs/fuzzing.md).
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

#include <openvdb/io/Compression.h>
#include <openvdb/Exceptions.h>

#include <blosc.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <sstream>

#include "grin/media/vdb.h"

namespace {
std::atomic<std::uint64_t> guardCalls{0};
}

namespace grin {
std::uint64_t vdbGuardCalls() { return guardCalls.load(std::memory_order_relaxed); }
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

}  // namespace io
}  // namespace OPENVDB_VERSION_NAME
}  // namespace openvdb
