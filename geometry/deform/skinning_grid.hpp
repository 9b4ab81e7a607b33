#pragma once
// The Fast-SNARF skinning grid (kernels/deform_skinning_grid.cl): skinning weights sampled at the nodes
// of a box around the canonical body (W, nodes x J, pose-independent), and per pose the blended
// 3x4 transform of every node, A_v = sum_j W_vj T_j, looked up trilinearly inside the deformer.
// The grid is the production skinning field in training; the MLP is the accuracy reference.
#include <Eigen/Core>

#include <vector>

#include "geometry/body/body_model.hpp"
#include "nn/tensor.hpp"
#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::geometry {

class SkinningField;

struct GridSpec {
  Eigen::Vector3f lo = Eigen::Vector3f::Constant(-1), hi = Eigen::Vector3f::Constant(1);
  int nx = 64, ny = 64, nz = 16;

  size_t nodes() const { return size_t(nx) * ny * nz; }
  Eigen::Vector3f node_position(size_t v) const;
  // The reference layout: the box of (bmin, bmax) scaled by `padding` about its centre, with
  // nx x ny x nz nodes (64 x 64 x 16: a Y-up body is thin along z, so z gets 4x fewer).
  static GridSpec around(const Eigen::Vector3d& bmin, const Eigen::Vector3d& bmax, double padding = 1.2,
                         int nx = 64, int ny = 64, int nz = 16);
  cl_float4 lo4() const { return {{lo.x(), lo.y(), lo.z(), 0}}; }
  cl_float4 hi4() const { return {{hi.x(), hi.y(), hi.z(), 0}}; }
  cl_int4 n4() const { return {{nx, ny, nz, 0}}; }
};

class SkinningGrid {
 public:
  SkinningGrid(ocl::Context& ctx, GridSpec spec, size_t joints);

  const GridSpec& spec() const { return spec_; }
  size_t joints() const { return joints_; }
  ocl::Buffer<float>& weights() { return weights_; }                    // nodes x J
  const ocl::Buffer<float>& transforms() const { return transforms_; }  // nodes x 12 (after blend)
  ocl::Buffer<float>& transforms() { return transforms_; }

  // Weights of the nearest body vertex at every node, then `smoothing_passes` passes of
  // neighbour averaging (a simple, deterministic field; training replaces it with the MLP's).
  void set_weights_from_body(const BodyModel& model, int smoothing_passes = 0);
  void set_weights(const std::vector<float>& weights);
  // W = the field's weights at the nodes (the production path: the MLP sampled on the grid).
  void set_weights_from_field(SkinningField& field);
  // Adds dL/dtheta of the field's parameters from dL/dW (re-evaluates the field at the nodes).
  void field_backward(SkinningField& field, const ocl::Buffer<float>& grad_weights);

  // A_v = sum_j W_vj T_j for one pose (T: J x 12).
  ocl::Event blend(const ocl::Buffer<float>& bone_transforms);
  // dL/dW from dL/dA (both on the device).
  ocl::Event blend_backward(const ocl::Buffer<float>& grad_transforms,
                            const ocl::Buffer<float>& bone_transforms, ocl::Buffer<float>& grad_weights);
  // y = A(x) [x; 1] for n points.
  ocl::Event forward(const ocl::Buffer<float>& x, size_t n, ocl::Buffer<float>& y);

 private:
  ocl::Context& ctx_;
  const ocl::Program& program_;
  GridSpec spec_;
  size_t joints_;
  ocl::Buffer<float> weights_, transforms_;
  nn::Tensor nodes_, d_weights_;
  const nn::Tensor& node_positions();
};

}  // namespace ctrlavatar::geometry
