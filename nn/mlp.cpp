#include "nn/mlp.hpp"

#include <cmath>
#include <fstream>
#include <iterator>
#include <random>

#include "host/base/errors.hpp"
#include "host/base/json_depth.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

namespace {

using nlohmann::json;

void reject_unknown(const json& j, const std::set<std::string>& known, const std::string& where) {
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key())) throw ArgumentError("MLP config: unknown key '" + it.key() + "' in " + where);
}

size_t positive(const json& j, const char* key) {
  if (!j.contains(key)) throw ArgumentError(std::string("MLP config: missing '") + key + "'");
  const auto& v = j.at(key);
  if (!v.is_number_integer() || v.get<long long>() <= 0)
    throw ArgumentError(std::string("MLP config: '") + key + "' must be a positive integer");
  return v.get<size_t>();
}

// Deterministic normals from a 64-bit Mersenne twister (Box–Muller), the same on every platform.
struct Rng {
  explicit Rng(std::uint64_t seed) : g(seed) {}
  double uniform() { return (double(g() >> 11) + 0.5) * (1.0 / 9007199254740992.0); }  // (0, 1)
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  double normal(double mean, double stddev) {
    const double u1 = uniform(), u2 = uniform();
    return mean + stddev * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  std::mt19937_64 g;
};

}  // namespace

MlpConfig MlpConfig::from_json(const json& j) {
  if (!j.is_object()) throw ArgumentError("MLP config: not a JSON object");
  reject_unknown(j,
                 {"input", "output", "hidden", "layers", "skip", "activation", "output_activation",
                  "weight_norm", "init", "bias", "encoding", "name", "comment"},
                 "the network");
  MlpConfig c;
  c.input = positive(j, "input");
  c.output = positive(j, "output");
  c.hidden = positive(j, "hidden");
  c.layers = positive(j, "layers");
  if (j.contains("skip")) {
    for (const auto& s : j.at("skip")) {
      if (!s.is_number_integer()) throw ArgumentError("MLP config: 'skip' holds layer indices");
      const long long l = s.get<long long>();
      if (l < 1 || size_t(l) > c.layers)
        throw ArgumentError("MLP config: skip layer " + std::to_string(l) + " out of range 1.." +
                            std::to_string(c.layers));
      c.skip.push_back(size_t(l));
    }
  }
  if (j.contains("activation")) {
    const auto& a = j.at("activation");
    if (a.is_string()) {
      c.activation = activation_from_name(a.get<std::string>());
    } else {
      reject_unknown(a, {"type", "beta"}, "'activation'");
      c.activation = activation_from_name(a.at("type").get<std::string>());
      if (a.contains("beta")) c.beta = a.at("beta").get<float>();
    }
  }
  if (j.contains("output_activation")) c.output_activation = activation_from_name(j.at("output_activation"));
  if (j.contains("weight_norm")) c.weight_norm = j.at("weight_norm").get<bool>();
  if (j.contains("init")) c.init = j.at("init").get<std::string>();
  if (c.init != "default" && c.init != "geometric")
    throw ArgumentError("MLP config: init '" + c.init + "' (default, geometric)");
  if (j.contains("bias")) c.bias = j.at("bias").get<float>();
  if (j.contains("encoding")) {
    const auto& e = j.at("encoding");
    reject_unknown(e, {"type", "frequencies"}, "'encoding'");
    const std::string type = e.at("type").get<std::string>();
    if (type == "frequency") {
      c.frequencies = positive(e, "frequencies");
    } else if (type != "identity" && type != "none") {
      throw ArgumentError("MLP config: encoding '" + type + "' (frequency, identity)");
    }
  }
  for (size_t l : c.skip)
    if (c.hidden <= c.encoded_input())
      throw ArgumentError("MLP config: skip at layer " + std::to_string(l) +
                          " needs hidden > the encoded input (" + std::to_string(c.encoded_input()) + ")");
  return c;
}

MlpConfig MlpConfig::load(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) throw ArgumentError("cannot open MLP config " + file.string());
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (const JsonNesting n = scan_json_nesting(text); n.too_deep())
    throw ArgumentError("MLP config " + file.string() + ": line " + std::to_string(n.line) +
                        ": JSON nests deeper than " + std::to_string(kMaxJsonDepth) + " levels");
  try {
    return from_json(json::parse(text));
  } catch (const json::exception& e) {
    throw ArgumentError("MLP config " + file.string() + ": " + e.what());
  } catch (const ArgumentError& e) {
    throw ArgumentError(file.string() + ": " + e.what());
  }
}

json MlpConfig::to_json() const {
  json j;
  j["input"] = input;
  j["output"] = output;
  j["hidden"] = hidden;
  j["layers"] = layers;
  j["skip"] = skip;
  j["activation"] = {{"type", activation_name(activation)}, {"beta", beta}};
  j["output_activation"] = activation_name(output_activation);
  j["weight_norm"] = weight_norm;
  j["init"] = init;
  j["bias"] = bias;
  if (frequencies > 0) j["encoding"] = {{"type", "frequency"}, {"frequencies", frequencies}};
  return j;
}

bool MlpConfig::is_skip(size_t layer) const {
  for (size_t s : skip)
    if (s == layer) return true;
  return false;
}

std::vector<std::pair<size_t, size_t>> MlpConfig::layer_shapes() const {
  std::vector<size_t> dims;
  dims.push_back(encoded_input());
  for (size_t i = 0; i < layers; ++i) dims.push_back(hidden);
  dims.push_back(output);
  std::vector<std::pair<size_t, size_t>> shapes;
  for (size_t l = 0; l + 1 < dims.size(); ++l) {
    const size_t out = is_skip(l + 1) ? dims[l + 1] - dims[0] : dims[l + 1];
    shapes.emplace_back(dims[l], out);
  }
  return shapes;
}

Mlp::Mlp(ocl::Context& ctx, ParameterStore& store, MlpConfig config, const std::string& prefix, int group)
    : store_(store), config_(std::move(config)), add_(ctx) {
  offset_ = store.size();
  if (config_.frequencies > 0)
    encoding_ = std::make_unique<FrequencyEncoding>(ctx, config_.input, config_.frequencies);
  const auto shapes = config_.layer_shapes();
  for (size_t l = 0; l < shapes.size(); ++l) {
    const auto [in, out] = shapes[l];
    if (config_.is_skip(l)) {
      skips_.push_back(std::make_unique<Concat>(ctx, in - config_.encoded_input(), config_.encoded_input(),
                                                Concat::skip_scale()));
    } else {
      skips_.push_back(nullptr);
    }
    linears_.push_back(std::make_unique<Linear>(ctx, store, prefix + "l" + std::to_string(l), in, out, true,
                                                config_.weight_norm, group));
    if (l + 1 < shapes.size())
      activations_.push_back(std::make_unique<Activation>(ctx, config_.activation, out, config_.beta));
  }
  if (config_.output_activation != ActivationKind::Identity)
    output_activation_ =
        std::make_unique<Activation>(ctx, config_.output_activation, config_.output, config_.beta);
  count_ = store.size() - offset_;
}

std::vector<float> Mlp::initial_parameters(std::uint64_t seed) const {
  Rng rng(seed);
  std::vector<float> out;
  out.reserve(count_);
  const auto shapes = config_.layer_shapes();
  const bool geometric = config_.init == "geometric";
  const size_t d0 = config_.encoded_input();
  for (size_t l = 0; l < shapes.size(); ++l) {
    const auto [in, o] = shapes[l];
    std::vector<double> W(in * o), b(o, 0.0);
    if (!geometric) {
      const double bound = 1.0 / std::sqrt(double(in));
      for (auto& w : W) w = rng.uniform(-bound, bound);
      for (auto& v : b) v = rng.uniform(-bound, bound);
    } else if (l + 1 == shapes.size()) {
      for (auto& w : W) w = rng.normal(-std::sqrt(M_PI) / std::sqrt(double(in)), 1e-4);
      for (auto& v : b) v = config_.bias;
    } else {
      const double sd = std::sqrt(2.0) / std::sqrt(double(o));
      for (auto& w : W) w = rng.normal(0.0, sd);
      if (config_.frequencies > 0 && l == 0) {
        for (size_t r = 0; r < o; ++r)
          for (size_t c = 3; c < in; ++c) W[r * in + c] = 0.0;  // only the raw xyz columns
      } else if (config_.frequencies > 0 && config_.is_skip(l)) {
        for (size_t r = 0; r < o; ++r)
          for (size_t c = in - (d0 - 3); c < in; ++c) W[r * in + c] = 0.0;  // the re-fed encoding minus xyz
      }
    }
    for (double w : W) out.push_back(float(w));
    if (config_.weight_norm) {
      for (size_t r = 0; r < o; ++r) {
        double ss = 0;
        for (size_t c = 0; c < in; ++c) ss += double(float(W[r * in + c])) * double(float(W[r * in + c]));
        out.push_back(float(std::sqrt(ss)));
      }
    }
    for (double v : b) out.push_back(float(v));
  }
  if (out.size() != count_)
    throw ArgumentError("MLP init: produced " + std::to_string(out.size()) + " of " + std::to_string(count_) +
                        " parameters");
  return out;
}

void Mlp::initialize(ocl::Context& ctx, std::uint64_t seed) {
  const auto values = initial_parameters(seed);
  store_.params().upload(ctx.queue(), values.data(), values.size(), offset_);
}

const Tensor& Mlp::forward(ocl::Context& ctx, const Tensor& x) {
  if (x.features() != config_.input)
    throw ArgumentError("MLP: " + x.describe() + " has " + std::to_string(x.features()) +
                        " features, expected " + std::to_string(config_.input));
  encoded_ = encoding_ ? &encoding_->forward(ctx, x) : &x;
  const Tensor* h = encoded_;
  for (size_t l = 0; l < linears_.size(); ++l) {
    if (skips_[l]) h = &skips_[l]->forward(ctx, *h, *encoded_);
    // Linear + Softplus in one kernel where the tiled path allows (nn/gemm.hpp); else apart.
    if (l < activations_.size()) {
      if (const Tensor* y = linears_[l]->forward_softplus(ctx, *h, *activations_[l])) {
        h = y;
        continue;
      }
    }
    h = &linears_[l]->forward(ctx, *h);
    if (l < activations_.size()) h = &activations_[l]->forward(ctx, *h);
  }
  if (output_activation_) h = &output_activation_->forward(ctx, *h);
  return *h;
}

const Tensor& Mlp::backward(ocl::Context& ctx, const Tensor& dy) {
  if (!encoded_) throw ArgumentError("MLP: backward before forward");
  const Tensor* d = &dy;
  if (output_activation_) d = &output_activation_->backward(ctx, *d);
  bool any_skip = false;
  for (size_t l = linears_.size(); l-- > 0;) {
    // Linear backward + skip split + Softplus backward in one kernel where the tiled path allows
    // (one slab); the encoded input's gradient is then added into d_skip_ by that kernel.
    if (l > 0 && (!skips_[l] || encoded_->slabs() == 1)) {
      if (skips_[l] && !any_skip) {
        d_skip_.reshape(ctx, encoded_->points(), encoded_->features(), encoded_->slabs(),
                        "skip input gradient");
        any_skip = true;
        if (Tensor* dz = linears_[l]->backward_softplus(ctx, *d, *activations_[l - 1], skips_[l].get(),
                                                        &d_skip_, false)) {
          d = dz;
          continue;
        }
        profile::record(d_skip_.buffer().fill(ctx.queue(), 0.0f), "fill", 0.0, 4.0 * d_skip_.size());
      } else if (Tensor* dz = linears_[l]->backward_softplus(ctx, *d, *activations_[l - 1], skips_[l].get(),
                                                             skips_[l] ? &d_skip_ : nullptr, true)) {
        d = dz;
        continue;
      }
    }
    d = &linears_[l]->backward(ctx, *d);
    if (skips_[l]) {
      if (!any_skip) {
        d_skip_.reshape(ctx, encoded_->points(), encoded_->features(), encoded_->slabs(),
                        "skip input gradient");
        profile::record(d_skip_.buffer().fill(ctx.queue(), 0.0f), "fill", 0.0, 4.0 * d_skip_.size());
        any_skip = true;
      }
      skips_[l]->backward_accumulate_b(ctx, *d, d_skip_);
      d = &skips_[l]->d_a();
    }
    if (l > 0) d = &activations_[l - 1]->backward(ctx, *d);
  }
  if (!input_gradient_) return *d;  // the first layer's empty input gradient
  if (any_skip) {
    add_.run(ctx, d_skip_.buffer(), d->buffer(), d_skip_.size());
    d = &d_skip_;
  }
  if (encoding_) d = &encoding_->backward(ctx, *d);
  return *d;
}

void Mlp::set_input_gradient(bool on) {
  input_gradient_ = on;
  linears_.front()->set_input_gradient(on);
}

}  // namespace ctrlavatar::nn
