#include "geometry/body/gltf_animation.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace ctrlavatar::geometry {

namespace {

// Index k of the segment [times[k], times[k+1]] holding t, and the fraction within it.
std::pair<size_t, double> locate(const std::vector<double>& times, double t) {
  if (times.size() < 2 || t <= times.front()) return {0, 0.0};
  if (t >= times.back()) return {times.size() - 2, 1.0};
  const size_t k = static_cast<size_t>(std::upper_bound(times.begin(), times.end(), t) - times.begin()) - 1;
  const double span = times[k + 1] - times[k];
  return {k, span > 0 ? (t - times[k]) / span : 0.0};
}

Eigen::VectorXd key_value(const AnimationChannel& c, size_t key, size_t width, size_t part) {
  // CUBICSPLINE keys hold (in-tangent, value, out-tangent); part picks one of them.
  const size_t stride = c.interpolation == AnimationChannel::Interpolation::CubicSpline ? 3 * width : width;
  const size_t offset =
      key * stride + (c.interpolation == AnimationChannel::Interpolation::CubicSpline ? part * width : 0);
  return Eigen::Map<const Eigen::VectorXd>(c.values.data() + offset, static_cast<Eigen::Index>(width));
}

Eigen::VectorXd evaluate(const AnimationChannel& c, double t) {
  const size_t width = c.path == AnimationChannel::Path::Rotation ? 4 : 3;
  if (c.times.size() == 1) return key_value(c, 0, width, 1);
  const auto [k, u] = locate(c.times, t);
  Eigen::VectorXd v;
  switch (c.interpolation) {
    case AnimationChannel::Interpolation::Step:
      v = key_value(c, u >= 1.0 ? k + 1 : k, width, 1);
      break;
    case AnimationChannel::Interpolation::Linear:
      if (c.path == AnimationChannel::Path::Rotation) {
        const Eigen::VectorXd a = key_value(c, k, width, 1), b = key_value(c, k + 1, width, 1);
        const Eigen::Quaterniond qa(a[3], a[0], a[1], a[2]), qb(b[3], b[0], b[1], b[2]);
        const Eigen::Quaterniond q = qa.normalized().slerp(u, qb.normalized());
        v = Eigen::Vector4d(q.x(), q.y(), q.z(), q.w());
      } else {
        v = (1.0 - u) * key_value(c, k, width, 1) + u * key_value(c, k + 1, width, 1);
      }
      break;
    case AnimationChannel::Interpolation::CubicSpline: {
      // glTF's Hermite form: tangents scaled by the segment length.
      const double dt = c.times[k + 1] - c.times[k];
      const double u2 = u * u, u3 = u2 * u;
      v = (2 * u3 - 3 * u2 + 1) * key_value(c, k, width, 1) +
          (u3 - 2 * u2 + u) * dt * key_value(c, k, width, 2) +
          (-2 * u3 + 3 * u2) * key_value(c, k + 1, width, 1) + (u3 - u2) * dt * key_value(c, k + 1, width, 0);
      break;
    }
  }
  if (c.path == AnimationChannel::Path::Rotation) v.normalize();
  return v;
}

}  // namespace

double SkeletonAnimation::start() const {
  double s = std::numeric_limits<double>::infinity();
  for (const auto& c : channels)
    if (!c.times.empty()) s = std::min(s, c.times.front());
  return std::isfinite(s) ? s : 0.0;
}

double SkeletonAnimation::end() const {
  double e = -std::numeric_limits<double>::infinity();
  for (const auto& c : channels)
    if (!c.times.empty()) e = std::max(e, c.times.back());
  return std::isfinite(e) ? e : 0.0;
}

std::vector<double> SkeletonAnimation::key_times() const {
  std::vector<double> all;
  for (const auto& c : channels) all.insert(all.end(), c.times.begin(), c.times.end());
  std::sort(all.begin(), all.end());
  all.erase(std::unique(all.begin(), all.end()), all.end());
  return all;
}

SkeletonPose SkeletonAnimation::sample(const BodyModel& model, double t) const {
  SkeletonPose pose = SkeletonPose::rest(model.joint_count());
  for (const auto& c : channels) {
    if (c.joint < 0 || static_cast<size_t>(c.joint) >= model.joint_count() || c.times.empty()) continue;
    const Eigen::VectorXd v = evaluate(c, t);
    const size_t j = static_cast<size_t>(c.joint);
    switch (c.path) {
      case AnimationChannel::Path::Translation:
        pose.translation[j] = Eigen::Vector3d(v[0], v[1], v[2]);
        break;
      case AnimationChannel::Path::Scale:
        pose.scale[j] = Eigen::Vector3d(v[0], v[1], v[2]);
        break;
      case AnimationChannel::Path::Rotation:
        pose.rotation[j] = Eigen::Quaterniond(v[3], v[0], v[1], v[2]).toRotationMatrix();
        break;
    }
  }
  return pose;
}

}  // namespace ctrlavatar::geometry
