#pragma once
// Line plots drawn by our own code into an 8-bit RGB image (geometry/io/image_io.hpp writes it as
// PNG): named series of (x, y) points, a linear or log-10 y axis, axes with ticks and numeric tick
// labels, light grid lines, a legend and a title, all text in a small built-in 5×7 bitmap font.
// For training curves (loss.png) and the report; no plotting library is involved.
//
// Mapping (the plot area is columns [left, right] and rows [top, bottom] of the image):
//   column(x) = left + (x − x_min) / (x_max − x_min) · (right − left)
//   row(y)    = bottom − (t(y) − t(y_min)) / (t(y_max) − t(y_min)) · (bottom − top),
//   t(y) = y on a linear axis, log10(y) on a log axis.
// The ranges are the data's (finite points only; on a log axis positive y only), widened to whole
// tick steps: 1, 2 or 5 × 10^k on a linear axis, whole decades on a log axis. A non-finite point
// (or y ≤ 0 on a log axis) is left out and breaks its line: the points either side are not joined.
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include "geometry/io/image_io.hpp"

namespace ctrlavatar::render {

struct PlotSeries {
  std::string name;
  std::vector<double> x, y;  // same length (ArgumentError otherwise)
};

struct PlotOptions {
  std::string title, x_label, y_label;
  bool log_y = false;
  int width = 800, height = 450;  // at least 200 × 150
  int line_width = 2;             // pixels, 1..8
};

// Where the data lands: the plot area and the axis ranges after widening to whole ticks.
struct PlotFrame {
  int left = 0, top = 0, right = 0, bottom = 0;  // plot area, inclusive pixel bounds
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  bool log_y = false;
  std::vector<double> x_ticks, y_ticks;  // tick positions in data units (labelled)
  double column(double x) const;         // fractional pixel column of x
  double row(double y) const;            // fractional pixel row of y (top row 0)
};

// Series colours, in order (they repeat after the last).
struct PlotColour {
  uint8_t r, g, b;
};
const std::vector<PlotColour>& plot_palette();

PlotFrame plot_frame(const std::vector<PlotSeries>& series, const PlotOptions& options);
geometry::RgbImage draw_line_plot(const std::vector<PlotSeries>& series, const PlotOptions& options);
// Written to a temporary name beside `path` and renamed (a reader never sees half a PNG).
void write_line_plot_png(const std::filesystem::path& path, const std::vector<PlotSeries>& series,
                         const PlotOptions& options);

// The bitmap font: 5×7 glyphs on a 6×8 cell, `scale` pixels per font pixel. ASCII letters (both
// cases), digits, space and . , - + : / % _ ( ) = < > [ ] * # ' ! ? |. Any other character draws as
// a hollow box (has_glyph false). (x, y) is the top-left corner of the first cell.
bool has_glyph(char c);
int text_width(std::string_view text, int scale);
int text_height(int scale);
void draw_text(geometry::RgbImage& image, int x, int y, std::string_view text, int scale, PlotColour colour);

// A loss log: one JSON object per line, e.g. {"step": 10, "total": 1.2, "occupancy": 0.5}. Every
// numeric key but "step" becomes a series (in the order keys first appear; x = step; a null value
// is a NaN point; a key missing from a line has no point there). Blank lines are skipped; a last
// line without its newline that does not parse is a write cut short and is dropped. Any other line
// that is not a JSON object with a numeric "step" throws LoadError naming the file and "line N".
std::vector<PlotSeries> read_loss_jsonl(const std::filesystem::path& path);

// read_loss_jsonl + write_line_plot_png, log-y when every finite value is positive. Returns the
// number of series drawn.
size_t write_loss_plot_png(const std::filesystem::path& jsonl, const std::filesystem::path& png,
                           const std::string& title);

// Rewrites a loss.jsonl (atomically) without the lines of steps at or after `step` — a resumed run
// writes them again — and without any line that does not parse (a kill cut it short). No file: nothing.
void truncate_loss_log(const std::filesystem::path& jsonl, size_t step);

}  // namespace ctrlavatar::render
