#include <gtest/gtest.h>

#include "host/ocl/buffer.hpp"
#include "host/ocl/cl_error.hpp"
#include "host/ocl/kernel.hpp"
#include "host/ocl/kernel_profile.hpp"
#include "host/ocl/program_cache.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

const char* kTailSource = R"CL(
__kernel void write_index(__global int* out, const uint n) {
  const uint i = get_global_id(0);
  if (i >= n) return;
  out[i] = (int)i * 3 + 1;
}
__kernel void scale(__global float* x, const float s, const uint n) {
  const uint i = get_global_id(0);
  if (i < n) x[i] *= s;
}
)CL";

TEST(Kernel, LaunchRoundsTheGlobalSizeAndTheKernelHandlesTheTail) {
  auto& ctx = test::context();
  const auto& prog = ctx.program_from_source("kernel_test_tail", kTailSource);
  ocl::Kernel k(prog, "write_index");
  for (size_t n : {size_t(1), size_t(63), size_t(65), size_t(100003)}) {
    const size_t guard = 64;  // elements past n that must stay untouched
    ocl::Buffer<int> out(ctx, n + guard, "indices");
    out.fill(ctx.queue(), -7);
    k.set_args(out, cl_uint(n));
    k.launch1d(ctx.queue(), n, 64);
    const auto got = out.download(ctx.queue());
    for (size_t i = 0; i < n; ++i) ASSERT_EQ(got[i], int(i) * 3 + 1) << "n=" << n << " i=" << i;
    for (size_t i = n; i < n + guard; ++i) ASSERT_EQ(got[i], -7) << "tail write at " << i;
  }
}

TEST(Kernel, EventsMeasureDeviceTime) {
  auto& ctx = test::context();
  const auto& prog = ctx.program_from_source("kernel_test_tail", kTailSource);
  ocl::Kernel k(prog, "scale");
  ocl::Buffer<float> x(ctx, test::random_floats(1 << 16, 3), "x");
  k.set_args(x, 2.0f, cl_uint(1 << 16));
  auto e = k.launch1d(ctx.queue(), 1 << 16, 64);
  EXPECT_GT(e.elapsed_ns(), 0.0);
}

TEST(Kernel, ArgumentMistakesAreClearErrors) {
  auto& ctx = test::context();
  const auto& prog = ctx.program_from_source("kernel_test_tail", kTailSource);
  ocl::Kernel k(prog, "scale");
  EXPECT_EQ(k.num_args(), 3u);
  ocl::Buffer<float> x(ctx, 8, "x");
  try {
    k.set_args(x, 2.0f);  // one missing
    FAIL();
  } catch (const ocl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("takes 3 arguments, 2 given"), std::string::npos) << e.what();
  }
  ocl::Kernel fresh(prog, "scale");
  fresh.set_arg(0, x);
  try {
    fresh.launch1d(ctx.queue(), 8);
    FAIL();
  } catch (const ocl::Error& e) {
    EXPECT_NE(std::string(e.what()).find("argument 1 unset"), std::string::npos) << e.what();
  }
  try {
    fresh.set_arg(1, 1.0);  // a double where the kernel takes a float: the driver rejects the size
    FAIL();
  } catch (const ocl::Error& e) {
    EXPECT_EQ(e.code(), CL_INVALID_ARG_SIZE);
    EXPECT_NE(std::string(e.what()).find("kernel 'scale' argument 1"), std::string::npos) << e.what();
  }
}

TEST(Kernel, UnknownKernelNameListsTheProgramsKernels) {
  auto& ctx = test::context();
  const auto& prog = ctx.program_from_source("kernel_test_tail", kTailSource);
  try {
    ocl::Kernel k(prog, "no_such_kernel");
    FAIL();
  } catch (const ocl::Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("CL_INVALID_KERNEL_NAME"), std::string::npos) << m;
    EXPECT_NE(m.find("write_index"), std::string::npos) << m;
    EXPECT_NE(m.find("kernel_test_tail"), std::string::npos) << m;
  }
}

TEST(Kernel, BrokenKernelRaisesTheCompilersErrorLine) {
  auto& ctx = test::context();
  const char* broken = R"CL(
__kernel void broken(__global float* x) {
  x[get_global_id(0)] = undeclared_thing_42 * 2.0f;
}
)CL";
  ocl::ProgramCache off{std::filesystem::path()};
  try {
    ocl::Program::build(ctx, "broken_test.cl", broken, "", off);
    FAIL() << "a broken kernel built";
  } catch (const ocl::BuildError& e) {
    const std::string m = e.what();
    EXPECT_EQ(e.code(), CL_BUILD_PROGRAM_FAILURE);
    EXPECT_NE(m.find("undeclared_thing_42"), std::string::npos) << m;
    EXPECT_NE(m.find("error"), std::string::npos) << m;
    EXPECT_NE(m.find("broken_test.cl"), std::string::npos) << m;
    EXPECT_NE(e.log().find("undeclared_thing_42"), std::string::npos);
  }
}

TEST(Kernel, ErrorNamesAreReadable) {
  EXPECT_EQ(ocl::error_name(CL_OUT_OF_RESOURCES), "CL_OUT_OF_RESOURCES");
  EXPECT_EQ(ocl::error_name(CL_INVALID_KERNEL_ARGS), "CL_INVALID_KERNEL_ARGS");
  EXPECT_EQ(ocl::error_name(-9999), "CL_UNKNOWN_ERROR(-9999)");
  const ocl::Error e("clEnqueueNDRangeKernel", CL_INVALID_WORK_GROUP_SIZE, "kernel 'x'");
  EXPECT_STREQ(e.what(), "clEnqueueNDRangeKernel failed with CL_INVALID_WORK_GROUP_SIZE (kernel 'x')");
}

TEST(Kernel, ProgramsAreBuiltOncePerContextAndShared) {
  auto& ctx = test::context();
  const size_t before = ctx.programs_loaded();
  const auto& a = ctx.program("ocl_reduce.cl");
  const auto& b = ctx.program("ocl_reduce.cl");
  EXPECT_EQ(&a, &b);
  const auto& c = ctx.program("bench_roofline.cl", "-DVEC=4");
  const auto& d = ctx.program("bench_roofline.cl", "-DVEC=8");
  EXPECT_NE(&c, &d);
  EXPECT_EQ(&c, &ctx.program("bench_roofline.cl", "-DVEC=4"));
  EXPECT_LE(ctx.programs_loaded(), before + 3);
  EXPECT_NE(c.options().find("-DVEC=4"), std::string::npos);
  EXPECT_NE(c.options().find("-cl-std=CL1.2"), std::string::npos);
}

}  // namespace

TEST(KernelProfile, BooksEachLaunchToItsPhaseAndKernelOnlyWhenOn) {
  auto& ctx = test::context();
  const auto& prog = ctx.program_from_source("kernel_test_tail", kTailSource);
  ocl::Kernel write(prog, "write_index"), scale(prog, "scale");
  const size_t n = 1 << 16;
  ocl::Buffer<int> idx(ctx, n, "indices");
  ocl::Buffer<float> x(ctx, std::vector<float>(n, 1.5f), "x");
  write.set_args(idx, cl_uint(n));
  scale.set_args(x, 2.0f, cl_uint(n));
  auto& profile = ocl::KernelProfile::global();
  const bool was = profile.enabled();
  profile.enable(false);
  profile.clear();
  write.launch1d(ctx.queue(), n);
  EXPECT_TRUE(profile.rows().empty()) << "a launch was booked with the profile off";

  profile.enable(true);
  {
    ocl::ProfilePhase outer("outer");
    write.launch1d(ctx.queue(), n);
    {
      ocl::ProfilePhase inner("inner");
      for (int i = 0; i < 3; ++i) scale.launch1d(ctx.queue(), n);
    }
    write.launch1d(ctx.queue(), n);
  }
  scale.launch1d(ctx.queue(), n);
  const auto rows = profile.rows(true);
  profile.enable(was);
  auto find = [&](const std::string& phase, const std::string& kernel) -> const ocl::ProfileRow* {
    for (const auto& r : rows)
      if (r.phase == phase && r.kernel == kernel) return &r;
    return nullptr;
  };
  ASSERT_EQ(rows.size(), 3u) << ocl::format_profile(rows);
  const auto* a = find("outer", "write_index");
  const auto* b = find("outer/inner", "scale");
  const auto* c = find("", "scale");
  ASSERT_TRUE(a && b && c) << ocl::format_profile(rows);
  EXPECT_EQ(a->launches, 2u);
  EXPECT_EQ(b->launches, 3u);
  EXPECT_EQ(c->launches, 1u);
  for (const auto* r : {a, b, c}) EXPECT_GT(r->ms, 0.0) << r->phase << " " << r->kernel;
  EXPECT_EQ(profile.phase(), "") << "a closed phase is still open";
  const std::string table = ocl::format_profile(rows);
  EXPECT_NE(table.find("outer/inner"), std::string::npos) << table;
  EXPECT_NE(table.find("total device time"), std::string::npos) << table;
  EXPECT_TRUE(profile.rows().empty()) << "rows(true) did not start a new account";
}
