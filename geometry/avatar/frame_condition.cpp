#include "geometry/avatar/frame_condition.hpp"

#include "geometry/avatar/avatar_model.hpp"

namespace ctrlavatar::geometry {

std::vector<float> frame_condition(const SmplxPose& pose) {
  std::vector<float> body_pose(kBodyPoseWidth), expression(kExpressionWidth, 0.0f);
  for (int j = 0; j < 21; ++j)
    for (int a = 0; a < 3; ++a) body_pose[size_t(3 * j + a)] = float(pose.body(j, a));
  for (Eigen::Index e = 0; e < pose.expression.size() && size_t(e) < kExpressionWidth; ++e)
    expression[size_t(e)] = float(pose.expression(e));
  return pose_condition(body_pose, expression);
}

}  // namespace ctrlavatar::geometry
