#include "geometry/deform/canonical_pose.hpp"

#include <Eigen/LU>
#include <cmath>
#include <stdexcept>

#include "geometry/deform/device_kinematics.hpp"
#include "geometry/deform/lbs.hpp"
#include "host/base/errors.hpp"

namespace ctrlavatar::geometry {

std::vector<float> smplx_canonical_axis_angles() {
  std::vector<float> aa(55 * 3, 0.0f);
  const float hip = float(M_PI / 6);
  aa[3 * 1 + 2] = hip;    // left hip, about z
  aa[3 * 2 + 2] = -hip;   // right hip
  aa[3 * 22 + 0] = 0.2f;  // jaw open
  return aa;
}

std::vector<float> canonical_axis_angles(const BodyModel& model,
                                         const std::map<std::string, Eigen::Vector3d>& opened) {
  std::vector<float> aa = DeviceSkeleton::rest_axis_angles(model);
  for (const auto& [name, r] : opened) {
    const int j = model.find_joint(name);
    if (j < 0)
      throw ArgumentError("canonical pose: the rig '" + model.name + "' has no joint '" + name + "'");
    for (int k = 0; k < 3; ++k) aa[3 * size_t(j) + size_t(k)] = float(r[k]);
  }
  return aa;
}

std::vector<float> relative_transforms(const std::vector<float>& posed, const std::vector<float>& canonical) {
  if (posed.size() != canonical.size() || posed.size() % 12 != 0)
    throw ArgumentError("relative transforms: " + std::to_string(posed.size()) + " and " +
                        std::to_string(canonical.size()) + " values are not matching 3x4 transforms");
  std::vector<float> out(posed.size());
  for (size_t j = 0; j < posed.size() / 12; ++j)
    to_affine12(from_affine12(&posed[12 * j]) * from_affine12(&canonical[12 * j]).inverse(), &out[12 * j]);
  return out;
}

}  // namespace ctrlavatar::geometry
