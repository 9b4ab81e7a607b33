// Hostile files and models: nesting 10⁵ deep and cycles are refused by a named LoadError, never
// by a stack overflow or a quadratic walk. The files are generated here, in a temporary folder.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <functional>
#include <string>

#include "geometry/body/body_model.hpp"
#include "geometry/body/bvh.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/pose_io.hpp"
#include "geometry/io/load_error.hpp"

using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

namespace {

constexpr size_t kDeep =
    100000;  // 10⁵ levels: far beyond every limit, and beyond the stack if walked recursively

fs::path temp_dir() {
  const fs::path d = fs::temp_directory_path() / ("ctrlavatar-hostile-" + std::to_string(::getpid()));
  fs::create_directories(d);
  return d;
}

struct RemoveTempDir {
  ~RemoveTempDir() {
    std::error_code ec;
    fs::remove_all(fs::temp_directory_path() / ("ctrlavatar-hostile-" + std::to_string(::getpid())), ec);
  }
} remove_temp_dir;

fs::path write(const std::string& name, const std::string& text) {
  const fs::path p = temp_dir() / name;
  std::ofstream(p, std::ios::binary) << text;
  return p;
}

// The LoadError message of `f`, or "" when it did not throw one.
template <class F>
std::string load_error_of(F&& f) {
  try {
    f();
  } catch (const LoadError& e) {
    return e.what();
  }
  return "";
}

std::string nested_bvh(size_t depth) {
  std::string s = "HIERARCHY\nROOT j0\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Yrotation Zrotation\n";
  for (size_t i = 1; i < depth; ++i) s += "JOINT j" + std::to_string(i) + "\n{\nOFFSET 0 1 0\n";
  s += "End Site\n{\nOFFSET 0 1 0\n}\n";
  for (size_t i = 0; i < depth; ++i) s += "}\n";
  return s + "MOTION\nFrames: 1\nFrame Time: 0.04\n0 0 0\n";
}

BodyModel chain_model(size_t n) {
  BodyModel m;
  m.source = "chain.model";
  m.joints.resize(n);
  for (size_t j = 0; j < n; ++j) {
    m.joints[j].name = "j" + std::to_string(j);
    m.joints[j].parent = static_cast<int>(j) - 1;
  }
  m.template_vertices = Vertices::Zero(1, 3);
  m.weights.offsets = {0, 1};
  m.weights.joints = {0};
  m.weights.weights = {1.0};
  return m;
}

// A glTF whose nodes are a chain (or a ring) and whose skin lists the first node.
std::string gltf_nodes(size_t n, bool ring) {
  std::string s = R"({"asset":{"version":"2.0"},"skins":[{"joints":[0]}],"nodes":[)";
  for (size_t i = 0; i < n; ++i) {
    s += i ? "," : "";
    if (i + 1 < n)
      s += R"({"name":"n)" + std::to_string(i) + R"(","children":[)" + std::to_string(i + 1) + "]}";
    else
      s += ring ? R"({"children":[0]})" : "{}";
  }
  return s + "]}";
}

}  // namespace

TEST(HostileBvh, HierarchyNested1e5DeepIsRefusedByName) {
  const fs::path p = write("deep.bvh", nested_bvh(kDeep));
  EXPECT_GT(fs::file_size(p), 1'000'000u);  // the issue's 1 MB file and more
  const std::string e = load_error_of([&] { read_bvh(p); });
  EXPECT_NE(e.find("nests deeper than 1024 joints"), std::string::npos) << e;
  EXPECT_NE(e.find("deep.bvh"), std::string::npos) << e;
}

TEST(HostileBvh, DeepButLegalHierarchyStillLoads) {
  // 1000 joints + an end site: inside the limit, read without recursion, parents before children.
  const BvhMotion m = read_bvh(write("legal.bvh", nested_bvh(1000)));
  ASSERT_EQ(m.joints.size(), 1001u);
  for (size_t j = 1; j < m.joints.size(); ++j) EXPECT_EQ(m.joints[j].parent, static_cast<int>(j) - 1);
  EXPECT_TRUE(m.joints.back().end_site);
  EXPECT_EQ(m.channel_count, 3u);
  const auto w = m.world_matrices(0);
  EXPECT_NEAR(w.back()(1, 3), 1000.0, 1e-9);
}

TEST(HostileBvh, UnbalancedBracesAreStillNamed) {
  std::string s = nested_bvh(3);
  s.erase(s.rfind("}\n"), 2);  // one closing brace missing: MOTION is read where '}' belongs
  const std::string e = load_error_of([&] { read_bvh(write("unbalanced.bvh", s)); });
  EXPECT_NE(e.find("unexpected 'MOTION'"), std::string::npos) << e;
}

TEST(HostileSkeleton, ChainOf1e5JointsIsRefusedQuickly) {
  const BodyModel m = chain_model(kDeep);
  const auto t0 = std::chrono::steady_clock::now();
  std::string e = load_error_of([&] { m.validate(); });
  EXPECT_NE(e.find("deeper than 1024 joints"), std::string::npos) << e;
  e = load_error_of([&] { parents_first_order(m); });
  EXPECT_NE(e.find("deeper than 1024 joints"), std::string::npos) << e;
  // Linear, not quadratic, in the joints: 10⁵ joints take milliseconds (10¹⁰ steps would take minutes).
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
}

TEST(HostileSkeleton, CyclesAreRefusedByJoint) {
  BodyModel m = chain_model(kDeep);
  m.joints[0].parent = static_cast<int>(kDeep) - 1;  // a ring of 10⁵ joints, no root
  std::string e = load_error_of([&] { m.validate(); });
  EXPECT_NE(e.find("form a cycle"), std::string::npos) << e;
  EXPECT_NE(e.find("chain.model: joint "), std::string::npos) << e;
  e = load_error_of([&] { parents_first_order(m); });
  EXPECT_NE(e.find("form a cycle"), std::string::npos) << e;

  BodyModel small = chain_model(4);
  small.joints[1].parent = 3;  // 1 → 3 → 2 → 1, below the root 0
  e = load_error_of([&] { small.validate(); });
  EXPECT_NE(e.find("form a cycle"), std::string::npos) << e;
  small.joints[1].parent = 1;
  e = load_error_of([&] { small.validate(); });
  EXPECT_NE(e.find("its own parent"), std::string::npos) << e;
}

TEST(HostileSkeleton, DepthsOfALegalTree) {
  BodyModel m = chain_model(5);
  m.joints[4].parent = 0;  // listed out of chain order is fine
  m.joints[2].parent = 3;
  m.joints[3].parent = 1;
  const auto d = m.joint_depths();
  EXPECT_EQ(d, (std::vector<size_t>{1, 2, 4, 3, 2}));
  const auto order = parents_first_order(m);
  ASSERT_EQ(order.size(), 5u);
  std::vector<size_t> at(5);
  for (size_t k = 0; k < order.size(); ++k) at[static_cast<size_t>(order[k])] = k;
  for (size_t j = 1; j < 5; ++j) EXPECT_LT(at[static_cast<size_t>(m.joints[j].parent)], at[j]);
}

TEST(HostileGltf, NodeChain1e5DeepIsRefusedByName) {
  const std::string e = load_error_of([&] { load_gltf_skin(write("chain.gltf", gltf_nodes(kDeep, false))); });
  EXPECT_NE(e.find("deeper than 1024 levels"), std::string::npos) << e;
  EXPECT_NE(e.find("chain.gltf: nodes["), std::string::npos) << e;
}

TEST(HostileGltf, NodeCyclesAreRefusedByName) {
  // A ring of 10⁵ nodes (each has one parent, none is a root), a 2-cycle and a self-loop.
  std::string e = load_error_of([&] { load_gltf_skin(write("ring.gltf", gltf_nodes(kDeep, true))); });
  EXPECT_NE(e.find("has a cycle"), std::string::npos) << e;
  e = load_error_of([&] { load_gltf_skin(write("ring2.gltf", gltf_nodes(2, true))); });
  EXPECT_NE(e.find("has a cycle"), std::string::npos) << e;
  e = load_error_of([&] {
    load_gltf_skin(write(
        "self.gltf", R"({"asset":{"version":"2.0"},"skins":[{"joints":[0]}],"nodes":[{"children":[0]}]})"));
  });
  EXPECT_NE(e.find("its own child"), std::string::npos) << e;
}

TEST(HostileJson, DeeplyNestedJsonIsRefusedBeforeParsing) {
  const std::string deep = std::string(kDeep, '[') + std::string(kDeep, ']');
  const std::string deep_obj = R"({"joints": {"a": )" + deep + "}}";
  for (const auto& [name, read] : std::vector<std::pair<std::string, std::function<void(const fs::path&)>>>{
           {"pose.json", [](const fs::path& p) { read_generic_pose_json(p); }},
           {"motion.json", [](const fs::path& p) { read_smplx_motion(p); }},
           {"map.json", [](const fs::path& p) { read_smplx_joint_map(p); }},
           {"extras.gltf", [](const fs::path& p) { load_gltf_skin(p); }}}) {
    const std::string text =
        name == "extras.gltf" ? R"({"asset":{"version":"2.0"},"extras":)" + deep + "}" : deep_obj;
    const std::string e = load_error_of([&] { read(write(name, text)); });
    EXPECT_NE(e.find("JSON nests deeper than 512 levels"), std::string::npos) << name << ": " << e;
    EXPECT_NE(e.find(name + ": line 1"), std::string::npos) << name << ": " << e;
  }
}
