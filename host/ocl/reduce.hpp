#pragma once
// Deterministic device reductions of float buffers (kernels/ocl_reduce.cl): sum, sum of squares,
// sum of absolute values, max. The partition of the data depends only on the element count, so
// the same input gives the same bits on every run and at every thread count.
#include <cstddef>
#include <memory>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar::ocl {

enum class ReduceOp { Sum, SumOfSquares, SumOfAbs, Max };

class Reducer {
 public:
  explicit Reducer(Context& ctx);

  // Reduces the first n elements of x (all when n is npos) and returns the value (blocking).
  // Sum-type reductions of nothing are 0; Max of nothing throws.
  float reduce(const Buffer<float>& x, ReduceOp op, size_t n = Buffer<float>::npos);

  // The same, leaving the result in result[0] on the device (queued, for pipelines).
  Event reduce_into(const Buffer<float>& x, ReduceOp op, Buffer<float>& result,
                    size_t n = Buffer<float>::npos);

  // How a pass splits n elements: `groups` chunks of `chunk` elements (chunk a multiple of 16).
  struct Partition {
    size_t groups;
    size_t chunk;
  };
  static Partition partition(size_t n);

 private:
  Buffer<float>& scratch(int which, size_t count);
  Context& ctx_;
  Buffer<float> scratch_[2];
  Buffer<float> result_;
};

}  // namespace ctrlavatar::ocl
