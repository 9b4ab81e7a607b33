#include "host/stages/view.hpp"

#include <stdexcept>

#include "geometry/body/builtin_body.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/bvh.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

namespace {

SmplxPose pick_frame(const SmplxMotion& m, size_t frame, const std::string& file) {
  if (frame >= m.frames.size())
    throw LoadError(file, "frame", "frame " + std::to_string(frame) + " requested, the file has " + std::to_string(m.frames.size()));
  return m.frames[frame];
}

}  // namespace

BodyView render_body_view(const BodyViewRequest& r) {
  const std::string ext = r.body.extension().string();
  BodyView out;
  if (ext == ".npz" || r.body == "builtin") {
    const SmplxModel loaded = ext == ".npz" ? load_smplx(r.body) : SmplxModel{};
    const SmplxModel& model = ext == ".npz" ? loaded : builtin_body();
    SmplxPose pose;
    std::string what = "rest pose";
    if (!r.pose.empty()) {
      if (r.pose.extension() == ".bvh") {
        const BvhMotion bvh = read_bvh(r.pose);
        pose = pick_frame(retarget_bvh_to_smplx(bvh, model.body), r.frame, r.pose.string());
      } else {
        MotionReadOptions opt;
        opt.up = r.pose_up;
        pose = pick_frame(read_smplx_motion(r.pose, opt), r.frame, r.pose.string());
      }
      what = r.pose.filename().string() + " frame " + std::to_string(r.frame);
    }
    SmplxPoseOptions po;
    po.flat_hand_mean = r.flat_hand_mean;
    const PosedBody posed = pose_smplx(model, pose, po);
    out.image = render_preview(model.body, posed.vertices, r.image);
    out.summary = model.body.name + " (" + std::to_string(model.body.vertex_count()) + " vertices), " + what;
    return out;
  }
  if (ext == ".glb" || ext == ".gltf") {
    if (!r.pose.empty() && r.joint_map.empty())
      throw std::invalid_argument("posing a glTF body from a pose file needs a SMPL-X → rig joint map (joint_map); "
                                  "or pose it by its own animation (animation_time)");
    GltfLoadOptions opt;
    opt.skin = r.skin;
    const GltfSkinnedModel g = load_gltf_skin(r.body, opt);
    SkeletonPose pose = SkeletonPose::rest(g.body.joint_count());
    std::string what = "rest pose";
    if (!r.pose.empty()) {
      // SMPL-X motion on the built-in SMPL-X skeleton, carried over to the rig bone by bone.
      const SmplxModel skeleton = builtin_smplx_skeleton();
      SmplxPose sp;
      if (r.pose.extension() == ".bvh") {
        sp = pick_frame(retarget_bvh_to_smplx(read_bvh(r.pose), skeleton.body), r.frame, r.pose.string());
      } else {
        MotionReadOptions mo;
        mo.up = r.pose_up;
        sp = pick_frame(read_smplx_motion(r.pose, mo), r.frame, r.pose.string());
      }
      SmplxPoseOptions po;
      po.flat_hand_mean = true;  // the skeleton has no hand PCA
      pose = smplx_pose_to_rig(skeleton, sp, g.body, read_smplx_joint_map(r.joint_map), po);
      what = r.pose.filename().string() + " frame " + std::to_string(r.frame) + " through " + r.joint_map.filename().string();
    } else if (r.animation_time >= 0) {
      if (g.animations.empty()) throw LoadError(r.body.string(), "animations", "the file has no animation to sample");
      pose = g.animations[0].sample(g.body, r.animation_time);
      what = g.animations[0].name + " at " + std::to_string(r.animation_time) + " s";
    }
    const PosedBody posed = pose_body(g.body, pose);
    out.image = render_preview(g.body, posed.vertices, r.image);
    out.summary = g.body.name + " (" + std::to_string(g.body.vertex_count()) + " vertices), " + what;
    return out;
  }
  throw LoadError(r.body.string(), "", "unknown body file type '" + ext + "' (expected .npz, .glb or .gltf)");
}

}  // namespace ctrlavatar::geometry
