// The shared compression (host/cpca/cpca_share.h): the block partition, the owners, the byte
// packing, and compress() over a share of several in-process ranks (one thread each) against
// compress() alone: the same model and stats byte for byte.
#include "host/cpca/cpca_share.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <barrier>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "host/core/error.h"
#include "host/cpca/cpca.h"
#include "tests/cpca/grid_data.h"

namespace prt::cpca {
namespace {

TEST(CpcaShareBlocks, ContiguousBlocksCoverEveryChunkOnce) {
  for (std::size_t chunks : {0u, 1u, 2u, 7u, 132u, 1000u})
    for (int ranks : {1, 2, 3, 5, 16}) {
      std::size_t next = 0, smallest = chunks, largest = 0;
      for (int r = 0; r < ranks; ++r) {
        const auto [first, last] = chunk_block(chunks, r, ranks);
        EXPECT_EQ(first, next) << chunks << " chunks, rank " << r << " of " << ranks;
        ASSERT_LE(first, last);
        smallest = std::min(smallest, last - first);
        largest = std::max(largest, last - first);
        next = last;
      }
      EXPECT_EQ(next, chunks);
      EXPECT_LE(largest - smallest, 1u);
    }
  EXPECT_THROW(chunk_block(4, 2, 2), InternalError);
  EXPECT_THROW(chunk_block(4, 0, 0), InternalError);
}

TEST(CpcaShareOwners, EveryTaskOneOwnerAndLoadsBalanced) {
  const std::vector<double> cost = {5, 1, 9, 9, 2, 0, 7, 3, 3, 4};
  for (int ranks : {1, 2, 3, 4, 16}) {
    const std::vector<int> owner = cluster_owners(cost, ranks);
    ASSERT_EQ(owner.size(), cost.size());
    std::vector<double> load(static_cast<std::size_t>(ranks), 0.0);
    for (std::size_t t = 0; t < cost.size(); ++t) {
      ASSERT_GE(owner[t], 0);
      ASSERT_LT(owner[t], ranks);
      load[static_cast<std::size_t>(owner[t])] += cost[t];
    }
    // Greedy on decreasing costs: no process exceeds another by more than the largest cost.
    const auto [lo, hi] = std::minmax_element(load.begin(), load.end());
    EXPECT_LE(*hi - *lo, 9.0) << ranks << " ranks";
    EXPECT_EQ(owner, cluster_owners(cost, ranks));  // a function of the costs
  }
  // The heavier first (equal costs by index), each to the least loaded (ties: lower rank).
  EXPECT_EQ(cluster_owners({9, 9, 5, 1}, 2), (std::vector<int>{0, 1, 0, 1}));
  EXPECT_EQ(cluster_owners({1, 5, 9, 9}, 2), (std::vector<int>{1, 0, 0, 1}));
  EXPECT_EQ(cluster_owners({2, 2, 2}, 3), (std::vector<int>{0, 1, 2}));
}

TEST(CpcaSharePacking, ArraysReadBackInOrder) {
  Packer out;
  const std::vector<double> d = {1.5, -2.25};
  const std::uint32_t ids[3] = {7, 8, 9};
  out.put(d.data(), d.size());
  out.put(std::uint64_t{42});
  out.put(ids, 3);
  out.put(static_cast<const float*>(nullptr), 0);
  EXPECT_EQ(out.bytes().size(), 2 * 8 + 8 + 3 * 4u);
  Unpacker in(out.bytes());
  std::vector<double> d2(2);
  in.get(d2.data(), 2);
  EXPECT_EQ(d2, d);
  EXPECT_EQ(in.get<std::uint64_t>(), 42u);
  EXPECT_FALSE(in.done());
  std::uint32_t ids2[3] = {};
  in.get(ids2, 3);
  EXPECT_TRUE(std::equal(ids, ids + 3, ids2));
  EXPECT_TRUE(in.done());
  EXPECT_THROW(in.get<std::uint32_t>(), InternalError);
}

// Ranks of one process: each a thread; all_gather meets at a barrier.
class ThreadTeam {
 public:
  explicit ThreadTeam(int ranks) : sync_(ranks), slots_(static_cast<std::size_t>(ranks)) {}
  std::vector<Bytes> all_gather(int rank, const Bytes& mine) {
    slots_[static_cast<std::size_t>(rank)] = mine;
    sync_.arrive_and_wait();
    std::vector<Bytes> all = slots_;
    sync_.arrive_and_wait();  // every rank has its copy before the slots are reused
    ++exchanges_[static_cast<std::size_t>(rank) % 64];
    return all;
  }
  int exchanges(int rank) const { return exchanges_[static_cast<std::size_t>(rank)]; }

 private:
  std::barrier<> sync_;
  std::vector<Bytes> slots_;
  int exchanges_[64] = {};
};

class ThreadShare final : public CpcaShare {
 public:
  ThreadShare(ThreadTeam& team, int rank, int ranks) : team_(team), rank_(rank), ranks_(ranks) {}
  int rank() const override { return rank_; }
  int processes() const override { return ranks_; }
  std::vector<Bytes> all_gather(const Bytes& mine) override {
    return team_.all_gather(rank_, mine);
  }

 private:
  ThreadTeam& team_;
  int rank_, ranks_;
};

struct Outcome {
  Model model;
  Stats stats;
};

// compress() on `ranks` in-process ranks, one worker thread each; every rank's result.
std::vector<Outcome> shared_runs(const test::GridData& g, Options o, int ranks, int* exchanges) {
  o.threads = 1;
  ThreadTeam team(ranks);
  std::vector<Outcome> runs(static_cast<std::size_t>(ranks));
  std::vector<std::thread> threads;
  for (int r = 0; r < ranks; ++r)
    threads.emplace_back([&, r] {
      ThreadShare share(team, r, ranks);
      Outcome& out = runs[static_cast<std::size_t>(r)];
      out.model = compress(g.x.data(), g.points, g.dims, o, &out.stats, {}, &share);
    });
  for (std::thread& t : threads) t.join();
  *exchanges = team.exchanges(0);
  return runs;
}

void expect_same(const Outcome& a, const Outcome& b) {
  EXPECT_EQ(a.model.clusters, b.model.clusters);
  EXPECT_EQ(a.model.max_pca, b.model.max_pca);
  EXPECT_EQ(a.model.pca_count, b.model.pca_count);
  EXPECT_EQ(a.model.assignment, b.model.assignment);
  EXPECT_EQ(a.model.means, b.model.means);
  EXPECT_EQ(a.model.basis, b.model.basis);
  EXPECT_EQ(a.model.weights, b.model.weights);
  EXPECT_EQ(a.stats.error_history, b.stats.error_history);
  EXPECT_EQ(a.stats.cluster_error, b.stats.cluster_error);
  EXPECT_EQ(a.stats.iterations, b.stats.iterations);
  EXPECT_EQ(a.stats.reseeded, b.stats.reseeded);
  EXPECT_EQ(a.stats.scored_fraction, b.stats.scored_fraction);
}

struct Case {
  std::size_t side, dims, clusters;
  int pca;
  Method method;
  Search search;
  bool adaptive;
};

// Every rank's model is the single-process one: clusters larger than D (scatter matrices) and
// smaller (Gram matrices), a point count that is not a whole number of assignment chunks, all
// three searches (candidates with more clusters than its lists hold, so that the lists and the
// warm refit run), uniform and adaptive n', static and iterative.
TEST(CpcaShareCompress, EveryRankCountMakesTheSingleProcessModel) {
  for (const Case& c : {Case{37, 12, 16, 3, Method::Iterative, Search::Full, false},
                        Case{37, 12, 16, 3, Method::Iterative, Search::ExactBound, true},
                        Case{30, 120, 24, 4, Method::Iterative, Search::ExactBound, false},
                        Case{37, 120, 40, 3, Method::Iterative, Search::Candidates, false},
                        Case{37, 40, 40, 2, Method::Iterative, Search::Candidates, true},
                        Case{30, 120, 24, 4, Method::Iterative, Search::Full, true},
                        Case{30, 40, 12, 2, Method::Static, Search::Full, false},
                        Case{30, 40, 12, 0, Method::Vq, Search::Full, false}}) {
    const test::GridData g = test::grid_data(c.side, c.dims, 0.3, 5);
    Options o;
    o.clusters = c.clusters;
    o.pca = c.pca;
    o.method = c.method;
    o.search = c.search;
    o.adaptive = c.adaptive;
    o.threads = 2;
    Outcome alone;
    alone.model = compress(g.x.data(), g.points, g.dims, o, &alone.stats);
    if (c.method == Method::Iterative) {
      ASSERT_GT(alone.stats.iterations, 0);
    }
    if (c.search == Search::Candidates) {
      ASSERT_LT(alone.stats.scored_fraction, 1.0);  // the lists ran, not the full search
    }
    for (int ranks : {1, 2, 3}) {
      SCOPED_TRACE(std::to_string(ranks) + " ranks, D " + std::to_string(c.dims) + ", search " +
                   to_string(c.search) + (c.adaptive ? ", adaptive" : ""));
      int exchanges = 0;
      const std::vector<Outcome> runs = shared_runs(g, o, ranks, &exchanges);
      EXPECT_GT(exchanges, 0);  // the share was used
      for (const Outcome& r : runs) expect_same(alone, r);
    }
  }
}

// LBG on a sample (Options::lbg_sample), then Lloyd passes over every point: every rank's model
// is the single-process one.
TEST(CpcaShareCompress, SampledLbgMakesTheSingleProcessModel) {
  const test::GridData g = test::grid_data(37, 40, 0.3, 5);
  Options o;
  o.clusters = 40;
  o.pca = 2;
  o.search = Search::Candidates;
  o.lbg_sample = 8;  // 320 of 1369 points
  o.threads = 2;
  Outcome alone;
  alone.model = compress(g.x.data(), g.points, g.dims, o, &alone.stats);
  Options plain = o;
  plain.lbg_sample = 0;
  Stats plain_stats;
  compress(g.x.data(), g.points, g.dims, plain, &plain_stats);
  ASSERT_LT(alone.stats.scored_fraction, plain_stats.scored_fraction);  // the sample was used
  for (int ranks : {2, 3}) {
    SCOPED_TRACE(std::to_string(ranks) + " ranks");
    int exchanges = 0;
    const std::vector<Outcome> runs = shared_runs(g, o, ranks, &exchanges);
    EXPECT_GT(exchanges, 0);
    for (const Outcome& r : runs) expect_same(alone, r);
  }
}

// Empty clusters during Lloyd (duplicate points: K' below K, clusters dropped and re-seeded)
// come out the same.
TEST(CpcaShareCompress, DroppedAndReseededClustersMatch) {
  test::GridData g = test::grid_data(20, 8, 0.0, 3);
  for (std::size_t p = 0; p < g.points; ++p)  // 10 distinct points
    std::copy_n(g.x.data() + (p % 10) * g.dims, g.dims, g.x.data() + p * g.dims);
  Options o;
  o.clusters = 16;
  o.pca = 2;
  o.threads = 2;
  Outcome alone;
  alone.model = compress(g.x.data(), g.points, g.dims, o, &alone.stats);
  ASSERT_LT(alone.model.clusters, 16u);
  int exchanges = 0;
  for (const Outcome& r : shared_runs(g, o, 3, &exchanges)) expect_same(alone, r);
}

}  // namespace
}  // namespace prt::cpca
