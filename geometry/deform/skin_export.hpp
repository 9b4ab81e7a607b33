#pragma once
// The math that turns a skinned body or avatar into what a real-time engine plays back
// (geometry/io/gltf_writer.hpp): four influences per vertex, and pose-dependent offsets as a few
// corrective morph targets whose per-frame weights lie in [0, 1].
//
// Top-4 influences: keep the 4 largest weights w_v1 ≥ … ≥ w_v4 (ties: lower joint index first),
// renormalise w'_vi = w_vi / Σ_{i≤4} w_vi. The skinning error this costs at a pose is
// |Σ_j w_vj T_j x_v − Σ_i w'_vi T_ji x_v|, measured on the motion by the export stage.
//
// Corrective morph compression. Offsets D (F frames × 3V, in the rest frame) are factored by the
// eigen-decomposition of the F × F Gram matrix D Dᵀ = U Λ Uᵀ (eigenvalues descending):
//   D ≈ Σ_{i<r} u_i b_iᵀ,   b_i = Dᵀ u_i                  (the rank-r least-squares optimum)
// Players blend at most 8 targets and Blender clamps negative shape-key values, so each component
// becomes one or two targets with weights in [0, 1] ("± pairs"):
//   c⁺ = max_f u_fi > 0:  target  c⁺ b_i,  weight_f = max(0, u_fi) / c⁺
//   c⁻ = min_f u_fi < 0:  target  c⁻ b_i,  weight_f = max(0, −u_fi) / (−c⁻)
// (a side that moves no vertex by more than 1e-7 m is dropped). weight⁺·target⁺ + weight⁻·target⁻
// = u_fi b_i exactly, so r full pairs reproduce the rank-r reconstruction. The level with K targets
// starts from the first K pair weights W (F × K) and refines them by box-constrained alternating
// least squares, min ||D − W T||² over W ∈ [0, 1]^{F×K} and free targets T (K × 3V), which never
// does worse than its start and lets K targets do what a PCA needs more ± pairs for (a zonotope,
// not a pair of half-axes, per component). Levels are K = 0, 1, …, ≤ max_targets; the chosen level
// is the smallest whose per-vertex rest-frame error |d_fv − d̂_fv| has mean ≤ mean_tolerance and
// max ≤ max_tolerance.
#include <Eigen/Core>

#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/io/gltf_writer.hpp"

namespace ctrlavatar::geometry {

struct TopInfluences {
  JointIndices4 joints;   // V × 4; unused slots: joint of the largest weight, weight 0
  JointWeights4 weights;  // V × 4, descending, each row sums to 1
};

// Throws std::invalid_argument for a vertex whose kept weights sum to 0 or a negative weight.
TopInfluences top_influences(const SkinningWeights& weights);

// The kept influences as SkinningWeights (for the host LBS of kinematics.hpp).
SkinningWeights to_skinning_weights(const TopInfluences& top);

struct MorphCompressionOptions {
  size_t max_targets = 8;        // three.js r111 blends at most 8 (4 with morphed normals)
  double mean_tolerance = 1e-3;  // metres
  double max_tolerance = 5e-3;   // metres
  size_t refine_iterations =
      200;  // alternating least squares passes per level (0: the ± pair weights, least-squares targets)
};

struct MorphLevel {
  size_t components = 0;    // PCA components its starting ± pair weights came from
  Eigen::MatrixXd targets;  // (3V) × K
  Eigen::MatrixXd weights;  // F × K, in [0, 1]
  std::vector<std::string> names;
  double mean_error = 0.0;  // rest frame, per vertex and frame, metres
  double max_error = 0.0;
  size_t target_count() const { return static_cast<size_t>(targets.cols()); }
  // Offsets of frame f as the level reproduces them (3V).
  Eigen::VectorXd offsets(size_t frame) const;
};

struct MorphCompression {
  std::vector<MorphLevel> levels;  // levels[0]: no targets
  size_t chosen = 0;               // index into levels
  bool met_tolerance = false;
};

// `offsets` is F × 3V (row f: frame f's offsets, entry 3v + axis). Throws std::invalid_argument for
// an empty or non-finite input or max_targets > 8.
MorphCompression compress_morphs(const Eigen::MatrixXd& offsets, const MorphCompressionOptions& options = {});

}  // namespace ctrlavatar::geometry
