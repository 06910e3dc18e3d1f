// A generated test scene for the mesh-aware CPCA passes (coherence, superclusters): an n x n
// grid of vertices (two triangles per cell) whose per-vertex data vary smoothly over the grid,
// plus noise, so that CPCA clusters are patchy and many triangles straddle clusters.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

namespace prt::cpca::test {

struct GridData {
  std::size_t points = 0, dims = 0;
  std::vector<float> x;                  // points x dims
  std::vector<std::uint32_t> triangles;  // T x 3
  std::size_t triangle_count() const { return triangles.size() / 3; }
};

inline GridData grid_data(std::size_t n, std::size_t dims, double noise, unsigned seed) {
  GridData g;
  g.points = n * n;
  g.dims = dims;
  g.x.resize(g.points * dims);
  std::mt19937 rng(seed);
  std::normal_distribution<double> gauss(0.0, 1.0);
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = 0; j < n; ++j) {
      const double u = static_cast<double>(i) / static_cast<double>(n - 1);
      const double v = static_cast<double>(j) / static_cast<double>(n - 1);
      for (std::size_t d = 0; d < dims; ++d) {
        const double f = std::sin(3.0 * u * static_cast<double>(d + 1) + v) +
                         std::cos(2.0 * v * static_cast<double>(d % 5 + 1) - u);
        g.x[(i * n + j) * dims + d] = static_cast<float>(f + noise * gauss(rng));
      }
    }
  for (std::size_t i = 0; i + 1 < n; ++i)
    for (std::size_t j = 0; j + 1 < n; ++j) {
      const auto a = static_cast<std::uint32_t>(i * n + j), b = a + 1,
                 c = static_cast<std::uint32_t>(a + n), d = c + 1;
      g.triangles.insert(g.triangles.end(), {a, b, d, a, d, c});
    }
  return g;
}

}  // namespace prt::cpca::test
