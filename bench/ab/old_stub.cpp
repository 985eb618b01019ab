// vdb_guard.cpp replaces OpenVDB functions and is linked once, from the new library.
#include <cstdint>
namespace grin_old {
std::uint64_t vdbGuardCalls() { return 0; }
}  // namespace grin_old
