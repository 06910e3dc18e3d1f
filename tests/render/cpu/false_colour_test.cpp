// Tests for render/cpu/false_colour.h: cluster colours (deterministic, in range, neighbouring ids
// clearly distinct, per-vertex lookup and linearisation), the heat palette (end points, range,
// monotone luminance), and the error heat map (decade range, mapping of e_p, clamping, all-zero
// and zero-norm files). Files are built in memory.
#include "render/cpu/false_colour.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <vector>

#include "host/core/error.h"
#include "host/cpca/cpca.h"
#include "host/io/cpca_file.h"
#include "render/cpu/tonemap.h"
#include "tests/test_bake.h"

namespace {

using prt::CpcaFile;

// Colour arithmetic on floats in [0, 1]: a few ulps.
constexpr float kFloatTolerance = 1e-6f;
// Neighbouring cluster ids must differ by at least this much (max channel difference, sRGB):
// a difference of 0.15 (38 of 255 levels) is plainly visible side by side. The palette's value
// steps alone give 0.3 (0.95 vs 0.65).
constexpr float kMinNeighbourDifference = 0.15f;

float max_difference(const float a[3], const float b[3]) {
  float d = 0;
  for (int c = 0; c < 3; ++c) d = std::max(d, std::abs(a[c] - b[c]));
  return d;
}

double luma(const float rgb[3]) { return 0.2126 * rgb[0] + 0.7152 * rgb[1] + 0.0722 * rgb[2]; }

// A file with just what the false colours read: V vertices, K clusters, assignments, errors.
CpcaFile file_with(std::vector<std::uint32_t> assignment, std::size_t clusters,
                   std::vector<float> vertex_error, double data_squared_norm) {
  CpcaFile f;
  f.header.vertices = static_cast<std::uint32_t>(assignment.size());
  f.header.clusters = static_cast<std::uint32_t>(clusters);
  f.header.data_squared_norm = data_squared_norm;
  f.model.points = assignment.size();
  f.model.clusters = clusters;
  f.model.assignment = std::move(assignment);
  f.vertex_error = std::move(vertex_error);
  return f;
}

// ---- Cluster colours ---------------------------------------------------------------------------

TEST(ClusterColours, NeighbouringIdsDifferAndColoursAreInRange) {
  for (std::size_t k = 0; k < 4096; ++k) {
    float a[3], b[3];
    prt::render::cluster_colour_srgb(k, a);
    prt::render::cluster_colour_srgb(k + 1, b);
    EXPECT_GT(max_difference(a, b), kMinNeighbourDifference) << "ids " << k << ", " << k + 1;
    for (int c = 0; c < 3; ++c) {
      EXPECT_GE(a[c], 0.0f);
      EXPECT_LE(a[c], 1.0f);
    }
  }
}

TEST(ClusterColours, HuesAreWellSpread) {
  // Among the first 8 ids no two colours coincide (pairwise difference above the threshold).
  float c[8][3];
  for (std::size_t k = 0; k < 8; ++k) prt::render::cluster_colour_srgb(k, c[k]);
  for (int i = 0; i < 8; ++i)
    for (int j = i + 1; j < 8; ++j)
      EXPECT_GT(max_difference(c[i], c[j]), 0.1f) << "ids " << i << ", " << j;
}

TEST(ClusterColours, DeterministicAndPerVertexLinear) {
  const CpcaFile f = file_with({2, 0, 1, 2, 2, 0}, 3, std::vector<float>(6, 0.0f), 1.0);
  const std::vector<float> a = prt::render::cluster_colours(f);
  const std::vector<float> b = prt::render::cluster_colours(f);
  EXPECT_EQ(a, b);
  ASSERT_EQ(a.size(), 18u);
  for (std::size_t p = 0; p < 6; ++p) {
    float srgb[3];
    prt::render::cluster_colour_srgb(f.model.assignment[p], srgb);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(a[3 * p + static_cast<std::size_t>(c)], prt::render::srgb_decode(srgb[c]),
                  kFloatTolerance);
      // Shown at exposure 0, the sRGB encoding gives the palette colour back.
      EXPECT_NEAR(prt::render::srgb_encode(a[3 * p + static_cast<std::size_t>(c)]), srgb[c], 1e-5f);
    }
  }
  // Same id, same colour; different ids, different colours.
  EXPECT_EQ(std::vector<float>(a.begin(), a.begin() + 3),
            std::vector<float>(a.begin() + 9, a.begin() + 12));
  EXPECT_NE(std::vector<float>(a.begin(), a.begin() + 3),
            std::vector<float>(a.begin() + 3, a.begin() + 6));
  // A fixed value: id 0 has hue 0 (red) at the bright level.
  float zero[3];
  prt::render::cluster_colour_srgb(0, zero);
  EXPECT_GT(zero[0], zero[1]);
  EXPECT_NEAR(zero[1], zero[2], kFloatTolerance);
}

TEST(ClusterColours, EmptyFile) {
  EXPECT_TRUE(prt::render::cluster_colours(file_with({}, 0, {}, 0.0)).empty());
}

// ---- Heat palette ------------------------------------------------------------------------------

TEST(HeatPalette, EndPointsRangeAndMonotoneLuminance) {
  float lo[3], hi[3];
  prt::render::heat_colour_srgb(0.0, lo);
  prt::render::heat_colour_srgb(1.0, hi);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(lo[c], 0.0f);  // black
    EXPECT_EQ(hi[c], 1.0f);  // white
  }
  double prev_luma = -1, prev_linear = -1;
  for (int i = 0; i <= 2000; ++i) {
    float c[3];
    prt::render::heat_colour_srgb(i / 2000.0, c);
    for (int k = 0; k < 3; ++k) {
      EXPECT_GE(c[k], 0.0f);
      EXPECT_LE(c[k], 1.0f);
    }
    const float lin[3] = {prt::render::srgb_decode(c[0]), prt::render::srgb_decode(c[1]),
                          prt::render::srgb_decode(c[2])};
    EXPECT_GT(luma(c), prev_luma) << "t " << i / 2000.0;
    EXPECT_GT(luma(lin), prev_linear) << "t " << i / 2000.0;
    prev_luma = luma(c);
    prev_linear = luma(lin);
  }
  // Purple (blue over green) in the lower part, orange (red over green over blue) higher up.
  float purple[3], orange[3];
  prt::render::heat_colour_srgb(0.2, purple);
  prt::render::heat_colour_srgb(0.6, orange);
  EXPECT_GT(purple[2], purple[1]);
  EXPECT_GT(orange[0], orange[1]);
  EXPECT_GT(orange[1], orange[2]);
}

TEST(HeatPalette, Clamps) {
  float a[3], b[3];
  prt::render::heat_colour_srgb(-5.0, a);
  prt::render::heat_colour_srgb(0.0, b);
  EXPECT_EQ(std::vector<float>(a, a + 3), std::vector<float>(b, b + 3));
  prt::render::heat_colour_srgb(7.0, a);
  prt::render::heat_colour_srgb(1.0, b);
  EXPECT_EQ(std::vector<float>(a, a + 3), std::vector<float>(b, b + 3));
  prt::render::heat_colour_srgb(std::nan(""), a);
  EXPECT_EQ(a[0], 0.0f);
}

// ---- Error heat map ----------------------------------------------------------------------------

// The colour error_colours must give for relative error e over range [lo, hi], linearised.
std::vector<float> expected_colour(double e, double lo, double hi) {
  float srgb[3];
  prt::render::heat_colour_srgb(e > 0 ? (std::log10(e) - lo) / (hi - lo) : 0.0, srgb);
  return {prt::render::srgb_decode(srgb[0]), prt::render::srgb_decode(srgb[1]),
          prt::render::srgb_decode(srgb[2])};
}

TEST(ErrorColours, RelativeErrorsOnThreeDecades) {
  // V = 4, data norm 400: m = 100, e_p = sqrt(err / 100). Errors: 4 -> 0.2 (max), 0.04 -> 0.02,
  // 1e-6 -> 1e-4 (below the range: clamped to the lowest colour), 0 -> lowest colour.
  const CpcaFile f = file_with({0, 0, 0, 0}, 1, {4.0f, 0.04f, 1e-6f, 0.0f}, 400.0);
  const prt::render::HeatMap h = prt::render::error_colours(f);
  EXPECT_NEAR(h.max_error, 0.2, 1e-7);
  EXPECT_EQ(h.hi, 0.0);   // ceil(log10 0.2)
  EXPECT_EQ(h.lo, -3.0);  // hi - kHeatMapDecades
  ASSERT_EQ(h.rgb.size(), 12u);
  const double e[4] = {0.2, 0.02, 1e-4, 0.0};
  for (std::size_t p = 0; p < 4; ++p) {
    const std::vector<float> want = expected_colour(e[p], -3.0, 0.0);
    for (std::size_t c = 0; c < 3; ++c)
      EXPECT_NEAR(h.rgb[3 * p + c], want[c], 1e-6f) << "vertex " << p;
  }
  // Larger error, brighter colour; the two below the range are black.
  const auto lum = [&](std::size_t p) { return luma(&h.rgb[3 * p]); };
  EXPECT_GT(lum(0), lum(1));
  EXPECT_GT(lum(1), lum(2));
  EXPECT_EQ(lum(2), 0.0);
  EXPECT_EQ(lum(3), 0.0);
}

TEST(ErrorColours, PowerOfTenMaximumIsTheTopColour) {
  // e = 0.1 exactly at the top: hi = -1, the vertex gets white; 1e-4 is the bottom (black).
  const CpcaFile f = file_with({0, 0}, 1, {0.02f, 2e-8f}, 2.0 * 2.0);  // m = 2
  const prt::render::HeatMap h = prt::render::error_colours(f);
  EXPECT_NEAR(h.max_error, 0.1, 1e-7);
  EXPECT_EQ(h.hi, -1.0);
  EXPECT_EQ(h.lo, -4.0);
  for (std::size_t c = 0; c < 3; ++c) {
    EXPECT_NEAR(h.rgb[c], 1.0f, 1e-5f);
    EXPECT_NEAR(h.rgb[3 + c], 0.0f, 1e-5f);
  }
}

TEST(ErrorColours, AllZeroErrorsAndZeroNormGiveTheLowestColour) {
  for (const CpcaFile& f :
       {file_with({0, 1, 0}, 2, {0, 0, 0}, 5.0), file_with({0, 1, 0}, 2, {1, 2, 3}, 0.0)}) {
    const prt::render::HeatMap h = prt::render::error_colours(f);
    EXPECT_EQ(h.max_error, 0.0);
    EXPECT_EQ(h.hi, 0.0);
    EXPECT_EQ(h.lo, -static_cast<double>(prt::render::kHeatMapDecades));
    EXPECT_EQ(h.rgb, std::vector<float>(9, 0.0f));
  }
  const prt::render::HeatMap empty = prt::render::error_colours(file_with({}, 0, {}, 0.0));
  EXPECT_TRUE(empty.rgb.empty());
  EXPECT_EQ(empty.max_error, 0.0);
}

TEST(ErrorColours, CompressedFileMatchesItsStoredErrors) {
  // A real file: random diffuse bake compressed to 2 clusters, 1 PCA vector.
  const prt::BakeFile bake = prt::test::random_bake({.kind = prt::TransferKind::Diffuse,
                                                     .light_order = 3,
                                                     .vertices = 20,
                                                     .triangles = 4,
                                                     .range = 1.0f,
                                                     .random_triangles = false,
                                                     .bounces = 0},
                                                    3);
  prt::cpca::Options o;
  o.clusters = 2;
  o.pca = 1;
  o.threads = 1;
  prt::cpca::Stats stats;
  const prt::cpca::Model m = prt::cpca::compress(bake.transfer.data(), 20, 9, o, &stats);
  const CpcaFile f = prt::make_cpca_file(bake, m, stats, o, false);
  const prt::render::HeatMap h = prt::render::error_colours(f);
  const double mean = f.header.data_squared_norm / 20.0;
  double worst = 0;
  for (const float err : f.vertex_error) worst = std::max(worst, std::sqrt(err / mean));
  EXPECT_NEAR(h.max_error, worst, 1e-12);
  EXPECT_GT(h.max_error, 0.0);
  EXPECT_EQ(h.hi, std::ceil(std::log10(worst)));
  ASSERT_EQ(h.rgb.size(), 60u);
  const std::vector<float> ids = prt::render::cluster_colours(f);
  ASSERT_EQ(ids.size(), 60u);
}

}  // namespace

namespace {

// The error-mode images' colour bar: the palette's ends at the bar's top and bottom rows, its
// decade labels drawn beside it, the rest of the image untouched.
TEST(ColourBar, ShowsThePaletteAndLabelsTheDecades) {
  prt::render::Rgb8Image image;
  image.width = 640;
  image.height = 360;
  image.rgb.assign(static_cast<std::size_t>(image.width) * image.height * 3, 0);  // black
  prt::render::HeatMap heat;
  heat.lo = -4;
  heat.hi = -1;
  const std::vector<std::uint8_t> before = image.rgb;
  const prt::plot::ColourBarInfo info = prt::render::add_colour_bar(image, heat);
  ASSERT_EQ(image.rgb.size(), before.size());
  const auto at = [&](int x, int y) {
    const std::size_t i = (static_cast<std::size_t>(y) * image.width + x) * 3;
    return std::array<int, 3>{image.rgb[i], image.rgb[i + 1], image.rgb[i + 2]};
  };
  const auto expected = [](double t) {
    float c[3];
    prt::render::heat_colour_srgb(t, c);
    return std::array<int, 3>{static_cast<int>(std::lround(c[0] * 255)),
                              static_cast<int>(std::lround(c[1] * 255)),
                              static_cast<int>(std::lround(c[2] * 255))};
  };
  const prt::plot::PixelBox& b = info.bar;
  ASSERT_LT(b.x0, b.x1);
  ASSERT_LT(b.y0 + 10, b.y1);
  const int mid = (b.x0 + b.x1) / 2;
  EXPECT_EQ(at(mid, b.y0), expected(1.0));      // top: the hottest colour
  EXPECT_EQ(at(mid, b.y1 - 1), expected(0.0));  // bottom: the coolest
  // On the right edge of the image, inside its panel.
  const prt::plot::PixelBox& p = info.panel;
  EXPECT_GT(p.x0, image.width / 2);
  EXPECT_LE(p.x1, image.width);
  EXPECT_LE(p.x0, b.x0);
  EXPECT_GE(p.x1, b.x1);
  // Labels: dark text pixels right of the bar, within the panel.
  int text = 0;
  for (int y = p.y0 + 1; y < p.y1 - 1; ++y)
    for (int x = b.x1 + 2; x < p.x1 - 1; ++x) {
      const auto c = at(x, y);
      text += c[0] < 90 && c[1] < 90 && c[2] < 90;
    }
  EXPECT_GT(text, 40);
  // Outside the panel the image is unchanged.
  for (int y = 0; y < image.height; y += 7)
    for (int x = 0; x < p.x0; x += 7) {
      const std::size_t i = (static_cast<std::size_t>(y) * image.width + x) * 3;
      ASSERT_EQ(image.rgb[i], before[i]) << x << "," << y;
    }
}

TEST(ColourBar, RejectsATinyImage) {
  prt::render::Rgb8Image image;
  image.width = image.height = 32;
  image.rgb.assign(32 * 32 * 3, 7);
  const std::vector<std::uint8_t> before = image.rgb;
  EXPECT_THROW(prt::render::add_colour_bar(image, prt::render::HeatMap{}), prt::InputError);
  EXPECT_EQ(image.rgb, before);
}

}  // namespace
