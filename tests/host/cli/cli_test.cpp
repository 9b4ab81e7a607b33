// The ctrlavatar tool end to end: --help on every subcommand, devices, smoke, device errors, and
// the program cache seen from processes.
#include <gtest/gtest.h>

#include <fstream>
#include <future>

#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

std::string cli() { return CTRLAVATAR_CLI; }

TEST(Cli, HelpOnEverySubcommand) {
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " --help", out), 0) << out;
  for (const char* sub : {"devices", "smoke", "check", "view", "synth", "compare", "extract"}) {
    EXPECT_NE(out.find(sub), std::string::npos) << out;
    std::string sub_out;
    EXPECT_EQ(test::run_command(cli() + " " + sub + " --help", sub_out), 0) << sub_out;
    EXPECT_NE(sub_out.find("Usage"), std::string::npos) << sub_out;
  }
  EXPECT_NE(test::run_command(cli(), out), 0) << "no subcommand must be an error";
  EXPECT_NE(test::run_command(cli() + " no-such-command", out), 0);
}

TEST(Cli, DevicesListsTheDeviceInUse) {
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " devices", out), 0) << out;
  EXPECT_NE(out.find(test::context().device().name), std::string::npos) << out;
  EXPECT_NE(out.find("compute units"), std::string::npos) << out;
  EXPECT_NE(out.find("selected: "), std::string::npos) << out;
}

TEST(Cli, UnknownDeviceIsAClearError) {
  std::string out;
  EXPECT_NE(test::run_command(cli() + " --device no-such-gizmo devices", out), 0);
  EXPECT_NE(out.find("no-such-gizmo"), std::string::npos) << out;
  EXPECT_NE(out.find("available devices"), std::string::npos) << out;
  EXPECT_NE(test::run_command("CTRLAVATAR_DEVICE=42 " + cli() + " smoke -n 1000", out), 0);
  EXPECT_NE(out.find("CTRLAVATAR_DEVICE 42"), std::string::npos) << out;
}

TEST(Cli, SmokeFillsAFreshCacheThenHitsIt) {
  const auto dir = test::temp_dir("cli-cache");
  const std::string env = "XDG_CACHE_HOME=" + dir.string() + " ";
  // Two processes race on an empty cache; both must succeed.
  auto a = std::async(std::launch::async, [&] {
    std::string out;
    return std::make_pair(test::run_command(env + cli() + " smoke -n 100000", out), out);
  });
  std::string out_b;
  const int status_b = test::run_command(env + cli() + " smoke -n 100000", out_b);
  const auto [status_a, out_a] = a.get();
  ASSERT_EQ(status_a, 0) << out_a;
  ASSERT_EQ(status_b, 0) << out_b;
  EXPECT_NE(out_a.find("smoke check passed"), std::string::npos) << out_a;

  std::string out;
  ASSERT_EQ(test::run_command(env + cli() + " smoke -n 100000", out), 0) << out;
  EXPECT_NE(out.find("(from the cache)"), std::string::npos) << out;
  ASSERT_EQ(test::run_command(env + cli() + " --no-cache smoke -n 100000", out), 0) << out;
  EXPECT_NE(out.find("(compiled)"), std::string::npos) << out;
  EXPECT_NE(out.find("program cache: off"), std::string::npos) << out;
}

}  // namespace

namespace {

TEST(Cli, ViewDrawsABodyInAPose) {
  const auto shared = test::shared_dir();
  std::string out;
  EXPECT_NE(test::run_command(cli() + " view /no/such/body.glb --png /tmp/x.png", out), 0);
  EXPECT_NE(out.find("/no/such/body.glb"), std::string::npos) << out;
  if (shared.empty()) GTEST_SKIP() << "needs ../shared/data";
  const auto png = test::temp_dir("view") / "body.png";
  const std::string body = (shared / "data" / "bodies" / "makehuman-cc0.glb").string();
  const std::string pose = (shared / "data" / "poses" / "example_smplx_poses.npy").string();
  const std::string map = (shared / "data" / "bodies" / "makehuman-cc0.joints.json").string();
  ASSERT_EQ(
      test::run_command(cli() + " view " + body + " --motion " + pose + " --motion-up Z --frame 2 --map " +
                            map + " --size 320x240 --out " + png.string(),
                        out),
      0)
      << out;
  EXPECT_NE(out.find("frame 2"), std::string::npos) << out;
  ASSERT_TRUE(std::filesystem::exists(png));
  std::ifstream f(png, std::ios::binary);
  char sig[8];
  f.read(sig, 8);
  EXPECT_EQ(std::string(sig + 1, 3), "PNG");
  EXPECT_NE(test::run_command(cli() + " view " + body + " --size 3x3 --png " + png.string(), out), 0);
}

}  // namespace
