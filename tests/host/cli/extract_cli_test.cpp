// `ctrlavatar extract` end to end on a tiny occupancy network (3 → 8 → 1, Softplus β = 10, weights
// set to a rounded octahedron 0.9 − Σ sp(±x_a), saved as a real checkpoint): progress per level, a
// closed genus-0 binary PLY with unit normals, the same bytes on a rerun on one PoCL thread, a box that
// cuts the surface reported once, and bad NETWORK files failing with the file and field named.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>

#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "nn/checkpoint.hpp"
#include "nn/mlp.hpp"
#include "nn/optimizer.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;

namespace {

std::string cli() { return CTRLAVATAR_CLI; }

// Writes config, checkpoint and a NETWORK file with `box`; returns the NETWORK path.
std::filesystem::path write_network(const std::filesystem::path& dir, const nlohmann::json& box,
                                    const std::string& extra = "") {
  auto& ctx = test::context();
  const auto cfg_json = nlohmann::json::parse(
      R"({"input": 3, "output": 1, "hidden": 8, "layers": 1, "activation": {"type": "softplus", "beta": 10}})");
  const auto cfg = nn::MlpConfig::from_json(cfg_json);
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  std::vector<float> w0(24, 0.0f);
  for (int u = 0; u < 6; ++u) w0[3 * u + u / 2] = (u % 2) ? -1.0f : 1.0f;
  w0[18] = 0.3f, w0[19] = 0.2f, w0[20] = -0.1f, w0[21] = -0.2f, w0[22] = 0.1f, w0[23] = 0.4f;
  store.set_values(ctx.queue(), "l0.weight", w0);
  store.set_values(ctx.queue(), "l0.bias", {0, 0, 0, 0, 0, 0, 0.1f, -0.05f});
  store.set_values(ctx.queue(), "l1.weight", {-1, -1, -1, -1, -1, -1, 0.05f, -0.05f});
  store.set_values(ctx.queue(), "l1.bias", {0.9f});
  nn::Adam adam(ctx, store);
  nn::save_checkpoint(ctx, dir / "occ.ckpt", store, adam, cfg.to_json());
  std::ofstream(dir / "occ.json") << cfg.to_json().dump();
  const auto net = dir / "network.json";
  std::ofstream(net) << R"({"config": "occ.json", "checkpoint": "occ.ckpt", "box": )" << box.dump() << extra
                     << "}";
  return net;
}

TEST(ExtractCli, TinyNetworkGivesAClosedMeshWithProgressAndTheSameBytesTwice) {
  const auto dir = test::temp_dir("extract-cli");
  const auto net =
      write_network(dir, nlohmann::json::parse("[[-1, -1, -1], [1, 1, 1]]"), R"(, "margin": 1.8)");
  std::string out;
  const std::string cmd = cli() + " extract " + net.string() + " --resolution 64 --base-resolution 8 --out ";
  ASSERT_EQ(test::run_command(cmd + (dir / "a.ply").string(), out), 0) << out;
  for (const char* line : {"level 8³: 512 cells", "level 16³", "level 32³", "level 64³",
                           "points evaluated (dense: 274625", "wrote "})
    EXPECT_NE(out.find(line), std::string::npos) << line << "\n" << out;
  EXPECT_EQ(out.find("warning"), std::string::npos) << out;
  std::printf("%s", out.c_str());
  const auto mesh = geometry::read_ply(dir / "a.ply");
  ASSERT_GT(mesh.triangle_count(), 100u);
  ASSERT_EQ(mesh.normals.size(), mesh.positions.size());
  geometry::Triangles tris(static_cast<Eigen::Index>(mesh.triangle_count()), 3);
  for (size_t t = 0; t < mesh.triangle_count(); ++t)
    for (int a = 0; a < 3; ++a)
      tris(static_cast<Eigen::Index>(t), a) =
          static_cast<int32_t>(mesh.triangles[3 * t + static_cast<size_t>(a)]);
  const auto topo = geometry::mesh_topology(tris);
  EXPECT_TRUE(topo.closed_manifold());
  EXPECT_EQ(topo.euler_characteristic(), 2);
  for (size_t v = 0; v < mesh.vertex_count(); ++v) {
    const float* n = &mesh.normals[3 * v];
    EXPECT_NEAR(std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]), 1.0f, 1e-5f);
    const float* p = &mesh.positions[3 * v];
    EXPECT_GT(n[0] * p[0] + n[1] * p[1] + n[2] * p[2], 0.0f) << "outward normals of a convex blob around 0";
  }
  // The rerun on one PoCL thread (the first used the default, 2 here): same bytes.
  ASSERT_EQ(test::run_command("POCL_MAX_PTHREAD_COUNT=1 " + cmd + (dir / "b.ply").string(), out), 0) << out;
  auto bytes = [](const std::filesystem::path& p) {
    std::ifstream in(p, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  };
  EXPECT_EQ(bytes(dir / "a.ply"), bytes(dir / "b.ply")) << "reruns give the same bytes, at any thread count";
  EXPECT_FALSE(std::filesystem::exists(dir / "a.ply.tmp"));
}

TEST(ExtractCli, ABoxCuttingTheSurfaceIsClosedAndReportedOnce) {
  const auto dir = test::temp_dir("extract-cli-box");
  const auto net = write_network(dir, nlohmann::json::parse("[[0, -1, -1], [1, 1, 1]]"));
  std::string out;
  ASSERT_EQ(test::run_command(cli() + " extract " + net.string() +
                                  " --resolution 32 --base-resolution 8 --out " + (dir / "m.ply").string(),
                              out),
            0)
      << out;
  const auto first = out.find("reaches the box");
  ASSERT_NE(first, std::string::npos) << out;
  EXPECT_EQ(out.find("reaches the box", first + 1), std::string::npos) << "reported once: " << out;
}

TEST(ExtractCli, BadNetworkFilesNameTheFileAndField) {
  const auto dir = test::temp_dir("extract-cli-bad");
  std::string out;
  const auto net =
      write_network(dir, nlohmann::json::parse("[[-1, -1, -1], [1, 1, 1]]"), R"(, "treshold": 0.5)");
  EXPECT_NE(test::run_command(cli() + " extract " + net.string() + " --out " + (dir / "m.ply").string(), out),
            0);
  EXPECT_NE(out.find("network.json: treshold: unknown key"), std::string::npos) << out;
  const auto flat = write_network(dir, nlohmann::json::parse("[[-1, -1, -1], [1, -1, 1]]"));
  EXPECT_NE(
      test::run_command(cli() + " extract " + flat.string() + " --out " + (dir / "m.ply").string(), out), 0);
  EXPECT_NE(out.find("network.json: box:"), std::string::npos) << out;
  // All outside: a box away from the blob.
  const auto empty = write_network(dir, nlohmann::json::parse("[[2, 2, 2], [3, 3, 3]]"));
  EXPECT_NE(
      test::run_command(
          cli() + " extract " + empty.string() + " --resolution 32 --out " + (dir / "m.ply").string(), out),
      0);
  EXPECT_NE(out.find("no surface: 35937 value(s) evaluated"), std::string::npos) << out;
  EXPECT_NE(
      test::run_command(
          cli() + " extract " + net.string() + " --resolution 48 --out " + (dir / "m.ply").string(), out),
      0);
  EXPECT_NE(out.find("resolution 48 is not base_resolution 32 times a power of two"), std::string::npos)
      << out;
  EXPECT_FALSE(std::filesystem::exists(dir / "m.ply"));
}

}  // namespace
