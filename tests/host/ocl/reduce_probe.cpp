// Prints the bits of the device sum and max of the test's 10^7 random floats, so that
// test_reduce can compare runs under different PoCL thread counts (set before PoCL starts).
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <random>
#include <vector>

#include "host/ocl/reduce.hpp"

std::vector<float> reduce_test_data(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (auto& x : v) {
    // mixed sign and several magnitudes, never zero
    do x = dist(rng) * (rng() % 4 == 0 ? 1000.0f : 1.0f);
    while (x == 0.0f);
  }
  return v;
}

int main() {
  using namespace ctrlavatar::ocl;
  auto ctx = Context::create();
  const auto x = reduce_test_data(10000000, 77);
  Buffer<float> b(*ctx, x, "probe input");
  Reducer r(*ctx);
  const float s = r.reduce(b, ReduceOp::Sum), m = r.reduce(b, ReduceOp::Max),
              q = r.reduce(b, ReduceOp::SumOfSquares);
  std::uint32_t bs, bm, bq;
  std::memcpy(&bs, &s, 4);
  std::memcpy(&bm, &m, 4);
  std::memcpy(&bq, &q, 4);
  std::printf("sum=%08x max=%08x sumsq=%08x\n", bs, bm, bq);
  // PoCL reports POCL_MAX_PTHREAD_COUNT as its compute units: lets the test see the setting took.
  std::printf("compute_units=%u\n", ctx->device().compute_units);
  return 0;
}
