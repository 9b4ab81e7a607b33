#pragma once
// Shared by the export tests: a smooth 24-frame SMPL-X motion written as a JSON motion file (arm
// and leg swings, a turn, a walk forward, a changing expression), and a synthetic pose-dependent
// bulge standing in for the IDN's offsets until avatars exist.
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/mesh/mesh.hpp"

namespace ctrlavatar::test {

inline std::filesystem::path write_export_motion(const std::filesystem::path& dir, int frames = 24) {
  nlohmann::json poses = nlohmann::json::array(), transl = nlohmann::json::array(),
                 expr = nlohmann::json::array();
  for (int f = 0; f < frames; ++f) {
    const double t = f / 30.0, s = std::sin(2 * M_PI * t), c = std::cos(2 * M_PI * t);
    std::vector<double> p(165, 0.0);
    p[1] = 0.4 * t;  // global_orient: a slow turn about +Y
    const auto body = [&](int joint, int axis, double v) {
      p[static_cast<size_t>(3 * joint + axis)] = v;
    };                            // joint 1..21
    body(1, 0, 0.5 * s);          // left hip swings
    body(2, 0, -0.5 * s);         // right hip
    body(4, 0, 0.6 * (1 + c));    // left knee bends
    body(5, 0, 0.6 * (1 - c));    // right knee
    body(16, 2, -0.9 + 0.3 * s);  // left shoulder down from the T
    body(17, 2, 0.9 - 0.3 * s);   // right shoulder
    body(18, 1, -0.8 * (1 + s));  // left elbow
    body(19, 1, 0.8 * (1 - s));   // right elbow
    body(15, 1, 0.3 * c);         // head turns
    p[66] = 0.1 * (1 + s);        // jaw opens
    poses.push_back(p);
    transl.push_back({0.0, 0.02 * s, 1.2 * t});
    expr.push_back({0.8 * s, 0.5 * c, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0});
  }
  const nlohmann::json j = {
      {"poses", poses}, {"transl", transl}, {"expression", expr}, {"fps", 30}, {"up", "Y"}};
  const auto path = dir / "walk.json";
  std::ofstream(path) << j.dump();
  return path;
}

// Two smooth bumps along the rest normals (belly and upper back), up to 15 mm, their amplitudes
// following the motion's phase: a pose-dependent offset of a garment's kind.
inline geometry::Vertices synthetic_bulge(size_t frame, const geometry::Vertices& rest) {
  const double t = static_cast<double>(frame) / 30.0, a = 0.015 * std::sin(2 * M_PI * t),
               b = 0.010 * std::cos(2 * M_PI * t);
  geometry::Vertices d = geometry::Vertices::Zero(rest.rows(), 3);
  const Eigen::RowVector3d belly(0, 1.05, 0.12), back(0, 1.35, -0.12);
  for (Eigen::Index v = 0; v < rest.rows(); ++v) {
    const Eigen::RowVector3d x = rest.row(v);
    const double g1 = std::exp(-(x - belly).squaredNorm() / (2 * 0.08 * 0.08)),
                 g2 = std::exp(-(x - back).squaredNorm() / (2 * 0.1 * 0.1));
    d.row(v) = a * g1 * Eigen::RowVector3d(0, 0, 1) + b * g2 * Eigen::RowVector3d(0, 0, -1);
  }
  return d;
}

}  // namespace ctrlavatar::test
