#include "grin/light/photon_tracer.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_pipeline.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <memory>

#include "grin/error.h"
#include "grin/geometry/geometry.h"
#include "grin/surface.h"

namespace grin {
namespace {

constexpr std::int64_t kBatch = 1024;  ///< photons summed together before the ordered reduction

/// A wavelength group as traced: one path carries the power of all its wavelengths.
struct Group {
  double wavelength = 550;  ///< the one traced
  double fraction = 0;      ///< of the source's power
  double luminous = 0;      ///< lm per W of the group's power (683 times mean V)
};

struct SourcePlan {
  std::int64_t first = 0, count = 0;
  double photonPower = 0;  ///< watts per photon, all wavelengths
  std::vector<Group> groups;
};

/// A photon's deposit on a receiver pixel.
struct Deposit {
  std::uint64_t pixel;
  double w, lum;
};

/// A batch's sums on one receiver pixel: each starts at 0.0 and adds the batch's deposits on the
/// pixel in photon order, as a dense image of the batch would.
struct PixelSums {
  std::uint64_t pixel;
  double sum, sum2, lum;
};

/// Sums of one batch (or of the whole run): per receiver pixel sums, budgets, photons
/// met diffuse surfaces (for the photon maps), and counts. The run's sum holds dense images; a
/// batch holds only the pixels its photons reached (deposits while it is traced, then
/// `fold()`ed into per-pixel sums), so its memory is that of its photons, not of the images.
struct Tally {
  std::vector<std::vector<double>> sum, sum2, lum;  ///< dense (the run's sum)
  std::vector<std::vector<Deposit>> deposits;       ///< a batch, while traced
  std::vector<std::vector<PixelSums>> pixels;       ///< a batch, folded: pixels ascending
  std::vector<double> power, powerOnGrid;
  std::vector<std::int64_t> hits;
  std::vector<EnergyBudget> budgets;
  PhotonList photons;
  PhotonStats stats;

  Tally(const Scene& scene, bool dense) {
    const std::size_t nr = scene.receivers.size();
    if (dense) {
      for (const auto& r : scene.receivers) {
        const std::size_t n = std::size_t(r.nx) * r.ny;
        sum.emplace_back(n, 0.0);
        sum2.emplace_back(n, 0.0);
        lum.emplace_back(n, 0.0);
      }
    } else {
      deposits.resize(nr);
      pixels.resize(nr);
    }
    power.assign(nr, 0.0);
    powerOnGrid.assign(nr, 0.0);
    hits.assign(nr, 0);
    budgets.resize(scene.sources.size());
  }
  /// Turns the deposits into per-pixel sums (a stable sort keeps each pixel's photon order).
  void fold() {
    for (std::size_t k = 0; k < deposits.size(); ++k) {
      auto& d = deposits[k];
      std::stable_sort(d.begin(), d.end(), [](const Deposit& a, const Deposit& b) { return a.pixel < b.pixel; });
      auto& out = pixels[k];
      out.clear();
      for (std::size_t i = 0; i < d.size();) {
        PixelSums ps{d[i].pixel, 0.0, 0.0, 0.0};
        for (; i < d.size() && d[i].pixel == ps.pixel; ++i) {
          ps.sum += d[i].w;
          ps.sum2 += d[i].w * d[i].w;
          ps.lum += d[i].lum;
        }
        out.push_back(ps);
      }
      d.clear();
      d.shrink_to_fit();
    }
  }
  /// Adds a folded batch: its untouched pixels would add +0.0, which changes no sum, so the
  /// result is bitwise that of adding the batch's dense images.
  void add(const Tally& o) {
    for (std::size_t k = 0; k < sum.size(); ++k) {
      for (const PixelSums& ps : o.pixels[k]) {
        sum[k][ps.pixel] += ps.sum;
        sum2[k][ps.pixel] += ps.sum2;
        lum[k][ps.pixel] += ps.lum;
      }
      power[k] += o.power[k];
      powerOnGrid[k] += o.powerOnGrid[k];
      hits[k] += o.hits[k];
    }
    for (std::size_t k = 0; k < budgets.size(); ++k) budgets[k].add(o.budgets[k]);
    photons.insert(photons.end(), o.photons.begin(), o.photons.end());
    stats.photons += o.stats.photons;
    stats.traces += o.stats.traces;
    stats.steps += o.stats.steps;
    stats.straightSegments += o.stats.straightSegments;
    stats.surfaceEvents += o.stats.surfaceEvents;
    stats.mediumMismatches += o.stats.mediumMismatches;
    stats.evaluations += o.stats.evaluations;
    for (int k = 0; k < kTerminationCount; ++k) stats.reasons[k] += o.stats.reasons[k];
  }
};

/// Everything a photon needs that does not change between photons.
class PhotonRun {
 public:
  PhotonRun(const Scene& scene, const PhotonSettings& settings, bool record)
      : mScene(scene), mSet(settings), mTracer(scene.world(), scene.bounds, traceSettings(scene, record)) {
    if (scene.sources.empty()) throw Error(scene.file + ": /sources: the scene has no light sources");
    if (settings.photons < 1 || settings.photons > kMaxPhotons)
      throw Error("photons: must be between 1 and " + std::to_string(kMaxPhotons) + " (1e15), got " +
                  std::to_string(settings.photons));
    const auto counts = photonsPerSource(scene, settings.photons);
    std::int64_t first = 0;
    for (std::size_t s = 0; s < scene.sources.size(); ++s) {
      const LightSource& src = scene.sources[s];
      SourcePlan plan;
      plan.first = first;
      plan.count = counts[s];
      plan.photonPower = src.power / double(counts[s]);
      for (const auto& g : sourceWavelengthGroups(scene, src)) {
        Group gr;
        gr.wavelength = src.spectrum.wavelengths[g.front()];
        double v = 0;
        for (std::size_t k : g) {
          gr.fraction += src.spectrum.weights[k];
          v += src.spectrum.weights[k] * photopicV(src.spectrum.wavelengths[k]);
        }
        gr.luminous = gr.fraction > 0 ? kLumensPerWatt * v / gr.fraction : 0.0;
        plan.groups.push_back(gr);
      }
      first += counts[s];
      mPlans.push_back(plan);
    }
    mTotal = first;
    const std::size_t nObj = scene.geometry ? scene.geometry->objects().size() : 0;
    mReceiverOf.assign(nObj, -1);
    for (std::size_t k = 0; k < scene.receivers.size(); ++k)
      mReceiverOf[scene.receivers[k].object] = static_cast<int>(k);
    mAbsorption = scene.absorption;
    mAbsorption.resize(scene.media.size(), 0.0);
    const double u = scene.unitMeters;
    for (const auto& r : scene.receivers) mPixelArea.push_back(r.pixelWidth() * r.pixelHeight() * u * u);
  }

  static TraceSettings traceSettings(const Scene& scene, bool record) {
    TraceSettings t = scene.settings;
    t.record = record;
    return t;
  }

  std::int64_t total() const { return mTotal; }
  /// What the tracer builds on its first photon, built now (Tracer::prepare).
  void prepare() const { mTracer.prepare(); }
  double pixelArea(std::size_t k) const { return mPixelArea[k]; }
  const std::vector<SourcePlan>& plans() const { return mPlans; }
  int sourceOf(std::int64_t i) const {
    int s = 0;
    while (s + 1 < int(mPlans.size()) && i >= mPlans[s + 1].first) ++s;
    return s;
  }

  /// Traces photon i (every wavelength group) into `t`; returns the first group's path.
  RayPath photon(std::int64_t i, Tally& t, bool onlyFirstGroup = false) const {
    const int s = sourceOf(i);
    const LightSource& src = mScene.sources[s];
    const SourcePlan& plan = mPlans[s];
    CounterRng rng(mSet.seed, static_cast<std::uint64_t>(i));
    const EmittedRay ray = src.emit(rng);
    EnergyBudget& bud = t.budgets[s];
    bud.photons += 1;
    bud.emitted += plan.photonPower;
    ++t.stats.photons;
    RayPath first;
    for (std::size_t g = 0; g < plan.groups.size(); ++g) {
      const Group& gr = plan.groups[g];
      CounterRng branch = g == 0 ? rng : CounterRng(mix64(mSet.seed) + g, static_cast<std::uint64_t>(i));
      RayPath p = traceGroup(i, ray, gr, plan.photonPower * gr.fraction, branch, bud, t);
      if (g == 0) first = std::move(p);
      if (onlyFirstGroup) break;
    }
    return first;
  }

 private:
  RayPath traceGroup(std::int64_t index, const EmittedRay& ray, const Group& gr, double w0,
                     CounterRng& rng, EnergyBudget& bud, Tally& t) const {
    double w = w0;
    double lastS = 0;
    Vec3 lastPoint = ray.origin;
    bool via = false, accounted = false;
    int bounces = 0;
    const double wMin = mSet.rouletteThreshold * w0;

    // Beer-Lambert over the stretch since the last event, and whether it was curved.
    auto travel = [&](int medium, double s, const Vec3& point) {
      const double ds = s - lastS;
      const double a = mAbsorption[medium];
      if (a > 0 && ds > 0) {
        const double f = std::exp(-a * ds);
        bud.absorbedMedia += w * (1 - f);
        w *= f;
      }
      if (!via) {  // (once set, only a diffuse bounce clears it: no chord needed)
        const double chord = norm(point - lastPoint);
        if (ds > chord * (1 + 1e-9) + 1e-12 * mScene.bounds.diagonal()) via = true;
      }
      lastS = s;
      lastPoint = point;
    };

    auto handler = [&](const SurfaceInteraction& hit) -> SurfaceDecision {
      SurfaceDecision d;
      travel(hit.mediumFrom, hit.state.s, hit.point);
      auto stop = [&](Termination why, SurfaceEvent ev) {
        d.action = SurfaceAction::Stop;
        d.reason = why;
        d.event = ev;
        accounted = true;
        return d;
      };
      if (wMin > 0 && w < wMin) {
        // Russian roulette on a photon dimmed by absorption.
        const double p = w / wMin;
        if (rng.uniform() < p) {
          bud.rouletteGained += wMin - w;
          w = wMin;
        } else {
          bud.rouletteKilled += w;
          w = 0;
          return stop(Termination::HitAbsorber, SurfaceEvent::Absorbed);
        }
      }
      // The surface's physics (surfaceBranches); the rule here: a draw by weight, each branch
      // followed at full power (energy-exact).
      const SurfaceBranches branches = surfaceBranches(hit);
      if (branches.specular()) {  // a mirror or a dielectric: one direction computed, the drawn one's
        if (hit.object->kind == SurfaceKind::Mirror || hit.n1 != hit.n2) via = true;
        return branches.drawn(rng);
      }
      const SurfaceBranch first = branches.branch(0);  // the one branch: absorbed, received, diffuse
      switch (first.event) {
        case SurfaceEvent::Absorbed:
          bud.absorbedSurfaces += w;
          return stop(Termination::HitAbsorber, SurfaceEvent::Absorbed);
        case SurfaceEvent::Received: {
          bud.received += w;
          const int k = mReceiverOf[hit.objectIndex];
          if (k >= 0) {
            t.power[k] += w;
            ++t.hits[k];
            const long px = mScene.receivers[k].pixelOf(hit.point);
            if (px >= 0) {
              t.powerOnGrid[k] += w;
              t.deposits[k].push_back({static_cast<std::uint64_t>(px), w, w * gr.luminous});
            }
          }
          return stop(Termination::HitReceiver, SurfaceEvent::Received);
        }
        case SurfaceEvent::Diffuse: {
          if (mSet.storePhotons && (mSet.storeDirect || bounces > 0 || via)) {
            Photon ph;
            ph.r = hit.point;
            ph.dir = hit.direction;
            ph.normal = hit.normal;
            ph.power = w;
            ph.wavelength = gr.wavelength;
            ph.object = hit.objectIndex;
            ph.diffuseBounces = bounces;
            ph.viaSpecular = via;
            ph.index = static_cast<std::uint64_t>(index);
            t.photons.push_back(ph);
          }
          if (bounces >= mSet.maxDiffuseBounces) {
            bud.terminated += w;
            return stop(Termination::HitDiffuse, SurfaceEvent::Diffuse);
          }
          if (!(rng.uniform() < first.weight)) {  // the albedo
            bud.absorbedSurfaces += w;
            return stop(Termination::HitDiffuse, SurfaceEvent::Diffuse);
          }
          ++bounces;
          via = false;
          // Cosine-weighted about the normal facing the arriving side.
          Vec3 a, b;
          orthonormalBasis(hit.normal, a, b);
          const double r2 = rng.uniform(), phi = 2 * kPi * rng.uniform();
          const double sinT = std::sqrt(r2), cosT = std::sqrt(std::fmax(0.0, 1 - r2));
          d.action = SurfaceAction::Reflect;
          d.event = SurfaceEvent::Diffuse;
          d.direction = hit.normal * cosT + a * (sinT * std::cos(phi)) + b * (sinT * std::sin(phi));
          return d;
        }
        default:
          break;
      }
      return d;
    };

    Seed seed{ray.origin, ray.direction, gr.wavelength};
    RayPath path = mTracer.trace(seed, handler);
    if (!accounted) {
      travel(path.endMedium, path.end.s, path.end.r);
      if (path.reason == Termination::LeftBox) bud.escaped += w;
      else bud.terminated += w;
    }
    ++t.stats.traces;
    t.stats.steps += path.steps;
    t.stats.straightSegments += path.straightSegments;
    t.stats.surfaceEvents += path.surfaceEvents;
    t.stats.mediumMismatches += path.mediumMismatches;
    t.stats.evaluations += path.evaluations;
    ++t.stats.reasons[static_cast<int>(path.reason)];
    return path;
  }

  const Scene& mScene;
  PhotonSettings mSet;
  Tracer mTracer;
  std::vector<SourcePlan> mPlans;
  std::int64_t mTotal = 0;
  std::vector<int> mReceiverOf;
  std::vector<double> mAbsorption, mPixelArea;

};

}  // namespace

void EnergyBudget::add(const EnergyBudget& o) {
  photons += o.photons;
  emitted += o.emitted;
  received += o.received;
  absorbedSurfaces += o.absorbedSurfaces;
  absorbedMedia += o.absorbedMedia;
  escaped += o.escaped;
  terminated += o.terminated;
  rouletteKilled += o.rouletteKilled;
  rouletteGained += o.rouletteGained;
}

EnergyBudget RenderResult::total() const {
  EnergyBudget t;
  t.source = "all";
  for (const auto& b : budgets) t.add(b);
  return t;
}

std::vector<std::int64_t> photonsPerSource(const Scene& scene, std::int64_t total) {
  double sum = 0;
  for (const auto& s : scene.sources) sum += s.power;
  std::vector<std::int64_t> out;
  for (const auto& s : scene.sources)
    out.push_back(std::max<std::int64_t>(
        1, std::llround(double(total) * (sum > 0 ? s.power / sum : 1.0 / scene.sources.size()))));
  return out;
}

std::vector<std::vector<std::size_t>> sourceWavelengthGroups(const Scene& scene,
                                                             const LightSource& source) {
  const auto& wl = source.spectrum.wavelengths;
  // Label each wavelength by its group in every medium; equal labels share a path.
  std::vector<std::vector<std::size_t>> labels(wl.size());
  for (const auto& m : scene.media) {
    const auto groups = m->wavelengthGroups(wl);
    std::vector<std::size_t> label(wl.size(), 0);
    for (std::size_t g = 0; g < groups.size(); ++g)
      for (std::size_t k : groups[g]) label[k] = g;
    for (std::size_t k = 0; k < wl.size(); ++k) labels[k].push_back(label[k]);
  }
  std::map<std::vector<std::size_t>, std::vector<std::size_t>> by;
  std::vector<std::vector<std::size_t>> order;
  for (std::size_t k = 0; k < wl.size(); ++k) by[labels[k]].push_back(k);
  for (auto& [key, v] : by) order.push_back(v);
  std::sort(order.begin(), order.end());
  return order;
}

namespace {
double tallyImageBytes(const Scene& scene) {
  double b = 0;
  for (const auto& r : scene.receivers) b += 3.0 * sizeof(double) * double(r.nx) * double(r.ny);
  return b;
}

/// Batches in flight: 4 a thread (a batch holds its photons' deposits, not images).
std::int64_t photonWave(int concurrency) { return 4 * std::int64_t(std::max(1, concurrency)); }
}  // namespace

double renderPhotonsImageBytes(const Scene& scene, int /*threads*/) {
  // The running sum and the images handed out; batches in flight hold only their deposits.
  return 2.0 * tallyImageBytes(scene);
}

namespace {
/// Traces batches [lo, hi) on `arena` and hands each batch's tally to `consume` in batch order.
/// Batches are traced in parallel and added in batch order as they come (a pipeline, not waves
/// with a barrier each: no thread waits for the slowest batch of a wave), so the sums do not
/// depend on the threads. At most `tokens` batches are in flight (photonWave).
///
/// The batches' tallies are held here, not by the pipeline: when a run is stopped (a fault, a
/// cancelled progress callback), TBB drops the items in flight without destroying them, so a
/// tally handed between the filters leaked (LeakSanitizer, in a receiver run aborted from VTK).
/// Batches enter and leave in order and at most `tokens` are alive, so batch b's slot b % tokens
/// is its own until it has been consumed.
template <class Consume>
void runBatches(const PhotonRun& run, const Scene& scene, tbb::task_arena& arena, std::size_t tokens,
                std::int64_t lo, std::int64_t hi, Consume&& consume) {
  const std::int64_t total = run.total();
  std::int64_t nextBatch = lo;
  std::vector<std::unique_ptr<Tally>> slots(tokens);
  auto slotOf = [&](std::int64_t b) -> std::unique_ptr<Tally>& {
    return slots[static_cast<std::size_t>(b) % tokens];
  };
  arena.execute([&] {
    tbb::parallel_pipeline(
        tokens,
        tbb::make_filter<void, std::int64_t>(tbb::filter_mode::serial_in_order,
                                             [&](tbb::flow_control& fc) -> std::int64_t {
                                               if (nextBatch >= hi) { fc.stop(); return 0; }
                                               return nextBatch++;
                                             }) &
            tbb::make_filter<std::int64_t, std::int64_t>(
                tbb::filter_mode::parallel,
                [&](std::int64_t b) {
                  auto part = std::make_unique<Tally>(scene, false);
                  const std::int64_t first = b * kBatch, last = std::min(total, first + kBatch);
                  for (std::int64_t i = first; i < last; ++i) run.photon(i, *part);
                  part->fold();
                  slotOf(b) = std::move(part);
                  return b;
                }) &
            tbb::make_filter<std::int64_t, void>(tbb::filter_mode::serial_in_order, [&](std::int64_t b) {
              std::unique_ptr<Tally>& part = slotOf(b);
              consume(*part);
              part.reset();
            }));
  });
}

// Runs split over processes (PhotonShare) --------------------------------------------------------
// A batch's sums travel packed: per receiver its totals and only the pixels it touched (adding
// the untouched ones' +0.0 changes no sum, so the sparse sum is bitwise the dense one), then the
// budgets and the counts; its stored photons travel apart (as bytes: the processes run the same
// build), since every process needs those (camera maps) and only rank 0 the sums.

void packSums(const Tally& t, std::string& b) {
  for (std::size_t k = 0; k < t.pixels.size(); ++k) {
    putBytes(b, t.power[k]);
    putBytes(b, t.powerOnGrid[k]);
    putBytes(b, t.hits[k]);
    std::uint64_t touched = 0;
    for (const PixelSums& ps : t.pixels[k]) touched += ps.sum != 0 || ps.sum2 != 0 || ps.lum != 0;
    putBytes(b, touched);
    for (const PixelSums& ps : t.pixels[k])
      if (ps.sum != 0 || ps.sum2 != 0 || ps.lum != 0) {
        putBytes(b, ps.pixel);
        putBytes(b, ps.sum);
        putBytes(b, ps.sum2);
        putBytes(b, ps.lum);
      }
  }
  for (const EnergyBudget& e : t.budgets) {
    putBytes(b, e.photons);
    for (double v : {e.emitted, e.received, e.absorbedSurfaces, e.absorbedMedia, e.escaped, e.terminated,
                     e.rouletteKilled, e.rouletteGained})
      putBytes(b, v);
  }
  const PhotonStats& s = t.stats;
  for (std::int64_t v : {s.photons, s.traces, s.steps, s.straightSegments, s.surfaceEvents,
                         s.mediumMismatches, s.evaluations})
    putBytes(b, v);
  for (int k = 0; k < kTerminationCount; ++k) putBytes(b, s.reasons[k]);
}

void packPhotons(const Tally& t, std::string& b) {
  putBytes(b, static_cast<std::uint64_t>(t.photons.size()));
  b.append(reinterpret_cast<const char*>(t.photons.data()), t.photons.size() * sizeof(Photon));
}

/// Adds a batch's packed sums to `sum` with the same operations, in the same order, as Tally::add.
void addSums(ByteReader& in, Tally& sum) {
  for (std::size_t k = 0; k < sum.sum.size(); ++k) {
    sum.power[k] += in.get<double>();
    sum.powerOnGrid[k] += in.get<double>();
    sum.hits[k] += in.get<std::int64_t>();
    const auto touched = in.get<std::uint64_t>();
    for (std::uint64_t j = 0; j < touched; ++j) {
      const auto p = in.get<std::uint64_t>();
      if (p >= sum.sum[k].size()) throw Error("photon exchange: a pixel beyond the receiver");
      sum.sum[k][p] += in.get<double>();
      sum.sum2[k][p] += in.get<double>();
      sum.lum[k][p] += in.get<double>();
    }
  }
  for (EnergyBudget& e : sum.budgets) {
    EnergyBudget o;
    o.photons = in.get<std::int64_t>();
    for (double* v : {&o.emitted, &o.received, &o.absorbedSurfaces, &o.absorbedMedia, &o.escaped,
                      &o.terminated, &o.rouletteKilled, &o.rouletteGained})
      *v = in.get<double>();
    e.add(o);
  }
  PhotonStats& s = sum.stats;
  for (std::int64_t* v : {&s.photons, &s.traces, &s.steps, &s.straightSegments, &s.surfaceEvents,
                          &s.mediumMismatches, &s.evaluations})
    *v += in.get<std::int64_t>();
  for (int k = 0; k < kTerminationCount; ++k) s.reasons[k] += in.get<std::int64_t>();
}

/// Appends a batch's packed photons to `sum.photons`.
void addPhotons(ByteReader& in, Tally& sum) {
  const auto n = in.get<std::uint64_t>();
  if (n > (in.b.size() - in.at) / sizeof(Photon)) throw Error("photon exchange: a truncated message");
  if (n == 0) return;  // (an empty vector's data() may be null: no memcpy from or to it)
  const std::size_t old = sum.photons.size();
  sum.photons.resize(old + n);
  std::memcpy(static_cast<void*>(sum.photons.data() + old), in.b.data() + in.at, n * sizeof(Photon));
  in.at += n * sizeof(Photon);
}

/// The run of one process among `share.ranks`: in each round, rank r traces the r-th chunk of
/// the round's batches. The chunks travel in rank order, i.e. in batch order: first (allgather)
/// a status byte (or a fault's message) and, where photons are stored, the batches' photons,
/// which every process appends; then the batches' sums, which rank 0 adds (gather; or every
/// process, through the allgather, when the share has no gather).
void runShared(const PhotonRun& run, const Scene& scene, const PhotonSettings& settings,
               tbb::task_arena& arena, std::size_t tokens, Tally& sum) {
  const PhotonShare& share = settings.share;
  if (!share.allgather) throw Error("photon run over " + std::to_string(share.ranks) + " processes: no exchange");
  const bool toRoot = static_cast<bool>(share.gather);  // sums to rank 0 only
  const bool photons = settings.storePhotons;
  const std::int64_t total = run.total(), batches = (total + kBatch - 1) / kBatch, ranks = share.ranks;
  // About 4 rounds for balance, at most 64 batches a process a round (bounded messages).
  const std::int64_t chunk = std::clamp<std::int64_t>((batches + 4 * ranks - 1) / (4 * ranks), 1, 64);
  auto checkCount = [&](const std::vector<std::string>& all) {
    if (all.size() != std::size_t(ranks))
      throw Error("photon exchange: messages of " + std::to_string(all.size()) + " processes, not " + std::to_string(ranks));
  };
  for (std::int64_t base = 0; base < batches; base += chunk * ranks) {
    const std::int64_t lo = std::min(batches, base + share.rank * chunk), hi = std::min(batches, lo + chunk);
    std::string mine(1, '\0'), sums;
    try {
      runBatches(run, scene, arena, tokens, lo, hi, [&](const Tally& part) {
        if (!toRoot) packSums(part, mine);
        else packSums(part, sums);
        if (photons) packPhotons(part, mine);
      });
    } catch (const std::exception& e) {
      mine = std::string(1, '\1') + e.what();  // every process learns of it in this round
    }
    const std::vector<std::string> all = share.allgather(mine);
    checkCount(all);
    for (std::size_t r = 0; r < all.size(); ++r)
      if (all[r].empty() || all[r][0] != '\0')
        throw Error("process " + std::to_string(r) + ": " + (all[r].empty() ? std::string("no message") : all[r].substr(1)));
    for (std::size_t r = 0; r < all.size(); ++r) {
      const std::string& m = all[r];
      ByteReader in{m, 1};
      // Nothing but the status byte travels here when the sums go to rank 0 and no photons are
      // stored: anything more is not a message of this run (and would never be consumed).
      if (toRoot && !photons && m.size() != 1)
        throw Error("photon exchange: process " + std::to_string(r) + " sent " + std::to_string(m.size()) +
                    " bytes where a status byte alone was expected");
      while (in.at < m.size()) {
        if (!toRoot) addSums(in, sum);
        if (photons) addPhotons(in, sum);
      }
    }
    if (toRoot) {
      const std::vector<std::string> got = share.gather(sums);
      if (share.root()) {
        checkCount(got);
        for (const std::string& m : got) {
          ByteReader in{m, 0};
          while (in.at < m.size()) addSums(in, sum);
        }
      }
    }
    if (settings.progress) settings.progress(std::min(total, std::min(batches, base + chunk * ranks) * kBatch), total);
  }
}
}  // namespace

RenderResult renderPhotons(const Scene& scene, const PhotonSettings& settings) {
  const auto t0 = std::chrono::steady_clock::now();
  const PhotonRun run(scene, settings, false);
  const std::int64_t total = run.total();
  const std::int64_t batches = (total + kBatch - 1) / kBatch;
  Tally sum(scene, true);
  tbb::task_arena arena(settings.threads > 0 ? settings.threads : tbb::task_arena::automatic);
  arena.execute([&] { run.prepare(); });  // on the arena's threads, before the photons
  // Batches summed in batch order (runBatches), on this process alone or over several (runShared).
  const std::size_t tokens = static_cast<std::size_t>(photonWave(arena.max_concurrency()));
  std::int64_t added = 0;
  if (settings.share.ranks <= 1) {
    runBatches(run, scene, arena, tokens, 0, batches, [&](const Tally& part) {
      sum.add(part);  // in batch order: independent of the threads
      ++added;
      if (settings.progress && (added % 8 == 0 || added == batches))
        settings.progress(std::min(total, added * kBatch), total);
    });
  } else {
    runShared(run, scene, settings, arena, tokens, sum);
  }

  RenderResult out;
  for (std::size_t k = 0; k < scene.receivers.size(); ++k) {
    ReceiverImage img;
    img.spec = scene.receivers[k];
    img.pixelAreaM2 = run.pixelArea(k);
    const std::size_t n = sum.sum[k].size();
    img.irradiance.resize(n);
    img.illuminance.resize(n);
    img.sigma.resize(n);
    for (std::size_t p = 0; p < n; ++p) {
      const double s = sum.sum[k][p];
      img.irradiance[p] = s / img.pixelAreaM2;
      img.illuminance[p] = sum.lum[k][p] / img.pixelAreaM2;
      const double var = std::fmax(0.0, sum.sum2[k][p] - s * s / double(total));
      img.sigma[p] = std::sqrt(var) / img.pixelAreaM2;
    }
    img.power = sum.power[k];
    img.powerOnGrid = sum.powerOnGrid[k];
    img.hits = sum.hits[k];
    out.receivers.push_back(std::move(img));
  }
  out.budgets = std::move(sum.budgets);
  for (std::size_t s = 0; s < scene.sources.size(); ++s) {
    out.budgets[s].source = scene.sources[s].name;
    out.stats.wavelengthGroups += run.plans()[s].groups.size();
  }
  out.photons = std::move(sum.photons);
  out.stats.photons = sum.stats.photons;
  out.stats.traces = sum.stats.traces;
  out.stats.steps = sum.stats.steps;
  out.stats.straightSegments = sum.stats.straightSegments;
  out.stats.surfaceEvents = sum.stats.surfaceEvents;
  out.stats.mediumMismatches = sum.stats.mediumMismatches;
  out.stats.evaluations = sum.stats.evaluations;
  out.stats.storedPhotons = static_cast<std::int64_t>(out.photons.size());
  for (int k = 0; k < kTerminationCount; ++k) out.stats.reasons[k] = sum.stats.reasons[k];
  out.stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::vector<RayPath> tracePhotonPaths(const Scene& scene, const PhotonSettings& settings,
                                      std::int64_t count) {
  const PhotonRun run(scene, settings, true);
  const std::int64_t total = run.total();
  count = std::max<std::int64_t>(0, std::min(count, total));
  std::vector<RayPath> paths(static_cast<std::size_t>(count));
  tbb::task_arena arena(settings.threads > 0 ? settings.threads : tbb::task_arena::automatic);
  arena.execute([&] {
    run.prepare();
    tbb::parallel_for(std::int64_t(0), count, [&](std::int64_t i) {
      // Photons spread evenly over the index range, so that every source shows.
      Tally t(scene, false);
      paths[static_cast<std::size_t>(i)] = run.photon(i * total / count, t, true);
    });
  });
  return paths;
}

}  // namespace grin
