// Tests of host/core/brdf_sampling.h: each sampler's directions are distributed as its pdf says
// (histograms over the hemisphere against the pdf integrated over each bin), the pdfs
// integrate to 1, and the mixture's weight is f s_z / p_brdf.
#include "host/core/brdf_sampling.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <numbers>
#include <random>
#include <string>
#include <vector>

#include "host/core/quadrature.h"

namespace prt {
namespace {

constexpr int kBinsZ = 8, kBinsPhi = 16;
constexpr int kSamples = 400000;
// A bin expecting n samples deviates by about sqrt(n): 5 sigma at the smallest bin tested.
constexpr double kMinBinCount = 2000;
constexpr double kBinSigmas = 5;

using Pdf = std::function<double(const Eigen::Vector3d&)>;
using Sampler = std::function<Eigen::Vector3d(double, double)>;

int bin_of(const Eigen::Vector3d& s) {
  const int bz = std::min(kBinsZ - 1, static_cast<int>(s.z() * kBinsZ));
  double phi = std::atan2(s.y(), s.x());
  if (phi < 0) phi += 2 * std::numbers::pi;
  const int bp = std::min(kBinsPhi - 1, static_cast<int>(phi / (2 * std::numbers::pi) * kBinsPhi));
  return bz * kBinsPhi + bp;
}

// The pdf's mass in every bin of the upper hemisphere (Gauss rule within each bin), and its
// total there.
std::vector<double> bin_mass(const Pdf& pdf, double* total) {
  std::vector<double> m(kBinsZ * kBinsPhi, 0.0);
  *total = 0;
  for (int bz = 0; bz < kBinsZ; ++bz) {
    const Rule1D z = gauss_legendre(24, double(bz) / kBinsZ, double(bz + 1) / kBinsZ);
    for (int bp = 0; bp < kBinsPhi; ++bp) {
      const double p0 = 2 * std::numbers::pi * bp / kBinsPhi,
                   p1 = 2 * std::numbers::pi * (bp + 1) / kBinsPhi;
      const Rule1D phi = gauss_legendre(24, p0, p1);
      double acc = 0;
      for (std::size_t i = 0; i < z.nodes.size(); ++i)
        for (std::size_t j = 0; j < phi.nodes.size(); ++j) {
          const double r = std::sqrt(1 - z.nodes[i] * z.nodes[i]);
          acc += z.weights[i] * phi.weights[j] *
                 pdf({r * std::cos(phi.nodes[j]), r * std::sin(phi.nodes[j]), z.nodes[i]});
        }
      m[static_cast<std::size_t>(bz * kBinsPhi + bp)] = acc;
      *total += acc;
    }
  }
  return m;
}

void expect_distributed_as(const std::string& what, const Sampler& sample, const Pdf& pdf) {
  double total = 0;
  const std::vector<double> mass = bin_mass(pdf, &total);
  std::vector<double> count(mass.size(), 0.0);
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  int above = 0;
  for (int k = 0; k < kSamples; ++k) {
    const Eigen::Vector3d s = sample(u(rng), u(rng));
    EXPECT_NEAR(s.norm(), 1.0, 1e-12) << what;
    if (s.z() > 0) {
      ++above;
      count[static_cast<std::size_t>(bin_of(s))] += 1;
    }
  }
  // The share above the horizon is the pdf's mass there.
  EXPECT_NEAR(double(above) / kSamples, total,
              kBinSigmas * std::sqrt(total * (1 - total) / kSamples) + 1e-3)
      << what;
  int tested = 0;
  for (std::size_t b = 0; b < mass.size(); ++b) {
    const double expected = mass[b] * kSamples;
    if (expected < kMinBinCount) continue;
    ++tested;
    EXPECT_NEAR(count[b], expected, kBinSigmas * std::sqrt(expected)) << what << " bin " << b;
  }
  EXPECT_GE(tested, 4) << what;
}

TEST(BrdfSampling, EachSamplerFollowsItsPdf) {
  const Eigen::Vector3d v = Eigen::Vector3d(0.5, -0.3, 0.8).normalized();
  expect_distributed_as(
      "cosine", [](double a, double b) { return sample_cosine(a, b); },
      [](const Eigen::Vector3d& s) { return cosine_pdf(s); });
  for (double n : {2.0, 16.0, 200.0})
    expect_distributed_as(
        "phong " + std::to_string(n), [&](double a, double b) { return sample_phong(n, v, a, b); },
        [&](const Eigen::Vector3d& s) { return phong_pdf(n, v, s); });
  for (const auto& alpha : {std::pair{0.3, 0.3}, std::pair{0.1, 0.4}}) {
    const double ax = alpha.first, ay = alpha.second;  // clang 14 cannot capture bindings
    expect_distributed_as(
        "ward " + std::to_string(ax) + "," + std::to_string(ay),
        [&](double a, double b) { return sample_ward(ax, ay, v, a, b); },
        [&](const Eigen::Vector3d& s) { return ward_pdf(ax, ay, v, s); });
  }
}

TEST(BrdfSampling, TheMixtureFollowsItsPdfAndWeighsByTheBrdf) {
  const Eigen::Vector3d v = Eigen::Vector3d(-0.2, 0.6, 0.7).normalized();
  for (const char* spec : {"lambert", "phong:16", "ward:0.2,0.5"}) {
    const Material m = parse_material(spec, Eigen::Vector3f::Ones());
    std::mt19937_64 rng(2);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    expect_distributed_as(
        std::string("mixture ") + spec,
        [&](double a, double b) { return sample_brdf(m, v, u(rng), a, b).s; },
        [&](const Eigen::Vector3d& s) { return brdf_pdf(m, v, s); });
    for (int k = 0; k < 1000; ++k) {
      const BrdfSample b = sample_brdf(m, v, u(rng), u(rng), u(rng));
      if (!(b.s.z() > 0)) {
        EXPECT_EQ(b.weight, 0.0);
        continue;
      }
      EXPECT_NEAR(b.pdf, brdf_pdf(m, v, b.s), 1e-12 * b.pdf) << spec;
      if (b.pdf > 0) {
        EXPECT_NEAR(b.weight, brdf(m, v, b.s) * b.s.z() / b.pdf, 1e-12 * (1 + b.weight)) << spec;
      }
    }
  }
}

TEST(BrdfSampling, APhongLobeAboutTheNormalHoldsAllItsMass) {
  // Viewed along the normal the mirror direction is the normal: the cap is the hemisphere.
  double total = 0;
  bin_mass([](const Eigen::Vector3d& s) { return phong_pdf(16, Eigen::Vector3d::UnitZ(), s); },
           &total);
  EXPECT_NEAR(total, 1.0, 1e-6);
  bin_mass([](const Eigen::Vector3d& s) { return cosine_pdf(s); }, &total);
  EXPECT_NEAR(total, 1.0, 1e-9);
}

TEST(BrdfSampling, AnyPerpendicularIsUnitAndOrthogonal) {
  for (const Eigen::Vector3d& n :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1),
        Eigen::Vector3d(0.95, 0.1, 0.3).normalized()}) {
    const Eigen::Vector3d t = any_perpendicular(n);
    EXPECT_NEAR(t.norm(), 1.0, 1e-12);
    EXPECT_NEAR(t.dot(n), 0.0, 1e-12);
  }
}

}  // namespace
}  // namespace prt
