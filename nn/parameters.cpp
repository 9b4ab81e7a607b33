#include "nn/parameters.hpp"

#include "host/base/errors.hpp"
#include "host/ocl/cl_error.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::nn {

size_t ParameterStore::declare(const std::string& name, size_t count, int group) {
  if (allocated())
    throw ArgumentError("parameter '" + name + "' declared after the parameter store was allocated");
  for (const auto& v : views_)
    if (v.name == name) throw ArgumentError("parameter '" + name + "' declared twice");
  if (count == 0) throw ArgumentError("parameter '" + name + "' has no elements");
  views_.push_back({name, size_, count, group});
  size_ += count;
  return size_ - count;
}

void ParameterStore::allocate(ocl::Context& ctx) {
  if (allocated()) throw ArgumentError("parameter store allocated twice");
  if (size_ == 0) throw ArgumentError("parameter store has no parameters");
  params_ = ocl::Buffer<float>(ctx, size_, "parameters");
  grads_ = ocl::Buffer<float>(ctx, size_, "gradients");
  params_.fill(ctx.queue(), 0.0f);
  grads_.fill(ctx.queue(), 0.0f);
}

const ParamView& ParameterStore::view(const std::string& name) const {
  for (const auto& v : views_)
    if (v.name == name) return v;
  std::string known;
  for (const auto& v : views_) known += " " + v.name;
  throw ArgumentError("no parameter '" + name + "'; the store has:" + known);
}

void ParameterStore::require_allocated(const char* what) const {
  if (!allocated()) throw ArgumentError(std::string(what) + ": the parameter store is not allocated yet");
}

ocl::Buffer<float>& ParameterStore::params() {
  require_allocated("params");
  return params_;
}
ocl::Buffer<float>& ParameterStore::grads() {
  require_allocated("grads");
  return grads_;
}
const ocl::Buffer<float>& ParameterStore::params() const {
  require_allocated("params");
  return params_;
}
const ocl::Buffer<float>& ParameterStore::grads() const {
  require_allocated("grads");
  return grads_;
}

void ParameterStore::zero_grad(ocl::Queue& q) {
  profile::record(grads().fill(q, 0.0f), "fill", 0.0, 4.0 * size_);
}

std::vector<float> ParameterStore::download_params(ocl::Queue& q) const { return params().download(q); }
std::vector<float> ParameterStore::download_grads(ocl::Queue& q) const { return grads().download(q); }
void ParameterStore::upload_params(ocl::Queue& q, const std::vector<float>& values) {
  params().upload(q, values);
}

std::vector<float> ParameterStore::values(ocl::Queue& q, const std::string& name) const {
  const auto& v = view(name);
  std::vector<float> out(v.count);
  params().download(q, out.data(), v.count, v.offset);
  return out;
}

void ParameterStore::set_values(ocl::Queue& q, const std::string& name, const std::vector<float>& values) {
  const auto& v = view(name);
  if (values.size() != v.count)
    throw ArgumentError("parameter '" + name + "' has " + std::to_string(v.count) + " elements, " +
                        std::to_string(values.size()) + " given");
  params().upload(q, values.data(), v.count, v.offset);
}

}  // namespace ctrlavatar::nn
