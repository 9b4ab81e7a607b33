// `ctrlavatar train-geometry` as a process: kill -9 at random moments always leaves an avatar.json
// that names a checkpoint which loads, and resuming after the kills ends with the same bits as an
// uninterrupted run; an injected NaN exits 1 naming the step; usage errors exit 2.
#include <gtest/gtest.h>

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/geometry_preset.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

namespace {

std::string cli() { return CTRLAVATAR_CLI; }

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Starts the CLI with `args` (output to `log`), returns its pid.
pid_t spawn(const std::vector<std::string>& args, const fs::path& log) {
  const pid_t pid = fork();
  if (pid == 0) {
    FILE* f = std::freopen(log.c_str(), "a", stdout);
    (void)f;
    dup2(fileno(stdout), fileno(stderr));
    std::vector<char*> argv;
    std::vector<std::string> all{cli()};
    all.insert(all.end(), args.begin(), args.end());
    for (auto& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    execv(argv[0], argv.data());
    _exit(127);
  }
  return pid;
}

int wait_for(pid_t pid) {
  int status = 0;
  waitpid(pid, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

class TrainGeometryCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test::temp_dir("train-geometry-cli"));
    std::string out;
    ASSERT_EQ(test::run_command(cli() + " synth --preset tiny --frames 2 --no-measure --seed 5 --out " +
                                    (*dir_ / "s").string(),
                                out),
              0)
        << out;
    nlohmann::json p = test::tiny_geometry_preset(24, 3);
    p["name"] = "test-kill";
    p["sampling"]["pools"] = 1;
    p["training"]["warmup_steps"] = 4;
    std::ofstream(*dir_ / "kill.json") << p.dump(2);
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::vector<std::string> args(const std::string& out) {
    return {"train-geometry", (*dir_ / "s").string(),         "--out",      (*dir_ / out).string(),
            "--config",       (*dir_ / "kill.json").string(), "--no-finish"};
  }
  static fs::path* dir_;
};
fs::path* TrainGeometryCli::dir_ = nullptr;

TEST_F(TrainGeometryCli, KillAtRandomMomentsThenResumeGivesTheUninterruptedBits) {
  auto& ctx = test::context();
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_EQ(wait_for(spawn(args("whole"), *dir_ / "whole.log")), 0) << bytes_of(*dir_ / "whole.log");
  const double whole_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::string reference = bytes_of(*dir_ / "whole/checkpoints/step-0000024.ckpt");
  ASSERT_GT(reference.size(), 1000u);

  std::mt19937 rng(11);
  std::uniform_real_distribution<double> when(0.1, std::max(0.5, 0.8 * whole_seconds));
  const fs::path out = *dir_ / "killed";
  size_t kills = 0;
  for (int attempt = 0; attempt < 4; ++attempt) {
    auto a = args("killed");
    if (fs::exists(out / kAvatarManifest)) a.push_back("--resume");
    const pid_t pid = spawn(a, *dir_ / "killed.log");
    std::this_thread::sleep_for(std::chrono::duration<double>(when(rng)));
    if (kill(pid, SIGKILL) == 0) ++kills;
    wait_for(pid);
    if (!fs::exists(out / kAvatarManifest)) continue;  // killed before the first checkpoint: nothing to keep
    // Whatever the moment, the manifest parses and names a checkpoint that loads.
    const AvatarManifest m = read_avatar_manifest(out);
    EXPECT_NO_THROW(load_avatar(ctx, out))
        << "after kill " << attempt << " at step " << m.training.steps_done;
  }
  EXPECT_GE(kills, 2u);
  auto a = args("killed");
  if (fs::exists(out / kAvatarManifest)) a.push_back("--resume");
  ASSERT_EQ(wait_for(spawn(a, *dir_ / "killed.log")), 0) << bytes_of(*dir_ / "killed.log");
  EXPECT_TRUE(bytes_of(out / "checkpoints/step-0000024.ckpt") == reference)
      << "parameters after kills and resumes differ from the uninterrupted run's\n"
      << bytes_of(*dir_ / "killed.log");
}

TEST_F(TrainGeometryCli, ANanExitsOneNamingTheStepAndUsageErrorsExitTwo) {
  auto a = args("nan");
  a.push_back("--inject-nan-at");
  a.push_back("5");
  EXPECT_EQ(wait_for(spawn(a, *dir_ / "nan.log")), 1);
  const std::string log = bytes_of(*dir_ / "nan.log");
  EXPECT_NE(log.find("step 5"), std::string::npos) << log;
  EXPECT_NE(log.find("step-0000003.ckpt"), std::string::npos) << log;
  std::string out;
  EXPECT_EQ(
      test::run_command(cli() + " train-geometry " + (*dir_ / "s").string() + " --out x --preset nope", out),
      2)
      << out;
  EXPECT_EQ(test::run_command(cli() + " train-geometry --print-preset cpu", out), 0) << out;
  EXPECT_NO_THROW(GeometryPreset::from_json(nlohmann::json::parse(out), "printed"));
  EXPECT_EQ(test::run_command(cli() + " train-geometry " + (*dir_ / "missing").string() + " --out " +
                                  (*dir_ / "m").string(),
                              out),
            1);
  EXPECT_NE(out.find("missing"), std::string::npos) << out;
}

}  // namespace
