#pragma once
// Biovision .bvh motion capture: the joint hierarchy (offsets, channel lists, end sites) and the
// per-frame channel values, with the file's own forward kinematics. Rotation channels compose in
// the order listed (intrinsic): "Zrotation Xrotation Yrotation" is Rz · Rx · Ry, angles in degrees.
// A joint's local transform is T(offset + position channels) · R(rotation channels).
#include <Eigen/Core>

#include <filesystem>
#include <string>
#include <vector>

#include "geometry/body/kinematics.hpp"

namespace ctrlavatar::geometry {

// Joints on one root-to-leaf chain, end sites included. Motion-capture rigs nest ~10 deep (fingers
// ~25); a file nesting deeper is refused by name rather than walked.
constexpr size_t kMaxBvhDepth = 1024;

enum class BvhChannel { Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation };

struct BvhJoint {
  std::string name;  // end sites are named "<parent>/end"
  int parent = -1;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  std::vector<BvhChannel> channels;
  size_t first_channel = 0;  // index of its first value within a frame
  bool end_site = false;
};

struct BvhMotion {
  std::string source;
  std::vector<BvhJoint> joints;  // parents first (file order)
  size_t channel_count = 0;
  size_t frame_count = 0;
  double frame_time = 0.0;     // seconds
  std::vector<double> values;  // frame_count × channel_count

  int find_joint(const std::string& name) const;
  // Local and world matrices of every joint at one frame, in the file's units and axes.
  Matrices4 local_matrices(size_t frame) const;
  Matrices4 world_matrices(size_t frame) const;
};

// Throws LoadError naming the file and the line or joint for malformed hierarchies (nesting deeper
// than kMaxBvhDepth included), unknown or missing channels, frames with too few or too many values, and
// non-numbers.
BvhMotion read_bvh(const std::filesystem::path& path);

}  // namespace ctrlavatar::geometry
