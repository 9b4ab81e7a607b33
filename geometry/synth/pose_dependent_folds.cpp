#include "geometry/synth/pose_dependent_folds.hpp"

#include <algorithm>
#include <cmath>

#include "geometry/synth/clothed_surface.hpp"
#include "geometry/body/smplx_model.hpp"

namespace ctrlavatar::geometry {

namespace {

constexpr double kPi = 3.14159265358979323846;

double angle_between(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::atan2(a.cross(b).norm(), a.dot(b));
}

}  // namespace

PoseDependentFolds::PoseDependentFolds(const BodyRegions& regions, const Vertices& canonical,
                                       const Triangles& triangles, const SkinningWeights& weights,
                                       const std::vector<uint8_t>& layer, const FoldSettings& settings,
                                       const Matrices4* unbent_world)
    : regions_(regions), settings_(settings), layer_(layer) {
  using namespace smplx_joint;
  const int left_top = regions.has(left_collar) ? left_collar : spine3;
  const int right_top = regions.has(right_collar) ? right_collar : spine3;
  const int trunk = regions.has(spine1) ? spine1 : spine3;
  struct Spec {
    const char* name;
    int a0, a1, j, c;  // parent direction a1 − a0, centre j, child direction c − j
    std::vector<Segment> segments;
    Side side;
  };
  const std::vector<Spec> specs = {
      {"left_elbow",
       left_shoulder,
       left_elbow,
       left_elbow,
       left_wrist,
       {Segment::UpperArm, Segment::Forearm},
       Side::Left},
      {"right_elbow",
       right_shoulder,
       right_elbow,
       right_elbow,
       right_wrist,
       {Segment::UpperArm, Segment::Forearm},
       Side::Right},
      {"left_knee", left_hip, left_knee, left_knee, left_ankle, {Segment::Thigh, Segment::Shin}, Side::Left},
      {"right_knee",
       right_hip,
       right_knee,
       right_knee,
       right_ankle,
       {Segment::Thigh, Segment::Shin},
       Side::Right},
      // The hips bend against the trunk's axis (down the spine), not against the pelvis bone.
      {"left_hip", trunk, pelvis, left_hip, left_knee, {Segment::Pelvis, Segment::Thigh}, Side::Left},
      {"right_hip", trunk, pelvis, right_hip, right_knee, {Segment::Pelvis, Segment::Thigh}, Side::Right},
      {"left_shoulder",
       left_top,
       left_shoulder,
       left_shoulder,
       left_elbow,
       {Segment::Torso, Segment::UpperArm},
       Side::Left},
      {"right_shoulder",
       right_top,
       right_shoulder,
       right_shoulder,
       right_elbow,
       {Segment::Torso, Segment::UpperArm},
       Side::Right},
  };
  for (size_t i = 0; i < specs.size(); ++i) {
    Hinge h;
    h.name = specs[i].name;
    h.a0 = specs[i].a0;
    h.a1 = specs[i].a1;
    h.j = specs[i].j;
    h.c = specs[i].c;
    h.member = membership(regions, weights, specs[i].segments, specs[i].side);
    h.phase = settings.phase + 0.7 * static_cast<double>(i);
    hinges_.push_back(std::move(h));
    hinges_.back().rest_angle = angle(hinges_.back(), unbent_world ? *unbent_world : regions.rest_world);
  }

  // The hem: open-border garment vertices around hip height that are not on an arm; the band is
  // the garment within hem_band of them, in the same layer.
  const size_t n = static_cast<size_t>(canonical.rows());
  const double s = regions.scale;
  const auto border = border_vertices(triangles, n);
  const std::vector<double> arm =
      membership(regions, weights, {Segment::UpperArm, Segment::Forearm, Segment::Hand}, Side::Centre);
  const double h_pelvis = regions.height_of(regions.rest_position(pelvis));
  std::vector<size_t> hem;
  for (size_t v = 0; v < n; ++v) {
    if (!border[v] || layer[v] == 0 || arm[v] > 0.5) continue;
    const double h = regions.height_of(canonical.row(static_cast<Eigen::Index>(v)).transpose());
    if (h > h_pelvis - 0.20 * s && h < h_pelvis + 0.02 * s) hem.push_back(v);
  }
  band_.assign(n, 0.0);
  side_left_.assign(n, 0.5);
  const double band = settings.hem_band * s;
  const Eigen::Vector3d pelvis_p = regions.rest_position(pelvis);
  for (size_t v = 0; v < n; ++v) {
    const Eigen::Vector3d x = canonical.row(static_cast<Eigen::Index>(v)).transpose();
    side_left_[v] = std::clamp(0.5 + (x - pelvis_p).dot(regions.left) / (0.08 * s), 0.0, 1.0);
    if (layer[v] == 0) continue;
    double d = band;
    for (size_t e : hem)
      if (layer[e] == layer[v])
        d = std::min(d, (x - canonical.row(static_cast<Eigen::Index>(e)).transpose()).norm());
    band_[v] = std::max(0.0, 1.0 - d / band);
  }
}

double PoseDependentFolds::angle(const Hinge& h, const Matrices4& world) const {
  const Eigen::Vector3d p = regions_.posed_position(h.a1, world) - regions_.posed_position(h.a0, world);
  return angle_between(p, regions_.posed_position(h.c, world) - regions_.posed_position(h.j, world));
}

std::vector<HingeBend> PoseDependentFolds::bends(const Matrices4& world) const {
  std::vector<HingeBend> out;
  for (const auto& h : hinges_) out.push_back({h.name, std::abs(angle(h, world) - h.rest_angle)});
  return out;
}

std::vector<int> PoseDependentFolds::hinge_centres() const {
  std::vector<int> out;
  for (const auto& h : hinges_) out.push_back(h.j);
  return out;
}

std::vector<double> PoseDependentFolds::displacement(const Matrices4& world, const Vertices& posed,
                                                     const Vertices& normals) const {
  const size_t n = static_cast<size_t>(posed.rows());
  std::vector<double> m(n, 0.0);
  const double s = regions_.scale;
  const double sigma = settings_.envelope * s, lambda = settings_.wavelength * s;
  const std::vector<HingeBend> bend = bends(world);
  for (size_t hi = 0; hi < hinges_.size(); ++hi) {
    const Hinge& h = hinges_[hi];
    const double theta = bend[hi].radians;
    if (theta <= 0) continue;
    const Eigen::Vector3d j = regions_.posed_position(h.j, world), c = regions_.posed_position(h.c, world);
    const Eigen::Vector3d p = regions_.posed_position(h.a1, world) - regions_.posed_position(h.a0, world);
    const Eigen::Vector3d inner_raw = (c - j).normalized() - p.normalized();
    if (inner_raw.norm() < 1e-9) continue;
    const Eigen::Vector3d u = inner_raw.normalized();
    const double depth = settings_.depth_per_radian * s * theta;
    for (size_t v = 0; v < n; ++v) {
      if (layer_[v] == 0 || h.member[v] <= 0) continue;
      const Eigen::Vector3d x = posed.row(static_cast<Eigen::Index>(v)).transpose();
      const double r = (x - j).norm();
      if (r > 4 * sigma) continue;
      // Rings all around the joint, twice as deep on the inner side as on the outer.
      const double inner =
          0.5 + 0.5 * std::max(0.0, normals.row(static_cast<Eigen::Index>(v)).dot(u.transpose()));
      m[v] += depth * h.member[v] * inner * std::exp(-r * r / (2 * sigma * sigma)) *
              (0.5 + 0.5 * std::cos(2 * kPi * r / lambda + h.phase));
    }
  }
  // Hem drape from the hip hinges (bends 4 and 5: left_hip, right_hip).
  using namespace smplx_joint;
  for (int side = 0; side < 2; ++side) {
    const double theta = bend[static_cast<size_t>(4 + side)].radians;
    if (theta <= 0) continue;
    const Eigen::Vector3d thigh = (regions_.posed_position(side == 0 ? left_knee : right_knee, world) -
                                   regions_.posed_position(side == 0 ? left_hip : right_hip, world))
                                      .normalized();
    const double drape = settings_.hem_drape_per_radian * s * theta;
    for (size_t v = 0; v < n; ++v) {
      if (band_[v] <= 0) continue;
      const double on_side = side == 0 ? side_left_[v] : 1.0 - side_left_[v];
      const double facing = std::max(0.0, normals.row(static_cast<Eigen::Index>(v)).dot(thigh.transpose()));
      m[v] += drape * band_[v] * on_side * (0.35 + 0.65 * facing);
    }
  }
  return m;
}

}  // namespace ctrlavatar::geometry
