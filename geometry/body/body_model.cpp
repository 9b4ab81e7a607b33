#include "geometry/body/body_model.hpp"

#include <cmath>
#include <cstdint>
#include <vector>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {

const char* up_axis_name(UpAxis up) { return up == UpAxis::Y ? "Y" : "Z"; }

const char* body_part_name(BodyPart p) {
  switch (p) {
    case BodyPart::Body:
      return "body";
    case BodyPart::Face:
      return "face";
    case BodyPart::LeftHand:
      return "left_hand";
    case BodyPart::RightHand:
      return "right_hand";
  }
  return "?";
}

size_t SkinningWeights::max_influences() const {
  size_t m = 0;
  for (size_t v = 0; v + 1 < offsets.size(); ++v) m = std::max<size_t>(m, offsets[v + 1] - offsets[v]);
  return m;
}

SkinningWeights SkinningWeights::from_dense(const Eigen::MatrixXd& dense, double drop_at_or_below) {
  SkinningWeights w;
  w.offsets.reserve(static_cast<size_t>(dense.rows()) + 1);
  for (Eigen::Index v = 0; v < dense.rows(); ++v) {
    for (Eigen::Index j = 0; j < dense.cols(); ++j) {
      const double x = dense(v, j);
      if (std::abs(x) > drop_at_or_below || std::isnan(x)) {
        w.joints.push_back(static_cast<int32_t>(j));
        w.weights.push_back(x);
      }
    }
    w.offsets.push_back(static_cast<uint32_t>(w.joints.size()));
  }
  return w;
}

Eigen::MatrixXd SkinningWeights::to_dense(size_t joint_count) const {
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(static_cast<Eigen::Index>(vertex_count()),
                                            static_cast<Eigen::Index>(joint_count));
  for (size_t v = 0; v < vertex_count(); ++v)
    for (uint32_t k = offsets[v]; k < offsets[v + 1]; ++k)
      d(static_cast<Eigen::Index>(v), joints[k]) += weights[k];
  return d;
}

void normalise_weights(SkinningWeights& w) {
  for (size_t v = 0; v < w.vertex_count(); ++v) {
    double sum = 0.0;
    for (uint32_t k = w.offsets[v]; k < w.offsets[v + 1]; ++k) sum += w.weights[k];
    if (sum > 0.0)
      for (uint32_t k = w.offsets[v]; k < w.offsets[v + 1]; ++k) w.weights[k] /= sum;
  }
}

int BodyModel::find_joint(const std::string& joint_name) const {
  for (size_t j = 0; j < joints.size(); ++j)
    if (joints[j].name == joint_name) return static_cast<int>(j);
  return -1;
}

std::vector<size_t> BodyModel::joint_depths() const {
  const size_t n = joints.size();
  auto field = [&](size_t j) { return "joint " + std::to_string(j) + " (" + joints[j].name + ")"; };
  for (size_t j = 0; j < n; ++j) {
    const int p = joints[j].parent;
    if (p < -1 || p >= static_cast<long>(n) || p == static_cast<long>(j))
      throw LoadError(source, field(j),
                      "parent index " + std::to_string(p) + " out of range [-1, " + std::to_string(n) + ")" +
                          (p == static_cast<long>(j) ? " (its own parent)" : ""));
  }
  // Walk up from each joint until a joint of known depth or a root, then write the depths down the
  // path. `on_path` marks the walk in progress: meeting it again is a cycle. Every joint is walked
  // over once.
  std::vector<size_t> depth(n, 0);
  std::vector<size_t> on_path(n, SIZE_MAX);
  std::vector<size_t> path;
  for (size_t j = 0; j < n; ++j) {
    if (depth[j]) continue;
    path.clear();
    size_t base = 0;  // depth above the path's top
    for (long a = static_cast<long>(j); a >= 0; a = joints[static_cast<size_t>(a)].parent) {
      const size_t u = static_cast<size_t>(a);
      if (depth[u]) {
        base = depth[u];
        break;
      }
      if (on_path[u] == j)
        throw LoadError(source, field(u), "the parent links form a cycle through this joint");
      on_path[u] = j;
      path.push_back(u);
    }
    for (size_t k = path.size(); k-- > 0;) {
      depth[path[k]] = base + (path.size() - k);
      if (depth[path[k]] > kMaxJointDepth)
        throw LoadError(source, field(path[k]),
                        "the skeleton is deeper than " + std::to_string(kMaxJointDepth) + " joints");
    }
  }
  return depth;
}

void BodyModel::validate(double weight_tolerance) const {
  const std::string& f = source;
  const long nj = static_cast<long>(joints.size());
  const long nv = static_cast<long>(vertex_count());
  if (nj == 0) throw LoadError(f, "joints", "the model has no joints");
  if (nv == 0) throw LoadError(f, "vertices", "the model has no vertices");
  if (!template_vertices.allFinite())
    throw LoadError(f, "vertices", "template vertices contain NaN or infinity");
  joint_depths();  // parents in range, no cycle, no runaway chain
  for (long j = 0; j < nj; ++j) {
    const Joint& jt = joints[static_cast<size_t>(j)];
    const std::string field = "joint " + std::to_string(j) + " (" + jt.name + ")";
    if (!jt.rest.translation.allFinite() || !jt.rest.rotation.coeffs().allFinite() ||
        !jt.rest.scale.allFinite() || !jt.inverse_bind.allFinite() || !jt.root_frame.allFinite())
      throw LoadError(f, field, "rest transform or inverse bind matrix is not finite");
  }
  for (long t = 0; t < triangles.rows(); ++t)
    for (int c = 0; c < 3; ++c)
      if (triangles(t, c) < 0 || triangles(t, c) >= nv)
        throw LoadError(f, "triangles",
                        "triangle " + std::to_string(t) + " uses vertex " + std::to_string(triangles(t, c)) +
                            ", out of range [0, " + std::to_string(nv) + ")");
  if (weights.vertex_count() != static_cast<size_t>(nv))
    throw LoadError(f, "weights",
                    "skinning weights for " + std::to_string(weights.vertex_count()) +
                        " vertices, the mesh has " + std::to_string(nv));
  for (long v = 0; v < nv; ++v) {
    double sum = 0.0;
    for (uint32_t k = weights.offsets[static_cast<size_t>(v)];
         k < weights.offsets[static_cast<size_t>(v) + 1]; ++k) {
      if (weights.joints[k] < 0 || weights.joints[k] >= nj)
        throw LoadError(f, "weights",
                        "vertex " + std::to_string(v) + " is bound to joint " +
                            std::to_string(weights.joints[k]) + ", out of range [0, " + std::to_string(nj) +
                            ")");
      if (!std::isfinite(weights.weights[k]))
        throw LoadError(f, "weights", "vertex " + std::to_string(v) + " has a non-finite weight");
      if (weights.weights[k] < -weight_tolerance)
        throw LoadError(
            f, "weights",
            "vertex " + std::to_string(v) + " has a negative weight " + std::to_string(weights.weights[k]));
      sum += weights.weights[k];
    }
    if (std::abs(sum - 1.0) > weight_tolerance)
      throw LoadError(
          f, "weights",
          "weights of vertex " + std::to_string(v) + " sum to " + std::to_string(sum) + ", not 1");
  }
  auto check_shapes = [&](const BlendShapes& b, const char* field) {
    if (b.count() == 0) return;
    if (b.directions.rows() != 3 * nv)
      throw LoadError(
          f, field,
          std::to_string(b.directions.rows()) + " rows, expected 3 × " + std::to_string(nv) + " vertices");
    if (!b.directions.allFinite()) throw LoadError(f, field, "contains NaN or infinity");
    if (!b.names.empty() && b.names.size() != b.count())
      throw LoadError(f, field, "names do not match the number of shapes");
  };
  check_shapes(shape, "shape blend shapes");
  check_shapes(expression, "expression blend shapes");
  check_shapes(pose_correctives, "pose correctives");
  if (pose_correctives.count() != 0 && pose_correctives.count() != 9 * static_cast<size_t>(nj - 1))
    throw LoadError(f, "pose correctives",
                    std::to_string(pose_correctives.count()) +
                        " columns, expected 9 × (joints − 1) = " + std::to_string(9 * (nj - 1)));
  if (joint_regressor.size() != 0 && (joint_regressor.rows() != nj || joint_regressor.cols() != nv))
    throw LoadError(f, "joint regressor",
                    "shape " + std::to_string(joint_regressor.rows()) + "×" +
                        std::to_string(joint_regressor.cols()) + ", expected " + std::to_string(nj) + "×" +
                        std::to_string(nv));
  if (!part_labels.empty() && part_labels.size() != static_cast<size_t>(nv))
    throw LoadError(f, "part labels",
                    std::to_string(part_labels.size()) + " labels for " + std::to_string(nv) + " vertices");
}

}  // namespace ctrlavatar::geometry
