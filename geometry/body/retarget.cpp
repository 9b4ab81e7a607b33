#include "geometry/body/retarget.hpp"

#include <Eigen/SVD>

#include <algorithm>
#include <cmath>
#include <limits>

#include "geometry/io/load_error.hpp"
#include "geometry/body/rotation.hpp"

namespace ctrlavatar::geometry {

namespace {

// The smallest rotation taking direction a to direction b.
Eigen::Matrix3d min_rotation(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return Eigen::Quaterniond::FromTwoVectors(a, b).toRotationMatrix();
}

// The rotation R minimising Σ |R a_k − b_k|² over unit directions (Kabsch, det fixed to +1).
Eigen::Matrix3d best_rotation(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < a.size(); ++k) h += b[k].normalized() * a[k].normalized().transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * d * svd.matrixV().transpose();
}

// Aligns one or several directions: one gives the smallest rotation, several the best fit.
Eigen::Matrix3d align(const std::vector<Eigen::Vector3d>& a, const std::vector<Eigen::Vector3d>& b) {
  if (a.empty()) return Eigen::Matrix3d::Identity();
  if (a.size() == 1) return min_rotation(a[0], b[0]);
  return best_rotation(a, b);
}

Eigen::Matrix3d rotation_part(const Eigen::Matrix4d& m) {
  Eigen::Matrix3d r = m.topLeftCorner<3, 3>();
  for (int c = 0; c < 3; ++c) r.col(c).normalize();  // drop (positive) scale
  return r;
}

constexpr double kMinBone = 1e-6;  // metres: shorter bones carry no direction

}  // namespace

SkeletonRetargeter::SkeletonRetargeter(const BodyModel& target, const SourceSkeleton& source,
                                       const std::vector<std::pair<std::string, std::string>>& pairs,
                                       const std::vector<std::string>& contact_joints)
    : target_(target), source_(source) {
  const size_t nt = target.joint_count();
  map_.assign(nt, -1);
  for (const auto& [t, s] : pairs) {
    const int ti = target.find_joint(t);
    if (ti < 0)
      throw LoadError(target.source, "joint map",
                      "the target '" + target.name + "' has no joint '" + t + "'");
    const auto it = std::find(source.names.begin(), source.names.end(), s);
    if (it == source.names.end())
      throw LoadError("", "joint map", "the source skeleton has no joint '" + s + "'");
    map_[static_cast<size_t>(ti)] = static_cast<int>(it - source.names.begin());
  }
  order_ = parents_first_order(target);
  target_rest_ = forward_kinematics(target, local_matrices(target, SkeletonPose{}));
  up_axis_ = target.up == UpAxis::Y ? 1 : 2;

  // Mapped children: mapped joints whose nearest mapped ancestor is j.
  mapped_children_.assign(nt, {});
  for (size_t c = 0; c < nt; ++c) {
    if (map_[c] < 0) continue;
    for (int a = target.joints[c].parent; a >= 0; a = target.joints[static_cast<size_t>(a)].parent)
      if (map_[static_cast<size_t>(a)] >= 0) {
        mapped_children_[static_cast<size_t>(a)].push_back(static_cast<int>(c));
        break;
      }
  }
  auto tpos = [&](int j) -> Eigen::Vector3d {
    return target_rest_[static_cast<size_t>(j)].topRightCorner<3, 1>();
  };
  auto spos = [&](int i) -> Eigen::Vector3d {
    return source_.rest_world[static_cast<size_t>(i)].topRightCorner<3, 1>();
  };
  correction_.assign(nt, Eigen::Matrix3d::Identity());
  double target_length = 0.0, source_length = 0.0;
  for (size_t j = 0; j < nt; ++j) {
    if (map_[j] < 0) continue;
    std::vector<Eigen::Vector3d> a, b;
    for (int c : mapped_children_[j]) {
      const Eigen::Vector3d ta = tpos(c) - tpos(static_cast<int>(j));
      const Eigen::Vector3d sb = spos(map_[static_cast<size_t>(c)]) - spos(map_[j]);
      if (ta.norm() < kMinBone || sb.norm() < kMinBone) continue;
      a.push_back(ta);
      b.push_back(sb);
      target_length += ta.norm();
      source_length += sb.norm();
    }
    // Source rest rotation may differ from identity: express the correction as a world rotation
    // applied after the target's rest, before the source's change from its rest.
    correction_[j] = align(a, b);
  }
  if (source_length <= 0.0)
    throw LoadError(target.source, "joint map", "no mapped bone has a length on both skeletons");
  scale_ = target_length / source_length;
  target_floor_ = 0.0;
  has_floor_ = !contact_joints.empty();
  if (has_floor_) {
    target_floor_ = std::numeric_limits<double>::infinity();
    double leg_target = 0.0, leg_source = 0.0;
    for (const auto& name : contact_joints) {
      const int j = target.find_joint(name);
      if (j < 0) throw LoadError(target.source, "contact joints", "the target has no joint '" + name + "'");
      if (map_[static_cast<size_t>(j)] < 0)
        throw LoadError(target.source, "contact joints", "joint '" + name + "' is not mapped to the source");
      contacts_.push_back(j);
      target_floor_ = std::min(target_floor_, tpos(j)[up_axis_]);
      // Leg lengths: the mapped chain from the contact up to the root-most mapped joint.
      for (int c = j, a = target.joints[static_cast<size_t>(j)].parent; a >= 0;
           a = target.joints[static_cast<size_t>(a)].parent) {
        if (map_[static_cast<size_t>(a)] < 0) continue;
        leg_target += (tpos(c) - tpos(a)).norm();
        leg_source += (spos(map_[static_cast<size_t>(c)]) - spos(map_[static_cast<size_t>(a)])).norm();
        c = a;
      }
    }
    // Travel scales with the legs when feet carry the body.
    if (leg_source > 0.0) scale_ = leg_target / leg_source;
  }
}

SkeletonPose SkeletonRetargeter::retarget(const Matrices4& source_world) const {
  const size_t nt = target_.joint_count();
  if (source_world.size() != source_.names.size())
    throw std::invalid_argument("retarget: one source matrix per source joint needed");
  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> delta(nt,
                                                                                Eigen::Matrix3d::Identity());
  auto spos = [&](int i) -> Eigen::Vector3d {
    return source_world[static_cast<size_t>(i)].topRightCorner<3, 1>();
  };
  for (int j : order_) {
    const size_t ju = static_cast<size_t>(j);
    const int p = target_.joints[ju].parent;
    if (map_[ju] < 0) {
      delta[ju] = p >= 0 ? delta[static_cast<size_t>(p)] : Eigen::Matrix3d::Identity();
      continue;
    }
    const size_t s = static_cast<size_t>(map_[ju]);
    const Eigen::Matrix3d source_delta =
        rotation_part(source_world[s]) * rotation_part(source_.rest_world[s]).transpose();
    const Eigen::Matrix3d start = source_delta * correction_[ju];
    std::vector<Eigen::Vector3d> a, b;
    for (int c : mapped_children_[ju]) {
      const Eigen::Vector3d rest_dir = target_rest_[static_cast<size_t>(c)].topRightCorner<3, 1>() -
                                       target_rest_[ju].topRightCorner<3, 1>();
      const Eigen::Vector3d want = spos(map_[static_cast<size_t>(c)]) - spos(map_[ju]);
      if (rest_dir.norm() < kMinBone || want.norm() < kMinBone) continue;
      a.push_back(rest_dir);
      b.push_back(want);
    }
    if (a.size() == 1) {
      delta[ju] = min_rotation(start * a[0], b[0]) * start;  // keeps the source's twist
    } else if (a.size() > 1) {
      // Best fit of the corrected children onto the source's, with a weak pull towards `start`
      // so that nearly collinear children (two hips) leave no rotation undetermined.
      std::vector<Eigen::Vector3d> from, to;
      for (size_t k = 0; k < a.size(); ++k) {
        from.push_back(start * a[k]);
        to.push_back(b[k]);
      }
      Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
      for (size_t k = 0; k < from.size(); ++k) h += to[k].normalized() * from[k].normalized().transpose();
      h += 0.05 * Eigen::Matrix3d::Identity();
      Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
      Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
      d(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
      delta[ju] = svd.matrixU() * d * svd.matrixV().transpose() * start;
    } else {
      delta[ju] = start;
    }
  }
  // World rotations → local rotations.
  SkeletonPose pose = SkeletonPose::rest(nt);
  std::vector<Eigen::Matrix3d, Eigen::aligned_allocator<Eigen::Matrix3d>> world(nt);
  for (size_t j = 0; j < nt; ++j) world[j] = delta[j] * rotation_part(target_rest_[j]);
  for (size_t j = 0; j < nt; ++j) {
    const int p = target_.joints[j].parent;
    const Eigen::Matrix3d parent =
        p >= 0 ? world[static_cast<size_t>(p)] : rotation_part(target_.joints[j].root_frame);
    pose.rotation[j] = parent.transpose() * world[j];
  }
  // The root-most mapped joint follows the source, scaled (unless told not to), heights measured
  // from each floor.
  const double ts = scale_translation_ ? scale_ : 1.0;
  const int anchor =
      *std::find_if(order_.begin(), order_.end(), [&](int j) { return map_[static_cast<size_t>(j)] >= 0; });
  const size_t anchor_source = static_cast<size_t>(map_[static_cast<size_t>(anchor)]);
  Eigen::Vector3d at;
  if (has_floor_) {
    at = ts * spos(static_cast<int>(anchor_source));
    at[up_axis_] = ts * (spos(static_cast<int>(anchor_source))[up_axis_] - source_floor_) + target_floor_;
  } else {  // no floor: the anchor moves from its rest by the source's displacement, scaled
    at = target_rest_[static_cast<size_t>(anchor)].topRightCorner<3, 1>() +
         ts * (spos(static_cast<int>(anchor_source)) -
               source_.rest_world[anchor_source].topRightCorner<3, 1>());
  }
  const int p = target_.joints[static_cast<size_t>(anchor)].parent;
  auto place = [&](const Eigen::Vector3d& where) {
    const Matrices4 w = forward_kinematics(target_, local_matrices(target_, pose));
    const Eigen::Matrix4d parent =
        p >= 0 ? w[static_cast<size_t>(p)] : target_.joints[static_cast<size_t>(anchor)].root_frame;
    pose.translation[static_cast<size_t>(anchor)] = (parent.inverse() * where.homogeneous()).head<3>();
  };
  place(at);
  if (has_floor_) {
    // Lift or lower the whole body so its lowest contact joint is as high above its floor as the
    // source's lowest contact (scaled): feet stay on the floor whatever the leg proportions.
    const Matrices4 w = forward_kinematics(target_, local_matrices(target_, pose));
    double target_low = std::numeric_limits<double>::infinity(),
           source_low = std::numeric_limits<double>::infinity();
    for (size_t k = 0; k < contacts_.size(); ++k) {
      target_low = std::min(target_low, w[static_cast<size_t>(contacts_[k])](up_axis_, 3));
      source_low = std::min(source_low, spos(map_[static_cast<size_t>(contacts_[k])])[up_axis_]);
    }
    at[up_axis_] += ts * (source_low - source_floor_) + target_floor_ - target_low;
    place(at);
  }
  return pose;
}

const std::vector<std::pair<std::string, std::string>>& smplx_from_cmu_bvh() {
  // Each SMPL-X joint takes the CMU joint whose rotation moves the same bone; spine1 is CMU's
  // LowerBack (at the hips), the CMU Neck (zero length) is skipped for Neck1.
  static const std::vector<std::pair<std::string, std::string>> m = {{"pelvis", "Hips"},
                                                                     {"left_hip", "LeftUpLeg"},
                                                                     {"right_hip", "RightUpLeg"},
                                                                     {"spine1", "LowerBack"},
                                                                     {"left_knee", "LeftLeg"},
                                                                     {"right_knee", "RightLeg"},
                                                                     {"spine2", "Spine"},
                                                                     {"left_ankle", "LeftFoot"},
                                                                     {"right_ankle", "RightFoot"},
                                                                     {"spine3", "Spine1"},
                                                                     {"left_foot", "LeftToeBase"},
                                                                     {"right_foot", "RightToeBase"},
                                                                     {"neck", "Neck1"},
                                                                     {"left_collar", "LeftShoulder"},
                                                                     {"right_collar", "RightShoulder"},
                                                                     {"head", "Head"},
                                                                     {"left_shoulder", "LeftArm"},
                                                                     {"right_shoulder", "RightArm"},
                                                                     {"left_elbow", "LeftForeArm"},
                                                                     {"right_elbow", "RightForeArm"},
                                                                     {"left_wrist", "LeftHand"},
                                                                     {"right_wrist", "RightHand"}};
  return m;
}

namespace {

SourceSkeleton bvh_skeleton(const BvhMotion& bvh, const Eigen::Matrix3d& to_target, double metres) {
  SourceSkeleton s;
  BvhMotion rest = bvh;
  rest.frame_count = 1;
  rest.values.assign(bvh.channel_count, 0.0);
  const Matrices4 w = rest.world_matrices(0);
  for (size_t j = 0; j < bvh.joints.size(); ++j) {
    s.names.push_back(bvh.joints[j].name);
    s.parents.push_back(bvh.joints[j].parent);
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = to_target * w[j].topLeftCorner<3, 3>() * to_target.transpose();
    m.topRightCorner<3, 1>() = metres * (to_target * w[j].topRightCorner<3, 1>());
    s.rest_world.push_back(m);
  }
  return s;
}

Matrices4 bvh_world(const BvhMotion& bvh, size_t frame, const Eigen::Matrix3d& to_target, double metres) {
  Matrices4 w = bvh.world_matrices(frame);
  for (auto& m : w) {
    m.topLeftCorner<3, 3>() = to_target * m.topLeftCorner<3, 3>() * to_target.transpose();
    m.topRightCorner<3, 1>() = metres * (to_target * m.topRightCorner<3, 1>());
  }
  return w;
}

}  // namespace

SmplxMotion retarget_bvh_to_smplx(const BvhMotion& bvh, const BodyModel& body,
                                  const BvhRetargetOptions& options) {
  if (body.joint_count() != static_cast<size_t>(kSmplxJointCount))
    throw std::invalid_argument("retarget_bvh_to_smplx: the body needs the 55 SMPL-X joints, it has " +
                                std::to_string(body.joint_count()));
  const Eigen::Matrix3d to_target = up_axis_change(options.bvh_up, body.up);
  const SourceSkeleton source = bvh_skeleton(bvh, to_target, options.metres_per_unit);
  SkeletonRetargeter rt(body, source, options.joint_map, {"left_foot", "right_foot"});
  // The source floor: the 5th percentile over the clip of the lower foot's height (the minimum
  // would follow a single toe dip or glitch).
  const int up = body.up == UpAxis::Y ? 1 : 2;
  std::vector<double> lowest(bvh.frame_count, std::numeric_limits<double>::infinity());
  std::vector<Matrices4> worlds(bvh.frame_count);
  for (size_t f = 0; f < bvh.frame_count; ++f) {
    worlds[f] = bvh_world(bvh, f, to_target, options.metres_per_unit);
    for (const char* foot : {"left_foot", "right_foot"}) {
      const int s = rt.source_of(static_cast<size_t>(body.find_joint(foot)));
      if (s >= 0) lowest[f] = std::min(lowest[f], worlds[f][static_cast<size_t>(s)](up, 3));
    }
  }
  if (!lowest.empty() && std::isfinite(lowest[0])) {
    std::vector<double> sorted = lowest;
    const auto k = sorted.begin() + static_cast<long>(sorted.size() / 20);
    std::nth_element(sorted.begin(), k, sorted.end());
    rt.set_source_floor(*k);
  }

  SmplxMotion m;
  m.source = bvh.source;
  m.fps = 1.0 / bvh.frame_time;
  const Eigen::Vector3d rest_root = body.joints[0].rest.translation;
  for (size_t f = 0; f < bvh.frame_count; ++f) {
    const SkeletonPose sp = rt.retarget(worlds[f]);
    SmplxPose p;
    p.frame.up = body.up;
    p.frame.metres_per_unit = body.metres_per_unit;
    p.global_orient = axis_angle_from_matrix(*sp.rotation[0]);
    for (int j = 1; j <= 21; ++j)
      p.body.row(j - 1) = axis_angle_from_matrix(*sp.rotation[static_cast<size_t>(j)]).transpose();
    p.transl = (sp.translation[0] ? *sp.translation[0] : rest_root) - rest_root;
    m.frames.push_back(std::move(p));
  }
  return options.fps > 0 ? resample(m, options.fps) : m;
}

SmplxMotion resample(const SmplxMotion& motion, double fps) {
  if (!(fps > 0) || !(motion.fps > 0))
    throw std::invalid_argument("resample: both frame rates must be positive");
  SmplxMotion out;
  out.source = motion.source;
  out.fps = fps;
  if (motion.frames.empty()) return out;
  const double duration = static_cast<double>(motion.frames.size() - 1) / motion.fps;
  const size_t n = static_cast<size_t>(std::floor(duration * fps + 1e-9)) + 1;
  auto slerp_aa = [](const Eigen::Vector3d& a, const Eigen::Vector3d& b, double u) {
    const Eigen::Quaterniond qa(rodrigues(a)), qb(rodrigues(b));
    return axis_angle_from_matrix(qa.slerp(u, qb).toRotationMatrix());
  };
  for (size_t k = 0; k < n; ++k) {
    const double x = static_cast<double>(k) / fps * motion.fps;
    const size_t i = std::min(static_cast<size_t>(std::floor(x)), motion.frames.size() - 1);
    const size_t i1 = std::min(i + 1, motion.frames.size() - 1);
    const double u = x - static_cast<double>(i);
    const SmplxPose& a = motion.frames[i];
    const SmplxPose& b = motion.frames[i1];
    SmplxPose p = a;
    p.global_orient = slerp_aa(a.global_orient, b.global_orient, u);
    for (int j = 0; j < 21; ++j)
      p.body.row(j) = slerp_aa(a.body.row(j).transpose(), b.body.row(j).transpose(), u).transpose();
    p.jaw = slerp_aa(a.jaw, b.jaw, u);
    p.left_eye = slerp_aa(a.left_eye, b.left_eye, u);
    p.right_eye = slerp_aa(a.right_eye, b.right_eye, u);
    if (a.hands_pca || a.left_hand.size() != 45) {
      p.left_hand = (1 - u) * a.left_hand + u * b.left_hand;
      p.right_hand = (1 - u) * a.right_hand + u * b.right_hand;
    } else {
      for (int j = 0; j < 15; ++j) {
        p.left_hand.segment<3>(3 * j) =
            slerp_aa(a.left_hand.segment<3>(3 * j), b.left_hand.segment<3>(3 * j), u);
        p.right_hand.segment<3>(3 * j) =
            slerp_aa(a.right_hand.segment<3>(3 * j), b.right_hand.segment<3>(3 * j), u);
      }
    }
    p.transl = (1 - u) * a.transl + u * b.transl;
    if (a.expression.size() == b.expression.size()) p.expression = (1 - u) * a.expression + u * b.expression;
    out.frames.push_back(std::move(p));
  }
  return out;
}

namespace {

// The SMPL-X skeleton of `pose` (its betas) at rest and posed, in the rig's frame: the source of
// smplx_pose_to_rig.
SourceSkeleton smplx_source(const SmplxModel& smplx, const SmplxPose& pose, const BodyModel& rig,
                            const SmplxPoseOptions& options, Matrices4* posed_world) {
  const Eigen::VectorXd betas = pose.betas.head(
      std::min<Eigen::Index>(pose.betas.size(), static_cast<Eigen::Index>(smplx.body.shape.count())));
  const BodyModel shaped = shaped_model(smplx.body, betas, Eigen::VectorXd());
  const SkeletonPose sp = smplx_skeleton_pose(smplx, shaped, pose, options);
  const Matrices4 posed = forward_kinematics(shaped, local_matrices(shaped, sp));
  const Matrices4 rest = forward_kinematics(shaped, local_matrices(shaped, SkeletonPose{}));
  const Eigen::Matrix3d c = up_axis_change(smplx.body.up, rig.up) * sp.world.topLeftCorner<3, 3>();
  const Eigen::Matrix3d c_rest = up_axis_change(smplx.body.up, rig.up);
  SourceSkeleton source;
  Matrices4 world(posed.size());
  for (size_t j = 0; j < shaped.joint_count(); ++j) {
    source.names.push_back(shaped.joints[j].name);
    source.parents.push_back(shaped.joints[j].parent);
    Eigen::Matrix4d r = Eigen::Matrix4d::Identity();
    r.topLeftCorner<3, 3>() = c_rest * rest[j].topLeftCorner<3, 3>() * c_rest.transpose();
    r.topRightCorner<3, 1>() = c_rest * rest[j].topRightCorner<3, 1>();
    source.rest_world.push_back(r);
    world[j].setIdentity();
    world[j].topLeftCorner<3, 3>() = c * posed[j].topLeftCorner<3, 3>() * c_rest.transpose();
    world[j].topRightCorner<3, 1>() = c * posed[j].topRightCorner<3, 1>();
  }
  if (posed_world) *posed_world = std::move(world);
  return source;
}

std::vector<std::pair<std::string, std::string>> target_source_pairs(
    const std::vector<std::pair<std::string, std::string>>& rig_from_smplx) {
  std::vector<std::pair<std::string, std::string>> pairs;
  for (const auto& [s, r] : rig_from_smplx) pairs.emplace_back(r, s);
  return pairs;
}

}  // namespace

SkeletonPose smplx_pose_to_rig(const SmplxModel& smplx, const SmplxPose& pose, const BodyModel& rig,
                               const std::vector<std::pair<std::string, std::string>>& rig_from_smplx,
                               const SmplxPoseOptions& options, const RigRetargetOptions& retarget) {
  Matrices4 world;
  const SourceSkeleton source = smplx_source(smplx, pose, rig, options, &world);
  SkeletonRetargeter rt(rig, source, target_source_pairs(rig_from_smplx));
  rt.set_scale_translation(retarget.scale_translation);
  // No floors: heights follow the SMPL-X pelvis (scaled for a motion from another skeleton).
  return rt.retarget(world);
}

double smplx_rig_translation_scale(const SmplxModel& smplx, const BodyModel& rig,
                                   const std::vector<std::pair<std::string, std::string>>& rig_from_smplx) {
  const SourceSkeleton source = smplx_source(smplx, SmplxPose{}, rig, SmplxPoseOptions{true}, nullptr);
  return SkeletonRetargeter(rig, source, target_source_pairs(rig_from_smplx)).scale();
}

}  // namespace ctrlavatar::geometry
