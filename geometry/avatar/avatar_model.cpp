#include "geometry/avatar/avatar_model.hpp"

#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>

#include "host/ocl/kernel_profile.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::geometry {

std::vector<float> pose_condition(const std::vector<float>& body_pose, const std::vector<float>& expression) {
  if (body_pose.size() != kBodyPoseWidth)
    throw std::invalid_argument("pose condition: body_pose has " + std::to_string(body_pose.size()) +
                                " values, expected " + std::to_string(kBodyPoseWidth));
  if (expression.size() != kExpressionWidth)
    throw std::invalid_argument("pose condition: expression has " + std::to_string(expression.size()) +
                                " values, expected " + std::to_string(kExpressionWidth));
  std::vector<float> c;
  c.reserve(kConditionWidth);
  for (float v : body_pose) c.push_back(float(double(v) / M_PI));
  c.insert(c.end(), expression.begin(), expression.end());
  return c;
}

AvatarConfig AvatarConfig::load(const std::filesystem::path& dir, const nn::KinematicTree& tree, bool idn) {
  AvatarConfig c;
  c.skinning = nn::MlpConfig::load(dir / "skinning.json");
  c.skinning.output = tree.logits();
  c.occupancy = nn::MlpConfig::load(dir / "occupancy.json");
  c.f_cond = nn::MlpConfig::load(dir / "f_cond.json");
  c.f_delta = nn::MlpConfig::load(dir / "f_delta.json");
  c.idn = idn;
  c.validate(tree);
  return c;
}

void AvatarConfig::validate(const nn::KinematicTree& tree) const {
  auto fail = [](const std::string& what) { throw std::invalid_argument("avatar config: " + what); };
  if (skinning.input != 3 || skinning.output != tree.logits())
    fail("skinning maps " + std::to_string(skinning.input) + " -> " + std::to_string(skinning.output) +
         ", the rig needs 3 -> " + std::to_string(tree.logits()));
  if (occupancy.input != 3 || occupancy.output != 1)
    fail("occupancy maps " + std::to_string(occupancy.input) + " -> " + std::to_string(occupancy.output) +
         ", needs 3 -> 1");
  // A skip layer re-feeds the encoded input, so the layer before it outputs hidden − encoded.
  auto skips_fit = [&](const char* name, const nn::MlpConfig& m) {
    if (!m.skip.empty() && m.hidden <= m.encoded_input())
      fail(std::string(name) + " has a skip layer but its hidden width " + std::to_string(m.hidden) +
           " is not above its encoded input " + std::to_string(m.encoded_input()));
  };
  skips_fit("occupancy", occupancy);
  if (!idn) return;
  skips_fit("f_delta", f_delta);
  const size_t pe = 3 * (1 + 2 * fusion_frequencies);
  if (f_cond.input != kConditionWidth || f_cond.output != pe || f_cond.frequencies != 0)
    fail("f_cond maps " + std::to_string(f_cond.input) + " -> " + std::to_string(f_cond.output) + ", needs " +
         std::to_string(kConditionWidth) + " -> " + std::to_string(pe) + " without an encoding");
  if (f_delta.input != 2 * pe || f_delta.output != 3 || f_delta.frequencies != 0)
    fail("f_delta maps " + std::to_string(f_delta.input) + " -> " + std::to_string(f_delta.output) +
         ", needs " + std::to_string(2 * pe) + " -> 3 without an encoding");
}

AvatarModel::AvatarModel(ocl::Context& ctx, AvatarConfig config, nn::KinematicTree tree)
    : config_(std::move(config)),
      tangents_(ctx, {0, 1, 2}),
      add_(ctx),
      axpy_(ctx.program("avatar_model.cl", config_.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : ""),
            "avatar_axpy"),
      scale_(ctx.program("avatar_model.cl", config_.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : ""),
             "avatar_scale"),
      broadcast_(
          ctx.program("avatar_model.cl", config_.mutate_backward ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : ""),
          "avatar_broadcast_row") {
  config_.validate(tree);
  skinning_ = std::make_unique<SkinningField>(ctx, store_, config_.skinning, std::move(tree), "skinning.");
  occupancy_ = std::make_unique<nn::Mlp>(ctx, store_, config_.occupancy, "occupancy.");
  if (config_.idn) {
    f_cond_ = std::make_unique<nn::Mlp>(ctx, store_, config_.f_cond, "f_cond.");
    f_cond_->set_input_gradient(false);  // the condition is data
    f_delta_ = std::make_unique<nn::Mlp>(ctx, store_, config_.f_delta, "f_delta.");
    encoding_ = std::make_unique<nn::FrequencyEncoding>(ctx, 3, config_.fusion_frequencies);
    hadamard_ = std::make_unique<nn::Hadamard>(ctx);
    const size_t pe = encoding_->output_features();
    fusion_ = std::make_unique<nn::Concat>(ctx, pe, pe, 1.0f);
  }
  store_.allocate(ctx);
}

void AvatarModel::initialize(ocl::Context& ctx, std::uint64_t seed) {
  skinning_->initialize(ctx, seed);
  occupancy_->initialize(ctx, seed + 1);
  if (f_cond_) f_cond_->initialize(ctx, seed + 2);
  if (f_delta_) f_delta_->initialize(ctx, seed + 3);
}

const nn::Tensor& AvatarModel::occupancy_forward(ocl::Context& ctx, const nn::Tensor& x_c,
                                                 const std::vector<float>& condition, bool with_gradient) {
  if (x_c.features() != 3 || x_c.slabs() != 1)
    throw std::invalid_argument("avatar occupancy: x_c must be points x 3 with one slab, got " +
                                x_c.describe());
  const nn::Tensor& x = with_gradient ? tangents_.seed(ctx, x_c) : x_c;
  x_c_ = &x;
  if (!config_.idn) {
    x_o_ = &x;
    ocl::ProfilePhase phase(kOccupancyPhase);
    return occupancy_->forward(ctx, x);
  }
  if (condition.size() != kConditionWidth)
    throw std::invalid_argument("avatar occupancy: the pose condition has " +
                                std::to_string(condition.size()) + " values, expected " +
                                std::to_string(kConditionWidth));
  // The condition per point (and zero tangents: it does not depend on x_c), so f_cond's output
  // meets PE₄(x_c) row for row in the Hadamard product.
  std::optional<ocl::ProfilePhase> idn_phase(std::in_place, kIdnPhase);
  const size_t P = x.points(), S = x.slabs();
  std::vector<float> host(P * kConditionWidth * S, 0.0f);
  for (size_t p = 0; p < P; ++p)
    for (size_t k = 0; k < kConditionWidth; ++k) host[p * kConditionWidth + k] = condition[k];
  condition_.reshape(ctx, P, kConditionWidth, S, "avatar condition");
  condition_.upload(ctx.queue(), host);

  x_o_ = &idn_x_o(ctx, x, f_cond_->forward(ctx, condition_));
  idn_phase.reset();
  ocl::ProfilePhase phase(kOccupancyPhase);
  return occupancy_->forward(ctx, x_o_t_);
}

const nn::Tensor& AvatarModel::occupancy_backward(ocl::Context& ctx, const nn::Tensor& d_occ) {
  if (!x_c_) throw std::logic_error("avatar occupancy: backward before forward");
  const nn::Tensor& d_xo = [&]() -> const nn::Tensor& {
    ocl::ProfilePhase phase(kOccupancyPhase);
    return occupancy_->backward(ctx, d_occ);
  }();
  const size_t n = d_xo.size();
  d_x_c_.reshape(ctx, d_xo.points(), 3, d_xo.slabs(), "avatar dL/dx_c");
  d_x_c_.buffer().copy_from(ctx.queue(), d_xo.buffer(), n);
  if (!config_.idn) return d_x_c_;
  ocl::ProfilePhase phase(kIdnPhase);
  // dL/df_delta = s·dL/dx_o; back through f_delta and the fusion [a ⊙ c, c].
  d_delta_.reshape(ctx, d_xo.points(), 3, d_xo.slabs(), "avatar dL/ddelta");
  scale_.set_args(d_xo.buffer(), d_delta_.buffer(), config_.delta_scale, nn::u32(n));
  scale_.launch1d(ctx.queue(), n, nn::kLocal);
  fusion_->backward(ctx, f_delta_->backward(ctx, d_delta_));
  hadamard_->backward(ctx, fusion_->d_a());
  // f_cond's output feeds both halves of the fusion: its gradient is the sum.
  const nn::Tensor& db = fusion_->d_b();
  d_cond_.reshape(ctx, db.points(), db.features(), db.slabs(), "avatar dL/dc");
  d_cond_.buffer().copy_from(ctx.queue(), db.buffer(), db.size());
  add_.run(ctx, d_cond_.buffer(), hadamard_->d_b().buffer(), d_cond_.size());
  f_cond_->backward(ctx, d_cond_);
  // dL/dx_c = dL/dx_o + (through PE₄(x_c) in the fusion).
  const nn::Tensor& d_pe = encoding_->backward(ctx, hadamard_->d_a());
  add_.run(ctx, d_x_c_.buffer(), d_pe.buffer(), n);
  return d_x_c_;
}

// x_o = x + s·f_delta([PE(x) ⊙ c, c]) for a (seeded) x and f_cond's output c of the same shape:
// the part of the IDN that occupancy_forward and delta_forward share.
const nn::Tensor& AvatarModel::idn_x_o(ocl::Context& ctx, const nn::Tensor& x, const nn::Tensor& c) {
  const nn::Tensor& pe = encoding_->forward(ctx, x);
  const nn::Tensor& fused = fusion_->forward(ctx, hadamard_->forward(ctx, pe, c), c);
  const nn::Tensor& delta = f_delta_->forward(ctx, fused);
  x_o_t_.reshape(ctx, x.points(), 3, x.slabs(), "avatar x_o");
  const size_t n = x_o_t_.size();
  axpy_.set_args(x.buffer(), delta.buffer(), x_o_t_.buffer(), config_.delta_scale, nn::u32(n));
  axpy_.launch1d(ctx.queue(), n, nn::kLocal);
  return x_o_t_;
}

const nn::Tensor& AvatarModel::delta_forward(ocl::Context& ctx, const nn::Tensor& x_c,
                                             const std::vector<float>& condition, bool with_jacobian) {
  if (x_c.features() != 3 || x_c.slabs() != 1)
    throw std::invalid_argument("avatar delta: x_c must be points x 3 with one slab, got " + x_c.describe());
  x_c_ = nullptr;  // the layers' state is this call's now: no occupancy_backward may follow
  const nn::Tensor& x = with_jacobian ? tangents_.seed(ctx, x_c) : x_c;
  if (!config_.idn) {
    x_o_ = &x;
    return x;
  }
  if (condition.size() != kConditionWidth)
    throw std::invalid_argument("avatar delta: the pose condition has " + std::to_string(condition.size()) +
                                " values, expected " + std::to_string(kConditionWidth));
  ocl::ProfilePhase phase(kIdnPhase);
  // f_cond does not depend on x_c: one row per call (not cached: the parameters may have changed),
  // broadcast to every point with zero tangents.
  cond_row_in_.reshape(ctx, 1, kConditionWidth, 1, "avatar condition row");
  cond_row_in_.upload(ctx.queue(), condition);
  const nn::Tensor& c1 = f_cond_->forward(ctx, cond_row_in_);
  const size_t P = x.points(), S = x.slabs(), F = c1.features();
  cond_rows_.reshape(ctx, P, F, S, "avatar f_cond rows");
  broadcast_.set_args(c1.buffer(), cond_rows_.buffer(), nn::u32(F), nn::u32(P), nn::u32(cond_rows_.size()));
  broadcast_.launch1d(ctx.queue(), cond_rows_.size(), nn::kLocal);
  x_o_ = &idn_x_o(ctx, x, cond_rows_);
  return *x_o_;
}

}  // namespace ctrlavatar::geometry
