// `ctrlavatar compare` end to end: two sphere PLYs 1 cm apart give CD 10 mm in the table and the
// JSON, reruns write the same JSON, and bad files fail naming the file.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>

#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/analytic_meshes.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {
std::string cli() { return CTRLAVATAR_CLI; }
std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}
}  // namespace

TEST(CompareCli, SpheresOneCentimetreApart) {
  const auto dir = test::temp_dir("compare-cli");
  geometry::write_ply(dir / "a.ply", geometry::uv_sphere(1.0, 32, 64));
  geometry::write_ply(dir / "b.ply", geometry::uv_sphere(1.01, 32, 64));
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / "b.ply").string() +
                                  " --samples 4000 --volume-samples 20000 --out " + (dir / "m.json").string(),
                              out),
            0)
      << out;
  EXPECT_NE(out.find("CD-MAX"), std::string::npos) << out;
  EXPECT_NE(out.find("wrote"), std::string::npos) << out;
  std::ifstream in(dir / "m.json");
  const auto j = nlohmann::json::parse(in);
  EXPECT_EQ(j["format"], "ctrlavatar-metrics");
  EXPECT_EQ(j["samples"], 4000);
  EXPECT_NEAR(j["regions"]["all"]["cd_mm"].get<double>(), 10.0, 0.1);
  EXPECT_NEAR(j["regions"]["all"]["nc"].get<double>(), 1.0, 1e-3);
  // Nested spheres: the volume IoU is the volume ratio (1/1.01)³ ≈ 0.971 (1% for the sampling).
  EXPECT_NEAR(j["volume_iou"].get<double>(), 1 / (1.01 * 1.01 * 1.01), 0.01);
  EXPECT_GT(j["bbox_iou"].get<double>(), 0.96);
  const std::string first = slurp(dir / "m.json");
  ASSERT_EQ(test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / "b.ply").string() +
                                  " --samples 4000 --volume-samples 20000 --out " + (dir / "m.json").string(),
                              out),
            0)
      << out;
  EXPECT_EQ(slurp(dir / "m.json"), first) << "reruns write the same bytes";
}

TEST(CompareCli, BadFilesNameTheFile) {
  const auto dir = test::temp_dir("compare-cli-bad");
  geometry::write_ply(dir / "a.ply", geometry::uv_sphere(1.0, 8, 16));
  std::ofstream(dir / "broken.ply") << "ply\nformat ascii 1.0\nelement vertex 3\n";
  std::ofstream(dir / "flat.obj") << "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n";
  std::ofstream(dir / "mesh.stl") << "solid x\n";
  for (const char* bad : {"missing.ply", "broken.ply", "flat.obj", "mesh.stl"}) {
    std::string out;
    EXPECT_NE(test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / bad).string() + " --out " + (dir / "m.json").string(), out), 0)
        << bad;
    EXPECT_NE(out.find(bad), std::string::npos) << bad << ": " << out;
    EXPECT_FALSE(std::filesystem::exists(dir / "m.json")) << bad;
  }
}
