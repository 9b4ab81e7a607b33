#pragma once
// Multi-layer perceptrons from JSON configs (nn/configs/*.json), in the spirit of tiny-cuda-nn:
//
//   {"input": 3, "output": 1, "hidden": 512, "layers": 8, "skip": [4],
//    "activation": {"type": "softplus", "beta": 100}, "output_activation": "identity",
//    "weight_norm": true, "init": "geometric", "bias": 1,
//    "encoding": {"type": "frequency", "frequencies": 4}}
//
// "input" is the raw input width; with a frequency encoding the first layer sees
// input·(1 + 2·frequencies) features (27 for xyz and 4 frequencies). "layers" hidden layers of
// width "hidden", then a linear output layer: layers + 1 Linear layers in all. A layer l in
// "skip" takes cat(h, encoded input)/√2, and layer l − 1 outputs hidden − encoded width (IDR).
// "init": "default" (PyTorch: Kaiming-uniform, U(±1/√fan_in) bias) or "geometric"
// (REFERENCE.md, occupancy sign: last layer N(−√π/√fan_in, 1e−4), bias +"bias").
// Weight normalisation, when on, applies to every layer. Unknown keys are errors.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "nn/layers.hpp"
#include "nn/module.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::nn {

struct MlpConfig {
  size_t input = 0, output = 0, hidden = 0, layers = 0;
  std::vector<size_t> skip;
  ActivationKind activation = ActivationKind::Softplus;
  float beta = 100.0f;
  ActivationKind output_activation = ActivationKind::Identity;
  bool weight_norm = false;
  std::string init = "default";  // "default" or "geometric"
  float bias = 1.0f;             // geometric init: the output bias
  size_t frequencies = 0;        // frequency encoding (0: none)

  static MlpConfig from_json(const nlohmann::json& j);
  static MlpConfig load(const std::filesystem::path& file);
  nlohmann::json to_json() const;

  size_t encoded_input() const { return input * (1 + 2 * frequencies); }
  // (in, out) of each Linear layer, first to last.
  std::vector<std::pair<size_t, size_t>> layer_shapes() const;
  bool is_skip(size_t layer) const;
};

class Mlp : public Module {
 public:
  // Declares the parameters in `store` as <prefix>l<i>.{v,g,weight,bias}; allocate the store
  // afterwards, then initialize().
  Mlp(ocl::Context& ctx, ParameterStore& store, MlpConfig config, const std::string& prefix = "",
      int group = 0);
  std::string kind() const override { return "mlp"; }
  size_t input_features() const override { return config_.input; }
  size_t output_features() const override { return config_.output; }
  const MlpConfig& config() const { return config_; }
  size_t parameter_count() const { return count_; }
  size_t parameter_offset() const { return offset_; }
  const std::vector<std::unique_ptr<Linear>>& linears() const { return linears_; }
  ParameterStore& store() const { return store_; }

  // Writes the initial parameters (deterministic from the seed) into the store.
  void initialize(ocl::Context& ctx, std::uint64_t seed);
  // Host-side initial parameters of this MLP, in store order (what initialize uploads).
  std::vector<float> initial_parameters(std::uint64_t seed) const;

  const Tensor& forward(ocl::Context& ctx, const Tensor& input) override;
  const Tensor& backward(ocl::Context& ctx, const Tensor& d_output) override;

  // Whether backward() computes the input gradient (default on). Off: parameter gradients only
  // (the first layer's dL/dx, the skip and encoding backward are not run; for f_cond that is a
  // tenth of a training step) and backward() returns an empty tensor — as PyTorch does for an
  // input that does not require grad.
  void set_input_gradient(bool on);
  bool input_gradient() const { return input_gradient_; }

 private:
  bool input_gradient_ = true;
  ParameterStore& store_;
  MlpConfig config_;
  size_t offset_ = 0, count_ = 0;
  std::unique_ptr<FrequencyEncoding> encoding_;
  std::vector<std::unique_ptr<Linear>> linears_;
  std::vector<std::unique_ptr<Activation>> activations_;  // after each hidden layer
  std::unique_ptr<Activation> output_activation_;
  std::vector<std::unique_ptr<Concat>> skips_;  // per layer, null where none
  const Tensor* encoded_ = nullptr;
  Tensor d_skip_;
  AddInPlace add_;
};

}  // namespace ctrlavatar::nn
