#pragma once
// The canonical mesh's hands from the body model (a preset's extraction.hands = "body").
//
// Training labels every hand sample against the body fit, not the scan (the reference does the
// same: a scan's hands are its least reliable part), so all the occupancy field can learn beyond
// the wrists is the fit's hand — and a field sized for the whole body on a CPU budget learns it as a
// mitten (docs/geometry-stage.md: 0–1 of 5 fingers apart on every subject, whatever the prior or the
// encoding). This field extracts the body's own hand there instead, blended into the network's
// field across the wrist:
//
//   f(x) = (1 − α(x)) · f_net(x) + α(x) · k · d(x)
//
//   d(x)  the signed distance to the canonical body, positive inside (the sign of its generalised
//         winding number, the magnitude exact: geometry/mesh/mesh_distance.hpp TriangleTree)
//   k     logits per metre (the extraction's Lipschitz margin), so the body's part has the slope
//         the keep rule of geometry/mesh/occupancy_grid.hpp assumes
//   α(x)  smoothstep((t − t₀) / (t₁ − t₀)) with t = (x − wrist)·u the distance past the wrist along
//         the hand's axis u (wrist → the centroid of the hand's vertices), t₀ = 0.1·L, t₁ = 0.25·L
//         for the hand's length L (its farthest vertex along u), times a fade to 0 between 0.15·L
//         and 0.25·L outside the box of the hand's vertices (per axis, smoothstep): α is C¹, and 0
//         beyond that padded box, where d is never computed.
//
// Where α = 0, f is f_net bit for bit and d is never computed. Gradients (the mesh's normals):
//   ∇f = (1 − α)∇f_net + α k ∇d + (k d − f_net) ∇α,  ∇d = s (x − c)/|x − c| (c the closest point,
//   s the sign), or −n of the closest triangle where x is within 0.1 mm of it.
// Posing then leaves these hands to LBS: load_avatar sets the model's delta mask to 1 − α
// (AvatarModel::delta_mask), since the IDN's delta never shaped them.
// The body's hand keeps the subject's shape (the betas) but not what the scans add over it: a
// subject in gloves or holding something wants extraction.hands = "field".
#include <array>
#include <memory>
#include <string>

#include "geometry/avatar/training_data.hpp"
#include "geometry/mesh/occupancy_grid.hpp"

namespace ctrlavatar::geometry {

struct HandRegion {
  std::string side;                              // "left", "right"
  Eigen::Vector3d wrist;                         // the wrist joint, canonical
  Eigen::Vector3d axis;                          // u, unit
  double length = 0;                             // L
  Eigen::Vector3d hand_lower, hand_upper;        // the box of the hand's vertices
  Eigen::Vector3d lower, upper;                  // that box padded by 0.25 L: α = 0 outside
  double blend(const Eigen::Vector3d& x) const;  // α
  Eigen::Vector3d blend_gradient(const Eigen::Vector3d& x) const;  // ∇α
  double blend_and_gradient(const Eigen::Vector3d& x, Eigen::Vector3d* gradient) const;
};

// Both hands of an SMPL-X-layout body (joints left_wrist, right_wrist; the hands' vertices by
// part label). Throws std::invalid_argument for a body without them.
std::array<HandRegion, 2> body_hand_regions(const CanonicalBody& body);
// α of the hand x is in (0 outside both).
double hands_blend(const std::array<HandRegion, 2>& hands, const Eigen::Vector3d& x);

class BodyHandsField : public WrappedField {
 public:
  // `inner` (the network's field) and `body` must outlive this field.
  BodyHandsField(ocl::Context& ctx, GridField& inner, const CanonicalBody& body, double logits_per_metre);
  ~BodyHandsField() override;
  void values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
              AllocationLog& log) override;
  void gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                 AllocationLog& log) override;

  const std::array<HandRegion, 2>& hands() const { return hands_; }
  double blend(const Eigen::Vector3d& x) const;       // α of the hand x is in (0 outside both)
  size_t points_blended() const { return blended_; }  // values with α > 0 so far

 private:
  struct Body;
  std::array<HandRegion, 2> hands_;
  double k_;
  std::unique_ptr<Body> body_;
  size_t blended_ = 0;
};

}  // namespace ctrlavatar::geometry
