// Tests for render/cpu/lobe.h: the SH directional derivative against sh::evaluate and central
// differences on the sphere; the incident lobe's exit radiance u(v) . b against the exact
// reflection integral of host/core/brdf.h (brdf_light_row) under a smooth light, within a bound
// derived from the truncation (Cauchy-Schwarz on the bands >= N of the lobe and of the
// horizon-cut incident radiance), and that the bound fails without the dipole term; errors.
#include "render/cpu/lobe.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/brdf.h"
#include "host/core/error.h"
#include "host/core/hemisphere_gram.h"
#include "host/core/sh.h"

namespace {

using prt::render::IncidentLobe;

constexpr double kPi = std::numbers::pi;

// y against sh::evaluate: the same recurrence in the same order of operations, double.
constexpr double kValueTolerance = 1e-13;
// dy against central differences of sh::evaluate along the great circle through s in the
// direction of w, Richardson-extrapolated from steps h and h/2 (h = 1e-3): truncation
// O(h^4 |d^5 y / dt^5|) <= 1e-12 l^5 |w|^5 ~ 1e-10, rounding 1e-16 / h = 1e-13; relative to the
// band's scale (l + 1) |w|.
constexpr double kDerivativeStep = 1e-3;
constexpr double kDerivativeTolerance = 1e-9;
// brdf_light_row's own quadrature error (host/core/brdf.h: below 5e-8 per entry for Phong n >= 1)
// summed over 100 coefficients of a light of norm ~4: an absolute slack on the bound.
constexpr double kRowSlack = 2e-6;

std::vector<Eigen::Vector3d> directions(unsigned seed, int count) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  std::vector<Eigen::Vector3d> out = {{0, 0, 1}, {0, 0, -1}, {1, 0, 0}, {0, 1, 0}};
  for (int i = 0; i < count; ++i)
    out.push_back(Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized());
  return out;
}

// A unit vector orthogonal to s.
Eigen::Vector3d tangent_of(const Eigen::Vector3d& s, unsigned salt) {
  const Eigen::Vector3d t =
      std::abs(s.z()) < 0.9 ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitX();
  Eigen::Vector3d w = (t - t.dot(s) * s).normalized();
  const double a = 0.7 * salt;  // turned about s so that w is not always in the same plane
  return (std::cos(a) * w + std::sin(a) * s.cross(w)).normalized();
}

TEST(ShDerivative, ValuesAreShEvaluate) {
  for (int order = 1; order <= 10; ++order) {
    const int n = order * order;
    std::vector<double> y(static_cast<std::size_t>(n)), dy(static_cast<std::size_t>(n));
    for (const Eigen::Vector3d& s : directions(static_cast<unsigned>(order), 40)) {
      prt::render::sh_evaluate_with_derivative(order, s, Eigen::Vector3d(0.3, -0.2, 0.5), y.data(),
                                               dy.data());
      const std::vector<double> want = prt::sh::evaluate(order, s);
      for (int j = 0; j < n; ++j)
        ASSERT_NEAR(y[static_cast<std::size_t>(j)], want[static_cast<std::size_t>(j)],
                    kValueTolerance)
            << "order " << order << " coefficient " << j;
    }
  }
}

TEST(ShDerivative, TangentialDerivativeMatchesCentralDifferencesOnTheSphere) {
  const int order = 10, n = order * order;
  std::vector<double> y(n), dy(n);
  double largest = 0;
  unsigned salt = 0;
  for (const Eigen::Vector3d& s : directions(5, 60)) {
    const Eigen::Vector3d w = 1.7 * tangent_of(s, ++salt);  // not unit: dy is linear in w
    prt::render::sh_evaluate_with_derivative(order, s, w, y.data(), dy.data());
    const Eigen::Vector3d t = w.normalized();
    const double speed = w.norm();
    auto central = [&](int j, double h) {  // along c(a) = cos(a) s + sin(a) t, times |w|
      const double a = h / speed;
      const std::vector<double> plus =
          prt::sh::evaluate(order, (std::cos(a) * s + std::sin(a) * t).normalized());
      const std::vector<double> minus =
          prt::sh::evaluate(order, (std::cos(a) * s - std::sin(a) * t).normalized());
      return (plus[static_cast<std::size_t>(j)] - minus[static_cast<std::size_t>(j)]) / (2.0 * a) *
             speed;
    };
    for (int j = 0; j < n; ++j) {
      const auto i = static_cast<std::size_t>(j);
      const double h = kDerivativeStep;
      const double fd = (4.0 * central(j, h / 2) - central(j, h)) / 3.0;
      largest = std::max(largest, std::abs(fd));
      const int l = prt::sh::band_of(j);
      ASSERT_NEAR(dy[i], fd, kDerivativeTolerance * (l + 1) * speed)
          << "direction " << s.transpose() << " coefficient " << j;
    }
  }
  EXPECT_GT(largest, 1.0);  // the derivatives compared are not all small
}

TEST(ShDerivative, BadInputThrows) {
  std::vector<double> y(4), dy(4);
  EXPECT_THROW(
      prt::render::sh_evaluate_with_derivative(0, {0, 0, 1}, {1, 0, 0}, y.data(), dy.data()),
      std::invalid_argument);
  EXPECT_THROW(
      prt::render::sh_evaluate_with_derivative(2, {0, 0, 2}, {1, 0, 0}, y.data(), dy.data()),
      std::invalid_argument);
  EXPECT_THROW(
      prt::render::sh_evaluate_with_derivative(2, {0, 0, 1}, {NAN, 0, 0}, y.data(), dy.data()),
      std::invalid_argument);
}

// ---- The lobe against the exact reflection integral -------------------------------------------

prt::Material material(const std::string& spec) {
  return prt::parse_material(spec, Eigen::Vector3f::Ones());
}

// A smooth band-limited light (local frame): coefficients of band l ~ N(0, 1) / (1 + l^2), plus
// a constant, so that it is mostly positive.
Eigen::VectorXd smooth_light(int order, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> g;
  Eigen::VectorXd l(order * order);
  for (int j = 0; j < order * order; ++j) {
    const int b = prt::sh::band_of(j);
    l[j] = g(rng) / (1.0 + b * b);
  }
  l[0] += 3.0;
  return l;
}

// |K_v|^2 = int_S K(v, s)^2 ds of the whole-sphere kernel of render/cpu/lobe.h (2) in closed form:
//  Phong: K = c max(r . s, 0)^n s_z; about r, s = t r + sqrt(1 - t^2) (cos psi e1 + sin psi e2)
//    with e1 in the plane of r and e_z, the azimuthal mean of s_z^2 is t^2 r_z^2 +
//    (1 - t^2)(1 - r_z^2)/2, so |K|^2 = 2 pi c^2 (r_z^2 / (2n + 3) + (1 - r_z^2) / 2
//    (1 / (2n + 1) - 1 / (2n + 3))).
//  Lambert: K = max(s_z, 0) / pi, |K|^2 = 2 / (3 pi).
double kernel_norm2(const prt::Material& m, const Eigen::Vector3d& v) {
  if (m.kind == prt::Material::Kind::Lambert) return 2.0 / (3.0 * kPi);
  const double n = m.exponent, c = (n + 2.0) / (2.0 * kPi), rz2 = v.z() * v.z();
  return 2.0 * kPi * c * c *
         (rz2 / (2.0 * n + 3.0) +
          (1.0 - rz2) / 2.0 * (1.0 / (2.0 * n + 1.0) - 1.0 / (2.0 * n + 3.0)));
}

struct LobeCheck {
  double relative_l2 = 0;   // |u . b - truth| over the views, relative to |truth|
  double worst_excess = 0;  // max over views of |error| - bound (<= 0 when the bound holds)
};

// Views on a grid over the upper hemisphere; light `l` (local, order N), b = A l its plain
// hemispherical projection (the incident bake's b for an unshadowed vertex, host/bake/bake.h).
// The truth is g(v) . l with g = brdf_light_row, the exact int_H f s_z L. The bound per view is
// |K_v - P_N K_v| |F - P_N F| (Cauchy-Schwarz on the error int (K - P_N K)(F - P_N F), F = L 1_H):
// |K_v - P_N K_v|^2 = |K_v|^2 - |u(v)|^2 (u = the coefficients of P_N K_v when (2) is right) and
// |F - P_N F|^2 = l^T A l - |A l|^2.
LobeCheck check_lobe(const prt::Material& m, int order, const IncidentLobe& lobe) {
  const Eigen::VectorXd l = smooth_light(order, 3);
  const Eigen::MatrixXd a = prt::sh::hemisphere_gram(order);
  const Eigen::VectorXd b = a * l;
  const double f_high = std::sqrt(std::max(0.0, l.dot(a * l) - b.squaredNorm()));
  Eigen::VectorXd u(order * order);
  LobeCheck out;
  out.worst_excess = -1e300;
  double err2 = 0, norm2 = 0;
  for (int iz = 0; iz < 16; ++iz) {
    const double vz = (iz + 0.5) / 16.0, st = std::sqrt(1.0 - vz * vz);
    for (int ip = 0; ip < 6; ++ip) {
      const double phi = 2.0 * kPi * (ip + 0.25) / 6.0;
      const Eigen::Vector3d v(st * std::cos(phi), st * std::sin(phi), vz);
      prt::render::lobe_weights(lobe, v, u.data());
      const double got = u.dot(b);
      const double truth = prt::brdf_light_row(m, v, order).dot(l);
      const double k_high = std::sqrt(std::max(0.0, kernel_norm2(m, v) - u.squaredNorm()));
      out.worst_excess =
          std::max(out.worst_excess, std::abs(got - truth) - (k_high * f_high + kRowSlack));
      err2 += (got - truth) * (got - truth);
      norm2 += truth * truth;
    }
  }
  out.relative_l2 = std::sqrt(err2 / norm2);
  return out;
}

TEST(IncidentLobe, MatchesTheBrdfRowUnderSmoothLightWithinTheTruncationBound) {
  for (const std::string spec : {"lambert", "phong:1", "phong:4", "phong:16", "phong:64"}) {
    for (int order : {3, 5, 8, 10}) {
      const prt::Material m = material(spec);
      const LobeCheck c = check_lobe(m, order, prt::render::incident_lobe(m, order));
      std::printf("%-9s light order %2d: relative L2 error %.2e, worst |error| - bound %.2e\n",
                  spec.c_str(), order, c.relative_l2, c.worst_excess);
      EXPECT_LE(c.worst_excess, 0.0) << spec << " order " << order;
    }
  }
}

// Without the dipole term (the cosine taken at the lobe's centre), the bound fails: the term is
// what makes (2) exact up to truncation.
TEST(IncidentLobe, DipoleTermIsNeeded) {
  for (const std::string spec : {"phong:1", "phong:16"}) {
    const prt::Material m = material(spec);
    IncidentLobe lobe = prt::render::incident_lobe(m, 8);
    const double with = check_lobe(m, 8, lobe).relative_l2;
    lobe.dipole = 0;
    const LobeCheck without = check_lobe(m, 8, lobe);
    std::printf("%s light order 8: relative L2 error %.2e with the dipole term, %.2e without\n",
                spec.c_str(), with, without.relative_l2);
    EXPECT_GT(without.worst_excess, 0.0) << spec;
    EXPECT_GT(without.relative_l2, 10 * with) << spec;
  }
}

TEST(IncidentLobe, FactorsAndAxes) {
  const IncidentLobe lambert = prt::render::incident_lobe(material("lambert"), 4);
  EXPECT_FALSE(lambert.mirror);
  EXPECT_EQ(lambert.dipole, 0.0);
  ASSERT_EQ(lambert.g.size(), 4u);
  // Irradiance / pi: A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4, A_3 = 0 (Ramamoorthi-Hanrahan), / pi.
  EXPECT_NEAR(lambert.g[0], 1.0, 1e-15);
  EXPECT_NEAR(lambert.g[1], 2.0 / 3.0, 1e-15);
  EXPECT_NEAR(lambert.g[2], 0.25, 1e-15);
  EXPECT_NEAR(lambert.g[3], 0.0, 1e-15);
  const prt::Material phong = prt::parse_material("phong:7", Eigen::Vector3f(0.5f, 0.25f, 1.0f));
  const IncidentLobe p = prt::render::incident_lobe(phong, 3);
  EXPECT_TRUE(p.mirror);
  EXPECT_EQ(p.dipole, 1.0 / 8.0);
  // g_0 = sqrt(4 pi) z_0 = 1 for every normalised lobe: a constant incident radiance 1 seen at
  // normal incidence gives the albedo of Phong at normal incidence, 1.
  EXPECT_NEAR(p.g[0], 1.0, 1e-15);
  EXPECT_EQ(p.albedo[0], 0.5);
  EXPECT_EQ(p.albedo[1], 0.25);
  EXPECT_EQ(p.albedo[2], 1.0);
}

TEST(IncidentLobe, WardAndBadOrdersAreRefused) {
  try {
    prt::render::incident_lobe(material("ward:0.3"), 3);
    FAIL() << "ward accepted";
  } catch (const prt::InputError& e) {
    EXPECT_EQ(e.subject(), "material");
    EXPECT_NE(std::string(e.what()).find("phong"), std::string::npos) << e.what();
  }
  EXPECT_THROW(prt::render::incident_lobe(material("lambert"), 0), std::invalid_argument);
  EXPECT_THROW(prt::render::incident_lobe(material("lambert"), prt::render::kMaxIncidentOrder + 1),
               std::invalid_argument);
  IncidentLobe broken = prt::render::incident_lobe(material("lambert"), 3);
  broken.g.pop_back();
  std::vector<double> u(9);
  EXPECT_THROW(prt::render::lobe_weights(broken, {0, 0, 1}, u.data()), prt::InternalError);
}

}  // namespace
