// `ctrlavatar export` end to end: a decimated built-in body playing a motion, the report on stdout,
// a glb the project's glTF body reader loads; usage errors exit 2, bad inputs exit 1 naming the file.
#include <gtest/gtest.h>

#include "geometry/body/gltf_skin.hpp"
#include "tests/host/stages/export_fixture.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {
std::string cli() { return CTRLAVATAR_CLI; }
}  // namespace

TEST(ExportCli, WritesADecimatedSkinnedGlbAndReportsK) {
  const auto dir = test::temp_dir("export-cli");
  const auto motion = test::write_export_motion(dir, 12);
  const auto out = dir / "body.glb";
  std::string log;
  ASSERT_EQ(test::run_command(cli() + " export builtin --motion '" + motion.string() +
                                  "' --max-vertices 4000 --out '" + out.string() + "' 2>&1",
                              log),
            0)
      << log;
  EXPECT_NE(log.find("(decimated)"), std::string::npos) << log;
  EXPECT_NE(log.find("top-4 weights cost"), std::string::npos) << log;
  EXPECT_NE(log.find("<- chosen"), std::string::npos) << log;
  EXPECT_NE(log.find("wrote " + out.string()), std::string::npos) << log;
  const auto m = geometry::load_gltf_skin(out);
  EXPECT_LE(m.body.vertex_count(), 4000u);
  EXPECT_EQ(m.body.joint_count(), 55u);
  EXPECT_EQ(m.animations.size(), 1u);
  EXPECT_LE(m.body.shape.count(), 8u);
  EXPECT_GE(m.body.shape.count(), 1u);  // the expression needs morphs
}

TEST(ExportCli, UsageAndInputErrors) {
  const auto dir = test::temp_dir("export-cli-bad");
  std::string log;
  EXPECT_EQ(test::run_command(cli() + " export builtin 2>&1", log), 2) << log;  // no --out
  EXPECT_EQ(test::run_command(
                cli() + " export builtin --max-morphs 9 --out '" + (dir / "a.glb").string() + "' 2>&1", log),
            2)
      << log;
  EXPECT_EQ(test::run_command(cli() + " export builtin --motion '" + (dir / "none.json").string() +
                                  "' --out '" + (dir / "a.glb").string() + "' 2>&1",
                              log),
            1);
  EXPECT_NE(log.find("none.json"), std::string::npos) << log;
  EXPECT_FALSE(std::filesystem::exists(dir / "a.glb"));
}
