// Tests of host/cpca/cpca.h: the baselines (n' = 0 is VQ, m_c = 1 is one global PCA checked against
// an independent SVD, m_c = P is exact), monotonicity in n' and m_c, iterative against static,
// the stored statistics against evaluate(), the model's invariants (orthonormal vectors, weights
// equal to projections, means equal to cluster means), adaptive n' (budget and target error),
// determinism across thread counts, every corner case the header lists, and bad input.
#include "host/cpca/cpca.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "host/core/error.h"
#include "host/cpca/cpca_gemm.h"

namespace prt::cpca {
namespace {

// Float models of double-precision optima. The basis is rounded to float (|x_i| = 1 to ~6e-8
// per component, so Gram matrices of the stored vectors are I to ~1e-7 * sqrt(D)); 1e-5 leaves
// room for D up to a few thousand.
constexpr double kOrthonormalTolerance = 1e-5;
// Weights against projections recomputed in double: float rounding of the weight (2^-24
// relative) plus the float basis: 1e-5 of |x_p - x_0| bounds both.
constexpr double kWeightTolerance = 1e-5;
// Means against the double mean of the assigned points: one float rounding, 2^-24 relative of
// the largest component; 1e-6 of the data's scale.
constexpr double kMeanTolerance = 1e-6;
// Errors against an independent double-precision SVD: relative 1e-6 of the error itself plus
// 1e-9 of |data|^2 (float rounding of the model: ~1e-14 of |data|^2; near-optimality of the
// basis: second order in its rounding). Measured gaps are below 1e-9 relative.
constexpr double kErrorRelativeTolerance = 1e-6;
constexpr double kErrorFloorFraction = 1e-9;
// "Zero" error of exact cases (every point its own mean, or inside its cluster's span): float
// reconstruction of O(1) data, relative to |data|^2.
constexpr double kZeroErrorFraction = 1e-10;
// Monotonicity allowance: the float assignment may pick a cluster whose error differs from
// the best by rounding (~1e-7 of a point's norm); over the data that is below 1e-7 relative.
constexpr double kMonotoneSlack = 1e-7;

using Data = std::vector<float>;

double squared_norm(const Data& x) {
  double s = 0;
  for (float v : x) s += static_cast<double>(v) * v;
  return s;
}

// G groups of points, each a random mean plus rank-r local variation with decaying spread
// (sigma_i = spread * 0.6^i) and isotropic noise; groups far apart relative to their spread.
Data clustered(std::size_t points, std::size_t dims, std::size_t groups, int rank, double spread,
               double noise, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  std::vector<Eigen::VectorXd> means, bases;
  std::vector<Eigen::MatrixXd> local;
  for (std::size_t g = 0; g < groups; ++g) {
    Eigen::VectorXd m(static_cast<Eigen::Index>(dims));
    for (auto& v : m) v = 4.0 * normal(rng);
    means.push_back(m);
    Eigen::MatrixXd b(static_cast<Eigen::Index>(dims), rank);
    for (Eigen::Index i = 0; i < b.size(); ++i) b.data()[i] = normal(rng);
    local.push_back(b.householderQr().householderQ() *
                    Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(dims), rank));
  }
  Data x(points * dims);
  for (std::size_t p = 0; p < points; ++p) {
    const std::size_t g = p % groups;
    Eigen::VectorXd v = means[g];
    for (int i = 0; i < rank; ++i) v += local[g].col(i) * (spread * std::pow(0.6, i) * normal(rng));
    for (std::size_t j = 0; j < dims; ++j)
      x[p * dims + j] = static_cast<float>(v(static_cast<Eigen::Index>(j)) + noise * normal(rng));
  }
  return x;
}

// Points with a decaying spectrum around a common offset: sigma_j = 0.7^j along random axes.
Data decaying(std::size_t points, std::size_t dims, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Eigen::MatrixXd axes(static_cast<Eigen::Index>(dims), static_cast<Eigen::Index>(dims));
  for (Eigen::Index i = 0; i < axes.size(); ++i) axes.data()[i] = normal(rng);
  const Eigen::MatrixXd q = axes.householderQr().householderQ();
  Data x(points * dims);
  for (std::size_t p = 0; p < points; ++p) {
    Eigen::VectorXd v = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(dims), 1.5);
    for (std::size_t j = 0; j < dims; ++j)
      v += q.col(static_cast<Eigen::Index>(j)) *
           (std::pow(0.7, static_cast<double>(j)) * normal(rng));
    for (std::size_t j = 0; j < dims; ++j)
      x[p * dims + j] = static_cast<float>(v(static_cast<Eigen::Index>(j)));
  }
  return x;
}

// The error of one global PCA with n vectors, independently: the discarded squared singular
// values of the centred data (Eigen's BDCSVD, double).
double global_pca_error(const Data& x, std::size_t points, std::size_t dims, int n) {
  Eigen::MatrixXd m(static_cast<Eigen::Index>(points), static_cast<Eigen::Index>(dims));
  for (std::size_t p = 0; p < points; ++p)
    for (std::size_t j = 0; j < dims; ++j)
      m(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(j)) = x[p * dims + j];
  const Eigen::RowVectorXd mean = m.colwise().mean();
  m.rowwise() -= mean;
  const Eigen::VectorXd s = Eigen::BDCSVD<Eigen::MatrixXd>(m).singularValues();
  double e = 0;
  for (Eigen::Index i = n; i < s.size(); ++i) e += s(i) * s(i);
  return e;
}

Options opts(std::size_t clusters, int pca, Method method, unsigned threads = 2) {
  Options o;
  o.clusters = clusters;
  o.pca = pca;
  o.method = method;
  o.threads = threads;
  return o;
}

struct Result {
  Model model;
  Stats stats;
};

Result run(const Data& x, std::size_t points, std::size_t dims, const Options& o) {
  Result r;
  r.model = compress(x.data(), points, dims, o, &r.stats);
  return r;
}

bool all_finite(const std::vector<float>& v) {
  return std::all_of(v.begin(), v.end(), [](float f) { return std::isfinite(f); });
}

// The header's model contract: sizes, zero padding, orthonormal vectors, weights equal to the
// projections, means equal to the means of the assigned points.
void expect_model_contract(const Model& m, const Data& x) {
  const std::size_t P = m.points, D = m.dims, K = m.clusters;
  const std::size_t s = static_cast<std::size_t>(m.max_pca);
  ASSERT_EQ(m.pca_count.size(), K);
  ASSERT_EQ(m.means.size(), K * D);
  ASSERT_EQ(m.basis.size(), K * s * D);
  ASSERT_EQ(m.assignment.size(), P);
  ASSERT_EQ(m.weights.size(), P * s);
  EXPECT_TRUE(all_finite(m.means) && all_finite(m.basis) && all_finite(m.weights));
  int largest = 0;
  for (int n : m.pca_count) {
    EXPECT_GE(n, 0);
    largest = std::max(largest, n);
  }
  EXPECT_EQ(largest, m.max_pca);
  std::vector<std::size_t> size(K, 0);
  for (std::uint32_t k : m.assignment) {
    ASSERT_LT(k, K);
    ++size[k];
  }
  double scale = 0;
  for (float v : x) scale = std::max(scale, static_cast<double>(std::abs(v)));
  for (std::size_t k = 0; k < K; ++k) {
    EXPECT_GT(size[k], 0u) << "cluster " << k << " is empty";
    const std::size_t n = static_cast<std::size_t>(m.pca_count[k]);
    const float* b = m.basis.data() + k * s * D;
    for (std::size_t i = 0; i < s; ++i)
      for (std::size_t i2 = i; i2 < s; ++i2) {
        double dot = 0;
        for (std::size_t j = 0; j < D; ++j)
          dot += static_cast<double>(b[i * D + j]) * b[i2 * D + j];
        if (i < n && i2 < n) {
          EXPECT_NEAR(dot, i == i2 ? 1.0 : 0.0, kOrthonormalTolerance) << "cluster " << k;
        } else if (i == i2) {
          EXPECT_EQ(dot, 0.0) << "padding row " << i << " of cluster " << k;
        }
      }
    std::vector<double> mean(D, 0.0);
    for (std::size_t p = 0; p < P; ++p)
      if (m.assignment[p] == k)
        for (std::size_t j = 0; j < D; ++j) mean[j] += x[p * D + j];
    for (std::size_t j = 0; j < D; ++j)
      EXPECT_NEAR(m.means[k * D + j], mean[j] / static_cast<double>(size[k]),
                  kMeanTolerance * std::max(scale, 1.0))
          << "cluster " << k << " component " << j;
  }
  for (std::size_t p = 0; p < P; ++p) {
    const std::size_t k = m.assignment[p], n = static_cast<std::size_t>(m.pca_count[k]);
    double centred = 0;
    for (std::size_t j = 0; j < D; ++j) {
      const double v = static_cast<double>(x[p * D + j]) - m.means[k * D + j];
      centred += v * v;
    }
    for (std::size_t i = 0; i < s; ++i) {
      const float w = m.weights[p * s + i];
      if (i >= n) {
        EXPECT_EQ(w, 0.0f);
        continue;
      }
      double proj = 0;
      for (std::size_t j = 0; j < D; ++j)
        proj +=
            (static_cast<double>(x[p * D + j]) - m.means[k * D + j]) * m.basis[(k * s + i) * D + j];
      EXPECT_NEAR(w, proj, kWeightTolerance * std::max(std::sqrt(centred), 1e-30))
          << "point " << p << " weight " << i;
    }
  }
}

void expect_same_model(const Model& a, const Model& b) {
  EXPECT_EQ(a.clusters, b.clusters);
  EXPECT_EQ(a.max_pca, b.max_pca);
  EXPECT_EQ(a.pca_count, b.pca_count);
  EXPECT_EQ(a.assignment, b.assignment);
  EXPECT_EQ(a.means, b.means);
  EXPECT_EQ(a.basis, b.basis);
  EXPECT_EQ(a.weights, b.weights);
}

// ------------------------------------------------------------------ options and bad input

TEST(CpcaOptions, MethodNamesRoundTrip) {
  for (Method m : {Method::Vq, Method::Static, Method::Iterative})
    EXPECT_EQ(parse_method(to_string(m)), m);
  EXPECT_STREQ(to_string(Method::Vq), "vq");
  EXPECT_STREQ(to_string(Method::Static), "static");
  EXPECT_STREQ(to_string(Method::Iterative), "iterative");
  try {
    parse_method("kmeans");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "method");
  }
}

TEST(CpcaOptions, SearchNamesRoundTrip) {
  for (Search m : {Search::Full, Search::ExactBound, Search::Candidates})
    EXPECT_EQ(parse_search(to_string(m)), m);
  EXPECT_STREQ(to_string(Search::Full), "full");
  EXPECT_STREQ(to_string(Search::ExactBound), "exact-bound");
  EXPECT_STREQ(to_string(Search::Candidates), "candidates");
  EXPECT_EQ(Options{}.search, Search::Full);  // the documented default
  try {
    parse_search("nearest");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "search");
    EXPECT_TRUE(e.is_value());
  }
}

TEST(CpcaOptions, BadOptionsGiveInputErrorNamingTheValue) {
  struct Case {
    const char* flag;
    Options o;
  };
  std::vector<Case> cases;
  auto add = [&](const char* flag, auto change) {
    Options o;
    change(o);
    cases.push_back({flag, o});
  };
  add("clusters", [](Options& o) { o.clusters = 0; });
  add("pca", [](Options& o) { o.pca = -1; });
  add("pca", [](Options& o) { o.pca = kMaxPca + 1; });
  add("pca_max", [](Options& o) { o.pca_max = -1; });
  add("pca_max", [](Options& o) { o.pca_max = kMaxPca + 1; });
  add("pca_max", [](Options& o) {
    o.adaptive = true;
    o.pca = 8;
    o.pca_max = 4;
  });
  add("adaptive", [](Options& o) {
    o.adaptive = true;
    o.method = Method::Vq;
  });
  add("target_error", [](Options& o) {
    o.adaptive = true;
    o.target_error = -0.1;
  });
  add("target_error", [](Options& o) {
    o.adaptive = true;
    o.target_error = 1.0;
  });
  add("target_error", [](Options& o) {
    o.adaptive = true;
    o.target_error = std::numeric_limits<double>::quiet_NaN();
  });
  add("target_error", [](Options& o) { o.target_error = 0.01; });  // without --adaptive
  add("max_iterations", [](Options& o) { o.max_iterations = -1; });
  add("lloyd_iterations", [](Options& o) { o.lloyd_iterations = -1; });
  add("lbg_sample", [](Options& o) { o.lbg_sample = kMaxLbgSample + 1; });
  add("search", [](Options& o) { o.search = static_cast<Search>(7); });
  const Data x = {1, 2, 3, 4};
  for (const Case& c : cases) {
    try {
      validate_options(c.o);
      ADD_FAILURE() << c.flag << ": expected InputError";
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), c.flag);
      EXPECT_TRUE(e.is_value());
    }
    // compress validates before it looks at the data.
    EXPECT_THROW(compress(x.data(), 2, 2, c.o), InputError) << c.flag;
  }
  Options fine;
  fine.adaptive = true;
  fine.target_error = 0.5;
  EXPECT_NO_THROW(validate_options(fine));
  EXPECT_NO_THROW(validate_options(Options{}));
}

TEST(CpcaInput, NonFiniteValueGivesInputError) {
  for (float bad : {std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity(),
                    -std::numeric_limits<float>::infinity()}) {
    Data x = clustered(20, 3, 2, 1, 1.0, 0.01, 1);
    x[17] = bad;
    try {
      compress(x.data(), 20, 3, opts(4, 1, Method::Iterative));
      FAIL() << "expected InputError";
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "data");
      EXPECT_NE(std::string(e.what()).find("point 5"), std::string::npos) << e.what();
    }
  }
}

TEST(CpcaInput, PointsWithoutDimensionsGiveInputError) {
  const float dummy = 0;
  EXPECT_THROW(compress(&dummy, 3, 0, opts(2, 1, Method::Static)), InputError);
}

TEST(CpcaInput, ReconstructOutOfRangeIsInternalError) {
  const Data x = clustered(10, 4, 2, 1, 1.0, 0.0, 2);
  const Model m = compress(x.data(), 10, 4, opts(2, 1, Method::Static));
  float out[4];
  EXPECT_THROW(reconstruct(m, 10, out), InternalError);
}

TEST(CpcaInput, MalformedModelIsInternalError) {
  const Data x = clustered(10, 4, 2, 1, 1.0, 0.0, 2);
  const Model good = compress(x.data(), 10, 4, opts(2, 1, Method::Static));
  float out[4];
  Model m = good;
  m.weights.pop_back();
  EXPECT_THROW(evaluate(m, x.data()), InternalError);
  EXPECT_THROW(reconstruct(m, 0, out), InternalError);
  m = good;
  m.pca_count[0] = m.max_pca + 1;
  EXPECT_THROW(evaluate(m, x.data()), InternalError);
  m = good;
  m.assignment[3] = static_cast<std::uint32_t>(m.clusters);
  EXPECT_THROW(evaluate(m, x.data()), InternalError);
  EXPECT_THROW(reconstruct(m, 3, out), InternalError);
}

// ------------------------------------------------------------------ the baselines

TEST(CpcaBaselines, PcaZeroStaticIsVq) {
  const std::size_t P = 600, D = 16;
  const Data x = clustered(P, D, 12, 3, 1.0, 0.05, 3);
  const Result vq = run(x, P, D, opts(16, 0, Method::Vq));
  const Result st = run(x, P, D, opts(16, 0, Method::Static));
  expect_same_model(vq.model, st.model);
  EXPECT_EQ(vq.stats.squared_error, st.stats.squared_error);
  EXPECT_EQ(vq.model.max_pca, 0);
  // The VQ error, independently: every point against its cluster's mean.
  double e = 0;
  for (std::size_t p = 0; p < P; ++p)
    for (std::size_t j = 0; j < D; ++j) {
      const double v =
          static_cast<double>(x[p * D + j]) - vq.model.means[vq.model.assignment[p] * D + j];
      e += v * v;
    }
  EXPECT_NEAR(vq.stats.squared_error, e, 1e-12 * e);
  EXPECT_EQ(vq.stats.error_history.size(), 1u);
  EXPECT_DOUBLE_EQ(vq.stats.error_history[0], vq.stats.squared_error);
  // Vq ignores --pca.
  expect_same_model(run(x, P, D, opts(16, 5, Method::Vq)).model, vq.model);
}

TEST(CpcaBaselines, OneClusterIsGlobalPcaScatterPath) {
  const std::size_t P = 400, D = 24;  // m >= D: the D x D scatter matrix
  const Data x = decaying(P, D, 4);
  const double norm = squared_norm(x);
  for (Method method : {Method::Static, Method::Iterative})
    for (int n : {0, 1, 2, 4, 8, 23, 24}) {
      const Result r = run(x, P, D, opts(1, n, method));
      const double svd = global_pca_error(x, P, D, n);
      EXPECT_EQ(r.model.clusters, 1u);
      EXPECT_NEAR(r.stats.squared_error, svd,
                  kErrorRelativeTolerance * svd + kErrorFloorFraction * norm)
          << to_string(method) << " n' = " << n;
      expect_model_contract(r.model, x);
    }
}

TEST(CpcaBaselines, OneClusterIsGlobalPcaGramPath) {
  const std::size_t P = 30, D = 80;  // m < D: the m x m Gram matrix
  const Data x = decaying(P, D, 5);
  const double norm = squared_norm(x);
  for (int n : {1, 3, 8, 29, 40}) {
    const Result r = run(x, P, D, opts(1, n, Method::Static));
    const double svd = global_pca_error(x, P, D, n);
    EXPECT_NEAR(r.stats.squared_error, svd,
                kErrorRelativeTolerance * svd + kErrorFloorFraction * norm)
        << "n' = " << n;
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaBaselines, OneClusterWithRepeatedEigenvalues) {
  // Points +-2 e_j for j < 6: six equal eigenvalues (8 each), so every n'-subset of the axes is
  // optimal and the error is (6 - n') * 8 exactly. Exercises the eigensolver's handling of
  // coincident eigenvalues (perturbed shifts, reorthogonalisation) in both paths.
  for (std::size_t D : {8u, 30u}) {  // m = 12 >= D: scatter matrix; m < D: Gram matrix
    Data x(12 * D, 0.0f);
    for (std::size_t j = 0; j < 6; ++j) {
      x[(2 * j) * D + j] = 2.0f;
      x[(2 * j + 1) * D + j] = -2.0f;
    }
    for (int n = 0; n <= 7; ++n) {
      const Result r = run(x, 12, D, opts(1, n, Method::Static));
      EXPECT_NEAR(r.stats.squared_error, 8.0 * std::max(6 - n, 0), 1e-5)
          << "D " << D << " n' " << n;
      expect_model_contract(r.model, x);
    }
  }
}

TEST(CpcaBaselines, AsManyClustersAsPointsIsExact) {
  const std::size_t P = 64, D = 10;
  const Data x = decaying(P, D, 6);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    const Result r = run(x, P, D, opts(P, 2, method));
    EXPECT_EQ(r.model.clusters, P) << to_string(method);
    EXPECT_LE(r.stats.squared_error, kZeroErrorFraction * squared_norm(x)) << to_string(method);
    expect_model_contract(r.model, x);
  }
}

// ------------------------------------------------------------------ monotonicity

TEST(CpcaMonotone, ErrorFallsAsPcaGrows) {
  const std::size_t P = 900, D = 20;
  const Data x = clustered(P, D, 10, 6, 1.0, 0.02, 7);
  for (Method method : {Method::Static, Method::Iterative}) {
    double previous = std::numeric_limits<double>::infinity();
    for (int n = 0; n <= 8; ++n) {
      const Result r = run(x, P, D, opts(8, n, method));
      EXPECT_LE(r.stats.squared_error, previous * (1 + kMonotoneSlack))
          << to_string(method) << " n' = " << n;
      previous = r.stats.squared_error;
    }
  }
}

TEST(CpcaMonotone, ErrorFallsAsClustersDouble) {
  const std::size_t P = 1200, D = 16;
  const Data x = clustered(P, D, 24, 3, 1.0, 0.05, 8);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    double previous = std::numeric_limits<double>::infinity();
    for (std::size_t k = 1; k <= 64; k *= 2) {
      const Result r = run(x, P, D, opts(k, method == Method::Vq ? 0 : 2, method));
      EXPECT_EQ(r.model.clusters, k);
      EXPECT_LE(r.stats.squared_error, previous * (1 + kMonotoneSlack))
          << to_string(method) << " clusters " << k;
      previous = r.stats.squared_error;
    }
  }
}

TEST(CpcaMonotone, IterativeNeverWorseThanStatic) {
  const std::size_t P = 800, D = 18;
  for (unsigned seed = 1; seed <= 4; ++seed) {
    const Data x = clustered(P, D, 9, 4, 1.0, 0.1, 20 + seed);
    Options o = opts(12, 2, Method::Static);
    o.seed = seed;
    const Result st = run(x, P, D, o);
    o.method = Method::Iterative;
    const Result it = run(x, P, D, o);
    EXPECT_LE(it.stats.squared_error, st.stats.squared_error * (1 + kMonotoneSlack)) << seed;
    // Same start: the iterative history begins with the static figures.
    ASSERT_GE(it.stats.error_history.size(), 2u);
    EXPECT_EQ(it.stats.error_history[0], st.stats.error_history[0]);
    EXPECT_EQ(it.stats.error_history[1], st.stats.error_history[1]);
    for (std::size_t i = 2; i < it.stats.error_history.size(); ++i)
      EXPECT_LE(it.stats.error_history[i], it.stats.error_history[i - 1]);
    EXPECT_EQ(static_cast<std::size_t>(it.stats.iterations) + 2, it.stats.error_history.size());
    EXPECT_LE(it.stats.iterations, o.max_iterations);
  }
}

TEST(CpcaMonotone, IterationCapIsRespected) {
  const std::size_t P = 800, D = 18;
  const Data x = clustered(P, D, 9, 4, 1.0, 0.1, 30);
  Options o = opts(12, 2, Method::Iterative);
  o.max_iterations = 1;
  EXPECT_LE(run(x, P, D, o).stats.iterations, 1);
  o.max_iterations = 0;
  const Result zero = run(x, P, D, o);
  EXPECT_EQ(zero.stats.iterations, 0);
  o.method = Method::Static;
  expect_same_model(zero.model, run(x, P, D, o).model);
}

// ------------------------------------------------------------------ statistics and contract

TEST(CpcaStats, ReportedErrorEqualsEvaluate) {
  const std::size_t P = 700, D = 12;
  const Data x = clustered(P, D, 7, 3, 1.0, 0.05, 9);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative})
    for (bool adaptive : {false, true}) {
      if (adaptive && method == Method::Vq) continue;
      Options o = opts(10, 2, method);
      o.adaptive = adaptive;
      const Result r = run(x, P, D, o);
      const Stats e = evaluate(r.model, x.data());
      EXPECT_EQ(r.stats.squared_error, e.squared_error);
      EXPECT_EQ(r.stats.data_squared_norm, e.data_squared_norm);
      EXPECT_EQ(r.stats.relative_error, e.relative_error);
      EXPECT_EQ(r.stats.cluster_error, e.cluster_error);
      EXPECT_EQ(r.stats.cluster_size, e.cluster_size);
      EXPECT_EQ(r.stats.average_pca, e.average_pca);
      EXPECT_NEAR(r.stats.data_squared_norm, squared_norm(x), 1e-12 * squared_norm(x));
      EXPECT_NEAR(r.stats.relative_error, r.stats.squared_error / squared_norm(x), 1e-15);
      // The history's last entry is the same model's error, from the per-cluster figures.
      EXPECT_NEAR(r.stats.error_history.back(), r.stats.squared_error,
                  1e-9 * r.stats.squared_error + kErrorFloorFraction * squared_norm(x));
      EXPECT_GE(r.stats.seconds, 0.0);
      // Recompute squared error by hand from reconstruct().
      double by_hand = 0;
      std::vector<float> y(D);
      for (std::size_t p = 0; p < P; ++p) {
        reconstruct(r.model, p, y.data());
        for (std::size_t j = 0; j < D; ++j) {
          const double v = static_cast<double>(x[p * D + j]) - y[j];
          by_hand += v * v;
        }
      }
      EXPECT_NEAR(by_hand, r.stats.squared_error, 1e-12 * by_hand);
    }
}

TEST(CpcaStats, StorageFloatsFollowsTheFormula) {
  const std::size_t P = 300, D = 9;
  const Data x = clustered(P, D, 5, 3, 1.0, 0.05, 10);
  Options o = opts(6, 2, Method::Static);
  o.adaptive = true;
  const Model m = compress(x.data(), P, D, o);
  double expected = static_cast<double>(m.clusters * D + P);
  for (int n : m.pca_count) expected += static_cast<double>(n) * D;
  for (std::uint32_t k : m.assignment) expected += m.pca_count[k];
  EXPECT_EQ(storage_floats(m), expected);
}

TEST(CpcaContract, StaticModelIsOrthonormalProjectedAndCentred) {
  const std::size_t P = 500, D = 14;
  const Data x = clustered(P, D, 6, 4, 1.0, 0.05, 11);
  const Result r = run(x, P, D, opts(8, 3, Method::Static));
  EXPECT_EQ(r.model.max_pca, 3);
  expect_model_contract(r.model, x);
}

TEST(CpcaContract, IterativeModelIsOrthonormalProjectedAndCentred) {
  const std::size_t P = 500, D = 14;
  const Data x = clustered(P, D, 6, 4, 1.0, 0.05, 11);
  const Result r = run(x, P, D, opts(8, 3, Method::Iterative));
  EXPECT_GE(r.stats.iterations, 1);
  expect_model_contract(r.model, x);
}

TEST(CpcaContract, ClusterCountNotAPowerOfTwo) {
  const std::size_t P = 400, D = 6;
  const Data x = clustered(P, D, 20, 2, 1.0, 0.1, 12);
  for (std::size_t k : {3u, 5u, 12u, 33u}) {
    const Result r = run(x, P, D, opts(k, 1, Method::Iterative));
    EXPECT_EQ(r.model.clusters, k);
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaContract, ProgressReportsPhasesFromTheCallingThread) {
  const std::size_t P = 300, D = 8;
  const Data x = clustered(P, D, 6, 2, 1.0, 0.1, 13);
  std::vector<std::string> phases;
  const std::thread::id caller = std::this_thread::get_id();
  bool same_thread = true;
  Options o = opts(8, 2, Method::Iterative);
  o.adaptive = true;
  compress(x.data(), P, D, o, nullptr, [&](const char* phase, int, int, double error) {
    same_thread = same_thread && std::this_thread::get_id() == caller;
    EXPECT_TRUE(std::isfinite(error));
    if (phases.empty() || phases.back() != phase) phases.push_back(phase);
  });
  EXPECT_TRUE(same_thread);
  int iterate_steps = 0;
  Stats st;
  compress(x.data(), P, D, o, &st, [&](const char* phase, int, int, double) {
    iterate_steps += std::string(phase) == "iterate";
  });
  EXPECT_EQ(iterate_steps, st.iterations);
  ASSERT_GE(phases.size(), 3u);
  EXPECT_EQ(phases.front(), "lbg");
  EXPECT_EQ(phases[1], "pca");
  EXPECT_EQ(phases.back(), "adapt");
}

// ------------------------------------------------------------------ determinism

TEST(CpcaDeterminism, ThreadCountDoesNotChangeTheModel) {
  const std::size_t P = 3000, D = 20;  // a dozen assignment chunks, passes that reuse scores
  const Data x = clustered(P, D, 13, 4, 1.0, 0.05, 14);
  for (bool adaptive : {false, true}) {
    Options o = opts(20, 3, Method::Iterative, 1);
    o.adaptive = adaptive;
    const Result one = run(x, P, D, o);
    for (unsigned t : {2u, 3u, 8u}) {
      o.threads = t;
      const Result many = run(x, P, D, o);
      expect_same_model(one.model, many.model);
      EXPECT_EQ(one.stats.squared_error, many.stats.squared_error);
      EXPECT_EQ(one.stats.error_history, many.stats.error_history);
      EXPECT_EQ(one.stats.iterations, many.stats.iterations);
    }
  }
}

// ------------------------------------------------------------------ exact-bound search

// The exact-bound search against the full search (the reference): the same model byte for byte,
// hence the same error (within 1.01 x trivially), while it scores only part of the clusters.
// Well-separated groups (the bound rules most clusters out) and overlapping ones (many
// candidates, near-ties), uniform and adaptive n', n' from 1 to 8.
TEST(CpcaSearch, ExactBoundMakesTheFullSearchsModel) {
  struct Case {
    std::size_t groups, clusters;
    int pca;
    double spread, noise;
    bool adaptive;
  };
  const std::size_t P = 2400, D = 24;
  for (const Case& c : {Case{16, 32, 3, 1.0, 0.05, false}, Case{16, 32, 1, 1.0, 0.05, false},
                        Case{6, 40, 8, 3.0, 0.5, false}, Case{16, 24, 2, 1.0, 0.2, true}}) {
    const Data x = clustered(P, D, c.groups, 4, c.spread, c.noise, 31);
    Options o = opts(c.clusters, c.pca, Method::Iterative);
    o.adaptive = c.adaptive;
    o.search = Search::Full;
    const Result full = run(x, P, D, o);
    o.search = Search::ExactBound;
    const Result cand = run(x, P, D, o);
    SCOPED_TRACE("clusters " + std::to_string(c.clusters) + " pca " + std::to_string(c.pca));
    expect_same_model(full.model, cand.model);
    EXPECT_EQ(full.stats.squared_error, cand.stats.squared_error);
    EXPECT_EQ(full.stats.error_history, cand.stats.error_history);
    EXPECT_LE(cand.stats.relative_error, 1.01 * full.stats.relative_error);
    EXPECT_GT(full.stats.iterations, 0);
    EXPECT_EQ(full.stats.scored_fraction, 1.0);
    EXPECT_LT(cand.stats.scored_fraction, 1.0);  // it did skip clusters
  }
}

// On well-separated groups with as many clusters as groups, every point's own cluster is
// proven best for nearly all points: the search scores little beyond LBG's full Lloyd passes.
TEST(CpcaSearch, TightBoundScoresFewClusters) {
  const std::size_t P = 3200, D = 24;
  const Data x = clustered(P, D, 32, 3, 1.0, 0.01, 32);
  Options o = opts(32, 3, Method::Iterative);
  o.lloyd_iterations = 0;  // LBG alone would leave points to move
  o.search = Search::Full;
  const Result full = run(x, P, D, o);
  o.search = Search::ExactBound;
  const Result cand = run(x, P, D, o);
  expect_same_model(full.model, cand.model);
  ASSERT_GT(cand.stats.iterations, 0);
  EXPECT_LT(cand.stats.scored_fraction, 0.8);
}

// ------------------------------------------------------------------ candidate search

// The candidate search (nearest-mean lists, warm-started refits) is an approximation: within
// this factor of the full search's relative error (the target).
constexpr double kCandidateErrorFactor = 1.01;

// Overlapping groups and more clusters than a list holds (32), so that the lists exclude
// clusters and points do move in the passes; n' 2 and 6.
TEST(CpcaSearch, CandidatesStayWithinOnePercentOfTheFullSearch) {
  const std::size_t P = 6000, D = 24;
  for (int pca : {2, 6}) {
    const Data x = clustered(P, D, 48, 4, 1.5, 0.3, 34);
    Options o = opts(96, pca, Method::Iterative);
    o.search = Search::Full;
    const Result full = run(x, P, D, o);
    o.search = Search::Candidates;
    const Result cand = run(x, P, D, o);
    SCOPED_TRACE("pca " + std::to_string(pca));
    expect_model_contract(cand.model, x);
    ASSERT_GT(cand.stats.iterations, 0);
    EXPECT_LE(cand.stats.relative_error, kCandidateErrorFactor * full.stats.relative_error);
    // Never worse than the static fit it starts from.
    EXPECT_LE(cand.stats.error_history.back(), cand.stats.error_history[1]);
    EXPECT_LT(cand.stats.scored_fraction, full.stats.scored_fraction);
  }
}

// 1, 2 and 3 threads give the same model byte for byte, for both searches that skip clusters
// (the candidate search with more clusters than a list holds).
TEST(CpcaSearch, ThreadCountDoesNotChangeTheModel) {
  const std::size_t P = 4000, D = 40;
  for (Search search : {Search::ExactBound, Search::Candidates}) {
    const bool exact = search == Search::ExactBound;
    const Data x =
        exact ? clustered(P, D, 13, 4, 1.0, 0.3, 33) : clustered(P, D, 40, 4, 1.0, 0.3, 35);
    Options o = opts(exact ? 24 : 64, 4, Method::Iterative, 1);
    o.search = search;
    const Result one = run(x, P, D, o);
    ASSERT_GT(one.stats.iterations, 0);
    for (unsigned threads : {2u, 3u}) {
      o.threads = threads;
      const Result many = run(x, P, D, o);
      SCOPED_TRACE(std::string(to_string(search)) + ", threads " + std::to_string(threads));
      expect_same_model(one.model, many.model);
      EXPECT_EQ(one.stats.error_history, many.stats.error_history);
      EXPECT_EQ(one.stats.scored_fraction, many.stats.scored_fraction);
    }
  }
}

// LBG on a sample (Options::lbg_sample): the same model for 1, 2 and 3 threads; LBG really ran
// on the sample (fewer scores than LBG on every point); the candidate search from it stays
// within the factor of the full search with LBG on every point on this data.
TEST(CpcaSearch, SampledLbgIsThreadIndependentAndWithinTheBound) {
  const std::size_t P = 6000, D = 24;
  const Data x = clustered(P, D, 48, 4, 1.5, 0.3, 34);
  Options o = opts(96, 4, Method::Iterative, 1);
  o.search = Search::Full;
  const Result full = run(x, P, D, o);
  o.search = Search::Candidates;
  const Result whole = run(x, P, D, o);
  o.lbg_sample = 16;  // 1536 of the 6000 points
  const Result one = run(x, P, D, o);
  expect_model_contract(one.model, x);
  EXPECT_EQ(one.model.clusters, 96u);
  ASSERT_GT(one.stats.iterations, 0);
  EXPECT_LT(one.stats.scored_fraction, whole.stats.scored_fraction);
  EXPECT_LE(one.stats.relative_error, kCandidateErrorFactor * full.stats.relative_error);
  for (unsigned threads : {2u, 3u}) {
    o.threads = threads;
    const Result many = run(x, P, D, o);
    SCOPED_TRACE("threads " + std::to_string(threads));
    expect_same_model(one.model, many.model);
    EXPECT_EQ(one.stats.error_history, many.stats.error_history);
    EXPECT_EQ(one.stats.scored_fraction, many.stats.scored_fraction);
  }
}

// A sample with too few distinct points for the clusters (every sampled point, floor(i P / S),
// the same, the others spread over 30 distinct points): LBG falls back to every point and the
// model is the plain LBG's, byte for byte; a sample above half the points is not drawn at all.
TEST(CpcaSearch, SampledLbgFallsBackToEveryPoint) {
  const std::size_t P = 3000, D = 8, K = 28, per = 2, S = K * per;
  const Data distinct = clustered(31, D, 6, 2, 1.0, 0.2, 36);
  Data x(P * D);
  for (std::size_t p = 0; p < P; ++p)
    std::copy_n(distinct.data() + (p % 30) * D, D, x.data() + p * D);
  for (std::size_t i = 0; i < S; ++i) std::copy_n(distinct.data() + 30 * D, D, x.data() + i * P / S * D);
  Options o = opts(K, 2, Method::Iterative);
  const Result plain = run(x, P, D, o);
  o.lbg_sample = per;
  expect_same_model(plain.model, run(x, P, D, o).model);
  o.lbg_sample = P / (2 * K) + 1;  // 2 K s > P: no sample
  expect_same_model(plain.model, run(x, P, D, o).model);
  EXPECT_EQ(plain.model.clusters, K);
}

TEST(CpcaDeterminism, SameSeedSameModel) {
  const std::size_t P = 600, D = 10;
  const Data x = clustered(P, D, 9, 3, 1.0, 0.1, 15);
  Options o = opts(12, 2, Method::Iterative);
  o.seed = 99;
  expect_same_model(run(x, P, D, o).model, run(x, P, D, o).model);
  o.seed = 100;  // another seed: another valid model
  expect_model_contract(run(x, P, D, o).model, x);
}

// ------------------------------------------------------------------ adaptive n'

// Uneven clusters: half the groups are rank 0 (one point repeated), half have rank 6.
Data uneven(std::size_t points, std::size_t dims, unsigned seed) {
  const Data spread = clustered(points, dims, 8, 6, 1.0, 0.0, seed);
  Data x = spread;
  for (std::size_t p = 0; p < points; ++p)
    if ((p % 8) % 2 == 0)  // groups 0, 2, 4, 6: every point equal to the group's first
      std::copy_n(spread.data() + (p % 8) * dims, dims, x.data() + p * dims);
  return x;
}

TEST(CpcaAdaptive, BeatsUniformAtTheSameAverageCount) {
  const std::size_t P = 800, D = 20;
  const Data x = uneven(P, D, 16);
  for (Method method : {Method::Static, Method::Iterative}) {
    Options o = opts(8, 2, method);
    const Result uniform = run(x, P, D, o);
    o.adaptive = true;
    const Result adaptive = run(x, P, D, o);
    EXPECT_LE(adaptive.stats.average_pca, 2.0 + 1e-12);
    EXPECT_LT(adaptive.stats.squared_error, 0.5 * uniform.stats.squared_error)
        << to_string(method) << ": adaptive " << adaptive.stats.squared_error << ", uniform "
        << uniform.stats.squared_error;
    // The rank-0 clusters get no vectors.
    for (std::size_t k = 0; k < adaptive.model.clusters; ++k) {
      if (adaptive.stats.cluster_error[k] == 0 && uniform.stats.cluster_error[k] == 0) {
        EXPECT_EQ(adaptive.model.pca_count[k], 0) << "cluster " << k;
      }
    }
    expect_model_contract(adaptive.model, x);
  }
}

TEST(CpcaAdaptive, BudgetIsRespected) {
  const std::size_t P = 900, D = 16;
  const Data x = clustered(P, D, 10, 8, 1.0, 0.05, 17);
  for (int pca : {0, 1, 3, 5}) {
    Options o = opts(12, pca, Method::Static);
    o.adaptive = true;
    const Result r = run(x, P, D, o);
    EXPECT_LE(r.stats.average_pca, pca + 1e-12) << pca;
    const int cap = std::max(2 * pca, 1);
    for (int n : r.model.pca_count) EXPECT_LE(n, cap);
    // Never worse than uniform at the same budget.
    Options u = opts(12, pca, Method::Static);
    EXPECT_LE(r.stats.squared_error, run(x, P, D, u).stats.squared_error * (1 + kMonotoneSlack));
  }
}

TEST(CpcaAdaptive, TargetErrorStopsWhenMet) {
  const std::size_t P = 800, D = 20;
  const Data x = uneven(P, D, 18);
  Options o = opts(8, 4, Method::Static);
  o.adaptive = true;
  o.pca_max = 12;
  const Result none = run(x, P, D, opts(8, 0, Method::Static));
  double previous_vectors = -1;
  for (double target : {0.5, 0.1, 0.01, 1e-3, 1e-4}) {
    const double goal = target * none.stats.relative_error;
    o.target_error = goal;
    const Result r = run(x, P, D, o);
    EXPECT_LE(r.stats.relative_error, goal * (1 + 1e-6)) << goal;
    // Stops as soon as met: fewer vectors for a looser goal.
    EXPECT_GE(r.stats.average_pca, previous_vectors) << goal;
    previous_vectors = r.stats.average_pca;
    // Without the target the budget (pca = 4) decides instead.
    EXPECT_LT(r.stats.average_pca, 12.0);
  }
  // Met by the clusters alone: no vectors at all.
  o.target_error = 0.999;
  EXPECT_EQ(run(x, P, D, o).stats.average_pca, 0.0);
  // Unreachable: every cluster gets all the vectors that reduce its error, up to pca_max.
  o.target_error = 1e-15;
  o.pca = 1;
  o.pca_max = 3;
  const Result all = run(x, P, D, o);
  for (std::size_t k = 0; k < all.model.clusters; ++k)
    EXPECT_TRUE(all.model.pca_count[k] == 3 || all.stats.cluster_error[k] == 0) << k;
}

// ------------------------------------------------------------------ corners

TEST(CpcaCorners, ZeroPoints) {
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    Stats st;
    const Model m = compress(nullptr, 0, 5, opts(4, 2, method), &st);
    EXPECT_EQ(m.points, 0u);
    EXPECT_EQ(m.dims, 5u);
    EXPECT_EQ(m.clusters, 0u);
    EXPECT_TRUE(m.assignment.empty() && m.means.empty() && m.weights.empty());
    EXPECT_EQ(st.squared_error, 0.0);
    EXPECT_EQ(st.relative_error, 0.0);
    EXPECT_EQ(st.average_pca, 0.0);
    EXPECT_EQ(storage_floats(m), 0.0);
    EXPECT_EQ(evaluate(m, nullptr).squared_error, 0.0);
  }
}

TEST(CpcaCorners, SinglePoint) {
  const Data x = {1.5f, -2.0f, 0.25f, 4.0f};
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    const Result r = run(x, 1, 4, opts(8, 3, method));
    EXPECT_EQ(r.model.clusters, 1u);
    EXPECT_EQ(r.stats.squared_error, 0.0);
    for (std::size_t j = 0; j < 4; ++j) EXPECT_EQ(r.model.means[j], x[j]);
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaCorners, MoreClustersThanPoints) {
  const std::size_t P = 10, D = 4;
  const Data x = decaying(P, D, 19);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    const Result r = run(x, P, D, opts(32, 2, method));
    EXPECT_EQ(r.model.clusters, P) << "K' is the number of distinct points";
    EXPECT_EQ(r.stats.squared_error, 0.0);
    for (std::uint32_t size : r.stats.cluster_size) EXPECT_EQ(size, 1u);
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaCorners, DuplicatePoints) {
  const std::size_t distinct = 5, copies = 4, D = 6, P = distinct * copies;
  const Data base = decaying(distinct, D, 20);
  Data x(P * D);
  for (std::size_t p = 0; p < P; ++p)
    std::copy_n(base.data() + (p % distinct) * D, D, x.data() + p * D);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative}) {
    const Result r = run(x, P, D, opts(16, 2, method));
    EXPECT_EQ(r.model.clusters, distinct) << to_string(method);
    EXPECT_EQ(r.stats.squared_error, 0.0);
    for (std::size_t p = distinct; p < P; ++p)
      EXPECT_EQ(r.model.assignment[p], r.model.assignment[p % distinct])
          << "copies share a cluster";
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaCorners, ZeroVarianceCluster) {
  // 40 copies of one point far from 60 spread points: two clusters, one with no variance.
  const std::size_t D = 5, P = 100;
  Data x = clustered(P, D, 1, 3, 1.0, 0.05, 21);
  for (std::size_t p = 0; p < 40; ++p)
    for (std::size_t j = 0; j < D; ++j) x[p * D + j] = 50.0f + static_cast<float>(j);
  const Result r = run(x, P, D, opts(2, 3, Method::Iterative));
  ASSERT_EQ(r.model.clusters, 2u);
  const std::uint32_t flat = r.model.assignment[0];
  for (std::size_t p = 0; p < 40; ++p) EXPECT_EQ(r.model.assignment[p], flat);
  EXPECT_EQ(r.stats.cluster_error[flat], 0.0);
  EXPECT_EQ(r.model.pca_count[flat], 3);
  for (std::size_t p = 0; p < 40; ++p)
    for (int i = 0; i < 3; ++i)
      EXPECT_EQ(r.model.weights[p * 3 + static_cast<std::size_t>(i)], 0.0f);
  expect_model_contract(r.model, x);  // the flat cluster's vectors are orthonormal too
}

TEST(CpcaCorners, PcaLargerThanClusterSize) {
  // 12 points in 4 clusters, D = 10, n' = 6: every cluster has at most 7 points here (checked),
  // so rank m_k - 1 <= 6 and the model is exact; vectors i >= m_k - 1 of cluster k are
  // orthonormal completions with weight ~0. (LBG need not find the 4 groups of 3 around
  // 100 e_g: they form a regular tetrahedron, and a split can cut it 1 : 3; Iterative may also
  // move points to a cluster whose completion vectors span their offset.)
  const std::size_t P = 12, D = 10;
  Data x = decaying(P, D, 22);
  for (std::size_t p = 0; p < P; ++p) x[p * D + p % 4] += 100.0f;
  const double norm = squared_norm(x);
  for (Method method : {Method::Static, Method::Iterative}) {
    const Result r = run(x, P, D, opts(4, 6, method));
    EXPECT_EQ(r.model.clusters, 4u);
    EXPECT_EQ(r.model.max_pca, 6);
    for (std::uint32_t size : r.stats.cluster_size) ASSERT_LE(size, 7u);
    EXPECT_LE(r.stats.squared_error, kZeroErrorFraction * norm);
    for (std::size_t p = 0; p < P; ++p) {
      const std::size_t m = r.stats.cluster_size[r.model.assignment[p]];
      for (std::size_t i = m - 1; i < 6; ++i)
        EXPECT_NEAR(r.model.weights[p * 6 + i], 0.0, kWeightTolerance * 100.0)
            << to_string(method) << " point " << p << " vector " << i;
    }
    expect_model_contract(r.model, x);
  }
}

TEST(CpcaCorners, PcaLargerThanDimensions) {
  const std::size_t P = 50, D = 3;
  const Data x = decaying(P, D, 23);
  const Result r = run(x, P, D, opts(2, 5, Method::Iterative));
  EXPECT_EQ(r.model.max_pca, 3) << "at most D orthonormal vectors";
  EXPECT_LE(r.stats.squared_error, kZeroErrorFraction * squared_norm(x));
  expect_model_contract(r.model, x);
}

TEST(CpcaCorners, AllZeroData) {
  const std::size_t P = 50, D = 8;
  const Data x(P * D, 0.0f);
  for (Method method : {Method::Vq, Method::Static, Method::Iterative})
    for (bool adaptive : {false, true}) {
      if (adaptive && method == Method::Vq) continue;
      Options o = opts(8, 2, method);
      o.adaptive = adaptive;
      const Result r = run(x, P, D, o);
      EXPECT_EQ(r.model.clusters, 1u);
      EXPECT_EQ(r.stats.squared_error, 0.0);
      EXPECT_EQ(r.stats.relative_error, 0.0);
      expect_model_contract(r.model, x);
    }
}

TEST(CpcaCorners, HugeAndTinyMagnitudes) {
  // The same data times 2^100 and 2^-100 (exact in float): float products of the raw values
  // would overflow (1e31^2) or underflow; the model must be the same up to the scale.
  const std::size_t P = 500, D = 12;
  const Data x = clustered(P, D, 6, 3, 1.0, 0.05, 25);
  const Result base = run(x, P, D, opts(8, 2, Method::Iterative));
  for (int exponent : {100, -100}) {
    Data y(x);
    for (float& v : y) v = std::ldexp(v, exponent);
    const Result r = run(y, P, D, opts(8, 2, Method::Iterative));
    EXPECT_TRUE(all_finite(r.model.means) && all_finite(r.model.basis) &&
                all_finite(r.model.weights));
    EXPECT_EQ(r.model.assignment, base.model.assignment) << exponent;
    EXPECT_NEAR(r.stats.relative_error, base.stats.relative_error, 1e-9 * base.stats.relative_error)
        << exponent;
    EXPECT_EQ(r.stats.iterations, base.stats.iterations);
  }
}

TEST(CpcaCorners, ClusterEmptiedByLloydIsReseeded) {
  // 1-D, K = 4. Round 1 splits at the mean 13/3: {0,0,0,1,3,4,4} | {5,8,9,9,9}. Round 2 splits
  // both at their means: {0,0,0,1} | {3,4,4} and {5,8} | {9,9,9} (8 is on the mean, so it stays
  // with 5). Centroids 0.25, 3.67, 6.5, 9: Lloyd's next step gives 5 to 3.67 (boundary 5.08)
  // and 8 to 9 (boundary 7.75), emptying {5,8}. The point of largest error, 5 (1.78 from 3.67),
  // re-seeds it; Lloyd then settles on {0,0,0,1} {3,4,4} {5} {8,9,9,9}.
  const Data x = {0, 0, 0, 1, 3, 4, 4, 5, 8, 9, 9, 9};
  const Result r = run(x, x.size(), 1, opts(4, 0, Method::Vq));
  EXPECT_EQ(r.stats.reseeded, 1);
  ASSERT_EQ(r.model.clusters, 4u);
  EXPECT_NEAR(r.stats.squared_error, 0.75 + 2.0 / 3.0 + 0.0 + 0.75, 1e-6);
  const std::uint32_t five = r.model.assignment[7];
  for (std::size_t p = 0; p < x.size(); ++p)
    if (p != 7) {
      EXPECT_NE(r.model.assignment[p], five) << "5 sits alone";
    }
  expect_model_contract(r.model, x);
}

TEST(CpcaCorners, ClusterEmptiedByReassignmentIsReseeded) {
  // Two clusters whose PCA lines (n' = 1) coincide: A on y = 0, x in [-0.48, 0.48]; B the
  // corners (18, +-1), (24, +-1), whose principal direction is x too, so B's line is also y = 0.
  // All values and the global mean (84 / 128) are exact binary fractions, so both lines explain
  // every point equally well, every point ties, ties go to cluster 0 and cluster 1 empties in
  // the first pass. It is re-seeded with the point of largest error (a B corner), which then
  // sits alone at zero error, and the pass is kept.
  Data x;
  for (int i = 0; i < 124; ++i) {
    x.push_back(static_cast<float>(2 * i - 123) / 256.0f);
    x.push_back(0.0f);
  }
  for (float cx : {18.0f, 24.0f})
    for (float cy : {1.0f, -1.0f}) {
      x.push_back(cx);
      x.push_back(cy);
    }
  const std::size_t P = 128, D = 2;
  const Result r = run(x, P, D, opts(2, 1, Method::Iterative));
  ASSERT_EQ(r.model.clusters, 2u);
  ASSERT_GE(r.stats.error_history.size(), 3u);
  EXPECT_EQ(r.stats.error_history[1], 4.0) << "static: B's corners at distance 1 from y = 0";
  EXPECT_GE(r.stats.reseeded, 1);
  EXPECT_EQ(run(x, P, D, opts(2, 1, Method::Static)).stats.reseeded, 0) << "not in LBG";
  EXPECT_GE(r.stats.iterations, 1);
  EXPECT_LT(r.stats.squared_error, 4.0);
  for (std::uint32_t size : r.stats.cluster_size) EXPECT_GT(size, 0u);
  expect_model_contract(r.model, x);
}

// ------------------------------------------------------------------ benchmark (manual)

// The benchmark shape on synthetic data: 35,947 x 625 (a 25 x 25 glossy bake of the
// bunny), K = 256, n' = 8, static and iterative. Smooth data on a 3-dimensional manifold
// (sum of 96 random cosines of a point in [0,1]^3, noise 1e-3). Prints timings; asserts nothing
// about time. A timing (ctest label "timing"): ctest -L timing, or
// cpca_test --gtest_filter=*Benchmark*.
TEST(CpcaBenchmark, Synthetic35947x625) {
  const std::size_t P = 35947, D = 625;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> normal;
  std::uniform_real_distribution<double> uniform(0, 1);
  constexpr int kModes = 96;
  Eigen::MatrixXd w(kModes, 3), c(kModes, static_cast<Eigen::Index>(D));
  Eigen::VectorXd phase(kModes);
  for (int q = 0; q < kModes; ++q) {
    const double scale = 1.0 + 12.0 * q / kModes;
    for (int l = 0; l < 3; ++l) w(q, l) = normal(rng) * scale;
    phase(q) = uniform(rng) * 6.283;
    for (Eigen::Index j = 0; j < c.cols(); ++j) c(q, j) = normal(rng) / (1.0 + 0.2 * q);
  }
  Eigen::MatrixXd modes(static_cast<Eigen::Index>(P), kModes);
  for (Eigen::Index p = 0; p < modes.rows(); ++p) {
    const Eigen::Vector3d t(uniform(rng), uniform(rng), uniform(rng));
    for (int q = 0; q < kModes; ++q) modes(p, q) = std::cos(w.row(q).dot(t) + phase(q));
  }
  const Eigen::MatrixXd values = modes * c;
  Data x(P * D);
  for (std::size_t p = 0; p < P; ++p)
    for (std::size_t j = 0; j < D; ++j)
      x[p * D + j] = static_cast<float>(
          values(static_cast<Eigen::Index>(p), static_cast<Eigen::Index>(j)) + 1e-3 * normal(rng));
  std::printf("kernel %s, %u hardware threads\n", detail::gemm_kernel(),
              std::thread::hardware_concurrency());
  for (Method method : {Method::Static, Method::Iterative}) {
    const Result r = run(x, P, D, opts(256, 8, method, 0));
    std::printf("%-9s %6.2f s  %2d iterations  relative error %.6g\n", to_string(method),
                r.stats.seconds, r.stats.iterations, r.stats.relative_error);
  }
}

}  // namespace
}  // namespace prt::cpca
