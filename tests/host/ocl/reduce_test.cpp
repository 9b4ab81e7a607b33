#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>

#include "host/ocl/reduce.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using ocl::ReduceOp;

namespace {

// The probe's data (same generator), so both compute the same reduction.
std::vector<float> reduce_test_data(size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(-1.0f, 1.0f);
  std::vector<float> v(n);
  for (auto& x : v) {
    do x = dist(rng) * (rng() % 4 == 0 ? 1000.0f : 1.0f);
    while (x == 0.0f);
  }
  return v;
}

struct HostReference {
  double sum = 0, sum_abs = 0, sum_squares = 0, sum_fourth = 0;
  float max = -INFINITY;
};

HostReference reference(const std::vector<float>& x) {
  HostReference r;
  for (float v : x) {
    const double d = v;
    r.sum += d;
    r.sum_abs += std::fabs(d);
    r.sum_squares += d * d;
    r.max = std::max(r.max, v);
  }
  return r;
}

std::string bits(float v) {
  std::uint32_t b;
  std::memcpy(&b, &v, 4);
  char s[9];
  std::snprintf(s, sizeof(s), "%08x", b);
  return s;
}

class Reduce : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    data = new std::vector<float>(reduce_test_data(10000000, 77));
    ref = new HostReference(reference(*data));
  }
  static void TearDownTestSuite() {
    delete data;
    delete ref;
  }
  static std::vector<float>* data;
  static HostReference* ref;
};
std::vector<float>* Reduce::data = nullptr;
HostReference* Reduce::ref = nullptr;

TEST_F(Reduce, TenMillionFloatsMatchFloat64Reference) {
  auto& ctx = test::context();
  ocl::Buffer<float> b(ctx, *data, "reduce input");
  ocl::Reducer r(ctx);
  const float sum = r.reduce(b, ReduceOp::Sum);
  EXPECT_LE(std::fabs(sum - ref->sum), 1e-6 * ref->sum_abs) << "sum " << sum << " vs " << ref->sum;
  EXPECT_EQ(r.reduce(b, ReduceOp::Max), ref->max);
  const float sum_abs = r.reduce(b, ReduceOp::SumOfAbs);
  EXPECT_LE(std::fabs(sum_abs - ref->sum_abs), 1e-6 * ref->sum_abs);
  const float sumsq = r.reduce(b, ReduceOp::SumOfSquares);
  EXPECT_LE(std::fabs(sumsq - ref->sum_squares), 1e-6 * ref->sum_squares);
}

TEST_F(Reduce, BitIdenticalAcrossRuns) {
  auto& ctx = test::context();
  ocl::Buffer<float> b(ctx, *data, "reduce input");
  ocl::Reducer r1(ctx), r2(ctx);
  for (auto op : {ReduceOp::Sum, ReduceOp::Max, ReduceOp::SumOfSquares}) {
    const float a = r1.reduce(b, op), c = r2.reduce(b, op), d = r1.reduce(b, op);
    EXPECT_EQ(bits(a), bits(c));
    EXPECT_EQ(bits(a), bits(d));
  }
}

TEST_F(Reduce, BitIdenticalAcrossPoclThreadCounts) {
  auto& ctx = test::context();
  ocl::Buffer<float> b(ctx, *data, "reduce input");
  ocl::Reducer r(ctx);
  const std::string here = "sum=" + bits(r.reduce(b, ReduceOp::Sum)) +
                           " max=" + bits(r.reduce(b, ReduceOp::Max)) +
                           " sumsq=" + bits(r.reduce(b, ReduceOp::SumOfSquares));
  for (const char* threads : {"1", "2"}) {
    std::string out;
    const int status = test::run_command(
        std::string("POCL_MAX_PTHREAD_COUNT=") + threads + " " + CTRLAVATAR_REDUCE_PROBE, out);
    ASSERT_EQ(status, 0) << out;
    const auto newline = out.find('\n');
    ASSERT_NE(newline, std::string::npos) << out;
    EXPECT_EQ(out.substr(0, newline), here) << "POCL_MAX_PTHREAD_COUNT=" << threads;
    if (ctx.device().platform_name.find("Portable Computing Language") != std::string::npos &&
        ctx.device().compute_units >= 2) {
      // The setting really changed PoCL's thread count (it reports it as compute units).
      EXPECT_NE(out.find(std::string("compute_units=") + threads + "\n"), std::string::npos) << out;
    }
  }
}

TEST_F(Reduce, OddSizesAndSubRanges) {
  auto& ctx = test::context();
  ocl::Reducer r(ctx);
  for (size_t n : {size_t(1), size_t(15), size_t(16), size_t(17), size_t(4097), size_t(1000003)}) {
    std::vector<float> x(data->begin(), data->begin() + n);
    const auto want = reference(x);
    ocl::Buffer<float> b(ctx, n + 5, "odd");
    b.fill(ctx.queue(), 1e30f);  // elements past n must not be read
    b.upload(ctx.queue(), x.data(), n, 0);
    EXPECT_LE(std::fabs(r.reduce(b, ReduceOp::Sum, n) - want.sum), 1e-6 * want.sum_abs) << n;
    EXPECT_EQ(r.reduce(b, ReduceOp::Max, n), want.max) << n;
  }
}

TEST_F(Reduce, PartitionDependsOnlyOnTheCount) {
  for (size_t n : {size_t(1), size_t(4096), size_t(10000000), size_t(123456789)}) {
    const auto p = ocl::Reducer::partition(n);
    EXPECT_GE(p.groups * p.chunk, n);
    EXPECT_EQ(p.chunk % 16, 0u);
    EXPECT_LT((p.groups - 1) * p.chunk, n) << "an empty trailing chunk for n=" << n;
  }
}

TEST_F(Reduce, EmptyAndOutOfRange) {
  auto& ctx = test::context();
  ocl::Reducer r(ctx);
  ocl::Buffer<float> b(ctx, 10, "ten");
  b.fill(ctx.queue(), 2.0f);
  EXPECT_EQ(r.reduce(b, ReduceOp::Sum, 0), 0.0f);
  EXPECT_THROW(r.reduce(b, ReduceOp::Max, 0), ocl::Error);
  EXPECT_THROW(r.reduce(b, ReduceOp::Sum, 11), ocl::Error);
  EXPECT_EQ(r.reduce(b, ReduceOp::Sum), 20.0f);
}

TEST_F(Reduce, NanPropagatesThroughSums) {
  auto& ctx = test::context();
  std::vector<float> x(1000, 1.0f);
  x[537] = NAN;
  ocl::Buffer<float> b(ctx, x, "with nan");
  ocl::Reducer r(ctx);
  EXPECT_TRUE(std::isnan(r.reduce(b, ReduceOp::Sum)));  // a NaN gradient must be seen, not summed away
  EXPECT_TRUE(std::isnan(r.reduce(b, ReduceOp::SumOfSquares)));
}

}  // namespace
