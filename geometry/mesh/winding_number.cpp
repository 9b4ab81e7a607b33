#include "geometry/mesh/winding_number.hpp"

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <numeric>
#include <stdexcept>

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {
namespace {

struct BuildNode {
  int left = -1, right = -1, first = 0, count = 0;
  Eigen::Vector3d centre = Eigen::Vector3d::Zero(), area_vector = Eigen::Vector3d::Zero();
  Eigen::Matrix3d second = Eigen::Matrix3d::Zero();  // C_ij = sum_t A_t,i (c_t - centre)_j
  double radius = 0;
};

struct TreeBuilder {
  const TriangleMesh& mesh;
  size_t leaf_size;
  std::vector<int> order;  // triangle indices in tree order
  std::vector<Eigen::Vector3d> centroid, area_vec;
  std::vector<double> area;
  std::vector<BuildNode> nodes;

  Eigen::Vector3d vertex(uint32_t v) const {
    return Eigen::Vector3d(mesh.positions[3 * v], mesh.positions[3 * v + 1], mesh.positions[3 * v + 2]);
  }

  int build(int first, int count) {
    const int id = int(nodes.size());
    nodes.emplace_back();
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
    for (int k = first; k < first + count; ++k) {
      lo = lo.cwiseMin(centroid[size_t(order[size_t(k)])]);
      hi = hi.cwiseMax(centroid[size_t(order[size_t(k)])]);
    }
    int left = -1, right = -1;
    if (size_t(count) > leaf_size) {
      int axis;
      (hi - lo).maxCoeff(&axis);
      const int mid = first + count / 2;
      std::nth_element(order.begin() + first, order.begin() + mid, order.begin() + first + count,
                       [&](int a, int b) { return centroid[size_t(a)][axis] < centroid[size_t(b)][axis]; });
      left = build(first, mid - first);
      right = build(mid, first + count - mid);
    }
    BuildNode& n = nodes[size_t(id)];
    n.left = left;
    n.right = right;
    n.first = first;
    n.count = count;
    double total = 0;
    for (int k = first; k < first + count; ++k) {
      const size_t t = size_t(order[size_t(k)]);
      n.area_vector += area_vec[t];
      n.centre += area[t] * centroid[t];
      total += area[t];
    }
    n.centre = total > 0 ? Eigen::Vector3d(n.centre / total) : Eigen::Vector3d(0.5 * (lo + hi));
    for (int k = first; k < first + count; ++k) {
      const size_t t = size_t(order[size_t(k)]);
      for (int c = 0; c < 3; ++c)
        n.radius = std::max(n.radius, (vertex(mesh.triangles[3 * t + size_t(c)]) - n.centre).norm());
      n.second += area_vec[t] * (centroid[t] - n.centre).transpose();
    }
    return id;
  }
};

}  // namespace

WindingNumbers::WindingNumbers(ocl::Context& ctx, const TriangleMesh& mesh, size_t leaf_size)
    : ctx_(ctx), program_(ctx.program("mesh_winding_number.cl")), triangles_(mesh.triangle_count()) {
  const auto problems = structural_problems(mesh);
  if (!problems.empty())
    throw std::invalid_argument("winding numbers: " + problems.front().element + ": " +
                                problems.front().message);
  TreeBuilder b{mesh, std::max<size_t>(leaf_size, 1), {}, {}, {}, {}, {}};
  b.order.resize(triangles_);
  std::iota(b.order.begin(), b.order.end(), 0);
  b.centroid.resize(triangles_);
  b.area_vec.resize(triangles_);
  b.area.resize(triangles_);
  for (size_t t = 0; t < triangles_; ++t) {
    const auto v0 = b.vertex(mesh.triangles[3 * t]), v1 = b.vertex(mesh.triangles[3 * t + 1]),
               v2 = b.vertex(mesh.triangles[3 * t + 2]);
    b.centroid[t] = (v0 + v1 + v2) / 3.0;
    b.area_vec[t] = 0.5 * (v1 - v0).cross(v2 - v0);
    b.area[t] = b.area_vec[t].norm();
  }
  b.build(0, int(triangles_));
  node_count_ = b.nodes.size();
  std::vector<float> nf(16 * node_count_, 0.0f);
  std::vector<int> ni(4 * node_count_);
  for (size_t k = 0; k < node_count_; ++k) {
    const auto& n = b.nodes[k];
    for (int c = 0; c < 3; ++c) {
      nf[16 * k + size_t(c)] = float(n.centre[c]);
      nf[16 * k + 4 + size_t(c)] = float(n.area_vector[c]);
    }
    nf[16 * k + 3] = float(n.radius);
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) nf[16 * k + 7 + size_t(3 * i + j)] = float(n.second(i, j));
    ni[4 * k] = n.left;
    ni[4 * k + 1] = n.right;
    ni[4 * k + 2] = n.first;
    ni[4 * k + 3] = n.count;
  }
  std::vector<std::uint32_t> tri(3 * triangles_);
  for (size_t k = 0; k < triangles_; ++k)
    for (int c = 0; c < 3; ++c) tri[3 * k + size_t(c)] = mesh.triangles[3 * size_t(b.order[k]) + size_t(c)];
  vertices_ = ocl::Buffer<float>(ctx, mesh.positions, "winding-number vertices");
  tri_ = ocl::Buffer<std::uint32_t>(ctx, tri, "winding-number triangles");
  node_f_ = ocl::Buffer<float>(ctx, nf, "winding-number tree (floats)");
  node_i_ = ocl::Buffer<int>(ctx, ni, "winding-number tree (ints)");
}

std::vector<float> WindingNumbers::evaluate(const std::vector<float>& queries, float beta) {
  const size_t nq = queries.size() / 3;
  if (nq == 0) return {};
  ocl::Buffer<float> q(ctx_, queries, "winding-number queries"), w(ctx_, nq, "winding numbers");
  ocl::Kernel k(program_, "winding_number_tree");
  k.set_args(q, vertices_, tri_, node_f_, node_i_, cl_uint(nq), beta, w);
  k.launch1d(ctx_.queue(), nq, 64);
  return w.download(ctx_.queue());
}

std::vector<float> WindingNumbers::evaluate_exact(const std::vector<float>& queries) {
  const size_t nq = queries.size() / 3;
  if (nq == 0) return {};
  ocl::Buffer<float> q(ctx_, queries, "winding-number queries"), w(ctx_, nq, "winding numbers");
  ocl::Kernel k(program_, "winding_number_exact");
  k.set_args(q, vertices_, tri_, cl_uint(nq), cl_uint(triangles_), w);
  k.launch1d(ctx_.queue(), nq, 64);
  return w.download(ctx_.queue());
}

std::vector<std::uint8_t> inside_labels(const std::vector<float>& winding, float threshold) {
  std::vector<std::uint8_t> out(winding.size());
  for (size_t i = 0; i < winding.size(); ++i) out[i] = winding[i] > threshold;
  return out;
}

}  // namespace ctrlavatar::geometry
