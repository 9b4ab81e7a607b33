// render/plot: where known series land in the picture (found from the drawn frame, not from the
// plot's own mapping alone), the log axis, the legend's colours, non-finite points left out, the
// bitmap font, the PNG written whole, and the loss.jsonl reader's tolerance and errors.
#include "render/plot.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <unistd.h>
#include <string>

#include "geometry/io/load_error.hpp"
#include "host/base/errors.hpp"

namespace fs = std::filesystem;
using ctrlavatar::geometry::RgbImage;
using namespace ctrlavatar::render;

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

bool is(const RgbImage& image, int x, int y, PlotColour c) {
  return image.at(x, y, 0) == c.r && image.at(x, y, 1) == c.g && image.at(x, y, 2) == c.b;
}
bool is_frame(const RgbImage& image, int x, int y) { return is(image, x, y, {60, 60, 60}); }

// Rows of the plot area's top and bottom edges, found in a column by the frame's colour.
std::pair<int, int> frame_rows(const RgbImage& image, int column) {
  int top = -1, bottom = -1;
  for (int y = 0; y < image.height; ++y)
    if (is_frame(image, column, y)) {
      if (top < 0) top = y;
      bottom = y;
    }
  return {top, bottom};
}

// Rows in `column` painted in colour c.
std::vector<int> rows_with(const RgbImage& image, int column, PlotColour c) {
  std::vector<int> rows;
  for (int y = 0; y < image.height; ++y)
    if (is(image, column, y, c)) rows.push_back(y);
  return rows;
}

bool image_has(const RgbImage& image, PlotColour c) {
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < image.width; ++x)
      if (is(image, x, y, c)) return true;
  return false;
}

fs::path scratch(const std::string& name) {
  const fs::path dir = fs::temp_directory_path() / ("ctrlavatar_plot_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  return dir / name;
}

void write_text(const fs::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

}  // namespace

TEST(Plot, HorizontalLineLandsOnTheExpectedRow) {
  // y from 0 to 10 (a diagonal sets the range; ticks of 2 keep it exactly [0, 10]); y = 5 is the
  // middle row of the drawn frame.
  const PlotSeries flat{"flat", {0, 2, 4, 6, 8, 10}, {5, 5, 5, 5, 5, 5}};
  const PlotSeries diagonal{"diagonal", {0, 10}, {0, 10}};
  PlotOptions options;
  options.title = "Known series";
  const RgbImage image = draw_line_plot({flat, diagonal}, options);
  ASSERT_EQ(image.width, 800);
  ASSERT_EQ(image.height, 450);
  const PlotFrame frame = plot_frame({flat, diagonal}, options);
  EXPECT_DOUBLE_EQ(frame.y_min, 0);
  EXPECT_DOUBLE_EQ(frame.y_max, 10);

  const int column = frame.left + (frame.right - frame.left) / 4;  // left of the legend
  const auto [top, bottom] = frame_rows(image, column);
  ASSERT_GT(bottom - top, 200) << "the frame's edges were not found";
  EXPECT_EQ(top, frame.top);
  EXPECT_EQ(bottom, frame.bottom);
  const int expected = static_cast<int>(std::lround(0.5 * (top + bottom)));
  const std::vector<int> rows = rows_with(image, column, plot_palette()[0]);
  ASSERT_FALSE(rows.empty()) << "the flat series is not drawn in column " << column;
  for (int r : rows)
    EXPECT_LE(std::abs(r - expected), 1) << "flat series pixel on row " << r << ", expected " << expected;
  EXPECT_TRUE(is(image, column, expected, plot_palette()[0]));

  // The diagonal at a quarter of the way passes a quarter of the way up.
  const std::vector<int> diagonal_rows = rows_with(image, column, plot_palette()[1]);
  ASSERT_FALSE(diagonal_rows.empty());
  const double quarter = bottom - 0.25 * (bottom - top);
  for (int r : diagonal_rows) EXPECT_LE(std::abs(r - quarter), 2.0);
}

TEST(Plot, LogAxisPlacesDecadesEvenly) {
  // y = 10^x over x = 0..3: the log axis spans exactly [1, 1000] and y = 10 sits a third of the way
  // up; the non-positive point is left out (it would make log undefined).
  const PlotSeries growth{"growth", {0, 1, 2, 3, 4}, {1, 10, 100, 1000, 0}};
  PlotOptions options;
  options.log_y = true;
  const PlotFrame frame = plot_frame({growth}, options);
  EXPECT_DOUBLE_EQ(frame.y_min, 1);
  EXPECT_DOUBLE_EQ(frame.y_max, 1000);
  EXPECT_DOUBLE_EQ(frame.x_max, 3);
  ASSERT_EQ(frame.y_ticks.size(), 4u);
  const RgbImage image = draw_line_plot({growth}, options);
  const int column = static_cast<int>(std::lround(frame.column(1)));
  const auto [top, bottom] = frame_rows(image, frame.left + 10);
  const double third = bottom - (bottom - top) / 3.0;
  const std::vector<int> rows = rows_with(image, column, plot_palette()[0]);
  ASSERT_FALSE(rows.empty());
  bool near_third = false;
  for (int r : rows) near_third = near_third || std::abs(r - third) <= 1.0;
  EXPECT_TRUE(near_third) << "y = 10 is not a third of the way up on a 1..1000 log axis";

  // The same data on a linear axis puts y = 10 near the bottom.
  options.log_y = false;
  const PlotFrame linear = plot_frame({growth}, options);
  EXPECT_GT(linear.row(10), linear.bottom - 0.05 * (linear.bottom - linear.top));
}

TEST(Plot, LegendShowsEverySeriesColour) {
  // The third series has no finite point: its colour can only come from the legend.
  const PlotSeries a{"total", {0, 1, 2}, {3, 2, 1}}, b{"occupancy", {0, 1, 2}, {2, 1.5, 0.5}},
      c{"never", {0, 1}, {kNaN, kNaN}};
  PlotOptions options;
  options.title = "Legend";
  const RgbImage image = draw_line_plot({a, b, c}, options);
  for (int k = 0; k < 3; ++k)
    EXPECT_TRUE(image_has(image, plot_palette()[static_cast<size_t>(k)])) << "series " << k;
  EXPECT_FALSE(image_has(image, plot_palette()[3])) << "a colour of no series is drawn";
  // Without the legend's third entry the colour is absent: the check can fail.
  EXPECT_FALSE(image_has(draw_line_plot({a, b}, options), plot_palette()[2]));
}

TEST(Plot, NonFinitePointsAreLeftOutAndBreakTheLine) {
  const PlotSeries gappy{"gappy", {0, 1, 2, 3, 4}, {1, kNaN, 1, std::numeric_limits<double>::infinity(), 1}};
  const PlotSeries range{"range", {-1, 5}, {0, 3}};  // keeps x = 0 and 4 off the frame, crosses x = 2 at 1.5
  const PlotOptions options;
  const PlotFrame frame = plot_frame({gappy, range}, options);
  EXPECT_TRUE(std::isfinite(frame.y_max));
  EXPECT_DOUBLE_EQ(frame.y_max, 3);
  const RgbImage image = draw_line_plot({gappy, range}, options);
  const int row = static_cast<int>(std::lround(frame.row(1)));
  auto drawn_near = [&](double x) {
    const int column = static_cast<int>(std::lround(frame.column(x)));
    for (int dy = -2; dy <= 2; ++dy)
      if (is(image, column, row + dy, plot_palette()[0])) return true;
    return false;
  };
  EXPECT_TRUE(drawn_near(0));
  EXPECT_FALSE(drawn_near(0.5)) << "the line joined across a NaN";
  EXPECT_FALSE(drawn_near(1.5));
  EXPECT_FALSE(drawn_near(2.5)) << "the line joined across an infinity";
  EXPECT_TRUE(drawn_near(2));
  EXPECT_TRUE(drawn_near(4));

  // A joined series draws there: the probes can see a line.
  const PlotSeries joined{"joined", {0, 1, 2, 3, 4}, {1, 1, 1, 1, 1}};
  const RgbImage full = draw_line_plot({joined, range}, options);
  const int column = static_cast<int>(std::lround(frame.column(0.5)));
  EXPECT_TRUE(is(full, column, row, plot_palette()[0]));
}

TEST(Plot, FontDrawsEveryGlyphItNeeds) {
  const std::string needed = "0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz.-e+:/% ";
  for (char c : needed) EXPECT_TRUE(has_glyph(c)) << "'" << c << "'";
  EXPECT_FALSE(has_glyph('~'));
  auto draw = [](char c) {
    RgbImage image{8, 10, std::vector<uint8_t>(8 * 10 * 3, 255)};
    draw_text(image, 1, 1, std::string(1, c), 1, {0, 0, 0});
    std::string bits;
    for (int y = 0; y < image.height; ++y)
      for (int x = 0; x < image.width; ++x) bits += image.at(x, y, 0) == 0 ? '#' : '.';
    return bits;
  };
  const std::string blank(80, '.');
  for (char c : needed) {
    if (c == ' ') {
      EXPECT_EQ(draw(c), blank);
      continue;
    }
    EXPECT_NE(draw(c), blank) << "'" << c << "' draws nothing";
  }
  EXPECT_NE(draw('0'), draw('O'));
  EXPECT_NE(draw('1'), draw('l'));
  EXPECT_NE(draw('e'), draw('E'));
  EXPECT_EQ(text_width("abc", 2), (3 * 6 - 1) * 2);
  EXPECT_EQ(text_height(3), 21);

  // Scaled text covers scale² pixels per font pixel.
  RgbImage image{40, 40, std::vector<uint8_t>(40 * 40 * 3, 255)};
  draw_text(image, 0, 0, "-", 3, {0, 0, 0});  // one row of 5 font pixels
  int dark = 0;
  for (size_t i = 0; i < image.rgb.size(); i += 3) dark += image.rgb[i] == 0;
  EXPECT_EQ(dark, 5 * 9);
}

TEST(Plot, WritesTheSamePixelsAsPngAndLeavesNoTemporary) {
  const PlotSeries a{"a", {0, 1, 2}, {1, 4, 2}};
  PlotOptions options;
  options.title = "PNG";
  options.x_label = "step";
  options.y_label = "value";
  const fs::path path = scratch("plot.png");
  write_line_plot_png(path, {a}, options);
  const RgbImage back = ctrlavatar::geometry::read_rgb_image(path);
  EXPECT_EQ(back.rgb, draw_line_plot({a}, options).rgb);
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(path.parent_path()))
    files += entry.path().filename().string().rfind("plot.png", 0) == 0;
  EXPECT_EQ(files, 1u) << "a temporary file was left beside the plot";
  fs::remove_all(path.parent_path());
}

TEST(Plot, RefusesBadInput) {
  EXPECT_THROW(draw_line_plot({{"bad", {0, 1}, {1}}}, {}), ctrlavatar::ArgumentError);
  PlotOptions tiny;
  tiny.width = 20;
  EXPECT_THROW(draw_line_plot({}, tiny), ctrlavatar::ArgumentError);
  // No series at all still draws an empty frame.
  EXPECT_EQ(draw_line_plot({}, {}).width, 800);
}

TEST(LossJsonl, ReadsSeriesAndDropsATruncatedLastLine) {
  const fs::path path = scratch("loss.jsonl");
  write_text(path,
             "{\"step\": 0, \"total\": 3.0, \"occupancy\": 1.5, \"note\": \"warmup\"}\n"
             "\n"
             "{\"step\": 10, \"total\": 2.0, \"occupancy\": null, \"skinning\": 0.25}\n"
             "{\"step\": 20, \"total\": 1.0, \"occ");
  const std::vector<PlotSeries> series = read_loss_jsonl(path);
  ASSERT_EQ(series.size(), 3u);
  EXPECT_EQ(series[0].name, "total");
  EXPECT_EQ(series[1].name, "occupancy");
  EXPECT_EQ(series[2].name, "skinning");
  EXPECT_EQ(series[0].x, (std::vector<double>{0, 10}));
  EXPECT_EQ(series[0].y, (std::vector<double>{3, 2}));
  ASSERT_EQ(series[1].y.size(), 2u);
  EXPECT_TRUE(std::isnan(series[1].y[1]));
  EXPECT_EQ(series[2].x, (std::vector<double>{10}));

  const fs::path png = scratch("loss.png");
  EXPECT_EQ(write_loss_plot_png(path, png, "Training loss"), 3u);
  EXPECT_TRUE(fs::exists(png));
  fs::remove_all(path.parent_path());
}

TEST(LossJsonl, NamesTheFileAndLineOfABadRecord) {
  auto message_for = [](const std::string& text) {
    const fs::path path = scratch("bad.jsonl");
    write_text(path, text);
    try {
      read_loss_jsonl(path);
    } catch (const ctrlavatar::geometry::LoadError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  const std::string broken =
      message_for("{\"step\": 0, \"total\": 1}\n{\"step\": 1, total}\n{\"step\": 2, \"total\": 1}\n");
  EXPECT_NE(broken.find("bad.jsonl"), std::string::npos) << broken;
  EXPECT_NE(broken.find("line 2"), std::string::npos) << broken;
  // A bad last line that did end with its newline was written whole: an error, not a truncation.
  EXPECT_NE(message_for("{\"step\": 0, \"total\": 1}\n{\"step\": 1,\n").find("line 2"), std::string::npos);
  EXPECT_NE(message_for("[1, 2]\n").find("line 1: is not a JSON object"), std::string::npos);
  EXPECT_NE(message_for("{\"total\": 1}\n").find("\"step\""), std::string::npos);
  EXPECT_NE(message_for(std::string(100000, '[') + "\n").find("deeper"), std::string::npos);
  EXPECT_THROW(read_loss_jsonl(scratch("missing.jsonl")), ctrlavatar::geometry::LoadError);
  fs::remove_all(scratch("x").parent_path());
}
