#include "parallel.h"

#include <climits>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <sstream>

#ifdef GRIN_WITH_MPI
#define OMPI_SKIP_MPICXX 1
#define MPICH_SKIP_MPICXX 1
#include <mpi.h>
#endif

namespace grin::apps {
namespace {
bool gActive = false;
int gRank = 0, gSize = 1;
double gSent = 0, gReceived = 0;
std::string gCommandLine;

#ifdef GRIN_WITH_MPI
/// Whether a launcher of MPI programs started this process (OpenMPI, MPICH's hydra, Slurm).
bool launchedByMpiexec() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_RANK", "PMI_SIZE", "PMI_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

/// Sizes first, then the bytes (MPI counts are int: a message of 2 GB or more is refused).
std::vector<int> counts(const std::string& mine, bool all) {
  if (mine.size() > std::size_t(INT_MAX))
    throw Error("process " + std::to_string(gRank) + ": a message of " + std::to_string(mine.size()) +
                " bytes, over MPI's 2 GB (fewer photons a pass, or more processes)");
  int n = static_cast<int>(mine.size());
  std::vector<int> c(gSize, 0);
  if (all) MPI_Allgather(&n, 1, MPI_INT, c.data(), 1, MPI_INT, MPI_COMM_WORLD);
  else MPI_Gather(&n, 1, MPI_INT, c.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
  return c;
}

std::vector<std::string> exchange(const std::string& mine, bool all) {
  const std::vector<int> c = counts(mine, all);
  std::vector<int> at(gSize, 0);
  long long sum = 0;
  for (int r = 0; r < gSize; ++r) {
    at[r] = static_cast<int>(sum);
    sum += c[r];
  }
  const bool receives = all || gRank == 0;
  if (receives && sum > INT_MAX)
    throw Error("process exchange: " + std::to_string(sum) + " bytes in one round, over MPI's 2 GB");
  std::string buf(receives ? std::size_t(sum) : 0, '\0');
  if (all)
    MPI_Allgatherv(mine.data(), static_cast<int>(mine.size()), MPI_BYTE, buf.data(), c.data(), at.data(),
                   MPI_BYTE, MPI_COMM_WORLD);
  else
    MPI_Gatherv(mine.data(), static_cast<int>(mine.size()), MPI_BYTE, buf.data(), c.data(), at.data(), MPI_BYTE,
                0, MPI_COMM_WORLD);
  gSent += double(mine.size());
  std::vector<std::string> out;
  if (!receives) return out;
  gReceived += double(sum) - double(mine.size());
  for (int r = 0; r < gSize; ++r) out.emplace_back(buf, std::size_t(at[r]), std::size_t(c[r]));
  return out;
}
#endif
}  // namespace

bool Ranks::built() {
#ifdef GRIN_WITH_MPI
  return true;
#else
  return false;
#endif
}

void Ranks::init(int& argc, char**& argv) {
  for (int k = 1; k < argc; ++k) gCommandLine += std::string(argv[k]) + '\0';
#ifdef GRIN_WITH_MPI
  if (gActive || !launchedByMpiexec()) return;
  int provided = 0;
  // Only the main thread calls MPI (the exchanges lie between the TBB parallel parts).
  MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
  MPI_Comm_rank(MPI_COMM_WORLD, &gRank);
  MPI_Comm_size(MPI_COMM_WORLD, &gSize);
  gActive = true;
#else
  (void)argc;
  (void)argv;
  // Several copies of a grin without MPI would each run the whole job into the same files.
  const char* size = std::getenv("OMPI_COMM_WORLD_SIZE");
  if (!size) size = std::getenv("PMI_SIZE");
  if (size && std::atoi(size) > 1) {
    const char* rank = std::getenv("OMPI_COMM_WORLD_RANK");
    if (!rank) rank = std::getenv("PMI_RANK");
    if (!rank || std::string(rank) == "0")
      std::fprintf(stderr, "grin: error: started by mpiexec as %s processes, but this grin was built "
                           "without MPI (GRIN_MPI=OFF, or no MPI found): run it as one process, or "
                           "build it with MPI (docs/mpi.md)\n", size);
    std::exit(1);
  }
#endif
}

void Ranks::finalize() {
#ifdef GRIN_WITH_MPI
  if (!gActive) return;
  gActive = false;
  MPI_Finalize();
#endif
}

bool Ranks::active() { return gActive; }
int Ranks::rank() { return gRank; }
int Ranks::size() { return gSize; }
double Ranks::bytesReceived() { return gReceived; }
double Ranks::bytesSent() { return gSent; }

std::vector<std::string> Ranks::allgather(const std::string& mine) {
#ifdef GRIN_WITH_MPI
  if (gActive) return exchange(mine, true);
#endif
  return {mine};
}

std::vector<std::string> Ranks::gather(const std::string& mine) {
#ifdef GRIN_WITH_MPI
  if (gActive) return exchange(mine, false);
#endif
  return {mine};
}

bool Ranks::broadcast(bool value) {
#ifdef GRIN_WITH_MPI
  if (gActive) {
    int v = value ? 1 : 0;
    MPI_Bcast(&v, 1, MPI_INT, 0, MPI_COMM_WORLD);
    return v != 0;
  }
#endif
  return value;
}

void Ranks::agree(const std::string& error) {
  if (gSize <= 1) {
    if (!error.empty()) throw AgreedError(error);
    return;
  }
  // A byte for the verdict, then the message: every process learns every fault.
  const std::vector<std::string> all = allgather(error.empty() ? std::string() : "!" + error);
  for (int r = 0; r < int(all.size()); ++r)
    if (!all[r].empty()) throw AgreedError("process " + std::to_string(r) + " of " + std::to_string(gSize) + ": " + all[r].substr(1));
}

void Ranks::agreeInputs(const std::string& file) {
  if (gSize <= 1) return;
  std::ifstream in(file, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  const std::string mine = std::to_string(std::hash<std::string>()(gCommandLine)) + " " +
                           std::to_string(std::hash<std::string>()(text.str()));
  const std::vector<std::string> all = allgather(mine);
  for (int r = 1; r < int(all.size()); ++r)
    if (all[r] != all[0])
      throw AgreedError("process " + std::to_string(r) + " of " + std::to_string(gSize) +
                        ": its command line or scene file (" + file + ") is not the same as process 0's; "
                        "every process must run the same job");
}

void Ranks::abort(int code) {
#ifdef GRIN_WITH_MPI
  if (gActive) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::exit(code);
}

ProcessShare Ranks::share() {
  ProcessShare s;
  s.rank = gRank;
  s.ranks = gSize;
  const char* fault = std::getenv("GRIN_TEST_FAULT_PROCESS");
  const bool inject = fault && std::string(fault) == std::to_string(gRank);
  s.allgather = [inject](const std::string& mine) {
    if (inject) throw Error("injected fault (GRIN_TEST_FAULT_PROCESS)");
    return Ranks::allgather(mine);
  };
  s.gather = [](const std::string& mine) { return Ranks::gather(mine); };
  return s;
}

}  // namespace grin::apps
