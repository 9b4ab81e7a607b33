#pragma once
// Keyframe animation of a skinned glTF's joints (translation, rotation and scale channels with
// LINEAR, STEP or CUBICSPLINE samplers), sampled into SkeletonPoses of the loaded BodyModel.
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/kinematics.hpp"

namespace ctrlavatar::geometry {

struct AnimationChannel {
  enum class Path { Translation, Rotation, Scale };
  enum class Interpolation { Linear, Step, CubicSpline };
  int joint = -1;  // index into BodyModel::joints
  Path path = Path::Rotation;
  Interpolation interpolation = Interpolation::Linear;
  std::vector<double> times;  // seconds, increasing
  std::vector<double>
      values;  // per key 3 (T, S) or 4 (R as x, y, z, w); CUBICSPLINE: in-tangent, value, out-tangent
};

struct SkeletonAnimation {
  std::string name;
  std::vector<AnimationChannel> channels;

  double start() const;                   // first key time over all channels
  double end() const;                     // last key time
  std::vector<double> key_times() const;  // sorted union of every channel's key times
  // The pose at time t (clamped to the first/last key); joints without a channel keep their rest.
  SkeletonPose sample(const BodyModel& model, double t) const;
};

}  // namespace ctrlavatar::geometry
