// Line and scatter charts drawn with cairo and written as PNG (stb_image_write): the benchmarks'
// pictures (error against storage for CPCA, time against error with a Pareto front for the
// sweeps).
//
// A chart has a title, axis labels, linear or base-10 logarithmic axes fitted to the data
// (log axes: the decades the data touch, one tick per decade, labelled 1e-3 style; linear: the
// data range plus a small margin, ticks at 1, 2 or 5 x 10^k steps, thinned so that no two
// labels collide), a grid, and a legend box to the right of the plot area (never over a point)
// listing every series with its colour and marker. Lines and markers are anti-aliased; text is
// set in DejaVu Sans (fonts-dejavu-core), its size scaled by Chart::text_scale. Colours come from a fixed palette in series order unless a series sets one.
// Non-finite points, and non-positive values on a log axis, are skipped (and counted in
// RenderInfo::skipped), never drawn or allowed to break the axis range.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace prt::plot {

enum class Marker : std::uint8_t { None, Circle, Square, Cross, Diamond };

struct Series {
  std::string label;
  std::vector<double> x, y;  // same length (InternalError otherwise)
  bool lines = true;         // connect consecutive points
  Marker marker = Marker::Circle;
  std::array<std::uint8_t, 3> colour{0, 0, 0};  // all zero: palette colour
  int line_width = 2;                           // pixels
  std::vector<std::string> point_labels{};      // empty: none; else one per point, drawn small
                                                // beside its marker (InternalError otherwise)
};

struct Chart {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  int width = 960, height = 640;  // pixels, each in [200, 8192] (InputError("plot", ...))
  int text_scale = 2;  // text size multiplier, 1..4: the text is 7 x text_scale pixels per em
                       // (the title 1.35 times that), lowered on images too small for it
  std::vector<Series> series;
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width x height x 3, row 0 at the top
};

// Pixels [x0, x1) x [y0, y1) of a rendered image.
struct PixelBox {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

struct RenderInfo {
  std::size_t drawn = 0, skipped = 0;  // points drawn and skipped (non-finite, <= 0 on log)
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  // the axis ranges used (data units)
  PixelBox plot_area;  // inside the frame, the frame's inner lines included
  PixelBox legend;     // the legend's box, border included (empty without series)
};

// Draws the chart. A chart with no drawable point still draws axes, title and legend (range
// [1, 10] on log axes, [0, 1] on linear ones).
Image render(const Chart& chart, RenderInfo* info = nullptr);

// Pixel position of a data point in an image rendered from `chart` with `info` (tests use it to
// check that a point's marker is where it should be). Returns false for a point outside the
// axis ranges or not drawable.
bool to_pixel(const Chart& chart, const RenderInfo& info, double x, double y, double* px,
              double* py);

// render() then a PNG written atomically (host/io/atomic_file.h). InputError(path, ...) on I/O
// failure.
void write_png(const std::string& path, const Chart& chart, RenderInfo* info = nullptr);

// A vertical colour bar for a heat-map image: the palette from its bottom (t = 0, decade lo)
// to its top (t = 1, decade hi), each whole decade ticked and labelled (1e-3 style).
struct ColourBar {
  double lo = -3, hi = 0;                                // log10 at the bottom and top, lo < hi
  std::function<void(double t, float srgb[3])> palette;  // t in [0, 1]; sRGB in [0, 1]
  std::string title;                                     // above the bar; empty: none
  int text_scale = 2;                                    // as Chart::text_scale, 1..4
};
struct ColourBarInfo {
  PixelBox panel;  // the white panel painted over the image's right edge
  PixelBox bar;    // the palette's pixels: top row t = 1, bottom row t = 0
};
// Paints the bar, on a white panel with its labels, over the right edge of `image` (8-bit RGB,
// row 0 at the top), vertically centred. InputError("plot", ...) for an image under 64 x 64
// pixels, a bad range, scale or palette; the image is then unchanged.
ColourBarInfo draw_colour_bar(Image& image, const ColourBar& bar);

// The points of (x, y) not dominated by another point when both coordinates are to be minimised
// (a point dominates another when it is <= in both and < in one). Returns indices in increasing
// x. Non-finite points are never on the front.
std::vector<std::size_t> pareto_front(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace prt::plot
