// The processes of one grin run (docs/mpi.md): under mpiexec, MPI_COMM_WORLD; otherwise (or in
// a build without MPI) this process alone. The lib knows nothing of MPI: it gets a
// ProcessShare (grin/process_share.h), whose exchanges are allgather and gather below.
//
// Faults: a phase that may fail on one process only (reading the scene, checking the outputs)
// ends with agree(), after which every process throws AgreedError with the first failing
// process's message (rank 0 prints it; every process exits non-zero, outputs untouched). Any
// other error on a process is printed with its rank and ends the whole run with abort():
// mpiexec then stops every process with SIGTERM, whose handler removes rank 0's temporaries.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "grin/error.h"
#include "grin/process_share.h"

namespace grin::apps {

/// A fault that every process of the run knows of (thrown by Ranks::agree on every process).
class AgreedError : public Error {
 public:
  using Error::Error;
};

class Ranks {
 public:
  /// Starts MPI when the program was launched by mpiexec (and built with MPI): first thing in
  /// main. Without mpiexec the run is one process, exactly as a build without MPI.
  static void init(int& argc, char**& argv);
  /// Ends MPI (if started); idempotent.
  static void finalize();
  static bool active();  ///< MPI started (even with one process)
  static int rank();
  static int size();
  static bool root() { return rank() == 0; }
  /// Whether this build can run under mpiexec.
  static bool built();

  /// Every process's bytes, in rank order; every process calls it together.
  static std::vector<std::string> allgather(const std::string& mine);
  /// Every process's bytes on rank 0 (in rank order; other ranks get an empty list).
  static std::vector<std::string> gather(const std::string& mine);
  /// Rank 0's `value` on every process.
  static bool broadcast(bool value);
  /// A phase boundary: `error` is this process's fault (empty: none). If any process has one,
  /// every process throws AgreedError with the lowest failing rank's message (prefixed by its
  /// rank when there are several processes).
  static void agree(const std::string& error);
  /// A phase boundary that refuses processes started differently: the command line and the
  /// bytes of `file` (the scene) must be those of rank 0 (else AgreedError on every process).
  static void agreeInputs(const std::string& file);
  /// Ends every process of the run with `code` (MPI_Abort); exits if MPI is not running.
  [[noreturn]] static void abort(int code);

  /// Bytes this process has received through allgather and gather so far (for the summary).
  static double bytesReceived();
  /// Bytes this process has sent.
  static double bytesSent();

  /// The exchanges for renderPhotons and the cameras: over every process of the run (allgather
  /// and gather to rank 0). For the tests of faults, the environment variable
  /// GRIN_TEST_FAULT_PROCESS=k makes process k throw at its first allgather (an exception on one
  /// process: the run stops, docs/mpi.md).
  static ProcessShare share();
};

}  // namespace grin::apps
