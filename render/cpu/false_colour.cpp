// False colours for the viewer's diagnostic modes: cluster ids and the compression-error heat
// map. Contracts: render/cpu/false_colour.h.
#include "render/cpu/false_colour.h"

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "host/core/error.h"
#include "render/cpu/tonemap.h"

namespace prt::render {
namespace {

// Hue steps of the golden ratio conjugate (sqrt(5) - 1) / 2: consecutive ids are 222.5 degrees
// (equivalently 137.5) apart, and any run of ids stays well spread around the circle.
constexpr double kGoldenStep = 0.6180339887498949;
// Saturation, and the HSV values of even and odd ids: two lightness levels far enough apart to
// tell neighbours apart even where hues come close (every 34th or so id).
constexpr double kClusterSaturation = 0.7;
constexpr double kClusterValue[2] = {0.95, 0.65};

// HSV (all in [0, 1]) to RGB in [0, 1].
void hsv_to_rgb(double h, double s, double v, float out[3]) {
  const double sector = 6.0 * (h - std::floor(h));
  const int i = std::min(5, static_cast<int>(sector));
  const double f = sector - i, p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
  double r = v, g = t, b = p;
  switch (i) {
    case 0: r = v, g = t, b = p; break;
    case 1: r = q, g = v, b = p; break;
    case 2: r = p, g = v, b = t; break;
    case 3: r = p, g = q, b = v; break;
    case 4: r = t, g = p, b = v; break;
    default: r = v, g = p, b = q; break;
  }
  out[0] = static_cast<float>(r);
  out[1] = static_cast<float>(g);
  out[2] = static_cast<float>(b);
}

// The heat palette's stops, sRGB-encoded, evenly spaced in t: black, purple, red, orange,
// yellow, white, close to matplotlib's "inferno" (van der Walt and Smith 2015) at the same
// positions but ending in white. The Rec. 709 luma of the encoded stops rises strictly
// (0, 0.146, 0.317, 0.568, 0.854, 1), and so, per segment, does the linear luminance
// (tests/render/cpu/false_colour_test.cpp checks both on a fine grid).
constexpr int kHeatStops = 6;
constexpr float kHeatPalette[kHeatStops][3] = {{0.00f, 0.00f, 0.00f}, {0.34f, 0.06f, 0.43f},
                                               {0.80f, 0.18f, 0.25f}, {0.97f, 0.50f, 0.05f},
                                               {0.99f, 0.87f, 0.30f}, {1.00f, 1.00f, 1.00f}};

void linearise(const float srgb[3], float* out) {
  for (int c = 0; c < 3; ++c) out[c] = srgb_decode(srgb[c]);
}

}  // namespace

void cluster_colour_srgb(std::size_t k, float out[3]) {
  // k * step mod 1 in double: exact enough for any id a file can hold (< 2^32).
  const double h = static_cast<double>(k) * kGoldenStep;
  hsv_to_rgb(h - std::floor(h), kClusterSaturation, kClusterValue[k % 2], out);
}

std::vector<float> cluster_colours(const CpcaFile& file) {
  const std::size_t v_count = file.header.vertices;
  PRT_CHECK(file.model.assignment.size() == v_count);
  std::vector<float> rgb(3 * v_count);
  std::vector<float> palette(3 * file.model.clusters);
  for (std::size_t k = 0; k < file.model.clusters; ++k) {
    float srgb[3];
    cluster_colour_srgb(k, srgb);
    linearise(srgb, &palette[3 * k]);
  }
  for (std::size_t p = 0; p < v_count; ++p) {
    const std::size_t k = file.model.assignment[p];
    PRT_CHECK(k < file.model.clusters);
    std::copy_n(&palette[3 * k], 3, &rgb[3 * p]);
  }
  return rgb;
}

void heat_colour_srgb(double t, float out[3]) {
  const double u = std::isnan(t) ? 0.0 : std::clamp(t, 0.0, 1.0) * (kHeatStops - 1);
  const int i = std::min(kHeatStops - 2, static_cast<int>(u));
  const double f = u - i;
  for (int c = 0; c < 3; ++c)
    out[c] = static_cast<float>((1 - f) * kHeatPalette[i][c] + f * kHeatPalette[i + 1][c]);
}

HeatMap error_colours(const CpcaFile& file) {
  const std::size_t v_count = file.header.vertices;
  PRT_CHECK(file.vertex_error.size() == v_count);
  HeatMap out;
  out.rgb.resize(3 * v_count);
  const double mean_norm =
      v_count > 0 ? file.header.data_squared_norm / static_cast<double>(v_count) : 0.0;
  std::vector<double> e(v_count, 0.0);
  if (mean_norm > 0)
    for (std::size_t p = 0; p < v_count; ++p) {
      e[p] = std::sqrt(std::max(0.0, double{file.vertex_error[p]}) / mean_norm);
      out.max_error = std::max(out.max_error, e[p]);
    }
  // All zero: hi = 0 (the range of an error of 1, i.e. [1e-3, 1]), every vertex at t = 0.
  out.hi = out.max_error > 0 ? std::ceil(std::log10(out.max_error)) : 0.0;
  out.lo = out.hi - kHeatMapDecades;
  float low[3];
  heat_colour_srgb(0.0, low);
  for (std::size_t p = 0; p < v_count; ++p) {
    float srgb[3] = {low[0], low[1], low[2]};
    if (e[p] > 0) heat_colour_srgb((std::log10(e[p]) - out.lo) / (out.hi - out.lo), srgb);
    linearise(srgb, &out.rgb[3 * p]);
  }
  return out;
}

plot::ColourBarInfo add_colour_bar(Rgb8Image& image, const HeatMap& heat) {
  plot::Image im{image.width, image.height, std::move(image.rgb)};
  plot::ColourBar bar;
  bar.lo = heat.lo;
  bar.hi = heat.hi > heat.lo ? heat.hi : heat.lo + kHeatMapDecades;
  bar.palette = heat_colour_srgb;
  bar.title = "relative error";
  plot::ColourBarInfo info;
  try {
    info = plot::draw_colour_bar(im, bar);
  } catch (...) {
    image.rgb = std::move(im.rgb);  // unchanged on error
    throw;
  }
  image.rgb = std::move(im.rgb);
  return info;
}

}  // namespace prt::render
