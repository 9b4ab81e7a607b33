#include "geometry/synth/body_regions.hpp"

#include <stdexcept>

#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_model.hpp"

namespace ctrlavatar::geometry {

namespace {

Segment smplx_segment(int j) {
  using namespace smplx_joint;
  switch (j) {
    case pelvis:
      return Segment::Pelvis;
    case left_hip:
    case right_hip:
      return Segment::Thigh;
    case spine1:
    case spine2:
    case spine3:
    case left_collar:
    case right_collar:
      return Segment::Torso;
    case left_knee:
    case right_knee:
      return Segment::Shin;
    case left_ankle:
    case right_ankle:
    case left_foot:
    case right_foot:
      return Segment::Foot;
    case neck:
      return Segment::Neck;
    case left_shoulder:
    case right_shoulder:
      return Segment::UpperArm;
    case left_elbow:
    case right_elbow:
      return Segment::Forearm;
    default:
      break;
  }
  if (j == left_wrist || j == right_wrist || j >= 25) return Segment::Hand;
  return Segment::Head;  // head, jaw, eyes
}

Side smplx_side(int j) {
  const std::string& n = smplx_joint_names()[static_cast<size_t>(j)];
  if (n.rfind("left_", 0) == 0) return Side::Left;
  if (n.rfind("right_", 0) == 0) return Side::Right;
  return Side::Centre;
}

}  // namespace

Eigen::Vector3d BodyRegions::rest_position(int j) const { return posed_position(j, rest_world); }

Eigen::Vector3d BodyRegions::posed_position(int j, const Matrices4& world) const {
  const int r = rig_joint[static_cast<size_t>(j)];
  if (r < 0)
    throw std::invalid_argument("the rig has no joint for SMPL-X '" +
                                smplx_joint_names()[static_cast<size_t>(j)] + "'");
  return world[static_cast<size_t>(r)].topRightCorner<3, 1>();
}

BodyRegions body_regions(const BodyModel& body,
                         const std::vector<std::pair<std::string, std::string>>& rig_from_smplx) {
  BodyRegions r;
  r.rig_joint.fill(-1);
  const auto& names = smplx_joint_names();
  if (rig_from_smplx.empty()) {
    for (int j = 0; j < kSmplxJointCount; ++j)
      r.rig_joint[static_cast<size_t>(j)] = body.find_joint(names[static_cast<size_t>(j)]);
  } else {
    for (const auto& [s, rig] : rig_from_smplx) {
      const auto it = std::find(names.begin(), names.end(), s);
      if (it == names.end()) throw std::invalid_argument("joint map: '" + s + "' is not a SMPL-X joint");
      const int k = body.find_joint(rig);
      if (k < 0)
        throw std::invalid_argument("joint map: the rig has no joint '" + rig + "' (for SMPL-X '" + s + "')");
      r.rig_joint[static_cast<size_t>(it - names.begin())] = k;
    }
  }
  using namespace smplx_joint;
  for (int need : {pelvis, left_hip, right_hip, left_knee, right_knee, left_ankle, right_ankle, spine3, neck,
                   head, left_shoulder, right_shoulder, left_elbow, right_elbow, left_wrist, right_wrist})
    if (r.rig_joint[static_cast<size_t>(need)] < 0)
      throw std::invalid_argument("the body '" + body.name + "' has no joint for SMPL-X '" +
                                  names[static_cast<size_t>(need)] + "' (give a joint map)");

  // Segments: a mapped joint takes its SMPL-X segment, the rest inherit from the parent.
  const size_t n = body.joint_count();
  std::vector<int> smplx_of(n, -1);
  for (int j = 0; j < kSmplxJointCount; ++j)
    if (r.rig_joint[static_cast<size_t>(j)] >= 0)
      smplx_of[static_cast<size_t>(r.rig_joint[static_cast<size_t>(j)])] = j;
  r.joint_segment.assign(n, Segment::Pelvis);
  r.joint_side.assign(n, Side::Centre);
  for (int k : parents_first_order(body)) {
    const auto u = static_cast<size_t>(k);
    if (smplx_of[u] >= 0) {
      r.joint_segment[u] = smplx_segment(smplx_of[u]);
      r.joint_side[u] = smplx_side(smplx_of[u]);
    } else if (body.joints[u].parent >= 0) {
      r.joint_segment[u] = r.joint_segment[static_cast<size_t>(body.joints[u].parent)];
      r.joint_side[u] = r.joint_side[static_cast<size_t>(body.joints[u].parent)];
    }
  }
  r.rest_world = forward_kinematics(body, local_matrices(body, SkeletonPose::rest(n)));

  // Axes: the scene frame (Y up, facing +Z, left on +X) seen from the model frame.
  const Eigen::Matrix3d to_scene = body.model_to_scene.isIdentity()
                                       ? up_axis_change(body.up, UpAxis::Y)
                                       : Eigen::Matrix3d(body.model_to_scene.topLeftCorner<3, 3>());
  const Eigen::Matrix3d from_scene = to_scene.inverse();
  r.up = (from_scene * Eigen::Vector3d::UnitY()).normalized();
  r.front = (from_scene * Eigen::Vector3d::UnitZ()).normalized();
  r.left = (from_scene * Eigen::Vector3d::UnitX()).normalized();
  const Eigen::VectorXd h = body.template_vertices * r.up;
  r.height = body.vertex_count() ? h.maxCoeff() - h.minCoeff() : 0.0;
  r.scale = r.height > 0 ? r.height / 1.70 : 1.0;  // model units per metre of a 1.70 m adult
  return r;
}

Eigen::MatrixXd segment_weights(const BodyRegions& regions, const SkinningWeights& w) {
  Eigen::MatrixXd s = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(w.vertex_count()), kSegmentCount);
  for (size_t v = 0; v < w.vertex_count(); ++v)
    for (uint32_t e = w.offsets[v]; e < w.offsets[v + 1]; ++e)
      s(static_cast<Eigen::Index>(v),
        static_cast<int>(regions.joint_segment[static_cast<size_t>(w.joints[e])])) += w.weights[e];
  return s;
}

std::vector<double> membership(const BodyRegions& regions, const SkinningWeights& w,
                               const std::vector<Segment>& segments, Side side) {
  std::vector<char> use(regions.joint_segment.size(), 0);
  for (size_t j = 0; j < use.size(); ++j)
    for (Segment s : segments)
      if (regions.joint_segment[j] == s &&
          (regions.joint_side[j] == side || regions.joint_side[j] == Side::Centre))
        use[j] = 1;
  std::vector<double> m(w.vertex_count(), 0.0);
  for (size_t v = 0; v < w.vertex_count(); ++v)
    for (uint32_t e = w.offsets[v]; e < w.offsets[v + 1]; ++e)
      if (use[static_cast<size_t>(w.joints[e])]) m[v] += w.weights[e];
  return m;
}

}  // namespace ctrlavatar::geometry
