// Generated shapes that almost cannot shadow themselves, for the tests of the self-shadowing
// proof (tests/mesh/mesh_convexity_test.cpp) and of prt bake --auto's shadows choice
// (tests/pipeline/bake_auto_test.cpp): a sphere with one small dent, and a sphere with a small object
// floating above it; and for the per-vertex albedo's colour bleeding (tests/bake/bake_albedo_test.cpp,
// tests/bake/reference_test.cpp) a floor beside a wall. Header-only; no frames
// (host/mesh/mesh_frames.h compute_frames adds them).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <numeric>
#include <vector>

#include "host/mesh/mesh.h"
#include "host/mesh/mesh_gen.h"

namespace prt::test {

// make_sphere(subdivisions) with the `count` vertices nearest to direction `at` pushed towards
// the centre: vertex i of them (by angle theta from `at`, theta_max the count-th angle) moves to
// radius 1 - depth (1 - (theta / theta_max)^2), a smooth round dent whose rim stays on the
// sphere. Closed, one component, concave inside the dent.
inline Mesh dented_sphere(int subdivisions, std::size_t count, float depth,
                          const Eigen::Vector3f& at = Eigen::Vector3f(-0.6f, 0.2f, 0.3f)) {
  Mesh m = make_sphere(subdivisions, 1.0f);
  const Eigen::Vector3f a = at.normalized();
  std::vector<std::size_t> order(m.positions.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::vector<float> theta(m.positions.size());
  for (std::size_t v = 0; v < m.positions.size(); ++v)
    theta[v] = std::acos(std::clamp(m.positions[v].normalized().dot(a), -1.0f, 1.0f));
  std::partial_sort(order.begin(), order.begin() + static_cast<long>(count + 1), order.end(),
                    [&](std::size_t x, std::size_t y) { return theta[x] < theta[y]; });
  const float theta_max = theta[order[count]];  // the first vertex left on the sphere
  for (std::size_t i = 0; i < count; ++i) {
    const float s = theta[order[i]] / theta_max;
    m.positions[order[i]] *= 1.0f - depth * (1.0f - s * s);
  }
  return m;
}

// make_sphere(subdivisions) and, `height` above its top, a small icosahedron (12 vertices) of
// circumradius `radius`: each part convex, the pair not (the small one shadows the top of the
// big one).
inline Mesh sphere_with_satellite(int subdivisions, float height = 0.5f, float radius = 0.1f) {
  Mesh m = make_sphere(subdivisions, 1.0f);
  const Mesh s = make_sphere(0, radius);
  const auto base = static_cast<std::uint32_t>(m.positions.size());
  for (const Eigen::Vector3f& p : s.positions)
    m.positions.push_back(p + Eigen::Vector3f(0, 0, 1.0f + height + radius));
  for (const auto& t : s.triangles) m.triangles.push_back({t[0] + base, t[1] + base, t[2] + base});
  return m;
}

// A floor (z = 0, x in [0, 2], y in [-1, 1], facing +z) and a wall standing on its x = 0 edge
// (y in [-1, 1], z in [0, 2], facing +x), n x n quads each, not welded: (n + 1)^2 floor vertices
// first, then the wall's.
inline Mesh floor_and_wall(int n) {
  Mesh m;
  auto grid = [&](auto point) {
    const std::uint32_t first = static_cast<std::uint32_t>(m.positions.size());
    for (int i = 0; i <= n; ++i)
      for (int j = 0; j <= n; ++j)
        m.positions.push_back(point(2.0f * static_cast<float>(j) / static_cast<float>(n),
                                    2.0f * static_cast<float>(i) / static_cast<float>(n)));
    auto at = [&](int i, int j) { return first + static_cast<std::uint32_t>(i * (n + 1) + j); };
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) {
        m.triangles.push_back({at(i, j), at(i, j + 1), at(i + 1, j + 1)});
        m.triangles.push_back({at(i, j), at(i + 1, j + 1), at(i + 1, j)});
      }
  };
  grid([](float a, float b) { return Eigen::Vector3f(a, b - 1.0f, 0.0f); });  // floor: +z
  grid([](float a, float b) { return Eigen::Vector3f(0.0f, a - 1.0f, b); });  // wall: +x
  return m;
}

}  // namespace prt::test
