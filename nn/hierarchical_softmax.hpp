#pragma once
// The hierarchical softmax of the skinning weights (../shared/spec/REFERENCE.md), generic over
// a rig given by its parent array. Logits: one per joint (the joint's own logit; the root's is
// the root gate when the root branches), then one extra gate logit per branch point below the
// root, in increasing joint order. All logits are multiplied by `scale` (20 in the reference).
#include <string>
#include <vector>

#include "host/ocl/kernel.hpp"
#include "nn/module.hpp"

namespace ctrlavatar::nn {

struct KinematicTree {
  // parents[j] < 0 for the root (exactly one); every other joint's parent is a joint.
  explicit KinematicTree(std::vector<int> parents);
  static KinematicTree smplx();  // the 55 joints of SMPL-X (its kintree_table row 0)

  size_t joints() const { return parents.size(); }
  size_t logits() const { return parents.size() + extra_gates; }

  std::vector<int> parents;
  std::vector<int> order;        // root first, parents before children (breadth first)
  std::vector<int> child_start;  // joints + 1 entries into children
  std::vector<int> children;     // children of each joint, increasing
  std::vector<int> gate;         // logit deciding joint j's split, −1 for a leaf
  size_t extra_gates = 0;        // branch points below the root
};

class HierarchicalSoftmax : public Module {
 public:
  HierarchicalSoftmax(ocl::Context& ctx, KinematicTree tree, float scale = 20.0f);
  std::string kind() const override { return "hierarchical_softmax"; }
  size_t input_features() const override { return tree_.logits(); }
  size_t output_features() const override { return tree_.joints(); }
  const KinematicTree& tree() const { return tree_; }
  float scale() const { return scale_; }
  // Tangent slabs (∂logits/∂x) give the weights' tangents ∂w/∂x (for ∂LBS/∂x), and the
  // backward is the reverse mode of both (a loss on ∂w/∂x reaches the logits and their tangents).
  const Tensor& forward(ocl::Context& ctx, const Tensor& logits) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_weights) override;
  // The forward kernel's OpenCL source for this tree: the generic walk written out straight-line
  // (kernels/nn_softmax.cl nn_hsoftmax_forward is its template and its reference in the tests).
  static std::string generated_forward_source(const KinematicTree& tree);

 private:
  KinematicTree tree_;
  float scale_;
  ocl::Buffer<int> order_, child_start_, children_, gate_;
  const Tensor* input_ = nullptr;
  Tensor out_t_, d_in_;
  ocl::Kernel fwd_, bwd_;
};

}  // namespace ctrlavatar::nn
