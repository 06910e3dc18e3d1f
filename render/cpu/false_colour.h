// Per-vertex false colours for the viewer's diagnostic modes (linear RGB, meant to be shown
// at exposure 0: after render/cpu/tonemap.h's sRGB encoding they are the sRGB palette colours).
#pragma once

#include <vector>

#include "host/io/cpca_file.h"
#include "host/io/plot.h"
#include "render/cpu/tonemap.h"

namespace prt::render {

// Cluster ids in false colour: cluster k gets a fixed, well-spread hue (golden-ratio steps in
// hue, alternating lightness), so neighbouring ids differ visibly. V x 3 floats.
std::vector<float> cluster_colours(const CpcaFile& file);
// The colour of cluster k alone (sRGB-encoded palette colour in [0, 1]^3, before linearising).
void cluster_colour_srgb(std::size_t k, float out[3]);

// The per-vertex compression error as a heat map. The value shown is the relative RMS error
// of the vertex's transfer, e_p = sqrt(vertex_error_p / m), m = data_squared_norm / V (the mean
// squared norm of a vertex's transfer); its log10 is mapped linearly from [lo, hi] onto a
// perceptually ordered palette (black, purple, red, orange, yellow, white: the "inferno" shape),
// values outside clamped. lo, hi: decades, hi = ceil(log10(max e_p)), lo = hi - kHeatMapDecades.
// A file whose errors are all zero (or data norm zero) maps every vertex to the lowest colour.
inline constexpr int kHeatMapDecades = 3;
struct HeatMap {
  std::vector<float> rgb;  // V x 3 linear floats
  double lo = 0, hi = 0;   // log10 range of the palette
  double max_error = 0;    // max e_p
};
HeatMap error_colours(const CpcaFile& file);
// The palette at t in [0, 1] (clamped), sRGB-encoded in [0, 1]^3.
void heat_colour_srgb(double t, float out[3]);
// Paints the heat map's colour bar (the palette from heat.lo to heat.hi, decade ticks, titled
// "relative error") over the right edge of an error-mode image (host/io/plot.h draw_colour_bar).
// Returns the bar's and its panel's pixels.
plot::ColourBarInfo add_colour_bar(Rgb8Image& image, const HeatMap& heat);

}  // namespace prt::render
