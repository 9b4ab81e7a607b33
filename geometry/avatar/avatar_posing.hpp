#pragma once
// Posing an avatar for a new pose (REFERENCE.md "Pipeline" 4, and its defect 1): per canonical
// mesh vertex x_o (pose-free space, the extracted mesh), the canonical point x_c with
//     D(x_c) := x_c + s·f_delta(x_c; θ, ψ) = x_o          (the IDN, s = delta_scale = 0.1)
// then the skinning weights w(x_c) and forward LBS  x_d = (Σ_j w_j(x_c) T_j) [x_c; 1].
// No Broyden, no re-extraction. Where the model sets a delta mask m(x_o) ∈ [0, 1]
// (AvatarModel::delta_mask: 0 on the body's own hands, body_hands.hpp), D is x_c + m·s·f_delta(x_c)
// throughout below: m = 0 gives x_c = x_o after one step.
//
// IDN⁻¹ is solved, not approximated. The reference takes one step at the wrong point,
// x_c ≈ x_o − s·f_delta(x_o); here that is only the first iterate of the fixed point
//     x_{k+1} = x_o − s·f_delta(x_k) = x_k − r_k,     r_k = D(x_k) − x_o (the round-trip residual),
// from x_0 = x_o, iterated per vertex until ‖r_k‖ < tolerance_m (each pass evaluates only the
// vertices still iterating, gathered when fewer than 3/4 of the last pass remain). The map contracts where
// s·‖∂f_delta/∂x‖ < 1; a vertex whose residual does not shrink by `contraction` per step
// (‖r_k‖ > contraction·‖r_{k−1}‖, or a non-finite residual) leaves the iteration for Newton on D
// with the exact Jacobian ∂D/∂x = I + s·∂f_delta/∂x from the forward-mode tangents of nn/:
//     x ← x − λ·(∂D/∂x)⁻¹ r,   λ halved (backtracking) while ‖r‖ does not decrease.
// Every vertex ends in exactly one state (PosingStatus); the counts are in the report, and a
// vertex that did not converge keeps its best iterate and is counted, never silently accepted.
// The report gives the round-trip error ‖D(x_c) − x_o‖ of the solve AND of the reference's one
// step (‖r_1‖, measured on the way: x_1 is the reference's answer).
// Device work: the IDN and the skinning field are nn/ layers (AvatarModel::delta_forward,
// SkinningField::weights), the per-vertex residual test, step and 3 × 3 Newton solve are
// kernels/avatar_posing.cl, LBS is geometry/deform/lbs.hpp. The vertices are processed in chunks
// sized by the device's memory (geometry/mesh/occupancy_grid.hpp MemoryBudget). Math:
// docs/kernels.md "## geometry/avatar: posing by IDN⁻¹".
#include <cstdint>
#include <vector>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/mesh/occupancy_grid.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

struct PosingOptions {
  int max_iterations = 20;         // fixed-point updates per vertex (≥ 1; 1 = the reference's one step)
  float tolerance_m = 1e-5f;       // converged when ‖D(x_c) − x_o‖ < tolerance (metres)
  float contraction = 0.5f;        // ‖r_k‖ > contraction·‖r_{k−1}‖: not contracting → Newton
  int max_newton_iterations = 20;  // Newton evaluations per vertex (0: no fallback, such vertices fail)
  bool with_weights = false;       // return the per-vertex skinning weights (V × J)
  size_t max_chunk_points = 0;     // 0: from the device memory; else at most this many per chunk
  bool poison = false;             // test-only: NaN in every work buffer before use
  bool mutate_step = false;        // test-only: a deliberately wrong residual (the delta's sign flipped)
  // The delta switched off: x_c = x_o, no IDN⁻¹ solve (what an avatar's skinning alone does with the
  // mesh; eval's `idn_off` row). Not the same as a zero condition, which still moves points by f_delta.
  bool bypass_delta = false;
  // > 0: the optional weight cache. The skinning weights at x_o are computed once per canonical
  // mesh (and model) and reused for every vertex whose IDN offset ‖x_c − x_o‖ is below this
  // (metres); the others are evaluated at x_c as without it. 0: off (every vertex at x_c, exact).
  // The cache assumes the model's skinning parameters do not change between poses (a loaded avatar).
  float weight_cache_m = 0.0f;
};

enum class PosingStatus : std::uint8_t {
  FixedPoint = 0,    // converged by the fixed-point iteration
  Newton = 1,        // did not contract, converged by the Newton fallback
  NotConverged = 2,  // neither within its iterations: x_c is its best iterate
};

struct PosingReport {
  size_t vertices = 0, chunks = 0;
  int iterations = 0;          // fixed-point updates of the slowest vertex (largest over chunks)
  int newton_iterations = 0;   // Newton evaluations of the slowest fallback vertex
  size_t newton_vertices = 0;  // vertices that left the fixed point for Newton (converged or not)
  size_t not_converged = 0;    // vertices that met neither tolerance (fixed point or Newton)
  double max_error_m = 0, mean_error_m = 0;                      // ‖D(x_c) − x_o‖ of the solve
  double max_reference_error_m = 0, mean_reference_error_m = 0;  // of x_o − s·f_delta(x_o)
  // Wall time (device work included: the queue is drained at each boundary), seconds.
  double idn_seconds = 0;   // the fixed point and Newton, all chunks
  int idn_evaluations = 0;  // delta evaluations over all chunks (fixed point: iterations + 1 per chunk)
  size_t fixed_point_point_evaluations = 0;  // Σ points over the fixed-point evaluations (FLOP counts)
  size_t newton_point_evaluations = 0;       // Σ points over the Newton evaluations (4 slabs each)
  double newton_seconds = 0;                 // of which the Newton fallback
  double weights_seconds = 0, lbs_seconds = 0, total_seconds = 0;
  // The weight cache (options.weight_cache_m > 0): vertices that reused the cached weights, and the
  // seconds spent filling the cache in this call (the first pose of a mesh; 0 after).
  size_t weight_cache_hits = 0;
  double weight_cache_fill_seconds = 0;
  double idn_seconds_per_iteration() const { return idn_evaluations > 0 ? idn_seconds / idn_evaluations : 0; }
};

struct PosedAvatar {
  std::vector<float> posed;            // V × 3, x_d
  std::vector<float> canonical;        // V × 3, x_c = IDN⁻¹(x_o)
  std::vector<float> error;            // V, ‖D(x_c) − x_o‖ (metres)
  std::vector<float> reference_error;  // V, ‖D(x_o − s·f_delta(x_o)) − x_o‖
  std::vector<PosingStatus> status;    // V
  std::vector<float> weights;          // V × J when options.with_weights
  PosingReport report;
};

class AvatarPoser {
 public:
  AvatarPoser(ocl::Context& ctx, PosingOptions options = {});
  const PosingOptions& options() const { return options_; }

  // canonical_vertices: V × 3 (x_o, the extracted mesh's vertices); condition: pose_condition()
  // (73 values); bones: J × 12, 3 × 4 row-major transforms relative to the canonical pose
  // (geometry/deform/lbs.hpp), J = model.skinning().joints(). Throws ArgumentError naming the
  // argument whose size is wrong.
  PosedAvatar pose(ocl::Context& ctx, AvatarModel& model, const std::vector<float>& canonical_vertices,
                   const std::vector<float>& condition, const std::vector<float>& bones);

  // Points per chunk for this model on this device (the option when set).
  size_t chunk_points(ocl::Context& ctx, const AvatarModel& model) const;

 private:
  // The weights at x_o for the whole mesh (V × J), filled on first use for (model, mesh).
  const std::vector<float>& cached_weights(ocl::Context& ctx, AvatarModel& model,
                                           const std::vector<float>& canonical_vertices, size_t chunk,
                                           PosingReport& report);

  PosingOptions options_;
  LinearBlendSkinning lbs_;
  ocl::Kernel fixed_point_, newton_, gather_;
  const AvatarModel* cache_model_ = nullptr;
  std::vector<float> cache_vertices_, cache_weights_;
  ocl::Buffer<float> weights_d_;  // a chunk's weights with the cache
};

}  // namespace ctrlavatar::geometry
