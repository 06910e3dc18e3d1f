// Tests of host/cpca/cpca_neighbours.h: each list starts with the cluster itself, then the
// nearest means in order of distance (ties to the lower id), is cut at the cluster count, and
// does not depend on the thread count.
#include "host/cpca/cpca_neighbours.h"

#include <gtest/gtest.h>

#include <random>
#include <vector>

namespace prt::cpca::detail {
namespace {

// Means on a line at 0, 1, 3, 6, 10 (2-D, second coordinate 0): distances are exact.
const std::vector<float> kLine = {0, 0, 1, 0, 3, 0, 6, 0, 10, 0};

TEST(CpcaNeighbours, SelfFirstThenNearestMeans) {
  const std::vector<std::uint32_t> lists = nearest_clusters(kLine.data(), 5, 2, 3, 1);
  const std::vector<std::uint32_t> expected = {0, 1, 2, 1, 0, 2, 2, 1, 0, 3, 2, 4, 4, 3, 2};
  EXPECT_EQ(lists, expected);
}

TEST(CpcaNeighbours, TiesGoToTheLowerId) {
  // Cluster 1 at 1 is 1 from both 0 and 2; cluster 3 duplicates cluster 1's mean.
  const std::vector<float> means = {0, 1, 2, 1};
  const std::vector<std::uint32_t> lists = nearest_clusters(means.data(), 4, 1, 3, 1);
  EXPECT_EQ(std::vector<std::uint32_t>(lists.begin() + 3, lists.begin() + 6),
            (std::vector<std::uint32_t>{1, 3, 0}));  // 3 at distance 0, then 0 before 2
  EXPECT_EQ(std::vector<std::uint32_t>(lists.begin() + 9, lists.end()),
            (std::vector<std::uint32_t>{3, 1, 0}));
}

TEST(CpcaNeighbours, CountAboveTheClustersListsEveryCluster) {
  const std::vector<std::uint32_t> lists = nearest_clusters(kLine.data(), 5, 2, 9, 1);
  ASSERT_EQ(lists.size(), 25u);
  EXPECT_EQ(std::vector<std::uint32_t>(lists.begin() + 10, lists.begin() + 15),
            (std::vector<std::uint32_t>{2, 1, 0, 3, 4}));  // 0 and 3 tie at 9
}

TEST(CpcaNeighbours, ThreadCountDoesNotChangeTheLists) {
  const std::size_t K = 97, D = 13;
  std::mt19937 rng(7);
  std::normal_distribution<float> normal;
  std::vector<float> means(K * D);
  for (float& v : means) v = normal(rng);
  const std::vector<std::uint32_t> one = nearest_clusters(means.data(), K, D, 16, 1);
  for (unsigned threads : {2u, 3u})
    EXPECT_EQ(nearest_clusters(means.data(), K, D, 16, threads), one);
}

}  // namespace
}  // namespace prt::cpca::detail
