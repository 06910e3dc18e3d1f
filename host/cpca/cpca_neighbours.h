// The candidate lists of CPCA's candidate search (host/cpca/cpca.cpp, Search::Candidates), in
// namespace prt::cpca::detail: not an API.
//
// Cluster a's list is a itself, then the clusters whose means are nearest to a's mean
// (squared Euclidean distance, ties to the lower id), `count` ids in all (fewer when there are
// fewer clusters). The points of cluster a are scored only against a's list, so a point never
// moves to a cluster whose mean is far from its own cluster's. The lists depend only on the
// means, not on the thread count.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace prt::cpca::detail {

// clusters x min(count, clusters) ids, row a at a * min(count, clusters); means is
// clusters x dims floats. count >= 1.
std::vector<std::uint32_t> nearest_clusters(const float* means, std::size_t clusters,
                                            std::size_t dims, std::size_t count, unsigned threads);

}  // namespace prt::cpca::detail
