// Tests of host/core/sh_projection.h: exact projection of band-limited functions, equirect maps,
// windows, zonal harmonics of the clamped cosine and the Phong lobe, Funk-Hecke convolution.
#include "host/core/sh_projection.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "host/core/quadrature.h"
#include "host/core/sh.h"

namespace prt::sh {
namespace {

constexpr double kPi = std::numbers::pi;

// project() of a band-limited f with the default exact rule: sums of ~order^3 products of
// values rounded to a few ulps. Measured below 1e-14 for order 12.
constexpr double kExactProjectionTolerance = 1e-13;
// Equirect midpoint rule: for a map sampled from a band-limited f of band < L, the error per
// coefficient is about C (L / H)^2 max|f| (second-order midpoint rule in theta; the columns
// are exact). Measured C below 1 for random order-5 maps with |coeffs| ~ 1 at H = 32..256;
// 4 leaves margin and a rule of first order (a wrong solid angle or an off-by-half pixel
// centre, error ~ L / H) fails it at H = 256.
constexpr double kEquirectConstant = 4.0;
// Closed-form zonal coefficients against exact Gauss-Legendre quadrature on [0, 1] (the
// integrand z^n P_l(z) is a polynomial): both are accurate to a few ulps of O(1) values.
constexpr double kZonalTolerance = 1e-14;
// Clamped cosine against the generic project() of max(z, 0) with a large rule: the kink at
// z = 0 limits Gauss-Legendre to O(1/n^2) convergence; measured 2.0e-5 with 400 bands
// (200 nodes in z). A wrong closed-form coefficient is off by 1e-2 or more.
constexpr double kKinkProjectionTolerance = 5e-5;
// Gauss nodes carry ~1 ulp (2.2e-16) of rounding, which z^n amplifies n times: the quadrature
// reference of the Phong lobe is good to about n ulps relative (measured 3e-14 at n = 100).
constexpr double kUlp = 2.2e-16;

std::vector<double> random_coeffs(int order, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<double> c(static_cast<std::size_t>(num_coeffs(order)));
  for (double& v : c) v = normal(rng);
  return c;
}

TEST(ShProject, BandLimitedFunctionIsRecoveredExactly) {
  for (int order : {1, 2, 5, 12}) {
    const std::vector<double> c = random_coeffs(order, static_cast<unsigned>(order));
    const SphereFunction f = [&](const Eigen::Vector3d& s) {
      return reconstruct(order, c.data(), s);
    };
    const std::vector<double> p = project(order, f);
    ASSERT_EQ(p.size(), c.size());
    double worst = 0.0;
    for (std::size_t i = 0; i < c.size(); ++i) worst = std::max(worst, std::abs(p[i] - c[i]));
    EXPECT_LE(worst, kExactProjectionTolerance) << "order " << order;
    // Projecting to a higher order gives zeros above the function's bands.
    const std::vector<double> higher = project(order + 3, f);
    for (std::size_t i = 0; i < higher.size(); ++i) {
      const double expected = i < c.size() ? c[i] : 0.0;
      EXPECT_NEAR(higher[i], expected, kExactProjectionTolerance) << "order " << order;
    }
  }
}

TEST(ShProject, ReconstructRoundTrip) {
  constexpr int kOrder = 8;
  const std::vector<double> c = random_coeffs(kOrder, 99);
  const SphereFunction f = [&](const Eigen::Vector3d& s) {
    return reconstruct(kOrder, c.data(), s);
  };
  const std::vector<double> p = project(kOrder, f);
  std::mt19937 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int k = 0; k < 100; ++k) {
    const Eigen::Vector3d s = Eigen::Vector3d(normal(rng), normal(rng), normal(rng)).normalized();
    EXPECT_NEAR(reconstruct(kOrder, p.data(), s), f(s), kExactProjectionTolerance);
  }
}

TEST(ShProject, LargerRuleStillExactAndBadArgumentsThrow) {
  const std::vector<double> c = random_coeffs(4, 3);
  const SphereFunction f = [&](const Eigen::Vector3d& s) { return reconstruct(4, c.data(), s); };
  const std::vector<double> p = project(4, f, 40);
  for (std::size_t i = 0; i < c.size(); ++i) EXPECT_NEAR(p[i], c[i], kExactProjectionTolerance);
  EXPECT_THROW(project(0, f), std::invalid_argument);
  EXPECT_THROW(project(kMaxOrder + 1, f), std::invalid_argument);
  EXPECT_THROW(project(4, f, -1), std::invalid_argument);
  EXPECT_THROW(project(4, SphereFunction{}), std::invalid_argument);
}

TEST(ShEquirect, DirectionConvention) {
  // Row 0 is the zenith; column 0 starts at +x, then +y.
  EXPECT_LE((equirect_direction(0.0, 0.0) - Eigen::Vector3d(0, 0, 1)).norm(), 1e-15);
  EXPECT_LE((equirect_direction(0.0, 0.5) - Eigen::Vector3d(1, 0, 0)).norm(), 1e-15);
  EXPECT_LE((equirect_direction(0.25, 0.5) - Eigen::Vector3d(0, 1, 0)).norm(), 1e-15);
  EXPECT_LE((equirect_direction(0.5, 0.5) - Eigen::Vector3d(-1, 0, 0)).norm(), 1e-15);
  EXPECT_LE((equirect_direction(0.75, 1.0) - Eigen::Vector3d(0, 0, -1)).norm(), 1e-15);
  // Round trip through equirect_uv.
  for (double u : {0.0, 0.1, 0.37, 0.5, 0.99}) {
    for (double v : {0.05, 0.3, 0.5, 0.77, 0.95}) {
      const Eigen::Vector2d uv = equirect_uv(equirect_direction(u, v));
      EXPECT_NEAR(uv.x(), u, 1e-14);
      EXPECT_NEAR(uv.y(), v, 1e-14);
    }
  }
  EXPECT_EQ(equirect_uv(Eigen::Vector3d(0, 0, 2)).y(), 0.0);  // any length, pole -> u = 0
  EXPECT_EQ(equirect_uv(Eigen::Vector3d(0, 0, 2)).x(), 0.0);
  EXPECT_THROW(equirect_direction(0.0, 1.5), std::invalid_argument);
  EXPECT_THROW(equirect_direction(std::numeric_limits<double>::quiet_NaN(), 0.5),
               std::invalid_argument);
  EXPECT_THROW(equirect_uv(Eigen::Vector3d::Zero()), std::invalid_argument);
}

Image make_map(int W, int H, const std::array<SphereFunction, 3>& f) {
  Image img;
  img.width = W;
  img.height = H;
  img.rgb.resize(3 * static_cast<std::size_t>(W) * static_cast<std::size_t>(H));
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const Eigen::Vector3d s = equirect_direction((x + 0.5) / W, (y + 0.5) / H);
      for (std::size_t c = 0; c < 3; ++c) img.pixel(x, y)[c] = static_cast<float>(f[c](s));
    }
  }
  return img;
}

TEST(ShEquirect, ConstantMapProjectsToTwoSqrtPiTimesValue) {
  const float rgb[3] = {1.5f, 2.0f, 0.25f};
  constexpr int kOrder = 6;
  for (auto [W, H] : {std::pair{64, 32}, {7, 3}, {1, 1}}) {
    Image img;
    img.width = W;
    img.height = H;
    for (int k = 0; k < W * H; ++k) img.rgb.insert(img.rgb.end(), rgb, rgb + 3);
    const Eigen::MatrixX3d c = project_equirect(kOrder, img);
    ASSERT_EQ(c.rows(), num_coeffs(kOrder));
    for (int ch = 0; ch < 3; ++ch) {
      // Exact solid angles sum to 4 pi, so coefficient 0 is exact to rounding.
      EXPECT_NEAR(c(0, ch), 2.0 * std::sqrt(kPi) * rgb[ch], 1e-13) << W << "x" << H;
      if (W < 16) continue;  // a 1-pixel map is not meant to resolve band 1
      for (int l = 1; l < kOrder; ++l) {
        // The midpoint rule's error only: zero to rounding for odd l (north-south symmetry)
        // and for m != 0 (uniform columns), O((l / H)^2) for even l.
        const double tol = kEquirectConstant * (static_cast<double>(l * l) / (H * H)) * rgb[ch];
        for (int m = -l; m <= l; ++m) EXPECT_NEAR(c(index(l, m), ch), 0.0, tol) << l << " " << m;
      }
    }
  }
}

TEST(ShEquirect, SampledBandLimitedMapConvergesAtSecondOrder) {
  constexpr int kOrder = 5;
  std::array<std::vector<double>, 3> coeffs = {random_coeffs(kOrder, 1), random_coeffs(kOrder, 2),
                                               random_coeffs(kOrder, 3)};
  std::array<SphereFunction, 3> f;
  for (std::size_t c = 0; c < 3; ++c) {
    f[c] = [&coeffs, c](const Eigen::Vector3d& s) {
      return reconstruct(kOrder, coeffs[c].data(), s);
    };
  }
  double previous = 0.0;
  for (int H : {32, 64, 128, 256}) {
    const Eigen::MatrixX3d p = project_equirect(kOrder, make_map(2 * H, H, f));
    double worst = 0.0;
    for (int c = 0; c < 3; ++c) {
      for (int i = 0; i < num_coeffs(kOrder); ++i) {
        const double expected = coeffs[static_cast<std::size_t>(c)][static_cast<std::size_t>(i)];
        worst = std::max(worst, std::abs(p(i, c) - expected));
      }
    }
    const double bound = kEquirectConstant * (kOrder * kOrder) / static_cast<double>(H * H);
    std::printf("equirect %d x %d, order %d: max coefficient error %.3g (bound %.3g)\n", 2 * H, H,
                kOrder, worst, bound);
    EXPECT_LE(worst, bound) << "H=" << H;
    // Second order: halving the pixel size cuts the error about 4x (float pixels set a floor
    // near 1e-7 that these resolutions stay above).
    if (previous > 0.0) {
      EXPECT_LT(worst, previous / 3.0) << "H=" << H;
    }
    previous = worst;
  }
}

TEST(ShEquirect, BadImagesThrow) {
  Image empty;
  EXPECT_THROW(project_equirect(3, empty), std::invalid_argument);
  Image wrong;
  wrong.width = 4;
  wrong.height = 2;
  wrong.rgb.resize(10);
  EXPECT_THROW(project_equirect(3, wrong), std::invalid_argument);
  Image ok;
  ok.width = 2;
  ok.height = 1;
  ok.rgb.resize(6, 1.0f);
  EXPECT_THROW(project_equirect(0, ok), std::invalid_argument);
}

TEST(ShWindow, OneAtBandZeroAndDecreasing) {
  for (Window w : {Window::Hanning, Window::Lanczos}) {
    for (int order : {1, 2, 5, 10, 31}) {
      EXPECT_EQ(window_factor(w, 0, order), 1.0);
      double previous = 1.0;
      for (int l = 1; l < order; ++l) {
        const double f = window_factor(w, l, order);
        EXPECT_LT(f, previous) << "l=" << l << " order " << order;
        EXPECT_GT(f, 0.0);
        previous = f;
      }
      EXPECT_EQ(window_factor(w, order, order), 0.0);
      EXPECT_EQ(window_factor(w, order + 5, order), 0.0);
    }
  }
  // Hanning at half the order is exactly 1/2; Lanczos is 2/pi there (sinc(1/2)).
  EXPECT_NEAR(window_factor(Window::Hanning, 5, 10), 0.5, 1e-15);
  EXPECT_NEAR(window_factor(Window::Lanczos, 5, 10), 2.0 / kPi, 1e-15);
  EXPECT_EQ(window_factor(Window::None, 7, 3), 1.0);
  EXPECT_THROW(window_factor(Window::Hanning, -1, 3), std::invalid_argument);
  EXPECT_THROW(window_factor(Window::Hanning, 1, 0), std::invalid_argument);
}

TEST(ShWindow, ApplyWindowScalesEachBand) {
  constexpr int kOrder = 6;
  std::vector<double> c = random_coeffs(kOrder, 8);
  const std::vector<double> original = c;
  apply_window(kOrder, Window::Lanczos, c.data());
  for (int l = 0; l < kOrder; ++l) {
    for (int m = -l; m <= l; ++m) {
      const auto i = static_cast<std::size_t>(index(l, m));
      EXPECT_DOUBLE_EQ(c[i], original[i] * window_factor(Window::Lanczos, l, kOrder));
    }
  }
  std::vector<double> same = original;
  apply_window(kOrder, Window::None, same.data());
  EXPECT_EQ(same, original);
}

TEST(ShWindow, NamesRoundTripAndUnknownNamesNameTheOption) {
  for (Window w : {Window::None, Window::Hanning, Window::Lanczos})
    EXPECT_EQ(parse_window(to_string(w)), w) << to_string(w);
  EXPECT_STREQ(to_string(Window::Hanning), "hanning");
  for (const char* bad : {"", "Hanning", "hann", "gauss", "none "}) {
    try {
      parse_window(bad);
      ADD_FAILURE() << "accepted '" << bad << "'";
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "--window");
      EXPECT_EQ(e.problem(),
                "unknown window '" + std::string(bad) + "' (one of none, hanning, lanczos)");
    }
  }
  try {
    parse_window("box", "window");
    ADD_FAILURE() << "accepted 'box'";
  } catch (const InputError& e) {
    EXPECT_EQ(e.subject(), "window");
  }
}

// 2 pi integral_0^1 k(z) y_l^0(z) dz for a zonal kernel k, by Gauss-Legendre on [0, 1] with
// n nodes, through evaluate() (an independent path from the closed forms).
double zonal_by_quadrature(int l, int nodes, const std::function<double(double)>& k) {
  const Rule1D rule = gauss_legendre(nodes, 0.0, 1.0);
  double sum = 0.0;
  for (std::size_t i = 0; i < rule.nodes.size(); ++i) {
    const double z = rule.nodes[i];
    const std::vector<double> y =
        evaluate(l + 1, Eigen::Vector3d(std::sqrt((1.0 - z) * (1.0 + z)), 0.0, z));
    sum += rule.weights[i] * k(z) * y[static_cast<std::size_t>(index(l, 0))];
  }
  return 2.0 * kPi * sum;
}

TEST(ShZonal, ClampedCosineClosedForm) {
  const std::vector<double> z = clamped_cosine_zonal(kMaxOrder);
  ASSERT_EQ(z.size(), static_cast<std::size_t>(kMaxOrder));
  EXPECT_NEAR(z[0], std::sqrt(kPi) / 2.0, 1e-15);
  EXPECT_NEAR(z[1], std::sqrt(kPi / 3.0), 1e-15);
  EXPECT_NEAR(z[2], std::sqrt(5.0 * kPi) / 8.0, 1e-15);
  for (int l = 3; l < kMaxOrder; l += 2) EXPECT_EQ(z[static_cast<std::size_t>(l)], 0.0) << l;
  // Every band against exact quadrature of z y_l^0 on the upper hemisphere (degree l + 1).
  for (int l = 0; l < kMaxOrder; ++l) {
    const double q = zonal_by_quadrature(l, l / 2 + 2, [](double t) { return t; });
    EXPECT_NEAR(z[static_cast<std::size_t>(l)], q, kZonalTolerance) << "l=" << l;
  }
  // The clamped cosine is pi times the n = 1 normalised Phong lobe.
  const std::vector<double> phong1 = phong_lobe_zonal(kMaxOrder, 1.0);
  for (int l = 0; l < kMaxOrder; ++l) {
    EXPECT_NEAR(z[static_cast<std::size_t>(l)], kPi * phong1[static_cast<std::size_t>(l)],
                kZonalTolerance);
  }
}

TEST(ShZonal, ClampedCosineAgainstGenericProjection) {
  constexpr int kOrder = 10;
  const std::vector<double> z = clamped_cosine_zonal(kOrder);
  const std::vector<double> p = project(
      kOrder, [](const Eigen::Vector3d& s) { return std::max(s.z(), 0.0); }, 400);
  double worst = 0.0;
  for (int l = 0; l < kOrder; ++l) {
    for (int m = -l; m <= l; ++m) {
      const double expected = m == 0 ? z[static_cast<std::size_t>(l)] : 0.0;
      worst = std::max(worst, std::abs(p[static_cast<std::size_t>(index(l, m))] - expected));
    }
  }
  std::printf("clamped cosine: max |closed form - project(max(z,0), 400 bands)| = %.3g\n", worst);
  EXPECT_LE(worst, kKinkProjectionTolerance);
}

TEST(ShZonal, PhongLobeAgainstQuadrature) {
  constexpr int kOrder = 20;
  for (double n : {0.0, 1.0, 10.0, 100.0}) {
    const std::vector<double> z = phong_lobe_zonal(kOrder, n);
    // The lobe integrates to 1 over the hemisphere, so z_0 = 1 / sqrt(4 pi) for every n.
    EXPECT_NEAR(z[0], 1.0 / std::sqrt(4.0 * kPi), 1e-15) << "n=" << n;
    const int degree = static_cast<int>(n) + kOrder;  // z^n P_l(z), l < kOrder
    for (int l = 0; l < kOrder; ++l) {
      const double q = zonal_by_quadrature(
          l, degree / 2 + 1, [n](double t) { return (n + 1.0) / (2.0 * kPi) * std::pow(t, n); });
      const double tol = kZonalTolerance + 4.0 * n * kUlp * std::abs(q);
      EXPECT_NEAR(z[static_cast<std::size_t>(l)], q, tol) << "n=" << n << " l=" << l;
    }
  }
  // A non-integer exponent: the integrand is not a polynomial (z^2.5 has a singular third
  // derivative at 0), so the quadrature converges algebraically; 400 nodes reach ~1e-12.
  const std::vector<double> z = phong_lobe_zonal(kOrder, 2.5);
  for (int l = 0; l < kOrder; ++l) {
    const double q =
        zonal_by_quadrature(l, 400, [](double t) { return 3.5 / (2.0 * kPi) * std::pow(t, 2.5); });
    EXPECT_NEAR(z[static_cast<std::size_t>(l)], q, 1e-10) << "l=" << l;
  }
}

TEST(ShZonal, PhongLobeSharpExponentIsStable) {
  constexpr double kN = 10000.0;
  const std::vector<double> z = phong_lobe_zonal(kMaxOrder, kN);
  EXPECT_NEAR(z[0], 1.0 / std::sqrt(4.0 * kPi), 1e-15);
  // Independent check where the lobe lives: z = 1 - u, (1 - u)^n < e^-100 beyond u = 0.01, so
  // 2 pi integral over u in [0, 0.01] with 200 Gauss nodes is accurate far below 1e-12.
  const Rule1D rule = gauss_legendre(200, 0.0, 0.01);
  for (int l = 0; l < kMaxOrder; ++l) {
    const double zl = z[static_cast<std::size_t>(l)];
    ASSERT_TRUE(std::isfinite(zl)) << "l=" << l;
    // Nearly a delta at +z: 0 < z_l <= y_l^0(+z) = sqrt((2l+1)/(4 pi)), and close to it.
    const double delta = std::sqrt((2.0 * l + 1.0) / (4.0 * kPi));
    EXPECT_GT(zl, 0.0);
    EXPECT_LE(zl, delta);
    double sum = 0.0;
    for (std::size_t i = 0; i < rule.nodes.size(); ++i) {
      const double t = 1.0 - rule.nodes[i];
      const std::vector<double> y =
          evaluate(l + 1, Eigen::Vector3d(std::sqrt((1.0 - t) * (1.0 + t)), 0.0, t));
      sum += rule.weights[i] * std::pow(t, kN) * y[static_cast<std::size_t>(index(l, 0))];
    }
    EXPECT_NEAR(zl, (kN + 1.0) * sum, 1e-12) << "l=" << l;
  }
  EXPECT_THROW(phong_lobe_zonal(4, -0.5), std::invalid_argument);
  EXPECT_THROW(phong_lobe_zonal(4, std::numeric_limits<double>::infinity()), std::invalid_argument);
  EXPECT_THROW(phong_lobe_zonal(0, 1.0), std::invalid_argument);
  EXPECT_THROW(clamped_cosine_zonal(0), std::invalid_argument);
}

TEST(ShZonal, ConvolvingConstantLightWithClampedCosineGivesIrradiancePi) {
  // Constant radiance 1 is l_0 = 2 sqrt(pi); irradiance on any normal is pi.
  constexpr int kOrder = 5;
  std::vector<double> light(static_cast<std::size_t>(num_coeffs(kOrder)), 0.0);
  light[0] = 2.0 * std::sqrt(kPi);
  convolve_zonal(kOrder, clamped_cosine_zonal(kOrder), light.data());
  EXPECT_NEAR(reconstruct(kOrder, light.data(), Eigen::Vector3d(0, 0, 1)), kPi, 1e-14);
  EXPECT_NEAR(reconstruct(kOrder, light.data(), Eigen::Vector3d(0, 1, 0)), kPi, 1e-14);
  // Light y_1^0 (a cosine lobe) convolves band 1 by sqrt(4 pi / 3) z_1 = 2 pi / 3.
  std::vector<double> c(static_cast<std::size_t>(num_coeffs(kOrder)), 0.0);
  c[2] = 1.0;
  convolve_zonal(kOrder, clamped_cosine_zonal(kOrder), c.data());
  EXPECT_NEAR(c[2], 2.0 * kPi / 3.0, 1e-14);
  EXPECT_THROW(convolve_zonal(kOrder, std::vector<double>(3), c.data()), std::invalid_argument);
}

}  // namespace
}  // namespace prt::sh
