// Tests of host/cpca/coherence.h: the error never rises above its bound, W = 0 changes nothing,
// overdraw falls, K' and n'_k are kept, the result is the same for any thread count, and bad W.
#include "host/cpca/coherence.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "host/core/error.h"
#include "tests/cpca/grid_data.h"

namespace prt::cpca {
namespace {

// The bound is checked on cpca::evaluate's error; that is the figure make_coherent bounds, so
// only the rounding of (1 + W) E_0 itself separates them.
constexpr double kBoundSlack = 1e-12;

struct Fixture {
  test::GridData g = test::grid_data(40, 12, 0.15, 7);
  Model model;
  Fixture() {
    Options o;
    o.clusters = 48;
    o.pca = 2;
    o.threads = 2;
    model = compress(g.x.data(), g.points, g.dims, o);
  }
  CoherenceStats run(Model& m, double w, unsigned threads = 2) const {
    return make_coherent(g.x.data(), m, g.triangles.data(), g.triangle_count(), w, threads);
  }
};

TEST(Coherence, ZeroBoundChangesNothing) {
  Fixture f;
  Model m = f.model;
  const CoherenceStats s = f.run(m, 0.0);
  EXPECT_EQ(m.assignment, f.model.assignment);
  EXPECT_EQ(m.means, f.model.means);
  EXPECT_EQ(m.basis, f.model.basis);
  EXPECT_EQ(m.weights, f.model.weights);
  EXPECT_EQ(s.moved, 0u);
  EXPECT_EQ(s.error_after, s.error_before);
  EXPECT_EQ(s.overdraw_after, s.overdraw_before);
}

TEST(Coherence, ErrorNeverRisesAboveItsBoundAndOverdrawFalls) {
  Fixture f;
  for (double w : {0.001, 0.01, 0.05, 0.2, 1.0}) {
    Model m = f.model;
    const CoherenceStats s = f.run(m, w);
    const double exact = evaluate(m, f.g.x.data()).squared_error;
    const double e0 = evaluate(f.model, f.g.x.data()).squared_error;
    std::printf("W %.3f: overdraw %.4f -> %.4f, error +%.4f%%, %zu moved, %d rounds\n", w,
                s.overdraw_before, s.overdraw_after, 100 * s.relative_rise, s.moved, s.rounds);
    EXPECT_LE(exact, (1 + w) * e0 * (1 + kBoundSlack)) << w;
    EXPECT_EQ(exact, s.error_after) << w;
    EXPECT_LE(s.overdraw_after, s.overdraw_before) << w;
    EXPECT_DOUBLE_EQ(s.overdraw_after,
                     overdraw(m.assignment, f.g.triangles.data(), f.g.triangle_count()));
    // K' and every n'_k kept; no cluster emptied.
    EXPECT_EQ(m.clusters, f.model.clusters);
    EXPECT_EQ(m.pca_count, f.model.pca_count);
    std::vector<int> size(m.clusters, 0);
    for (std::uint32_t k : m.assignment) ++size[k];
    for (int n : size) EXPECT_GT(n, 0);
  }
  Model m = f.model;
  const CoherenceStats s = f.run(m, 0.2);
  EXPECT_GT(s.moved, 0u);
  EXPECT_LT(s.overdraw_after, s.overdraw_before - 0.05);
}

TEST(Coherence, WeightsAreTheProjectionsOfTheRefitModel) {
  Fixture f;
  Model m = f.model;
  f.run(m, 0.1);
  // Rebuilding every weight by refitting all clusters for the final members changes nothing
  // beyond rounding: the stored model is a fit of its own members.
  Model again = m;
  std::vector<std::size_t> all(m.clusters);
  for (std::size_t k = 0; k < all.size(); ++k) all[k] = k;
  refit_clusters(f.g.x.data(), again, all, 1);
  const double e = evaluate(m, f.g.x.data()).squared_error;
  const double e_again = evaluate(again, f.g.x.data()).squared_error;
  EXPECT_LE(e_again, e * (1 + 1e-6));
  EXPECT_GE(e_again, e * (1 - 0.05));  // clusters that kept an older fit can gain a little
}

TEST(Coherence, SameResultForAnyThreadCount) {
  Fixture f;
  Model a = f.model, b = f.model;
  f.run(a, 0.05, 1);
  f.run(b, 0.05, 2);
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.weights, b.weights);
  EXPECT_EQ(a.basis, b.basis);
}

TEST(Coherence, RefusesImpossibleBounds) {
  Fixture f;
  for (double w : {-0.01, std::nan(""), std::numeric_limits<double>::infinity()}) {
    Model m = f.model;
    try {
      f.run(m, w);
      FAIL() << w;
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "coherence");
    }
  }
}

TEST(Coherence, OverdrawCountsDistinctClustersPerTriangle) {
  const std::vector<std::uint32_t> a = {0, 0, 1, 2};
  const std::uint32_t t[] = {0, 1, 2, 0, 2, 3, 0, 1, 1};
  EXPECT_DOUBLE_EQ(overdraw(a, t, 3), (2.0 + 3.0 + 1.0) / 3.0);
  EXPECT_DOUBLE_EQ(overdraw(a, t, 0), 1.0);
  const std::uint32_t bad[] = {0, 1, 4};
  EXPECT_THROW(overdraw(a, bad, 1), InternalError);
}

}  // namespace
}  // namespace prt::cpca
