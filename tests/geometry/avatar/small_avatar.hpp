#pragma once
// What the avatar tests share: a three-joint chain, a small avatar config for it, the chain's bone
// transforms bent about an axis, and views of one network's slice of the flat parameter vector.
#include <Eigen/Geometry>

#include <filesystem>
#include <vector>

#include "geometry/avatar/avatar_model.hpp"
#include "geometry/deform/lbs.hpp"

namespace ctrlavatar::test {

inline const std::vector<int> kChainParents{-1, 0, 1};
constexpr size_t kChainJoints = 3;

// The shipped configs, narrowed so that finite differences over every parameter stay cheap.
inline geometry::AvatarConfig small_avatar_config() {
  const nn::KinematicTree tree(kChainParents);
  geometry::AvatarConfig c = geometry::AvatarConfig::load(
      std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs", tree, true);
  c.skinning.hidden = 16;
  c.skinning.layers = 2;
  c.occupancy.hidden = 32;  // above the encoded 27 (the skip)
  c.occupancy.layers = 3;
  c.occupancy.skip = {2};
  c.f_cond.hidden = 8;
  c.f_delta.hidden = 58;  // above the fused 54 (the skip)
  c.f_delta.layers = 2;
  c.f_delta.skip = {1};
  return c;
}

// The chain's bones: joint j turns by `angle` about `axis` around the point (0.3·j, 0, 0).
inline std::vector<float> chain_bones(double angle, const Eigen::Vector3d& axis) {
  std::vector<float> bones(12 * kChainJoints);
  Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
  geometry::to_affine12(t, &bones[0]);
  for (size_t j = 1; j < kChainJoints; ++j) {
    Eigen::Matrix4d to = Eigen::Matrix4d::Identity(), back = Eigen::Matrix4d::Identity(),
                    rot = Eigen::Matrix4d::Identity();
    to(0, 3) = 0.3 * double(j);
    back(0, 3) = -0.3 * double(j);
    rot.block<3, 3>(0, 0) = Eigen::AngleAxisd(angle, axis.normalized()).toRotationMatrix();
    t = t * to * rot * back;
    geometry::to_affine12(t, &bones[12 * j]);
  }
  return bones;
}

// One network's parameters within the flat vector.
struct ParameterRange {
  size_t offset = 0, count = 0;
};
inline ParameterRange range_of(const nn::Mlp& m) { return {m.parameter_offset(), m.parameter_count()}; }
inline std::vector<double> slice(const std::vector<double>& theta, ParameterRange r) {
  return {theta.begin() + long(r.offset), theta.begin() + long(r.offset + r.count)};
}

}  // namespace ctrlavatar::test
