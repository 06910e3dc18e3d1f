// Tests of host/core/sampling.h: determinism and seed dependence, the hemisphere and unit-length
// guarantees, the estimators against closed-form integrals, the error and its convergence
// against an independent plain Monte Carlo baseline, and the per-vertex azimuth hash.
#include "host/core/sampling.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/sh.h"

namespace prt {
namespace {

using V = Eigen::Vector3f;
using Fn = std::function<double(const Eigen::Vector3d&)>;
constexpr double kPi = std::numbers::pi;

// Float directions from unit doubles: each component rounds by <= 2^-24 relative, so | |s| - 1 |
// stays below ~1.2e-7; 1e-6 is the header's promise (and host/core/sh.h's unit precondition).
constexpr double kUnitTolerance = 1e-6;

// How much better than plain Monte Carlo the RMS error over seeds must be at 1024 samples for
// smooth integrands. Owen-scrambled (0,m,2)-nets give RMS ~ N^-1.5 against MC's N^-0.5, a
// factor ~30 at N = 1024 before constants. Measured gains here: 34 to 96 (printed by the
// tests). 10 leaves a wide margin yet fails for plain random points (gain ~1) and for a
// scramble that breaks the net structure (a per-point random digit flip: gain ~1).
constexpr double kMinGainOverRandom = 10.0;

// Convergence: from N = 256 to N = 4096 (16x) plain MC's RMS error falls by sqrt(16) = 4;
// a scrambled net on a smooth integrand by up to 16^1.5 = 64 (the concentric map's kinks along
// the square's diagonals cost part of that). Measured ratios: 22 to 37. More than 10 separates
// the two rates with margin.
constexpr double kMinConvergenceRatio = 10.0;

// Closed forms at 4096 samples and one fixed seed. The RMS error over seeds at 4096 is at most
// 2.1e-4 (cosine estimator, measured in ErrorConvergesFasterThanMonteCarlo), so 1e-3 is ~5
// standard deviations; the uniform estimator's weight is twice as large (2 pi), so twice the
// tolerance. A lift with a wrong density (e.g. r = u instead of sqrt(u)) is off by > 1e-1.
constexpr double kCosineClosedFormTolerance = 1e-3;
constexpr double kUniformClosedFormTolerance = 2e-3;

// Seeds averaged for an RMS error. 32 gives the RMS to about +-13% (1/sqrt(2 * 32)), far
// finer than the factors above.
constexpr int kSeeds = 32;

Eigen::Vector3d to_d(const V& s) { return s.cast<double>(); }

double cosine_estimate(const std::vector<V>& s, const Fn& g) {
  double sum = 0;
  for (const V& d : s) sum += g(to_d(d));
  return kPi * sum / static_cast<double>(s.size());
}
double uniform_estimate(const std::vector<V>& s, const Fn& g) {
  double sum = 0;
  for (const V& d : s) sum += g(to_d(d));
  return 2.0 * kPi * sum / static_cast<double>(s.size());
}

// The independent baseline: i.i.d. points from std::mt19937_64 through the textbook polar maps
// (no shared code with the implementation under test).
std::vector<V> random_cosine(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<V> out;
  for (int i = 0; i < n; ++i) {
    const double r = std::sqrt(u(rng)), phi = 2 * kPi * u(rng);
    out.emplace_back(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)),
                     static_cast<float>(std::sqrt(std::max(0.0, 1 - r * r))));
  }
  return out;
}
std::vector<V> random_uniform(int n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<V> out;
  for (int i = 0; i < n; ++i) {
    const double z = u(rng), phi = 2 * kPi * u(rng), r = std::sqrt(std::max(0.0, 1 - z * z));
    out.emplace_back(static_cast<float>(r * std::cos(phi)), static_cast<float>(r * std::sin(phi)),
                     static_cast<float>(z));
  }
  return out;
}

using Sampler = std::function<std::vector<V>(int, std::uint64_t)>;
using Estimator = double (*)(const std::vector<V>&, const Fn&);

double rms_error(const Sampler& sampler, Estimator est, int n, const Fn& g, double exact) {
  double sum = 0;
  for (int k = 0; k < kSeeds; ++k) {
    const double e = est(sampler(n, 1000 + static_cast<std::uint64_t>(k)), g) - exact;
    sum += e * e;
  }
  return std::sqrt(sum / kSeeds);
}

double sh(int l, int m, const Eigen::Vector3d& s) {
  return sh::evaluate(l + 1, s)[static_cast<std::size_t>(sh::index(l, m))];
}

// Integrands with closed-form integrals against z over the upper hemisphere H.
struct Case {
  std::string name;
  Fn g;
  double cosine_integral;  // integral over H of g(s) s_z ds
};
std::vector<Case> cosine_cases() {
  // Zonal SH against the clamped cosine (docs/bake.md): k_0 = sqrt(pi)/2, k_1 = sqrt(pi/3),
  // k_2 = sqrt(5 pi)/8, k_3 = 0, and k_4 = 2 pi K_4^0 * int_0^1 z P_4(z) dz = -sqrt(pi)/16.
  // Every m != 0 term vanishes by azimuthal symmetry.
  std::vector<Case> c = {
      {"z", [](const Eigen::Vector3d& s) { return s.z(); }, 2 * kPi / 3},
      {"z^2", [](const Eigen::Vector3d& s) { return s.z() * s.z(); }, kPi / 2},
      {"z^4", [](const Eigen::Vector3d& s) { return std::pow(s.z(), 4); }, kPi / 3},
      // pi * int_0^{pi/2} sin^3 cos dtheta = pi / 4: not azimuthally symmetric.
      {"x^2", [](const Eigen::Vector3d& s) { return s.x() * s.x(); }, kPi / 4},
      {"y_0", [](const Eigen::Vector3d& s) { return sh(0, 0, s); }, std::sqrt(kPi) / 2},
      {"y_1^0", [](const Eigen::Vector3d& s) { return sh(1, 0, s); }, std::sqrt(kPi / 3)},
      {"y_2^0", [](const Eigen::Vector3d& s) { return sh(2, 0, s); }, std::sqrt(5 * kPi) / 8},
      {"y_3^0", [](const Eigen::Vector3d& s) { return sh(3, 0, s); }, 0.0},
      {"y_4^0", [](const Eigen::Vector3d& s) { return sh(4, 0, s); }, -std::sqrt(kPi) / 16},
      {"y_2^1", [](const Eigen::Vector3d& s) { return sh(2, 1, s); }, 0.0},
      {"y_3^-2", [](const Eigen::Vector3d& s) { return sh(3, -2, s); }, 0.0},
  };
  return c;
}

TEST(Sampling, SameCountAndSeedIsBitIdentical) {
  for (int n : {1, 7, 1024}) {
    EXPECT_EQ(cosine_hemisphere_samples(n, 42), cosine_hemisphere_samples(n, 42));
    EXPECT_EQ(uniform_hemisphere_samples(n, 42), uniform_hemisphere_samples(n, 42));
  }
}

TEST(Sampling, AnotherSeedGivesOtherDirections) {
  const int n = 1024;
  for (std::uint64_t other : {std::uint64_t{2}, std::uint64_t{1} << 40}) {
    const auto a = cosine_hemisphere_samples(n, 1), b = cosine_hemisphere_samples(n, other);
    int same = 0;
    for (int k = 0; k < n; ++k)
      same += (a[static_cast<std::size_t>(k)] == b[static_cast<std::size_t>(k)]);
    EXPECT_EQ(same, 0) << "seed " << other;
    const auto c = uniform_hemisphere_samples(n, 1), d = uniform_hemisphere_samples(n, other);
    EXPECT_NE(c, d);
  }
}

TEST(Sampling, SmallerCountIsPrefixOfLarger) {
  const auto big = cosine_hemisphere_samples(4096, 9);
  for (int n : {1, 3, 256, 1000}) {
    const auto small = cosine_hemisphere_samples(n, 9);
    EXPECT_TRUE(std::equal(small.begin(), small.end(), big.begin())) << n;
  }
}

TEST(Sampling, DirectionsAreUnitAndInUpperHemisphere) {
  for (int n : {1, 2, 3, 5, 64, 1000, 4096})
    for (std::uint64_t seed : {0ull, 1ull, 0xffffffffffffffffull}) {
      for (const auto& set :
           {cosine_hemisphere_samples(n, seed), uniform_hemisphere_samples(n, seed)}) {
        ASSERT_EQ(set.size(), static_cast<std::size_t>(n));
        for (const V& s : set) {
          ASSERT_GE(s.z(), 0.0f);
          ASSERT_NEAR(to_d(s).norm(), 1.0, kUnitTolerance);
          ASSERT_TRUE(s.allFinite());
        }
      }
    }
}

TEST(Sampling, CountBelowOneIsRejected) {
  for (int n : {0, -1, -1000}) {
    EXPECT_THROW(cosine_hemisphere_samples(n, 1), std::invalid_argument);
    EXPECT_THROW(uniform_hemisphere_samples(n, 1), std::invalid_argument);
  }
  try {
    cosine_hemisphere_samples(0, 1);
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("count"), std::string::npos) << e.what();
  }
}

// One point: the estimator still integrates constants exactly (every lift keeps z in [0, 1]).
TEST(Sampling, SingleSampleIntegratesConstantsExactly) {
  const auto one = cosine_hemisphere_samples(1, 5);
  EXPECT_DOUBLE_EQ(cosine_estimate(one, [](const Eigen::Vector3d&) { return 1.0; }), kPi);
}

TEST(Sampling, CosineEstimatorMatchesClosedForms) {
  const int n = 4096;
  const auto s = cosine_hemisphere_samples(n, 3);
  const double tol = kCosineClosedFormTolerance;
  for (const Case& c : cosine_cases()) {
    const double est = cosine_estimate(s, c.g);
    EXPECT_NEAR(est, c.cosine_integral, tol) << c.name;
    std::printf("  cosine %-7s error %.2e (tolerance %.2e)\n", c.name.c_str(),
                std::abs(est - c.cosine_integral), tol);
  }
}

TEST(Sampling, UniformEstimatorMatchesClosedForms) {
  const int n = 4096;
  const auto set = uniform_hemisphere_samples(n, 3);
  const double tol = kUniformClosedFormTolerance;
  struct U {
    const char* name;
    Fn g;
    double exact;  // integral over H of g(s) ds
  };
  const std::vector<U> cases = {
      {"1", [](const Eigen::Vector3d&) { return 1.0; }, 2 * kPi},
      {"z", [](const Eigen::Vector3d& s) { return s.z(); }, kPi},
      {"z^3", [](const Eigen::Vector3d& s) { return std::pow(s.z(), 3); }, kPi / 2},
      {"x^2", [](const Eigen::Vector3d& s) { return s.x() * s.x(); }, 2 * kPi / 3},
      {"xy", [](const Eigen::Vector3d& s) { return s.x() * s.y(); }, 0.0},
      // y_0 times y_1^0 over H: sqrt(3)/(4 pi) * pi = sqrt(3)/4.
      {"y_0 y_1^0", [](const Eigen::Vector3d& s) { return sh(0, 0, s) * sh(1, 0, s); },
       std::sqrt(3.0) / 4},
  };
  for (const U& c : cases) {
    const double est = uniform_estimate(set, c.g);
    EXPECT_NEAR(est, c.exact, tol) << c.name;
    std::printf("  uniform %-9s error %.2e (tolerance %.2e)\n", c.name, std::abs(est - c.exact),
                tol);
  }
}

TEST(Sampling, CosineErrorIsFarBelowPlainMonteCarlo) {
  const int n = 1024;
  for (const Case& c : cosine_cases()) {
    if (c.name == "y_0") continue;  // a constant: both are exact to rounding
    const double qmc =
        rms_error(cosine_hemisphere_samples, cosine_estimate, n, c.g, c.cosine_integral);
    const double mc = rms_error(random_cosine, cosine_estimate, n, c.g, c.cosine_integral);
    std::printf("  cosine %-7s RMS over %d seeds: sobol %.2e, random %.2e, gain %.1f\n",
                c.name.c_str(), kSeeds, qmc, mc, mc / qmc);
    EXPECT_LT(qmc * kMinGainOverRandom, mc) << c.name;
  }
}

TEST(Sampling, UniformErrorIsFarBelowPlainMonteCarlo) {
  const int n = 1024;
  const std::vector<std::pair<const char*, std::pair<Fn, double>>> cases = {
      {"z", {[](const Eigen::Vector3d& s) { return s.z(); }, kPi}},
      {"x^2", {[](const Eigen::Vector3d& s) { return s.x() * s.x(); }, 2 * kPi / 3}},
      {"y_2^0",
       {[](const Eigen::Vector3d& s) { return sh(2, 0, s); },
        // 2 pi K_2^0 int_0^1 P_2 = 0: P_2 integrates to zero over [0, 1].
        0.0}},
  };
  for (const auto& [name, c] : cases) {
    const double qmc =
        rms_error(uniform_hemisphere_samples, uniform_estimate, n, c.first, c.second);
    const double mc = rms_error(random_uniform, uniform_estimate, n, c.first, c.second);
    std::printf("  uniform %-6s RMS over %d seeds: sobol %.2e, random %.2e, gain %.1f\n", name,
                kSeeds, qmc, mc, mc / qmc);
    EXPECT_LT(qmc * kMinGainOverRandom, mc) << name;
  }
}

TEST(Sampling, ErrorConvergesFasterThanMonteCarlo) {
  for (const Case& c : cosine_cases()) {
    if (c.name == "y_0") continue;  // a constant: exact at every count
    const double e256 =
        rms_error(cosine_hemisphere_samples, cosine_estimate, 256, c.g, c.cosine_integral);
    const double e4096 =
        rms_error(cosine_hemisphere_samples, cosine_estimate, 4096, c.g, c.cosine_integral);
    std::printf("  cosine %-7s RMS 256: %.2e, 4096: %.2e, ratio %.1f\n", c.name.c_str(), e256,
                e4096, e256 / e4096);
    EXPECT_GT(e256, e4096 * kMinConvergenceRatio) << c.name;
  }
}

// ---- vertex_azimuth ----

TEST(VertexAzimuth, DeterministicAndInRange) {
  constexpr float kTwoPi = static_cast<float>(2 * kPi);
  for (std::uint64_t seed : {0ull, 7ull, 0xffffffffffffffffull})
    for (std::uint32_t v : {0u, 1u, 2u, 12345u, 0xffffffffu}) {
      const float a = vertex_azimuth(seed, v);
      EXPECT_EQ(a, vertex_azimuth(seed, v));
      EXPECT_GE(a, 0.0f);
      EXPECT_LT(a, kTwoPi);
    }
  for (std::uint32_t v = 0; v < 200000; ++v) {
    const float a = vertex_azimuth(11, v);
    ASSERT_GE(a, 0.0f);
    ASSERT_LT(a, kTwoPi);
  }
}

TEST(VertexAzimuth, DependsOnSeed) {
  int same = 0;
  for (std::uint32_t v = 0; v < 1000; ++v) same += vertex_azimuth(1, v) == vertex_azimuth(2, v);
  EXPECT_LE(same, 1);  // a chance coincidence of 24-bit values: expected 1000 / 2^24
}

// Uniformity: chi-square over 32 bins of 64k consecutive vertices. 31 degrees of freedom; the
// 0.999 quantile is 61.1, so a correct hash fails one seed in a thousand (the seeds are fixed,
// so the test is deterministic); a hash that folds or skews (e.g. an angle in [0, pi), or
// consecutive vertices in one bin) lands in the thousands.
TEST(VertexAzimuth, RoughlyUniformAndUncorrelated) {
  constexpr int kBins = 32;
  constexpr std::uint32_t kCount = 65536;
  constexpr double kChi2Quantile999 = 61.1;  // chi-square, 31 dof, p = 0.999
  for (std::uint64_t seed : {0ull, 3ull}) {
    std::vector<int> bins(kBins, 0);
    double serial = 0;  // mean of cos(a_v - a_{v+1}): 0 for independent uniform angles
    float prev = vertex_azimuth(seed, 0);
    for (std::uint32_t v = 0; v < kCount; ++v) {
      const float a = vertex_azimuth(seed, v);
      ++bins[static_cast<std::size_t>(
          std::min(kBins - 1, static_cast<int>(a / (2 * kPi) * kBins)))];
      if (v > 0) serial += std::cos(static_cast<double>(a) - prev);
      prev = a;
    }
    const double expected = static_cast<double>(kCount) / kBins;
    double chi2 = 0;
    for (int b : bins) chi2 += (b - expected) * (b - expected) / expected;
    EXPECT_LT(chi2, kChi2Quantile999) << "seed " << seed;
    // Mean of kCount - 1 terms with variance 1/2: standard error 1/sqrt(2 * 65535) = 0.0028.
    EXPECT_LT(std::abs(serial / (kCount - 1)), 5 * 0.0028) << "seed " << seed;
  }
}

}  // namespace
}  // namespace prt
