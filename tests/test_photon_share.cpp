// Photon runs split over processes (PhotonShare, the hook apps/parallel.cpp fills with MPI),
// simulated in one process: R "processes" are threads that swap their bytes through memory.
// Whatever R and the threads, every process must end with the one-process result, bitwise:
// images, noise, budgets, counts and the stored photons in index order. A fault reported by one
// process must stop all of them with its message.
#include <catch2/catch.hpp>

#include <condition_variable>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "grin/error.h"
#include "grin/light/photon_tracer.h"
#include "grin/scene.h"

using namespace grin;

namespace {

/// MPI_Allgatherv for threads: each call waits until all `ranks` have given their bytes.
class LocalExchange {
 public:
  explicit LocalExchange(int ranks) : mSlots(ranks) {}
  std::vector<std::string> allgather(int rank, const std::string& mine) {
    std::unique_lock<std::mutex> lock(mMutex);
    const std::uint64_t round = mRound;
    mSlots[rank] = mine;
    if (++mArrived == int(mSlots.size())) {
      mResult = mSlots;
      mArrived = 0;
      ++mRound;
      mWake.notify_all();
      return mResult;
    }
    mWake.wait(lock, [&] { return mRound != round; });
    return mResult;  // not replaced before this thread has taken it: the next round needs it too
  }

 private:
  std::mutex mMutex;
  std::condition_variable mWake;
  std::vector<std::string> mSlots, mResult;
  int mArrived = 0;
  std::uint64_t mRound = 0;
};

std::vector<RenderResult> runSplit(const Scene& scene, PhotonSettings ps, int ranks) {
  LocalExchange ex(ranks);
  std::vector<RenderResult> out(ranks);
  std::vector<std::thread> procs;
  for (int r = 0; r < ranks; ++r)
    procs.emplace_back([&, r] {
      PhotonSettings mine = ps;
      mine.share.rank = r;
      mine.share.ranks = ranks;
      mine.share.allgather = [&ex, r](const std::string& bytes) { return ex.allgather(r, bytes); };
      out[r] = renderPhotons(scene, mine);
    });
  for (auto& t : procs) t.join();
  return out;
}

bool samePhoton(const Photon& a, const Photon& b) {
  auto eq = [](const Vec3& u, const Vec3& v) { return u.x == v.x && u.y == v.y && u.z == v.z; };
  return eq(a.r, b.r) && eq(a.dir, b.dir) && eq(a.normal, b.normal) && a.power == b.power &&
         a.wavelength == b.wavelength && a.object == b.object && a.diffuseBounces == b.diffuseBounces &&
         a.viaSpecular == b.viaSpecular && a.index == b.index;
}

void requireSame(const RenderResult& a, const RenderResult& b) {
  REQUIRE(a.receivers.size() == b.receivers.size());
  for (std::size_t k = 0; k < a.receivers.size(); ++k) {
    const ReceiverImage &x = a.receivers[k], &y = b.receivers[k];
    CHECK(x.irradiance == y.irradiance);
    CHECK(x.illuminance == y.illuminance);
    CHECK(x.sigma == y.sigma);
    CHECK(x.power == y.power);
    CHECK(x.powerOnGrid == y.powerOnGrid);
    CHECK(x.hits == y.hits);
  }
  REQUIRE(a.budgets.size() == b.budgets.size());
  for (std::size_t k = 0; k < a.budgets.size(); ++k) {
    const EnergyBudget &x = a.budgets[k], &y = b.budgets[k];
    CHECK(x.photons == y.photons);
    CHECK(x.emitted == y.emitted);
    CHECK(x.received == y.received);
    CHECK(x.absorbedSurfaces == y.absorbedSurfaces);
    CHECK(x.absorbedMedia == y.absorbedMedia);
    CHECK(x.escaped == y.escaped);
    CHECK(x.terminated == y.terminated);
    CHECK(x.rouletteKilled == y.rouletteKilled);
    CHECK(x.rouletteGained == y.rouletteGained);
  }
  CHECK(a.stats.photons == b.stats.photons);
  CHECK(a.stats.traces == b.stats.traces);
  CHECK(a.stats.steps == b.stats.steps);
  CHECK(a.stats.surfaceEvents == b.stats.surfaceEvents);
  CHECK(a.stats.storedPhotons == b.stats.storedPhotons);
  for (int k = 0; k < kTerminationCount; ++k) CHECK(a.stats.reasons[k] == b.stats.reasons[k]);
  REQUIRE(a.photons.size() == b.photons.size());
  std::size_t differing = 0;
  for (std::size_t k = 0; k < a.photons.size(); ++k) differing += !samePhoton(a.photons[k], b.photons[k]);
  CHECK(differing == 0);
}

}  // namespace

TEST_CASE("photon runs split over processes equal the one-process run bitwise", "[light][share]") {
  // Fresnel branching and absorption at surfaces (receivers), and a camera scene whose diffuse
  // surfaces store photons (the photon maps' input, in index order).
  const char* scenes[] = {GRIN_DATA_DIR "/scenes/stepped_fiber_led.json", GRIN_DATA_DIR "/scenes/luneburg_camera.json"};
  for (const char* file : scenes) {
    const Scene scene = loadScene(file);
    PhotonSettings ps;
    ps.photons = 12000;  // 12 batches: several rounds for 2 and 3 processes
    ps.seed = 7;
    ps.threads = 1;
    ps.storePhotons = true;
    const RenderResult one = renderPhotons(scene, ps);
    REQUIRE(one.stats.photons == 12000);
    for (int ranks : {2, 3}) {
      for (int threads : {1, 2}) {
        INFO(file << ": " << ranks << " processes x " << threads << " threads");
        ps.threads = threads;
        const auto split = runSplit(scene, ps, ranks);
        for (const RenderResult& r : split) requireSame(one, r);
      }
    }
  }
}

TEST_CASE("a fault on one process of a split photon run stops every process with its message", "[light][share]") {
  const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/fiber_led.json");
  PhotonSettings ps;
  ps.photons = 4000;
  ps.threads = 1;
  ps.share.rank = 0;
  ps.share.ranks = 2;
  // Process 1 reports an exception while tracing (its message in the round's exchange).
  ps.share.allgather = [](const std::string& mine) {
    return std::vector<std::string>{mine, std::string(1, '\1') + "scene.json: out of memory"};
  };
  try {
    renderPhotons(scene, ps);
    FAIL("no error");
  } catch (const Error& e) {
    CHECK(std::string(e.what()) == "process 1: scene.json: out of memory");
  }
  // A process that sends nothing (a broken exchange) is a fault too, not a silent zero.
  ps.share.allgather = [](const std::string& mine) { return std::vector<std::string>{mine, std::string()}; };
  CHECK_THROWS_AS(renderPhotons(scene, ps), Error);
}
