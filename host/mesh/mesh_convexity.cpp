#include "host/mesh/mesh_convexity.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <unordered_map>
#include <vector>

#include <Eigen/Geometry>

#include "host/core/error.h"

namespace prt {
namespace {

using Vec = Eigen::Vector3d;

// Condition 6's winding test: the fan's projected corner angles sum to 2 pi k; k = 1 is
// accepted when the sum is within pi of 2 pi (the sum is exact up to rounding, k is an integer).
constexpr double kWindingSlack = std::numbers::pi;

std::string fmt(const char* f, double a) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, a);
  return buf;
}

SelfShadowProof fail(std::string why) { return {false, std::move(why)}; }

// Bit pattern of a position with -0 read as +0: equal positions, equal keys.
struct PositionKey {
  std::uint32_t c[3];
  bool operator==(const PositionKey& o) const {
    return c[0] == o.c[0] && c[1] == o.c[1] && c[2] == o.c[2];
  }
};
struct PositionHash {
  std::size_t operator()(const PositionKey& k) const {
    std::uint64_t h = 0xcbf29ce484222325ull;
    for (std::uint32_t x : k.c) h = (h ^ x) * 0x100000001b3ull;
    return static_cast<std::size_t>(h ^ (h >> 29));
  }
};
PositionKey key_of(const Eigen::Vector3f& p) {
  PositionKey k{};
  for (int i = 0; i < 3; ++i) {
    const float x = p[i] == 0.0f ? 0.0f : p[i];
    std::memcpy(&k.c[i], &x, sizeof x);
  }
  return k;
}

// A directed edge a -> b of triangle t (welded indices), sorted by (a, b).
struct HalfEdge {
  std::uint64_t edge;  // min(a, b) << 32 | max(a, b): the undirected edge
  std::uint64_t key;   // a << 32 | b
  std::uint32_t tri;
  std::uint32_t far;  // the triangle's third (welded) vertex
};

std::uint32_t find_root(std::vector<std::uint32_t>& parent, std::uint32_t x) {
  while (parent[x] != x) {
    parent[x] = parent[parent[x]];
    x = parent[x];
  }
  return x;
}

// The proof's state: the mesh welded by position, its triangles, half-edges and fans. Each
// step returns why the proof fails, or an empty string.
class ConvexityProof {
 public:
  explicit ConvexityProof(const Mesh& m) : mesh(m), V(m.positions.size()), F(m.triangles.size()) {}
  SelfShadowProof run() {
    PRT_CHECK(mesh.normals.size() == V);
    for (const auto& t : mesh.triangles)
      for (std::uint32_t i : t) PRT_CHECK(i < V);
    if (F == 0) return fail("the mesh has no triangles");
    for (std::string (ConvexityProof::*step)() :
         {&ConvexityProof::weld_positions, &ConvexityProof::closed, &ConvexityProof::single_fans,
          &ConvexityProof::sphere, &ConvexityProof::convex_edges, &ConvexityProof::height_fields,
          &ConvexityProof::tangent_planes})
      if (std::string why = (this->*step)(); !why.empty()) return fail(std::move(why));
    return {true,
            "the mesh is closed, connected and convex, and every vertex's tangent plane "
            "has the whole mesh below it (to " +
                fmt("%.0e", kConvexityTolerance) +
                " of the diagonal): no ray above a vertex's horizon can hit it"};
  }

 private:
  std::string weld_positions();
  std::string closed();
  std::string single_fans();
  std::string sphere();
  std::string convex_edges();
  std::string height_fields();
  std::string tangent_planes();
  // The corner of triangle f at w: (next, previous) welded vertices in winding order.
  std::pair<std::uint32_t, std::uint32_t> corner(std::uint32_t f, std::uint32_t w) const {
    const auto& t = tri[f];
    const int k = t[0] == w ? 0 : (t[1] == w ? 1 : 2);
    return {t[(k + 1) % 3], t[(k + 2) % 3]};
  }

  const Mesh& mesh;
  const std::size_t V, F;
  std::vector<std::uint32_t> weld;   // input vertex -> welded index
  std::vector<std::uint32_t> first;  // welded index -> its first input vertex
  std::size_t W = 0, E = 0;          // welded vertices, edges
  std::vector<Vec> p;                // welded positions
  Eigen::Vector3d lo, hi;            // bounding box
  double tol = 0;
  std::vector<std::array<std::uint32_t, 3>> tri;  // welded triangles
  std::vector<Vec> normal;                        // unit, per triangle
  std::vector<HalfEdge> half;                     // sorted by undirected edge
  std::vector<std::uint32_t> twin;                // half[twin[i]]: the other half of half[i]'s edge
  std::vector<std::uint32_t> start, inc;          // incident triangles per welded vertex (CSR)
};

// 1. Weld by position.
std::string ConvexityProof::weld_positions() {
  weld.resize(V);
  {
    std::unordered_map<PositionKey, std::uint32_t, PositionHash> ids;
    ids.reserve(V);
    for (std::size_t v = 0; v < V; ++v) {
      const auto [it, fresh] =
          ids.emplace(key_of(mesh.positions[v]), static_cast<std::uint32_t>(first.size()));
      if (fresh) first.push_back(static_cast<std::uint32_t>(v));
      weld[v] = it->second;
    }
  }
  W = first.size();
  p.resize(W);
  for (std::size_t w = 0; w < W; ++w) p[w] = mesh.positions[first[w]].cast<double>();
  lo = p[0], hi = p[0];
  for (const Vec& q : p) {
    lo = lo.cwiseMin(q);
    hi = hi.cwiseMax(q);
  }
  tol = kConvexityTolerance * (hi - lo).norm();

  tri.resize(F);
  normal.resize(F);
  std::vector<std::uint8_t> used(W, 0);
  for (std::size_t f = 0; f < F; ++f) {
    const auto& t = mesh.triangles[f];
    tri[f] = {weld[t[0]], weld[t[1]], weld[t[2]]};
    if (tri[f][0] == tri[f][1] || tri[f][1] == tri[f][2] || tri[f][0] == tri[f][2])
      return std::string("triangle " + std::to_string(f) + " has two corners at the same position");
    const Vec n = (p[tri[f][1]] - p[tri[f][0]]).cross(p[tri[f][2]] - p[tri[f][0]]);
    if (!(n.norm() > 0.0)) return std::string("triangle " + std::to_string(f) + " has zero area");
    normal[f] = n.normalized();
    for (std::uint32_t w : tri[f]) used[w] = 1;
  }
  for (std::size_t v = 0; v < V; ++v)
    if (!used[weld[v]]) return std::string("vertex " + std::to_string(v) + " is on no triangle");
  return {};
}

// 2. Closed and consistently oriented. Sorted by undirected edge, the two half-edges of an
// edge are neighbours; twin[i] is the other one.
std::string ConvexityProof::closed() {
  half.resize(3 * F);
  for (std::size_t f = 0; f < F; ++f)
    for (int k = 0; k < 3; ++k) {
      const std::uint32_t a = tri[f][k], b = tri[f][(k + 1) % 3], c = tri[f][(k + 2) % 3];
      half[3 * f + static_cast<std::size_t>(k)] = {
          (std::uint64_t{std::min(a, b)} << 32) | std::max(a, b), (std::uint64_t{a} << 32) | b,
          static_cast<std::uint32_t>(f), c};
    }
  std::sort(half.begin(), half.end(), [](const HalfEdge& x, const HalfEdge& y) {
    return x.edge != y.edge ? x.edge < y.edge : x.key < y.key;
  });
  twin.resize(half.size());
  std::size_t open = 0;
  std::uint32_t open_tri = 0;
  for (std::size_t i = 0; i < half.size();) {
    std::size_t j = i + 1;
    while (j < half.size() && half[j].edge == half[i].edge) ++j;
    if (j - i == 1) {
      if (open++ == 0) open_tri = half[i].tri;
    } else if (j - i > 2 || half[i].key == half[i + 1].key) {
      return std::string("the edge between triangles " + std::to_string(half[i].tri) + " and " +
                         std::to_string(half[i + 1].tri) +
                         (j - i > 2
                              ? " has " + std::to_string(j - i) + " triangles (a non-manifold edge)"
                              : " is traversed twice in one direction (flipped triangles)"));
    } else {
      twin[i] = static_cast<std::uint32_t>(i + 1);
      twin[i + 1] = static_cast<std::uint32_t>(i);
    }
    i = j;
  }
  if (open > 0)
    return std::string("the mesh is open: " + std::to_string(open) +
                       " boundary edges (the first on "
                       "triangle " +
                       std::to_string(open_tri) + ")");
  E = half.size() / 2;
  return {};
}

// 3. One fan per vertex: the triangles (w, a, b) around w map a -> b; that map must be a
// single cycle through all of them. Incident triangles in CSR form.
std::string ConvexityProof::single_fans() {
  start.assign(W + 1, 0);
  inc.resize(3 * F);
  for (const auto& t : tri)
    for (std::uint32_t w : t) ++start[w + 1];
  for (std::size_t w = 0; w < W; ++w) start[w + 1] += start[w];
  {
    std::vector<std::uint32_t> fill(start.begin(), start.end() - 1);
    for (std::size_t f = 0; f < F; ++f)
      for (std::uint32_t w : tri[f]) inc[fill[w]++] = static_cast<std::uint32_t>(f);
  }
  {
    std::vector<std::pair<std::uint32_t, std::uint32_t>> fan;  // (a, b), sorted by a
    for (std::uint32_t w = 0; w < W; ++w) {
      fan.clear();
      for (std::uint32_t i = start[w]; i < start[w + 1]; ++i) fan.push_back(corner(inc[i], w));
      std::sort(fan.begin(), fan.end());
      std::uint32_t a = fan[0].first;
      std::size_t steps = 0;
      do {
        const auto it =
            std::lower_bound(fan.begin(), fan.end(), std::pair<std::uint32_t, std::uint32_t>{a, 0});
        a = it->second;  // present: every edge has its reverse, once (step 2)
        ++steps;
      } while (a != fan[0].first && steps <= fan.size());
      if (steps != fan.size())
        return std::string("the triangles at vertex " + std::to_string(first[w]) +
                           " form more than one fan (surfaces touching at a point)");
    }
  }
  return {};
}

// 4. Connected, a topological sphere.
std::string ConvexityProof::sphere() {
  {
    std::vector<std::uint32_t> parent(W);
    for (std::uint32_t w = 0; w < W; ++w) parent[w] = w;
    for (const auto& t : tri)
      for (int k = 1; k < 3; ++k) {
        const std::uint32_t a = find_root(parent, t[0]), b = find_root(parent, t[k]);
        if (a != b) parent[a] = b;
      }
    std::size_t components = 0;
    for (std::uint32_t w = 0; w < W; ++w) components += find_root(parent, w) == w;
    if (components != 1)
      return std::string(std::to_string(components) +
                         " connected components (parts of a mesh can "
                         "shadow each other)");
  }
  const long long euler =
      static_cast<long long>(W) - static_cast<long long>(E) + static_cast<long long>(F);
  if (euler != 2)
    return std::string("not a topological sphere: V - E + F = " + std::to_string(euler) +
                       " (a convex surface has 2)");
  return {};
}

// 5. Convex edges: across edge a -> b of triangle f, the far vertex of the other triangle.
std::string ConvexityProof::convex_edges() {
  for (std::size_t i = 0; i < half.size(); ++i) {
    const HalfEdge& h = half[i];
    const std::uint32_t a = static_cast<std::uint32_t>(h.key >> 32);
    const HalfEdge* other = &half[twin[i]];
    const double above = normal[h.tri].dot(p[other->far] - p[a]);
    if (above > tol)
      return std::string("the edge between triangles " + std::to_string(h.tri) + " and " +
                         std::to_string(other->tri) + " is concave: a corner of one is " +
                         fmt("%.3g", above / (hi - lo).norm()) +
                         " of the diagonal above the other's plane (tolerance " +
                         fmt("%.0e", kConvexityTolerance) + ")");
  }
  return {};
}

// 6. Each fan a height field winding once around its vertex.
std::string ConvexityProof::height_fields() {
  for (std::uint32_t w = 0; w < W; ++w) {
    Vec m = Vec::Zero();
    for (std::uint32_t i = start[w]; i < start[w + 1]; ++i) {
      const auto [a, b] = corner(inc[i], w);
      const Vec ea = (p[a] - p[w]).normalized(), eb = (p[b] - p[w]).normalized();
      m += std::acos(std::clamp(ea.dot(eb), -1.0, 1.0)) * normal[inc[i]];
    }
    if (!(m.norm() > 0.0))
      return std::string("vertex " + std::to_string(first[w]) + " has no geometric normal");
    m.normalize();
    double turn = 0;
    for (std::uint32_t i = start[w]; i < start[w + 1]; ++i) {
      if (!(normal[inc[i]].dot(m) > 0.0))
        return std::string("triangle " + std::to_string(inc[i]) +
                           " faces away from the normal of its "
                           "vertex " +
                           std::to_string(first[w]) + " (a fold or a needle)");
      const auto [a, b] = corner(inc[i], w);
      Vec ra = p[a] - p[w], rb = p[b] - p[w];
      ra -= ra.dot(m) * m;
      rb -= rb.dot(m) * m;
      turn += std::atan2(m.dot(ra.cross(rb)), ra.dot(rb));
    }
    if (!(std::abs(turn - 2 * std::numbers::pi) < kWindingSlack))
      return std::string("the triangles at vertex " + std::to_string(first[w]) + " wind " +
                         fmt("%.3g", turn / (2 * std::numbers::pi)) +
                         " times around it (a convex vertex winds once)");
  }
  return {};
}

// 7. Every copy's tangent plane holds the one-ring below it.
std::string ConvexityProof::tangent_planes() {
  for (std::size_t v = 0; v < V; ++v) {
    const std::uint32_t w = weld[v];
    const Vec n = mesh.normals[v].cast<double>();
    for (std::uint32_t i = start[w]; i < start[w + 1]; ++i) {
      const auto [a, b] = corner(inc[i], w);
      (void)b;  // each neighbour is some triangle's `a`
      const double above = n.dot(p[a] - p[w]);
      if (above > tol)
        return std::string("the tangent plane of vertex " + std::to_string(v) +
                           " (its normal) cuts the "
                           "mesh: a neighbour is " +
                           fmt("%.3g", above / (hi - lo).norm()) + " of the diagonal above it");
    }
  }
  return {};
}

}  // namespace

SelfShadowProof prove_no_self_shadowing(const Mesh& mesh) { return ConvexityProof(mesh).run(); }

}  // namespace prt
