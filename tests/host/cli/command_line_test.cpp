// The command line in-process (host/cli/commands.hpp): the table, global options before or after the
// command, old spellings as aliases, exit status 0 / 1 / 2, validators for sizes and axes.
#include <gtest/gtest.h>

#include <filesystem>
#include <set>

#include "host/cli/commands.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

int run(std::vector<std::string> args) {
  args.insert(args.begin(), "ctrlavatar");
  testing::internal::CaptureStdout();
  testing::internal::CaptureStderr();
  const int status = cli::run(args);
  testing::internal::GetCapturedStdout();
  testing::internal::GetCapturedStderr();
  return status;
}

}  // namespace

TEST(CommandLine, TheTableNamesEveryCommandOnce) {
  std::set<std::string> names;
  for (const auto& c : cli::command_table()) {
    EXPECT_TRUE(names.insert(c.name).second) << c.name << " twice";
    EXPECT_GT(std::string(c.summary).size(), 10u) << c.name;
    EXPECT_EQ(run({c.name, "--help"}), 0) << c.name;
  }
  EXPECT_GE(names.size(), 6u);
}

TEST(CommandLine, ExitStatusSaysUsageErrorsApartFromFailures) {
  EXPECT_EQ(run({}), 2) << "no command";
  EXPECT_EQ(run({"no-such-command"}), 2);
  EXPECT_EQ(run({"check"}), 2) << "the required DATASET";
  EXPECT_EQ(run({"check", "/no/such/subject"}), 1) << "a run that finds errors";
  EXPECT_EQ(run({"view", "builtin"}), 2) << "the required --out";
  EXPECT_EQ(run({"view", "builtin", "--size", "3x3", "--out", "x.png"}), 2)
      << "sizes are validated while parsing";
  EXPECT_EQ(run({"view", "builtin", "--size", "64x64y", "--out", "x.png"}), 2);
  EXPECT_EQ(run({"view", "builtin", "--motion-up", "X", "--out", "x.png"}), 2) << "axes too";
  EXPECT_EQ(run({"view", "/no/such/body.glb", "--out", "x.png"}), 1);
  EXPECT_EQ(run({"--version"}), 0);
}

TEST(CommandLine, GlobalOptionsBeforeOrAfterTheCommand) {
  const std::string device = test::context().device().name;
  EXPECT_EQ(run({"--device", device, "devices"}), 0);
  EXPECT_EQ(run({"devices", "--device", device}), 0);
  EXPECT_NE(run({"devices", "--device", "no-such-gizmo"}), 0);
  EXPECT_NE(run({"--device", "no-such-gizmo", "devices"}), 0);
  EXPECT_EQ(run({"check", "/no/such/subject", "--no-cache"}), 1) << "--no-cache after the command parses";
}

TEST(CommandLine, NewNamesAndTheirOldAliases) {
  const auto dir = test::temp_dir("command-line");
  for (const auto& [out, motion_up] :
       {std::pair<std::string, std::string>{"--out", "--motion-up"}, {"--png", "--up"}}) {
    const auto png = dir / ("view" + out.substr(2) + ".png");
    EXPECT_EQ(run({"view", "builtin", "--size", "64x48", motion_up, "Y", out, png.string()}), 0) << out;
    EXPECT_TRUE(std::filesystem::exists(png)) << png;
  }
}
