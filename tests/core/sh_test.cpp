// Tests of host/core/sh.h and the SH self-checks of host/core/sh_check.h: the convention against closed
// forms, the fast polynomials against the recurrence, accuracy at high order, orthonormality.
#include "host/core/sh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/core/sh_check.h"

namespace prt::sh {
namespace {

constexpr double kPi = std::numbers::pi;

// Closed-form values agree with evaluate() to a few ulps of values <= 1.5: the table below
// uses sin/cos of theta and phi, evaluate() uses x, y, z, so they round differently.
constexpr double kClosedFormTolerance = 1e-14;
// evaluate_fast(double) vs evaluate(): measured 1.1e-15 (order 6, 2000 directions); the two are
// different roundings of the same polynomial (the largest term 8.2 in band 5 against values
// <= 1, about 10 ulps).
constexpr double kFastDoubleTolerance = 1e-14;
// evaluate_fast(float) vs evaluate() at the same (float) direction: measured 4.6e-7. Float unit
// roundoff is 6e-8 and band 5's Horner terms reach 8.2 for values <= 1 (factor ~9 lost to
// cancellation), so a few float ulps of the largest term; the header promises 1e-6.
constexpr double kFastFloatTolerance = 1e-6;
// Exact-quadrature orthonormality, max |G - I|: measured 9e-15 at order 31 and 1.1e-14 at
// order 64 (each entry sums thousands of products of values rounded to ~l ulps); 5e-14 leaves
// a 4x margin, while any wrong recurrence coefficient or sign gives errors of order 1e-3 to 1.
constexpr double kOrthonormalityTolerance = 5e-14;
// evaluate() vs an independent long-double evaluation (x87 80-bit, 64-bit mantissa: 5e-20)
// through theta, phi and the textbook recurrence including sin(theta): the header's 1e-13
// bound (measured 2.6e-14 at order 64).
constexpr double kLongDoubleTolerance = 1e-13;
// Addition theorem sum_m y_lm^2 = (2l+1)/(4 pi), relative: 2l+1 squares each with ~l ulps.
constexpr double kAdditionRelTolerance = 1e-13;

std::vector<Eigen::Vector3d> random_directions(int count, unsigned seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Eigen::Vector3d> out;
  while (static_cast<int>(out.size()) < count) {
    Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
    if (v.norm() > 1e-3) out.push_back(v.normalized());
  }
  // The special directions where the usual bugs live: axes and poles.
  for (const Eigen::Vector3d& a :
       {Eigen::Vector3d(1, 0, 0), Eigen::Vector3d(0, 1, 0), Eigen::Vector3d(0, 0, 1),
        Eigen::Vector3d(-1, 0, 0), Eigen::Vector3d(0, -1, 0), Eigen::Vector3d(0, 0, -1)}) {
    out.push_back(a);
  }
  return out;
}

Eigen::Vector3d from_angles(double theta, double phi) {
  return {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)};
}

// Bands 0..3 in theta and phi, our convention (no Condon-Shortley phase), as tabulated in
// e.g. the real form of Wikipedia's "Table of spherical harmonics"; index l(l+1)+m.
std::vector<double> closed_form_band3(double theta, double phi) {
  const double st = std::sin(theta), ct = std::cos(theta);
  const double sp = std::sqrt(kPi);
  return {
      0.5 / sp,
      // band 1: (y, z, x)
      std::sqrt(3.0 / (4.0 * kPi)) * st * std::sin(phi),
      std::sqrt(3.0 / (4.0 * kPi)) * ct,
      std::sqrt(3.0 / (4.0 * kPi)) * st * std::cos(phi),
      // band 2
      0.25 * std::sqrt(15.0 / kPi) * st * st * std::sin(2.0 * phi),
      0.5 * std::sqrt(15.0 / kPi) * st * ct * std::sin(phi),
      0.25 * std::sqrt(5.0 / kPi) * (3.0 * ct * ct - 1.0),
      0.5 * std::sqrt(15.0 / kPi) * st * ct * std::cos(phi),
      0.25 * std::sqrt(15.0 / kPi) * st * st * std::cos(2.0 * phi),
      // band 3
      0.25 * std::sqrt(35.0 / (2.0 * kPi)) * st * st * st * std::sin(3.0 * phi),
      0.25 * std::sqrt(105.0 / kPi) * st * st * ct * std::sin(2.0 * phi),
      0.25 * std::sqrt(21.0 / (2.0 * kPi)) * st * (5.0 * ct * ct - 1.0) * std::sin(phi),
      0.25 * std::sqrt(7.0 / kPi) * (5.0 * ct * ct * ct - 3.0 * ct),
      0.25 * std::sqrt(21.0 / (2.0 * kPi)) * st * (5.0 * ct * ct - 1.0) * std::cos(phi),
      0.25 * std::sqrt(105.0 / kPi) * st * st * ct * std::cos(2.0 * phi),
      0.25 * std::sqrt(35.0 / (2.0 * kPi)) * st * st * st * std::cos(3.0 * phi),
  };
}

TEST(ShConvention, BandOneIsYZXWithPositiveSigns) {
  const double c = std::sqrt(3.0 / (4.0 * kPi));  // 0.4886025119029199
  const std::vector<double> at_x = evaluate(2, {1, 0, 0});
  const std::vector<double> at_y = evaluate(2, {0, 1, 0});
  const std::vector<double> at_z = evaluate(2, {0, 0, 1});
  EXPECT_NEAR(at_x[0], 0.28209479177387814, kClosedFormTolerance);  // 1 / (2 sqrt(pi))
  // m = -1 is y, m = 0 is z, m = +1 is x; all positive along their own axis.
  EXPECT_NEAR(at_y[1], c, kClosedFormTolerance);
  EXPECT_NEAR(at_z[2], c, kClosedFormTolerance);
  EXPECT_NEAR(at_x[3], c, kClosedFormTolerance);
  for (int i : {2, 3}) EXPECT_NEAR(at_y[static_cast<std::size_t>(i)], 0.0, 1e-17);
  for (int i : {1, 3}) EXPECT_NEAR(at_z[static_cast<std::size_t>(i)], 0.0, 1e-17);
  for (int i : {1, 2}) EXPECT_NEAR(at_x[static_cast<std::size_t>(i)], 0.0, 1e-17);
  const std::vector<double> at_minus_x = evaluate(2, {-1, 0, 0});
  EXPECT_NEAR(at_minus_x[3], -c, kClosedFormTolerance);
}

TEST(ShConvention, SignsOfBandsTwoAndThreeAtChosenDirections) {
  const double r2 = 1.0 / std::sqrt(2.0);
  // y_2^-2 = sqrt(15/(4 pi)) x y > 0 on the diagonal x = y.
  EXPECT_NEAR(evaluate(3, {r2, r2, 0})[4], std::sqrt(15.0 / (4.0 * kPi)) * 0.5,
              kClosedFormTolerance);
  // y_2^1 = sqrt(15/(4 pi)) x z and y_2^-1 = ... y z, positive in the first octant.
  EXPECT_NEAR(evaluate(3, {r2, 0, r2})[7], std::sqrt(15.0 / (4.0 * kPi)) * 0.5,
              kClosedFormTolerance);
  EXPECT_NEAR(evaluate(3, {0, r2, r2})[5], std::sqrt(15.0 / (4.0 * kPi)) * 0.5,
              kClosedFormTolerance);
  // y_2^2 = sqrt(15/(16 pi)) (x^2 - y^2): + on x, - on y.
  EXPECT_NEAR(evaluate(3, {1, 0, 0})[8], std::sqrt(15.0 / (16.0 * kPi)), kClosedFormTolerance);
  EXPECT_NEAR(evaluate(3, {0, 1, 0})[8], -std::sqrt(15.0 / (16.0 * kPi)), kClosedFormTolerance);
  // y_2^0 = sqrt(5/(16 pi)) (3 z^2 - 1): 2 sqrt(5/(16 pi)) at the pole, -sqrt(5/(16 pi)) at
  // the equator.
  EXPECT_NEAR(evaluate(3, {0, 0, 1})[6], 2.0 * std::sqrt(5.0 / (16.0 * kPi)), kClosedFormTolerance);
  EXPECT_NEAR(evaluate(3, {1, 0, 0})[6], -std::sqrt(5.0 / (16.0 * kPi)), kClosedFormTolerance);
  // y_3^3 = sqrt(35/(32 pi)) (x^3 - 3 x y^2): +0.59 at +x.
  // y_3^-3 = sqrt(35/(32 pi)) (3 x^2 y - y^3): -0.59 at +y (sin(3 pi/2) = -1), a sign that a
  // Condon-Shortley or m-ordering mix-up flips.
  const double c33 = std::sqrt(35.0 / (32.0 * kPi));  // 0.5900435899266435
  EXPECT_NEAR(evaluate(4, {1, 0, 0})[15], c33, kClosedFormTolerance);
  EXPECT_NEAR(evaluate(4, {0, 1, 0})[9], -c33, kClosedFormTolerance);
  // y_3^0 = sqrt(7/(16 pi)) (5 z^3 - 3 z): 2 sqrt(7/(16 pi)) at +z, the negative at -z.
  EXPECT_NEAR(evaluate(4, {0, 0, 1})[12], 2.0 * std::sqrt(7.0 / (16.0 * kPi)),
              kClosedFormTolerance);
  EXPECT_NEAR(evaluate(4, {0, 0, -1})[12], -2.0 * std::sqrt(7.0 / (16.0 * kPi)),
              kClosedFormTolerance);
}

TEST(ShConvention, BandsZeroToThreeMatchClosedFormsInThetaPhi) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> angle(0.0, 1.0);
  std::vector<std::pair<double, double>> dirs = {{0.0, 0.0},         {kPi, 0.0},     {kPi / 2, 0.0},
                                                 {kPi / 2, kPi / 2}, {kPi / 3, 5.0}, {2.5, -2.0}};
  for (int k = 0; k < 200; ++k) dirs.emplace_back(kPi * angle(rng), 2.0 * kPi * angle(rng));
  for (const auto& [theta, phi] : dirs) {
    const Eigen::Vector3d s = from_angles(theta, phi);
    const std::vector<double> expected = closed_form_band3(theta, phi);
    const std::vector<double> general = evaluate(4, s);
    double fast[16];
    evaluate_fast(4, s, fast);
    for (std::size_t i = 0; i < 16; ++i) {
      EXPECT_NEAR(general[i], expected[i], kClosedFormTolerance)
          << "i=" << i << " theta=" << theta << " phi=" << phi;
      EXPECT_NEAR(fast[i], expected[i], kClosedFormTolerance)
          << "i=" << i << " theta=" << theta << " phi=" << phi;
    }
  }
}

TEST(ShConvention, PolesAndParity) {
  constexpr int kOrder = 64;
  const std::vector<double> north = evaluate(kOrder, {0, 0, 1});
  const std::vector<double> south = evaluate(kOrder, {0, 0, -1});
  for (int l = 0; l < kOrder; ++l) {
    const double expected = std::sqrt((2.0 * l + 1.0) / (4.0 * kPi));
    const double sign = l % 2 == 0 ? 1.0 : -1.0;
    EXPECT_NEAR(north[static_cast<std::size_t>(index(l, 0))], expected, 1e-13 * expected);
    EXPECT_NEAR(south[static_cast<std::size_t>(index(l, 0))], sign * expected, 1e-13 * expected);
    for (int m = -l; m <= l; ++m) {
      if (m == 0) continue;
      EXPECT_EQ(north[static_cast<std::size_t>(index(l, m))], 0.0) << l << " " << m;
      EXPECT_EQ(south[static_cast<std::size_t>(index(l, m))], 0.0) << l << " " << m;
    }
  }
  // y_l^m(x, y, -z) = (-1)^(l+m) y_l^m(x, y, z), bit for bit (sh_check relies on it).
  for (const Eigen::Vector3d& s : random_directions(50, 3)) {
    const std::vector<double> up = evaluate(kOrder, s);
    const std::vector<double> down = evaluate(kOrder, Eigen::Vector3d(s.x(), s.y(), -s.z()));
    for (int l = 0; l < kOrder; ++l) {
      for (int m = -l; m <= l; ++m) {
        const auto i = static_cast<std::size_t>(index(l, m));
        EXPECT_EQ(down[i], (l + m) % 2 == 0 ? up[i] : -up[i]);
      }
    }
  }
}

TEST(ShFast, MatchesRecurrenceForEveryOrderDouble) {
  const std::vector<Eigen::Vector3d> dirs = random_directions(2000, 5);
  for (int order = 1; order <= kFastMaxOrder; ++order) {
    double worst = 0.0;
    for (const Eigen::Vector3d& s : dirs) {
      const std::vector<double> ref = evaluate(order, s);
      // Sentinels past order^2 catch a fast path that writes more than it is asked for.
      std::vector<double> fast(static_cast<std::size_t>(num_coeffs(kFastMaxOrder)), 99.0);
      evaluate_fast(order, s, fast.data());
      for (std::size_t i = 0; i < fast.size(); ++i) {
        if (i < ref.size()) {
          worst = std::max(worst, std::abs(fast[i] - ref[i]));
        } else {
          ASSERT_EQ(fast[i], 99.0) << "order " << order << " wrote index " << i;
        }
      }
    }
    EXPECT_LE(worst, kFastDoubleTolerance) << "order " << order;
    std::printf("evaluate_fast<double> order %d: max |fast - recurrence| = %.3g\n", order, worst);
  }
}

TEST(ShFast, MatchesRecurrenceForEveryOrderFloat) {
  const std::vector<Eigen::Vector3d> dirs = random_directions(2000, 6);
  for (int order = 1; order <= kFastMaxOrder; ++order) {
    double worst = 0.0;
    for (const Eigen::Vector3d& sd : dirs) {
      const Eigen::Vector3f sf = sd.cast<float>().normalized();
      // The reference at exactly the float direction, so only evaluation error is measured.
      const std::vector<double> ref = evaluate(order, sf.cast<double>());
      std::vector<float> fast(static_cast<std::size_t>(num_coeffs(kFastMaxOrder)), 99.0f);
      evaluate_fast(order, sf, fast.data());
      for (std::size_t i = 0; i < fast.size(); ++i) {
        if (i < ref.size()) {
          worst = std::max(worst, std::abs(static_cast<double>(fast[i]) - ref[i]));
        } else {
          ASSERT_EQ(fast[i], 99.0f) << "order " << order << " wrote index " << i;
        }
      }
    }
    EXPECT_LE(worst, kFastFloatTolerance) << "order " << order;
    std::printf("evaluate_fast<float> order %d: max |fast - recurrence| = %.3g\n", order, worst);
  }
}

// Independent reference: theta and phi from atan2/acos, the textbook recurrence for
// Pbar_l^m including sin(theta)^m, and cos/sin(m phi) directly, all in long double.
std::vector<long double> reference_long_double(int order, const Eigen::Vector3d& s) {
  using ld = long double;
  const ld z = static_cast<ld>(s.z());
  const ld st = std::sqrt(static_cast<ld>(s.x()) * static_cast<ld>(s.x()) +
                          static_cast<ld>(s.y()) * static_cast<ld>(s.y()));
  const ld phi = std::atan2(static_cast<ld>(s.y()), static_cast<ld>(s.x()));
  const ld pi = 3.141592653589793238462643383279502884L;
  std::vector<ld> out(static_cast<std::size_t>(order * order));
  ld pmm = 1.0L / std::sqrt(4.0L * pi);
  for (int m = 0; m < order; ++m) {
    if (m > 0) pmm *= std::sqrt((2.0L * m + 1.0L) / (2.0L * m)) * st;
    std::vector<ld> p(static_cast<std::size_t>(order), 0.0L);
    p[static_cast<std::size_t>(m)] = pmm;
    if (m + 1 < order) p[static_cast<std::size_t>(m + 1)] = std::sqrt(2.0L * m + 3.0L) * z * pmm;
    for (int l = m + 2; l < order; ++l) {
      const ld L = l, M = m;
      const ld a = std::sqrt((4.0L * L * L - 1.0L) / (L * L - M * M));
      const ld b =
          std::sqrt(((L - 1.0L) * (L - 1.0L) - M * M) / (4.0L * (L - 1.0L) * (L - 1.0L) - 1.0L));
      p[static_cast<std::size_t>(l)] =
          a * (z * p[static_cast<std::size_t>(l - 1)] - b * p[static_cast<std::size_t>(l - 2)]);
    }
    for (int l = m; l < order; ++l) {
      const ld v = p[static_cast<std::size_t>(l)];
      if (m == 0) {
        out[static_cast<std::size_t>(index(l, 0))] = v;
      } else {
        out[static_cast<std::size_t>(index(l, m))] = std::sqrt(2.0L) * v * std::cos(m * phi);
        out[static_cast<std::size_t>(index(l, -m))] = std::sqrt(2.0L) * v * std::sin(m * phi);
      }
    }
  }
  return out;
}

TEST(ShAccuracy, MatchesLongDoubleReferenceAtTopOrder) {
  double worst = 0.0;
  for (const Eigen::Vector3d& s : random_directions(300, 8)) {
    const std::vector<double> y = evaluate(kMaxOrder, s);
    const std::vector<long double> ref = reference_long_double(kMaxOrder, s);
    for (std::size_t i = 0; i < y.size(); ++i) {
      const long double diff = std::abs(static_cast<long double>(y[i]) - ref[i]);
      worst = std::max(worst, static_cast<double>(diff));
    }
  }
  std::printf("evaluate order %d: max |double - long double| = %.3g\n", kMaxOrder, worst);
  EXPECT_LE(worst, kLongDoubleTolerance);
}

TEST(ShAccuracy, AdditionTheoremAtTopOrder) {
  for (const Eigen::Vector3d& s : random_directions(100, 9)) {
    const std::vector<double> y = evaluate(kMaxOrder, s);
    for (int l = 0; l < kMaxOrder; ++l) {
      double sum = 0.0;
      for (int m = -l; m <= l; ++m) {
        const double v = y[static_cast<std::size_t>(index(l, m))];
        sum += v * v;
      }
      const double expected = (2.0 * l + 1.0) / (4.0 * kPi);
      EXPECT_NEAR(sum, expected, kAdditionRelTolerance * expected) << "l=" << l;
    }
  }
}

TEST(ShAccuracy, LegendreMatchesEvaluateAtZeroAzimuth) {
  constexpr int kOrder = 40;
  for (double theta : {0.0, 1e-6, 0.3, 1.2, kPi / 2, 2.0, kPi - 1e-7, kPi}) {
    const double z = std::cos(theta);
    std::vector<double> p(static_cast<std::size_t>(num_legendre(kOrder)));
    legendre(kOrder, z, p.data());
    // At phi = 0, sin theta = sqrt((1 - z)(1 + z)) as legendre() computes it.
    const Eigen::Vector3d s(std::sqrt((1.0 - z) * (1.0 + z)), 0.0, z);
    const std::vector<double> y = evaluate(kOrder, s);
    for (int l = 0; l < kOrder; ++l) {
      for (int m = 0; m <= l; ++m) {
        const double pl = p[static_cast<std::size_t>(legendre_index(l, m))];
        const double expected = m == 0 ? pl : std::sqrt(2.0) * pl;
        EXPECT_NEAR(y[static_cast<std::size_t>(index(l, m))], expected, 1e-13)
            << l << " " << m << " theta " << theta;
      }
    }
  }
}

TEST(ShOrthonormality, ExactQuadratureOrdersOneTo31AndTop) {
  std::vector<int> orders;
  for (int n = 1; n <= 31; ++n) orders.push_back(n);
  orders.push_back(kMaxOrder);
  for (int n : orders) {
    const OrthonormalityResult r = orthonormality_error(n);
    EXPECT_EQ(r.order, n);
    std::printf("orthonormality order %d: max |G-I| = %.3g\n", n, r.max_abs_error);
    RecordProperty("orthonormality_order_" + std::to_string(n), std::to_string(r.max_abs_error));
    EXPECT_LE(r.max_abs_error, kOrthonormalityTolerance) << "order " << n;
  }
}

TEST(ShIndex, IndexAndBandRoundTrip) {
  EXPECT_EQ(index(0, 0), 0);
  EXPECT_EQ(index(1, -1), 1);
  EXPECT_EQ(index(1, 1), 3);
  EXPECT_EQ(index(2, -2), 4);
  EXPECT_EQ(num_coeffs(5), 25);
  EXPECT_EQ(num_legendre(3), 6);
  EXPECT_EQ(legendre_index(2, 2), 5);
  for (int l = 0; l < kMaxOrder; ++l) {
    for (int m = -l; m <= l; ++m) EXPECT_EQ(band_of(index(l, m)), l);
  }
  EXPECT_THROW(band_of(-1), std::invalid_argument);
}

TEST(ShReconstruct, IsTheDotProductWithTheBasis) {
  std::mt19937 rng(4);
  std::normal_distribution<double> normal(0.0, 1.0);
  for (int order : {1, 3, 6, 7, 20}) {
    std::vector<double> c(static_cast<std::size_t>(num_coeffs(order)));
    for (double& v : c) v = normal(rng);
    for (const Eigen::Vector3d& s : random_directions(20, 12)) {
      const std::vector<double> y = evaluate(order, s);
      double dot = 0.0;
      for (std::size_t i = 0; i < y.size(); ++i) dot += c[i] * y[i];
      EXPECT_NEAR(reconstruct(order, c.data(), s), dot, 1e-13 * order) << "order " << order;
    }
  }
}

TEST(ShErrors, BadArgumentsThrow) {
  double out[kMaxOrder * kMaxOrder];
  float outf[36];
  const Eigen::Vector3d z(0, 0, 1);
  EXPECT_THROW(evaluate(0, z, out), std::invalid_argument);
  EXPECT_THROW(evaluate(kMaxOrder + 1, z, out), std::invalid_argument);
  EXPECT_THROW(evaluate(3, Eigen::Vector3d(0, 0, 1.01), out), std::invalid_argument);
  EXPECT_THROW(evaluate(3, Eigen::Vector3d(0, 0, 0), out), std::invalid_argument);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(evaluate(3, Eigen::Vector3d(nan, 0, 1), out), std::invalid_argument);
  // Within the documented 1e-6 length tolerance: accepted.
  EXPECT_NO_THROW(evaluate(3, Eigen::Vector3d(0, 0, 1.0 + 5e-7), out));
  EXPECT_THROW(evaluate_fast(0, z, out), std::invalid_argument);
  EXPECT_THROW(evaluate_fast(kFastMaxOrder + 1, z, out), std::invalid_argument);
  EXPECT_THROW(evaluate_fast(kFastMaxOrder + 1, Eigen::Vector3f(0, 0, 1), outf),
               std::invalid_argument);
  EXPECT_THROW(evaluate_fast(2, Eigen::Vector3f(0, 0, 2), outf), std::invalid_argument);
  EXPECT_THROW(legendre(3, 1.5, out), std::invalid_argument);
  EXPECT_THROW(legendre(0, 0.5, out), std::invalid_argument);
  EXPECT_THROW(reconstruct(0, out, z), std::invalid_argument);
  EXPECT_THROW(orthonormality_error(0), std::invalid_argument);
  EXPECT_THROW(orthonormality_error(kMaxOrder + 1), std::invalid_argument);
}

}  // namespace
}  // namespace prt::sh
