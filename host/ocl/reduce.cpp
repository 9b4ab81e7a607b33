#include "host/ocl/reduce.hpp"

#include <algorithm>

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::ocl {
namespace {

const char* first_pass_kernel(ReduceOp op) {
  switch (op) {
    case ReduceOp::Sum:
      return "reduce_sum_f32";
    case ReduceOp::SumOfSquares:
      return "reduce_sum_squares_f32";
    case ReduceOp::SumOfAbs:
      return "reduce_sum_abs_f32";
    case ReduceOp::Max:
      return "reduce_max_f32";
  }
  return "reduce_sum_f32";
}

// Later passes combine partial results: partial sums are summed, partial maxima maximised.
const char* combine_kernel(ReduceOp op) { return op == ReduceOp::Max ? "reduce_max_f32" : "reduce_sum_f32"; }

constexpr size_t kTargetChunk = 4096;  // elements per work-item in a pass
constexpr size_t kMaxGroups = 4096;

}  // namespace

Reducer::Reducer(Context& ctx) : ctx_(ctx) {}

Reducer::Partition Reducer::partition(size_t n) {
  const size_t groups = std::clamp<size_t>((n + kTargetChunk - 1) / kTargetChunk, 1, kMaxGroups);
  const size_t chunk = round_up((n + groups - 1) / groups, 16);
  return {groups, std::max<size_t>(chunk, 16)};
}

Buffer<float>& Reducer::scratch(int which, size_t count) {
  if (scratch_[which].size() < count)
    scratch_[which] =
        Buffer<float>(ctx_, std::max<size_t>(count, 64), "reduce scratch " + std::to_string(which));
  return scratch_[which];
}

Event Reducer::reduce_into(const Buffer<float>& x, ReduceOp op, Buffer<float>& result, size_t n) {
  if (n == Buffer<float>::npos) n = x.size();
  if (n > x.size())
    throw Error("reduce of " + std::to_string(n) + " elements is out of range for " + x.describe());
  if (result.empty()) throw Error("reduce result " + result.describe() + " needs at least one element");
  if (n == 0) {
    if (op == ReduceOp::Max) throw Error("max of an empty range of " + x.describe());
    return result.fill(ctx_.queue(), 0.0f, 0, 1);
  }
  const Program& program = ctx_.program("ocl_reduce.cl");
  Queue& q = ctx_.queue();
  const Buffer<float>* in = &x;
  size_t count = n;
  const char* kernel_name = first_pass_kernel(op);
  int flip = 0;
  Event last;
  for (;;) {
    const Partition p = partition(count);
    Buffer<float>& out = p.groups == 1 ? result : scratch(flip, p.groups);
    Kernel k(program, kernel_name);
    k.set_args(*in, cl_ulong(count), cl_ulong(p.chunk), cl_uint(p.groups), out);
    last = k.launch1d(q, p.groups, 64);
    if (p.groups == 1) break;
    in = &out;
    count = p.groups;
    kernel_name = combine_kernel(op);
    flip ^= 1;
  }
  return last;
}

float Reducer::reduce(const Buffer<float>& x, ReduceOp op, size_t n) {
  if (result_.empty()) result_ = Buffer<float>(ctx_, 1, "reduce result");
  reduce_into(x, op, result_, n);
  float v = 0;
  result_.download(ctx_.queue(), &v, 1);  // blocking read: waits for the queued passes
  return v;
}

}  // namespace ctrlavatar::ocl
