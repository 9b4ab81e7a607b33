#include "geometry/deform/device_kinematics.hpp"

#include "geometry/body/kinematics.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/body/rotation.hpp"
#include "host/base/errors.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

namespace {
std::vector<float> pack_affine(const std::vector<Joint>& joints, bool root_frame) {
  std::vector<float> out(12 * joints.size());
  for (size_t j = 0; j < joints.size(); ++j)
    to_affine12(root_frame ? joints[j].root_frame : joints[j].inverse_bind, &out[12 * j]);
  return out;
}
}  // namespace

DeviceSkeleton::DeviceSkeleton(ocl::Context& ctx, const BodyModel& model)
    : ctx_(ctx), program_(ctx.program("deform_kinematics.cl")), joints_(model.joint_count()) {
  if (joints_ == 0) throw ArgumentError("DeviceSkeleton: the model '" + model.name + "' has no joints");
  std::vector<float> t(3 * joints_), s(3 * joints_);
  std::vector<int> parents(joints_);
  for (size_t j = 0; j < joints_; ++j) {
    for (int k = 0; k < 3; ++k) {
      t[3 * j + k] = static_cast<float>(model.joints[j].rest.translation[k]);
      s[3 * j + k] = static_cast<float>(model.joints[j].rest.scale[k]);
    }
    parents[j] = model.joints[j].parent;
  }
  const auto order = parents_first_order(model);
  rest_translation_ = ocl::Buffer<float>(ctx, t, "rest translations");
  rest_scale_ = ocl::Buffer<float>(ctx, s, "rest scales");
  root_frame_ = ocl::Buffer<float>(ctx, pack_affine(model.joints, true), "root frames");
  inverse_bind_ = ocl::Buffer<float>(ctx, pack_affine(model.joints, false), "inverse bind matrices");
  parents_ = ocl::Buffer<int>(ctx, parents, "parents");
  order_ = ocl::Buffer<int>(ctx, std::vector<int>(order.begin(), order.end()), "parents-first order");
}

std::vector<float> DeviceSkeleton::rest_axis_angles(const BodyModel& model) {
  std::vector<float> aa(3 * model.joint_count());
  for (size_t j = 0; j < model.joint_count(); ++j) {
    const Eigen::Vector3d r = axis_angle_from_matrix(model.joints[j].rest.rotation.toRotationMatrix());
    for (int k = 0; k < 3; ++k) aa[3 * j + k] = static_cast<float>(r[k]);
  }
  return aa;
}

ocl::Event DeviceSkeleton::skinning_transforms(const ocl::Buffer<float>& axis_angle,
                                               const ocl::Buffer<float>& world, size_t poses,
                                               ocl::Buffer<float>& transforms,
                                               ocl::Buffer<float>& joint_world) {
  if (axis_angle.size() < poses * joints_ * 3)
    throw ArgumentError("DeviceSkeleton: " + axis_angle.describe() + " holds fewer than " +
                        std::to_string(poses) + " poses of " + std::to_string(joints_) + " joints x 3");
  if (transforms.size() < poses * joints_ * 12 || joint_world.size() < poses * joints_ * 12)
    throw ArgumentError("DeviceSkeleton: output buffers need " + std::to_string(poses * joints_ * 12) +
                        " floats");
  const ocl::Buffer<float>* w = &world;
  if (world.empty()) {
    if (identity_world_.size() < 12 * poses) {
      std::vector<float> id(12 * poses, 0.0f);
      for (size_t b = 0; b < poses; ++b) id[12 * b] = id[12 * b + 5] = id[12 * b + 10] = 1.0f;
      identity_world_ = ocl::Buffer<float>(ctx_, id, "identity world");
    }
    w = &identity_world_;
  } else if (world.size() < 12 * poses) {
    throw ArgumentError("DeviceSkeleton: " + world.describe() + " holds fewer than " + std::to_string(poses) +
                        " 3x4 matrices");
  }
  ocl::Kernel k(program_, "fk_skinning_transforms");
  k.set_args(axis_angle, rest_translation_, rest_scale_, parents_, order_, root_frame_, inverse_bind_, *w,
             cl_uint(joints_), cl_uint(poses), joint_world, transforms);
  return k.launch1d(ctx_.queue(), poses, 16);
}

}  // namespace ctrlavatar::geometry
