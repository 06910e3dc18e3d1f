#include "host/cpca/cpca_share.h"

#include <algorithm>
#include <numeric>

namespace prt::cpca {

std::pair<std::size_t, std::size_t> chunk_block(std::size_t chunks, int rank, int ranks) {
  PRT_CHECK(ranks >= 1 && rank >= 0 && rank < ranks);
  const std::size_t n = static_cast<std::size_t>(ranks), r = static_cast<std::size_t>(rank);
  const std::size_t base = chunks / n, extra = chunks % n;
  const std::size_t first = r * base + std::min(r, extra);
  return {first, first + base + (r < extra ? 1 : 0)};
}

std::vector<int> cluster_owners(const std::vector<double>& cost, int ranks) {
  PRT_CHECK(ranks >= 1);
  std::vector<std::size_t> order(cost.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return cost[a] > cost[b]; });
  std::vector<double> load(static_cast<std::size_t>(ranks), 0.0);
  std::vector<int> owner(cost.size(), 0);
  for (std::size_t t : order) {
    const auto least = std::min_element(load.begin(), load.end());  // first of equals
    owner[t] = static_cast<int>(least - load.begin());
    *least += cost[t];
  }
  return owner;
}

}  // namespace prt::cpca
