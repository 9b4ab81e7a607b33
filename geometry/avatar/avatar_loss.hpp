#pragma once
// The geometry stage's occupancy path and its five losses (../shared/spec/REFERENCE.md
// "Geometry training", with its defect 5 fixed). Math: docs/kernels.md "## geometry/avatar".
//
// Occupancy path, per sampled deformed point x_d: Broyden roots x_c of LBS(x; w(x)) = x_d from
// the initial bones (MlpDeformer, the skinning MLP in the loop), each root scored by the avatar's
// occupancy logit, the valid root with the highest logit chosen (no valid root: the constant
// logit −100). The gradient of a loss on the logit reaches occupancy and the IDN directly and the
// skinning MLP through the root by implicit differentiation (MlpDeformer::backward:
// ∂x_c/∂θ = −J⁻¹ ∂LBS/∂θ).
//
// Losses (weights as the reference):
//   occupancy  ×1   BCE-with-logits(occ(x_d), inside), mean over the sampled points
//   normal     ×1   MSE(n(x_d), n_scan), n = −normalize(J⁻ᵀ ∇_c occ), ∇_c occ the total gradient
//                   through the IDN (defect 5: the reference's normal ignored the delta); J⁻¹ a
//                   constant of the loss (the reference detaches Broyden's inverse); mean over the
//                   points with a root
//   bone       ×1   BCE(occ(x_c), 1) at canonical points on the bones, through the same IDN and
//                   condition as the main path (defect 5: the reference conditioned its occupancy
//                   net on the pose here but on zero in the main path; our f_occ has no pose input
//                   at all, the pose enters only through the delta, the same on both paths)
//   joint      ×10  MSE(w(x_joint), one-hot of the joint), mean over joints × J
//   surface    ×10  MSE(w(v), w_body(v)) at body-model vertices (face, hands), mean over V × J
#include <memory>
#include <vector>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/body/body_model.hpp"
#include "geometry/deform/initial_bones.hpp"
#include "geometry/deform/mlp_deformer.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/loss.hpp"

namespace ctrlavatar::geometry {

struct LossWeights {
  float occupancy = 1.0f, normal = 1.0f, bone = 1.0f, joint = 10.0f, surface = 10.0f;
};

// Each term as it enters the total (its weight applied).
struct LossTerms {
  double occupancy = 0, normal = 0, bone = 0, joint = 0, surface = 0;
  double total() const { return occupancy + normal + bone + joint + surface; }
};

// One frame's training samples (host arrays, as geometry/dataset produces them). Empty groups are
// skipped. All canonical points are in the canonical pose's space; bones are T_rel (canonical_pose.hpp).
struct GeometryFrame {
  std::vector<float> condition;                     // kConditionWidth values (pose_condition)
  std::vector<float> bones;                         // J x 12, relative to the canonical pose
  size_t inits = 0;                                 // initial bones per deformed point
  std::vector<float> x_d, inside;                   // occupancy samples (P x 3) and labels (P, 0 or 1)
  std::vector<int> init_bones;                      // P x inits (−1: unused)
  std::vector<float> normal_x_d, normal_target;     // face scan points and their normals (N x 3 each)
  std::vector<int> normal_init_bones;               // N x inits
  std::vector<float> bone_x_c;                      // canonical points on the bones (B x 3)
  std::vector<float> joint_x_c;                     // canonical joint positions (K x 3)
  std::vector<int> joint_index;                     // their joints (K)
  std::vector<float> surface_x_c, surface_weights;  // body-model vertices (V x 3) and weights (V x J)
};

// The part-aware initial bones of SMPL-X training (REFERENCE.md; geometry/deform/initial_bones.hpp):
// per point the list of its part (body 9, face 3, each hand 16), padded with −1 to the longest list
// present; `inits` receives that width (GeometryFrame::inits).
std::vector<int> part_initial_bones(const std::vector<BodyPart>& parts, size_t& inits);

// Training Broyden options (REFERENCE.md: 50 iterations, converged 1e−5, diverged 1, exact J⁻¹ init).
BroydenOptions training_broyden_options();

class OccupancyPath {
 public:
  OccupancyPath(ocl::Context& ctx, BroydenOptions options = training_broyden_options(),
                bool mutate_normal = false);

  // Roots, choice and logits for x_d (count x 3). Returns count x 1 logits (−100 without a root);
  // with_gradient: 4 slabs, slabs 1..3 ∂occ/∂x_c at the root, and jacobian_inverse() holds J⁻¹.
  const nn::Tensor& forward(ocl::Context& ctx, AvatarModel& model, const ocl::Buffer<float>& bones,
                            const ocl::Buffer<float>& inverse_bones, const ocl::Buffer<float>& x_d,
                            size_t count, const ocl::Buffer<int>& init_bones, size_t inits,
                            const std::vector<float>& condition, bool with_gradient);
  // ADDS the gradient of a loss with dL/d(result) = d_occ (the result's shape) to every network.
  void backward(ocl::Context& ctx, AvatarModel& model, const ocl::Buffer<float>& bones,
                const nn::Tensor& d_occ);

  // The normals n = −normalize(J⁻ᵀ ∇_c occ) of the last forward with_gradient (count x 3), and the
  // backward of a loss on them into the 4-slab d_occ for backward().
  const nn::Tensor& normals(ocl::Context& ctx);
  const nn::Tensor& normals_backward(ocl::Context& ctx, const nn::Tensor& d_normals);

  const ocl::Buffer<int>& chosen() const { return chosen_; }
  const ocl::Buffer<float>& roots() const { return x_.buffer(); }  // count x 3 (0 where no root)
  const ocl::Buffer<float>& jacobian_inverse() const { return jinv_; }
  const DeformerRoots& all_roots() const { return roots_; }
  // Points of the last forward with a valid root, as a loss mask (host copy of chosen >= 0).
  const ocl::Buffer<std::uint8_t>& has_root() const { return has_root_; }

 private:
  MlpDeformer deformer_;
  const ocl::Program& program_;
  DeformerRoots roots_;
  nn::Tensor valid_x_, x_, logits_, d_masked_, normals_, d_normals_occ_;
  ocl::Buffer<int> chosen_;
  ocl::Buffer<cl_uint> valid_rows_;
  ocl::Buffer<float> jinv_, scores_;
  ocl::Buffer<std::uint8_t> has_root_;
  const nn::Tensor* occ_ = nullptr;  // the model's output of the last forward
  size_t count_ = 0;
  bool with_gradient_ = false;
};

class GeometryLoss {
 public:
  // mutate: test-only, a wrong normal backward and a wrong implicit gradient.
  GeometryLoss(ocl::Context& ctx, LossWeights weights = {},
               BroydenOptions options = training_broyden_options(), bool mutate = false);
  const LossWeights& weights() const { return weights_; }
  // The five terms for one frame; with backward, ADDS the gradient of their total to
  // model.store().grads() (zero it first). Blocking: each term's value is read back.
  LossTerms evaluate(ocl::Context& ctx, AvatarModel& model, const GeometryFrame& frame, bool backward);
  OccupancyPath& occupancy_path() { return occ_path_; }
  OccupancyPath& normal_path() { return normal_path_; }

 private:
  LossWeights weights_;
  OccupancyPath occ_path_, normal_path_;
  nn::Loss bce_occ_, mse_normal_, bce_bone_, mse_joint_, mse_surface_;
};

}  // namespace ctrlavatar::geometry
