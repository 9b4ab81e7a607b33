#include "geometry/deform/skinning_grid.hpp"

#include "geometry/mesh/nearest_point.hpp"
#include "geometry/fields/skinning_field.hpp"
#include "host/base/errors.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {

Eigen::Vector3f GridSpec::node_position(size_t v) const {
  const size_t ix = v % nx, iy = (v / nx) % ny, iz = v / (size_t(nx) * ny);
  const Eigen::Vector3f f(float(ix) / float(nx - 1), float(iy) / float(ny - 1), float(iz) / float(nz - 1));
  return lo + f.cwiseProduct(hi - lo);
}

GridSpec GridSpec::around(const Eigen::Vector3d& bmin, const Eigen::Vector3d& bmax, double padding, int nx,
                          int ny, int nz) {
  if (nx < 2 || ny < 2 || nz < 2) throw ArgumentError("a skinning grid needs at least 2 nodes per axis");
  GridSpec s;
  const Eigen::Vector3d c = 0.5 * (bmin + bmax), h = 0.5 * padding * (bmax - bmin);
  s.lo = (c - h).cast<float>();
  s.hi = (c + h).cast<float>();
  s.nx = nx;
  s.ny = ny;
  s.nz = nz;
  return s;
}

SkinningGrid::SkinningGrid(ocl::Context& ctx, GridSpec spec, size_t joints)
    : ctx_(ctx),
      program_(ctx.program("deform_skinning_grid.cl")),
      spec_(spec),
      joints_(joints),
      weights_(ctx, spec.nodes() * joints, "skinning grid weights"),
      transforms_(ctx, spec.nodes() * 12, "skinning grid transforms") {}

void SkinningGrid::set_weights(const std::vector<float>& w) { weights_.upload(ctx_.queue(), w); }

void SkinningGrid::set_weights_from_body(const BodyModel& model, int smoothing_passes) {
  if (model.joint_count() != joints_)
    throw ArgumentError("skinning grid of " + std::to_string(joints_) + " joints given a body with " +
                        std::to_string(model.joint_count()));
  std::vector<float> nodes(3 * spec_.nodes()), verts(3 * model.vertex_count());
  for (size_t v = 0; v < spec_.nodes(); ++v) {
    const auto p = spec_.node_position(v);
    for (int k = 0; k < 3; ++k) nodes[3 * v + k] = p[k];
  }
  for (size_t v = 0; v < model.vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) verts[3 * v + k] = static_cast<float>(model.template_vertices(v, k));
  const auto nearest = nearest_points(ctx_, nodes, verts);
  std::vector<float> w(spec_.nodes() * joints_, 0.0f);
  for (size_t v = 0; v < spec_.nodes(); ++v) {
    const size_t src = static_cast<size_t>(nearest.index[v]);
    for (uint32_t e = model.weights.offsets[src]; e < model.weights.offsets[src + 1]; ++e)
      w[v * joints_ + static_cast<size_t>(model.weights.joints[e])] +=
          static_cast<float>(model.weights.weights[e]);
  }
  // Nearest-vertex weights jump where the nearest vertex changes part (between fingers, arm and
  // torso); a few passes of 7-point averaging make the field smooth, as a fitted MLP is. Each pass
  // keeps every node's weights summing to 1.
  std::vector<float> next(w.size());
  const size_t nx = size_t(spec_.nx), ny = size_t(spec_.ny), nz = size_t(spec_.nz);
  for (int pass = 0; pass < smoothing_passes; ++pass) {
    for (size_t z = 0; z < nz; ++z)
      for (size_t y = 0; y < ny; ++y)
        for (size_t x = 0; x < nx; ++x) {
          const size_t v = (z * ny + y) * nx + x;
          size_t nb[7] = {v, v, v, v, v, v, v};
          if (x > 0) nb[1] = v - 1;
          if (x + 1 < nx) nb[2] = v + 1;
          if (y > 0) nb[3] = v - nx;
          if (y + 1 < ny) nb[4] = v + nx;
          if (z > 0) nb[5] = v - nx * ny;
          if (z + 1 < nz) nb[6] = v + nx * ny;
          for (size_t j = 0; j < joints_; ++j) {
            float s = 0;
            for (size_t k = 0; k < 7; ++k) s += w[nb[k] * joints_ + j];
            next[v * joints_ + j] = s / 7.0f;
          }
        }
    w.swap(next);
  }
  set_weights(w);
}

const nn::Tensor& SkinningGrid::node_positions() {
  if (nodes_.points() != spec_.nodes()) {
    std::vector<float> p(3 * spec_.nodes());
    for (size_t v = 0; v < spec_.nodes(); ++v) {
      const auto x = spec_.node_position(v);
      for (int k = 0; k < 3; ++k) p[3 * v + size_t(k)] = x[k];
    }
    nodes_ = nn::Tensor(ctx_, p, spec_.nodes(), 3, 1, "skinning grid nodes");
  }
  return nodes_;
}

void SkinningGrid::set_weights_from_field(SkinningField& field) {
  if (field.joints() != joints_)
    throw ArgumentError("skinning grid: the field has " + std::to_string(field.joints()) + " joints");
  const nn::Tensor& w = field.evaluate(ctx_, node_positions());
  weights_.copy_from(ctx_.queue(), w.buffer(), spec_.nodes() * joints_);
}

void SkinningGrid::field_backward(SkinningField& field, const ocl::Buffer<float>& grad_weights) {
  field.evaluate(ctx_, node_positions());
  d_weights_.reshape(ctx_, spec_.nodes(), joints_, 1, "skinning grid dL/dW");
  d_weights_.buffer().copy_from(ctx_.queue(), grad_weights, spec_.nodes() * joints_);
  field.backward(ctx_, d_weights_);
}

ocl::Event SkinningGrid::blend(const ocl::Buffer<float>& bone_transforms) {
  if (bone_transforms.size() < 12 * joints_)
    throw ArgumentError("skinning grid blend: " + bone_transforms.describe() + " is too small");
  ocl::Kernel k(program_, "grid_blend_forward");
  k.set_args(weights_, bone_transforms, cl_uint(spec_.nodes()), cl_uint(joints_), transforms_);
  return k.launch1d(ctx_.queue(), spec_.nodes(), 64);
}

ocl::Event SkinningGrid::blend_backward(const ocl::Buffer<float>& grad_transforms,
                                        const ocl::Buffer<float>& bone_transforms,
                                        ocl::Buffer<float>& grad_weights) {
  if (grad_weights.size() < spec_.nodes() * joints_)
    throw ArgumentError("skinning grid: " + grad_weights.describe() + " is too small");
  ocl::Kernel k(program_, "grid_blend_backward");
  k.set_args(grad_transforms, bone_transforms, cl_uint(spec_.nodes()), cl_uint(joints_), grad_weights);
  return k.launch1d(ctx_.queue(), spec_.nodes(), 64);
}

ocl::Event SkinningGrid::forward(const ocl::Buffer<float>& x, size_t n, ocl::Buffer<float>& y) {
  ocl::Kernel k(program_, "grid_lbs_forward");
  k.set_args(x, transforms_, spec_.lo4(), spec_.hi4(), spec_.n4(), cl_uint(n), y);
  return k.launch1d(ctx_.queue(), n, 64);
}

}  // namespace ctrlavatar::geometry
