#pragma once
// Garment displacements that LBS cannot produce, as functions of the pose: wrinkle rings around
// each bending joint, deepest on its inner side (elbows, knees, hips, shoulders) whose depth grows with the
// bend, and a hem whose drape (outward flare) follows the leg angles. All displacements are
// along the posed vertex normal and never negative, so a garment only moves away from the body.
//
// Per hinge (parent direction A1 − A0, joint J, child point C, all posed; A1 = J except at the hips,
// which bend against the trunk's axis spine1 → pelvis), p = |A1 − A0|, c = |C − J|:
//   bend θ = |∠(p, c) − ∠_rest(p, c)|, inner direction u = |c − p| (into the angle),
//   m_h(x) = depth · θ · member_h(x) · (½ + ½ max(0, n·u)) · exp(−r²/2σ²) · (½ + ½ cos(2π r/λ + φ_h)),
//   r = |x − J|,
// with member_h the vertex's skinning weight on the hinge's two segments. Hem drape, per leg:
//   m_hem(x) = drape · θ_hip · band(x) · side(x) · (0.35 + 0.65 max(0, n·ĉ_thigh)),
// band falling linearly from the hem border to `hem_band` above it.
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/synth/body_regions.hpp"
#include "geometry/body/kinematics.hpp"

namespace ctrlavatar::geometry {

struct FoldSettings {
  double depth_per_radian = 0.012;  // wrinkle depth at a 1 rad bend (1.70 m body; scaled with height)
  double wavelength = 0.035;        // λ
  double envelope = 0.065;          // σ
  double hem_drape_per_radian = 0.025;
  double hem_band = 0.08;  // height of the draping band above the hem
  double phase = 0.0;      // φ offset shared by the hinges (the seed's)
};

struct HingeBend {
  std::string name;  // "left_elbow", ..., "left_hip", ...
  double radians = 0;
};

class PoseDependentFolds {
 public:
  // `layer`: per vertex 0 for skin (no folds), k > 0 for garment layer k (a hem drapes within its
  // own layer). `canonical`, `triangles` and `weights` describe the surface at rest. `unbent_world`:
  // the posed joints that count as no bend (nullptr: the rest, regions.rest_world).
  PoseDependentFolds(const BodyRegions& regions, const Vertices& canonical, const Triangles& triangles,
                     const SkinningWeights& weights, const std::vector<uint8_t>& layer,
                     const FoldSettings& settings = {}, const Matrices4* unbent_world = nullptr);

  // The bend of every hinge for posed rig joints (world matrices, model frame).
  std::vector<HingeBend> bends(const Matrices4& joint_world) const;
  // Per-vertex displacement (model units) along `posed_normals`, from the posed rig joints and the
  // LBS-posed surface.
  std::vector<double> displacement(const Matrices4& joint_world, const Vertices& posed,
                                   const Vertices& posed_normals) const;

  // The hinges' joints, for measuring near them: SMPL-X index of J per hinge, in bends() order.
  std::vector<int> hinge_centres() const;
  double envelope() const { return settings_.envelope * regions_.scale; }
  const std::vector<double>& hem_band() const { return band_; }

 private:
  struct Hinge {
    std::string name;
    int a0, a1, j, c;  // SMPL-X joints: parent direction a1 − a0, centre j, child direction c − j
    std::vector<double> member;
    double rest_angle = 0;
    double phase = 0;
  };
  double angle(const Hinge& h, const Matrices4& world) const;
  const BodyRegions& regions_;
  FoldSettings settings_;
  std::vector<Hinge> hinges_;
  std::vector<uint8_t> layer_;
  std::vector<double> band_;       // hem band weight per vertex (0 outside)
  std::vector<double> side_left_;  // 0..1: how much a vertex belongs to the left leg's side
};

}  // namespace ctrlavatar::geometry
