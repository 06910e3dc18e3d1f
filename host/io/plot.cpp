// Line and scatter charts as PNG: see host/io/plot.h.
//
// Layout (pixels): the plot area's frame occupies columns [left, right] and rows [top, bottom];
// a data point maps linearly (in log10 units on a log axis) onto the pixel centres, so x_min lies
// at the centre of column `left` and y_max at the centre of row `top`. The margins come from the
// text sizes (title, axis labels, tick labels); the tick labels depend only on the axis ranges
// and the chart, so to_pixel() recomputes exactly the layout that render() drew.
#include "host/io/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "host/io/image_io.h"
#include "host/core/error.h"

namespace prt::plot {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

// ---- The 5 x 7 font -------------------------------------------------------------------------
// One glyph per printable ASCII character 32..126, seven rows from the top, each a 5-bit mask
// whose bit 4 is the leftmost column. There is no room for descenders: g, j, p, q and y keep
// their tails inside the 7 rows. Characters outside the range are drawn as '?'.
constexpr int kGlyphW = 5, kGlyphH = 7, kAdvance = 6;  // advance: glyph width + 1 column gap
constexpr std::uint8_t kFont[95][kGlyphH] = {
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // ' '
    {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00000, 0b00100},  // '!'
    {0b01010, 0b01010, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '"'
    {0b01010, 0b01010, 0b11111, 0b01010, 0b11111, 0b01010, 0b01010},  // '#'
    {0b00100, 0b01111, 0b10100, 0b01110, 0b00101, 0b11110, 0b00100},  // '$'
    {0b11000, 0b11001, 0b00010, 0b00100, 0b01000, 0b10011, 0b00011},  // '%'
    {0b01100, 0b10010, 0b10100, 0b01000, 0b10101, 0b10010, 0b01101},  // '&'
    {0b00100, 0b00100, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '\''
    {0b00010, 0b00100, 0b01000, 0b01000, 0b01000, 0b00100, 0b00010},  // '('
    {0b01000, 0b00100, 0b00010, 0b00010, 0b00010, 0b00100, 0b01000},  // ')'
    {0b00000, 0b00100, 0b10101, 0b01110, 0b10101, 0b00100, 0b00000},  // '*'
    {0b00000, 0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00000},  // '+'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b00100, 0b01000},  // ','
    {0b00000, 0b00000, 0b00000, 0b11111, 0b00000, 0b00000, 0b00000},  // '-'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b01100, 0b01100},  // '.'
    {0b00000, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b00000},  // '/'
    {0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110},  // '0'
    {0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110},  // '1'
    {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111},  // '2'
    {0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110},  // '3'
    {0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010},  // '4'
    {0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110},  // '5'
    {0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110},  // '6'
    {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000},  // '7'
    {0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110},  // '8'
    {0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100},  // '9'
    {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b01100, 0b00000},  // ':'
    {0b00000, 0b01100, 0b01100, 0b00000, 0b01100, 0b00100, 0b01000},  // ';'
    {0b00010, 0b00100, 0b01000, 0b10000, 0b01000, 0b00100, 0b00010},  // '<'
    {0b00000, 0b00000, 0b11111, 0b00000, 0b11111, 0b00000, 0b00000},  // '='
    {0b01000, 0b00100, 0b00010, 0b00001, 0b00010, 0b00100, 0b01000},  // '>'
    {0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b00000, 0b00100},  // '?'
    {0b01110, 0b10001, 0b00001, 0b01101, 0b10101, 0b10101, 0b01110},  // '@'
    {0b01110, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001},  // 'A'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10001, 0b10001, 0b11110},  // 'B'
    {0b01110, 0b10001, 0b10000, 0b10000, 0b10000, 0b10001, 0b01110},  // 'C'
    {0b11100, 0b10010, 0b10001, 0b10001, 0b10001, 0b10010, 0b11100},  // 'D'
    {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b11111},  // 'E'
    {0b11111, 0b10000, 0b10000, 0b11110, 0b10000, 0b10000, 0b10000},  // 'F'
    {0b01110, 0b10001, 0b10000, 0b10111, 0b10001, 0b10001, 0b01111},  // 'G'
    {0b10001, 0b10001, 0b10001, 0b11111, 0b10001, 0b10001, 0b10001},  // 'H'
    {0b01110, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110},  // 'I'
    {0b00111, 0b00010, 0b00010, 0b00010, 0b00010, 0b10010, 0b01100},  // 'J'
    {0b10001, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010, 0b10001},  // 'K'
    {0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b10000, 0b11111},  // 'L'
    {0b10001, 0b11011, 0b10101, 0b10101, 0b10001, 0b10001, 0b10001},  // 'M'
    {0b10001, 0b10001, 0b11001, 0b10101, 0b10011, 0b10001, 0b10001},  // 'N'
    {0b01110, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110},  // 'O'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10000, 0b10000, 0b10000},  // 'P'
    {0b01110, 0b10001, 0b10001, 0b10001, 0b10101, 0b10010, 0b01101},  // 'Q'
    {0b11110, 0b10001, 0b10001, 0b11110, 0b10100, 0b10010, 0b10001},  // 'R'
    {0b01111, 0b10000, 0b10000, 0b01110, 0b00001, 0b00001, 0b11110},  // 'S'
    {0b11111, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100},  // 'T'
    {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01110},  // 'U'
    {0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100},  // 'V'
    {0b10001, 0b10001, 0b10001, 0b10101, 0b10101, 0b10101, 0b01010},  // 'W'
    {0b10001, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001, 0b10001},  // 'X'
    {0b10001, 0b10001, 0b01010, 0b00100, 0b00100, 0b00100, 0b00100},  // 'Y'
    {0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b10000, 0b11111},  // 'Z'
    {0b01110, 0b01000, 0b01000, 0b01000, 0b01000, 0b01000, 0b01110},  // '['
    {0b00000, 0b10000, 0b01000, 0b00100, 0b00010, 0b00001, 0b00000},  // '\\'
    {0b01110, 0b00010, 0b00010, 0b00010, 0b00010, 0b00010, 0b01110},  // ']'
    {0b00100, 0b01010, 0b10001, 0b00000, 0b00000, 0b00000, 0b00000},  // '^'
    {0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000, 0b11111},  // '_'
    {0b01000, 0b00100, 0b00000, 0b00000, 0b00000, 0b00000, 0b00000},  // '`'
    {0b00000, 0b00000, 0b01110, 0b00001, 0b01111, 0b10001, 0b01111},  // 'a'
    {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b11110},  // 'b'
    {0b00000, 0b00000, 0b01110, 0b10000, 0b10000, 0b10001, 0b01110},  // 'c'
    {0b00001, 0b00001, 0b01101, 0b10011, 0b10001, 0b10001, 0b01111},  // 'd'
    {0b00000, 0b00000, 0b01110, 0b10001, 0b11111, 0b10000, 0b01110},  // 'e'
    {0b00110, 0b01001, 0b01000, 0b11100, 0b01000, 0b01000, 0b01000},  // 'f'
    {0b00000, 0b00000, 0b01110, 0b10001, 0b01111, 0b00001, 0b01110},  // 'g'
    {0b10000, 0b10000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001},  // 'h'
    {0b00100, 0b00000, 0b01100, 0b00100, 0b00100, 0b00100, 0b01110},  // 'i'
    {0b00010, 0b00000, 0b00110, 0b00010, 0b00010, 0b10010, 0b01100},  // 'j'
    {0b10000, 0b10000, 0b10010, 0b10100, 0b11000, 0b10100, 0b10010},  // 'k'
    {0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110},  // 'l'
    {0b00000, 0b00000, 0b11010, 0b10101, 0b10101, 0b10001, 0b10001},  // 'm'
    {0b00000, 0b00000, 0b10110, 0b11001, 0b10001, 0b10001, 0b10001},  // 'n'
    {0b00000, 0b00000, 0b01110, 0b10001, 0b10001, 0b10001, 0b01110},  // 'o'
    {0b00000, 0b00000, 0b11110, 0b10001, 0b11110, 0b10000, 0b10000},  // 'p'
    {0b00000, 0b00000, 0b01111, 0b10001, 0b01111, 0b00001, 0b00001},  // 'q'
    {0b00000, 0b00000, 0b10110, 0b11001, 0b10000, 0b10000, 0b10000},  // 'r'
    {0b00000, 0b00000, 0b01111, 0b10000, 0b01110, 0b00001, 0b11110},  // 's'
    {0b01000, 0b01000, 0b11100, 0b01000, 0b01000, 0b01001, 0b00110},  // 't'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b10011, 0b01101},  // 'u'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10001, 0b01010, 0b00100},  // 'v'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b10101, 0b10101, 0b01010},  // 'w'
    {0b00000, 0b00000, 0b10001, 0b01010, 0b00100, 0b01010, 0b10001},  // 'x'
    {0b00000, 0b00000, 0b10001, 0b10001, 0b01111, 0b00001, 0b01110},  // 'y'
    {0b00000, 0b00000, 0b11111, 0b00010, 0b00100, 0b01000, 0b11111},  // 'z'
    {0b00010, 0b00100, 0b00100, 0b01000, 0b00100, 0b00100, 0b00010},  // '{'
    {0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100, 0b00100},  // '|'
    {0b01000, 0b00100, 0b00100, 0b00010, 0b00100, 0b00100, 0b01000},  // '}'
    {0b00000, 0b00000, 0b01000, 0b10101, 0b00010, 0b00000, 0b00000},  // '~'
};

// ---- Colours --------------------------------------------------------------------------------
constexpr Rgb kBackground{255, 255, 255};
constexpr Rgb kAxisColour{40, 40, 40};
constexpr Rgb kTextColour{25, 25, 25};
constexpr Rgb kGridMajor{215, 215, 215};
constexpr Rgb kGridMinor{236, 236, 236};
constexpr Rgb kLegendBorder{120, 120, 120};
// Ten well separated hues (the "category 10" palette most plotting tools default to).
constexpr Rgb kPalette[] = {{31, 119, 180},  {255, 127, 14}, {44, 160, 44},   {214, 39, 40},
                            {148, 103, 189}, {140, 86, 75},  {227, 119, 194}, {127, 127, 127},
                            {188, 189, 34},  {23, 190, 207}};
constexpr std::size_t kPaletteSize = sizeof(kPalette) / sizeof(kPalette[0]);

Rgb series_colour(const Series& s, std::size_t index) {
  if (s.colour[0] != 0 || s.colour[1] != 0 || s.colour[2] != 0) return s.colour;
  return kPalette[index % kPaletteSize];
}

// ---- Validation -----------------------------------------------------------------------------
constexpr int kMinSize = 200, kMaxSize = 8192, kMaxLineWidth = 16;

void validate(const Chart& chart) {
  if (chart.width < kMinSize || chart.width > kMaxSize || chart.height < kMinSize ||
      chart.height > kMaxSize)
    throw InputError("plot", "image size " + std::to_string(chart.width) + " x " +
                                 std::to_string(chart.height) + " is outside [" +
                                 std::to_string(kMinSize) + ", " + std::to_string(kMaxSize) +
                                 "] pixels");
  if (chart.text_scale < 1 || chart.text_scale > 4)
    throw InputError("plot",
                     "text scale " + std::to_string(chart.text_scale) + " is outside [1, 4]");
  for (const Series& s : chart.series) {
    if (s.x.size() != s.y.size())
      throw InternalError("plot: series '" + s.label + "' has " + std::to_string(s.x.size()) +
                          " x values and " + std::to_string(s.y.size()) + " y values");
    if (s.line_width < 1 || s.line_width > kMaxLineWidth)
      throw InputError("plot", "series '" + s.label + "': line width " +
                                   std::to_string(s.line_width) + " is outside [1, " +
                                   std::to_string(kMaxLineWidth) + "]");
  }
}

bool drawable(double v, bool log) { return std::isfinite(v) && (!log || v > 0); }
double to_axis(double v, bool log) { return log ? std::log10(v) : v; }

// ---- Canvas ---------------------------------------------------------------------------------
class Canvas {
 public:
  Canvas(int width, int height) : w_(width), h_(height) {
    rgb_.resize(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 3);
    for (std::size_t i = 0; i < rgb_.size(); i += 3) {
      rgb_[i] = kBackground[0];
      rgb_[i + 1] = kBackground[1];
      rgb_[i + 2] = kBackground[2];
    }
  }
  int width() const { return w_; }
  int height() const { return h_; }
  std::vector<std::uint8_t> take() { return std::move(rgb_); }

  void set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    std::uint8_t* p = &rgb_[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) +
                             static_cast<std::size_t>(x)) *
                            3];
    p[0] = c[0];
    p[1] = c[1];
    p[2] = c[2];
  }
  // Pixels [x0, x1) x [y0, y1), clipped to the image.
  void fill(int x0, int y0, int x1, int y1, Rgb c) {
    x0 = std::max(x0, 0);
    y0 = std::max(y0, 0);
    x1 = std::min(x1, w_);
    y1 = std::min(y1, h_);
    for (int y = y0; y < y1; ++y)
      for (int x = x0; x < x1; ++x) set(x, y, c);
  }
  // The pixels whose centres lie within `radius` of the segment (x0, y0)-(x1, y1) (continuous
  // coordinates, pixel (i, j) centred at (i + 0.5, j + 0.5)): a line `2 radius` wide with round
  // ends. Visits only a band around the segment, so long lines cost their length, not their
  // bounding box.
  void segment(double x0, double y0, double x1, double y1, double radius, Rgb c) {
    const double dx = x1 - x0, dy = y1 - y0, len2 = dx * dx + dy * dy;
    // The sample point is nudged by a hair so that a pixel centre exactly on the boundary is
    // in on one side and out on the other: a horizontal or vertical line w pixels wide then
    // covers exactly w rows or columns wherever it lies.
    constexpr double kNudge = 1e-7;
    auto inside = [&](int i, int j) {
      const double px = i + 0.5 - kNudge - x0, py = j + 0.5 - kNudge - y0;
      double t = len2 > 0 ? (px * dx + py * dy) / len2 : 0.0;
      t = std::clamp(t, 0.0, 1.0);
      const double ex = px - t * dx, ey = py - t * dy;
      return ex * ex + ey * ey <= radius * radius;
    };
    const double reach = radius + 1.0;
    const bool horizontal = std::abs(dx) >= std::abs(dy);
    // Walk the major axis; at each step test the minor-axis band around the segment.
    const double a0 = horizontal ? std::min(x0, x1) : std::min(y0, y1);
    const double a1 = horizontal ? std::max(x0, x1) : std::max(y0, y1);
    const int limit_major = horizontal ? w_ : h_, limit_minor = horizontal ? h_ : w_;
    const int m0 = std::max(0, static_cast<int>(std::floor(a0 - reach)));
    const int m1 = std::min(limit_major - 1, static_cast<int>(std::ceil(a1 + reach)));
    for (int m = m0; m <= m1; ++m) {
      // Minor coordinate of the segment's line at this major position, clamped to the segment.
      const double centre = m + 0.5;
      double t = 0;
      const double d_major = horizontal ? dx : dy, d_minor = horizontal ? dy : dx;
      const double o_major = horizontal ? x0 : y0, o_minor = horizontal ? y0 : x0;
      if (d_major != 0) t = std::clamp((centre - o_major) / d_major, 0.0, 1.0);
      const double minor = o_minor + t * d_minor;
      const double half_band = reach * 1.5 + 1.0;
      const int n0 = std::max(0, static_cast<int>(std::floor(minor - half_band)));
      const int n1 = std::min(limit_minor - 1, static_cast<int>(std::ceil(minor + half_band)));
      for (int n = n0; n <= n1; ++n) {
        const int i = horizontal ? m : n, j = horizontal ? n : m;
        if (inside(i, j)) set(i, j, c);
      }
    }
  }

  void marker(Marker kind, double cx, double cy, double r, Rgb c) {
    const int i0 = static_cast<int>(std::floor(cx - r - 1)),
              i1 = static_cast<int>(std::ceil(cx + r + 1));
    const int j0 = static_cast<int>(std::floor(cy - r - 1)),
              j1 = static_cast<int>(std::ceil(cy + r + 1));
    switch (kind) {
      case Marker::None: return;
      case Marker::Cross: {
        const double a = r * 0.85, half = std::max(1.0, r * 0.3);
        segment(cx - a, cy - a, cx + a, cy + a, half, c);
        segment(cx - a, cy + a, cx + a, cy - a, half, c);
        return;
      }
      case Marker::Circle:
      case Marker::Square:
      case Marker::Diamond: break;
    }
    for (int j = j0; j <= j1; ++j)
      for (int i = i0; i <= i1; ++i) {
        const double dx = i + 0.5 - cx, dy = j + 0.5 - cy;
        bool in = false;
        if (kind == Marker::Circle)
          in = dx * dx + dy * dy <= r * r;
        else if (kind == Marker::Square)
          in = std::abs(dx) <= r * 0.82 && std::abs(dy) <= r * 0.82;
        else
          in = std::abs(dx) + std::abs(dy) <= r * 1.25;
        if (in) set(i, j, c);
      }
  }

  // Text with its top-left corner at (x, y), each font pixel a scale x scale block.
  void text(int x, int y, const std::string& s, int scale, Rgb c) {
    for (std::size_t k = 0; k < s.size(); ++k) {
      const auto& glyph = kFont[glyph_index(s[k])];
      const int gx = x + static_cast<int>(k) * kAdvance * scale;
      for (int row = 0; row < kGlyphH; ++row)
        for (int col = 0; col < kGlyphW; ++col)
          if (glyph[row] & (1u << (kGlyphW - 1 - col)))
            fill(gx + col * scale, y + row * scale, gx + (col + 1) * scale, y + (row + 1) * scale,
                 c);
    }
  }
  // Text turned 90 degrees anticlockwise (read bottom to top), the glyphs' tops facing left:
  // its bounding box is [x, x + height) x [y_bottom - width, y_bottom).
  void text_up(int x, int y_bottom, const std::string& s, int scale, Rgb c) {
    for (std::size_t k = 0; k < s.size(); ++k) {
      const auto& glyph = kFont[glyph_index(s[k])];
      const int u0 = static_cast<int>(k) * kAdvance * scale;
      for (int row = 0; row < kGlyphH; ++row)
        for (int col = 0; col < kGlyphW; ++col)
          if (glyph[row] & (1u << (kGlyphW - 1 - col))) {
            const int u = u0 + col * scale, v = row * scale;
            fill(x + v, y_bottom - u - scale, x + v + scale, y_bottom - u, c);
          }
    }
  }

 private:
  static std::size_t glyph_index(char ch) {
    const int code = static_cast<unsigned char>(ch);
    return static_cast<std::size_t>(code >= 32 && code <= 126 ? code - 32 : '?' - 32);
  }
  int w_, h_;
  std::vector<std::uint8_t> rgb_;
};

int text_width(const std::string& s, int scale) {
  return s.empty() ? 0 : (static_cast<int>(s.size()) * kAdvance - 1) * scale;
}

// ---- Ticks ----------------------------------------------------------------------------------
struct Tick {
  double t;           // axis units (log10 of the value on a log axis)
  std::string label;  // empty: a minor tick
};

// Drops trailing zeros after a decimal point ("1.50" -> "1.5", "2.0" -> "2").
std::string trim_zeros(std::string s) {
  if (s.find('.') == std::string::npos) return s;
  while (!s.empty() && s.back() == '0') s.pop_back();
  if (!s.empty() && s.back() == '.') s.pop_back();
  return s;
}

// "1e-3", "1e+0", "1e+12".
std::string decade_label(long long k) {
  return "1e" + std::string(k < 0 ? "-" : "+") + std::to_string(k < 0 ? -k : k);
}

// A linear tick value printed with as many digits as the step needs: "0.25", "2", "10", or
// "2.5e+6" / "4e-5" when the values are very large or very small.
std::string linear_label(double v, double step, double magnitude) {
  if (std::abs(v) < step * 1e-6) return "0";
  const int step_exp = static_cast<int>(std::floor(std::log10(step) + 1e-9));
  char buf[64];
  if (magnitude >= 1e6 || magnitude < 1e-3) {
    const int v_exp = static_cast<int>(std::floor(std::log10(std::abs(v)) + 1e-9));
    const int digits = std::clamp(v_exp - step_exp, 0, 12);
    std::snprintf(buf, sizeof buf, "%.*e", digits, v);
    std::string s = buf;
    const std::size_t e = s.find('e');
    std::string mantissa = trim_zeros(s.substr(0, e));
    const int exponent = std::stoi(s.substr(e + 1));
    return mantissa + "e" + (exponent < 0 ? "-" : "+") + std::to_string(std::abs(exponent));
  }
  std::snprintf(buf, sizeof buf, "%.*f", std::max(0, -step_exp), v);
  return trim_zeros(buf);
}

// The text sizes every layout decision derives from.
struct Metrics {
  int s;            // text scale
  int glyph_h;      // 7 s
  int advance;      // 6 s
  int title_scale;  // s + 1
  int unit;         // basic padding, 4 s
  int tick_len;     // major tick length (outward)
  int label_gap;    // tick to tick label
};

// The text scale used: Chart::text_scale, lowered where the margins it needs (about 53 s + 9
// rows and 75 s columns) would take more than half of a small image, so that a small chart
// keeps a readable plot area instead of overlapping text.
Metrics metrics_for(const Chart& chart) {
  const int fit = std::max(1, std::min((chart.height / 2 - 9) / 53, chart.width / 150));
  const int s = std::min(chart.text_scale, fit);
  return {s, kGlyphH * s, kAdvance * s, s + 1, 4 * s, 2 * s + 2, 2 * s};
}

struct AxisSpec {
  bool log = false;
  double t0 = 0, t1 = 1;  // axis range in axis units
  int length = 1;         // pixels between the first and last pixel centre
  bool horizontal = true;
};

// Whether labelled ticks `step` axis units apart (labels `max_w` wide) fit along the axis.
bool ticks_fit(const AxisSpec& a, const Metrics& m, double step, int max_w, std::size_t count) {
  if (count > 11) return false;
  if (count <= 1) return true;
  const double spacing = step / (a.t1 - a.t0) * a.length;
  const double need = a.horizontal ? max_w + 2.5 * m.advance : 3.0 * m.glyph_h;
  return spacing >= need;
}

// Major (labelled) and minor ticks for the axis range, all inside [t0, t1].
std::vector<Tick> make_ticks(const AxisSpec& a, const Metrics& m, double* step_out = nullptr) {
  std::vector<Tick> ticks;
  const double span = a.t1 - a.t0;
  const double eps = span * 1e-9;
  if (!(span > 0) || !std::isfinite(span)) return ticks;
  if (a.log) {
    // One labelled tick per `stride` decades, the smallest stride whose labels fit.
    const long long k0 = static_cast<long long>(std::ceil(a.t0 - eps));
    const long long k1 = static_cast<long long>(std::floor(a.t1 + eps));
    static constexpr long long kStrides[] = {1, 2, 3, 4, 5, 10, 20, 25, 50, 100, 200, 250, 500};
    // When only a single label would fit (a tiny plot), keep the largest stride that still
    // labels two decades rather than one: a range with one label cannot be read.
    long long stride = kStrides[std::size(kStrides) - 1], two_labels = 0;
    for (long long st : kStrides) {
      std::size_t count = 0;
      int max_w = 0;
      for (long long k = k0; k <= k1; ++k)
        if (((k % st) + st) % st == 0) {
          ++count;
          max_w = std::max(max_w, text_width(decade_label(k), m.s));
        }
      if (ticks_fit(a, m, static_cast<double>(st), max_w, count)) {
        stride = count < 2 && two_labels > 0 ? two_labels : st;
        break;
      }
      if (count >= 2) two_labels = st;
    }
    const double px_per_decade = a.length / span;
    for (long long k = k0 - 1; k <= k1; ++k) {
      const bool labelled = ((k % stride) + stride) % stride == 0;
      if (k >= k0 && (labelled || px_per_decade >= 6))
        ticks.push_back({static_cast<double>(k), labelled ? decade_label(k) : std::string()});
      if (stride == 1 && px_per_decade >= 40)
        for (int f = 2; f <= 9; ++f) {
          const double t = static_cast<double>(k) + std::log10(static_cast<double>(f));
          if (t >= a.t0 - eps && t <= a.t1 + eps) ticks.push_back({t, std::string()});
        }
    }
    if (step_out) *step_out = static_cast<double>(stride);
  } else {
    // Multiples of the smallest 1, 2 or 5 x 10^e step whose labels fit.
    const double magnitude = std::max(std::abs(a.t0), std::abs(a.t1));
    int e = static_cast<int>(std::floor(std::log10(span / 50)));
    // As on log axes, a step leaving a single tick gives way to the largest with two.
    double step = 0, two_step = 0;
    std::vector<Tick> best, two_ticks;
    for (int guard = 0; guard < 60; ++guard, ++e) {
      bool found = false;
      for (double f : {1.0, 2.0, 5.0}) {
        step = f * std::pow(10.0, e);
        const double i0 = std::ceil(a.t0 / step - 1e-9), i1 = std::floor(a.t1 / step + 1e-9);
        const double count = i1 - i0 + 1;
        if (count > 100) continue;
        std::vector<Tick> candidate;
        int max_w = 0;
        for (double i = i0; i <= i1; i += 1) {
          const double v = i * step;
          candidate.push_back({v, linear_label(v, step, magnitude)});
          max_w = std::max(max_w, text_width(candidate.back().label, m.s));
        }
        if (ticks_fit(a, m, step, max_w, candidate.size())) {
          if (candidate.size() < 2 && two_step > 0) {
            best = std::move(two_ticks);
            step = two_step;
          } else {
            best = std::move(candidate);
          }
          found = true;
          break;
        }
        if (candidate.size() >= 2) {
          two_ticks = std::move(candidate);
          two_step = step;
        }
      }
      if (found) break;
    }
    ticks = std::move(best);
    if (step_out) *step_out = step;
  }
  return ticks;
}

// ---- Layout ---------------------------------------------------------------------------------
struct Layout {
  Metrics m;
  int left = 0, right = 0, top = 0, bottom = 0;  // frame columns / rows (pixel indices)
  AxisSpec x, y;
  std::vector<Tick> x_ticks, y_ticks;
  double px(double t) const { return left + 0.5 + (t - x.t0) / (x.t1 - x.t0) * (right - left); }
  double py(double t) const { return bottom + 0.5 - (t - y.t0) / (y.t1 - y.t0) * (bottom - top); }
};

// Rows above and below the plot area: they depend only on the text, never on the data.
void vertical_frame(const Chart& chart, const Metrics& m, int* top, int* bottom) {
  int t = 2 * m.unit;
  if (!chart.title.empty()) t += kGlyphH * m.title_scale + 2 * m.unit;
  int b = m.tick_len + m.label_gap + m.glyph_h + 2 * m.unit;
  if (!chart.x_label.empty()) b += m.glyph_h + m.unit + m.unit / 2;
  t = std::min(t, chart.height / 4);
  b = std::min(b, chart.height / 3);
  *top = t;
  *bottom = chart.height - 1 - b;
}

int left_margin(const Chart& chart, const Metrics& m, const std::vector<Tick>& y_ticks) {
  int widest = 0;
  for (const Tick& t : y_ticks) widest = std::max(widest, text_width(t.label, m.s));
  int l = 2 * m.unit + widest + m.label_gap + m.tick_len;
  if (!chart.y_label.empty()) l += m.glyph_h + m.unit + m.unit / 2;
  return std::min(l, chart.width / 3);
}

// The whole layout for given axis ranges (axis units). Deterministic: render() and to_pixel()
// both call it.
Layout make_layout(const Chart& chart, double xt0, double xt1, double yt0, double yt1) {
  Layout L;
  L.m = metrics_for(chart);
  vertical_frame(chart, L.m, &L.top, &L.bottom);
  L.y = {chart.log_y, yt0, yt1, std::max(1, L.bottom - L.top), false};
  L.y_ticks = make_ticks(L.y, L.m);
  L.left = left_margin(chart, L.m, L.y_ticks);
  // The right margin must hold half of the last x label; it depends on the x ticks, which
  // depend a little on the width: a first guess, then the margin the labels chosen need.
  int right_margin = 2 * L.m.unit + 3 * L.m.advance;
  for (int pass = 0; pass < 2; ++pass) {
    L.right = std::max(L.left + 10, chart.width - 1 - right_margin);
    L.x = {chart.log_x, xt0, xt1, L.right - L.left, true};
    L.x_ticks = make_ticks(L.x, L.m);
    int need = 2 * L.m.unit;
    for (const Tick& t : L.x_ticks)
      if (!t.label.empty()) {
        const double overhang = L.px(t.t) + text_width(t.label, L.m.s) / 2.0 - L.right;
        need = std::max(need, static_cast<int>(std::ceil(overhang)) + L.m.unit);
      }
    need = std::min(need, chart.width / 6);
    if (pass == 0) right_margin = need;
  }
  return L;
}

// Axis range (axis units) for the data extent [lo, hi] (axis units; lo > hi: no data).
std::pair<double, double> choose_range(double lo, double hi, bool log, int length, bool horizontal,
                                       const Metrics& m) {
  if (lo > hi) return {0.0, 1.0};  // no data: [1, 10] on a log axis, [0, 1] on a linear one
  if (log) {
    // Whole decades around the data, at least one; widened to the label stride.
    constexpr double kMinDecade = -323, kMaxDecade = 308;
    double d0 = std::floor(lo + 1e-9), d1 = std::ceil(hi - 1e-9);
    if (d1 <= d0) {
      if (hi - lo < 1e-9 && std::abs(lo - std::round(lo)) < 1e-9) {
        d0 -= 1;
        d1 += 1;
      } else {
        d1 = d0 + 1;
      }
    }
    for (int iter = 0; iter < 4; ++iter) {
      double stride = 1;
      make_ticks({true, d0, d1, length, horizontal}, m, &stride);
      const double n0 = std::floor(d0 / stride) * stride, n1 = std::ceil(d1 / stride) * stride;
      if (n0 == d0 && n1 == d1) break;
      d0 = n0;
      d1 = n1;
    }
    return {std::max(d0, kMinDecade), std::min(d1, kMaxDecade)};
  }
  // Linear: the data extent rounded out to multiples of the tick step (iterated, since rounding
  // widens the range and may call for a larger step).
  if (!std::isfinite(hi - lo)) {
    lo = std::max(lo, -std::numeric_limits<double>::max() / 4);
    hi = std::min(hi, std::numeric_limits<double>::max() / 4);
  }
  if (hi - lo <= std::max(std::abs(lo), std::abs(hi)) * 1e-12) {
    const double d = lo == 0 ? 1.0 : std::abs(lo) * 0.1;
    lo -= d;
    hi += d;
  }
  double r0 = lo, r1 = hi;
  for (int iter = 0; iter < 8; ++iter) {
    double step = 0;
    make_ticks({false, r0, r1, length, horizontal}, m, &step);
    if (!(step > 0)) break;
    const double n0 = std::floor(lo / step + 1e-9) * step, n1 = std::ceil(hi / step - 1e-9) * step;
    if (n0 == r0 && n1 == r1) break;
    r0 = n0;
    r1 = n1;
  }
  return {r0, r1};
}

// ---- Legend ---------------------------------------------------------------------------------
struct LegendBox {
  int x = 0, y = 0, w = 0, h = 0, row_h = 0, pad = 0, sample_w = 0;
};

double marker_radius(const Metrics& m) { return 1.5 * m.s + 1.5; }

// Data extents of the drawable points in axis units (infinite when there is none).
struct Extents {
  double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
};

// Data extents over the drawable points, in axis units.
Extents data_extents(const Chart& chart, RenderInfo* info) {
  Extents e;
  for (const Series& s : chart.series)
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!drawable(s.x[i], chart.log_x) || !drawable(s.y[i], chart.log_y)) {
        ++info->skipped;
        continue;
      }
      ++info->drawn;
      const double tx = to_axis(s.x[i], chart.log_x), ty = to_axis(s.y[i], chart.log_y);
      e.xlo = std::min(e.xlo, tx);
      e.xhi = std::max(e.xhi, tx);
      e.ylo = std::min(e.ylo, ty);
      e.yhi = std::max(e.yhi, ty);
    }
  return e;
}

// Grid: minor lines first, then major ones over them.
void draw_grid(Canvas& c, const Layout& L) {
  for (int pass = 0; pass < 2; ++pass) {
    const bool major = pass == 1;
    for (const Tick& t : L.x_ticks)
      if (t.label.empty() != major) {
        const int col = static_cast<int>(std::floor(L.px(t.t)));
        c.fill(col, L.top, col + 1, L.bottom + 1, major ? kGridMajor : kGridMinor);
      }
    for (const Tick& t : L.y_ticks)
      if (t.label.empty() != major) {
        const int row = static_cast<int>(std::floor(L.py(t.t)));
        c.fill(L.left, row, L.right + 1, row + 1, major ? kGridMajor : kGridMinor);
      }
  }
}

// Frame, max(1, s / 2) pixels wide, growing outward from the plot area, and outward ticks.
void draw_frame(Canvas& c, const Layout& L, const Metrics& m, int fw) {
  c.fill(L.left - fw + 1, L.top - fw + 1, L.right + fw, L.top + 1, kAxisColour);
  c.fill(L.left - fw + 1, L.bottom, L.right + fw, L.bottom + fw, kAxisColour);
  c.fill(L.left - fw + 1, L.top - fw + 1, L.left + 1, L.bottom + fw, kAxisColour);
  c.fill(L.right, L.top - fw + 1, L.right + fw, L.bottom + fw, kAxisColour);
  for (const Tick& t : L.x_ticks) {
    const int col = static_cast<int>(std::floor(L.px(t.t)));
    const int len = t.label.empty() ? m.tick_len / 2 : m.tick_len;
    c.fill(col - fw + 1, L.bottom + fw, col + 1, L.bottom + fw + len, kAxisColour);
    if (!t.label.empty())
      c.text(col - text_width(t.label, m.s) / 2, L.bottom + fw + m.tick_len + m.label_gap, t.label,
             m.s, kTextColour);
  }
  for (const Tick& t : L.y_ticks) {
    const int row = static_cast<int>(std::floor(L.py(t.t)));
    const int len = t.label.empty() ? m.tick_len / 2 : m.tick_len;
    c.fill(L.left - fw + 1 - len, row, L.left - fw + 1, row + fw, kAxisColour);
    if (!t.label.empty())
      c.text(L.left - fw + 1 - m.tick_len - m.label_gap - text_width(t.label, m.s),
             row - m.glyph_h / 2, t.label, m.s, kTextColour);
  }
}

// Pixels the series cover (for placing the legend) and each series' drawn points.
struct Drawn {
  std::vector<std::pair<double, double>> occupied;
  std::vector<std::size_t> points_in;
};

// Series: lines (broken at skipped points), then markers over them.
Drawn draw_series(Canvas& c, const Chart& chart, const Layout& L, const Metrics& m) {
  Drawn d;
  std::vector<std::pair<double, double>>& occupied = d.occupied;
  std::vector<std::size_t>& points_in = d.points_in;
  points_in.assign(chart.series.size(), 0);
  const double mr = marker_radius(m);
  for (std::size_t si = 0; si < chart.series.size(); ++si) {
    const Series& s = chart.series[si];
    const Rgb colour = series_colour(s, si);
    std::vector<std::pair<double, double>> pts;  // pixel positions; NaN marks a gap
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!drawable(s.x[i], chart.log_x) || !drawable(s.y[i], chart.log_y)) {
        pts.emplace_back(std::nan(""), std::nan(""));
        continue;
      }
      pts.emplace_back(L.px(to_axis(s.x[i], chart.log_x)), L.py(to_axis(s.y[i], chart.log_y)));
      occupied.push_back(pts.back());
      ++points_in[si];
    }
    if (s.lines)
      for (std::size_t i = 1; i < pts.size(); ++i) {
        const auto [ax, ay] = pts[i - 1];
        const auto [bx, by] = pts[i];
        if (std::isnan(ax) || std::isnan(bx)) continue;
        c.segment(ax, ay, bx, by, s.line_width / 2.0, colour);
        const double len = std::hypot(bx - ax, by - ay);
        const int n = static_cast<int>(len / 6);
        for (int k = 1; k < n; ++k)
          occupied.emplace_back(ax + (bx - ax) * k / n, ay + (by - ay) * k / n);
      }
    for (const auto& [x, y] : pts)
      if (!std::isnan(x)) c.marker(s.marker, x, y, mr, colour);
  }
  return d;
}

// Legend: one row per series (a short line with the marker, then the label), in the corner
// of the plot area that covers the fewest drawn pixels (top right on a tie).
void draw_legend(Canvas& c, const Chart& chart, const Layout& L, const Metrics& m, const Drawn& d) {
  if (chart.series.empty()) return;
  const double mr = marker_radius(m);
  const std::vector<std::pair<double, double>>& occupied = d.occupied;
  const std::vector<std::size_t>& points_in = d.points_in;
  LegendBox box;
  box.pad = m.unit;
  box.row_h = std::max(m.glyph_h, static_cast<int>(2 * mr) + 2) + 3 * m.s + 1;
  box.sample_w = 4 * m.advance;
  int widest = 0;
  for (const Series& s : chart.series) widest = std::max(widest, text_width(s.label, m.s));
  box.w = 2 * box.pad + box.sample_w + m.advance + widest;
  box.h = 2 * box.pad + static_cast<int>(chart.series.size()) * box.row_h - 3 * m.s - 1;
  const int inset = m.unit * 2;
  const int xl = L.left + inset, xr = L.right - inset - box.w;
  const int xc = (L.left + L.right - box.w) / 2;
  const int yt = L.top + inset, yb = L.bottom - inset - box.h;
  const int ym = (L.top + L.bottom - box.h) / 2;
  const std::pair<int, int> candidates[] = {{xr, yt}, {xl, yt}, {xr, yb}, {xl, yb},
                                            {xc, yt}, {xc, yb}, {xr, ym}, {xl, ym}};
  std::size_t best = std::numeric_limits<std::size_t>::max();
  for (const auto& [cx, cy] : candidates) {
    std::size_t hits = 0;
    for (const auto& [px, py] : occupied)
      if (px >= cx - mr && px <= cx + box.w + mr && py >= cy - mr && py <= cy + box.h + mr) ++hits;
    if (hits < best) {
      best = hits;
      box.x = cx;
      box.y = cy;
    }
  }
  // Too many series for the plot area: keep the box on the image, at the top right.
  if (box.w > L.right - L.left - 2 * inset) box.x = std::max(0, chart.width - 1 - box.w);
  if (box.h > L.bottom - L.top - 2 * inset) box.y = std::max(0, L.top);

  c.fill(box.x, box.y, box.x + box.w, box.y + box.h, kLegendBorder);
  c.fill(box.x + 1, box.y + 1, box.x + box.w - 1, box.y + box.h - 1, kBackground);
  for (std::size_t si = 0; si < chart.series.size(); ++si) {
    const Series& s = chart.series[si];
    const Rgb colour = series_colour(s, si);
    const int row_top = box.y + box.pad + static_cast<int>(si) * box.row_h;
    const double cy = row_top + m.glyph_h / 2.0;
    const double x0 = box.x + box.pad, x1 = x0 + box.sample_w;
    // A single point has no line to show: its sample is the marker alone.
    if (s.lines && !(points_in[si] == 1 && s.marker != Marker::None))
      c.segment(x0, cy, x1, cy, s.line_width / 2.0, colour);
    c.marker(s.marker, (x0 + x1) / 2, cy, mr, colour);
    c.text(static_cast<int>(x1) + m.advance, row_top, s.label, m.s, kTextColour);
  }
}

// Title, centred over the plot area; axis labels centred on their axes.
void draw_titles(Canvas& c, const Chart& chart, const Layout& L, const Metrics& m, int fw) {
  if (!chart.title.empty()) {
    const int w = text_width(chart.title, m.title_scale);
    int x = (L.left + L.right) / 2 - w / 2;
    if (x < 0 || x + w > chart.width)
      x = std::max(0, (chart.width - w) / 2);  // centre on the image
    c.text(x, 2 * m.unit, chart.title, m.title_scale, kTextColour);
  }
  if (!chart.x_label.empty()) {
    const int w = text_width(chart.x_label, m.s);
    const int y = L.bottom + fw + m.tick_len + m.label_gap + m.glyph_h + m.unit + m.unit / 2;
    c.text(std::max(0, (L.left + L.right) / 2 - w / 2), y, chart.x_label, m.s, kTextColour);
  }
  if (!chart.y_label.empty()) {
    const int w = text_width(chart.y_label, m.s);
    c.text_up(m.unit + m.unit / 2, std::min(chart.height, (L.top + L.bottom) / 2 + w / 2),
              chart.y_label, m.s, kTextColour);
  }
}

}  // namespace

Image render(const Chart& chart, RenderInfo* info_out) {
  validate(chart);
  const Metrics m = metrics_for(chart);
  RenderInfo info;

  const Extents e = data_extents(chart, &info);
  const double xlo = e.xlo, xhi = e.xhi, ylo = e.ylo, yhi = e.yhi;

  // Ranges: y first (the plot height does not depend on ticks), then x with the width left
  // once the y labels are known.
  int top = 0, bottom = 0;
  vertical_frame(chart, m, &top, &bottom);
  const auto [yt0, yt1] = choose_range(ylo, yhi, chart.log_y, std::max(1, bottom - top), false, m);
  const int left = left_margin(
      chart, m, make_ticks({chart.log_y, yt0, yt1, std::max(1, bottom - top), false}, m));
  const int approx_w = std::max(10, chart.width - 1 - (2 * m.unit + 3 * m.advance) - left);
  const auto [xt0, xt1] = choose_range(xlo, xhi, chart.log_x, approx_w, true, m);
  const Layout L = make_layout(chart, xt0, xt1, yt0, yt1);
  info.x_min = chart.log_x ? std::pow(10.0, xt0) : xt0;
  info.x_max = chart.log_x ? std::pow(10.0, xt1) : xt1;
  info.y_min = chart.log_y ? std::pow(10.0, yt0) : yt0;
  info.y_max = chart.log_y ? std::pow(10.0, yt1) : yt1;

  Canvas c(chart.width, chart.height);

  draw_grid(c, L);
  // The frame is max(1, s / 2) pixels wide.
  const int fw = std::max(1, m.s / 2);
  draw_frame(c, L, m, fw);
  const Drawn drawn = draw_series(c, chart, L, m);
  draw_legend(c, chart, L, m, drawn);
  draw_titles(c, chart, L, m, fw);

  if (info_out) *info_out = info;
  Image image;
  image.width = chart.width;
  image.height = chart.height;
  image.rgb = c.take();
  return image;
}

bool to_pixel(const Chart& chart, const RenderInfo& info, double x, double y, double* px,
              double* py) {
  PRT_CHECK(px != nullptr && py != nullptr);
  validate(chart);
  if (!drawable(x, chart.log_x) || !drawable(y, chart.log_y)) return false;
  if (!drawable(info.x_min, chart.log_x) || !drawable(info.x_max, chart.log_x) ||
      !drawable(info.y_min, chart.log_y) || !drawable(info.y_max, chart.log_y))
    return false;
  const double xt0 = to_axis(info.x_min, chart.log_x), xt1 = to_axis(info.x_max, chart.log_x);
  const double yt0 = to_axis(info.y_min, chart.log_y), yt1 = to_axis(info.y_max, chart.log_y);
  if (!(xt1 > xt0) || !(yt1 > yt0)) return false;
  const double tx = to_axis(x, chart.log_x), ty = to_axis(y, chart.log_y);
  const double ex = (xt1 - xt0) * 1e-9, ey = (yt1 - yt0) * 1e-9;
  if (tx < xt0 - ex || tx > xt1 + ex || ty < yt0 - ey || ty > yt1 + ey) return false;
  const Layout L = make_layout(chart, xt0, xt1, yt0, yt1);
  *px = L.px(tx);
  *py = L.py(ty);
  return true;
}

void write_png(const std::string& path, const Chart& chart, RenderInfo* info) {
  const Image image = render(chart, info);
  write_png_rgb8(path, image.width, image.height, image.rgb);
}

std::vector<std::size_t> pareto_front(const std::vector<double>& x, const std::vector<double>& y) {
  if (x.size() != y.size())
    throw InternalError("pareto_front: " + std::to_string(x.size()) + " x values and " +
                        std::to_string(y.size()) + " y values");
  std::vector<std::size_t> order;
  for (std::size_t i = 0; i < x.size(); ++i)
    if (std::isfinite(x[i]) && std::isfinite(y[i])) order.push_back(i);
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (x[a] != x[b]) return x[a] < x[b];
    if (y[a] != y[b]) return y[a] < y[b];
    return a < b;
  });
  // Sweep groups of equal x in increasing x. Within a group only the points at the group's
  // smallest y can survive (a same-x point with smaller y dominates the rest); they survive when
  // every point of smaller x has a larger y (equal y at smaller x dominates too).
  std::vector<std::size_t> front;
  double best_y = std::numeric_limits<double>::infinity();  // min y over smaller x
  for (std::size_t g = 0; g < order.size();) {
    std::size_t end = g;
    while (end < order.size() && x[order[end]] == x[order[g]]) ++end;
    const double group_min = y[order[g]];
    if (group_min < best_y)
      for (std::size_t k = g; k < end && y[order[k]] == group_min; ++k) front.push_back(order[k]);
    best_y = std::min(best_y, group_min);
    g = end;
  }
  return front;
}

}  // namespace prt::plot
