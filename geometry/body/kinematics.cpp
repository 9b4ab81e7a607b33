#include "geometry/body/kinematics.hpp"

#include <stdexcept>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

SkeletonPose SkeletonPose::rest(size_t joint_count) {
  SkeletonPose p;
  p.translation.resize(joint_count);
  p.rotation.resize(joint_count);
  p.scale.resize(joint_count);
  return p;
}

std::vector<int> parents_first_order(const BodyModel& model) {
  const int n = static_cast<int>(model.joints.size());
  std::vector<int> order;
  order.reserve(static_cast<size_t>(n));
  model.joint_depths();  // refuses bad parents, cycles and runaway chains, so the sweeps below end
  std::vector<char> placed(static_cast<size_t>(n), 0);
  // Repeated sweeps in index order (at most kMaxJointDepth of them); a sweep that places nothing
  // would mean a cycle, which joint_depths has refused.
  while (static_cast<int>(order.size()) < n) {
    const size_t before = order.size();
    for (int j = 0; j < n; ++j) {
      if (placed[static_cast<size_t>(j)]) continue;
      const int p = model.joints[static_cast<size_t>(j)].parent;
      if (p >= n)
        throw LoadError(model.source, model.joints[static_cast<size_t>(j)].name, "parent index out of range");
      if (p < 0 || placed[static_cast<size_t>(p)]) {
        placed[static_cast<size_t>(j)] = 1;
        order.push_back(j);
      }
    }
    if (order.size() == before) throw LoadError(model.source, "joints", "the parent links form a cycle");
  }
  return order;
}

Matrices4 local_matrices(const BodyModel& model, const SkeletonPose& pose) {
  const size_t n = model.joints.size();
  auto sized = [n](size_t s) { return s == 0 || s == n; };
  if (!sized(pose.translation.size()) || !sized(pose.rotation.size()) || !sized(pose.scale.size()))
    throw std::invalid_argument("SkeletonPose sized for a different number of joints than the model (" +
                                std::to_string(n) + ")");
  Matrices4 out(n);
  for (size_t j = 0; j < n; ++j) {
    const RestTransform& r = model.joints[j].rest;
    const Eigen::Vector3d t =
        j < pose.translation.size() && pose.translation[j] ? *pose.translation[j] : r.translation;
    const Eigen::Matrix3d rot = j < pose.rotation.size() && pose.rotation[j]
                                    ? *pose.rotation[j]
                                    : r.rotation.normalized().toRotationMatrix();
    const Eigen::Vector3d s = j < pose.scale.size() && pose.scale[j] ? *pose.scale[j] : r.scale;
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.topLeftCorner<3, 3>() = rot * s.asDiagonal();
    m.topRightCorner<3, 1>() = t;
    out[j] = m;
  }
  return out;
}

Matrices4 forward_kinematics(const BodyModel& model, const Matrices4& locals) {
  if (locals.size() != model.joints.size())
    throw std::invalid_argument("forward_kinematics: one local matrix per joint needed");
  Matrices4 world(locals.size());
  for (int j : parents_first_order(model)) {
    const Joint& jt = model.joints[static_cast<size_t>(j)];
    world[static_cast<size_t>(j)] = (jt.parent < 0 ? jt.root_frame : world[static_cast<size_t>(jt.parent)]) *
                                    locals[static_cast<size_t>(j)];
  }
  return world;
}

Matrices4 skinning_transforms(const BodyModel& model, const Matrices4& world) {
  Matrices4 t(world.size());
  for (size_t j = 0; j < world.size(); ++j) t[j] = world[j] * model.joints[j].inverse_bind;
  return t;
}

Vertices linear_blend_skinning(const BodyModel& model, const Vertices& rest, const Matrices4& transforms) {
  const auto& w = model.weights;
  if (static_cast<size_t>(rest.rows()) != w.vertex_count())
    throw std::invalid_argument("linear_blend_skinning: vertex count differs from the skinning weights");
  Vertices out(rest.rows(), 3);
  for (Eigen::Index v = 0; v < rest.rows(); ++v) {
    Eigen::Matrix<double, 3, 4> blended = Eigen::Matrix<double, 3, 4>::Zero();
    for (uint32_t k = w.offsets[static_cast<size_t>(v)]; k < w.offsets[static_cast<size_t>(v) + 1]; ++k)
      blended += w.weights[k] * transforms[static_cast<size_t>(w.joints[k])].topRows<3>();
    out.row(v) = (blended.leftCols<3>() * rest.row(v).transpose() + blended.col(3)).transpose();
  }
  return out;
}

Vertices apply_blend_shapes(const Vertices& rest, const BlendShapes& shapes,
                            const Eigen::VectorXd& coefficients) {
  if (coefficients.size() == 0) return rest;
  if (static_cast<size_t>(coefficients.size()) > shapes.count())
    throw std::invalid_argument(std::to_string(coefficients.size()) + " blend-shape coefficients for " +
                                std::to_string(shapes.count()) + " shapes");
  const Eigen::VectorXd offsets = shapes.directions.leftCols(coefficients.size()) * coefficients;
  Vertices out = rest;
  out += Eigen::Map<const Vertices>(offsets.data(), rest.rows(), 3);
  return out;
}

Vertices rest_joint_positions(const BodyModel& model) {
  if (model.joint_regressor.size() != 0) return model.joint_regressor * model.template_vertices;
  const Matrices4 world = forward_kinematics(model, local_matrices(model, SkeletonPose{}));
  Vertices out(static_cast<Eigen::Index>(world.size()), 3);
  for (size_t j = 0; j < world.size(); ++j)
    out.row(static_cast<Eigen::Index>(j)) = world[j].topRightCorner<3, 1>().transpose();
  return out;
}

BodyModel shaped_model(const BodyModel& model, const Eigen::VectorXd& shape_coefficients,
                       const Eigen::VectorXd& expression_coefficients) {
  BodyModel out = model;
  out.template_vertices = apply_blend_shapes(model.template_vertices, model.shape, shape_coefficients);
  out.template_vertices =
      apply_blend_shapes(out.template_vertices, model.expression, expression_coefficients);
  if (model.joint_regressor.size() == 0) return out;
  // Re-derive rest translations so each joint sits at its regressed position, keeping rest
  // rotations and scales; the inverse binds then undo the new rest world matrices.
  const Vertices positions = out.joint_regressor * out.template_vertices;
  Matrices4 world(out.joints.size());
  for (int j : parents_first_order(out)) {
    Joint& jt = out.joints[static_cast<size_t>(j)];
    const Eigen::Matrix4d parent_world =
        jt.parent < 0 ? jt.root_frame : world[static_cast<size_t>(jt.parent)];
    const Eigen::Vector4d p(positions(j, 0), positions(j, 1), positions(j, 2), 1.0);
    jt.rest.translation = (parent_world.inverse() * p).head<3>();
    world[static_cast<size_t>(j)] = parent_world * jt.rest.matrix();
    jt.inverse_bind = world[static_cast<size_t>(j)].inverse();
  }
  return out;
}

Eigen::VectorXd pose_corrective_feature(const Matrices4& locals) {
  Eigen::VectorXd feature(static_cast<Eigen::Index>(9 * (locals.empty() ? 0 : locals.size() - 1)));
  for (size_t j = 1; j < locals.size(); ++j) {
    const Eigen::Matrix3d r = locals[j].topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity();
    for (int a = 0; a < 3; ++a)
      for (int b = 0; b < 3; ++b)
        feature(static_cast<Eigen::Index>(9 * (j - 1) + 3 * static_cast<size_t>(a) +
                                          static_cast<size_t>(b))) = r(a, b);
  }
  return feature;
}

PosedBody pose_body(const BodyModel& model, const SkeletonPose& pose) {
  const Matrices4 locals = local_matrices(model, pose);
  Vertices rest = model.template_vertices;
  if (model.pose_correctives.count() != 0)
    rest = apply_blend_shapes(rest, model.pose_correctives, pose_corrective_feature(locals));
  PosedBody out;
  Matrices4 world = forward_kinematics(model, locals);
  out.vertices = linear_blend_skinning(model, rest, skinning_transforms(model, world));
  if (!pose.world.isIdentity()) {
    const Eigen::Matrix3d r = pose.world.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = pose.world.topRightCorner<3, 1>();
    for (Eigen::Index v = 0; v < out.vertices.rows(); ++v)
      out.vertices.row(v) = (r * out.vertices.row(v).transpose() + t).transpose();
    for (auto& m : world) m = pose.world * m;
  }
  out.joint_world = std::move(world);
  return out;
}

}  // namespace ctrlavatar::geometry
