// `ctrlavatar compare` end to end: two sphere PLYs 1 cm apart give CD 10 mm in the table and the
// JSON, reruns write the same JSON, and bad files fail naming the file.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <fstream>
#include <sstream>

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
// A 1-D uint8 .npy (format 1.0).
void write_labels(const std::filesystem::path& p, const std::vector<uint8_t>& labels) {
  std::string header =
      "{'descr': '|u1', 'fortran_order': False, 'shape': (" + std::to_string(labels.size()) + ",), }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::ofstream out(p, std::ios::binary);
  out << "\x93NUMPY" << char(1) << char(0) << char(header.size() & 0xff) << char(header.size() >> 8)
      << header;
  out.write(reinterpret_cast<const char*>(labels.data()), static_cast<std::streamsize>(labels.size()));
}
}  // namespace

TEST(CompareCli, SpheresOneCentimetreApart) {
  const auto dir = test::temp_dir("compare-cli");
  geometry::write_ply(dir / "a.ply", geometry::uv_sphere(1.0, 32, 64));
  geometry::write_ply(dir / "b.ply", geometry::uv_sphere(1.01, 32, 64));
  std::string out;
  ASSERT_EQ(
      test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / "b.ply").string() +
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
  ASSERT_EQ(
      test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / "b.ply").string() +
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
    EXPECT_NE(test::run_command(cli() + " compare " + (dir / "a.ply").string() + " " + (dir / bad).string() +
                                    " --out " + (dir / "m.json").string(),
                                out),
              0)
        << bad;
    EXPECT_NE(out.find(bad), std::string::npos) << bad << ": " << out;
    EXPECT_FALSE(std::filesystem::exists(dir / "m.json")) << bad;
  }
}

// Labels on A only: its top (z > 0.8, "face") is 1 cm out on B, the rest identical, so the face row's
// CD is the gap's share and larger than the whole's; no vertex is a hand, so there is no hands row.
TEST(CompareCli, LabelsGiveRegionRows) {
  const auto dir = test::temp_dir("compare-cli-labels");
  const auto a = geometry::uv_sphere(1.0, 32, 64);
  auto b = a;
  std::vector<uint8_t> labels(a.vertex_count(), 0);
  for (size_t v = 0; v < a.vertex_count(); ++v)
    if (a.positions[3 * v + 2] > 0.8f) {
      labels[v] = 1;
      for (int k = 0; k < 3; ++k) b.positions[3 * v + size_t(k)] *= 1.01f;
    }
  geometry::write_ply(dir / "a.ply", a);
  {
    std::ofstream obj(dir / "b.obj");
    for (size_t v = 0; v < b.vertex_count(); ++v)
      obj << "v " << b.positions[3 * v] << ' ' << b.positions[3 * v + 1] << ' ' << b.positions[3 * v + 2]
          << '\n';
    for (size_t f = 0; f < b.triangle_count(); ++f)
      obj << "f " << b.triangles[3 * f] + 1 << ' ' << b.triangles[3 * f + 1] + 1 << ' '
          << b.triangles[3 * f + 2] + 1 << '\n';
  }
  write_labels(dir / "a_labels.npy", labels);
  write_labels(dir / "short.npy", std::vector<uint8_t>(10, 0));
  const std::string meshes = " compare " + (dir / "a.ply").string() + " " + (dir / "b.obj").string() +
                             " --samples 4000 --volume-samples 0";
  std::string out;
  ASSERT_EQ(test::run_command(cli() + meshes + " --labels-a " + (dir / "a_labels.npy").string() + " --out " +
                                  (dir / "m.json").string(),
                              out),
            0)
      << out;
  EXPECT_NE(out.find("face"), std::string::npos) << out;
  std::ifstream in(dir / "m.json");
  const auto j = nlohmann::json::parse(in);
  ASSERT_TRUE(j["regions"].contains("face")) << j.dump();
  EXPECT_FALSE(j["regions"].contains("hands"));
  EXPECT_GT(j["regions"]["face"]["cd_mm"].get<double>(), 3 * j["regions"]["all"]["cd_mm"].get<double>());
  EXPECT_GT(j["regions"]["face"]["cd_max_mm"].get<double>(), 9.0);
  EXPECT_TRUE(j["volume_iou"].is_null()) << "--volume-samples 0 skips it";
  EXPECT_NE(test::run_command(cli() + meshes + " --labels-a " + (dir / "short.npy").string(), out), 0);
  EXPECT_NE(out.find("short.npy"), std::string::npos) << out;
}
