#pragma once
// The avatar of the geometry stage (CtrlAvatar, ../shared/spec/REFERENCE.md "Networks"): three
// fields in one ParameterStore (one flat parameter and gradient buffer for the optimizer):
//   skinning  w(x_c)                 SkinningField (MLP + hierarchical softmax), prefix "skinning."
//   occupancy f_occ(x_o)             MLP on PE₄(x_o), geometric init, one logit, prefix "occupancy."
//   IDN       c  = f_cond([θ_body/π (63), ψ (10)])             (73 → 27, plain Linear, "f_cond.")
//             u  = [PE₄(x_c) ⊙ c, c]                           (Hadamard fusion, 54 wide)
//             x_o = x_c + 0.1·f_delta(u)                       (54 → 3, "f_delta.")
// and without the IDN (--no-idn, the ablation) x_o = x_c: f_cond and f_delta are not declared.
// The occupancy path runs with or without forward-mode tangents: with them it returns the logit
// and its gradient ∂occ/∂x_c THROUGH the delta (∂x_o/∂x_c = I + 0.1·∂f_delta/∂x_c), which is what
// the normal loss differentiates (REFERENCE.md defect 5: the reference's normal ignored the delta).
// backward() is the reverse mode of value and tangents: a loss on the logit and on its gradient
// reaches every parameter of occupancy, f_delta and f_cond, and returns dL/dx_c (for the implicit
// gradient of the deformer's roots). delta_forward evaluates x_o = x_c + 0.1·f_delta alone (with its
// Jacobian columns), for posing by IDN⁻¹ (avatar_posing.hpp). Math: docs/kernels.md "## geometry/avatar".
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <vector>

#include "geometry/fields/skinning_field.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/hierarchical_softmax.hpp"
#include "nn/layers.hpp"
#include "nn/mlp.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::geometry {

// The pose condition of f_cond: SMPL-X body_pose (21 joints × 3 axis-angle) / π, then 10 expressions.
constexpr size_t kBodyPoseWidth = 63, kExpressionWidth = 10, kConditionWidth = 73;
std::vector<float> pose_condition(const std::vector<float>& body_pose, const std::vector<float>& expression);

struct AvatarConfig {
  nn::MlpConfig skinning, occupancy, f_cond, f_delta;
  bool idn = true;           // false: x_o = x_c (--no-idn)
  float delta_scale = 0.1f;  // x_o = x_c + delta_scale·f_delta
  size_t fusion_frequencies = 4;
  bool mutate_backward = false;  // test-only: a deliberately wrong delta backward

  // nn/configs/{skinning,occupancy,f_cond,f_delta}.json from `dir`, the skinning output set to the tree.
  static AvatarConfig load(const std::filesystem::path& dir, const nn::KinematicTree& tree, bool idn = true);
  // Throws std::invalid_argument naming the network whose widths do not chain.
  void validate(const nn::KinematicTree& tree) const;
};

class AvatarModel {
 public:
  // Profile phases (host/ocl/kernel_profile.hpp): the IDN (f_cond, fusion, f_delta) and the
  // occupancy network, forward and backward; the skinning field books its own.
  static constexpr const char* kIdnPhase = "idn";
  static constexpr const char* kOccupancyPhase = "occupancy field";
  AvatarModel(ocl::Context& ctx, AvatarConfig config, nn::KinematicTree tree);
  // Deterministic initial parameters from the seed (each network its own derived seed).
  void initialize(ocl::Context& ctx, std::uint64_t seed);

  const AvatarConfig& config() const { return config_; }
  nn::ParameterStore& store() { return store_; }
  SkinningField& skinning() { return *skinning_; }
  nn::Mlp& occupancy() { return *occupancy_; }
  nn::Mlp* f_cond() { return f_cond_.get(); }    // null without the IDN
  nn::Mlp* f_delta() { return f_delta_.get(); }  // null without the IDN

  // Occupancy logits at canonical points x_c (P × 3, one slab) for one pose condition (73 values,
  // pose_condition()). with_gradient: the result has 4 slabs (occ, ∂occ/∂x, ∂occ/∂y, ∂occ/∂z, each
  // P × 1, total derivatives through the delta). x_c must stay alive and unchanged until backward.
  const nn::Tensor& occupancy_forward(ocl::Context& ctx, const nn::Tensor& x_c,
                                      const std::vector<float>& condition, bool with_gradient);
  // x_o of the last occupancy_forward (same slabs as its result: value, then ∂x_o/∂x_c columns).
  const nn::Tensor& x_o() const { return *x_o_; }
  // ADDS the parameter gradients of a loss with dL/d(result) = d_occ (the result's shape) and
  // returns dL/dx_c: P × 3, slab 0 (the further slabs, gradients of the constant tangent seeds,
  // are to be ignored).
  const nn::Tensor& occupancy_backward(ocl::Context& ctx, const nn::Tensor& d_occ);

 private:
  AvatarConfig config_;
  nn::ParameterStore store_;
  std::unique_ptr<SkinningField> skinning_;
  std::unique_ptr<nn::Mlp> occupancy_, f_cond_, f_delta_;
  std::unique_ptr<nn::FrequencyEncoding> encoding_;
  std::unique_ptr<nn::Hadamard> hadamard_;
  std::unique_ptr<nn::Concat> fusion_;
  nn::UnitTangents tangents_;
  nn::AddInPlace add_;
  ocl::Kernel axpy_, scale_;
  const nn::Tensor* x_c_ = nullptr;  // the (seeded) input of the last forward
  const nn::Tensor* x_o_ = nullptr;
  nn::Tensor condition_, x_o_t_, d_delta_, d_cond_, d_x_c_;

 public:
  // x_o = x_c + s·f_delta(x_c; condition) alone (the IDN forward, for posing by IDN⁻¹: see
  // avatar_posing.hpp), x_c P × 3 one slab; with_jacobian: 4 slabs (x_o, then the columns
  // ∂x_o/∂x_k = e_k + s·∂f_delta/∂x_k). Without the IDN the result is x_c itself (seeded: identity
  // columns). f_cond runs once on the condition and is broadcast, not once per point. Inference
  // only: it overwrites the layers' state, so no occupancy_backward may follow (it throws).
  const nn::Tensor& delta_forward(ocl::Context& ctx, const nn::Tensor& x_c,
                                  const std::vector<float>& condition, bool with_jacobian);

  // The IDN's reach over a canonical mesh, m(x_o) ∈ [0, 1] per vertex: posing solves
  // x_c + m(x_o)·s·f_delta(x_c) = x_o (avatar_posing.hpp). Unset: 1 everywhere. 0 where the mesh is
  // a surface the delta never shaped: the body's own hands (body_hands.hpp), which load_avatar
  // sets when the preset's extraction took them from the body. Training does not read it.
  using DeltaMask = std::function<float(const float* x_o)>;
  void set_delta_mask(DeltaMask mask) { delta_mask_ = std::move(mask); }
  const DeltaMask& delta_mask() const { return delta_mask_; }

 private:
  DeltaMask delta_mask_;
  const nn::Tensor& idn_x_o(ocl::Context& ctx, const nn::Tensor& x, const nn::Tensor& c);
  ocl::Kernel broadcast_;
  nn::Tensor cond_row_in_, cond_rows_;
};

}  // namespace ctrlavatar::geometry
