#include "grin/geometry/shape_bvh.h"

#include <algorithm>
#include <cmath>

#include "grin/error.h"

namespace grin {

namespace {

Box unite(const Box& a, const Box& b) {
  Box u;
  for (int i = 0; i < 3; ++i) {
    u.lo[i] = std::min(a.lo[i], b.lo[i]);
    u.hi[i] = std::max(a.hi[i], b.hi[i]);
  }
  return u;
}

double area(const Box& b) {
  const Vec3 e = b.extent();
  return 2 * (e.x * e.y + e.y * e.z + e.z * e.x);
}

constexpr int kLeafSize = 2;
/// Past this depth the splits are by count (halves), so that the traversal's fixed stack of 64
/// always suffices: 40 + log2 of any item count that fits in memory.
constexpr int kSahDepth = 40;

}  // namespace

Box ShapeBvh::pad(const Box& b) {
  double m = 0;
  for (int i = 0; i < 3; ++i) m = std::max({m, std::fabs(b.lo[i]), std::fabs(b.hi[i])});
  const double p = 1e-9 * (m + b.diagonal()) + 1e-300;
  return {b.lo - Vec3(p, p, p), b.hi + Vec3(p, p, p)};
}

ShapeBvh::ShapeBvh(std::vector<Item> items) {
  if (items.empty()) return;
  for (Item& it : items) {
    if (!isFinite(it.box.lo) || !isFinite(it.box.hi))
      throw Error("shape hierarchy: a shape's bounds are not finite");
    it.box = pad(it.box);
  }
  mNodes.reserve(2 * items.size());
  mIds.reserve(items.size());
  build(items, 0, static_cast<int>(items.size()));
}

int ShapeBvh::build(std::vector<Item>& items, int lo, int hi) {
  // Depth first: a node's first child comes right after it.
  struct Builder {
    ShapeBvh& bvh;
    std::vector<Item>& items;
    int node(int lo, int hi, int depth) {
      const int index = static_cast<int>(bvh.mNodes.size());
      bvh.mNodes.push_back({});
      Box box = items[lo].box;
      for (int k = lo + 1; k < hi; ++k) box = unite(box, items[k].box);
      bvh.mNodes[index].box = box;
      const int n = hi - lo;
      if (n <= kLeafSize) {
        bvh.mNodes[index].first = static_cast<int>(bvh.mIds.size());
        bvh.mNodes[index].count = n;
        for (int k = lo; k < hi; ++k) bvh.mIds.push_back(items[k].id);
        return index;
      }
      int split = lo + n / 2;
      if (depth < kSahDepth) {
        // Surface-area heuristic over four orders: the centroid along each axis, and the box's
        // area (nested shapes share a centroid; by size the small inner ones group together).
        double bestCost = INFINITY;
        int bestOrder = -1, bestSplit = split;
        std::vector<double> left(n);
        auto key = [](int order, const Item& it) {
          return order < 3 ? it.box.lo[order] + it.box.hi[order] : area(it.box);
        };
        for (int order = 0; order < 4; ++order) {
          std::stable_sort(items.begin() + lo, items.begin() + hi, [&](const Item& p, const Item& q) {
            return key(order, p) < key(order, q);
          });
          Box acc = items[lo].box;
          for (int k = 0; k < n; ++k) {
            if (k > 0) acc = unite(acc, items[lo + k].box);
            left[k] = area(acc) * (k + 1);
          }
          Box right = items[hi - 1].box;
          for (int k = n - 1; k >= 1; --k) {
            if (k < n - 1) right = unite(right, items[lo + k].box);
            const double cost = left[k - 1] + area(right) * (n - k);
            if (cost < bestCost) { bestCost = cost; bestOrder = order; bestSplit = lo + k; }
          }
        }
        std::stable_sort(items.begin() + lo, items.begin() + hi, [&](const Item& p, const Item& q) {
          return key(bestOrder, p) < key(bestOrder, q);
        });
        split = bestSplit;
      }
      node(lo, split, depth + 1);
      const int second = node(split, hi, depth + 1);
      bvh.mNodes[index].first = second;
      bvh.mNodes[index].count = 0;
      return index;
    }
  };
  Builder b{*this, items};
  return b.node(lo, hi, 0);
}

}  // namespace grin
