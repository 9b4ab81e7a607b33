#include "nn/hierarchical_softmax.hpp"

#include <algorithm>
#include <deque>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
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

HierarchicalSoftmax::HierarchicalSoftmax(ocl::Context& ctx, KinematicTree tree, float scale)
    : tree_(std::move(tree)),
      scale_(scale),
      fwd_(program(ctx, "nn_softmax.cl", joint_bound(tree_)), "nn_hsoftmax_forward"),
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
  fwd_.set_args(x.buffer(), out_t_.buffer(), u32(x.points()), u32(tree_.joints()), u32(tree_.logits()),
                u32(x.slabs()), scale_, order_, child_start_, children_, gate_);
  fwd_.launch1d(ctx.queue(), x.points(), kLocal);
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
