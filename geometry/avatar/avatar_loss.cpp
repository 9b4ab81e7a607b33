#include "geometry/avatar/avatar_loss.hpp"

#include <algorithm>
#include <optional>
#include <stdexcept>
#include <string>

#include "host/ocl/kernel_profile.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::geometry {

namespace {
constexpr float kNormalEps = 1e-12f;  // F.normalize's eps

BroydenOptions with_mutation(BroydenOptions o, bool mutate) {
  o.mutate_backward = o.mutate_backward || mutate;
  return o;
}

template <class T>
ocl::Buffer<T> upload(ocl::Context& ctx, const std::vector<T>& v, const char* label) {
  return ocl::Buffer<T>(ctx, v, label);
}
}  // namespace

std::vector<int> part_initial_bones(const std::vector<BodyPart>& parts, size_t& inits) {
  inits = 0;
  for (BodyPart p : parts) inits = std::max(inits, smplx_initial_bones(p).size());
  std::vector<int> out(parts.size() * inits, -1);
  for (size_t i = 0; i < parts.size(); ++i) {
    const auto& list = smplx_initial_bones(parts[i]);
    std::copy(list.begin(), list.end(), out.begin() + long(i * inits));
  }
  return out;
}

BroydenOptions training_broyden_options() {
  BroydenOptions o;
  o.max_iterations = 50;
  o.converged = 1e-5f;
  o.diverged = 1.0f;
  o.exact_initial_jacobian = true;
  return o;
}

OccupancyPath::OccupancyPath(ocl::Context& ctx, BroydenOptions options, bool mutate_normal)
    : deformer_(ctx, options),
      program_(ctx.program("avatar_loss.cl", mutate_normal ? "-DCTRLAVATAR_MUTATE_BACKWARD=1" : "")) {}

const nn::Tensor& OccupancyPath::forward(ocl::Context& ctx, AvatarModel& model,
                                         const ocl::Buffer<float>& bones,
                                         const ocl::Buffer<float>& inverse_bones,
                                         const ocl::Buffer<float>& x_d, size_t count,
                                         const ocl::Buffer<int>& init_bones, size_t inits,
                                         const std::vector<float>& condition, bool with_gradient) {
  auto& q = ctx.queue();
  const size_t J = model.skinning().joints();
  count_ = count;
  with_gradient_ = with_gradient;
  {
    ocl::ProfilePhase phase("broyden");
    deformer_.solve(model.skinning(), bones, inverse_bones, x_d, count, init_bones, inits, roots_);
  }
  std::optional<ocl::ProfilePhase> scoring(std::in_place, "root scores");
  // Score every valid (point, initial bone) root by the logit at it (only those: most rows are
  // unused slots, diverged or duplicates); choose the best valid one.
  const size_t rows = count * inits;
  if (scores_.size() < rows) scores_ = ocl::Buffer<float>(ctx, rows, "avatar root scores");
  {
    std::vector<int> valid(rows);
    roots_.valid.download(q, valid.data(), rows);
    std::vector<cl_uint> list;
    for (size_t r = 0; r < rows; ++r)
      if (valid[r]) list.push_back(cl_uint(r));
    if (!list.empty()) {
      const size_t m = list.size();
      if (valid_rows_.size() < m) valid_rows_ = ocl::Buffer<cl_uint>(ctx, rows, "avatar valid root rows");
      valid_rows_.upload(q, list.data(), m);
      valid_x_.reshape(ctx, m, 3, 1, "avatar valid roots");
      ocl::Kernel gather(program_, "broyden_mlp_gather");
      gather.set_args(valid_rows_, roots_.x, valid_x_.buffer(), nn::u32(m));
      gather.launch1d(q, m, nn::kLocal);
      const nn::Tensor& score = model.occupancy_forward(ctx, valid_x_, condition, false);
      ocl::Kernel scatter(program_, "avatar_scatter_scores");
      scatter.set_args(valid_rows_, score.buffer(), nn::u32(m), scores_);
      scatter.launch1d(q, m, nn::kLocal);
    }
  }
  x_.reshape(ctx, count, 3, 1, "avatar chosen roots");
  if (chosen_.size() < count) {
    chosen_ = ocl::Buffer<int>(ctx, count, "avatar chosen");
    has_root_ = ocl::Buffer<std::uint8_t>(ctx, count, "avatar has root");
    jinv_ = ocl::Buffer<float>(ctx, 9 * count, "avatar J^-1");
  }
  deformer_.choose(roots_, scores_, x_.buffer(), chosen_);
  ocl::Kernel clean(program_, "avatar_clean_roots");
  clean.set_args(x_.buffer(), chosen_, nn::u32(count));
  clean.launch1d(q, count, nn::kLocal);
  {
    std::vector<int> c(count);
    chosen_.download(q, c.data(), count);
    std::vector<std::uint8_t> m(count);
    for (size_t i = 0; i < count; ++i) m[i] = c[i] >= 0 ? 1 : 0;
    has_root_.upload(q, m.data(), count);
  }
  scoring.reset();
  ocl::ProfilePhase chosen_roots("chosen roots");
  if (with_gradient) {
    const nn::Tensor& w4 = model.skinning().evaluate(ctx, x_, true);
    ocl::Kernel k(program_, "avatar_lbs_jacobian_inverse");
    k.set_args(x_.buffer(), chosen_, w4.buffer(), bones, nn::u32(count), nn::u32(J), jinv_);
    k.launch1d(q, count, nn::kLocal);
  }
  const nn::Tensor& occ = model.occupancy_forward(ctx, x_, condition, with_gradient);
  occ_ = &occ;
  // The logit (−100 without a root) in a tensor of our own, tangent slabs copied as they are.
  logits_.reshape(ctx, count, 1, occ.slabs(), "avatar logits");
  logits_.buffer().copy_from(q, occ.buffer(), occ.size());
  ocl::Kernel k(program_, "avatar_root_logit");
  k.set_args(occ.buffer(), chosen_, nn::u32(count), logits_.buffer());
  k.launch1d(q, count, nn::kLocal);
  return logits_;
}

const nn::Tensor& OccupancyPath::normals(ocl::Context& ctx) {
  if (!with_gradient_ || !occ_) throw std::logic_error("avatar normals: the last forward had no gradient");
  normals_.reshape(ctx, count_, 3, 1, "avatar normals");
  ocl::Kernel k(program_, "avatar_normal_forward");
  k.set_args(occ_->buffer(), jinv_, nn::u32(count_), kNormalEps, normals_.buffer());
  k.launch1d(ctx.queue(), count_, nn::kLocal);
  return normals_;
}

const nn::Tensor& OccupancyPath::normals_backward(ocl::Context& ctx, const nn::Tensor& d_normals) {
  d_normals_occ_.reshape(ctx, count_, 1, 4, "avatar dL/docc (normals)");
  ocl::Kernel k(program_, "avatar_normal_backward");
  k.set_args(occ_->buffer(), jinv_, d_normals.buffer(), nn::u32(count_), kNormalEps, d_normals_occ_.buffer());
  k.launch1d(ctx.queue(), count_, nn::kLocal);
  return d_normals_occ_;
}

void OccupancyPath::backward(ocl::Context& ctx, AvatarModel& model, const ocl::Buffer<float>& bones,
                             const nn::Tensor& d_occ) {
  auto& q = ctx.queue();
  if (d_occ.points() != count_ || d_occ.slabs() != (with_gradient_ ? 4u : 1u))
    throw std::invalid_argument("avatar occupancy path: backward of " + d_occ.describe() +
                                " after a forward of " + std::to_string(count_) + " points");
  // Rows without a root have a constant logit: no gradient.
  d_masked_.reshape(ctx, count_, 1, d_occ.slabs(), "avatar dL/docc masked");
  d_masked_.buffer().copy_from(q, d_occ.buffer(), d_occ.size());
  ocl::Kernel k(program_, "avatar_mask_rows");
  k.set_args(d_masked_.buffer(), chosen_, nn::u32(count_), nn::u32(d_occ.slabs()));
  k.launch1d(q, count_, nn::kLocal);
  const nn::Tensor& dx = [&]() -> const nn::Tensor& {
    ocl::ProfilePhase phase("occupancy backward");
    return model.occupancy_backward(ctx, d_masked_);
  }();
  // dL/dx_c (slab 0) through the root into the skinning MLP: implicit differentiation.
  ocl::ProfilePhase phase("implicit gradient");
  deformer_.backward(model.skinning(), bones, x_.buffer(), chosen_, dx.buffer(), count_);
}

GeometryLoss::GeometryLoss(ocl::Context& ctx, LossWeights weights, BroydenOptions options, bool mutate)
    : weights_(weights),
      occ_path_(ctx, with_mutation(options, mutate), mutate),
      normal_path_(ctx, with_mutation(options, mutate), mutate),
      bce_occ_(ctx, nn::LossKind::BCEWithLogits, nn::Reduction::Mean, weights.occupancy),
      mse_normal_(ctx, nn::LossKind::MSE, nn::Reduction::MaskedMean, weights.normal),
      bce_bone_(ctx, nn::LossKind::BCEWithLogits, nn::Reduction::Mean, weights.bone),
      mse_joint_(ctx, nn::LossKind::MSE, nn::Reduction::Mean, weights.joint),
      mse_surface_(ctx, nn::LossKind::MSE, nn::Reduction::Mean, weights.surface) {}

LossTerms GeometryLoss::evaluate(ocl::Context& ctx, AvatarModel& model, const GeometryFrame& f,
                                 bool backward) {
  const size_t J = model.skinning().joints();
  if (f.bones.size() != 12 * J)
    throw std::invalid_argument("geometry loss: the frame has " + std::to_string(f.bones.size() / 12) +
                                " bone transforms, the rig " + std::to_string(J) + " joints");
  auto need = [](bool ok, const std::string& what) {
    if (!ok) throw std::invalid_argument("geometry loss: " + what);
  };
  LossTerms t;
  ocl::Buffer<float> bones(ctx, f.bones, "frame bones"),
      inverse(ctx, invert_affine12(f.bones), "frame inverse bones");

  const size_t P = f.x_d.size() / 3;
  if (P > 0 && weights_.occupancy != 0) {
    ocl::ProfilePhase phase("occupancy loss");
    need(f.inside.size() == P && f.init_bones.size() == P * f.inits,
         "occupancy samples, labels and initial bones differ in count");
    auto xd = upload(ctx, f.x_d, "occupancy x_d");
    auto init = upload(ctx, f.init_bones, "occupancy init bones");
    const nn::Tensor& occ =
        occ_path_.forward(ctx, model, bones, inverse, xd, P, init, f.inits, f.condition, false);
    nn::Tensor target(ctx, f.inside, P, 1, 1, "occupancy labels");
    t.occupancy = bce_occ_.forward(ctx, {&occ, &target, nullptr, nullptr});
    if (backward) occ_path_.backward(ctx, model, bones, bce_occ_.backward(ctx));
  }

  const size_t N = f.normal_x_d.size() / 3;
  if (N > 0 && weights_.normal != 0) {
    ocl::ProfilePhase phase("normal loss");
    need(f.normal_target.size() == 3 * N && f.normal_init_bones.size() == N * f.inits,
         "normal samples, targets and initial bones differ in count");
    auto xd = upload(ctx, f.normal_x_d, "normal x_d");
    auto init = upload(ctx, f.normal_init_bones, "normal init bones");
    normal_path_.forward(ctx, model, bones, inverse, xd, N, init, f.inits, f.condition, true);
    const nn::Tensor& n = normal_path_.normals(ctx);
    nn::Tensor target(ctx, f.normal_target, N, 3, 1, "normal targets");
    t.normal = mse_normal_.forward(ctx, {&n, &target, nullptr, &normal_path_.has_root()});
    if (backward)
      normal_path_.backward(ctx, model, bones, normal_path_.normals_backward(ctx, mse_normal_.backward(ctx)));
  }

  const size_t B = f.bone_x_c.size() / 3;
  if (B > 0 && weights_.bone != 0) {
    ocl::ProfilePhase phase("bone loss");
    nn::Tensor x(ctx, f.bone_x_c, B, 3, 1, "bone points");
    nn::Tensor ones(ctx, std::vector<float>(B, 1.0f), B, 1, 1, "bone labels");
    const nn::Tensor& occ = model.occupancy_forward(ctx, x, f.condition, false);
    t.bone = bce_bone_.forward(ctx, {&occ, &ones, nullptr, nullptr});
    if (backward) model.occupancy_backward(ctx, bce_bone_.backward(ctx));
  }

  const size_t K = f.joint_x_c.size() / 3;
  if (K > 0 && weights_.joint != 0) {
    ocl::ProfilePhase phase("joint loss");
    need(f.joint_index.size() == K, "joint positions and indices differ in count");
    std::vector<float> onehot(K * J, 0.0f);
    for (size_t k = 0; k < K; ++k) {
      need(f.joint_index[k] >= 0 && size_t(f.joint_index[k]) < J,
           "joint index " + std::to_string(f.joint_index[k]) + " is not a joint");
      onehot[k * J + size_t(f.joint_index[k])] = 1.0f;
    }
    nn::Tensor x(ctx, f.joint_x_c, K, 3, 1, "joint points"), target(ctx, onehot, K, J, 1, "joint one-hot");
    const nn::Tensor& w = model.skinning().evaluate(ctx, x, false);
    t.joint = mse_joint_.forward(ctx, {&w, &target, nullptr, nullptr});
    if (backward) model.skinning().backward(ctx, mse_joint_.backward(ctx));
  }

  const size_t V = f.surface_x_c.size() / 3;
  if (V > 0 && weights_.surface != 0) {
    ocl::ProfilePhase phase("surface loss");
    need(f.surface_weights.size() == V * J, "surface vertices and weights differ in count");
    nn::Tensor x(ctx, f.surface_x_c, V, 3, 1, "surface points"),
        target(ctx, f.surface_weights, V, J, 1, "surface weights");
    const nn::Tensor& w = model.skinning().evaluate(ctx, x, false);
    t.surface = mse_surface_.forward(ctx, {&w, &target, nullptr, nullptr});
    if (backward) model.skinning().backward(ctx, mse_surface_.backward(ctx));
  }
  ctx.queue().finish();  // the frame's temporary buffers are released on return
  return t;
}

}  // namespace ctrlavatar::geometry
