// Nearest cluster means (host/cpca/cpca_neighbours.h).
#include "host/cpca/cpca_neighbours.h"

#include <algorithm>
#include <numeric>

#include "host/core/error.h"
#include "host/core/parallel.h"

namespace prt::cpca::detail {
namespace {

// Lanes of the distance's partial sums (added in lane order at the end, so the sum is fixed by
// the data alone; eight doubles fill an AVX-512 register).
constexpr std::size_t kLanes = 8;

double squared_distance(const float* a, const float* b, std::size_t dims) {
  double lane[kLanes] = {};
  std::size_t j = 0;
  for (; j + kLanes <= dims; j += kLanes)
    for (std::size_t l = 0; l < kLanes; ++l) {
      const double v = static_cast<double>(a[j + l]) - static_cast<double>(b[j + l]);
      lane[l] += v * v;
    }
  for (; j < dims; ++j) {
    const double v = static_cast<double>(a[j]) - static_cast<double>(b[j]);
    lane[0] += v * v;
  }
  double sum = 0;
  for (double v : lane) sum += v;
  return sum;
}

}  // namespace

std::vector<std::uint32_t> nearest_clusters(const float* means, std::size_t clusters,
                                            std::size_t dims, std::size_t count, unsigned threads) {
  PRT_CHECK(count >= 1);
  const std::size_t per = std::min(count, clusters);
  std::vector<std::uint32_t> lists(clusters * per);
  parallel_for(
      clusters,
      [&](std::size_t a, unsigned) {
        std::vector<double> dist(clusters);
        std::vector<std::uint32_t> order(clusters);
        std::iota(order.begin(), order.end(), 0u);
        for (std::size_t k = 0; k < clusters; ++k)
          dist[k] = k == a ? -1.0 : squared_distance(means + a * dims, means + k * dims, dims);
        std::partial_sort(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(per),
                          order.end(), [&](std::uint32_t x, std::uint32_t y) {
                            return dist[x] != dist[y] ? dist[x] < dist[y] : x < y;
                          });
        std::copy_n(order.begin(), per, lists.begin() + static_cast<std::ptrdiff_t>(a * per));
      },
      threads);
  return lists;
}

}  // namespace prt::cpca::detail
