// Tests of host/core/quadrature.h: Gauss-Legendre nodes and exactness, the product sphere rule.
#include "host/core/quadrature.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <stdexcept>

namespace prt {
namespace {

constexpr double kPi = std::numbers::pi;

// Relative error allowed on the integral of a monomial. A rule of n nodes sums n positive
// terms, each with a few ulps (2.2e-16) of error from the node power and the weight; 1e-14 is
// ~50 ulps, a bound that a wrong node (error ~1e-8 from a Newton loop stopped early) misses by
// far. Measured: below 3e-15 for n <= 64.
constexpr double kMonomialRelTolerance = 1e-14;

// Absolute error allowed on sphere-rule integrals of monomials (values <= 4 pi): the same
// ~50-ulp budget on a sum of O(100) to O(1000) positive terms.
constexpr double kSphereTolerance = 1e-13;

// Known nodes and weights (magnitude in [0.5, 2)) must match to 2 ulps (2.2e-16 each near 1):
// the reference values 1/sqrt(3) etc. are themselves rounded twice.
constexpr double kKnownNodeTolerance = 4.5e-16;

// Exact integral of x^k over [a, b].
double monomial_integral(int k, double a, double b) {
  return (std::pow(b, k + 1) - std::pow(a, k + 1)) / (k + 1);
}

double integrate(const Rule1D& rule, int k) {
  double sum = 0.0;
  for (std::size_t i = 0; i < rule.nodes.size(); ++i) {
    sum += rule.weights[i] * std::pow(rule.nodes[i], k);
  }
  return sum;
}

TEST(GaussLegendre, KnownSmallRules) {
  // Abramowitz and Stegun 25.4.29: n = 2 nodes +-1/sqrt 3 with weight 1; n = 3 nodes 0 and
  // +-sqrt(3/5) with weights 8/9 and 5/9.
  const Rule1D r1 = gauss_legendre(1);
  ASSERT_EQ(r1.nodes.size(), 1u);
  EXPECT_EQ(r1.nodes[0], 0.0);
  EXPECT_DOUBLE_EQ(r1.weights[0], 2.0);
  const Rule1D r2 = gauss_legendre(2);
  EXPECT_NEAR(r2.nodes[0], -1.0 / std::sqrt(3.0), kKnownNodeTolerance);
  EXPECT_NEAR(r2.nodes[1], 1.0 / std::sqrt(3.0), kKnownNodeTolerance);
  EXPECT_NEAR(r2.weights[0], 1.0, kKnownNodeTolerance);
  EXPECT_NEAR(r2.weights[1], 1.0, kKnownNodeTolerance);
  const Rule1D r3 = gauss_legendre(3);
  EXPECT_NEAR(r3.nodes[0], -std::sqrt(0.6), kKnownNodeTolerance);
  EXPECT_EQ(r3.nodes[1], 0.0);
  EXPECT_NEAR(r3.nodes[2], std::sqrt(0.6), kKnownNodeTolerance);
  EXPECT_NEAR(r3.weights[0], 5.0 / 9.0, kKnownNodeTolerance);
  EXPECT_NEAR(r3.weights[1], 8.0 / 9.0, kKnownNodeTolerance);
  EXPECT_NEAR(r3.weights[2], 5.0 / 9.0, kKnownNodeTolerance);
}

TEST(GaussLegendre, NodesAscendingSymmetricWeightsSumToLength) {
  for (int n : {1, 2, 3, 4, 7, 16, 31, 64, 127, 200}) {
    const Rule1D r = gauss_legendre(n);
    ASSERT_EQ(r.nodes.size(), static_cast<std::size_t>(n));
    ASSERT_EQ(r.weights.size(), static_cast<std::size_t>(n));
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
      const auto ui = static_cast<std::size_t>(i);
      const auto mirror = static_cast<std::size_t>(n - 1 - i);
      if (i > 0) {
        EXPECT_LT(r.nodes[ui - 1], r.nodes[ui]) << "n=" << n;
      }
      EXPECT_GT(r.weights[ui], 0.0);
      EXPECT_GT(r.nodes[ui], -1.0);
      EXPECT_LT(r.nodes[ui], 1.0);
      // Exactly mirrored: sh_check's parity shortcut relies on it.
      EXPECT_EQ(r.nodes[ui], -r.nodes[mirror]) << "n=" << n << " i=" << i;
      EXPECT_EQ(r.weights[ui], r.weights[mirror]);
      sum += r.weights[ui];
    }
    EXPECT_NEAR(sum, 2.0, kMonomialRelTolerance * 2.0) << "n=" << n;
  }
}

TEST(GaussLegendre, ExactUpToDegree2nMinus1) {
  for (int n : {1, 2, 3, 5, 8, 13, 24, 40, 64}) {
    const Rule1D r = gauss_legendre(n);
    for (int k = 0; k <= 2 * n - 1; ++k) {
      const double exact = monomial_integral(k, -1.0, 1.0);
      // Odd monomials integrate to 0; compare them against the scale of |x|^k instead.
      const double scale = 2.0 / (k + 1);
      EXPECT_NEAR(integrate(r, k), exact, kMonomialRelTolerance * scale) << "n=" << n << " k=" << k;
    }
  }
}

TEST(GaussLegendre, LargeRulesStayAccurate) {
  // Rounding of large rules: integral of cos over [-1, 1] is 2 sin 1. The truncation error is
  // nil by n = 10, so what is left is the accumulated rounding of n nodes and weights.
  for (int n : {10, 100, 500}) {
    const Rule1D r = gauss_legendre(n);
    double sum = 0.0;
    for (std::size_t i = 0; i < r.nodes.size(); ++i) sum += r.weights[i] * std::cos(r.nodes[i]);
    EXPECT_NEAR(sum, 2.0 * std::sin(1.0), kMonomialRelTolerance) << "n=" << n;
  }
}

TEST(GaussLegendre, NotExactAtDegree2n) {
  // The n-point rule's error on x^{2n} is nonzero (A&S 25.4.30); for n = 3 it is
  // 2/7 - 2 (5/9) (3/5)^3 = 2/7 - 6/25 = 8/175. This fails if the rule silently used more nodes.
  const Rule1D r = gauss_legendre(3);
  EXPECT_NEAR(monomial_integral(6, -1.0, 1.0) - integrate(r, 6), 8.0 / 175.0, kKnownNodeTolerance);
}

TEST(GaussLegendre, MappedInterval) {
  for (int n : {1, 4, 10}) {
    const Rule1D r = gauss_legendre(n, 0.0, 1.0);
    for (int k = 0; k <= 2 * n - 1; ++k) {
      EXPECT_NEAR(integrate(r, k), 1.0 / (k + 1), kMonomialRelTolerance) << n << " " << k;
    }
    const Rule1D s = gauss_legendre(n, -3.0, 5.0);
    for (int k = 0; k <= 2 * n - 1; ++k) {
      const double exact = monomial_integral(k, -3.0, 5.0);
      EXPECT_NEAR(integrate(s, k), exact, kMonomialRelTolerance * std::pow(5.0, k + 1))
          << n << " " << k;
    }
  }
}

TEST(GaussLegendre, DegenerateIntervalHasZeroWeights) {
  const Rule1D r = gauss_legendre(4, 2.0, 2.0);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(r.nodes[i], 2.0);
    EXPECT_EQ(r.weights[i], 0.0);
  }
}

TEST(GaussLegendre, BadArgumentsThrow) {
  EXPECT_THROW(gauss_legendre(0), std::invalid_argument);
  EXPECT_THROW(gauss_legendre(-3), std::invalid_argument);
  EXPECT_THROW(gauss_legendre(4, 1.0, 0.0), std::invalid_argument);
  EXPECT_THROW(gauss_legendre(4, std::numeric_limits<double>::quiet_NaN(), 1.0),
               std::invalid_argument);
  EXPECT_THROW(gauss_legendre(4, 0.0, std::numeric_limits<double>::infinity()),
               std::invalid_argument);
}

// Exact integral over the unit sphere of x^a y^b z^c (Folland, "How to integrate a
// polynomial over a sphere", Amer. Math. Monthly 2001): zero unless a, b, c are all even, else
// 2 G((a+1)/2) G((b+1)/2) G((c+1)/2) / G((a+b+c+3)/2) with G = Gamma.
double sphere_monomial(int a, int b, int c) {
  if (a % 2 || b % 2 || c % 2) return 0.0;
  const double beta = [](double p, double q, double r) {
    return std::exp(std::lgamma(p) + std::lgamma(q) + std::lgamma(r) - std::lgamma(p + q + r));
  }((a + 1) / 2.0, (b + 1) / 2.0, (c + 1) / 2.0);
  return 2.0 * beta;
}

double integrate(const SphereRule& rule, int a, int b, int c) {
  double sum = 0.0;
  for (std::size_t k = 0; k < rule.directions.size(); ++k) {
    const Eigen::Vector3d& s = rule.directions[k];
    sum += rule.weights[k] * std::pow(s.x(), a) * std::pow(s.y(), b) * std::pow(s.z(), c);
  }
  return sum;
}

TEST(SphereRule, WeightsSumTo4PiAndDirectionsAreUnit) {
  for (auto [nt, np] : {std::pair{1, 1}, {3, 5}, {8, 15}, {31, 61}}) {
    const SphereRule rule = sphere_rule(nt, np);
    ASSERT_EQ(rule.directions.size(), static_cast<std::size_t>(nt * np));
    double sum = 0.0;
    for (std::size_t k = 0; k < rule.directions.size(); ++k) {
      EXPECT_NEAR(rule.directions[k].norm(), 1.0, 1e-15);
      sum += rule.weights[k];
    }
    EXPECT_NEAR(sum, 4.0 * kPi, kSphereTolerance);
  }
}

TEST(SphereRule, ExactForPolynomialsBelowTheBandLimit) {
  // Band < min(2 n_theta, n_phi) = 10 for (5, 10): every monomial of total degree <= 9.
  const int nt = 5, np = 10;
  const SphereRule rule = sphere_rule(nt, np);
  for (int a = 0; a <= 9; ++a) {
    for (int b = 0; a + b <= 9; ++b) {
      for (int c = 0; a + b + c <= 9; ++c) {
        EXPECT_NEAR(integrate(rule, a, b, c), sphere_monomial(a, b, c), kSphereTolerance)
            << a << " " << b << " " << c;
      }
    }
  }
}

TEST(SphereRule, NotExactAtTheBandLimit) {
  // n_phi = 4 azimuths alias cos^4 phi (mean 1/2 on the 4 points instead of 3/8): x^4 fails.
  const SphereRule azimuth_limited = sphere_rule(10, 4);
  EXPECT_GT(std::abs(integrate(azimuth_limited, 4, 0, 0) - sphere_monomial(4, 0, 0)), 1e-3);
  // n_theta = 2 Gauss nodes are exact to degree 3 only: z^4 fails.
  const SphereRule polar_limited = sphere_rule(2, 20);
  EXPECT_GT(std::abs(integrate(polar_limited, 0, 0, 4) - sphere_monomial(0, 0, 4)), 1e-3);
}

TEST(SphereRule, BadArgumentsThrow) {
  EXPECT_THROW(sphere_rule(0, 4), std::invalid_argument);
  EXPECT_THROW(sphere_rule(4, 0), std::invalid_argument);
}

}  // namespace
}  // namespace prt
