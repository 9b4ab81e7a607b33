#pragma once
// The parameters of a model in ONE flat device buffer, and their gradients in another of the same
// layout, with named views (name, offset, count, group). Modules declare their views while the
// model is built; allocate() then creates both buffers. The optimizer sees one vector; a group id
// per view selects a learning rate.
#include <string>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::nn {

struct ParamView {
  std::string name;
  size_t offset = 0;
  size_t count = 0;
  int group = 0;
};

class ParameterStore {
 public:
  // Declares a view and returns its offset. Names must be unique; not allowed after allocate().
  size_t declare(const std::string& name, size_t count, int group = 0);
  // Creates the parameter and gradient buffers (parameters 0, gradients 0).
  void allocate(ocl::Context& ctx);
  bool allocated() const { return !params_.empty(); }

  size_t size() const { return size_; }
  const std::vector<ParamView>& views() const { return views_; }
  const ParamView& view(const std::string& name) const;  // throws naming the missing view

  ocl::Buffer<float>& params();
  ocl::Buffer<float>& grads();
  const ocl::Buffer<float>& params() const;
  const ocl::Buffer<float>& grads() const;

  void zero_grad(ocl::Queue& q);
  std::vector<float> download_params(ocl::Queue& q) const;
  std::vector<float> download_grads(ocl::Queue& q) const;
  void upload_params(ocl::Queue& q, const std::vector<float>& values);
  // The values of one view (blocking).
  std::vector<float> values(ocl::Queue& q, const std::string& name) const;
  void set_values(ocl::Queue& q, const std::string& name, const std::vector<float>& values);

 private:
  void require_allocated(const char* what) const;
  std::vector<ParamView> views_;
  size_t size_ = 0;
  ocl::Buffer<float> params_, grads_;
};

}  // namespace ctrlavatar::nn
