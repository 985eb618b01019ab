/// @file shape_bvh.h
/// @brief A bounding volume hierarchy over the boxes of analytic shapes, in double precision:
/// the shapes a segment or a point can meet are found in O(log n) for shapes spread over the
/// scene, instead of trying every shape.
///
/// The boxes given are padded outward (ShapeBvh::pad) so that the box tests are conservative
/// under rounding: every shape that the exact per-shape intersection could report on a segment
/// is visited. Which shapes are visited, and in what order, is all the hierarchy decides; the
/// caller keeps the per-shape test and its rule for ties, so results equal those of a loop over
/// every shape (Geometry's tests assert it bit for bit).
#pragma once

#include <cstdint>
#include <vector>

#include "grin/vec3.h"

namespace grin {

class ShapeBvh {
 public:
  struct Item {
    int id = 0;  ///< handed back to the visitor
    Box box;     ///< finite; padded by the constructor
  };

  ShapeBvh() = default;
  explicit ShapeBvh(std::vector<Item> items);

  /// The box padded outward by a margin far above the rounding of the box and slab tests.
  static Box pad(const Box& b);

  bool empty() const { return mNodes.empty(); }
  std::size_t size() const { return mIds.size(); }
  std::size_t nodeCount() const { return mNodes.size(); }

  /// Visits, nearest box first, every item whose box the segment a + u dir, u in [0, uMax],
  /// meets; `visit(id, uMax)` may lower uMax (a hit found), which prunes boxes entered beyond
  /// it. A box entered exactly at uMax is still visited (ties are the caller's to decide).
  template <class Visit>
  void segment(const Vec3& a, const Vec3& dir, double& uMax, Visit&& visit) const;

  /// Visits every item whose box holds p.
  template <class Visit>
  void point(const Vec3& p, Visit&& visit) const;

  /// Visits every item whose box overlaps q; `visit(id)` returns true to stop the walk.
  /// Returns whether a visit stopped it.
  template <class Visit>
  bool overlap(const Box& q, Visit&& visit) const;

 private:
  struct Node {
    Box box;
    int first = 0;  ///< leaf: first index into mIds; inner: the second child (the first is next)
    int count = 0;  ///< leaf: items; 0: inner node
  };
  struct Ray {
    Vec3 a, inv;
    bool flat[3];  ///< dir[i] == 0: the slab is a containment test on a[i]
  };
  /// Entry parameter of the ray into box b within [0, uMax], or false if it misses.
  GRIN_INLINE static bool enter(const Box& b, const Ray& r, double uMax, double& uIn) {
    double t0 = 0, t1 = uMax;
    for (int i = 0; i < 3; ++i) {
      if (r.flat[i]) {
        if (r.a[i] < b.lo[i] || r.a[i] > b.hi[i]) return false;
        continue;
      }
      double ta = (b.lo[i] - r.a[i]) * r.inv[i], tb = (b.hi[i] - r.a[i]) * r.inv[i];
      if (ta > tb) { const double s = ta; ta = tb; tb = s; }
      t0 = maxOf(t0, ta);
      t1 = minOf(t1, tb);
    }
    // A slack of rounding in u too (the boxes are padded in space already).
    if (!(t0 <= t1 + 1e-12 * (1.0 + std::fabs(t1)))) return false;
    uIn = t0;
    return true;
  }
  int build(std::vector<Item>& items, int lo, int hi);
  std::vector<Node> mNodes;
  std::vector<int> mIds;
};

template <class Visit>
void ShapeBvh::segment(const Vec3& a, const Vec3& dir, double& uMax, Visit&& visit) const {
  if (mNodes.empty()) return;
  Ray r;
  r.a = a;
  for (int i = 0; i < 3; ++i) {
    r.flat[i] = dir[i] == 0;
    r.inv[i] = r.flat[i] ? 0.0 : 1.0 / dir[i];
  }
  struct Entry {
    int node;
    double u;
  };
  Entry stack[64];
  int top = 0;
  double u0;
  if (!enter(mNodes[0].box, r, uMax, u0)) return;
  stack[top++] = {0, u0};
  while (top > 0) {
    const Entry e = stack[--top];
    if (e.u > uMax) continue;  // entered beyond a hit found since it was pushed
    const Node& n = mNodes[e.node];
    if (n.count > 0) {
      for (int k = n.first; k < n.first + n.count; ++k) visit(mIds[k], uMax);
      continue;
    }
    const int c0 = e.node + 1, c1 = n.first;
    double u1 = 0, u2 = 0;
    const bool h1 = enter(mNodes[c0].box, r, uMax, u1), h2 = enter(mNodes[c1].box, r, uMax, u2);
    if (h1 && h2) {
      // The nearer child on top of the stack.
      if (u1 <= u2) { stack[top++] = {c1, u2}; stack[top++] = {c0, u1}; }
      else { stack[top++] = {c0, u1}; stack[top++] = {c1, u2}; }
    } else if (h1) {
      stack[top++] = {c0, u1};
    } else if (h2) {
      stack[top++] = {c1, u2};
    }
  }
}

template <class Visit>
void ShapeBvh::point(const Vec3& p, Visit&& visit) const {
  if (mNodes.empty()) return;
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = mNodes[stack[--top]];
    if (!n.box.contains(p)) continue;
    if (n.count > 0) {
      for (int k = n.first; k < n.first + n.count; ++k) visit(mIds[k]);
      continue;
    }
    stack[top++] = n.first;
    stack[top++] = static_cast<int>(&n - mNodes.data()) + 1;
  }
}

template <class Visit>
bool ShapeBvh::overlap(const Box& q, Visit&& visit) const {
  if (mNodes.empty()) return false;
  int stack[64];
  int top = 0;
  stack[top++] = 0;
  while (top > 0) {
    const Node& n = mNodes[stack[--top]];
    if (!n.box.overlaps(q)) continue;
    if (n.count > 0) {
      for (int k = n.first; k < n.first + n.count; ++k)
        if (visit(mIds[k])) return true;
      continue;
    }
    stack[top++] = n.first;
    stack[top++] = static_cast<int>(&n - mNodes.data()) + 1;
  }
  return false;
}

}  // namespace grin
