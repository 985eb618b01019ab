/// @file process_share.h
/// @brief The processes of one run (docs/mpi.md) as the core sees them: a rank, a count and two
/// exchanges of bytes. apps/parallel.cpp fills them with MPI; the core knows nothing of MPI.
/// Photon runs (renderPhotons) and camera images (renderCamera, renderCameraProgressive) split
/// their work by index over the processes and exchange packed partial results, which are added
/// in index order, so that the result is bitwise that of one process.
#pragma once

#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "grin/error.h"

namespace grin {

struct ProcessShare {
  int rank = 0, ranks = 1;  ///< ranks 1: no exchange (the run of one process)
  /// Every process's bytes, in rank order, on every process. Called by every process together,
  /// in the same order.
  std::function<std::vector<std::string>(const std::string& mine)> allgather;
  /// Every process's bytes, in rank order, on rank 0 (the others get an empty list). Called by
  /// every process together. Empty: results that only rank 0 needs go through allgather (every
  /// process then holds them).
  std::function<std::vector<std::string>(const std::string& mine)> gather;

  bool split() const { return ranks > 1; }
  bool root() const { return rank == 0; }
  /// To rank 0 (gather, or allgather when there is no gather).
  std::vector<std::string> toRoot(const std::string& mine) const { return gather ? gather(mine) : allgather(mine); }
};

/// Values into an exchange's bytes (the processes run the same build: a value travels as its bytes).
template <class T>
void putBytes(std::string& b, const T& v) {
  b.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

/// Values out of an exchange's bytes, in the order they were put; a short message is an error.
struct ByteReader {
  const std::string& b;
  std::size_t at = 0;
  template <class T>
  T get() {
    if (at + sizeof(T) > b.size()) throw Error("process exchange: a truncated message");
    T v;
    std::memcpy(&v, b.data() + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  bool done() const { return at >= b.size(); }
};

}  // namespace grin
