// Tests of host/core/exit_kernel.h: the tabulated exit-projected BRDF against a direct fine
// quadrature of its definition (no rotation, no table), at random views and lights with any
// azimuth, for Lambert and Phong lobes from broad to sharp; and its refusals.
#include "host/core/exit_kernel.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>
#include <vector>

#include "host/core/quadrature.h"
#include "host/core/sh.h"

namespace prt {
namespace {

// Agreement of the table with the direct rule, relative to the largest |h_e| seen at that
// order (the table's linear interpolation and the two rules' own errors).
constexpr double kKernelTolerance = 2e-3;

// h_e(v, s), e = 1..NE, from its definition: y_e(v) . s_z P_e sum_q w_q y_e(u_q) f(u_q, s) on
// a fine Gauss-Legendre (u_z) x azimuth rule over the hemisphere.
std::vector<double> direct(const Material& m, int NE, const Eigen::Vector3d& v,
                           const Eigen::Vector3d& s, int nz, int nphi) {
  const Rule1D z = gauss_legendre(nz, 0.0, 1.0);
  Eigen::VectorXd c = Eigen::VectorXd::Zero(NE * NE), y(NE * NE);
  for (std::size_t a = 0; a < z.nodes.size(); ++a)
    for (int b = 0; b < nphi; ++b) {
      const double phi = 2 * std::numbers::pi * (b + 0.5) / nphi;
      const double r = std::sqrt(1 - z.nodes[a] * z.nodes[a]);
      const Eigen::Vector3d u(r * std::cos(phi), r * std::sin(phi), z.nodes[a]);
      const double f = brdf(m, u, s);
      if (f == 0) continue;
      sh::evaluate(NE, u, y.data());
      c += z.weights[a] * 2 * std::numbers::pi / nphi * f * y;
    }
  std::vector<double> out;
  for (int e = 1; e <= NE; ++e) {
    Eigen::VectorXd ye(e * e);
    sh::evaluate(e, v, ye.data());
    out.push_back(s.z() * ye.dot(projection_operator(Projection::LeastSquares, e) * c.head(e * e)));
  }
  return out;
}

Eigen::Vector3d random_upper(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  Eigen::Vector3d d(g(rng), g(rng), g(rng));
  d.z() = std::abs(d.z()) + 0.05;  // off the horizon, where both rules are smooth
  return d.normalized();
}

TEST(ExitKernel, MatchesTheDirectIntegralAtAnyAzimuth) {
  struct Case {
    const char* spec;
    int nz, nphi;  // the direct rule, fine enough for the lobe
  };
  for (const Case& c : {Case{"lambert", 64, 64}, Case{"phong:4", 128, 256},
                        Case{"phong:16", 256, 512}, Case{"phong:100", 512, 1024}}) {
    const Material m = parse_material(c.spec, Eigen::Vector3f::Ones());
    const int NE = 6;
    const ExitKernel k(m, Projection::LeastSquares, NE);
    std::mt19937_64 rng(7);
    std::vector<double> worst(NE, 0.0), scale(NE, 0.0), h(NE);
    for (int t = 0; t < 12; ++t) {
      const Eigen::Vector3d v = random_upper(rng), s = random_upper(rng);
      k.evaluate(v, s, h.data());
      const std::vector<double> ref = direct(m, NE, v, s, c.nz, c.nphi);
      for (int e = 1; e <= NE; ++e) {
        const double d = ref[e - 1];
        worst[e - 1] = std::max(worst[e - 1], std::abs(h[e - 1] - d));
        scale[e - 1] = std::max(scale[e - 1], std::abs(d));
      }
    }
    for (int e = 1; e <= NE; ++e)
      EXPECT_LT(worst[e - 1], kKernelTolerance * scale[e - 1])
          << c.spec << " order " << e << ": " << worst[e - 1] / scale[e - 1];
  }
}

TEST(ExitKernel, HighOrdersApproachTheBrdfForABroadLobe) {
  // Phong 4 is resolved by order 8: h_8(v, s) tends to f(v, s) s_z away from the horizon.
  const Material m = parse_material("phong:4", Eigen::Vector3f::Ones());
  const ExitKernel k(m, Projection::LeastSquares, 8);
  std::mt19937_64 rng(3);
  std::vector<double> h(8);
  double worst = 0, scale = 0;
  for (int t = 0; t < 20; ++t) {
    const Eigen::Vector3d v = random_upper(rng), s = random_upper(rng);
    k.evaluate(v, s, h.data());
    const double f = brdf(m, v, s) * s.z();
    worst = std::max(worst, std::abs(h[7] - f));
    scale = std::max(scale, f);
  }
  EXPECT_LT(worst, 0.05 * scale);  // order-8 truncation of a Phong 4 lobe
}

TEST(ExitKernel, ZeroBelowTheHorizonAndRefusals) {
  const Material m = parse_material("phong:16", Eigen::Vector3f::Ones());
  const ExitKernel k(m, Projection::LeastSquares, 3);
  std::vector<double> h(3, 1.0);
  k.evaluate(Eigen::Vector3d(0, 0, 1), Eigen::Vector3d(1, 0, -0.1).normalized(), h.data());
  for (double x : h) EXPECT_EQ(x, 0.0);
  h.assign(3, 1.0);
  k.evaluate(Eigen::Vector3d(1, 0, -0.1).normalized(), Eigen::Vector3d(0, 0, 1), h.data());
  for (double x : h) EXPECT_EQ(x, 0.0);
  EXPECT_THROW(
      ExitKernel(parse_material("ward:0.2", Eigen::Vector3f::Ones()), Projection::LeastSquares, 3),
      std::invalid_argument);
  EXPECT_THROW(ExitKernel(m, Projection::LeastSquares, 0), std::invalid_argument);
  EXPECT_THROW(ExitKernel(m, Projection::LeastSquares, kMaxOperatorOrder + 1),
               std::invalid_argument);
  EXPECT_TRUE(ExitKernel::supports(parse_material("lambert", Eigen::Vector3f::Ones())));
  EXPECT_FALSE(ExitKernel::supports(parse_material("ward:0.2", Eigen::Vector3f::Ones())));
}

}  // namespace
}  // namespace prt
