// `ctrlavatar eval` end to end on a 2-frame synthetic subject and an avatar trained 2 steps with a
// tiny preset, all through the CLI: exit 0 with the table (every row and part, the posing line),
// metrics.json and a PNG per frame beside it; usage errors exit 2;
// a missing baseline or avatar exit 1 naming what is wrong. (--baseline's row:
// tests/host/stages/eval_test.cpp.)
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>

#include "geometry/avatar/geometry_preset.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"

using namespace ctrlavatar;
namespace fs = std::filesystem;

namespace {
std::string cli() { return CTRLAVATAR_CLI; }

nlohmann::json tiny_preset() { return test::tiny_geometry_preset(2, 2); }
}  // namespace

TEST(EvalCli, TableJsonImagesAndExitCodes) {
  const auto dir = test::temp_dir("eval-cli");
  std::string out;
  ASSERT_EQ(test::run_command(
                cli() + " synth --frames 2 --seed 5 --no-measure --out " + (dir / "subject").string(), out),
            0)
      << out;
  std::ofstream(dir / "tiny.json") << tiny_preset().dump(2);
  ASSERT_EQ(test::run_command(cli() + " train-geometry " + (dir / "subject").string() + " --out " +
                                  (dir / "avatar").string() + " --config " + (dir / "tiny.json").string(),
                              out),
            0)
      << out;

  const std::string eval = cli() + " eval " + (dir / "avatar").string() + " " + (dir / "subject").string();
  const std::string small = " --samples 1000 --volume-samples 5000 --size 240x120";
  ASSERT_EQ(test::run_command(
                eval + " --frames all" + small + " --out " + (dir / "m" / "metrics.json").string(), out),
            0)
      << out;
  std::printf("%s", out.c_str());
  for (const char* s : {"row            part", "avatar         all", "idn_off        all",
                        "oracle         all", "expression_off all", "               hands",
                        "               face", "posing avatar", "posing idn_off", "wrote ", "wrote 2 images"})
    EXPECT_NE(out.find(s), std::string::npos) << s << "\n" << out;
  EXPECT_EQ(out.find("baseline"), std::string::npos);
  const auto j = nlohmann::json::parse(std::ifstream(dir / "m" / "metrics.json"));
  ASSERT_EQ(j["rows"].size(), 4u);
  EXPECT_EQ(j["rows"][2]["name"], "oracle");
  EXPECT_EQ(j["rows"][3]["name"], "expression_off");
  EXPECT_TRUE(fs::exists(dir / "m" / "metrics-images" / "f0000.png"));
  EXPECT_TRUE(fs::exists(dir / "m" / "metrics-images" / "f0001.png"));

  // Usage errors exit 2; errors while running exit 1 and say what is wrong.
  EXPECT_EQ(test::run_command(eval + " --frames every", out), 2) << out;
  EXPECT_EQ(test::run_command(cli() + " eval " + (dir / "avatar").string(), out), 2) << out;
  EXPECT_EQ(test::run_command(eval + " --no-images --images " + (dir / "i").string(), out), 2) << out;
  // The stage's refusals (a missing baseline or avatar) reach the user; a subject without test frames:
  // tests/host/stages/eval_test.cpp.
  EXPECT_EQ(test::run_command(eval + " --frames all --baseline " + (dir / "nothing").string(), out), 1)
      << out;
  EXPECT_NE(out.find((dir / "nothing").string()), std::string::npos) << out;
  EXPECT_EQ(test::run_command(cli() + " eval " + (dir / "missing").string() + " " +
                                  (dir / "subject").string() + " --frames all",
                              out),
            1)
      << out;
  EXPECT_NE(out.find("avatar.json"), std::string::npos) << out;
}
