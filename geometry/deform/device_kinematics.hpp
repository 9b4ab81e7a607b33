#pragma once
// Forward kinematics on the device (kernels/deform_kinematics.cl): per pose, local rotations by
// Rodrigues, the joint chain, and the skinning transforms T_j = world · world_j · inverse_bind_j
// that LBS and the skinning grid consume. The host reference is geometry/body/kinematics.hpp.
#include <vector>

#include "geometry/body/body_model.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

class DeviceSkeleton {
 public:
  // Uploads the rig: rest translations and scales, parents, a parents-first order, root frames,
  // inverse bind matrices.
  DeviceSkeleton(ocl::Context& ctx, const BodyModel& model);

  size_t joint_count() const { return joints_; }

  // axis_angle: poses x J x 3, each joint's local rotation (replacing its rest rotation);
  // world: poses x 12 (3x4 affine), or empty for identity. Writes transforms (poses x J x 12)
  // and joint_world (poses x J x 12, the joints' world matrices).
  ocl::Event skinning_transforms(const ocl::Buffer<float>& axis_angle, const ocl::Buffer<float>& world,
                                 size_t poses, ocl::Buffer<float>& transforms,
                                 ocl::Buffer<float>& joint_world);

  // The rest rotations of the rig as axis-angle vectors (J x 3): the pose that gives T_j = I for
  // a model whose inverse binds are the inverses of its rest world matrices.
  static std::vector<float> rest_axis_angles(const BodyModel& model);

 private:
  ocl::Context& ctx_;
  const ocl::Program& program_;
  size_t joints_;
  ocl::Buffer<float> rest_translation_, rest_scale_, root_frame_, inverse_bind_;
  ocl::Buffer<int> parents_, order_;
  ocl::Buffer<float> identity_world_;
};

}  // namespace ctrlavatar::geometry
