#include "render/plot.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "geometry/io/load_error.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/errors.hpp"
#include "host/base/json_depth.hpp"

namespace ctrlavatar::render {

using geometry::RgbImage;

namespace {

// ---- the 5×7 font: 7 rows per glyph, bit 4 is the leftmost column ----
using Glyph = std::array<uint8_t, 7>;
constexpr Glyph kBox = {0x1F, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1F};

struct GlyphRow {
  char c;
  Glyph rows;
};

// clang-format off
constexpr GlyphRow kGlyphs[] = {
  {' ', {0x00,0x00,0x00,0x00,0x00,0x00,0x00}},
  {'0', {0x0E,0x11,0x13,0x15,0x19,0x11,0x0E}}, {'1', {0x04,0x0C,0x04,0x04,0x04,0x04,0x0E}},
  {'2', {0x0E,0x11,0x01,0x02,0x04,0x08,0x1F}}, {'3', {0x1F,0x02,0x04,0x02,0x01,0x11,0x0E}},
  {'4', {0x02,0x06,0x0A,0x12,0x1F,0x02,0x02}}, {'5', {0x1F,0x10,0x1E,0x01,0x01,0x11,0x0E}},
  {'6', {0x06,0x08,0x10,0x1E,0x11,0x11,0x0E}}, {'7', {0x1F,0x01,0x02,0x04,0x08,0x08,0x08}},
  {'8', {0x0E,0x11,0x11,0x0E,0x11,0x11,0x0E}}, {'9', {0x0E,0x11,0x11,0x0F,0x01,0x02,0x0C}},
  {'A', {0x0E,0x11,0x11,0x1F,0x11,0x11,0x11}}, {'B', {0x1E,0x11,0x11,0x1E,0x11,0x11,0x1E}},
  {'C', {0x0E,0x11,0x10,0x10,0x10,0x11,0x0E}}, {'D', {0x1C,0x12,0x11,0x11,0x11,0x12,0x1C}},
  {'E', {0x1F,0x10,0x10,0x1E,0x10,0x10,0x1F}}, {'F', {0x1F,0x10,0x10,0x1E,0x10,0x10,0x10}},
  {'G', {0x0E,0x11,0x10,0x17,0x11,0x11,0x0F}}, {'H', {0x11,0x11,0x11,0x1F,0x11,0x11,0x11}},
  {'I', {0x0E,0x04,0x04,0x04,0x04,0x04,0x0E}}, {'J', {0x07,0x02,0x02,0x02,0x02,0x12,0x0C}},
  {'K', {0x11,0x12,0x14,0x18,0x14,0x12,0x11}}, {'L', {0x10,0x10,0x10,0x10,0x10,0x10,0x1F}},
  {'M', {0x11,0x1B,0x15,0x15,0x11,0x11,0x11}}, {'N', {0x11,0x11,0x19,0x15,0x13,0x11,0x11}},
  {'O', {0x0E,0x11,0x11,0x11,0x11,0x11,0x0E}}, {'P', {0x1E,0x11,0x11,0x1E,0x10,0x10,0x10}},
  {'Q', {0x0E,0x11,0x11,0x11,0x15,0x12,0x0D}}, {'R', {0x1E,0x11,0x11,0x1E,0x14,0x12,0x11}},
  {'S', {0x0F,0x10,0x10,0x0E,0x01,0x01,0x1E}}, {'T', {0x1F,0x04,0x04,0x04,0x04,0x04,0x04}},
  {'U', {0x11,0x11,0x11,0x11,0x11,0x11,0x0E}}, {'V', {0x11,0x11,0x11,0x11,0x11,0x0A,0x04}},
  {'W', {0x11,0x11,0x11,0x15,0x15,0x15,0x0A}}, {'X', {0x11,0x11,0x0A,0x04,0x0A,0x11,0x11}},
  {'Y', {0x11,0x11,0x11,0x0A,0x04,0x04,0x04}}, {'Z', {0x1F,0x01,0x02,0x04,0x08,0x10,0x1F}},
  {'a', {0x00,0x00,0x0E,0x01,0x0F,0x11,0x0F}}, {'b', {0x10,0x10,0x16,0x19,0x11,0x11,0x1E}},
  {'c', {0x00,0x00,0x0E,0x10,0x10,0x11,0x0E}}, {'d', {0x01,0x01,0x0D,0x13,0x11,0x11,0x0F}},
  {'e', {0x00,0x00,0x0E,0x11,0x1F,0x10,0x0E}}, {'f', {0x06,0x09,0x08,0x1C,0x08,0x08,0x08}},
  {'g', {0x00,0x0F,0x11,0x11,0x0F,0x01,0x0E}}, {'h', {0x10,0x10,0x16,0x19,0x11,0x11,0x11}},
  {'i', {0x04,0x00,0x0C,0x04,0x04,0x04,0x0E}}, {'j', {0x02,0x00,0x06,0x02,0x02,0x12,0x0C}},
  {'k', {0x10,0x10,0x12,0x14,0x18,0x14,0x12}}, {'l', {0x0C,0x04,0x04,0x04,0x04,0x04,0x0E}},
  {'m', {0x00,0x00,0x1A,0x15,0x15,0x11,0x11}}, {'n', {0x00,0x00,0x16,0x19,0x11,0x11,0x11}},
  {'o', {0x00,0x00,0x0E,0x11,0x11,0x11,0x0E}}, {'p', {0x00,0x00,0x1E,0x11,0x1E,0x10,0x10}},
  {'q', {0x00,0x00,0x0D,0x13,0x0F,0x01,0x01}}, {'r', {0x00,0x00,0x16,0x19,0x10,0x10,0x10}},
  {'s', {0x00,0x00,0x0E,0x10,0x0E,0x01,0x1E}}, {'t', {0x08,0x08,0x1C,0x08,0x08,0x09,0x06}},
  {'u', {0x00,0x00,0x11,0x11,0x11,0x13,0x0D}}, {'v', {0x00,0x00,0x11,0x11,0x11,0x0A,0x04}},
  {'w', {0x00,0x00,0x11,0x11,0x15,0x15,0x0A}}, {'x', {0x00,0x00,0x11,0x0A,0x04,0x0A,0x11}},
  {'y', {0x00,0x00,0x11,0x11,0x0F,0x01,0x0E}}, {'z', {0x00,0x00,0x1F,0x02,0x04,0x08,0x1F}},
  {'.', {0x00,0x00,0x00,0x00,0x00,0x0C,0x0C}}, {',', {0x00,0x00,0x00,0x00,0x0C,0x04,0x08}},
  {'-', {0x00,0x00,0x00,0x1F,0x00,0x00,0x00}}, {'+', {0x00,0x04,0x04,0x1F,0x04,0x04,0x00}},
  {':', {0x00,0x0C,0x0C,0x00,0x0C,0x0C,0x00}}, {'/', {0x00,0x01,0x02,0x04,0x08,0x10,0x00}},
  {'%', {0x18,0x19,0x02,0x04,0x08,0x13,0x03}}, {'_', {0x00,0x00,0x00,0x00,0x00,0x00,0x1F}},
  {'(', {0x02,0x04,0x08,0x08,0x08,0x04,0x02}}, {')', {0x08,0x04,0x02,0x02,0x02,0x04,0x08}},
  {'=', {0x00,0x00,0x1F,0x00,0x1F,0x00,0x00}}, {'<', {0x02,0x04,0x08,0x10,0x08,0x04,0x02}},
  {'>', {0x08,0x04,0x02,0x01,0x02,0x04,0x08}}, {'[', {0x0E,0x08,0x08,0x08,0x08,0x08,0x0E}},
  {']', {0x0E,0x02,0x02,0x02,0x02,0x02,0x0E}}, {'*', {0x00,0x04,0x15,0x0E,0x15,0x04,0x00}},
  {'#', {0x0A,0x0A,0x1F,0x0A,0x1F,0x0A,0x0A}}, {'\'', {0x04,0x04,0x08,0x00,0x00,0x00,0x00}},
  {'!', {0x04,0x04,0x04,0x04,0x04,0x00,0x04}}, {'?', {0x0E,0x11,0x01,0x02,0x04,0x00,0x04}},
  {'|', {0x04,0x04,0x04,0x04,0x04,0x04,0x04}},
};
// clang-format on

const Glyph* find_glyph(char c) {
  for (const GlyphRow& g : kGlyphs)
    if (g.c == c) return &g.rows;
  return nullptr;
}

constexpr PlotColour kWhite{255, 255, 255}, kInk{0, 0, 0}, kFrame{60, 60, 60}, kGrid{225, 225, 225},
    kMinorGrid{242, 242, 242};

void put(RgbImage& image, int x, int y, PlotColour c) {
  if (x < 0 || y < 0 || x >= image.width || y >= image.height) return;
  const size_t i = (static_cast<size_t>(y) * static_cast<size_t>(image.width) + static_cast<size_t>(x)) * 3;
  image.rgb[i] = c.r;
  image.rgb[i + 1] = c.g;
  image.rgb[i + 2] = c.b;
}

void fill_rect(RgbImage& image, int x0, int y0, int x1, int y1, PlotColour c) {  // inclusive
  for (int y = y0; y <= y1; ++y)
    for (int x = x0; x <= x1; ++x) put(image, x, y, c);
}

// Text rotated a quarter turn counter-clockwise (reads bottom to top); (x, y) is the bottom-left.
void draw_text_up(RgbImage& image, int x, int y, std::string_view text, int scale, PlotColour colour) {
  int pen = 0;
  for (char c : text) {
    const Glyph* g = find_glyph(c);
    const Glyph& rows = g ? *g : kBox;
    for (int r = 0; r < 7; ++r)
      for (int col = 0; col < 5; ++col)
        if (rows[static_cast<size_t>(r)] & (0x10 >> col))
          fill_rect(image, x + r * scale, y - (pen + col + 1) * scale + 1, x + (r + 1) * scale - 1,
                    y - (pen + col) * scale, colour);
    pen += 6;
  }
}

// Nice linear ticks: step = 1, 2 or 5 × 10^k giving about `target` intervals over [lo, hi]; the
// range widened to whole steps.
struct Ticks {
  double lo, hi, step;
};
Ticks nice_ticks(double lo, double hi, int target) {
  if (!(hi > lo)) {
    const double pad = lo == 0 ? 1.0 : std::abs(lo) * 0.1;
    lo -= pad;
    hi += pad;
  }
  const double raw = (hi - lo) / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  double step = magnitude;
  for (double m : {1.0, 2.0, 5.0, 10.0})
    if (m * magnitude >= raw) {
      step = m * magnitude;
      break;
    }
  // A tolerance so a bound that is a whole step (up to rounding) is not widened by one more.
  const double eps = 1e-9 * step;
  return {std::floor((lo + eps) / step) * step, std::ceil((hi - eps) / step) * step, step};
}

std::string format_number(double v, double step) {
  if (std::abs(v) < step * 1e-6) v = 0;  // no "-0" or 1e-17 from accumulated steps
  char buf[64];
  const double big = std::abs(v);
  if (v != 0 && (big >= 1e6 || big < 1e-4)) {
    std::snprintf(buf, sizeof buf, "%.3g", v);
  } else {
    const int decimals = std::max(0, static_cast<int>(-std::floor(std::log10(step) + 1e-9)));
    std::snprintf(buf, sizeof buf, "%.*f", std::min(decimals, 6), v);
  }
  return buf;
}

std::string format_decade(int k) {
  if (k >= 0 && k <= 4) return std::to_string(static_cast<long long>(std::llround(std::pow(10.0, k))));
  if (k < 0 && k >= -3) {
    std::string s = "0.";
    for (int i = 0; i < -k - 1; ++i) s += '0';
    return s + "1";
  }
  return "1e" + std::to_string(k);
}

bool usable(double x, double y, bool log_y) {
  return std::isfinite(x) && std::isfinite(y) && (!log_y || y > 0);
}

void check_options(const std::vector<PlotSeries>& series, const PlotOptions& o) {
  if (o.width < 200 || o.height < 150 || o.width > 8192 || o.height > 8192)
    throw ArgumentError("plot: size " + std::to_string(o.width) + "×" + std::to_string(o.height) +
                        " is outside 200×150 .. 8192×8192");
  if (o.line_width < 1 || o.line_width > 8)
    throw ArgumentError("plot: line_width " + std::to_string(o.line_width) + " is outside 1..8");
  for (const PlotSeries& s : series)
    if (s.x.size() != s.y.size())
      throw ArgumentError("plot: series '" + s.name + "' has " + std::to_string(s.x.size()) + " x and " +
                          std::to_string(s.y.size()) + " y");
}

int text_scale(const PlotOptions& o) { return std::max(1, static_cast<int>(std::lround(o.height / 450.0))); }

// Legend box size (without its position).
struct LegendSize {
  int width = 0, height = 0;
};
LegendSize legend_size(const std::vector<PlotSeries>& series, int s) {
  LegendSize size;
  if (series.empty()) return size;
  int longest = 0;
  for (const PlotSeries& p : series) longest = std::max(longest, text_width(p.name, s));
  size.width = 6 * s + 16 * s + 4 * s + longest + 6 * s;
  size.height = static_cast<int>(series.size()) * 11 * s + 6 * s;
  return size;
}

}  // namespace

const std::vector<PlotColour>& plot_palette() {
  // Tableau's ten: distinct on screen and for the common colour-vision deficiencies.
  static const std::vector<PlotColour> palette = {
      {31, 119, 180}, {255, 127, 14},  {44, 160, 44},   {214, 39, 40},  {148, 103, 189},
      {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return palette;
}

bool has_glyph(char c) { return find_glyph(c) != nullptr; }
int text_width(std::string_view text, int scale) {
  return text.empty() ? 0 : (static_cast<int>(text.size()) * 6 - 1) * scale;
}
int text_height(int scale) { return 7 * scale; }

void draw_text(RgbImage& image, int x, int y, std::string_view text, int scale, PlotColour colour) {
  int pen = x;
  for (char c : text) {
    const Glyph* g = find_glyph(c);
    const Glyph& rows = g ? *g : kBox;
    for (int r = 0; r < 7; ++r)
      for (int col = 0; col < 5; ++col)
        if (rows[static_cast<size_t>(r)] & (0x10 >> col))
          fill_rect(image, pen + col * scale, y + r * scale, pen + (col + 1) * scale - 1,
                    y + (r + 1) * scale - 1, colour);
    pen += 6 * scale;
  }
}

double PlotFrame::column(double x) const { return left + (x - x_min) / (x_max - x_min) * (right - left); }
double PlotFrame::row(double y) const {
  const double t = log_y ? std::log10(y) : y, t0 = log_y ? std::log10(y_min) : y_min,
               t1 = log_y ? std::log10(y_max) : y_max;
  return bottom - (t - t0) / (t1 - t0) * (bottom - top);
}

PlotFrame plot_frame(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  check_options(series, options);
  PlotFrame f;
  f.log_y = options.log_y;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, y_lo = x_lo, y_hi = -x_lo;
  for (const PlotSeries& s : series)
    for (size_t i = 0; i < s.x.size(); ++i)
      if (usable(s.x[i], s.y[i], options.log_y)) {
        x_lo = std::min(x_lo, s.x[i]);
        x_hi = std::max(x_hi, s.x[i]);
        y_lo = std::min(y_lo, s.y[i]);
        y_hi = std::max(y_hi, s.y[i]);
      }
  if (!(x_lo <= x_hi)) {  // no usable point at all: an empty unit frame
    x_lo = 0;
    x_hi = 1;
    y_lo = options.log_y ? 1 : 0;
    y_hi = options.log_y ? 10 : 1;
  }
  const Ticks xt = nice_ticks(x_lo, x_hi, 8);
  f.x_min = xt.lo;
  f.x_max = xt.hi;
  for (double v = xt.lo; v <= xt.hi + 0.5 * xt.step; v += xt.step) f.x_ticks.push_back(v);
  if (options.log_y) {
    int k0 = static_cast<int>(std::floor(std::log10(y_lo) + 1e-12)),
        k1 = static_cast<int>(std::ceil(std::log10(y_hi) - 1e-12));
    if (k1 <= k0) k1 = k0 + 1;
    f.y_min = std::pow(10.0, k0);
    f.y_max = std::pow(10.0, k1);
    const int every = std::max(1, (k1 - k0 + 7) / 8);  // at most ~8 labelled decades
    for (int k = k0; k <= k1; k += every) f.y_ticks.push_back(std::pow(10.0, k));
  } else {
    const Ticks yt = nice_ticks(y_lo, y_hi, 6);
    f.y_min = yt.lo;
    f.y_max = yt.hi;
    for (double v = yt.lo; v <= yt.hi + 0.5 * yt.step; v += yt.step) f.y_ticks.push_back(v);
  }

  // Margins from what is drawn around the area: y tick labels and label on the left, the title on
  // top, x tick labels and label below.
  const int s = text_scale(options);
  int widest = 0;
  for (double v : f.y_ticks) {
    const std::string label =
        options.log_y ? format_decade(static_cast<int>(std::lround(std::log10(v))))
                      : format_number(v, f.y_ticks.size() > 1 ? f.y_ticks[1] - f.y_ticks[0] : 1.0);
    widest = std::max(widest, text_width(label, s));
  }
  f.left = 10 * s + widest + 6 * s + (options.y_label.empty() ? 0 : text_height(s) + 8 * s);
  f.top = options.title.empty() ? 12 * s : 12 * s + text_height(2 * s) + 8 * s;
  f.right = options.width - 1 - 16 * s - text_width(format_number(f.x_max, xt.step), s) / 2;
  f.bottom = options.height - 1 -
             (8 * s + text_height(s) + 6 * s + (options.x_label.empty() ? 0 : text_height(s) + 8 * s));
  return f;
}

RgbImage draw_line_plot(const std::vector<PlotSeries>& series, const PlotOptions& options) {
  const PlotFrame f = plot_frame(series, options);
  const int s = text_scale(options);
  RgbImage image;
  image.width = options.width;
  image.height = options.height;
  image.rgb.assign(static_cast<size_t>(image.width) * static_cast<size_t>(image.height) * 3, 255);

  // Grid: minor lines at 2..9 × 10^k on a log axis, major lines at every tick.
  if (f.log_y)
    for (double decade = f.y_min; decade < f.y_max * 0.999; decade *= 10)
      for (int m = 2; m <= 9; ++m) {
        const int r = static_cast<int>(std::lround(f.row(decade * m)));
        fill_rect(image, f.left, r, f.right, r, kMinorGrid);
      }
  for (double v : f.y_ticks) {
    const int r = static_cast<int>(std::lround(f.row(v)));
    fill_rect(image, f.left, r, f.right, r, kGrid);
  }
  for (double v : f.x_ticks) {
    const int c = static_cast<int>(std::lround(f.column(v)));
    fill_rect(image, c, f.top, c, f.bottom, kGrid);
  }

  // The lines: each segment between consecutive usable points, stepped one pixel at a time along
  // its longer axis, a line_width square brush per step, clipped to the plot area.
  const int lo = -(options.line_width - 1) / 2, hi = options.line_width / 2;
  auto brush = [&](int x, int y, PlotColour c) {
    for (int dy = lo; dy <= hi; ++dy)
      for (int dx = lo; dx <= hi; ++dx)
        if (x + dx >= f.left && x + dx <= f.right && y + dy >= f.top && y + dy <= f.bottom)
          put(image, x + dx, y + dy, c);
  };
  const auto& palette = plot_palette();
  for (size_t k = 0; k < series.size(); ++k) {
    const PlotSeries& p = series[k];
    const PlotColour c = palette[k % palette.size()];
    bool have_previous = false;
    double px = 0, py = 0;
    for (size_t i = 0; i < p.x.size(); ++i) {
      if (!usable(p.x[i], p.y[i], f.log_y)) {
        have_previous = false;  // a gap: the points either side are not joined
        continue;
      }
      const double cx = f.column(p.x[i]), cy = f.row(p.y[i]);
      if (!have_previous) {
        brush(static_cast<int>(std::lround(cx)), static_cast<int>(std::lround(cy)), c);
      } else {
        const int n = static_cast<int>(std::ceil(std::max(std::abs(cx - px), std::abs(cy - py))));
        for (int t = 0; t <= n; ++t) {
          const double a = n == 0 ? 1.0 : static_cast<double>(t) / n;
          brush(static_cast<int>(std::lround(px + a * (cx - px))),
                static_cast<int>(std::lround(py + a * (cy - py))), c);
        }
      }
      px = cx;
      py = cy;
      have_previous = true;
    }
  }

  // Frame, ticks and their labels.
  fill_rect(image, f.left, f.top, f.right, f.top, kFrame);
  fill_rect(image, f.left, f.bottom, f.right, f.bottom, kFrame);
  fill_rect(image, f.left, f.top, f.left, f.bottom, kFrame);
  fill_rect(image, f.right, f.top, f.right, f.bottom, kFrame);
  const double x_step = f.x_ticks.size() > 1 ? f.x_ticks[1] - f.x_ticks[0] : 1.0;
  for (double v : f.x_ticks) {
    const int c = static_cast<int>(std::lround(f.column(v)));
    fill_rect(image, c, f.bottom + 1, c, f.bottom + 4 * s, kFrame);
    const std::string label = format_number(v, x_step);
    draw_text(image, c - text_width(label, s) / 2, f.bottom + 8 * s, label, s, kInk);
  }
  const double y_step = f.y_ticks.size() > 1 ? f.y_ticks[1] - f.y_ticks[0] : 1.0;
  int label_left = f.left;
  for (double v : f.y_ticks) {
    const int r = static_cast<int>(std::lround(f.row(v)));
    fill_rect(image, f.left - 4 * s, r, f.left - 1, r, kFrame);
    const std::string label =
        f.log_y ? format_decade(static_cast<int>(std::lround(std::log10(v)))) : format_number(v, y_step);
    const int x = f.left - 6 * s - text_width(label, s);
    label_left = std::min(label_left, x);
    draw_text(image, x, r - text_height(s) / 2, label, s, kInk);
  }
  if (!options.x_label.empty())
    draw_text(image, (f.left + f.right) / 2 - text_width(options.x_label, s) / 2,
              f.bottom + 8 * s + text_height(s) + 8 * s, options.x_label, s, kInk);
  if (!options.y_label.empty())
    draw_text_up(image, label_left - 8 * s - text_height(s),
                 (f.top + f.bottom) / 2 + text_width(options.y_label, s) / 2, options.y_label, s, kInk);
  if (!options.title.empty())
    draw_text(image, options.width / 2 - text_width(options.title, 2 * s) / 2, 10 * s, options.title, 2 * s,
              kInk);

  // Legend: top right inside the area, over the lines, one swatch and name per series.
  const LegendSize ls = legend_size(series, s);
  if (ls.width > 0) {
    const int x1 = f.right - 8 * s, x0 = x1 - ls.width, y0 = f.top + 8 * s, y1 = y0 + ls.height;
    fill_rect(image, x0, y0, x1, y1, kWhite);
    fill_rect(image, x0, y0, x1, y0, kFrame);
    fill_rect(image, x0, y1, x1, y1, kFrame);
    fill_rect(image, x0, y0, x0, y1, kFrame);
    fill_rect(image, x1, y0, x1, y1, kFrame);
    for (size_t k = 0; k < series.size(); ++k) {
      const int row_top = y0 + 4 * s + static_cast<int>(k) * 11 * s;
      const int mid = row_top + text_height(s) / 2;
      fill_rect(image, x0 + 6 * s, mid - s, x0 + 6 * s + 16 * s - 1, mid + s, palette[k % palette.size()]);
      draw_text(image, x0 + 6 * s + 16 * s + 4 * s, row_top, series[k].name, s, kInk);
    }
  }
  return image;
}

void write_line_plot_png(const std::filesystem::path& path, const std::vector<PlotSeries>& series,
                         const PlotOptions& options) {
  const RgbImage image = draw_line_plot(series, options);
  if (path.has_parent_path()) std::filesystem::create_directories(path.parent_path());
  // The temporary name keeps the extension: OpenImageIO picks the format from it.
  std::filesystem::path temporary = unique_temporary_path(path);
  temporary += path.extension();
  try {
    geometry::write_png(image, temporary);
    std::filesystem::rename(temporary, path);
  } catch (...) {
    std::error_code ignored;
    std::filesystem::remove(temporary, ignored);
    throw;
  }
}

std::vector<PlotSeries> read_loss_jsonl(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw geometry::LoadError(path.string(), "", "cannot open the file");
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();

  std::vector<PlotSeries> series;
  auto series_named = [&](const std::string& name) -> PlotSeries& {
    for (PlotSeries& s : series)
      if (s.name == name) return s;
    series.push_back({name, {}, {}});
    return series.back();
  };
  size_t begin = 0, line_number = 0;
  while (begin < text.size()) {
    size_t end = text.find('\n', begin);
    const bool last_without_newline = end == std::string::npos;
    if (last_without_newline) end = text.size();
    const std::string_view line(text.data() + begin, end - begin);
    begin = end + 1;
    ++line_number;
    const std::string field = "line " + std::to_string(line_number);
    if (line.find_first_not_of(" \t\r") == std::string_view::npos) continue;
    if (scan_json_nesting(line).too_deep())
      throw geometry::LoadError(path.string(), field,
                                "nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
    nlohmann::ordered_json record = nlohmann::ordered_json::parse(line, nullptr, false);
    if (record.is_discarded()) {
      if (last_without_newline) break;  // the writer was cut short: a partial last record
      throw geometry::LoadError(path.string(), field, "is not valid JSON");
    }
    if (!record.is_object()) throw geometry::LoadError(path.string(), field, "is not a JSON object");
    const auto step = record.find("step");
    if (step == record.end() || !step->is_number())
      throw geometry::LoadError(path.string(), field, "has no numeric \"step\"");
    const double x = step->get<double>();
    for (const auto& [key, value] : record.items()) {
      if (key == "step") continue;
      if (value.is_number()) {
        PlotSeries& s = series_named(key);
        s.x.push_back(x);
        s.y.push_back(value.get<double>());
      } else if (value.is_null()) {  // nlohmann writes NaN and ±inf as null
        PlotSeries& s = series_named(key);
        s.x.push_back(x);
        s.y.push_back(std::numeric_limits<double>::quiet_NaN());
      }
    }
  }
  return series;
}

size_t write_loss_plot_png(const std::filesystem::path& jsonl, const std::filesystem::path& png,
                           const std::string& title) {
  const std::vector<PlotSeries> series = read_loss_jsonl(jsonl);
  bool all_positive = true, any = false;
  for (const PlotSeries& s : series)
    for (double v : s.y)
      if (std::isfinite(v)) {
        any = true;
        all_positive = all_positive && v > 0;
      }
  PlotOptions options;
  options.title = title;
  options.x_label = "step";
  options.y_label = "loss";
  options.log_y = any && all_positive;
  write_line_plot_png(png, series, options);
  return series.size();
}

void truncate_loss_log(const std::filesystem::path& file, size_t step) {
  std::ifstream in(file);
  if (!in) return;
  std::string kept, line;
  while (std::getline(in, line)) {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(line);
    } catch (const nlohmann::json::parse_error&) {
      continue;
    }
    if (j.is_object() && j.contains("step") && j["step"].is_number_unsigned() &&
        j["step"].get<size_t>() < step)
      kept += line + "\n";
  }
  in.close();
  write_file_atomically(file, kept);
}

}  // namespace ctrlavatar::render
