// Photon runs and camera images split over processes (ProcessShare, the hook apps/parallel.cpp
// fills with MPI), simulated in one process: R "processes" are threads that swap their bytes
// through memory. Whatever R and the threads, the one-process result must come out bitwise:
// images, noise, budgets, counts and the stored photons in index order, on every process when
// the batch sums are allgathered, on rank 0 when they are gathered there (the stored photons
// still on every process); a camera's image and figures on rank 0, its pixels traced by tiles
// over the processes. A fault reported by one process must stop all of them with its message.
#include <catch2/catch.hpp>

#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdint>
#include <condition_variable>
#include <cstring>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "grin/error.h"
#include "grin/light/camera.h"
#include "grin/light/photon_tracer.h"
#include "grin/light/scene_lights.h"
#include "grin/random.h"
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
  /// MPI_Gatherv to rank 0: the others get nothing.
  std::vector<std::string> gather(int rank, const std::string& mine) {
    auto all = allgather(rank, mine);
    if (rank != 0) all.clear();
    return all;
  }
  ProcessShare share(int rank, bool toRoot) {
    ProcessShare s;
    s.rank = rank;
    s.ranks = static_cast<int>(mSlots.size());
    s.allgather = [this, rank](const std::string& bytes) { return allgather(rank, bytes); };
    if (toRoot) s.gather = [this, rank](const std::string& bytes) { return gather(rank, bytes); };
    return s;
  }

 private:
  std::mutex mMutex;
  std::condition_variable mWake;
  std::vector<std::string> mSlots, mResult;
  int mArrived = 0;
  std::uint64_t mRound = 0;
};

std::vector<RenderResult> runSplit(const Scene& scene, PhotonSettings ps, int ranks, bool toRoot) {
  LocalExchange ex(ranks);
  std::vector<RenderResult> out(ranks);
  std::vector<std::thread> procs;
  for (int r = 0; r < ranks; ++r)
    procs.emplace_back([&, r] {
      PhotonSettings mine = ps;
      mine.share = ex.share(r, toRoot);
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

void requireSamePhotons(const RenderResult& a, const RenderResult& b) {
  REQUIRE(a.photons.size() == b.photons.size());
  std::size_t differing = 0;
  for (std::size_t k = 0; k < a.photons.size(); ++k) differing += !samePhoton(a.photons[k], b.photons[k]);
  CHECK(differing == 0);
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
  requireSamePhotons(a, b);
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
        ps.threads = threads;
        {
          INFO(file << ": " << ranks << " processes x " << threads << " threads, sums to all");
          const auto split = runSplit(scene, ps, ranks, false);
          for (const RenderResult& r : split) requireSame(one, r);
        }
        INFO(file << ": " << ranks << " processes x " << threads << " threads, sums to rank 0");
        const auto split = runSplit(scene, ps, ranks, true);
        requireSame(one, split[0]);
        for (int r = 1; r < ranks; ++r) {
          // The other processes hold the stored photons (camera maps) and no sums at all.
          requireSamePhotons(one, split[r]);
          CHECK(split[r].stats.photons == 0);
          CHECK(split[r].total().emitted == 0);
          for (const ReceiverImage& img : split[r].receivers)
            CHECK(std::all_of(img.irradiance.begin(), img.irradiance.end(), [](double v) { return v == 0; }));
        }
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

namespace {
void requireSameImage(const CameraImage& a, const CameraImage& b) {
  for (int k = 0; k < kImageParts; ++k) {
    CHECK(a.parts[k] == b.parts[k]);
    CHECK(a.photonSigma[k] == b.photonSigma[k]);
    const PartConvergence &x = a.convergence[k], &y = b.convergence[k];
    CHECK(x.photonMap == y.photonMap);
    CHECK(x.mean == y.mean);
    CHECK(x.noisePhotons == y.noisePhotons);
    CHECK(x.noiseSamples == y.noiseSamples);
    CHECK(x.points == y.points);
    CHECK(x.radiusMin == y.radiusMin);
    CHECK(x.radiusMedian == y.radiusMedian);
    CHECK(x.radiusMax == y.radiusMax);
    CHECK(x.footprintRatio == y.footprintRatio);
    CHECK(x.largeRadiusFraction == y.largeRadiusFraction);
  }
  CHECK(a.eyePaths == b.eyePaths);
  CHECK(a.diffuseHits == b.diffuseHits);
  CHECK(a.shadowRays == b.shadowRays);
  CHECK(a.mapLookups == b.mapLookups);
  CHECK(a.droppedPaths == b.droppedPaths);
  CHECK(a.passes == b.passes);
  CHECK(a.stopReason == b.stopReason);
  CHECK(a.passMapPhotons == b.passMapPhotons);
}
}  // namespace

TEST_CASE("camera pixels split by tiles over processes give the one-process image bitwise", "[camera][share]") {
  // The Luneburg lens on a floor at 40 x 30 pixels (6 tiles): curved eye paths, shadow rays,
  // the photon maps read through the lens. Progressive passes stopped by the quality test (its
  // sums over the pixels formed by tiles), and k-nearest estimates from one map.
  const Scene scene = loadScene(GRIN_DATA_DIR "/../tests/data/mpi_camera.json");
  const Camera& cam = scene.cameras.at(0);
  REQUIRE(cam.width > 2 * kCameraTile);
  const RenderInputs in = cameraInputs(scene);
  ProgressiveSettings prog = scene.progressive;
  prog.passes = 0;
  prog.quality = 0.3;
  prog.minPasses = 2;
  prog.maxPasses = 5;
  auto pass = [&scene](const ProcessShare& share, int threads) {
    return [&scene, share, threads](int i) {
      PhotonSettings p;
      p.photons = 3000;
      p.threads = threads;
      p.seed = mix64(11 + static_cast<std::uint64_t>(i));
      p.share = share;
      return renderPhotons(scene, p).photons;
    };
  };
  RenderSettings s = scene.cameraSettings;
  s.seed = 5;
  s.threads = 1;
  const CameraImage progressive = renderCameraProgressive(cam, in, s, prog, pass(ProcessShare(), 1));
  PhotonSettings p;
  p.photons = 6000;
  p.seed = 9;
  const PhotonList photons = renderPhotons(scene, p).photons;
  const PhotonMaps maps = PhotonMaps::build(photons);
  RenderInputs withMaps = in;
  withMaps.maps = &maps;
  const CameraImage nearest = renderCamera(cam, withMaps, s);
  REQUIRE(progressive.passes >= 2);
  for (int ranks : {2, 3}) {
    for (int threads : {1, 2}) {
      INFO(ranks << " processes x " << threads << " threads");
      LocalExchange ex(ranks);
      std::vector<CameraImage> a(ranks), b(ranks);
      std::vector<std::thread> procs;
      for (int r = 0; r < ranks; ++r)
        procs.emplace_back([&, r] {
          RenderSettings mine = s;
          mine.threads = threads;
          mine.share = ex.share(r, true);
          a[r] = renderCameraProgressive(cam, in, mine, prog, pass(mine.share, threads));
          b[r] = renderCamera(cam, withMaps, mine);
        });
      for (auto& t : procs) t.join();
      requireSameImage(progressive, a[0]);
      requireSameImage(nearest, b[0]);
      // Every process ran the same passes and traced its own tiles only.
      for (int r = 1; r < ranks; ++r) {
        CHECK(a[r].passes == progressive.passes);
        CHECK(a[r].eyePaths == progressive.eyePaths);  // summed over the processes
        std::size_t traced = 0;
        for (double v : a[r].parts[DirectLight]) traced += v != 0;
        CHECK(traced < a[r].parts[DirectLight].size());
      }
    }
  }
}

TEST_CASE("a message longer than what a round sends is an error, not a loop that never ends", "[light][share]") {
  // With a gather the allgather carries the status byte alone (no photons stored): a second
  // byte was never consumed, and the reader waited for it to be read for ever. Run apart, with
  // an alarm, so that a regression fails instead of hanging the suite.
  const pid_t child = ::fork();
  REQUIRE(child >= 0);
  if (child == 0) {
    ::alarm(60);
    int code = 4;
    try {
      const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/fiber_led.json");
      PhotonSettings ps;
      ps.photons = 2000;
      ps.threads = 1;
      ps.storePhotons = false;
      ps.share.rank = 0;
      ps.share.ranks = 2;
      ps.share.allgather = [](const std::string& mine) { return std::vector<std::string>{mine, std::string(2, '\0')}; };
      ps.share.gather = [](const std::string& mine) { return std::vector<std::string>{mine, mine}; };
      renderPhotons(scene, ps);
      code = 5;  // accepted
    } catch (const Error& e) {
      code = std::string(e.what()).find("process 1 sent 2 bytes") != std::string::npos ? 0 : 6;
    } catch (...) {
    }
    ::_exit(code);
  }
  int status = 0;
  REQUIRE(::waitpid(child, &status, 0) == child);
  REQUIRE(WIFEXITED(status));  // not killed by the alarm
  CHECK(WEXITSTATUS(status) == 0);
}

TEST_CASE("a photon count beyond kMaxPhotons is refused, not overflowed into one photon", "[light][errors]") {
  const Scene scene = loadScene(GRIN_DATA_DIR "/scenes/fiber_led.json");
  PhotonSettings ps;
  ps.photons = INT64_MAX;
  CHECK_THROWS_WITH(renderPhotons(scene, ps), Catch::Contains("photons: must be between 1 and 1000000000000000"));
}
