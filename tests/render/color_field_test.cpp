// The colour field (render/color_field.hpp) against the float64 MLP reference (tests/nn/reference.hpp):
// its colours, and its parameter gradient against central differences of a random linear loss
// L = Σ r·c (r away from zero) — on a small config for every parameter, on the reference config
// (nn/configs/colour.json) for a sample of each tensor; outputs poisoned before each run; odd
// vertex counts and chunked runs (recomputation) agreeing with one chunk; a mutated backward that
// the check catches; bit-identical reruns; checkpoints round-trip and refuse another config.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>
#include <vector>

#include "nn/checkpoint.hpp"
#include "render/color_field.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using render::ColourField;

namespace {

nn::MlpConfig reference_config() {
  return ColourField::load_config(CTRLAVATAR_SOURCE_DIR "/nn/configs/colour.json");
}

// The same shape of network, small: PE₂ of six inputs (30), 6 × 40, skip at 3, sigmoid.
nn::MlpConfig small_config() {
  nn::MlpConfig c = reference_config();
  c.hidden = 40;
  c.frequencies = 2;
  return c;
}

struct Points {
  std::vector<float> x, n;
};
// Positions in a body-sized box, unit normals in random directions.
Points random_points(size_t V, unsigned seed) {
  Points p;
  p.x = test::random_floats(3 * V, seed, -0.9f, 0.9f);
  p.n = test::random_floats(3 * V, seed + 1, -1.0f, 1.0f);
  for (size_t v = 0; v < V; ++v) {
    const double len = std::sqrt(double(p.n[3 * v]) * p.n[3 * v] + double(p.n[3 * v + 1]) * p.n[3 * v + 1] +
                                 double(p.n[3 * v + 2]) * p.n[3 * v + 2]);
    for (int k = 0; k < 3; ++k) p.n[3 * v + k] = float(p.n[3 * v + k] / len);
  }
  return p;
}

nnref::HT packed(const Points& p) {
  const size_t V = p.x.size() / 3;
  nnref::HT t(V, 6);
  for (size_t v = 0; v < V; ++v)
    for (int k = 0; k < 3; ++k) t.at(0, v, k) = p.x[3 * v + k], t.at(0, v, 3 + k) = p.n[3 * v + k];
  return t;
}

struct FieldRun {
  std::vector<float> colours, grads;
};

// Zeroed gradients, poisoned outputs, forward, backward of Σ r·c.
FieldRun run_device(ColourField& f, const Points& p, const std::vector<float>& r) {
  auto& ctx = test::context();
  f.set_points(ctx, p.x, p.n);
  const_cast<ocl::Buffer<float>&>(f.forward(ctx)).poison(ctx.queue());  // the next forward must write all
  f.store().zero_grad(ctx.queue());
  FieldRun out;
  out.colours = f.forward(ctx).download(ctx.queue());
  ocl::Buffer<float> d(ctx, r, "dL/dc");
  f.backward(ctx, d);
  out.grads = f.store().download_grads(ctx.queue());
  return out;
}

// Central differences of Σ r·c(θ) at the chosen parameter indices.
std::vector<double> fd_grads(const nn::MlpConfig& c, std::vector<double> params, const nnref::HT& in,
                             const std::vector<float>& r, const std::vector<size_t>& which) {
  const std::vector<double> rd(r.begin(), r.end());
  std::vector<double> g;
  for (size_t i : which) {
    const auto one =
        test::finite_differences(params, i, i + 1, [&] { return nnref::dot(nnref::mlp(c, params, in), rd); });
    g.push_back(one[0]);
  }
  return g;
}

// Up to `per_view` evenly spaced indices of every parameter tensor (all of a small one).
std::vector<size_t> sample(const nn::ParameterStore& s, size_t per_view) {
  std::vector<size_t> idx;
  for (const auto& v : s.views()) {
    const size_t step = std::max<size_t>(1, v.count / per_view);
    for (size_t k = step / 2; k < v.count; k += step) idx.push_back(v.offset + k);
  }
  return idx;
}

test::Check check_field(const nn::MlpConfig& c, size_t V, size_t per_view, const std::string& options,
                        size_t chunk, unsigned seed) {
  auto& ctx = test::context();
  ColourField f(ctx, c, options);
  f.initialize(ctx, seed);
  f.set_chunk_points(chunk);
  const Points p = random_points(V, seed + 10);
  const auto r = nnref::away_from_zero(3 * V, seed + 20, 0.3f, 1.0f);
  const FieldRun d = run_device(f, p, r);
  const auto params = test::to_double(f.store().download_params(ctx.queue()));
  const auto in = packed(p);
  // The colours themselves first: the device forward is the reference's network.
  const auto want = nnref::mlp(c, params, in);
  for (size_t i = 0; i < d.colours.size(); ++i) EXPECT_NEAR(d.colours[i], want.v[i], 2e-5) << "colour " << i;
  const auto idx = sample(f.store(), per_view);
  const auto fd = fd_grads(c, params, in, r, idx);
  std::vector<double> got;
  for (size_t i : idx) got.push_back(d.grads[i]);
  return test::compare(got, fd, "colour field dL/dθ");
}

}  // namespace

TEST(ColourField, ReferenceConfigIsTheReferencesNetwork) {
  const auto c = reference_config();
  EXPECT_EQ(c.input, 6u);
  EXPECT_EQ(c.encoded_input(), 126u);  // PE₁₀ of [xyz, normal]
  EXPECT_EQ(c.hidden, 256u);
  EXPECT_EQ(c.layers, 6u);
  ASSERT_EQ(c.skip.size(), 1u);
  EXPECT_EQ(c.skip[0], 3u);
  EXPECT_EQ(c.output, 3u);
  EXPECT_EQ(c.output_activation, nn::ActivationKind::Sigmoid);
  EXPECT_EQ(c.activation, nn::ActivationKind::Softplus);
  EXPECT_FLOAT_EQ(c.beta, 100.0f);
  EXPECT_TRUE(c.weight_norm);
}

TEST(ColourField, RejectsAConfigThatIsNotAColourField) {
  auto c = reference_config();
  c.output_activation = nn::ActivationKind::Identity;
  try {
    ColourField::validate(c, "x.json");
    FAIL() << "accepted an identity output";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sigmoid"), std::string::npos) << e.what();
  }
  c = reference_config();
  c.input = 3;
  EXPECT_THROW(ColourField::validate(c, "x.json"), std::invalid_argument);
}

TEST(ColourField, SmallConfigGradientMatchesFiniteDifferencesEverywhere) {
  EXPECT_GRAD_OK(check_field(small_config(), 7, 1u << 30, "", 0, 3));
}

TEST(ColourField, ReferenceConfigGradientMatchesFiniteDifferences) {
  EXPECT_GRAD_OK(check_field(reference_config(), 5, 8, "", 0, 5));
}

TEST(ColourField, ChunkedRunsRecomputeAndAgree) {
  auto& ctx = test::context();
  const auto c = small_config();
  const size_t V = 23;  // chunks of 4: five full ones and a tail of 3
  const Points p = random_points(V, 40);
  const auto r = nnref::away_from_zero(3 * V, 41, 0.3f, 1.0f);
  ColourField whole(ctx, c), chunked(ctx, c);
  whole.initialize(ctx, 9);
  chunked.initialize(ctx, 9);
  chunked.set_chunk_points(4);
  const FieldRun a = run_device(whole, p, r), b = run_device(chunked, p, r);
  ASSERT_EQ(a.colours.size(), b.colours.size());
  for (size_t i = 0; i < a.colours.size(); ++i) EXPECT_NEAR(a.colours[i], b.colours[i], 1e-6) << i;
  std::vector<double> ga(a.grads.begin(), a.grads.end()), gb(b.grads.begin(), b.grads.end());
  EXPECT_GRAD_OK(test::compare(gb, ga, "chunked vs whole"));
  // And the chunked gradient against finite differences.
  EXPECT_GRAD_OK(check_field(c, 11, 1u << 30, "", 4, 12));
}

TEST(ColourField, RowsEvaluateOnlyThoseVertices) {
  auto& ctx = test::context();
  const auto c = small_config();
  const size_t V = 23;
  const Points p = random_points(V, 50);
  const auto r = nnref::away_from_zero(3 * V, 51, 0.3f, 1.0f);
  const std::vector<uint32_t> rows{20, 3, 7, 11, 0, 16};
  ColourField whole(ctx, c), part(ctx, c);
  whole.initialize(ctx, 5);
  part.initialize(ctx, 5);
  part.set_chunk_points(4);  // two chunks of rows: the recomputation path too
  const FieldRun a = run_device(whole, p, r);

  part.set_points(ctx, p.x, p.n);
  part.set_rows(ctx, rows);
  EXPECT_EQ(part.row_count(), rows.size());
  // Poison the colours after one forward; the next must write the rows and nothing else.
  auto& out = const_cast<ocl::Buffer<float>&>(part.forward(ctx));
  out.poison(ctx.queue());
  const std::vector<float> before = out.download(ctx.queue());
  part.store().zero_grad(ctx.queue());
  const std::vector<float> colours = part.forward(ctx).download(ctx.queue());
  std::vector<uint8_t> is_row(V, 0);
  for (uint32_t v : rows) is_row[v] = 1;
  for (size_t v = 0; v < V; ++v)
    for (int k = 0; k < 3; ++k) {
      const size_t i = 3 * v + size_t(k);
      if (is_row[v])
        EXPECT_NEAR(colours[i], a.colours[i], 1e-6) << "row vertex " << v;
      else
        EXPECT_EQ(std::memcmp(&colours[i], &before[i], sizeof(float)), 0) << "vertex " << v << " was written";
    }
  // The gradient: the whole field's with dL/dc zero outside the rows.
  ocl::Buffer<float> d(ctx, r, "dL/dc");
  part.backward(ctx, d);
  const auto g_part = part.store().download_grads(ctx.queue());
  std::vector<float> r_rows(3 * V, 0.0f);
  for (uint32_t v : rows)
    for (int k = 0; k < 3; ++k) r_rows[3 * v + k] = r[3 * v + k];
  const FieldRun masked = run_device(whole, p, r_rows);
  std::vector<double> gp(g_part.begin(), g_part.end()), gm(masked.grads.begin(), masked.grads.end());
  EXPECT_GRAD_OK(test::compare(gp, gm, "rows vs masked whole"));
  // A gradient over every vertex differs: the rows really are a subset.
  std::vector<double> ga(a.grads.begin(), a.grads.end());
  EXPECT_GT(test::compare(gp, ga, "rows vs whole").failed, 0u);

  EXPECT_THROW(part.set_rows(ctx, {0, uint32_t(V)}), std::invalid_argument);
  part.set_points(ctx, p.x, p.n);  // every vertex again
  EXPECT_EQ(part.row_count(), V);
}

TEST(ColourField, MutatedBackwardIsCaught) {
  const auto check = check_field(small_config(), 7, 1u << 30, "-DCTRLAVATAR_MUTATE_BACKWARD=1", 0, 3);
  EXPECT_GT(check.failed, check.checked / 4)
      << "the mutation dropped the blue gradient, yet the check passed";
}

TEST(ColourField, RerunsAreBitIdentical) {
  auto& ctx = test::context();
  ColourField f(ctx, small_config());
  f.initialize(ctx, 77);
  const Points p = random_points(31, 78);
  const auto r = nnref::away_from_zero(3 * 31, 79, 0.3f, 1.0f);
  const FieldRun a = run_device(f, p, r), b = run_device(f, p, r);
  EXPECT_EQ(a.colours, b.colours);
  EXPECT_EQ(a.grads, b.grads);
}

TEST(ColourField, CheckpointRoundTripsAndRefusesAnotherNetwork) {
  auto& ctx = test::context();
  const auto dir = test::temp_dir("colour_ckpt");
  const Points p = random_points(9, 90);
  ColourField f(ctx, small_config());
  f.initialize(ctx, 91);
  nn::Adam adam(ctx, f.store(), {});
  const auto before = f.forward(ctx, p.x, p.n);
  f.save(ctx, dir / "colour.ckpt", adam);

  ColourField g(ctx, small_config());
  g.initialize(ctx, 92);
  nn::Adam adam_g(ctx, g.store(), {});
  EXPECT_NE(g.forward(ctx, p.x, p.n), before);
  g.load(ctx, dir / "colour.ckpt", adam_g);
  EXPECT_EQ(g.forward(ctx, p.x, p.n), before);

  auto other = small_config();
  other.hidden = 48;
  ColourField h(ctx, other);
  nn::Adam adam_h(ctx, h.store(), {});
  EXPECT_THROW(h.load(ctx, dir / "colour.ckpt", adam_h), nn::CheckpointError);
}

TEST(ColourField, NamesBadPoints) {
  auto& ctx = test::context();
  ColourField f(ctx, small_config());
  std::vector<float> x(9, 0.1f), n(9, 0.5f);
  x[4] = NAN;
  try {
    f.set_points(ctx, x, n);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("positions: vertex 1"), std::string::npos) << e.what();
  }
  EXPECT_THROW(f.set_points(ctx, x, std::vector<float>(6, 0.5f)), std::invalid_argument);
}
