// Line and scatter charts written as PNG (stb_image_write): the benchmarks' pictures
// (error against storage for CPCA, time against error with a Pareto front for the sweeps).
//
// A chart has a title, axis labels, linear or base-10 logarithmic axes with ticks chosen from
// the data range (log axes: one tick per decade, labelled 1e-3 style; linear: 1, 2 or 5 x 10^k
// steps), a grid, and a legend box listing every series with its colour and marker. Text is
// drawn with a built-in 5 x 7 pixel bitmap font (printable ASCII 32..126), scaled by
// Chart::text_scale. Colours come from a fixed palette in series order unless a series sets one.
// Non-finite points, and non-positive values on a log axis, are skipped (and counted in
// RenderInfo::skipped), never drawn or allowed to break the axis range.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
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
};

struct Chart {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  int width = 960, height = 640;  // pixels, each in [200, 8192] (InputError("plot", ...))
  int text_scale = 2;             // font pixel size multiplier, 1..4
  std::vector<Series> series;
};

struct Image {
  int width = 0, height = 0;
  std::vector<std::uint8_t> rgb;  // width x height x 3, row 0 at the top
};

struct RenderInfo {
  std::size_t drawn = 0, skipped = 0;  // points drawn and skipped (non-finite, <= 0 on log)
  double x_min = 0, x_max = 0, y_min = 0, y_max = 0;  // the axis ranges used (data units)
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

// The points of (x, y) not dominated by another point when both coordinates are to be minimised
// (a point dominates another when it is <= in both and < in one). Returns indices in increasing
// x. Non-finite points are never on the front.
std::vector<std::size_t> pareto_front(const std::vector<double>& x, const std::vector<double>& y);

}  // namespace prt::plot
