#pragma once
// The writer tests' input: a small skinned tube with every part of a SkinnedMeshExport filled.
#include <cmath>

#include "geometry/io/gltf_writer.hpp"

namespace ctrlavatar::geometry {

using Matrices4 = std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>>;

// A tube along +Y (11 rings of 7 vertices) on a 3-joint chain, with colours, normals, two morph
// targets and a 5-frame animation that bends both upper joints and moves the root.
inline SkinnedMeshExport tube() {
  SkinnedMeshExport e;
  e.name = "tube";
  e.generator = "ctrlavatar test";
  const int rings = 11, around = 7;
  e.vertices.resize(rings * around, 3);
  e.normals.resize(rings * around, 3);
  e.colours.resize(rings * around, 4);
  for (int r = 0; r < rings; ++r)
    for (int a = 0; a < around; ++a) {
      const double t = 2 * M_PI * a / around, y = r / double(rings - 1);
      e.vertices.row(r * around + a) << 0.1 * std::cos(t), y, 0.1 * std::sin(t);
      e.normals.row(r * around + a) << std::cos(t), 0, std::sin(t);
      e.colours.row(r * around + a) << y, 0.5, 1 - y, 1;
    }
  std::vector<int32_t> tri;
  for (int r = 0; r + 1 < rings; ++r)
    for (int a = 0; a < around; ++a) {
      const int i = r * around + a, j = r * around + (a + 1) % around;
      tri.insert(tri.end(), {i, j + around, j, i, i + around, j + around});
    }
  e.triangles = Eigen::Map<Triangles>(tri.data(), static_cast<Eigen::Index>(tri.size() / 3), 3);
  e.joint_names = {"root", "middle", "tip"};
  e.parents = {-1, 0, 1};
  e.rest_local.resize(3);
  e.rest_local[1].translation = {0, 0.5, 0};
  e.rest_local[2].translation = {0, 0.25, 0};
  e.rest_local[2].rotation = Eigen::Quaterniond(Eigen::AngleAxisd(0.3, Eigen::Vector3d::UnitY()));
  // Inverse bind = inverse rest world.
  Matrices4 world(3);
  for (int j = 0; j < 3; ++j)
    world[j] = (j ? world[j - 1] : Eigen::Matrix4d::Identity()) * e.rest_local[j].matrix();
  for (int j = 0; j < 3; ++j) e.inverse_bind.push_back(world[j].inverse());
  e.skin_joints.resize(e.vertices.rows(), 4);
  e.skin_weights.resize(e.vertices.rows(), 4);
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v) {
    const double y = e.vertices(v, 1);
    const double w0 = std::max(0.0, 1 - 2 * y), w2 = std::max(0.0, 4 * (y - 0.75)), w1 = 1 - w0 - w2;
    e.skin_joints.row(v) << 0, 1, 2, 0;
    e.skin_weights.row(v) << w0, w1, w2, 0;
  }
  e.morph_targets = Eigen::MatrixXd::Zero(3 * e.vertices.rows(), 2);
  for (Eigen::Index v = 0; v < e.vertices.rows(); ++v) {
    const double bump = std::exp(-std::pow((e.vertices(v, 1) - 0.5) / 0.1, 2));
    e.morph_targets.block<3, 1>(3 * v, 0) = 0.02 * bump * e.normals.row(v).transpose();
    e.morph_targets(3 * v + 1, 1) = -0.01 * e.vertices(v, 1);
  }
  e.morph_names = {"bulge", "squash"};
  GltfAnimationExport a;
  a.name = "bend";
  a.fps = 24;
  a.frames = 5;
  a.translated_joints = {0};
  for (size_t f = 0; f < a.frames; ++f) {
    a.rotations.push_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.1 * f, Eigen::Vector3d::UnitX())));
    a.rotations.push_back(Eigen::Quaterniond(Eigen::AngleAxisd(0.4 * f, Eigen::Vector3d::UnitZ())));
    a.rotations.push_back(e.rest_local[2].rotation *
                          Eigen::Quaterniond(Eigen::AngleAxisd(-0.3 * f, Eigen::Vector3d::UnitZ())));
    a.translations.push_back(Eigen::Vector3d(0.01 * f, 0.02, -0.03 * f));
  }
  e.animations.push_back(a);
  e.morph_weights.resize(5, 2);
  for (int f = 0; f < 5; ++f) e.morph_weights.row(f) << f / 4.0, 1 - f / 4.0;
  return e;
}

}  // namespace ctrlavatar::geometry
