#include "tests/support/test_context.hpp"

#include <cstdio>
#include <memory>
#include <random>

namespace ctrlavatar::test {

ocl::Context& context() {
  static std::unique_ptr<ocl::Context> ctx = ocl::Context::create();
  return *ctx;
}

std::filesystem::path shared_dir() {
  const auto dir = std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / ".." / "shared";
  return std::filesystem::exists(dir) ? std::filesystem::canonical(dir) : std::filesystem::path();
}

namespace {
struct TempDirs {
  std::vector<std::filesystem::path> dirs;
  ~TempDirs() {
    std::error_code ec;
    for (const auto& d : dirs) std::filesystem::remove_all(d, ec);
  }
};
}  // namespace

std::filesystem::path temp_dir(const std::string& tag) {
  static TempDirs all;
  std::random_device rd;
  auto dir = std::filesystem::temp_directory_path() /
             ("ctrlavatar-" + tag + "-" + std::to_string(rd()) + std::to_string(rd()));
  std::filesystem::create_directories(dir);
  all.dirs.push_back(dir);
  return dir;
}

int run_command(const std::string& command, std::string& output) {
  output.clear();
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (!pipe) return -1;
  char buf[4096];
  size_t got;
  while ((got = fread(buf, 1, sizeof(buf), pipe)) > 0) output.append(buf, got);
  const int status = pclose(pipe);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::vector<float> random_floats(size_t n, unsigned seed, float lo, float hi) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> dist(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) {
    do x = dist(rng);
    while (x == 0.0f);
  }
  return v;
}

}  // namespace ctrlavatar::test
