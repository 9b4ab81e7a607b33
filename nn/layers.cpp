#include "nn/layers.hpp"

#include <cmath>
#include <utility>

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

namespace {

void ensure(ocl::Buffer<float>& b, ocl::Context& ctx, size_t n, const std::string& label) {
  if (b.size() < n || b.empty()) b = ocl::Buffer<float>(ctx, n == 0 ? 1 : n, label);
}

void require_features(const Tensor& t, size_t want, const std::string& who) {
  if (t.features() != want)
    throw ArgumentError(who + ": " + t.describe() + " has " + std::to_string(t.features()) +
                        " features, expected " + std::to_string(want));
}

void require_same_shape(const Tensor& a, const Tensor& b, const std::string& who) {
  if (a.points() != b.points() || a.features() != b.features() || a.slabs() != b.slabs())
    throw ArgumentError(who + ": " + a.describe() + " and " + b.describe() + " differ in shape");
}

}  // namespace

// ---------------------------------------------------------------------------------------------
Linear::Linear(ocl::Context& ctx, ParameterStore& store, const std::string& name, size_t in, size_t out,
               bool bias, bool weight_norm, int group)
    : store_(store),
      name_(name),
      in_(in),
      out_(out),
      bias_(bias),
      weight_norm_(weight_norm),
      abt_(ctx),
      transpose_(ctx),
      gemm_(ctx),
      wn_forward_(program(ctx, "nn_linear.cl"), "nn_weightnorm_forward"),
      wn_backward_(program(ctx, "nn_linear.cl"), "nn_weightnorm_backward"),
      row_sums_(program(ctx, "nn_linear.cl"), "nn_row_sums") {
  if (in == 0 || out == 0) throw ArgumentError("linear '" + name + "' needs nonzero sizes");
  if (weight_norm) {
    w_off_ = store.declare(name + ".v", in * out, group);
    g_off_ = store.declare(name + ".g", out, group);
  } else {
    w_off_ = store.declare(name + ".weight", in * out, group);
  }
  if (bias) b_off_ = store.declare(name + ".bias", out, group);
}

// The weights the product reads: the parameters themselves, or with weight norm w = g·v/|v|
// materialised into w_eff_ (one launch; ≤ 0.1% of a step by the profile).
std::pair<const ocl::Buffer<float>*, size_t> Linear::effective_weights(ocl::Context& ctx) {
  auto& params = store_.params();
  if (!weight_norm_) return {&params, w_off_};
  ensure(w_eff_, ctx, in_ * out_, name_ + " effective weights");
  wn_forward_.set_args(params, u32(w_off_), u32(g_off_), w_eff_, u32(in_), u32(out_));
  profile::record(wn_forward_.launch1d(ctx.queue(), out_, kLocal), "weight norm forward", 3.0 * in_ * out_,
                  8.0 * in_ * out_);
  return {&w_eff_, 0};
}

const Tensor& Linear::forward(ocl::Context& ctx, const Tensor& x) {
  require_features(x, in_, "linear '" + name_ + "'");
  input_ = &x;
  auto& params = store_.params();
  const auto [W, w_off] = effective_weights(ctx);
  out_t_.reshape(ctx, x.points(), out_, x.slabs(), name_ + " output");
  if (linear_path() == LinearPath::Tiled) {
    // y = x·Wᵀ with Wᵀ (in × out) contiguous along the outputs: float16 across outputs.
    ensure(w_t_, ctx, in_ * out_, name_ + " Wᵀ");
    transpose_.run(ctx, *W, w_off, w_t_, out_, in_);
    gemm_.run(ctx, x.buffer(), 0, in_, 1, w_t_, 0, out_t_.buffer(), 0, x.rows(), out_, in_,
              bias_ ? &params : nullptr, b_off_, x.points(), false, nullptr, 0.0f, {0, 0}, "gemm forward");
    return out_t_;
  }
  if (linear_path() == LinearPath::Clblast) {
    Gemm::clblast(ctx, false, true, x.rows(), out_, in_, x.buffer(), 0, in_, *W, w_off, in_, out_t_.buffer(),
                  0, false);
    if (bias_) gemm_.add_bias(ctx, out_t_.buffer(), 0, x.points(), out_, params, b_off_);
    return out_t_;
  }
  abt_.run(ctx, x.buffer(), 0, *W, w_off, out_t_.buffer(), 0, x.rows(), out_, in_, bias_ ? &params : nullptr,
           b_off_, x.points(), false);
  return out_t_;
}

const Tensor* Linear::forward_softplus(ocl::Context& ctx, const Tensor& x, Activation& act) {
  if (linear_path() != LinearPath::Tiled || x.slabs() != 1 || act.activation() != ActivationKind::Softplus ||
      act.input_features() != out_ || x.features() != in_)
    return nullptr;
  input_ = &x;
  auto& params = store_.params();
  const auto [W, w_off] = effective_weights(ctx);
  out_t_.reshape(ctx, x.points(), out_, 1, name_ + " output");
  Tensor& y = act.adopt_input(ctx, out_t_);
  ensure(w_t_, ctx, in_ * out_, name_ + " Wᵀ");
  transpose_.run(ctx, *W, w_off, w_t_, out_, in_);
  gemm_.run(ctx, x.buffer(), 0, in_, 1, w_t_, 0, out_t_.buffer(), 0, x.rows(), out_, in_,
            bias_ ? &params : nullptr, b_off_, x.points(), false, &y.buffer(), act.beta(), {0, 0},
            "gemm forward + softplus");
  return &y;
}

const Tensor& Linear::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!input_) throw ArgumentError("linear '" + name_ + "': backward before forward");
  const Tensor& x = *input_;
  require_features(dy, out_, "linear '" + name_ + "' backward");
  if (dy.points() != x.points() || dy.slabs() != x.slabs())
    throw ArgumentError("linear '" + name_ + "' backward: " + dy.describe() + " does not match the input " +
                        x.describe());
  auto& params = store_.params();
  auto& grads = store_.grads();
  const ocl::Buffer<float>& W = weight_norm_ ? w_eff_ : params;
  const size_t w_off = weight_norm_ ? 0 : w_off_;
  const size_t rows = x.rows();
  const size_t k = mutation() == Mutation::LinearWeightGradDropsLastPoint ? rows - 1 : rows;

  // Without the input gradient (set_input_gradient(false)) the result is an empty tensor.
  d_in_.reshape(ctx, input_gradient_ ? x.points() : 0, in_, x.slabs(), name_ + " input gradient");
  if (linear_path() == LinearPath::Clblast) {
    if (input_gradient_)
      Gemm::clblast(ctx, false, false, rows, in_, out_, dy.buffer(), 0, out_, W, w_off, in_, d_in_.buffer(),
                    0, false);
    if (weight_norm_) {
      ensure(d_w_, ctx, in_ * out_, name_ + " dW");
      Gemm::clblast(ctx, true, false, out_, in_, k, dy.buffer(), 0, out_, x.buffer(), 0, in_, d_w_, 0, false);
      wn_backward_.set_args(params, u32(w_off_), u32(g_off_), d_w_, grads, u32(in_), u32(out_));
      profile::record(wn_backward_.launch1d(ctx.queue(), out_, kLocal), "weight norm backward",
                      6.0 * in_ * out_, 16.0 * in_ * out_);
    } else {
      Gemm::clblast(ctx, true, false, out_, in_, k, dy.buffer(), 0, out_, x.buffer(), 0, in_, grads, w_off_,
                    true);
    }
    if (bias_) gemm_.column_sums(ctx, dy.buffer(), std::min(x.points(), k), out_, grads, b_off_, true);
    return d_in_;
  }
  if (linear_path() == LinearPath::Tiled) {
    // dx = dy·W (W is out × in, contiguous along the inputs), then dW and the bias gradient.
    if (input_gradient_)
      gemm_.run(ctx, dy.buffer(), 0, out_, 1, W, w_off, d_in_.buffer(), 0, rows, in_, out_, nullptr, 0, 0,
                false, nullptr, 0.0f, {0, 0}, "gemm input gradient");
    weight_gradient_tiled(ctx, dy, k);
    return d_in_;
  }

  // Input gradient: dx = dy·W = dy·(Wᵀ)ᵀ.
  if (input_gradient_) {
    ensure(w_t_, ctx, in_ * out_, name_ + " Wᵀ");
    transpose_.run(ctx, W, w_off, w_t_, out_, in_);
    abt_.run(ctx, dy.buffer(), 0, w_t_, 0, d_in_.buffer(), 0, rows, in_, out_, nullptr, 0, 0, false);
  }

  // Weight gradient dW = dyᵀ·x over every row (tangent rows included: they carry the
  // second-order terms of a loss on the Jacobian), bias gradient over the primal rows.
  ensure(dy_t_, ctx, out_ * rows, name_ + " dyᵀ");
  ensure(x_t_, ctx, in_ * rows, name_ + " xᵀ");
  transpose_.run(ctx, dy.buffer(), 0, dy_t_, k, out_);
  transpose_.run(ctx, x.buffer(), 0, x_t_, k, in_);
  if (weight_norm_) {
    ensure(d_w_, ctx, in_ * out_, name_ + " dW");
    abt_.run(ctx, dy_t_, 0, x_t_, 0, d_w_, 0, out_, in_, k, nullptr, 0, 0, false);
    wn_backward_.set_args(params, u32(w_off_), u32(g_off_), d_w_, grads, u32(in_), u32(out_));
    profile::record(wn_backward_.launch1d(ctx.queue(), out_, kLocal), "weight norm backward",
                    6.0 * in_ * out_, 16.0 * in_ * out_);
  } else {
    abt_.run(ctx, dy_t_, 0, x_t_, 0, grads, w_off_, out_, in_, k, nullptr, 0, 0, true);
  }
  if (bias_) {
    row_sums_.set_args(dy_t_, u32(k), u32(std::min(x.points(), k)), grads, u32(b_off_), u32(out_));
    row_sums_.launch1d(ctx.queue(), out_, kLocal);
  }
  return d_in_;
}

void Linear::weight_gradient_tiled(ocl::Context& ctx, const Tensor& dy, size_t k) {
  // dW = dyᵀ·x split over the rows and reduced in a fixed order; the bias gradient (column sums
  // of the primal rows of dy) in the same pass.
  const Tensor& x = *input_;
  auto& params = store_.params();
  auto& grads = store_.grads();
  ocl::Buffer<float>* bias_out = bias_ ? &grads : nullptr;
  const size_t bias_rows = std::min(x.points(), k);
  if (weight_norm_) {
    ensure(d_w_, ctx, in_ * out_, name_ + " dW");
    gemm_.run_splitk(ctx, dy.buffer(), 1, out_, x.buffer(), d_w_, 0, out_, in_, k, false, {0, 0}, bias_out,
                     b_off_, bias_rows);
    wn_backward_.set_args(params, u32(w_off_), u32(g_off_), d_w_, grads, u32(in_), u32(out_));
    profile::record(wn_backward_.launch1d(ctx.queue(), out_, kLocal), "weight norm backward",
                    6.0 * in_ * out_, 16.0 * in_ * out_);
  } else {
    gemm_.run_splitk(ctx, dy.buffer(), 1, out_, x.buffer(), grads, w_off_, out_, in_, k, true, {0, 0},
                     bias_out, b_off_, bias_rows);
  }
}

Tensor* Linear::backward_softplus(ocl::Context& ctx, const Tensor& dy, Activation& act, const Concat* skip,
                                  Tensor* d_encoded, bool accumulate_encoded) {
  if (!input_) throw ArgumentError("linear '" + name_ + "': backward before forward");
  const Tensor& x = *input_;
  const Tensor* z = act.input();
  if (linear_path() != LinearPath::Tiled || x.slabs() != 1 || act.activation() != ActivationKind::Softplus ||
      !z || z->slabs() != 1 || dy.slabs() != 1 || dy.points() != x.points() || dy.features() != out_)
    return nullptr;
  const size_t ga = skip ? skip->first_features() : in_;
  if (z->features() != ga || z->points() != x.points() ||
      (skip && (!d_encoded || ga + skip->second_features() != in_ ||
                d_encoded->rows() * d_encoded->features() != x.points() * (in_ - ga))))
    return nullptr;
  const ocl::Buffer<float>& W = weight_norm_ ? w_eff_ : store_.params();
  const size_t w_off = weight_norm_ ? 0 : w_off_;
  const size_t rows = x.rows();
  const size_t k = mutation() == Mutation::LinearWeightGradDropsLastPoint ? rows - 1 : rows;
  Tensor& dz = act.adopt_gradient(ctx, *z);
  gemm_.run_gated(ctx, dy.buffer(), out_, 1, W, w_off, dz.buffer(), rows, in_, out_, z->buffer(), ga,
                  act.beta(), skip ? skip->scale() : 1.0f, skip ? &d_encoded->buffer() : nullptr,
                  accumulate_encoded);
  weight_gradient_tiled(ctx, dy, k);
  return &dz;
}

// ---------------------------------------------------------------------------------------------
ActivationKind activation_from_name(const std::string& name) {
  if (name == "identity" || name == "none" || name == "linear") return ActivationKind::Identity;
  if (name == "relu") return ActivationKind::ReLU;
  if (name == "softplus") return ActivationKind::Softplus;
  if (name == "sigmoid") return ActivationKind::Sigmoid;
  if (name == "tanh") return ActivationKind::Tanh;
  throw ArgumentError("unknown activation '" + name + "' (identity, relu, softplus, sigmoid, tanh)");
}

std::string activation_name(ActivationKind k) {
  switch (k) {
    case ActivationKind::Identity:
      return "identity";
    case ActivationKind::ReLU:
      return "relu";
    case ActivationKind::Softplus:
      return "softplus";
    case ActivationKind::Sigmoid:
      return "sigmoid";
    case ActivationKind::Tanh:
      return "tanh";
  }
  return "identity";
}

Activation::Activation(ocl::Context& ctx, ActivationKind kind, size_t features, float beta)
    : kind_(kind),
      features_(features),
      beta_(beta),
      fwd_(program(ctx, "nn_activation.cl"), "nn_activation_forward"),
      bwd_(program(ctx, "nn_activation.cl"), "nn_activation_backward") {
  if (kind == ActivationKind::Softplus && !(beta > 0.0f)) throw ArgumentError("softplus needs β > 0");
}

const Tensor& Activation::forward(ocl::Context& ctx, const Tensor& z) {
  require_features(z, features_, kind());
  input_ = &z;
  out_t_.reshape(ctx, z.points(), z.features(), z.slabs(), kind() + " output");
  const size_t n = z.slab_size();
  fwd_.set_args(z.buffer(), out_t_.buffer(), u32(n), u32(z.slabs()), cl_int(kind_), beta_);
  profile::record(fwd_.launch1d(ctx.queue(), (n + 7) / 8, kLocal), "activation forward", double(z.size()),
                  8.0 * z.size());  // 8 elements per work-item
  return out_t_;
}

Tensor& Activation::adopt_gradient(ocl::Context& ctx, const Tensor& z) {
  require_same_shape(*input_, z, kind() + " fused backward");
  d_in_.reshape(ctx, z.points(), z.features(), z.slabs(), kind() + " input gradient");
  return d_in_;
}

Tensor& Activation::adopt_input(ocl::Context& ctx, const Tensor& z) {
  require_features(z, features_, kind());
  input_ = &z;
  out_t_.reshape(ctx, z.points(), z.features(), z.slabs(), kind() + " output");
  return out_t_;
}

const Tensor& Activation::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!input_) throw ArgumentError(kind() + ": backward before forward");
  require_same_shape(*input_, dy, kind() + " backward");
  d_in_.reshape(ctx, dy.points(), dy.features(), dy.slabs(), kind() + " input gradient");
  const size_t n = dy.slab_size();
  bwd_.set_args(input_->buffer(), dy.buffer(), d_in_.buffer(), u32(n), u32(dy.slabs()), cl_int(kind_), beta_);
  profile::record(bwd_.launch1d(ctx.queue(), (n + 7) / 8, kLocal), "activation backward", double(dy.size()),
                  12.0 * dy.size());
  return d_in_;
}

// ---------------------------------------------------------------------------------------------
FrequencyEncoding::FrequencyEncoding(ocl::Context& ctx, size_t inputs, size_t frequencies)
    : d_(inputs),
      L_(frequencies),
      fwd_(program(ctx, "nn_encoding.cl"), "nn_frequency_forward"),
      bwd_(program(ctx, "nn_encoding.cl"), "nn_frequency_backward") {
  if (inputs == 0) throw ArgumentError("frequency encoding of no inputs");
  if (frequencies > 24) throw ArgumentError("frequency encoding: at most 24 frequencies");
}

const Tensor& FrequencyEncoding::forward(ocl::Context& ctx, const Tensor& x) {
  require_features(x, d_, "frequency encoding");
  input_ = &x;
  out_t_.reshape(ctx, x.points(), output_features(), x.slabs(), "encoding output");
  fwd_.set_args(x.buffer(), out_t_.buffer(), u32(x.points()), u32(d_), u32(L_), u32(x.slabs()));
  profile::record(fwd_.launch1d(ctx.queue(), (x.points() + 15) / 16 * d_, kLocal), "encoding forward",
                  double(out_t_.size()), 4.0 * (x.size() + out_t_.size()));
  return out_t_;
}

const Tensor& FrequencyEncoding::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!input_) throw ArgumentError("frequency encoding: backward before forward");
  require_features(dy, output_features(), "frequency encoding backward");
  d_in_.reshape(ctx, input_->points(), d_, input_->slabs(), "encoding input gradient");
  bwd_.set_args(input_->buffer(), dy.buffer(), d_in_.buffer(), u32(input_->points()), u32(d_), u32(L_),
                u32(input_->slabs()));
  profile::record(bwd_.launch1d(ctx.queue(), (input_->points() + 15) / 16 * d_, kLocal), "encoding backward",
                  double(dy.size()), 4.0 * (dy.size() + 2 * d_in_.size()));
  return d_in_;
}

// ---------------------------------------------------------------------------------------------
Concat::Concat(ocl::Context& ctx, size_t fa, size_t fb, float scale)
    : fa_(fa),
      fb_(fb),
      scale_(scale),
      fwd_(program(ctx, "nn_combine.cl"), "nn_concat_forward"),
      bwd_(program(ctx, "nn_combine.cl"), "nn_concat_backward") {}

float Concat::skip_scale() { return static_cast<float>(1.0 / std::sqrt(2.0)); }

const Tensor& Concat::forward(ocl::Context& ctx, const Tensor& a, const Tensor& b) {
  require_features(a, fa_, "concat (first)");
  require_features(b, fb_, "concat (second)");
  if (a.points() != b.points() || a.slabs() != b.slabs())
    throw ArgumentError("concat: " + a.describe() + " and " + b.describe() + " differ in points or slabs");
  rows_ = a.rows();
  points_ = a.points();
  slabs_ = a.slabs();
  out_t_.reshape(ctx, a.points(), fa_ + fb_, a.slabs(), "concat output");
  fwd_.set_args(a.buffer(), b.buffer(), out_t_.buffer(), u32(rows_), u32(fa_), u32(fb_), scale_);
  profile::record(fwd_.launch1d(ctx.queue(), rows_, kLocal), "skip concat forward",
                  double(rows_ * (fa_ + fb_)), 8.0 * rows_ * (fa_ + fb_));
  return out_t_;
}

void Concat::backward(ocl::Context& ctx, const Tensor& dy) {
  d_b_.reshape(ctx, points_, fb_, slabs_, "concat gradient (second)");
  backward_accumulate_b(ctx, dy, d_b_);  // into its own d_b_: written, not added
}

void Concat::backward_accumulate_b(ocl::Context& ctx, const Tensor& dy, Tensor& d_b_sum) {
  require_features(dy, fa_ + fb_, "concat backward");
  if (dy.rows() != rows_)
    throw ArgumentError("concat backward: " + dy.describe() + " does not match the forward");
  d_a_.reshape(ctx, points_, fa_, slabs_, "concat gradient (first)");
  const bool accumulate = &d_b_sum != &d_b_;
  if (accumulate && d_b_sum.rows() * d_b_sum.features() != rows_ * fb_)
    throw ArgumentError("concat backward: " + d_b_sum.describe() + " does not match the second input");
  bwd_.set_args(dy.buffer(), d_a_.buffer(), d_b_sum.buffer(), u32(rows_), u32(fa_), u32(fb_), scale_,
                cl_int(accumulate ? 1 : 0));
  profile::record(bwd_.launch1d(ctx.queue(), rows_ * (fa_ + fb_), kLocal), "skip concat backward",
                  double(rows_ * (fa_ + fb_)), 4.0 * rows_ * (2 * fa_ + 3 * fb_));
}

// ---------------------------------------------------------------------------------------------
Hadamard::Hadamard(ocl::Context& ctx)
    : fwd_(program(ctx, "nn_combine.cl"), "nn_hadamard_forward"),
      bwd_(program(ctx, "nn_combine.cl"), "nn_hadamard_backward") {}

const Tensor& Hadamard::forward(ocl::Context& ctx, const Tensor& a, const Tensor& b) {
  require_same_shape(a, b, "hadamard");
  a_ = &a;
  b_ = &b;
  out_t_.reshape(ctx, a.points(), a.features(), a.slabs(), "hadamard output");
  fwd_.set_args(a.buffer(), b.buffer(), out_t_.buffer(), u32(a.slab_size()), u32(a.slabs()));
  fwd_.launch1d(ctx.queue(), a.slab_size(), kLocal);
  return out_t_;
}

void Hadamard::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!a_) throw ArgumentError("hadamard: backward before forward");
  require_same_shape(*a_, dy, "hadamard backward");
  d_a_.reshape(ctx, dy.points(), dy.features(), dy.slabs(), "hadamard gradient (first)");
  d_b_.reshape(ctx, dy.points(), dy.features(), dy.slabs(), "hadamard gradient (second)");
  bwd_.set_args(a_->buffer(), b_->buffer(), dy.buffer(), d_a_.buffer(), d_b_.buffer(), u32(dy.slab_size()),
                u32(dy.slabs()));
  bwd_.launch1d(ctx.queue(), dy.slab_size(), kLocal);
}

// ---------------------------------------------------------------------------------------------
UnitTangents::UnitTangents(ocl::Context& ctx, std::vector<int> dims)
    : dims_(std::move(dims)), kernel_(program(ctx, "nn_combine.cl"), "nn_unit_tangents") {
  if (dims_.empty()) throw ArgumentError("unit tangents: no input directions");
  dims_buf_ = ocl::Buffer<int>(ctx, dims_, "tangent directions");
}

const Tensor& UnitTangents::seed(ocl::Context& ctx, const Tensor& x) {
  if (x.slabs() != 1) throw ArgumentError("unit tangents: " + x.describe() + " already has tangents");
  for (int j : dims_)
    if (j < 0 || size_t(j) >= x.features())
      throw ArgumentError("unit tangents: direction " + std::to_string(j) + " out of range for " +
                          x.describe());
  out_t_.reshape(ctx, x.points(), x.features(), 1 + dims_.size(), "seeded input");
  kernel_.set_args(x.buffer(), out_t_.buffer(), dims_buf_, u32(x.points()), u32(x.features()),
                   u32(dims_.size()));
  kernel_.launch1d(ctx.queue(), x.points() * x.features(), kLocal);
  return out_t_;
}

Tensor slab_copy(ocl::Context& ctx, const Tensor& t, size_t slab, const std::string& label) {
  if (slab >= t.slabs()) throw ArgumentError("slab " + std::to_string(slab) + " of " + t.describe());
  Tensor out(ctx, t.points(), t.features(), 1, label);
  out.buffer().copy_from(ctx.queue(), t.buffer(), t.slab_size(), slab * t.slab_size(), 0);
  return out;
}

}  // namespace ctrlavatar::nn
