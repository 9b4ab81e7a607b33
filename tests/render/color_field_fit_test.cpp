// The colour field's warm start (render/color_field_fit.hpp): fitted to a smooth colour function of
// the position on random points, the MSE over EVERY point (not only the last batch) falls tenfold;
// vertices without a target do not pull the field (half the points given the wrong colour and
// flagged off leave the fit as good, and the same points flagged on make it measurably worse: the
// check can fail); two runs are bit-identical; bad inputs are refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>
#include <vector>

#include "render/color_field.hpp"
#include "render/color_field_fit.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using render::ColourField;

namespace {

nn::MlpConfig small_config() {
  nn::MlpConfig c = ColourField::load_config(CTRLAVATAR_SOURCE_DIR "/nn/configs/colour.json");
  c.hidden = 32;
  c.layers = 3;
  c.skip.clear();
  c.frequencies = 3;
  return c;
}

struct Scene {
  std::vector<float> x, n, target;
};

// Points in a body-sized box with unit normals; the target varies smoothly with the position.
Scene scene(size_t V) {
  Scene s;
  s.x = test::random_floats(3 * V, 11, -0.8f, 0.8f);
  s.n = test::random_floats(3 * V, 12, -1.0f, 1.0f);
  s.target.resize(3 * V);
  for (size_t v = 0; v < V; ++v) {
    double len = 0;
    for (int k = 0; k < 3; ++k) len += double(s.n[3 * v + k]) * s.n[3 * v + k];
    for (int k = 0; k < 3; ++k) s.n[3 * v + k] = float(s.n[3 * v + k] / std::sqrt(len));
    const double a = s.x[3 * v], b = s.x[3 * v + 1], c = s.x[3 * v + 2];
    s.target[3 * v] = float(0.5 + 0.35 * std::sin(3.0 * a + b));
    s.target[3 * v + 1] = float(0.5 + 0.35 * std::cos(2.0 * b - c));
    s.target[3 * v + 2] = float(0.3 + 0.4 * (a * a + c * c));
  }
  return s;
}

double mse_on(const std::vector<float>& colours, const std::vector<float>& target, size_t first,
              size_t count) {
  double sum = 0;
  for (size_t j = 3 * first; j < 3 * (first + count); ++j) {
    const double r = double(colours[j]) - double(target[j]);
    sum += r * r;
  }
  return sum / double(3 * count);
}

render::VertexColourFitOptions options() {
  render::VertexColourFitOptions o;
  o.steps = 150;
  o.batch = 512;
  o.lr = 1e-2f;
  o.seed = 7;
  return o;
}

}  // namespace

TEST(VertexColourFit, FitsEveryPointNotOnlyTheBatch) {
  auto& ctx = test::context();
  const size_t V = 3000;
  const Scene s = scene(V);
  ColourField field(ctx, small_config());
  field.initialize(ctx, 3);
  std::vector<float> before = field.forward(ctx, s.x, s.n);
  const double mse_before = mse_on(before, s.target, 0, V);
  const auto r = render::fit_vertex_colours(ctx, field, s.x, s.n, s.target, {}, options());
  EXPECT_EQ(r.steps, 150u);
  EXPECT_EQ(r.vertices, V);
  EXPECT_LT(r.last_mse, r.first_mse);
  const std::vector<float> after = field.forward(ctx, s.x, s.n);
  const double mse_after = mse_on(after, s.target, 0, V);
  EXPECT_LT(mse_after, mse_before / 10) << "before " << mse_before << " after " << mse_after;
  EXPECT_LT(mse_after, 2e-3);
}

TEST(VertexColourFit, VerticesWithoutATargetDoNotPull) {
  auto& ctx = test::context();
  const size_t V = 3000, half = V / 2;
  const Scene s = scene(V);
  // The second half is given the opposite colour: flagged off it must not matter.
  std::vector<float> corrupted = s.target;
  for (size_t j = 3 * half; j < 3 * V; ++j) corrupted[j] = 1.0f - corrupted[j];
  std::vector<std::uint8_t> first_half(V, 0);
  for (size_t v = 0; v < half; ++v) first_half[v] = 1;

  auto fitted_mse = [&](const std::vector<std::uint8_t>& flags) {
    ColourField field(ctx, small_config());
    field.initialize(ctx, 3);
    render::fit_vertex_colours(ctx, field, s.x, s.n, corrupted, flags, options());
    return mse_on(field.forward(ctx, s.x, s.n), s.target, 0, half);
  };
  const double masked = fitted_mse(first_half);
  const double unmasked = fitted_mse({});  // every vertex, the wrong colours included
  EXPECT_LT(masked, 4e-3);
  EXPECT_GT(unmasked, 4 * masked) << "masked " << masked << " unmasked " << unmasked;
}

TEST(VertexColourFit, BitIdenticalReruns) {
  auto& ctx = test::context();
  const Scene s = scene(1000);
  auto run = [&] {
    ColourField field(ctx, small_config());
    field.initialize(ctx, 5);
    auto o = options();
    o.steps = 20;
    render::fit_vertex_colours(ctx, field, s.x, s.n, s.target, {}, o);
    return field.store().params().download(ctx.queue());
  };
  EXPECT_EQ(run(), run());
}

TEST(VertexColourFit, RefusesBadInput) {
  auto& ctx = test::context();
  const Scene s = scene(100);
  ColourField field(ctx, small_config());
  field.initialize(ctx, 1);
  const auto o = options();
  auto message = [&](const std::vector<float>& t, const std::vector<std::uint8_t>& flags) {
    try {
      render::fit_vertex_colours(ctx, field, s.x, s.n, t, flags, o);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(std::vector<float>(s.target.begin(), s.target.end() - 3), {}).find("target values"),
            std::string::npos);
  std::vector<float> bright = s.target;
  bright[3 * 17 + 1] = 1.5f;
  EXPECT_NE(message(bright, {}).find("vertex 17"), std::string::npos);
  EXPECT_NE(message(s.target, std::vector<std::uint8_t>(100, 0)).find("no vertex has a target"),
            std::string::npos);
  EXPECT_NE(message(s.target, std::vector<std::uint8_t>(99, 1)).find("has_target"), std::string::npos);
}
