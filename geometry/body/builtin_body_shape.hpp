#pragma once
// The built-in body as a smooth implicit solid placed on the built-in skeleton's joints: a
// distance-like field (negative inside, positive outside, Lipschitz ≤ 1 so a narrow-band extractor
// can trust it) made of rounded cones, ellipsoids and rounded boxes joined by a polynomial smooth
// minimum whose blend radius is chosen per part (wide at the shoulders and hips, a few millimetres
// between the fingers, so that they stay apart). geometry/builtin_body meshes it.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <vector>

namespace ctrlavatar::geometry {

namespace body_shape {

// One solid, in a local frame (rows of `axes` are its unit axes in the model frame).
struct Primitive {
  enum class Kind { RoundCone, Ellipsoid, RoundBox } kind = Kind::Ellipsoid;
  Eigen::Vector3d a = Eigen::Vector3d::Zero(),
                  b = Eigen::Vector3d::Zero();  // cone axis ends; centre = a otherwise
  double ra = 0, rb = 0;                        // cone radii at a and b; box rounding in ra
  Eigen::Matrix3d axes = Eigen::Matrix3d::Identity();
  Eigen::Vector3d radii = Eigen::Vector3d::Ones();  // ellipsoid radii / box half extents (local axes)
  // Cones only: squash the cross-section along `flat_axis` (perpendicular to the cone axis) by
  // `flat` ≤ 1, so a trunk is wider than deep. The value is scaled by `flat` to stay 1-Lipschitz.
  Eigen::Vector3d flat_axis = Eigen::Vector3d::UnitZ();
  double flat = 1.0;

  double distance(const Eigen::Vector3d& p) const;  // a 1-Lipschitz lower bound of the signed distance
  // A box outside which distance() ≥ margin.
  Eigen::AlignedBox3d bounds(double margin) const;
};

struct Part {
  Primitive primitive;
  double blend = 0.01;    // smooth-union (or smooth-subtraction) radius with everything before it
  bool subtract = false;  // carves the primitive out (eye sockets)
};

}  // namespace body_shape

// The far end of each joint's bone: its main child's position, or for a chain end (fingertips,
// toes, crown, chin, eyes) a point extrapolated from the skeleton. Shared by the shape (where the
// fingers end) and the skinning weights (which bone is nearest).
std::vector<Eigen::Vector3d> builtin_bone_ends(const std::vector<Eigen::Vector3d>& joints);

class BuiltinBodyField {
 public:
  // joints: the 55 rest positions of builtin_smplx_skeleton(), in SMPL-X order.
  explicit BuiltinBodyField(const std::vector<Eigen::Vector3d>& joints);

  // Field values at `count` points (xyz interleaved), the signature of geometry::ScalarField.
  void evaluate(const double* xyz, size_t count, double* values) const;
  double value(const Eigen::Vector3d& p) const;

  // Values are exact (all parts joined) wherever they are below far_value(); elsewhere the field
  // is clamped to far_value(). A narrow band up to far_value() is therefore safe to search.
  double far_value() const { return far_value_; }
  Eigen::AlignedBox3d bounds() const { return bounds_; }  // the solid lies inside, with far_value() to spare
  const std::vector<body_shape::Part>& parts() const { return parts_; }

 private:
  std::vector<body_shape::Part> parts_;
  double far_value_ = 0;
  Eigen::AlignedBox3d bounds_;
  // Culling grid: for each cell, the parts whose bounds (expanded by the cull margin) reach it,
  // in part order (the smooth union is order dependent).
  Eigen::Vector3d grid_origin_;
  double grid_cell_ = 0;
  Eigen::Vector3i grid_size_;
  std::vector<uint32_t> cell_offsets_;
  std::vector<uint16_t> cell_parts_;
};

}  // namespace ctrlavatar::geometry
