// host/base: atomic writes under contention, the one no-cache rule, the JSON nesting scan and the
// argument error type.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <set>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "host/base/atomic_file.hpp"
#include "host/base/cache_dir.hpp"
#include "host/base/errors.hpp"
#include "host/base/json_depth.hpp"

using namespace ctrlavatar;
namespace fs = std::filesystem;

namespace {

struct RemoveTempDir {
  ~RemoveTempDir() {
    std::error_code ec;
    fs::remove_all(fs::temp_directory_path() / ("ctrlavatar-base-" + std::to_string(::getpid())), ec);
  }
} remove_temp_dir;

fs::path fresh_dir(const std::string& name) {
  const fs::path d = fs::temp_directory_path() / ("ctrlavatar-base-" + std::to_string(::getpid())) / name;
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// A large payload of one repeated byte, so that a mix of two writers' bytes would show.
std::string payload(char c) { return std::string(size_t(1) << 20, c); }

}  // namespace

TEST(AtomicFile, TemporaryNamesAreUniqueAcrossThreadsAndCalls) {
  std::vector<std::string> names(4 * 500);
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t)
    threads.emplace_back([&, t] {
      for (int k = 0; k < 500; ++k)
        names[size_t(t * 500 + k)] = unique_temporary_path("/x/out.json").string();
    });
  for (auto& t : threads) t.join();
  EXPECT_EQ(std::set<std::string>(names.begin(), names.end()).size(), names.size());
  EXPECT_EQ(names[0].rfind("/x/out.json.tmp.", 0), 0u) << names[0];
}

TEST(AtomicFile, TwoThreadsWritingOnePathLeaveOneWholeFile) {
  const fs::path dir = fresh_dir("threads");
  const fs::path target = dir / "out.bin";
  const std::string a = payload('a'), b = payload('b');
  std::thread ta([&] {
    for (int k = 0; k < 20; ++k) write_file_atomically(target, a);
  });
  std::thread tb([&] {
    for (int k = 0; k < 20; ++k) write_file_atomically(target, b);
  });
  ta.join();
  tb.join();
  const std::string got = slurp(target);
  EXPECT_TRUE(got == a || got == b) << "a torn file of " << got.size() << " bytes";
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1)
      << "temporary files left behind";
}

TEST(AtomicFile, TwoProcessesWritingOnePathLeaveOneWholeFile) {
  // The bench harness's old fixed ".tmp" name made two runs write the same temporary file.
  const fs::path dir = fresh_dir("processes");
  const fs::path target = dir / "bench.json";
  std::vector<pid_t> children;
  for (char c : {'x', 'y'}) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      const std::string p = payload(c);
      for (int k = 0; k < 20; ++k) write_file_atomically(target, p);
      ::_exit(0);
    }
    children.push_back(pid);
  }
  for (pid_t pid : children) {
    int status = 0;
    ASSERT_EQ(::waitpid(pid, &status, 0), pid);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0);
  }
  const std::string got = slurp(target);
  EXPECT_TRUE(got == payload('x') || got == payload('y')) << "a torn file of " << got.size() << " bytes";
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 1)
      << "temporary files left behind";
}

TEST(AtomicFile, BinaryBytesStreamingAndFailures) {
  const fs::path dir = fresh_dir("binary");
  const std::string bytes("a\0b\r\n\xff", 6);
  write_file_atomically(dir / "sub" / "b.bin", bytes);  // creates the parent folder
  EXPECT_EQ(slurp(dir / "sub" / "b.bin"), bytes);
  write_file_atomically(dir / "s.bin",
                        [](std::ostream& out) { out << "head" << std::string(1, '\0') << "tail"; });
  EXPECT_EQ(slurp(dir / "s.bin"), std::string("head\0tail", 9));
  // A writer that throws leaves the previous file and no temporary one.
  EXPECT_THROW(write_file_atomically(dir / "s.bin",
                                     [](std::ostream& out) {
                                       out << "half";
                                       throw std::runtime_error("stop");
                                     }),
               std::runtime_error);
  EXPECT_EQ(slurp(dir / "s.bin"), std::string("head\0tail", 9));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);
  // An unwritable target names it.
  try {
    write_file_atomically(dir / "s.bin" / "below-a-file", "x");
    ADD_FAILURE() << "writing below a regular file did not throw";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("below-a-file"), std::string::npos) << e.what();
  }
}

TEST(CacheDir, OneNoCacheSwitchForEveryCache) {
  setenv("XDG_CACHE_HOME", "/tmp/xdg-base-test", 1);
  unsetenv("CTRLAVATAR_NO_CACHE");
  EXPECT_FALSE(caching_disabled());
  EXPECT_EQ(cache_directory("samples"), fs::path("/tmp/xdg-base-test/ctrlavatar/samples"));
  for (const char* off : {"1", "yes"}) {
    setenv("CTRLAVATAR_NO_CACHE", off, 1);
    EXPECT_TRUE(caching_disabled()) << off;
    EXPECT_TRUE(cache_directory("samples").empty()) << off;
    EXPECT_EQ(cache_root(), fs::path("/tmp/xdg-base-test/ctrlavatar"));  // the root is still known
  }
  for (const char* on : {"0", ""}) {
    setenv("CTRLAVATAR_NO_CACHE", on, 1);
    EXPECT_FALSE(caching_disabled()) << "'" << on << "'";
  }
  unsetenv("CTRLAVATAR_NO_CACHE");
  unsetenv("XDG_CACHE_HOME");
}

TEST(JsonNesting, CountsBracketsOutsideStrings) {
  EXPECT_EQ(scan_json_nesting(R"({"a": [1, {"b": [[]]}]})").depth, 5u);
  EXPECT_FALSE(scan_json_nesting(R"({"a": [1, {"b": [[]]}]})").too_deep());
  // Brackets in strings, escaped quotes included, do not count.
  EXPECT_EQ(scan_json_nesting(R"({"a": "[[[[\"[[[[", "b": "\\"})").depth, 1u);
  EXPECT_EQ(scan_json_nesting("").depth, 0u);
  const std::string at_limit = std::string(kMaxJsonDepth, '[') + std::string(kMaxJsonDepth, ']');
  EXPECT_FALSE(scan_json_nesting(at_limit).too_deep());
  const size_t n = 100000;
  const std::string deep = "{\n\"a\":\n" + std::string(n, '[') + std::string(n, ']') + "}";
  const JsonNesting r = scan_json_nesting(deep);
  EXPECT_TRUE(r.too_deep());
  EXPECT_EQ(r.line, 3u);
  EXPECT_EQ(r.depth, kMaxJsonDepth + 1);
  EXPECT_TRUE(scan_json_nesting(std::string(6, '{'), 5).too_deep());
  EXPECT_FALSE(scan_json_nesting(std::string(5, '{'), 5).too_deep());
}

TEST(ArgumentErrorType, IsAnInvalidArgument) {
  try {
    throw ArgumentError("tensor a: 3 features, expected 4");
  } catch (const std::invalid_argument& e) {
    EXPECT_STREQ(e.what(), "tensor a: 3 features, expected 4");
  }
}
