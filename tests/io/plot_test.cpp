// Tests for host/io/plot.h: the pixel mapping (data corners onto the frame corners, monotone on
// linear and log axes), markers drawn where to_pixel() says, lines as wide as asked, skipped
// points (non-finite, non-positive on a log axis) counted and without effect on the picture, the
// default ranges of an empty chart, the legend kept off the data (right of the plot area, long
// labels wrapped), point labels, anti-aliased text, linear ranges fitted to the data, the PNG
// file (signature, IHDR, decoded pixels equal to render()), the size checks, write failures, the
// colour bar, and pareto_front() on hand-made sets and against a brute-force definition. Files
// are written under $PRT_TEST_TMP (set by ctest) or the system temporary directory.
#include "host/io/plot.h"

#include <gtest/gtest.h>
#include <stb/stb_image.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "host/core/error.h"
#include "tests/test_support.h"

namespace {

namespace fs = std::filesystem;
using prt::InputError;
using prt::InternalError;
using prt::test::read_bytes;
using namespace prt::plot;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();
using Rgb = std::array<std::uint8_t, 3>;

Rgb pixel(const Image& im, int x, int y) {
  EXPECT_TRUE(x >= 0 && y >= 0 && x < im.width && y < im.height) << x << "," << y;
  if (x < 0 || y < 0 || x >= im.width || y >= im.height) return {0, 0, 0};
  const std::size_t i = (static_cast<std::size_t>(y) * im.width + x) * 3;
  return {im.rgb[i], im.rgb[i + 1], im.rgb[i + 2]};
}
Rgb pixel_at(const Image& im, double px, double py) {
  return pixel(im, static_cast<int>(std::floor(px)), static_cast<int>(std::floor(py)));
}
bool dark(Rgb c) { return c[0] < 90 && c[1] < 90 && c[2] < 90; }

Series make_series(std::string label, std::vector<double> x, std::vector<double> y) {
  Series s;
  s.label = std::move(label);
  s.x = std::move(x);
  s.y = std::move(y);
  return s;
}

// A chart like the benchmarks': log-log, six series of eight points and a single point.
Chart sample_chart() {
  Chart c;
  c.title = "Error against storage";
  c.x_label = "storage (MB)";
  c.y_label = "RMS error";
  c.log_x = c.log_y = true;
  for (int s = 0; s < 6; ++s) {
    Series se = make_series("series " + std::to_string(s), {}, {});
    for (int i = 0; i < 8; ++i) {
      se.x.push_back(0.3 * std::pow(2.0, i) * (1 + 0.4 * s));
      se.y.push_back(0.4 * std::pow(0.55, i) / (1 + 0.6 * s) + 2e-4);
    }
    c.series.push_back(se);
  }
  c.series.push_back(make_series("single", {90}, {1.5e-4}));
  return c;
}

// ---- to_pixel -------------------------------------------------------------------------------

void check_corners(const Chart& chart) {
  RenderInfo info;
  const Image im = render(chart, &info);
  double x0, y0, x1, y1, xa, ya, xb, yb;
  ASSERT_TRUE(to_pixel(chart, info, info.x_min, info.y_min, &x0, &y0));
  ASSERT_TRUE(to_pixel(chart, info, info.x_max, info.y_max, &x1, &y1));
  ASSERT_TRUE(to_pixel(chart, info, info.x_min, info.y_max, &xa, &ya));
  ASSERT_TRUE(to_pixel(chart, info, info.x_max, info.y_min, &xb, &yb));
  // The plot area: left of right, bottom below top (row 0 at the top), most of the image.
  EXPECT_LT(x0, x1);
  EXPECT_GT(y0, y1);
  EXPECT_DOUBLE_EQ(xa, x0);
  EXPECT_DOUBLE_EQ(ya, y1);
  EXPECT_DOUBLE_EQ(xb, x1);
  EXPECT_DOUBLE_EQ(yb, y0);
  EXPECT_GT(x1 - x0, 0.6 * chart.width);
  EXPECT_GT(y0 - y1, 0.6 * chart.height);
  // Each data corner is a corner of the dark frame; just inside it is not.
  for (const auto& [px, py, ix, iy] :
       {std::array<double, 4>{x0, y0, 3, -3}, {x1, y1, -3, 3}, {xa, ya, 3, 3}, {xb, yb, -3, -3}}) {
    EXPECT_TRUE(dark(pixel_at(im, px, py))) << px << "," << py;
    EXPECT_TRUE(dark(pixel_at(im, px + ix, py))) << "frame edge at " << px << "," << py;
    EXPECT_TRUE(dark(pixel_at(im, px, py + iy))) << "frame edge at " << px << "," << py;
    EXPECT_FALSE(dark(pixel_at(im, px + ix, py + iy))) << "inside " << px << "," << py;
  }
}

TEST(PlotToPixel, MapsDataCornersToPlotAreaCorners) {
  check_corners(sample_chart());
  Chart linear;
  linear.title = "linear";
  linear.series.push_back(make_series("a", {-3, 1, 7.5}, {0.2, 4, 1}));
  check_corners(linear);
  Chart mixed = linear;
  mixed.log_y = true;
  mixed.width = 500;
  mixed.height = 300;
  mixed.text_scale = 1;
  check_corners(mixed);
}

TEST(PlotToPixel, IsMonotoneOnBothAxes) {
  for (bool log : {false, true}) {
    Chart c;
    c.log_x = c.log_y = log;
    c.series.push_back(make_series("a", {0.01, 3, 400}, {0.002, 1, 50}));
    RenderInfo info;
    render(c, &info);
    double prev_x = -kInf, prev_y = kInf;
    for (int i = 0; i <= 200; ++i) {
      const double f = i / 200.0;
      const double x = log ? info.x_min * std::pow(info.x_max / info.x_min, f)
                           : info.x_min + f * (info.x_max - info.x_min);
      const double y = log ? info.y_min * std::pow(info.y_max / info.y_min, f)
                           : info.y_min + f * (info.y_max - info.y_min);
      double px, py;
      ASSERT_TRUE(to_pixel(c, info, std::min(x, info.x_max), std::min(y, info.y_max), &px, &py))
          << "log " << log << " step " << i;
      EXPECT_GT(px, prev_x);
      EXPECT_LT(py, prev_y);
      prev_x = px;
      prev_y = py;
    }
  }
}

TEST(PlotToPixel, RejectsPointsOutsideTheRangeOrNotDrawable) {
  Chart c;
  c.log_x = true;
  c.series.push_back(make_series("a", {1, 100}, {0, 1}));
  RenderInfo info;
  render(c, &info);
  double px, py;
  EXPECT_TRUE(to_pixel(c, info, 10, 0.5, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, info.x_max * 2, 0.5, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, info.x_min / 2, 0.5, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, 10, info.y_max + 1, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, 10, info.y_min - 1, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, kNaN, 0.5, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, 10, kInf, &px, &py));
  EXPECT_FALSE(to_pixel(c, info, -1, 0.5, &px, &py));  // non-positive on the log axis
  EXPECT_FALSE(to_pixel(c, info, 0, 0.5, &px, &py));
  // A range no render() produced (empty, or non-positive on a log axis).
  RenderInfo bad = info;
  bad.x_min = 0;
  EXPECT_FALSE(to_pixel(c, bad, 10, 0.5, &px, &py));
  bad = info;
  bad.y_max = bad.y_min;
  EXPECT_FALSE(to_pixel(c, bad, 10, bad.y_min, &px, &py));
}

// ---- Drawing --------------------------------------------------------------------------------

TEST(PlotRender, MarkerColourAppearsAtItsPoint) {
  const Marker kinds[] = {Marker::Circle, Marker::Square, Marker::Diamond, Marker::Cross};
  for (bool log : {false, true})
    for (Marker kind : kinds) {
      Chart c;
      c.log_x = c.log_y = log;
      c.title = "markers";
      Series s = make_series("pts", {0.3, 0.45, 0.5, 0.62, 0.7, 2}, {0.4, 0.55, 0.5, 0.6, 0.45, 2});
      s.lines = false;
      s.marker = kind;
      s.colour = {200, 30, 160};
      c.series.push_back(s);
      RenderInfo info;
      const Image im = render(c, &info);
      EXPECT_EQ(info.drawn, 6u);
      for (std::size_t i = 0; i < s.x.size(); ++i) {
        double px, py;
        ASSERT_TRUE(to_pixel(c, info, s.x[i], s.y[i], &px, &py));
        EXPECT_EQ(pixel_at(im, px, py), s.colour)
            << "marker " << static_cast<int>(kind) << " log " << log << " point " << i;
      }
    }
}

TEST(PlotRender, PaletteColoursDifferBetweenSeries) {
  Chart c;
  for (int k = 0; k < 3; ++k) {
    Series s = make_series("s" + std::to_string(k), {0.3 + 0.2 * k}, {0.5});
    s.lines = false;
    c.series.push_back(s);
  }
  RenderInfo info;
  const Image im = render(c, &info);
  std::vector<Rgb> seen;
  for (const Series& s : c.series) {
    double px, py;
    ASSERT_TRUE(to_pixel(c, info, s.x[0], s.y[0], &px, &py));
    const Rgb colour = pixel_at(im, px, py);
    EXPECT_NE(colour, (Rgb{255, 255, 255}));
    EXPECT_FALSE(dark(colour));
    for (const Rgb& other : seen) EXPECT_NE(colour, other);
    seen.push_back(colour);
  }
}

TEST(PlotRender, LinesAreAsWideAsAsked) {
  for (int width : {2, 3, 5}) {
    Chart c;
    Series s = make_series("flat", {0, 1}, {0.5, 0.5});
    s.marker = Marker::None;
    s.line_width = width;
    s.colour = {10, 150, 90};
    c.series.push_back(s);
    c.series.push_back(make_series("range", {0, 1}, {0, 1}));  // keeps 0.5 mid-plot
    c.series.back().lines = false;
    c.series.back().marker = Marker::None;
    RenderInfo info;
    const Image im = render(c, &info);
    double px, py;
    ASSERT_TRUE(to_pixel(c, info, 0.37, 0.5, &px, &py));
    // Anti-aliased: the line's coverage down the column (each pixel's red channel, between
    // the white background and the line's colour) adds up to the width.
    double coverage = 0;
    for (int y = static_cast<int>(py) - 10; y <= static_cast<int>(py) + 10; ++y)
      coverage += (255.0 - pixel(im, static_cast<int>(px), y)[0]) / (255.0 - s.colour[0]);
    EXPECT_NEAR(coverage, width, 0.25);
    EXPECT_EQ(pixel_at(im, px, py), s.colour);  // the centre fully covered
  }
}

TEST(PlotRender, SkipsAndCountsNonDrawablePoints) {
  // On log axes: non-finite and non-positive values are skipped.
  Chart c;
  c.log_x = c.log_y = true;
  Series s = make_series("a", {1, 10, kNaN, 1, -1, 0, 5, 5, -kInf, 3},
                         {1, 100, 1, kInf, 5, 5, 0, -2, 3, -kNaN});
  s.lines = false;
  c.series.push_back(s);
  c.series.push_back(make_series("all bad", {kNaN, 0}, {1, 1}));
  RenderInfo info;
  const Image with_bad = render(c, &info);
  EXPECT_EQ(info.drawn, 2u);
  EXPECT_EQ(info.skipped, 10u);
  EXPECT_DOUBLE_EQ(info.x_min, 1);
  EXPECT_DOUBLE_EQ(info.x_max, 10);
  EXPECT_DOUBLE_EQ(info.y_min, 1);
  EXPECT_DOUBLE_EQ(info.y_max, 100);
  // The skipped points change nothing in the picture.
  Chart clean = c;
  clean.series[0].x = {1, 10};
  clean.series[0].y = {1, 100};
  clean.series[1].x.clear();
  clean.series[1].y.clear();
  RenderInfo clean_info;
  const Image without = render(clean, &clean_info);
  EXPECT_EQ(clean_info.skipped, 0u);
  EXPECT_TRUE(with_bad.rgb == without.rgb);

  // On linear axes only non-finite values are skipped.
  Chart lin = c;
  lin.log_x = lin.log_y = false;
  render(lin, &info);
  EXPECT_EQ(info.drawn, 7u);  // (1,1) (10,100) (-1,5) (0,5) (5,0) (5,-2) and (0,1)
  EXPECT_EQ(info.skipped, 5u);
  EXPECT_LE(info.x_min, -1);
  EXPECT_GE(info.x_max, 10);
  EXPECT_LE(info.y_min, -2);
  EXPECT_GE(info.y_max, 100);
  EXPECT_TRUE(std::isfinite(info.x_min) && std::isfinite(info.y_max));
}

TEST(PlotRender, RangesContainTheDataAndAreRound) {
  Chart c;
  c.log_y = true;
  c.series.push_back(make_series("a", {0.13, 0.87, 0.5}, {0.0012, 340, 2}));
  RenderInfo info;
  render(c, &info);
  EXPECT_LE(info.x_min, 0.13);
  EXPECT_GE(info.x_max, 0.87);
  EXPECT_GT(info.x_min, 0.0 - 1e-12);  // not padded far beyond the data
  EXPECT_LT(info.x_max, 1.0 + 1e-12);
  EXPECT_DOUBLE_EQ(info.y_min, 1e-3);  // whole decades on a log axis
  EXPECT_DOUBLE_EQ(info.y_max, 1e3);
  // A single value still gives a non-empty range around it.
  Chart one;
  one.log_x = true;
  one.series.push_back(make_series("p", {100}, {7}));
  render(one, &info);
  EXPECT_LT(info.x_min, 100);
  EXPECT_GT(info.x_max, 100);
  EXPECT_LT(info.y_min, 7);
  EXPECT_GT(info.y_max, 7);
}

TEST(PlotRender, EmptyChartUsesDefaultRanges) {
  for (bool log : {false, true}) {
    Chart c;
    c.title = "nothing yet";
    c.x_label = "x";
    c.y_label = "y";
    c.log_x = log;
    c.log_y = !log;
    RenderInfo info;
    const Image im = render(c, &info);
    EXPECT_EQ(im.width, c.width);
    EXPECT_EQ(im.height, c.height);
    ASSERT_EQ(im.rgb.size(), static_cast<std::size_t>(c.width) * c.height * 3);
    EXPECT_EQ(info.drawn, 0u);
    EXPECT_EQ(info.skipped, 0u);
    EXPECT_DOUBLE_EQ(info.x_min, log ? 1 : 0);
    EXPECT_DOUBLE_EQ(info.x_max, log ? 10 : 1);
    EXPECT_DOUBLE_EQ(info.y_min, log ? 0 : 1);
    EXPECT_DOUBLE_EQ(info.y_max, log ? 1 : 10);
    // The frame is there, the background white.
    double px, py;
    ASSERT_TRUE(to_pixel(c, info, info.x_min, info.y_min, &px, &py));
    EXPECT_TRUE(dark(pixel_at(im, px, py)));
    EXPECT_EQ(pixel(im, 0, 0), (Rgb{255, 255, 255}));
    // Title text: dark pixels in the band above the plot area.
    double tx, ty;
    ASSERT_TRUE(to_pixel(c, info, info.x_max, info.y_max, &tx, &ty));
    int title_pixels = 0;
    for (int y = 0; y < static_cast<int>(ty) - 2; ++y)
      for (int x = 0; x < im.width; ++x) title_pixels += dark(pixel(im, x, y));
    EXPECT_GT(title_pixels, 20);
  }
  // Series whose points are all skipped: the same default range.
  Chart c;
  c.log_x = c.log_y = true;
  c.series.push_back(make_series("none", {kNaN, -1}, {1, 1}));
  RenderInfo info;
  render(c, &info);
  EXPECT_EQ(info.skipped, 2u);
  EXPECT_DOUBLE_EQ(info.x_min, 1);
  EXPECT_DOUBLE_EQ(info.x_max, 10);
}

TEST(PlotRender, LegendStaysOffTheData) {
  // Points crowding the top right corner, where the legend goes by default.
  Chart c;
  Series s = make_series("crowd", {}, {});
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 4; ++j) {
      s.x.push_back(0.6 + 0.08 * i);
      s.y.push_back(0.7 + 0.1 * j);
    }
  s.x.push_back(0);
  s.y.push_back(0);
  s.lines = false;
  s.colour = {0, 120, 255};
  c.series.push_back(s);
  c.series.push_back(make_series("a series with a long label", {}, {}));
  RenderInfo info;
  const Image im = render(c, &info);
  for (std::size_t i = 0; i < s.x.size(); ++i) {
    double px, py;
    ASSERT_TRUE(to_pixel(c, info, s.x[i], s.y[i], &px, &py));
    EXPECT_EQ(pixel_at(im, px, py), s.colour) << "point " << i;
  }
}

TEST(PlotRender, LegendSitsRightOfThePlotArea) {
  for (Chart c : {sample_chart(), Chart()}) {
    if (c.series.empty()) c.series.push_back(make_series("one", {1, 2}, {3, 4}));
    RenderInfo info;
    const Image im = render(c, &info);
    const PixelBox& p = info.plot_area;
    const PixelBox& l = info.legend;
    EXPECT_LT(p.x0, p.x1);
    EXPECT_LT(p.y0, p.y1);
    ASSERT_LT(l.x0, l.x1);
    ASSERT_LT(l.y0, l.y1);
    EXPECT_GE(l.x0, p.x1) << "the legend overlaps the plot area";
    EXPECT_LE(l.x1, im.width);
    EXPECT_LE(l.y1, im.height);
    // Its border is drawn (not the background), its inside holds the labels' text.
    EXPECT_NE(pixel(im, l.x0, (l.y0 + l.y1) / 2), (Rgb{255, 255, 255}));
    int dark_inside = 0;
    for (int y = l.y0 + 1; y < l.y1 - 1; ++y)
      for (int x = l.x0 + 1; x < l.x1 - 1; ++x) dark_inside += dark(pixel(im, x, y));
    EXPECT_GT(dark_inside, 20);
    // The plot area's right frame column is where to_pixel puts x_max.
    double px, py;
    ASSERT_TRUE(to_pixel(c, info, info.x_max, info.y_max, &px, &py));
    EXPECT_EQ(static_cast<int>(std::floor(px)), p.x1 - 1);
    EXPECT_EQ(static_cast<int>(std::floor(py)), p.y0);
  }
  // A long label wraps: the legend stays narrow (at most 0.3 of the width) and grows taller.
  Chart c;
  c.series.push_back(make_series("short", {1, 2}, {3, 4}));
  RenderInfo short_info;
  render(c, &short_info);
  c.series[0].label =
      "a label far longer than any legend should be allowed to be, broken at its spaces";
  RenderInfo long_info;
  render(c, &long_info);
  EXPECT_LE(long_info.legend.x1 - long_info.legend.x0, 0.3 * c.width + 1);
  EXPECT_GT(long_info.legend.y1 - long_info.legend.y0,
            2 * (short_info.legend.y1 - short_info.legend.y0));
  EXPECT_GT(long_info.plot_area.x1 - long_info.plot_area.x0, 0.6 * c.width);
  // No series: no legend, and the plot area takes the room.
  Chart none;
  RenderInfo info;
  render(none, &info);
  EXPECT_EQ(info.legend.x1 - info.legend.x0, 0);
}

TEST(PlotRender, PointLabelsAreDrawnBesideTheirPoints) {
  Chart c;
  Series s = make_series("pts", {1, 2, 3}, {1, 3, 2});
  s.lines = false;
  c.series.push_back(s);
  RenderInfo info;
  const Image plain = render(c, &info);
  c.series[0].point_labels = {"", "peak", ""};
  RenderInfo labelled_info;
  const Image labelled = render(c, &labelled_info);
  EXPECT_EQ(labelled_info.x_min, info.x_min);  // the labels move nothing
  double px, py;
  ASSERT_TRUE(to_pixel(c, info, 2, 3, &px, &py));
  // Pixels change near the labelled point (up to 60 pixels right and 30 above), nowhere else.
  int near = 0, far = 0;
  for (int y = 0; y < plain.height; ++y)
    for (int x = 0; x < plain.width; ++x) {
      if (pixel(plain, x, y) == pixel(labelled, x, y)) continue;
      const bool close = x >= px && x <= px + 60 && y >= py - 30 && y <= py + 5;
      (close ? near : far) += 1;
    }
  EXPECT_GT(near, 20);
  EXPECT_EQ(far, 0);
  // One label per point or none.
  c.series[0].point_labels = {"a"};
  EXPECT_THROW(render(c), InternalError);
}

TEST(PlotRender, TextIsSetInAnAntiAliasedFont) {
  Chart c;
  c.title = "squared error";
  RenderInfo info;
  const Image im = render(c, &info);
  // The title band, above the plot area: text pixels (dark) and edge pixels in grey levels
  // between the background and the text colour, which a bitmap font would not have.
  int text = 0, grey = 0;
  for (int y = 0; y < info.plot_area.y0 - 2; ++y)
    for (int x = 0; x < im.width; ++x) {
      const Rgb p = pixel(im, x, y);
      text += dark(p);
      grey += p[0] > 60 && p[0] < 200 && p[0] == p[1] && p[1] == p[2];
    }
  EXPECT_GT(text, 30);
  EXPECT_GT(grey, 30);
  // The "q" has a descender: text reaches below the baseline of "s", "u", "a", ... so the
  // title's ink spans more rows than its x-height and ascenders alone (checked loosely: the
  // dark rows span at least 0.9 em of the 9.45 pixel title at text_scale 1, i.e. > 8 rows).
  int first = -1, last = -1;
  for (int y = 0; y < info.plot_area.y0 - 2; ++y)
    for (int x = 0; x < im.width; ++x)
      if (dark(pixel(im, x, y))) {
        if (first < 0) first = y;
        last = y;
      }
  EXPECT_GT(last - first, 8);
}

TEST(PlotRender, LinearRangeFitsTheData) {
  Chart c;
  c.series.push_back(make_series("a", {100, 105, 110}, {-3, -2.5, -2}));
  RenderInfo info;
  render(c, &info);
  EXPECT_LE(info.x_min, 100);
  EXPECT_GT(info.x_min, 99);  // not forced down to 0
  EXPECT_GE(info.x_max, 110);
  EXPECT_LT(info.x_max, 111);
  EXPECT_LE(info.y_min, -3);
  EXPECT_GT(info.y_min, -3.1);
  EXPECT_GE(info.y_max, -2);
  EXPECT_LT(info.y_max, -1.9);  // not forced up to 0
}

TEST(PlotRender, LargeAndSmallImagesRender) {
  Chart c = sample_chart();
  for (auto [w, h, scale] : {std::array<int, 3>{200, 200, 4}, {200, 200, 1}, {3000, 400, 3}}) {
    c.width = w;
    c.height = h;
    c.text_scale = scale;
    RenderInfo info;
    const Image im = render(c, &info);
    EXPECT_EQ(im.rgb.size(), static_cast<std::size_t>(w) * h * 3);
    EXPECT_EQ(info.drawn, 49u);
    double x0, y0, x1, y1;
    ASSERT_TRUE(to_pixel(c, info, info.x_min, info.y_min, &x0, &y0));
    ASSERT_TRUE(to_pixel(c, info, info.x_max, info.y_max, &x1, &y1));
    EXPECT_LT(x0, x1);
    EXPECT_GT(y0, y1);
  }
}

TEST(PlotRender, InvalidChartsThrow) {
  const auto expect_input_error = [](Chart c) {
    try {
      render(c);
      ADD_FAILURE() << "no exception for " << c.width << " x " << c.height << " scale "
                    << c.text_scale;
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), "plot");
    }
    RenderInfo info;
    info.x_max = info.y_max = 1;
    double px, py;
    EXPECT_THROW(to_pixel(c, info, 0.5, 0.5, &px, &py), InputError);
  };
  Chart c;
  for (auto [w, h] :
       {std::array<int, 2>{199, 640}, {960, 199}, {8193, 640}, {960, 8193}, {0, 0}, {-5, 640}}) {
    c.width = w;
    c.height = h;
    expect_input_error(c);
  }
  c = Chart();
  for (int scale : {0, 5, -1}) {
    c.text_scale = scale;
    expect_input_error(c);
  }
  c = Chart();
  c.series.push_back(make_series("w", {1}, {1}));
  c.series[0].line_width = 0;
  expect_input_error(c);
  // The limits themselves are fine.
  for (auto [w, h] : {std::array<int, 2>{200, 200}, {8192, 200}}) {
    Chart ok;
    ok.width = w;
    ok.height = h;
    EXPECT_NO_THROW(render(ok));
  }
  Chart mismatch;
  mismatch.series.push_back(make_series("m", {1, 2}, {1}));
  EXPECT_THROW(render(mismatch), InternalError);
}

// ---- Colour bar -----------------------------------------------------------------------------

TEST(PlotColourBar, PaintsThePaletteEndsAndLabelsOnTheRight) {
  Image im;
  im.width = 400;
  im.height = 300;
  im.rgb.assign(static_cast<std::size_t>(im.width) * im.height * 3, 0);
  ColourBar bar;
  bar.lo = -3;
  bar.hi = 0;
  bar.palette = [](double t, float rgb[3]) {
    rgb[0] = static_cast<float>(t);
    rgb[1] = 0.5f;
    rgb[2] = static_cast<float>(1 - t);
  };
  const ColourBarInfo info = draw_colour_bar(im, bar);
  const int mid = (info.bar.x0 + info.bar.x1) / 2;
  EXPECT_EQ(pixel(im, mid, info.bar.y0), (Rgb{255, 128, 0}));      // t = 1 at the top
  EXPECT_EQ(pixel(im, mid, info.bar.y1 - 1), (Rgb{0, 128, 255}));  // t = 0 at the bottom
  EXPECT_GT(info.panel.x0, im.width / 2);
  EXPECT_LE(info.panel.x1, im.width);
  int text = 0;
  for (int y = info.panel.y0 + 1; y < info.panel.y1 - 1; ++y)
    for (int x = info.bar.x1 + 2; x < info.panel.x1 - 1; ++x) text += dark(pixel(im, x, y));
  EXPECT_GT(text, 40);                         // the four decade labels
  EXPECT_EQ(pixel(im, 0, 0), (Rgb{0, 0, 0}));  // the rest untouched
}

TEST(PlotColourBar, BadInputsThrowAndLeaveTheImage) {
  Image im;
  im.width = im.height = 100;
  im.rgb.assign(100 * 100 * 3, 9);
  const std::vector<std::uint8_t> before = im.rgb;
  ColourBar bar;
  EXPECT_THROW(draw_colour_bar(im, bar), InputError);  // no palette
  bar.palette = [](double, float rgb[3]) { rgb[0] = rgb[1] = rgb[2] = 0.5f; };
  bar.lo = bar.hi = 1;
  EXPECT_THROW(draw_colour_bar(im, bar), InputError);  // empty range
  bar.lo = 0;
  bar.text_scale = 5;
  EXPECT_THROW(draw_colour_bar(im, bar), InputError);
  bar.text_scale = 2;
  Image tiny{32, 32, std::vector<std::uint8_t>(32 * 32 * 3, 9)};
  EXPECT_THROW(draw_colour_bar(tiny, bar), InputError);
  EXPECT_EQ(im.rgb, before);
  EXPECT_NO_THROW(draw_colour_bar(im, bar));
  EXPECT_NE(im.rgb, before);
}

// ---- PNG files ------------------------------------------------------------------------------

class PlotFileTest : public prt::test::TempDirTest {
 protected:
  PlotFileTest() : TempDirTest("plot_test") {}
};

std::uint32_t big_endian32(const std::string& b, std::size_t at) {
  return static_cast<std::uint32_t>(static_cast<unsigned char>(b[at])) << 24 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 1])) << 16 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 2])) << 8 |
         static_cast<std::uint32_t>(static_cast<unsigned char>(b[at + 3]));
}

TEST_F(PlotFileTest, WritesAPngThatDecodesToTheRenderedImage) {
  Chart c = sample_chart();
  c.width = 777;
  c.height = 333;
  const std::string file = path("chart.png");
  RenderInfo info;
  write_png(file, c, &info);
  EXPECT_EQ(info.drawn, 49u);
  const std::string bytes = read_bytes(file);
  ASSERT_GT(bytes.size(), 33u);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x89PNG\r\n\x1a\n", 8));
  EXPECT_EQ(bytes.substr(12, 4), "IHDR");
  EXPECT_EQ(big_endian32(bytes, 16), 777u);
  EXPECT_EQ(big_endian32(bytes, 20), 333u);
  // Complete: the last chunk is IEND (empty, fixed CRC).
  EXPECT_EQ(bytes.substr(bytes.size() - 12), std::string("\0\0\0\0IEND\xae\x42\x60\x82", 12));

  int w = 0, h = 0, channels = 0;
  stbi_uc* decoded = stbi_load_from_memory(reinterpret_cast<const stbi_uc*>(bytes.data()),
                                           static_cast<int>(bytes.size()), &w, &h, &channels, 3);
  ASSERT_NE(decoded, nullptr) << stbi_failure_reason();
  const std::vector<std::uint8_t> pixels(decoded, decoded + static_cast<std::size_t>(w) * h * 3);
  stbi_image_free(decoded);
  EXPECT_EQ(w, 777);
  EXPECT_EQ(h, 333);
  EXPECT_EQ(channels, 3);
  EXPECT_TRUE(pixels == render(c).rgb);
  // Only the file itself is left in the directory (no temporary).
  std::size_t entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++entries;
  EXPECT_EQ(entries, 1u);
}

TEST_F(PlotFileTest, WriteFailureThrowsInputErrorNamingThePath) {
  const auto expect_failure = [](const std::string& target) {
    try {
      write_png(target, sample_chart());
      ADD_FAILURE() << "no exception writing " << target;
    } catch (const InputError& e) {
      EXPECT_EQ(e.subject(), target);
      EXPECT_NE(std::string(e.what()).find(target), std::string::npos) << e.what();
    }
    EXPECT_FALSE(fs::exists(target));
  };
  expect_failure(path("missing/dir/chart.png"));
  // A parent that is a file, not a directory.
  { std::ofstream(path("plain")) << "x"; }
  expect_failure(path("plain/chart.png"));
  // A read-only directory (root writes anyway: nothing to test then).
  if (::geteuid() != 0) {
    const fs::path ro = dir_ / "read-only";
    fs::create_directory(ro);
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    expect_failure((ro / "chart.png").string());
    fs::permissions(ro, fs::perms::owner_all);
  }
  // An invalid chart is reported before anything is written.
  Chart bad;
  bad.width = 10;
  EXPECT_THROW(write_png(path("bad.png"), bad), InputError);
  EXPECT_FALSE(fs::exists(path("bad.png")));
}

// ---- pareto_front ---------------------------------------------------------------------------

using Indices = std::vector<std::size_t>;

TEST(PlotPareto, SinglePointAndEmpty) {
  EXPECT_EQ(pareto_front({3}, {4}), Indices{0});
  EXPECT_EQ(pareto_front({}, {}), Indices{});
  EXPECT_THROW(pareto_front({1, 2}, {1}), InternalError);
}

TEST(PlotPareto, AllOnTheFrontInIncreasingX) {
  // A strictly decreasing staircase, given out of order.
  const std::vector<double> x = {3, 1, 4, 2, 5};
  const std::vector<double> y = {3, 5, 2, 4, 1};
  EXPECT_EQ(pareto_front(x, y), (Indices{1, 3, 0, 2, 4}));
}

TEST(PlotPareto, OneDominatingAll) {
  const std::vector<double> x = {2, 5, 0.5, 3, 0.5};
  const std::vector<double> y = {2, 1, 0.5, 7, 9};
  EXPECT_EQ(pareto_front(x, y), Indices{2});
}

TEST(PlotPareto, TiesAreDominatedByTheStrictlyBetterCoordinate) {
  // (1,5) loses to (1,3) (same x, smaller y); (2,3) loses to (1,3) (same y, smaller x).
  const std::vector<double> x = {1, 1, 2, 3, 3};
  const std::vector<double> y = {5, 3, 3, 1, 1.5};
  EXPECT_EQ(pareto_front(x, y), (Indices{1, 3}));
  // -0 and +0 are the same value.
  EXPECT_EQ(pareto_front({0.0, -0.0}, {1, 1}), (Indices{0, 1}));
}

TEST(PlotPareto, DuplicatesOfAFrontPointAreAllKept) {
  // Equal points do not dominate each other; duplicates of a dominated point all go.
  const std::vector<double> x = {1, 2, 1, 3, 3};
  const std::vector<double> y = {2, 1, 2, 3, 3};
  EXPECT_EQ(pareto_front(x, y), (Indices{0, 2, 1}));
}

TEST(PlotPareto, NonFinitePointsAreNeverOnTheFrontAndDominateNothing) {
  const std::vector<double> x = {1, kNaN, -kInf, 2, 0.5, kInf, 0};
  const std::vector<double> y = {1, 0, -kInf, 0.5, kNaN, -5, -kInf};
  EXPECT_EQ(pareto_front(x, y), (Indices{0, 3}));
  EXPECT_EQ(pareto_front({kNaN}, {kNaN}), Indices{});
}

TEST(PlotPareto, MatchesTheDefinitionOnRandomSets) {
  std::mt19937 rng(12345);
  for (int trial = 0; trial < 300; ++trial) {
    const std::size_t n = rng() % 25;
    std::vector<double> x(n), y(n);
    for (std::size_t i = 0; i < n; ++i) {  // small integers: many ties and duplicates
      x[i] = static_cast<double>(rng() % 6);
      y[i] = static_cast<double>(rng() % 6);
      if (rng() % 15 == 0) (rng() % 2 ? x[i] : y[i]) = kNaN;
    }
    Indices expected;
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(x[i]) || !std::isfinite(y[i])) continue;
      bool dominated = false;
      for (std::size_t j = 0; j < n && !dominated; ++j)
        dominated = std::isfinite(x[j]) && std::isfinite(y[j]) && x[j] <= x[i] && y[j] <= y[i] &&
                    (x[j] < x[i] || y[j] < y[i]);
      if (!dominated) expected.push_back(i);
    }
    std::stable_sort(expected.begin(), expected.end(),
                     [&](std::size_t a, std::size_t b) { return x[a] < x[b]; });
    EXPECT_EQ(pareto_front(x, y), expected) << "trial " << trial;
  }
}

}  // namespace
