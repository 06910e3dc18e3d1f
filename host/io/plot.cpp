// Line and scatter charts as PNG: see host/io/plot.h.
//
// Drawing is cairo's (an RGB image surface): anti-aliased lines and markers, and text in the
// "DejaVu Sans" face through cairo's toy text API. Cairo rather than PLplot: a small, widely
// packaged and maintained library whose anti-aliasing and text extents cover everything these
// charts need, drawing into memory we own, without PLplot's output drivers, its global plotting
// state (one current stream, not thread-safe) or its own layout rules that the tests could not
// predict.
//
// Layout (pixels): the plot area's frame occupies columns [left, right] and rows [top, bottom];
// a data point maps linearly (in log10 units on a log axis) onto the pixel centres, so x_min lies
// at the centre of column `left` and y_max at the centre of row `top`. The legend sits to the
// right of the plot area, which shrinks to make room for it. The margins come from the text
// extents (title, axis labels, tick labels, legend labels) measured with cairo; they depend only
// on the axis ranges and the chart, so to_pixel() recomputes exactly the layout render() drew.
#include "host/io/plot.h"

#include <cairo.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <memory>
#include <numbers>
#include <string>
#include <utility>
#include <vector>

#include "host/io/image_io.h"
#include "host/core/error.h"

namespace prt::plot {
namespace {

using Rgb = std::array<std::uint8_t, 3>;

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
    if (!s.point_labels.empty() && s.point_labels.size() != s.x.size())
      throw InternalError("plot: series '" + s.label + "' has " + std::to_string(s.x.size()) +
                          " points and " + std::to_string(s.point_labels.size()) + " point labels");
    if (s.line_width < 1 || s.line_width > kMaxLineWidth)
      throw InputError("plot", "series '" + s.label + "': line width " +
                                   std::to_string(s.line_width) + " is outside [1, " +
                                   std::to_string(kMaxLineWidth) + "]");
  }
}

bool drawable(double v, bool log) { return std::isfinite(v) && (!log || v > 0); }
double to_axis(double v, bool log) { return log ? std::log10(v) : v; }

// ---- Text -----------------------------------------------------------------------------------
constexpr const char* kFontFace = "DejaVu Sans";
constexpr double kFontPx = 7.0;            // text size at text_scale 1 (pixels per em)
constexpr double kTitleFactor = 1.35;      // the title's size over the other text's
constexpr double kPointLabelFactor = 0.8;  // a point label's size over the tick labels'

// Sets the face and the options every text call uses: grey-level anti-aliasing, no hinting (so
// extents scale with the size and do not depend on the position).
void set_font(cairo_t* cr, double size) {
  cairo_select_font_face(cr, kFontFace, CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, size);
  cairo_font_options_t* opts = cairo_font_options_create();
  cairo_font_options_set_antialias(opts, CAIRO_ANTIALIAS_GRAY);
  cairo_font_options_set_hint_style(opts, CAIRO_HINT_STYLE_NONE);
  cairo_font_options_set_hint_metrics(opts, CAIRO_HINT_METRICS_OFF);
  cairo_set_font_options(cr, opts);
  cairo_font_options_destroy(opts);
}

// A cairo context on a 1 x 1 surface for measuring text, one per thread.
class Measure {
 public:
  Measure()
      : surface_(cairo_image_surface_create(CAIRO_FORMAT_RGB24, 1, 1)),
        cr_(cairo_create(surface_)) {
    if (cairo_status(cr_) != CAIRO_STATUS_SUCCESS)
      throw InternalError(std::string("plot: cairo: ") + cairo_status_to_string(cairo_status(cr_)));
  }
  ~Measure() {
    cairo_destroy(cr_);
    cairo_surface_destroy(surface_);
  }
  Measure(const Measure&) = delete;
  Measure& operator=(const Measure&) = delete;
  cairo_t* get() { return cr_; }

 private:
  cairo_surface_t* surface_;
  cairo_t* cr_;
};

cairo_t* measure_context() {
  thread_local Measure m;
  return m.get();
}

// Advance width of `s` at `size` pixels per em, rounded up to whole pixels.
int text_width(const std::string& s, double size) {
  if (s.empty()) return 0;
  cairo_t* cr = measure_context();
  set_font(cr, size);
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  return static_cast<int>(std::ceil(e.x_advance));
}

// Ascent and descent of the face at `size` (pixels).
std::pair<double, double> font_extents(double size) {
  cairo_t* cr = measure_context();
  set_font(cr, size);
  cairo_font_extents_t e;
  cairo_font_extents(cr, &e);
  return {e.ascent, e.descent};
}

// ---- Canvas ---------------------------------------------------------------------------------
// A cairo image surface with the drawing primitives of the chart; pixel (i, j) covers
// [i, i + 1) x [j, j + 1) in cairo's coordinates, so its centre is (i + 0.5, j + 0.5).
class Canvas {
 public:
  Canvas(int width, int height)
      : w_(width),
        h_(height),
        surface_(cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height)),
        cr_(cairo_create(surface_)) {
    if (cairo_status(cr_) != CAIRO_STATUS_SUCCESS) {
      const std::string why = cairo_status_to_string(cairo_status(cr_));
      release();
      throw InternalError("plot: cairo surface " + std::to_string(width) + " x " +
                          std::to_string(height) + ": " + why);
    }
    fill(0, 0, width, height, kBackground);
  }
  ~Canvas() { release(); }
  Canvas(const Canvas&) = delete;
  Canvas& operator=(const Canvas&) = delete;

  // Copies an RGB image of the canvas's size onto it.
  void load(const std::vector<std::uint8_t>& rgb) {
    cairo_surface_flush(surface_);
    unsigned char* data = cairo_image_surface_get_data(surface_);
    const int stride = cairo_image_surface_get_stride(surface_);
    for (int y = 0; y < h_; ++y) {
      auto* row = reinterpret_cast<std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
      for (int x = 0; x < w_; ++x) {
        const std::uint8_t* p = &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) +
                                      static_cast<std::size_t>(x)) *
                                     3];
        row[x] = std::uint32_t{p[0]} << 16 | std::uint32_t{p[1]} << 8 | std::uint32_t{p[2]};
      }
    }
    cairo_surface_mark_dirty(surface_);
  }

  // The pixels as RGB bytes, row 0 at the top.
  std::vector<std::uint8_t> take() {
    cairo_surface_flush(surface_);
    const unsigned char* data = cairo_image_surface_get_data(surface_);
    const int stride = cairo_image_surface_get_stride(surface_);
    std::vector<std::uint8_t> rgb(static_cast<std::size_t>(w_) * static_cast<std::size_t>(h_) * 3);
    for (int y = 0; y < h_; ++y) {
      const auto* row =
          reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(y) * stride);
      for (int x = 0; x < w_; ++x) {
        const std::uint32_t p = row[x];  // 0x00RRGGBB
        std::uint8_t* o = &rgb[(static_cast<std::size_t>(y) * static_cast<std::size_t>(w_) +
                                static_cast<std::size_t>(x)) *
                               3];
        o[0] = static_cast<std::uint8_t>(p >> 16);
        o[1] = static_cast<std::uint8_t>(p >> 8);
        o[2] = static_cast<std::uint8_t>(p);
      }
    }
    return rgb;
  }

  // Pixels [x0, x1) x [y0, y1), clipped to the image (whole pixels: no anti-aliasing needed).
  void fill(int x0, int y0, int x1, int y1, Rgb c) {
    if (x1 <= x0 || y1 <= y0) return;
    colour(c);
    cairo_rectangle(cr_, x0, y0, x1 - x0, y1 - y0);
    cairo_fill(cr_);
  }
  // A one-pixel rectangle outline around [x0, x1) x [y0, y1) (its inner edge on the box).
  void outline(int x0, int y0, int x1, int y1, Rgb c) {
    fill(x0, y0, x1, y0 + 1, c);
    fill(x0, y1 - 1, x1, y1, c);
    fill(x0, y0, x0 + 1, y1, c);
    fill(x1 - 1, y0, x1, y1, c);
  }
  // A polyline `width` pixels wide with round joins and ends.
  void polyline(const std::vector<std::pair<double, double>>& pts, double width, Rgb c) {
    if (pts.size() < 2) return;
    colour(c);
    cairo_set_line_width(cr_, width);
    cairo_set_line_cap(cr_, CAIRO_LINE_CAP_ROUND);
    cairo_set_line_join(cr_, CAIRO_LINE_JOIN_ROUND);
    cairo_move_to(cr_, pts[0].first, pts[0].second);
    for (std::size_t i = 1; i < pts.size(); ++i) cairo_line_to(cr_, pts[i].first, pts[i].second);
    cairo_stroke(cr_);
  }

  // A filled marker of radius `r` centred at (cx, cy) (a cross: two strokes).
  void marker(Marker kind, double cx, double cy, double r, Rgb c) {
    colour(c);
    switch (kind) {
      case Marker::None: return;
      case Marker::Cross: {
        const double a = r * 0.85;
        cairo_set_line_width(cr_, 2 * std::max(1.0, r * 0.3));
        cairo_set_line_cap(cr_, CAIRO_LINE_CAP_ROUND);
        cairo_move_to(cr_, cx - a, cy - a);
        cairo_line_to(cr_, cx + a, cy + a);
        cairo_move_to(cr_, cx - a, cy + a);
        cairo_line_to(cr_, cx + a, cy - a);
        cairo_stroke(cr_);
        return;
      }
      case Marker::Circle: cairo_arc(cr_, cx, cy, r, 0, 2 * std::numbers::pi); break;
      case Marker::Square: {
        const double h = r * 0.82;
        cairo_rectangle(cr_, cx - h, cy - h, 2 * h, 2 * h);
        break;
      }
      case Marker::Diamond: {
        const double d = r * 1.25;
        cairo_move_to(cr_, cx, cy - d);
        cairo_line_to(cr_, cx + d, cy);
        cairo_line_to(cr_, cx, cy + d);
        cairo_line_to(cr_, cx - d, cy);
        cairo_close_path(cr_);
        break;
      }
    }
    cairo_fill(cr_);
  }

  // Text at `size` pixels per em with its top-left corner at (x, y) (the top: the face's ascent
  // above the baseline); clipped to [x, clip_right) when clip_right > x.
  void text(double x, double y, const std::string& s, double size, Rgb c, double clip_right = 0) {
    if (s.empty()) return;
    cairo_save(cr_);
    if (clip_right > x) {
      cairo_rectangle(cr_, x, 0, clip_right - x, h_);
      cairo_clip(cr_);
    }
    set_font(cr_, size);
    cairo_font_extents_t fe;
    cairo_font_extents(cr_, &fe);
    colour(c);
    cairo_move_to(cr_, x, y + fe.ascent);
    cairo_show_text(cr_, s.c_str());
    cairo_restore(cr_);
  }
  // Text turned 90 degrees anticlockwise (read bottom to top), the glyphs' tops facing left:
  // its bounding box is [x, x + height) x [y_bottom - width, y_bottom).
  void text_up(double x, double y_bottom, const std::string& s, double size, Rgb c) {
    if (s.empty()) return;
    cairo_save(cr_);
    set_font(cr_, size);
    cairo_font_extents_t fe;
    cairo_font_extents(cr_, &fe);
    colour(c);
    cairo_translate(cr_, x + fe.ascent, y_bottom);
    cairo_rotate(cr_, -std::numbers::pi / 2);
    cairo_move_to(cr_, 0, 0);
    cairo_show_text(cr_, s.c_str());
    cairo_restore(cr_);
  }

 private:
  void colour(Rgb c) { cairo_set_source_rgb(cr_, c[0] / 255.0, c[1] / 255.0, c[2] / 255.0); }
  void release() {
    if (cr_) cairo_destroy(cr_);
    if (surface_) cairo_surface_destroy(surface_);
    cr_ = nullptr;
    surface_ = nullptr;
  }
  int w_, h_;
  cairo_surface_t* surface_;
  cairo_t* cr_;
};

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

// The text sizes every layout decision derives from.
struct Metrics {
  int s;              // text scale
  double font;        // tick, axis and legend labels: kFontPx s pixels per em
  double title_font;  // the title: kTitleFactor font
  double point_font;  // point labels: kPointLabelFactor font
  double ascent;      // the face's ascent at `font`
  int glyph_h;        // one text line at `font`: ascent + descent, whole pixels
  int title_h;        // one text line at `title_font`
  int advance;        // an average character's width at `font` (0.6 em), whole pixels
  int unit;           // basic padding, 4 s
  int tick_len;       // major tick length (outward)
  int label_gap;      // tick to tick label
};

// The text scale used: Chart::text_scale, lowered where the margins it needs (about 53 s + 9
// rows and 75 s columns) would take more than half of a small image, so that a small chart
// keeps a readable plot area instead of overlapping text.
Metrics metrics_for(const Chart& chart) {
  const int fit = std::max(1, std::min((chart.height / 2 - 9) / 53, chart.width / 150));
  const int s = std::min(chart.text_scale, fit);
  Metrics m{};
  m.s = s;
  m.font = kFontPx * s;
  m.title_font = kTitleFactor * m.font;
  m.point_font = kPointLabelFactor * m.font;
  const auto [asc, desc] = font_extents(m.font);
  const auto [tasc, tdesc] = font_extents(m.title_font);
  m.ascent = asc;
  m.glyph_h = static_cast<int>(std::ceil(asc + desc));
  m.title_h = static_cast<int>(std::ceil(tasc + tdesc));
  m.advance = static_cast<int>(std::ceil(0.6 * m.font));
  m.unit = 4 * s;
  m.tick_len = 2 * s + 2;
  m.label_gap = 2 * s;
  return m;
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
          max_w = std::max(max_w, text_width(decade_label(k), m.font));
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
          max_w = std::max(max_w, text_width(candidate.back().label, m.font));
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
struct Box {
  int x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // pixels [x0, x1) x [y0, y1)
};

// The legend's size: one entry per series (a line sample with the marker, then the label,
// word-wrapped onto more lines where it is wider than the legend may be).
struct LegendSize {
  int w = 0, h = 0, row_h = 0, line_h = 0, pad = 0, sample_w = 0;
  std::vector<std::vector<std::string>> lines;  // each series' label, wrapped
  std::vector<int> row_top;                     // each entry's top, from the box's top
};

double marker_radius(const Metrics& m) { return 1.5 * m.s + 1.5; }

// At most this fraction of the image's width goes to the legend; longer labels are wrapped.
constexpr double kMaxLegendFraction = 0.3;

// `text` broken at spaces into lines at most `width` pixels wide (a single word wider than
// that keeps its own line, clipped when drawn).
std::vector<std::string> wrap(const std::string& text, int width, double size) {
  std::vector<std::string> lines;
  std::string line, word;
  const auto flush_word = [&] {
    if (word.empty()) return;
    const std::string joined = line.empty() ? word : line + " " + word;
    if (line.empty() || text_width(joined, size) <= width) {
      line = joined;
    } else {
      lines.push_back(line);
      line = word;
    }
    word.clear();
  };
  for (char ch : text) {
    if (ch == ' ')
      flush_word();
    else
      word += ch;
  }
  flush_word();
  if (!line.empty() || lines.empty()) lines.push_back(line);
  return lines;
}

LegendSize legend_size(const Chart& chart, const Metrics& m) {
  LegendSize l;
  if (chart.series.empty()) return l;
  l.pad = m.unit;
  l.line_h = m.glyph_h + m.s;
  l.row_h = std::max(m.glyph_h, static_cast<int>(2 * marker_radius(m)) + 2) + 2 * m.s + 1;
  l.sample_w = 4 * m.advance;
  const int fixed = 2 * l.pad + l.sample_w + m.advance;
  const int max_label =
      std::max(m.advance, static_cast<int>(kMaxLegendFraction * chart.width) - fixed);
  int widest = 0, y = l.pad;
  for (const Series& s : chart.series) {
    l.lines.push_back(wrap(s.label, max_label, m.font));
    for (const std::string& line : l.lines.back())
      widest = std::max(widest, std::min(max_label, text_width(line, m.font)));
    l.row_top.push_back(y);
    y += std::max(l.row_h, static_cast<int>(l.lines.back().size()) * l.line_h + 2 * m.s + 1);
  }
  l.w = fixed + widest;
  l.h = y + l.pad - 2 * m.s - 1;
  return l;
}

// Columns right of the plot area that the legend needs (its width and the gaps either side).
int legend_margin(const Chart& chart, const Metrics& m) {
  const LegendSize l = legend_size(chart, m);
  return l.w == 0 ? 0 : l.w + 3 * m.unit;
}

struct Layout {
  Metrics m;
  int left = 0, right = 0, top = 0, bottom = 0;  // frame columns / rows (pixel indices)
  AxisSpec x, y;
  std::vector<Tick> x_ticks, y_ticks;
  LegendSize legend;
  Box legend_box;  // empty when there is no series
  double px(double t) const { return left + 0.5 + (t - x.t0) / (x.t1 - x.t0) * (right - left); }
  double py(double t) const { return bottom + 0.5 - (t - y.t0) / (y.t1 - y.t0) * (bottom - top); }
};

// Rows above and below the plot area: they depend only on the text, never on the data.
void vertical_frame(const Chart& chart, const Metrics& m, int* top, int* bottom) {
  int t = 2 * m.unit;
  if (!chart.title.empty()) t += m.title_h + 2 * m.unit;
  int b = m.tick_len + m.label_gap + m.glyph_h + 2 * m.unit;
  if (!chart.x_label.empty()) b += m.glyph_h + m.unit + m.unit / 2;
  t = std::min(t, chart.height / 4);
  b = std::min(b, chart.height / 3);
  *top = t;
  *bottom = chart.height - 1 - b;
}

int left_margin(const Chart& chart, const Metrics& m, const std::vector<Tick>& y_ticks) {
  int widest = 0;
  for (const Tick& t : y_ticks) widest = std::max(widest, text_width(t.label, m.font));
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
  L.legend = legend_size(chart, L.m);
  const int legend_cols = legend_margin(chart, L.m);
  // The right margin must hold half of the last x label (and the legend); the label depends on
  // the x ticks, which depend a little on the width: a first guess, then the margin they need.
  int right_margin = std::max(2 * L.m.unit + 3 * L.m.advance, legend_cols);
  for (int pass = 0; pass < 2; ++pass) {
    L.right = std::max(L.left + 10, chart.width - 1 - right_margin);
    L.x = {chart.log_x, xt0, xt1, L.right - L.left, true};
    L.x_ticks = make_ticks(L.x, L.m);
    int need = 2 * L.m.unit;
    for (const Tick& t : L.x_ticks)
      if (!t.label.empty()) {
        const double overhang = L.px(t.t) + text_width(t.label, L.m.font) / 2.0 - L.right;
        need = std::max(need, static_cast<int>(std::ceil(overhang)) + L.m.unit);
      }
    need = std::max(std::min(need, chart.width / 6), legend_cols);
    if (pass == 0) right_margin = need;
  }
  if (L.legend.w > 0) {
    const int x0 = std::min(L.right + 2 * L.m.unit, std::max(0, chart.width - L.legend.w));
    L.legend_box = {x0, L.top, x0 + L.legend.w, std::min(chart.height, L.top + L.legend.h)};
  }
  return L;
}

// Fraction of the data's span added on each side of a linear axis.
constexpr double kLinearMargin = 0.04;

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
  // Linear: the data extent and a small margin either side (0 is not forced in).
  if (!std::isfinite(hi - lo)) {
    lo = std::max(lo, -std::numeric_limits<double>::max() / 4);
    hi = std::min(hi, std::numeric_limits<double>::max() / 4);
  }
  if (hi - lo <= std::max(std::abs(lo), std::abs(hi)) * 1e-12) {
    const double d = lo == 0 ? 1.0 : std::abs(lo) * 0.1;
    return {lo - d, hi + d};
  }
  const double pad = (hi - lo) * kLinearMargin;
  return {lo - pad, hi + pad};
}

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
      c.text(col + 0.5 - text_width(t.label, m.font) / 2.0,
             L.bottom + fw + m.tick_len + m.label_gap, t.label, m.font, kTextColour);
  }
  for (const Tick& t : L.y_ticks) {
    const int row = static_cast<int>(std::floor(L.py(t.t)));
    const int len = t.label.empty() ? m.tick_len / 2 : m.tick_len;
    c.fill(L.left - fw + 1 - len, row, L.left - fw + 1, row + fw, kAxisColour);
    if (!t.label.empty())
      c.text(L.left - fw + 1 - m.tick_len - m.label_gap - text_width(t.label, m.font),
             row + 0.5 - m.glyph_h / 2.0, t.label, m.font, kTextColour);
  }
}

// Points drawn per series (the legend shows a single point's series without its line).
std::vector<std::size_t> draw_series(Canvas& c, const Chart& chart, const Layout& L,
                                     const Metrics& m) {
  std::vector<std::size_t> points_in(chart.series.size(), 0);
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
      ++points_in[si];
    }
    if (s.lines) {
      // One polyline per run of drawable points: a skipped point breaks the line.
      std::vector<std::pair<double, double>> run;
      for (std::size_t i = 0; i <= pts.size(); ++i) {
        if (i == pts.size() || std::isnan(pts[i].first)) {
          c.polyline(run, s.line_width, colour);
          run.clear();
        } else {
          run.push_back(pts[i]);
        }
      }
    }
    for (const auto& [x, y] : pts)
      if (!std::isnan(x)) c.marker(s.marker, x, y, mr, colour);
    // Point labels: small, above and to the right of the marker.
    if (!s.point_labels.empty())
      for (std::size_t i = 0; i < pts.size(); ++i)
        if (!std::isnan(pts[i].first) && !s.point_labels[i].empty())
          c.text(pts[i].first + mr + m.s, pts[i].second - mr - m.point_font, s.point_labels[i],
                 m.point_font, kTextColour);
  }
  return points_in;
}

// Legend: one row per series (a short line with the marker, then the label) in a box to the
// right of the plot area, so it never covers a point.
void draw_legend(Canvas& c, const Chart& chart, const Layout& L, const Metrics& m,
                 const std::vector<std::size_t>& points_in) {
  if (chart.series.empty()) return;
  const double mr = marker_radius(m);
  const LegendSize& l = L.legend;
  const Box& b = L.legend_box;
  c.fill(b.x0, b.y0, b.x1, b.y1, kBackground);
  c.outline(b.x0, b.y0, b.x1, b.y1, kLegendBorder);
  for (std::size_t si = 0; si < chart.series.size(); ++si) {
    const Series& s = chart.series[si];
    const Rgb colour = series_colour(s, si);
    const int row_top = b.y0 + l.row_top[si];
    const double cy = row_top + m.glyph_h / 2.0;
    const double x0 = b.x0 + l.pad, x1 = x0 + l.sample_w;
    // A single point has no line to show: its sample is the marker alone.
    if (s.lines && !(points_in[si] == 1 && s.marker != Marker::None))
      c.polyline({{x0, cy}, {x1, cy}}, s.line_width, colour);
    c.marker(s.marker, (x0 + x1) / 2, cy, mr, colour);
    for (std::size_t k = 0; k < l.lines[si].size(); ++k)
      c.text(x1 + m.advance, row_top + static_cast<int>(k) * l.line_h, l.lines[si][k], m.font,
             kTextColour, b.x1 - l.pad / 2);
  }
}

// Title, centred over the plot area; axis labels centred on their axes.
void draw_titles(Canvas& c, const Chart& chart, const Layout& L, const Metrics& m, int fw) {
  if (!chart.title.empty()) {
    const int w = text_width(chart.title, m.title_font);
    int x = (L.left + L.right) / 2 - w / 2;
    if (x < 0 || x + w > chart.width)
      x = std::max(0, (chart.width - w) / 2);  // centre on the image
    c.text(x, 2 * m.unit, chart.title, m.title_font, kTextColour);
  }
  if (!chart.x_label.empty()) {
    const int w = text_width(chart.x_label, m.font);
    const int y = L.bottom + fw + m.tick_len + m.label_gap + m.glyph_h + m.unit + m.unit / 2;
    c.text(std::max(0, (L.left + L.right) / 2 - w / 2), y, chart.x_label, m.font, kTextColour);
  }
  if (!chart.y_label.empty()) {
    const int w = text_width(chart.y_label, m.font);
    c.text_up(m.unit + m.unit / 2, std::min(chart.height, (L.top + L.bottom) / 2 + w / 2),
              chart.y_label, m.font, kTextColour);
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
  const int approx_w = std::max(
      10, chart.width - 1 - std::max(2 * m.unit + 3 * m.advance, legend_margin(chart, m)) - left);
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
  const std::vector<std::size_t> points_in = draw_series(c, chart, L, m);
  draw_legend(c, chart, L, m, points_in);
  draw_titles(c, chart, L, m, fw);
  info.plot_area = {L.left, L.top, L.right + 1, L.bottom + 1};
  info.legend = {L.legend_box.x0, L.legend_box.y0, L.legend_box.x1, L.legend_box.y1};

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

ColourBarInfo draw_colour_bar(Image& image, const ColourBar& bar) {
  constexpr int kMinImage = 64;
  if (image.width < kMinImage || image.height < kMinImage ||
      image.rgb.size() !=
          static_cast<std::size_t>(image.width) * static_cast<std::size_t>(image.height) * 3)
    throw InputError("plot", "colour bar: image " + std::to_string(image.width) + " x " +
                                 std::to_string(image.height) + " with " +
                                 std::to_string(image.rgb.size()) +
                                 " bytes is not an RGB image of at least 64 x 64");
  if (!std::isfinite(bar.lo) || !std::isfinite(bar.hi) || !(bar.lo < bar.hi))
    throw InputError("plot", "colour bar: decade range [" + std::to_string(bar.lo) + ", " +
                                 std::to_string(bar.hi) + "] is empty or not finite");
  if (bar.text_scale < 1 || bar.text_scale > 4)
    throw InputError(
        "plot", "colour bar: text scale " + std::to_string(bar.text_scale) + " is outside [1, 4]");
  if (!bar.palette) throw InputError("plot", "colour bar: no palette");
  // The text scale, lowered so that the panel takes at most a quarter of the width.
  int s = bar.text_scale;
  const auto panel_width = [&](int scale, double font) {
    int widest = text_width(bar.title, font);
    for (long long k = static_cast<long long>(std::ceil(bar.lo - 1e-9));
         k <= static_cast<long long>(std::floor(bar.hi + 1e-9)); ++k)
      widest = std::max(
          widest, 3 * 4 * scale + 2 * scale + 2 + 2 * scale + text_width(decade_label(k), font));
    return widest + 2 * 4 * scale;
  };
  while (s > 1 && panel_width(s, kFontPx * s) > image.width / 4) --s;
  const double font = kFontPx * s;
  const int unit = 4 * s, bar_w = 3 * unit, tick = 2 * s + 2, gap = 2 * s;
  const auto [ascent, descent] = font_extents(font);
  const int line_h = static_cast<int>(std::ceil(ascent + descent));
  ColourBarInfo info;
  const int pw = std::min(panel_width(s, font), image.width / 2);
  const int title_rows = bar.title.empty() ? 0 : line_h + unit;
  const int bar_h = std::max(8, image.height * 3 / 5 - title_rows);
  const int ph = std::min(image.height, bar_h + title_rows + line_h + 2 * unit);
  info.panel = {image.width - unit - pw, (image.height - ph) / 2, image.width - unit,
                (image.height - ph) / 2 + ph};
  info.bar = {info.panel.x0 + unit, info.panel.y0 + unit / 2 + line_h / 2 + title_rows, 0, 0};
  info.bar.x1 = info.bar.x0 + bar_w;
  info.bar.y1 = std::min(info.panel.y1 - line_h / 2, info.bar.y0 + bar_h);

  Canvas c(image.width, image.height);
  c.load(image.rgb);
  c.fill(info.panel.x0, info.panel.y0, info.panel.x1, info.panel.y1, kBackground);
  c.outline(info.panel.x0, info.panel.y0, info.panel.x1, info.panel.y1, kLegendBorder);
  const int rows = info.bar.y1 - info.bar.y0;
  for (int r = 0; r < rows; ++r) {
    const double t = rows > 1 ? 1.0 - static_cast<double>(r) / (rows - 1) : 1.0;
    float rgb[3];
    bar.palette(t, rgb);
    Rgb colour;
    for (int k = 0; k < 3; ++k)
      colour[static_cast<std::size_t>(k)] =
          static_cast<std::uint8_t>(std::lround(std::clamp(rgb[k], 0.0f, 1.0f) * 255.0f));
    c.fill(info.bar.x0, info.bar.y0 + r, info.bar.x1, info.bar.y0 + r + 1, colour);
  }
  c.outline(info.bar.x0 - 1, info.bar.y0 - 1, info.bar.x1 + 1, info.bar.y1 + 1, kAxisColour);
  // Decade ticks, thinned to every stride-th decade when the labels would touch.
  const long long k0 = static_cast<long long>(std::ceil(bar.lo - 1e-9));
  const long long k1 = static_cast<long long>(std::floor(bar.hi + 1e-9));
  const double px_per_decade = (rows - 1) / (bar.hi - bar.lo);
  long long stride = 1;
  while (static_cast<double>(stride) * px_per_decade < 1.5 * line_h && stride < k1 - k0 + 1)
    ++stride;
  for (long long k = k0; k <= k1; ++k) {
    if (((k - k0) % stride) != 0) continue;
    const double y = info.bar.y0 + (bar.hi - static_cast<double>(k)) * px_per_decade;
    const int row = static_cast<int>(std::floor(y));
    c.fill(info.bar.x1, row, info.bar.x1 + tick, row + 1, kAxisColour);
    c.text(info.bar.x1 + tick + gap, row + 0.5 - line_h / 2.0, decade_label(k), font, kTextColour);
  }
  if (!bar.title.empty())
    c.text(info.panel.x0 + unit, info.panel.y0 + unit / 2, bar.title, font, kTextColour);
  image.rgb = c.take();
  return info;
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
