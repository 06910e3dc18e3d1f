// Tests of host/cpca/supercluster.h: every vertex's cluster appears in exactly the superclusters
// of its triangles, the per-draw budget holds, one supercluster draws each triangle once, one
// cluster per draw is the per-cluster loop, the greedy grouping draws fewer triangles than
// grouping consecutive ids, and bad budgets.
#include "host/cpca/supercluster.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "host/core/error.h"
#include "host/cpca/coherence.h"
#include "host/cpca/cpca.h"
#include "tests/cpca/grid_data.h"

namespace prt::cpca {
namespace {

struct Fixture {
  test::GridData g = test::grid_data(48, 10, 0.15, 3);
  Model model;
  Fixture() {
    Options o;
    o.clusters = 64;
    o.pca = 2;
    o.threads = 2;
    model = compress(g.x.data(), g.points, g.dims, o);
  }
  std::size_t T() const { return g.triangle_count(); }
};

TEST(Supercluster, EachTriangleIsDrawnByExactlyTheSuperclustersOfItsVertices) {
  Fixture f;
  for (std::size_t budget : {1u, 3u, 8u, 20u}) {
    const auto of = group_superclusters(f.model.assignment, f.model.clusters, f.g.triangles.data(),
                                        f.T(), budget);
    ASSERT_EQ(of.size(), f.model.clusters);
    const auto lists = supercluster_triangles(f.model.assignment, of, f.g.triangles.data(), f.T());
    std::vector<std::set<std::uint32_t>> drawn_by(f.T());
    for (std::size_t s = 0; s < lists.size(); ++s) {
      EXPECT_TRUE(std::is_sorted(lists[s].begin(), lists[s].end()));
      for (std::uint32_t t : lists[s]) drawn_by[t].insert(static_cast<std::uint32_t>(s));
    }
    std::size_t drawn = 0;
    for (std::size_t t = 0; t < f.T(); ++t) {
      std::set<std::uint32_t> expected;
      for (int c = 0; c < 3; ++c) expected.insert(of[f.model.assignment[f.g.triangles[3 * t + c]]]);
      EXPECT_EQ(drawn_by[t], expected) << "triangle " << t << ", budget " << budget;
      drawn += expected.size();
    }
    const SuperclusterStats s =
        supercluster_stats(f.model.assignment, of, f.g.triangles.data(), f.T());
    EXPECT_EQ(s.triangles_drawn, drawn);
    EXPECT_EQ(s.superclusters, lists.size());
    EXPECT_LE(s.largest, budget);
    // Every id used, and no two superclusters that would fit together (first-fit packing).
    std::vector<std::size_t> size(s.superclusters, 0);
    for (std::uint32_t id : of) ++size[id];
    for (std::size_t n : size) EXPECT_GT(n, 0u);
    std::size_t small = 0;
    for (std::size_t n : size) small += 2 * n <= budget;
    EXPECT_LE(small, 1u) << budget;
    std::printf("budget %zu: %zu superclusters, overdraw %.4f\n", budget, s.superclusters,
                s.overdraw);
  }
}

TEST(Supercluster, OneSuperclusterDrawsEachTriangleOnce) {
  Fixture f;
  const auto of = group_superclusters(f.model.assignment, f.model.clusters, f.g.triangles.data(),
                                      f.T(), f.model.clusters);
  for (std::uint32_t id : of) EXPECT_EQ(id, 0u);
  const SuperclusterStats s =
      supercluster_stats(f.model.assignment, of, f.g.triangles.data(), f.T());
  EXPECT_EQ(s.triangles_drawn, f.T());
  EXPECT_EQ(s.overdraw, 1.0);
}

TEST(Supercluster, OneClusterPerDrawIsThePerClusterLoop) {
  Fixture f;
  const auto of =
      group_superclusters(f.model.assignment, f.model.clusters, f.g.triangles.data(), f.T(), 1);
  std::set<std::uint32_t> ids(of.begin(), of.end());
  EXPECT_EQ(ids.size(), f.model.clusters);
  const SuperclusterStats s =
      supercluster_stats(f.model.assignment, of, f.g.triangles.data(), f.T());
  EXPECT_DOUBLE_EQ(s.overdraw, overdraw(f.model.assignment, f.g.triangles.data(), f.T()));
}

TEST(Supercluster, GreedyGroupingDrawsFewerTrianglesThanConsecutiveIds) {
  Fixture f;
  for (std::size_t budget : {4u, 8u, 16u}) {
    const auto of = group_superclusters(f.model.assignment, f.model.clusters, f.g.triangles.data(),
                                        f.T(), budget);
    std::vector<std::uint32_t> consecutive(f.model.clusters);
    for (std::size_t k = 0; k < consecutive.size(); ++k)
      consecutive[k] = static_cast<std::uint32_t>(k / budget);
    const auto greedy = supercluster_stats(f.model.assignment, of, f.g.triangles.data(), f.T());
    const auto naive =
        supercluster_stats(f.model.assignment, consecutive, f.g.triangles.data(), f.T());
    std::printf("budget %zu: greedy %zu triangles in %zu draws, consecutive ids %zu in %zu\n",
                budget, greedy.triangles_drawn, greedy.superclusters, naive.triangles_drawn,
                naive.superclusters);
    EXPECT_LT(greedy.triangles_drawn, naive.triangles_drawn) << budget;
    EXPECT_LE(greedy.superclusters, naive.superclusters + 1) << budget;
  }
}

TEST(Supercluster, RefusesAZeroBudgetAndBadIds) {
  Fixture f;
  try {
    group_superclusters(f.model.assignment, f.model.clusters, f.g.triangles.data(), f.T(), 0);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "max_clusters_per_draw");
  }
  std::vector<std::uint32_t> bad = f.model.assignment;
  bad[0] = static_cast<std::uint32_t>(f.model.clusters);
  EXPECT_THROW(group_superclusters(bad, f.model.clusters, f.g.triangles.data(), f.T(), 4),
               InternalError);
  std::vector<std::uint32_t> short_map(f.model.clusters - 1, 0);
  EXPECT_THROW(supercluster_stats(f.model.assignment, short_map, f.g.triangles.data(), f.T()),
               InternalError);
}

}  // namespace
}  // namespace prt::cpca
