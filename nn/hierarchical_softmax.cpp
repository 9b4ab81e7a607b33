#include "nn/hierarchical_softmax.hpp"

#include <algorithm>
#include <deque>
#include <string>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "host/ocl/kernel_sources.hpp"
#include "nn/kernels.hpp"

namespace ctrlavatar::nn {

namespace {
constexpr size_t kMaxJoints = 128;  // NN_MAX_JOINTS in kernels/nn_softmax.cl
}

KinematicTree::KinematicTree(std::vector<int> p) : parents(std::move(p)) {
  const int J = static_cast<int>(parents.size());
  if (J == 0) throw ArgumentError("kinematic tree without joints");
  if (parents.size() > kMaxJoints) throw ArgumentError("kinematic tree: at most 128 joints");
  int root = -1;
  std::vector<std::vector<int>> kids(J);
  for (int j = 0; j < J; ++j) {
    if (parents[j] < 0) {
      if (root >= 0)
        throw ArgumentError("kinematic tree: joints " + std::to_string(root) + " and " + std::to_string(j) +
                            " are both roots");
      root = j;
    } else if (parents[j] >= J || parents[j] == j) {
      throw ArgumentError("kinematic tree: joint " + std::to_string(j) + " has invalid parent " +
                          std::to_string(parents[j]));
    } else {
      kids[parents[j]].push_back(j);
    }
  }
  if (root < 0) throw ArgumentError("kinematic tree without a root");
  std::deque<int> queue{root};
  while (!queue.empty()) {
    const int j = queue.front();
    queue.pop_front();
    order.push_back(j);
    for (int c : kids[j]) queue.push_back(c);
  }
  if (static_cast<int>(order.size()) != J)
    throw ArgumentError("kinematic tree: a cycle or an unreachable joint");
  child_start.assign(J + 1, 0);
  for (int j = 0; j < J; ++j) {
    child_start[j + 1] = child_start[j] + static_cast<int>(kids[j].size());
    children.insert(children.end(), kids[j].begin(), kids[j].end());
  }
  gate.assign(J, -1);
  for (int j = 0; j < J; ++j) {
    if (kids[j].empty()) continue;
    if (kids[j].size() == 1)
      gate[j] = kids[j][0];  // a single child's own logit
    else if (j == root)
      gate[j] = root;  // the root's own logit x_0
    else
      gate[j] = J + static_cast<int>(extra_gates++);
  }
}

KinematicTree KinematicTree::smplx() {
  return KinematicTree({-1, 0,  0,  0,  1,  2,  3,  4,  5,  6,  7,  8,  9,  9,  9,  12, 13, 14, 16,
                        17, 18, 19, 15, 15, 15, 20, 25, 26, 20, 28, 29, 20, 31, 32, 20, 34, 35, 20,
                        37, 38, 21, 40, 41, 21, 43, 44, 21, 46, 47, 21, 49, 50, 21, 52, 53});
}

namespace {
// The kernels' per-point arrays sized to the tree (joints rounded up to 16), not to the largest
// tree: PoCL keeps every work-item's private arrays of a work-group side by side, so 128-entry
// arrays for SMPL-X's 55 joints more than double what the walk touches.
std::string joint_bound(const KinematicTree& tree) {
  const size_t bound = std::max<size_t>(16, (tree.joints() + 15) / 16 * 16);
  return "-DNN_MAX_JOINTS=" + std::to_string(bound);
}
}  // namespace

namespace {
// The forward walk of kernels/nn_softmax.cl written out for one tree, 8 points per work-item in
// float8 lanes: every joint's mass, split and share a named vector, every index a constant. The
// generic kernel reads the tree from buffers in data-dependent loops over private arrays, one
// point per work-item, which PoCL does not vectorise (exp is a call; POCL.md). Same math, same
// order of operations; exp and σ are the FMA-only ones of kernels/nn_softplus.cl (within 1e-7
// relative of the builtins), so the bits differ from the generic kernel's by rounding only.
std::string tree_forward_source(const KinematicTree& tree) {
  const size_t J = tree.joints();
  auto kids_of = [&](int j) {
    std::vector<int> kids;
    for (int c = tree.child_start[static_cast<size_t>(j)]; c < tree.child_start[static_cast<size_t>(j) + 1];
         ++c)
      kids.push_back(tree.children[static_cast<size_t>(c)]);
    return kids;
  };
  auto splits = [&](int j) { return tree.gate[static_cast<size_t>(j)] >= 0 && !kids_of(j).empty(); };
  std::string v, t;  // the value walk; the tangent walk of one slab
  auto line = [](std::string& out, const std::string& text) { out += "  " + text + "\n"; };
  auto X = [](int l) { return "NN_LD(x, " + std::to_string(l) + ")"; };
  auto T = [](int l) { return "NN_LD(t, " + std::to_string(l) + ")"; };
  const std::string root = std::to_string(tree.order[0]);
  line(v, "const float8 m" + root + " = (float8)(1.0f);");
  line(t, "  const float8 dm" + root + " = (float8)(0.0f);");
  for (int j : tree.order) {
    const std::string sj = std::to_string(j);
    const std::vector<int> kids = kids_of(j);
    if (!splits(j)) {
      line(v, "NN_ST(o, " + sj + ", m" + sj + ");");
      line(t, "  NN_ST(d, " + sj + ", dm" + sj + ");");
      continue;
    }
    const int g = tree.gate[static_cast<size_t>(j)];
    line(v, "const float8 s" + sj + " = nn_sigmoid_float8(scale * " + X(g) + ");");
    if (kids.size() == 1) {
      line(v, "const float8 q" + std::to_string(kids[0]) + " = (float8)(1.0f);");
    } else {
      for (int c : kids) line(v, "const float8 z" + std::to_string(c) + " = scale * " + X(c) + ";");
      std::string mx = "z" + std::to_string(kids[0]);
      for (size_t k = 1; k < kids.size(); ++k) mx = "fmax(" + mx + ", z" + std::to_string(kids[k]) + ")";
      line(v, "const float8 mx" + sj + " = " + mx + ";");
      std::string sum;
      for (int c : kids) {
        const std::string sc = std::to_string(c);
        line(v, "const float8 e" + sc + " = nn_exp_neg_float8(mx" + sj + " - z" + sc + ");");
        sum += (sum.empty() ? "e" : " + e") + sc;
      }
      line(v, "const float8 sum" + sj + " = " + sum + ";");
      for (int c : kids)
        line(v, "const float8 q" + std::to_string(c) + " = e" + std::to_string(c) + " / sum" + sj + ";");
    }
    for (int c : kids) {
      const std::string sc = std::to_string(c);
      line(v, "const float8 m" + sc + " = m" + sj + " * s" + sj + " * q" + sc + ";");
    }
    line(v, "NN_ST(o, " + sj + ", m" + sj + " * (1.0f - s" + sj + "));");
    // Tangents: ds_j, dw_j, then each child's dm (qt and dq only with several children).
    line(t, "  const float8 ds" + sj + " = scale * s" + sj + " * (1.0f - s" + sj + ") * " + T(g) + ";");
    line(t, "  NN_ST(d, " + sj + ", dm" + sj + " * (1.0f - s" + sj + ") - m" + sj + " * ds" + sj + ");");
    if (kids.size() > 1) {
      std::string qt = "(float8)(0.0f)";
      for (int c : kids) qt = "fma(q" + std::to_string(c) + ", " + T(c) + ", " + qt + ")";
      line(t, "  const float8 qt" + sj + " = " + qt + ";");
    }
    for (int c : kids) {
      const std::string sc = std::to_string(c);
      std::string dm = "dm" + sj + " * s" + sj + " * q" + sc + " + m" + sj + " * ds" + sj + " * q" + sc;
      if (kids.size() > 1)
        dm += " + m" + sj + " * s" + sj + " * (scale * q" + sc + " * (" + T(c) + " - qt" + sj + "))";
      line(t, "  const float8 dm" + sc + " = " + dm + ";");
    }
  }
  const std::string sJ = std::to_string(J);
  return std::string(kernels::source("nn_softplus.cl")) +
         "\n// Generated by nn/hierarchical_softmax.cpp for a tree of " + sJ +
         " joints: points p0 .. p0 + 7 in the lanes (rows past P read row P − 1 and are not written).\n"
         "#define NN_LD(a, l) ((float8)(a##0[l], a##1[l], a##2[l], a##3[l], a##4[l], a##5[l], a##6[l], "
         "a##7[l]))\n"
         "#define NN_ST(a, j, val) do { const float8 nn_v = (val); a##0[j] = nn_v.s0; \\\n"
         "  if (n > 1) a##1[j] = nn_v.s1; if (n > 2) a##2[j] = nn_v.s2; if (n > 3) a##3[j] = nn_v.s3; \\\n"
         "  if (n > 4) a##4[j] = nn_v.s4; if (n > 5) a##5[j] = nn_v.s5; if (n > 6) a##6[j] = nn_v.s6; \\\n"
         "  if (n > 7) a##7[j] = nn_v.s7; } while (0)\n"
         "#define NN_ROWS(a, base, width) \\\n"
         "  __global const float* a##0 = base + (size_t)min(p0 + 0u, P - 1u) * width; \\\n"
         "  __global const float* a##1 = base + (size_t)min(p0 + 1u, P - 1u) * width; \\\n"
         "  __global const float* a##2 = base + (size_t)min(p0 + 2u, P - 1u) * width; \\\n"
         "  __global const float* a##3 = base + (size_t)min(p0 + 3u, P - 1u) * width; \\\n"
         "  __global const float* a##4 = base + (size_t)min(p0 + 4u, P - 1u) * width; \\\n"
         "  __global const float* a##5 = base + (size_t)min(p0 + 5u, P - 1u) * width; \\\n"
         "  __global const float* a##6 = base + (size_t)min(p0 + 6u, P - 1u) * width; \\\n"
         "  __global const float* a##7 = base + (size_t)min(p0 + 7u, P - 1u) * width\n"
         "#define NN_OUT(a, base) \\\n"
         "  __global float* a##0 = base + (size_t)(p0 + 0u) * " +
         sJ + "; __global float* a##1 = a##0 + " + sJ +
         "; \\\n"
         "  __global float* a##2 = a##1 + " +
         sJ + "; __global float* a##3 = a##2 + " + sJ +
         "; \\\n"
         "  __global float* a##4 = a##3 + " +
         sJ + "; __global float* a##5 = a##4 + " + sJ +
         "; \\\n"
         "  __global float* a##6 = a##5 + " +
         sJ + "; __global float* a##7 = a##6 + " + sJ +
         "\n"
         "__kernel void nn_hsoftmax_tree_forward(__global const float* logits, __global float* w, const uint "
         "P,\n"
         "                                       const uint L, const uint slabs, const float scale) {\n"
         "  const uint p0 = 8u * (uint)get_global_id(0);\n"
         "  if (p0 >= P) return;\n"
         "  const uint n = min(8u, P - p0);\n"
         "  NN_ROWS(x, logits, L);\n"
         "  NN_OUT(o, w);\n" +
         v +
         "  for (uint k = 1; k < slabs; ++k) {\n"
         "    __global const float* tk = logits + (size_t)k * P * L;\n"
         "    __global float* dk = w + (size_t)k * P * " +
         sJ +
         ";\n"
         "    NN_ROWS(t, tk, L);\n"
         "    NN_OUT(d, dk);\n" +
         t + "  }\n}\n";
}

const ocl::Program& tree_forward_program(ocl::Context& ctx, const KinematicTree& tree) {
  const std::string source = tree_forward_source(tree);
  // The in-process key: one program per tree (the disk cache keys by the source itself).
  std::string name = "nn_hsoftmax_tree";
  for (int p : tree.parents) name += "_" + std::to_string(p);
  return ctx.program_from_source(name, source);
}
}  // namespace

std::string HierarchicalSoftmax::generated_forward_source(const KinematicTree& tree) {
  return tree_forward_source(tree);
}

HierarchicalSoftmax::HierarchicalSoftmax(ocl::Context& ctx, KinematicTree tree, float scale)
    : tree_(std::move(tree)),
      scale_(scale),
      fwd_(tree_forward_program(ctx, tree_), "nn_hsoftmax_tree_forward"),
      bwd_(program(ctx, "nn_softmax.cl", joint_bound(tree_)), "nn_hsoftmax_backward") {
  order_ = ocl::Buffer<int>(ctx, tree_.order, "tree order");
  child_start_ = ocl::Buffer<int>(ctx, tree_.child_start, "tree child_start");
  std::vector<int> kids = tree_.children;
  if (kids.empty()) kids.push_back(0);  // a single joint: OpenCL has no empty buffers
  children_ = ocl::Buffer<int>(ctx, kids, "tree children");
  gate_ = ocl::Buffer<int>(ctx, tree_.gate, "tree gates");
}

const Tensor& HierarchicalSoftmax::forward(ocl::Context& ctx, const Tensor& x) {
  if (x.features() != tree_.logits())
    throw ArgumentError("hierarchical softmax: " + x.describe() + " has " + std::to_string(x.features()) +
                        " features, the tree needs " + std::to_string(tree_.logits()) + " logits");
  input_ = &x;
  out_t_.reshape(ctx, x.points(), tree_.joints(), x.slabs(), "skinning weights");
  fwd_.set_args(x.buffer(), out_t_.buffer(), u32(x.points()), u32(tree_.logits()), u32(x.slabs()), scale_);
  fwd_.launch1d(ctx.queue(), (x.points() + 7) / 8, kLocal);
  return out_t_;
}

const Tensor& HierarchicalSoftmax::backward(ocl::Context& ctx, const Tensor& dw) {
  if (!input_) throw ArgumentError("hierarchical softmax: backward before forward");
  if (dw.features() != tree_.joints() || dw.points() != input_->points() || dw.slabs() != input_->slabs())
    throw ArgumentError("hierarchical softmax backward: " + dw.describe() + " does not match the forward");
  d_in_.reshape(ctx, dw.points(), tree_.logits(), dw.slabs(), "logit gradient");
  bwd_.set_args(input_->buffer(), dw.buffer(), d_in_.buffer(), u32(dw.points()), u32(tree_.joints()),
                u32(tree_.logits()), u32(dw.slabs()), scale_, order_, child_start_, children_, gate_);
  bwd_.launch1d(ctx.queue(), dw.points(), kLocal);
  return d_in_;
}

}  // namespace ctrlavatar::nn
