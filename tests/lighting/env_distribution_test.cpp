// Environment importance sampling (host/lighting/env_distribution.h): the density integrates to 1, the
// samples' reported density is pdf() at the sampled direction, the samples' histogram matches
// the texel probabilities (and is uniform in solid angle within a texel), and a map with one
// bright texel samples that texel with the density the file comment gives.
#include "host/lighting/env_distribution.h"

#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>
#include <stdexcept>

#include "host/core/sh_projection.h"

namespace {

using namespace prt;

// Named tolerances.
// Sums of O(W H) doubles of size ~1: a few hundred ulps.
constexpr double kRoundingTol = 1e-12;
// A midpoint grid of G x G points in (cos theta, phi), not aligned with the texel cells,
// integrates a piecewise-constant density with an error from the cells the grid's cells
// straddle: about (W + H) / G relative times the largest relative jump; G = 2048 and maps of
// 32 x 16 with jumps <= 10x give ~0.02; 0.03 keeps a margin.
constexpr int kGrid = 2048;
constexpr double kGridTol = 0.03;
// Chi-square of a histogram with B bins: mean B - 1, standard deviation sqrt(2 (B - 1)); the
// bound is the mean plus 6 standard deviations (a false failure has probability ~1e-7).
double chi2_bound(int bins) { return (bins - 1) + 6.0 * std::sqrt(2.0 * (bins - 1)); }

Image make_map(int W, int H, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.1, 1.0);
  Image m;
  m.width = W;
  m.height = H;
  m.rgb.resize(3 * static_cast<std::size_t>(W) * H);
  for (float& f : m.rgb) f = static_cast<float>(u(rng));
  return m;
}

Image black_map(int W, int H) {
  Image m;
  m.width = W;
  m.height = H;
  m.rgb.assign(3 * static_cast<std::size_t>(W) * H, 0.0f);
  return m;
}

// The texel (x, y) covering direction s.
std::pair<int, int> texel_of(const Eigen::Vector3d& s, int W, int H) {
  const Eigen::Vector2d uv = sh::equirect_uv(s);
  return {std::min(W - 1, static_cast<int>(uv.x() * W)),
          std::min(H - 1, static_cast<int>(uv.y() * H))};
}

TEST(EnvDistribution, DensityIntegratesToOne) {
  for (EquirectFilter filter : {EquirectFilter::kNearest, EquirectFilter::kBilinear}) {
    Image map = make_map(32, 16, 3);
    map.pixel(5, 3)[1] = 10.0f;  // a brighter texel: a 10x jump
    const EnvDistribution d(map, filter);
    // Exactly, cell by cell: pdf() at each cell's centre times its solid angle.
    double cells = 0, probs = 0;
    for (int y = 0; y < 16; ++y)
      for (int x = 0; x < 32; ++x) {
        const Eigen::Vector3d c = sh::equirect_direction((x + 0.5) / 32, (y + 0.5) / 16);
        cells += d.pdf(c) * d.texel_solid_angle(y);
        probs += d.texel_probability(x, y);
        EXPECT_GT(d.texel_probability(x, y), 0.0);
      }
    EXPECT_NEAR(cells, 1.0, kRoundingTol);
    EXPECT_NEAR(probs, 1.0, kRoundingTol);
    // By a grid that knows nothing of the cells: uniform in cos theta and phi, each point
    // weighted by 4 pi / G^2.
    double grid = 0;
    for (int i = 0; i < kGrid; ++i) {
      const double z = 1.0 - 2.0 * (i + 0.5) / kGrid, r = std::sqrt(1.0 - z * z);
      for (int j = 0; j < kGrid; ++j) {
        const double phi = 2.0 * std::numbers::pi * (j + 0.5) / kGrid;
        grid += d.pdf({r * std::cos(phi), r * std::sin(phi), z});
      }
    }
    EXPECT_NEAR(grid * 4.0 * std::numbers::pi / (double(kGrid) * kGrid), 1.0, kGridTol);
  }
}

TEST(EnvDistribution, SampledDensityIsPdfOfTheSampledDirection) {
  const Image map = make_map(32, 16, 5);
  const EnvDistribution d(map, EquirectFilter::kBilinear);
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  constexpr int kCount = 20000;
  int mismatches = 0;
  for (int i = 0; i < kCount; ++i) {
    const EnvSample s = d.sample(u(rng), u(rng));
    ASSERT_NEAR(s.direction.norm(), 1.0, kRoundingTol);
    ASSERT_GT(s.pdf, 0.0);
    // Equal except where a direction within rounding of a cell border reads the neighbour.
    if (std::abs(d.pdf(s.direction) - s.pdf) > kRoundingTol * s.pdf) ++mismatches;
  }
  EXPECT_LE(mismatches, kCount / 1000);
  // The extremes of the unit square stay on the sphere.
  for (double a : {0.0, 1.0, -0.5, 2.0})
    for (double b : {0.0, 1.0}) EXPECT_NEAR(d.sample(a, b).direction.norm(), 1.0, kRoundingTol);
}

TEST(EnvDistribution, HistogramOfSamplesMatchesTheDensity) {
  // 8 x 4 texels, each split into 2 x 2 sub-cells of equal solid angle (halves in phi and in
  // cos theta): within a texel the samples are uniform in solid angle, so each sub-cell
  // expects a quarter of the texel's probability.
  Image map = make_map(8, 4, 11);
  map.pixel(2, 0)[0] = 6.0f;  // a bright texel at the pole row
  for (EquirectFilter filter : {EquirectFilter::kNearest, EquirectFilter::kBilinear}) {
    const EnvDistribution d(map, filter);
    constexpr int W = 8, H = 4, kSamples = 400000;
    std::vector<double> count(W * H * 4, 0.0);
    std::mt19937_64 rng(13);
    std::uniform_real_distribution<double> u(0.0, 1.0);
    std::vector<double> cos_edge(H + 1);
    for (int y = 0; y <= H; ++y) cos_edge[y] = std::cos(std::numbers::pi * y / H);
    for (int i = 0; i < kSamples; ++i) {
      const Eigen::Vector3d s = d.sample(u(rng), u(rng)).direction;
      const auto [x, y] = texel_of(s, W, H);
      const double fu = sh::equirect_uv(s).x() * W - x;
      const double mid = 0.5 * (cos_edge[y] + cos_edge[y + 1]);
      const int sub = (fu >= 0.5 ? 1 : 0) + (s.z() < mid ? 2 : 0);
      count[(y * W + x) * 4 + sub] += 1.0;
    }
    double chi2 = 0;
    for (int y = 0; y < H; ++y)
      for (int x = 0; x < W; ++x)
        for (int sub = 0; sub < 4; ++sub) {
          const double expect = kSamples * d.texel_probability(x, y) / 4.0;
          const double c = count[(y * W + x) * 4 + sub];
          chi2 += (c - expect) * (c - expect) / expect;
        }
    EXPECT_LT(chi2, chi2_bound(W * H * 4))
        << (filter == EquirectFilter::kNearest ? "nearest" : "bilinear");
  }
}

TEST(EnvDistribution, OneBrightTexelIsSampledWithItsDensity) {
  constexpr int W = 64, H = 32, kX = 40, kY = 10;
  Image map = black_map(W, H);
  for (int c = 0; c < 3; ++c) map.pixel(kX, kY)[c] = 1e4f;
  // Nearest: every sample lies in the texel, density 1 / Omega.
  const EnvDistribution nearest(map, EquirectFilter::kNearest);
  const double omega = nearest.texel_solid_angle(kY);
  EXPECT_NEAR(omega,
              2.0 * std::numbers::pi / W *
                  (std::cos(std::numbers::pi * kY / H) - std::cos(std::numbers::pi * (kY + 1) / H)),
              kRoundingTol);
  std::mt19937_64 rng(17);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  for (int i = 0; i < 2000; ++i) {
    const EnvSample s = nearest.sample(u(rng), u(rng));
    const auto [x, y] = texel_of(s.direction, W, H);
    EXPECT_EQ(x, kX);
    EXPECT_EQ(y, kY);
    EXPECT_NEAR(s.pdf * omega, 1.0, kRoundingTol);
  }
  const Eigen::Vector3d centre = sh::equirect_direction((kX + 0.5) / W, (kY + 0.5) / H);
  EXPECT_NEAR(nearest.pdf(centre) * omega, 1.0, kRoundingTol);
  EXPECT_EQ(nearest.pdf(sh::equirect_direction((kX + 1.5) / W, (kY + 0.5) / H)), 0.0);

  // Bilinear: the texel and its 8 neighbours, with the kernel (1/8, 3/4, 1/8) in each axis
  // times each row's solid angle; the texel itself gets (3/4)^2 Omega / sum_j k_j Omega_j.
  const EnvDistribution bilinear(map, EquirectFilter::kBilinear);
  const double k[3] = {0.125, 0.75, 0.125};
  double rows = 0;
  for (int j = -1; j <= 1; ++j) rows += k[j + 1] * bilinear.texel_solid_angle(kY + j);
  for (int j = -1; j <= 1; ++j)
    for (int i = -1; i <= 1; ++i)
      EXPECT_NEAR(bilinear.texel_probability(kX + i, kY + j),
                  k[i + 1] * k[j + 1] * bilinear.texel_solid_angle(kY + j) / rows, kRoundingTol);
  EXPECT_EQ(bilinear.texel_probability(kX + 2, kY), 0.0);
  EXPECT_NEAR(bilinear.pdf(centre), 0.5625 * omega / rows / omega, kRoundingTol);
  int inside = 0;
  constexpr int kSamples = 20000;
  for (int i = 0; i < kSamples; ++i) {
    const auto [x, y] = texel_of(bilinear.sample(u(rng), u(rng)).direction, W, H);
    inside += x == kX && y == kY;
    EXPECT_LE(std::abs(x - kX), 1);
    EXPECT_LE(std::abs(y - kY), 1);
  }
  // Binomial: p ~ 0.56, sigma of the fraction 0.0035 at 20000 samples; 6 sigma.
  const double p = bilinear.texel_probability(kX, kY);
  EXPECT_NEAR(double(inside) / kSamples, p, 6.0 * std::sqrt(p * (1 - p) / kSamples));
}

TEST(EnvDistribution, BilinearWeightsWrapInPhiAndClampAtThePoles) {
  // A bright texel in column 0 of the top row: its bilinear reach wraps to column W - 1 and
  // (clamped at the top) adds to its own row's weight instead of a row above.
  constexpr int W = 16, H = 8;
  Image map = black_map(W, H);
  map.pixel(0, 0)[0] = map.pixel(0, 0)[1] = map.pixel(0, 0)[2] = 1.0f;
  const EnvDistribution d(map, EquirectFilter::kBilinear);
  EXPECT_GT(d.texel_probability(W - 1, 0), 0.0);
  EXPECT_GT(d.texel_probability(1, 0), 0.0);
  EXPECT_EQ(d.texel_probability(2, 0), 0.0);
  EXPECT_EQ(d.texel_probability(W - 2, 0), 0.0);
  // Row 0's mean is (3/4 + 1/8) of the texel, row 1's 1/8: probabilities in that ratio times
  // the rows' solid angles.
  const double ratio = d.texel_probability(0, 0) / d.texel_probability(0, 1);
  EXPECT_NEAR(ratio, 0.875 * d.texel_solid_angle(0) / (0.125 * d.texel_solid_angle(1)),
              1e-9 * ratio);
}

TEST(EnvDistribution, BlackMapIsEmptyAndBadInputThrows) {
  const EnvDistribution d(black_map(8, 4), EquirectFilter::kBilinear);
  EXPECT_TRUE(d.empty());
  EXPECT_EQ(d.pdf({0, 0, 1}), 0.0);
  EXPECT_THROW(d.sample(0.5, 0.5), std::logic_error);
  // Negative pixels weigh nothing.
  Image negative = black_map(8, 4);
  negative.pixel(1, 1)[0] = -3.0f;
  EXPECT_TRUE(EnvDistribution(negative, EquirectFilter::kNearest).empty());

  EXPECT_THROW(EnvDistribution(Image{}, EquirectFilter::kNearest), std::invalid_argument);
  Image short_rgb = black_map(8, 4);
  short_rgb.rgb.pop_back();
  EXPECT_THROW(EnvDistribution(short_rgb, EquirectFilter::kNearest), std::invalid_argument);
  Image nan = black_map(8, 4);
  nan.pixel(3, 2)[1] = std::nanf("");
  EXPECT_THROW(EnvDistribution(nan, EquirectFilter::kNearest), std::invalid_argument);
  const EnvDistribution ok(make_map(8, 4, 1), EquirectFilter::kNearest);
  EXPECT_THROW(ok.pdf({0, 0, 0}), std::invalid_argument);
}

}  // namespace
