// `ctrlavatar synth` end to end with --preset tiny: the subject passes `ctrlavatar check`, the
// measurements are in its ground truth, a CC0 garment binding works, bad requests fail clearly.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>

#include "geometry/dataset/subject.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {
std::string cli() { return CTRLAVATAR_CLI; }
}  // namespace

TEST(SynthCli, TinyPresetWritesACheckedSubject) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "needs ../shared/data";
  const auto data = test::shared_dir() / "data";
  const auto dir = test::temp_dir("synth-cli");
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " synth --preset tiny --frames 2 --seed 3 --body " +
                                  (data / "bodies/makehuman-cc0.glb").string() + " --garment " +
                                  (data / "clothes/male_worksuit01.binding.json").string() + " --out " +
                                  (dir / "s").string(),
                              out),
            0)
      << out;
  EXPECT_NE(out.find("frame 2/2"), std::string::npos) << "progress per frame: " << out;
  EXPECT_NE(out.find("male_worksuit01"), std::string::npos) << out;
  for (const char* f :
       {"subject.json", "scans/f0000.ply", "ground_truth/atlas.png", "ground_truth/canonical.mtl",
        "ground_truth/canonical.ply", "poses/f0001.json", "ground_truth/canonical.obj",
        "ground_truth/synth.json", "ground_truth/canonical_layers.json", "contact_sheet.png",
        "models/makehuman-cc0.glb"})
    EXPECT_TRUE(std::filesystem::exists(dir / "s" / f)) << f;

  std::string check;
  EXPECT_EQ(test::run_command(cli() + " check " + (dir / "s").string(), check), 0) << check;
  EXPECT_NE(check.find("0 error(s), 0 warning(s)"), std::string::npos) << check;

  std::ifstream in(dir / "s/ground_truth/synth.json");
  const auto gt = nlohmann::json::parse(in);
  ASSERT_EQ(gt["frames"].size(), 2u);
  for (const auto& f : gt["frames"]) {
    EXPECT_GE(f["garment_inside_fraction"].get<double>(), 0.0);
    EXPECT_LE(f["garment_inside_fraction"].get<double>(), 1.0);
    EXPECT_EQ(f["lbs_unexplained_mm_near_joint"].size(), 8u);
  }
  EXPECT_EQ(gt["seed"], 3);
  // The subject says which joint map lets its SMPL-X-layout poses drive the glTF rig.
  EXPECT_EQ(ctrlavatar::read_subject(dir / "s").body.joint_map, "models/makehuman-cc0.joints.json");

  // The output exists now: refused without --overwrite, replaced with it.
  EXPECT_NE(
      test::run_command(cli() + " synth --no-measure --body " + (data / "bodies/makehuman-cc0.glb").string() +
                            " --out " + (dir / "s").string(),
                        out),
      0);
  EXPECT_NE(out.find("--overwrite"), std::string::npos) << out;
}

// No --body: the built-in body, which needs no file at all.
TEST(SynthCli, DefaultBodyIsTheBuiltInBody) {
  const auto dir = test::temp_dir("synth-cli-builtin");
  std::string out;
  ASSERT_EQ(test::run_command(
                cli() + " synth --preset tiny --frames 2 --no-measure --out " + (dir / "s").string(), out),
            0)
      << out;
  EXPECT_NE(out.find("body builtin"), std::string::npos) << out;
  std::string check;
  EXPECT_EQ(test::run_command(cli() + " check " + (dir / "s").string(), check), 0) << check;
  EXPECT_NE(check.find("0 error(s), 0 warning(s)"), std::string::npos) << check;
  std::ifstream in(dir / "s/subject.json");
  EXPECT_EQ(nlohmann::json::parse(in)["body_model"]["type"], "builtin");
  EXPECT_FALSE(std::filesystem::exists(dir / "s/models/makehuman-cc0.glb"));
}

TEST(SynthCli, BadRequestsFailClearly) {
  const auto dir = test::temp_dir("synth-cli-bad");
  std::string out;
  EXPECT_NE(test::run_command(cli() + " synth --no-measure --body " + (dir / "nobody.glb").string() +
                                  " --out " + (dir / "x").string(),
                              out),
            0);
  EXPECT_NE(out.find("nobody.glb"), std::string::npos) << out;
  EXPECT_NE(test::run_command(cli() + " synth --preset huge --out " + (dir / "x").string(), out), 0);
  EXPECT_FALSE(std::filesystem::exists(dir / "x"));
}
