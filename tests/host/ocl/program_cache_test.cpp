#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <thread>

#include "host/ocl/buffer.hpp"
#include "host/ocl/kernel.hpp"
#include "host/ocl/program_cache.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
namespace fs = std::filesystem;

namespace {

const char* kSource = R"CL(
__kernel void add_one(__global float* x, const uint n) {
  const uint i = get_global_id(0);
  if (i < n) x[i] += 1.0f;
}
)CL";

// Builds kSource through `cache` and checks that the program computes the right thing.
ocl::ProgramOrigin build_and_run(ocl::ProgramCache& cache, const std::string& options = "") {
  auto& ctx = test::context();
  auto prog = ocl::Program::build(ctx, "cache_test.cl", kSource, options, cache);
  ocl::Kernel k(prog, "add_one");
  ocl::Buffer<float> x(ctx, std::vector<float>{1, 2, 3}, "x");
  k.set_args(x, cl_uint(3));
  k.launch1d(ctx.queue(), 3, 64);
  EXPECT_EQ(x.download(ctx.queue()), (std::vector<float>{2, 3, 4}));
  return prog.origin();
}

fs::path only_entry(const fs::path& dir) {
  fs::path found;
  int count = 0;
  for (const auto& e : fs::directory_iterator(dir)) {
    EXPECT_EQ(e.path().extension(), ".clbin") << "stray file " << e.path();
    found = e.path();
    ++count;
  }
  EXPECT_EQ(count, 1);
  return found;
}

TEST(ProgramCache, MissThenHit) {
  const auto dir = test::temp_dir("cache-hit");
  ocl::ProgramCache cache(dir);
  EXPECT_EQ(build_and_run(cache), ocl::ProgramOrigin::Compiled);
  EXPECT_EQ(cache.stats().misses, 1u);
  EXPECT_EQ(cache.stats().stores, 1u);
  const auto key =
      ocl::ProgramCache::key(test::context().device(), kSource, ocl::Program::base_options(test::context()));
  EXPECT_EQ(only_entry(dir), cache.entry_path(key));

  EXPECT_EQ(build_and_run(cache), ocl::ProgramOrigin::DiskCache);
  EXPECT_EQ(cache.stats().hits, 1u);
  EXPECT_EQ(cache.stats().stores, 1u);  // a hit writes nothing

  // A second cache object on the same directory (another process, in effect) hits too.
  ocl::ProgramCache other(dir);
  EXPECT_EQ(build_and_run(other), ocl::ProgramOrigin::DiskCache);
}

TEST(ProgramCache, KeyCoversSourceOptionsDeviceAndDriver) {
  const auto& dev = test::context().device();
  const auto base = ocl::ProgramCache::key(dev, kSource, "-DA=1");
  EXPECT_EQ(base.size(), 64u);
  EXPECT_EQ(base, ocl::ProgramCache::key(dev, kSource, "-DA=1"));
  EXPECT_NE(base, ocl::ProgramCache::key(dev, kSource, "-DA=2"));
  EXPECT_NE(base, ocl::ProgramCache::key(dev, std::string(kSource) + " ", "-DA=1"));
  auto other = dev;
  other.name += "x";
  EXPECT_NE(base, ocl::ProgramCache::key(other, kSource, "-DA=1"));
  other = dev;
  other.driver_version += ".1";
  EXPECT_NE(base, ocl::ProgramCache::key(other, kSource, "-DA=1"));
  other = dev;
  other.platform_name += "y";
  EXPECT_NE(base, ocl::ProgramCache::key(other, kSource, "-DA=1"));

  const auto dir = test::temp_dir("cache-options");
  ocl::ProgramCache cache(dir);
  EXPECT_EQ(build_and_run(cache, "-DA=1"), ocl::ProgramOrigin::Compiled);
  EXPECT_EQ(build_and_run(cache, "-DA=2"), ocl::ProgramOrigin::Compiled);
  EXPECT_EQ(build_and_run(cache, "-DA=1"), ocl::ProgramOrigin::DiskCache);
}

void corrupt_and_expect_rebuild(const std::string& tag, const std::function<void(const fs::path&)>& damage) {
  const auto dir = test::temp_dir(tag);
  ocl::ProgramCache cache(dir);
  ASSERT_EQ(build_and_run(cache), ocl::ProgramOrigin::Compiled);
  const auto entry = only_entry(dir);
  damage(entry);
  EXPECT_EQ(build_and_run(cache), ocl::ProgramOrigin::Compiled) << tag;
  EXPECT_EQ(cache.stats().corrupt, 1u) << tag;
  EXPECT_EQ(cache.stats().stores, 2u) << tag;  // stored again
  EXPECT_EQ(build_and_run(cache), ocl::ProgramOrigin::DiskCache) << tag;
}

TEST(ProgramCache, CorruptedEntryIsDetectedAndRebuilt) {
  corrupt_and_expect_rebuild("cache-flip", [](const fs::path& p) {
    std::fstream f(p, std::ios::in | std::ios::out | std::ios::binary);
    const auto size = fs::file_size(p);
    f.seekg(static_cast<std::streamoff>(size / 2));
    char c = 0;
    f.read(&c, 1);
    c = static_cast<char>(c ^ 0x40);
    f.seekp(static_cast<std::streamoff>(size / 2));
    f.write(&c, 1);
  });
}

TEST(ProgramCache, TruncatedEntryIsDetectedAndRebuilt) {
  corrupt_and_expect_rebuild("cache-trunc",
                             [](const fs::path& p) { fs::resize_file(p, fs::file_size(p) / 2); });
}

TEST(ProgramCache, EmptyOrForeignEntryIsDetectedAndRebuilt) {
  corrupt_and_expect_rebuild("cache-empty", [](const fs::path& p) { fs::resize_file(p, 0); });
  corrupt_and_expect_rebuild("cache-foreign", [](const fs::path& p) {
    std::ofstream(p, std::ios::binary | std::ios::trunc)
        << "not a program binary at all, but long enough to read "
           "a whole header from it without hitting the end";
  });
  corrupt_and_expect_rebuild("cache-appended", [](const fs::path& p) {
    std::ofstream(p, std::ios::binary | std::ios::app) << "trailing";
  });
}

TEST(ProgramCache, ConcurrentBuildersLeaveOneValidEntry) {
  const auto dir = test::temp_dir("cache-concurrent");
  ocl::ProgramCache cache(dir);
  std::vector<std::thread> threads;
  std::atomic<int> ok{0};
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&] {
      auto prog = ocl::Program::build(test::context(), "cache_test.cl", kSource, "", cache);
      if (prog.get()) ++ok;
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(ok.load(), 4);
  only_entry(dir);  // no temporary files left behind
  EXPECT_EQ(cache.stats().corrupt, 0u);
  EXPECT_EQ(build_and_run(cache), ocl::ProgramOrigin::DiskCache);
}

TEST(ProgramCache, DisabledCacheWritesNothing) {
  ocl::ProgramCache off{fs::path()};
  EXPECT_FALSE(off.enabled());
  EXPECT_EQ(build_and_run(off), ocl::ProgramOrigin::Compiled);
  EXPECT_EQ(build_and_run(off), ocl::ProgramOrigin::Compiled);
  EXPECT_EQ(off.stats().stores, 0u);
}

TEST(ProgramCache, DefaultDirectoryFollowsTheEnvironment) {
  const char* old_xdg = std::getenv("XDG_CACHE_HOME");
  const std::string saved_xdg = old_xdg ? old_xdg : "";
  setenv("XDG_CACHE_HOME", "/tmp/xdg-test", 1);
  unsetenv("CTRLAVATAR_NO_CACHE");
  EXPECT_EQ(ocl::ProgramCache::default_directory(), fs::path("/tmp/xdg-test/ctrlavatar"));
  unsetenv("XDG_CACHE_HOME");
  if (const char* home = std::getenv("HOME")) {
    EXPECT_EQ(ocl::ProgramCache::default_directory(), fs::path(home) / ".cache" / "ctrlavatar");
  }
  setenv("CTRLAVATAR_NO_CACHE", "1", 1);
  EXPECT_TRUE(ocl::ProgramCache::default_directory().empty());
  unsetenv("CTRLAVATAR_NO_CACHE");
  if (!saved_xdg.empty()) setenv("XDG_CACHE_HOME", saved_xdg.c_str(), 1);
}

}  // namespace
