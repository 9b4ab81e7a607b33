#pragma once
// The layers of the method, each a forward/backward pair on the Module contract (module.hpp),
// with its kernels in kernels/nn_<family>.cl and its math in docs/kernels.md (## nn/).
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "host/ocl/kernel.hpp"
#include "nn/gemm.hpp"
#include "nn/kernels.hpp"
#include "nn/module.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::nn {

class Activation;
class Concat;

// y = x·Wᵀ + b over every row (bias on slab 0 only: tangents have none). With weight
// normalisation the parameters are v (out × in), g (out) and b, and W[o,:] = g[o]·v[o,:]/‖v[o,:]‖;
// else W (out × in) and b. Views: <name>.weight or <name>.v + <name>.g, and <name>.bias.
class Linear : public Module {
 public:
  Linear(ocl::Context& ctx, ParameterStore& store, const std::string& name, size_t in, size_t out,
         bool bias = true, bool weight_norm = false, int group = 0);
  std::string kind() const override { return "linear"; }
  size_t input_features() const override { return in_; }
  size_t output_features() const override { return out_; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& input) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) override;

  // forward() and, fused into the same kernel, Softplus_β of the output into `act` (which then
  // holds z as its input for its own backward). Only on the tiled path for one slab; returns
  // the activation's output, or nullptr (having done nothing) where the fusion does not apply, so
  // the caller runs the two separately.
  const Tensor* forward_softplus(ocl::Context& ctx, const Tensor& input, Activation& act);

  // backward() and, in the input-gradient kernel's epilogue, the backward of the Softplus `act`
  // that produced this layer's input — through the skip concatenation `skip` when not null
  // (input = skip_scale·[Softplus(z), encoded]: the encoded part's gradient goes to `d_encoded`,
  // added when accumulate_encoded). Returns act's input gradient (dL/dz, owned by act), or nullptr
  // (having done nothing) where the fusion does not apply: not the tiled path, tangent slabs.
  Tensor* backward_softplus(ocl::Context& ctx, const Tensor& d_output, Activation& act, const Concat* skip,
                            Tensor* d_encoded, bool accumulate_encoded);

  // Whether backward() computes dL/dx (default on). Off: parameter gradients only, and backward()
  // returns an empty tensor (0 points) — for a first layer whose input needs no gradient.
  void set_input_gradient(bool on) { input_gradient_ = on; }
  bool weight_norm() const { return weight_norm_; }
  bool has_bias() const { return bias_; }
  const std::string& name() const { return name_; }
  // Offsets of the views in the store (v for weight normalisation, else W).
  size_t weight_offset() const { return w_off_; }
  size_t g_offset() const { return g_off_; }
  size_t bias_offset() const { return b_off_; }

  // The weights the forward uses (out × in, row-major) and their offset in the returned buffer:
  // the store's W, or with weight normalisation g·v/‖v‖ computed now into a buffer of its own.
  std::pair<const ocl::Buffer<float>*, size_t> effective_weights(ocl::Context& ctx);

 private:
  void weight_gradient_tiled(ocl::Context& ctx, const Tensor& dy, size_t k);
  ParameterStore& store_;
  std::string name_;
  size_t in_, out_;
  bool bias_, weight_norm_;
  bool input_gradient_ = true;
  size_t w_off_ = 0, g_off_ = 0, b_off_ = 0;
  const Tensor* input_ = nullptr;
  Tensor out_t_, d_in_;
  ocl::Buffer<float> w_eff_, w_t_, dy_t_, x_t_, d_w_;
  Abt abt_;
  Transpose transpose_;
  Gemm gemm_;  // the tiled path (nn/gemm.hpp), chosen by linear_path()
  ocl::Kernel wn_forward_, wn_backward_, row_sums_;
};

enum class ActivationKind { Identity = 0, ReLU = 1, Softplus = 2, Sigmoid = 3, Tanh = 4 };
ActivationKind activation_from_name(const std::string& name);  // "identity"/"none", "relu", "softplus", ...
std::string activation_name(ActivationKind k);

// y = f(z) pointwise; Softplus(β) = log(1 + exp(βz))/β, numerically stable for large βz.
class Activation : public Module {
 public:
  Activation(ocl::Context& ctx, ActivationKind kind, size_t features, float beta = 1.0f);
  std::string kind() const override { return activation_name(kind_); }
  size_t input_features() const override { return features_; }
  size_t output_features() const override { return features_; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& input) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) override;
  ActivationKind activation() const { return kind_; }
  // For a kernel that computes f(z) itself (Linear::forward_softplus): records z as the input of
  // backward and returns the output tensor, shaped like z, for the caller to fill.
  Tensor& adopt_input(ocl::Context& ctx, const Tensor& z);
  // For a kernel that computes this activation's backward itself (Linear::backward_softplus):
  // the input-gradient tensor, shaped like the input z of the last forward, for it to fill.
  Tensor& adopt_gradient(ocl::Context& ctx, const Tensor& z);
  const Tensor* input() const { return input_; }  // z of the last forward (null before one)
  float beta() const { return beta_; }

 private:
  ActivationKind kind_;
  size_t features_;
  float beta_;
  const Tensor* input_ = nullptr;
  Tensor out_t_, d_in_;
  ocl::Kernel fwd_, bwd_;
};

// NeRF frequency encoding: [x, sin(2⁰x), cos(2⁰x), …, sin(2^(L-1)x), cos(2^(L-1)x)], no π factor,
// d·(1 + 2L) features (each block d wide).
class FrequencyEncoding : public Module {
 public:
  FrequencyEncoding(ocl::Context& ctx, size_t inputs, size_t frequencies);
  std::string kind() const override { return "frequency"; }
  size_t input_features() const override { return d_; }
  size_t output_features() const override { return d_ * (1 + 2 * L_); }
  size_t frequencies() const { return L_; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& input) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) override;

 private:
  size_t d_, L_;
  const Tensor* input_ = nullptr;
  Tensor out_t_, d_in_;
  ocl::Kernel fwd_, bwd_;
};

// y = scale·cat(a, b) along features; the skip connection is cat(h, input) with scale 1/√2.
class Concat : public BinaryModule {
 public:
  Concat(ocl::Context& ctx, size_t fa, size_t fb, float scale = 1.0f);
  static float skip_scale();  // 1/√2
  std::string kind() const override { return "concat"; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& a, const Tensor& b) override;
  void backward(ocl::Context& ctx, const Tensor& d_output) override;
  // Like backward, but ADDS the gradient of b into `d_b_sum` (same shape as b) instead of d_b().
  void backward_accumulate_b(ocl::Context& ctx, const Tensor& d_output, Tensor& d_b_sum);
  const Tensor& d_a() const override { return d_a_; }
  const Tensor& d_b() const override { return d_b_; }
  size_t output_features() const { return fa_ + fb_; }
  size_t first_features() const { return fa_; }
  size_t second_features() const { return fb_; }
  float scale() const { return scale_; }

 private:
  size_t fa_, fb_;
  float scale_;
  size_t rows_ = 0, points_ = 0, slabs_ = 1;
  Tensor out_t_, d_a_, d_b_;
  ocl::Kernel fwd_, bwd_;
};

// y = a ⊙ b (same shape), with tangents ty = ta ⊙ b + a ⊙ tb.
class Hadamard : public BinaryModule {
 public:
  explicit Hadamard(ocl::Context& ctx);
  std::string kind() const override { return "hadamard"; }
  const Tensor& forward(ocl::Context& ctx, const Tensor& a, const Tensor& b) override;
  void backward(ocl::Context& ctx, const Tensor& d_output) override;
  const Tensor& d_a() const override { return d_a_; }
  const Tensor& d_b() const override { return d_b_; }

 private:
  const Tensor *a_ = nullptr, *b_ = nullptr;
  Tensor out_t_, d_a_, d_b_;
  ocl::Kernel fwd_, bwd_;
};

// Seeds forward-mode tangents: out slab 0 = x (P×d, one slab), slab k = the unit vector e_{dims[k-1]}.
// After a forward pass, output slab k holds ∂out/∂x_{dims[k-1]} for every point.
class UnitTangents {
 public:
  UnitTangents(ocl::Context& ctx, std::vector<int> dims);
  const Tensor& seed(ocl::Context& ctx, const Tensor& x);
  size_t count() const { return dims_.size(); }

 private:
  std::vector<int> dims_;
  ocl::Buffer<int> dims_buf_;
  Tensor out_t_;
  ocl::Kernel kernel_;
};

// A tensor's slab as its own tensor (a copy), e.g. the Jacobian column k of a tangent pass.
Tensor slab_copy(ocl::Context& ctx, const Tensor& t, size_t slab, const std::string& label);

}  // namespace ctrlavatar::nn
