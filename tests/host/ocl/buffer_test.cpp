#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>

#include "host/ocl/buffer.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using ocl::Buffer;

namespace {

TEST(Buffer, RoundTripsOddSizes) {
  auto& ctx = test::context();
  for (size_t n : {size_t(1), size_t(7), size_t(1023), size_t(100003)}) {
    const auto host = test::random_floats(n, static_cast<unsigned>(n));
    Buffer<float> b(ctx, n, "round trip");
    b.poison(ctx.queue());
    b.upload(ctx.queue(), host);
    EXPECT_EQ(b.download(ctx.queue()), host) << n;
  }
}

TEST(Buffer, RoundTripsIntegersAndVectors) {
  auto& ctx = test::context();
  std::vector<std::int32_t> ints(517);
  for (size_t i = 0; i < ints.size(); ++i) ints[i] = static_cast<std::int32_t>(i * 2654435761u);
  Buffer<std::int32_t> bi(ctx, ints, "ints");
  EXPECT_EQ(bi.download(ctx.queue()), ints);

  std::vector<cl_float4> v(33);
  for (size_t i = 0; i < v.size(); ++i) v[i] = {{float(i), -float(i), 0.5f, 1.5f}};
  Buffer<cl_float4> bv(ctx, v, "float4s");
  const auto back = bv.download(ctx.queue());
  for (size_t i = 0; i < v.size(); ++i)
    for (int c = 0; c < 4; ++c) EXPECT_EQ(back[i].s[c], v[i].s[c]);
}

TEST(Buffer, FillAndPoison) {
  auto& ctx = test::context();
  Buffer<float> b(ctx, 1001, "fill");
  b.fill(ctx.queue(), 3.25f);
  for (float x : b.download(ctx.queue())) EXPECT_EQ(x, 3.25f);
  b.fill(ctx.queue(), -1.0f, 10, 5);  // a sub-range
  const auto got = b.download(ctx.queue());
  for (size_t i = 0; i < got.size(); ++i) EXPECT_EQ(got[i], (i >= 10 && i < 15) ? -1.0f : 3.25f) << i;
  b.poison(ctx.queue());
  for (float x : b.download(ctx.queue())) EXPECT_TRUE(std::isnan(x));

  // 12-byte elements cannot use clEnqueueFillBuffer; they go through the host.
  struct Vec3 {
    float x, y, z;
  };
  Buffer<Vec3> b3(ctx, 9, "vec3");
  b3.fill(ctx.queue(), Vec3{1, 2, 3});
  for (const auto& v : b3.download(ctx.queue())) EXPECT_EQ(v.x + v.y + v.z, 6.0f);
}

TEST(Buffer, CopyAndSubRanges) {
  auto& ctx = test::context();
  const auto host = test::random_floats(300, 5);
  Buffer<float> src(ctx, host, "src"), dst(ctx, 300, "dst");
  dst.poison(ctx.queue());
  dst.copy_from(ctx.queue(), src);
  EXPECT_EQ(dst.download(ctx.queue()), host);

  dst.copy_from(ctx.queue(), src, 10, 0, 290);  // src[0..10) -> dst[290..300)
  std::vector<float> tail(10);
  dst.download(ctx.queue(), tail.data(), 10, 290);
  for (int i = 0; i < 10; ++i) EXPECT_EQ(tail[i], host[i]);

  std::vector<float> part = {9, 8, 7};
  src.upload(ctx.queue(), part.data(), 3, 297);
  EXPECT_EQ(src.download(ctx.queue())[299], 7.0f);
}

TEST(Buffer, SizeMismatchesAreClearErrors) {
  auto& ctx = test::context();
  Buffer<float> b(ctx, 16, "weights of layer 3");
  std::vector<float> wrong(15, 1.0f);
  try {
    b.upload(ctx.queue(), wrong);
    FAIL();
  } catch (const ocl::Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("weights of layer 3"), std::string::npos) << m;
    EXPECT_NE(m.find("15"), std::string::npos) << m;
  }
  std::vector<float> out(8);
  EXPECT_THROW(b.download(ctx.queue(), out.data(), 8, 9), ocl::Error);  // 9 + 8 > 16
  EXPECT_THROW(b.fill(ctx.queue(), 0.0f, 17, 1), ocl::Error);
  EXPECT_THROW(b.download(ctx.queue(), out.data(), 1, size_t(-1)), ocl::Error);  // overflow-safe check
  Buffer<float> small(ctx, 4, "small");
  EXPECT_THROW(small.copy_from(ctx.queue(), b), ocl::Error);
}

TEST(Buffer, EmptyBuffersAreAllowed) {
  auto& ctx = test::context();
  Buffer<float> b(ctx, 0, "empty");
  EXPECT_TRUE(b.empty());
  EXPECT_TRUE(b.download(ctx.queue()).empty());
  b.fill(ctx.queue(), 1.0f).wait();
}

TEST(Buffer, MoveTransfersOwnership) {
  auto& ctx = test::context();
  Buffer<float> a(ctx, std::vector<float>{1, 2, 3}, "a");
  Buffer<float> b = std::move(a);
  EXPECT_EQ(a.get(), nullptr);
  EXPECT_EQ(b.download(ctx.queue()), (std::vector<float>{1, 2, 3}));
}

}  // namespace
