// Tests of host/cpca/cpca_bound.h: theta . phi(w) is the score of the projection Y in every
// cluster (against a direct double computation), the bound never exceeds a point's true score
// in another cluster, and it is tight (equal to the score) for a point inside its own subspace.
#include "host/cpca/cpca_bound.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>
#include <vector>

namespace prt::cpca::detail {
namespace {

// Dot products of O(1)-sized rows of D = 40 floats, in float: ~40 * 2^-24 relative each;
// the pair terms and the scores built from them: 1e-4 of (|X| + |c_a| + |c_k|)^2 holds them.
constexpr double kRoundingFraction = 1e-4;

struct Clusters {
  std::size_t k = 0, d = 0;
  int n = 0;
  std::vector<Eigen::VectorXd> mean;
  std::vector<Eigen::MatrixXd> basis;  // d x n, orthonormal columns
};

Clusters random_clusters(std::size_t k, std::size_t d, int n, unsigned seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal;
  Clusters c{k, d, n, {}, {}};
  for (std::size_t i = 0; i < k; ++i) {
    Eigen::VectorXd m(static_cast<Eigen::Index>(d));
    for (auto& v : m) v = normal(rng);
    c.mean.push_back(m);
    Eigen::MatrixXd b(static_cast<Eigen::Index>(d), n);
    for (Eigen::Index j = 0; j < b.size(); ++j) b.data()[j] = normal(rng);
    c.basis.push_back(b.householderQr().householderQ() *
                      Eigen::MatrixXd::Identity(static_cast<Eigen::Index>(d), n));
  }
  return c;
}

// Row j of cluster k as the scores use it: 0 the mean, j > 0 vector j - 1.
Eigen::VectorXd row(const Clusters& c, std::size_t k, std::size_t j) {
  return j == 0 ? c.mean[k] : Eigen::VectorXd(c.basis[k].col(static_cast<Eigen::Index>(j - 1)));
}

// dist(x, S_k)^2 in double.
double score(const Clusters& c, std::size_t k, const Eigen::VectorXd& x) {
  const Eigen::VectorXd y = x - c.mean[k];
  return y.squaredNorm() - (c.basis[k].transpose() * y).squaredNorm();
}

// theta_a for every k from float dot products, as the search forms them.
std::vector<double> theta_of(const Clusters& c, std::size_t a) {
  const std::size_t per = static_cast<std::size_t>(c.n) + 1, ldh = c.k * per;
  std::vector<float> h(per * ldh);
  for (std::size_t r = 0; r < per; ++r)
    for (std::size_t k = 0; k < c.k; ++k)
      for (std::size_t j = 0; j < per; ++j)
        h[r * ldh + k * per + j] = static_cast<float>(row(c, a, r).dot(row(c, k, j)));
  std::vector<double> cc(c.k), cb(c.k * static_cast<std::size_t>(c.n));
  for (std::size_t k = 0; k < c.k; ++k) {
    cc[k] = c.mean[k].squaredNorm();
    for (int j = 0; j < c.n; ++j)
      cb[k * static_cast<std::size_t>(c.n) + static_cast<std::size_t>(j)] =
          c.mean[k].dot(c.basis[k].col(j));
  }
  std::vector<double> theta(c.k * bound_terms(c.n));
  pair_terms(h.data(), ldh, c.k, c.n, a, cc.data(), cb.data(), theta.data());
  return theta;
}

double quadratic(const std::vector<double>& theta, std::size_t k, const std::vector<double>& phi) {
  double q = 0;
  for (std::size_t l = 0; l < phi.size(); ++l) q += theta[k * phi.size() + l] * phi[l];
  return q;
}

TEST(CpcaBound, TermCountIsOnePlusLinearPlusUpperTriangle) {
  EXPECT_EQ(bound_terms(0), 1u);
  EXPECT_EQ(bound_terms(1), 3u);
  EXPECT_EQ(bound_terms(8), 45u);
}

TEST(CpcaBound, FeaturesAreOneWeightsAndProducts) {
  const std::vector<double> w = {2.0, -3.0};
  std::vector<double> phi(bound_terms(2));
  bound_features(w.data(), 2, phi.data());
  EXPECT_EQ(phi, (std::vector<double>{1.0, 2.0, -3.0, 4.0, -6.0, 9.0}));
}

// For every (a, k) and random w, theta_ak . phi(w) = s_k(c_a + U_a w), to float rounding.
TEST(CpcaBound, QuadraticIsTheProjectionsScore) {
  for (int n : {0, 1, 3, 6}) {
    const Clusters c = random_clusters(7, 40, n, 11u + static_cast<unsigned>(n));
    std::mt19937_64 rng(5);
    std::normal_distribution<double> normal;
    for (std::size_t a = 0; a < c.k; ++a) {
      const std::vector<double> theta = theta_of(c, a);
      std::vector<double> w(static_cast<std::size_t>(n)), phi(bound_terms(n));
      for (double& v : w) v = 2.0 * normal(rng);
      bound_features(w.data(), n, phi.data());
      Eigen::VectorXd y = c.mean[a];
      for (int i = 0; i < n; ++i) y += w[static_cast<std::size_t>(i)] * c.basis[a].col(i);
      for (std::size_t k = 0; k < c.k; ++k) {
        const double scale = y.norm() + c.mean[a].norm() + c.mean[k].norm();
        EXPECT_NEAR(quadratic(theta, k, phi), score(c, k, y), kRoundingFraction * scale * scale)
            << "n " << n << " a " << a << " k " << k;
      }
    }
  }
}

// Points near cluster a's subspace and far from it: the bound never exceeds the true score in
// any cluster; for a point inside S_a it equals the score there (the projection is the point).
TEST(CpcaBound, BoundIsBelowTheScoreAndTightInsideTheSubspace) {
  const int n = 3;
  const Clusters c = random_clusters(6, 40, n, 23);
  std::mt19937_64 rng(9);
  std::normal_distribution<double> normal;
  int tight = 0, excluding = 0;
  for (std::size_t a = 0; a < c.k; ++a) {
    const std::vector<double> theta = theta_of(c, a);
    for (double offset : {0.0, 0.05, 0.5, 3.0}) {
      std::vector<double> w(n), phi(bound_terms(n));
      Eigen::VectorXd x = c.mean[a];
      for (int i = 0; i < n; ++i) {
        w[static_cast<std::size_t>(i)] = normal(rng);
        x += w[static_cast<std::size_t>(i)] * c.basis[a].col(i);
      }
      Eigen::VectorXd noise(40);
      for (auto& v : noise) v = normal(rng);
      noise -= c.basis[a] * (c.basis[a].transpose() * noise);  // orthogonal to S_a
      x += offset * noise.normalized();
      bound_features(w.data(), n, phi.data());
      const double sa = score(c, a, x);
      EXPECT_NEAR(sa, offset * offset, 1e-9);
      for (std::size_t k = 0; k < c.k; ++k) {
        const double q = quadratic(theta, k, phi), sk = score(c, k, x);
        const double lb = score_lower_bound(q, sa, 0.0);
        const double scale = x.norm() + c.mean[a].norm() + c.mean[k].norm();
        EXPECT_LE(lb, sk + kRoundingFraction * scale * scale) << "a " << a << " k " << k;
        if (offset == 0.0) {
          EXPECT_NEAR(lb, sk, kRoundingFraction * scale * scale);
          ++tight;
        }
        if (k != a && lb > sa) ++excluding;
      }
    }
  }
  EXPECT_EQ(tight, static_cast<int>(c.k * c.k));
  EXPECT_GT(excluding, 0);  // the bound does rule clusters out on this data
}

TEST(CpcaBound, AllowanceOnlyLowersTheBound) {
  EXPECT_DOUBLE_EQ(score_lower_bound(16.0, 1.0, 0.0), 9.0);  // (4 - 1)^2
  EXPECT_LT(score_lower_bound(16.0, 1.0, 0.1), 9.0);
  EXPECT_LE(score_lower_bound(1.0, 4.0, 0.0), 0.0);   // the projection is closer: no bound
  EXPECT_LE(score_lower_bound(-1.0, 0.0, 0.0), 0.0);  // rounding below zero
}

}  // namespace
}  // namespace prt::cpca::detail
