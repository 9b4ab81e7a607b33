// A real client plays the exported glb: Blender (Debian's `blender`, headless) imports the file with
// its own glTF importer (tests/host/stages/blender_import_glb.py), and the armature, the action,
// the shape keys, the colours and the evaluated mesh at three frames must match what we wrote and
// our runtime's posed body. No Blender is a failure, not a skip: the file's claim to be
// engine-ready rests on this test.
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <map>
#include <tuple>

#include <nlohmann/json.hpp>

#include "host/stages/export.hpp"
#include "tests/host/stages/export_fixture.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// $CTRLAVATAR_BLENDER, else `blender` on the PATH; empty if neither.
std::string find_blender() {
  if (const char* b = std::getenv("CTRLAVATAR_BLENDER"); b && *b) return b;
  std::string out;
  if (test::run_command("command -v blender", out) != 0) return {};
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// Distance between Blender's vertex b (after matching) and ours, per frame: mean and max.
struct Distance {
  double mean = 0, max = 0;
};

}  // namespace

TEST(ExportBlender, BlenderPlaysTheFileAsOurRuntimePosesTheBody) {
  const std::string blender = find_blender();
  ASSERT_FALSE(blender.empty()) << "Blender is required for this test (apt-get install blender, or set CTRLAVATAR_BLENDER)";
  const auto dir = test::temp_dir("export-blender");
  ExportRequest r;
  r.body = "builtin";
  r.motion = test::write_export_motion(dir);
  r.synthetic_offsets = test::synthetic_bulge;
  const BodyExport b = prepare_body_export(r);
  ASSERT_TRUE(b.report.met_tolerance) << b.report.summary;
  const auto glb = dir / "walk.glb", json = dir / "blender.json";
  write_glb(glb, b.glb);
  const std::vector<size_t> frames = {0, 11, 23};
  const std::string script = std::string(CTRLAVATAR_SOURCE_DIR) + "/tests/host/stages/blender_import_glb.py";
  std::string cmd = "'" + blender + "' -b --factory-startup --python '" + script + "' -- '" + glb.string() + "' '" + json.string() + "' 30";
  for (size_t f : frames) cmd += " " + std::to_string(f);
  std::string log;
  ASSERT_EQ(test::run_command(cmd + " 2>&1", log), 0) << log;
  std::ifstream in(json);
  ASSERT_TRUE(in) << "Blender wrote no report:\n" << log;
  const nlohmann::json rep = nlohmann::json::parse(in);

  // The rig, the action, the shape keys, the colours.
  EXPECT_EQ(rep["armatures"], 1);
  EXPECT_EQ(rep["meshes"], 1);
  EXPECT_EQ(rep["bones"], 55);
  const auto bones = rep["bone_names"].get<std::vector<std::string>>();
  for (const auto& name : b.glb.joint_names) EXPECT_NE(std::find(bones.begin(), bones.end(), name), bones.end()) << name;
  EXPECT_FALSE(rep["action"].get<std::string>().empty());
  const auto keys = rep["shape_keys"].get<std::vector<std::string>>();
  ASSERT_EQ(keys.size(), b.glb.morph_count() + 1);  // Basis + one per target
  for (size_t k = 0; k < b.glb.morph_count(); ++k) EXPECT_EQ(keys[k + 1], b.glb.morph_names[k]);
  EXPECT_TRUE(rep["shape_key_action"].get<bool>());
  EXPECT_FALSE(rep["colour_attributes"].empty());

  // Blender may reorder vertices: match its rest positions to ours (the same floats, exactly).
  const auto rest = rep["rest"].get<std::vector<std::array<double, 3>>>();
  ASSERT_EQ(rest.size(), b.glb.vertex_count());
  std::map<std::tuple<float, float, float>, size_t> ours;
  for (size_t v = 0; v < b.glb.vertex_count(); ++v) {
    const auto row = b.glb.vertices.row(static_cast<Eigen::Index>(v));
    ours[{static_cast<float>(row(0)), static_cast<float>(row(1)), static_cast<float>(row(2))}] = v;
  }
  std::vector<size_t> match(rest.size());
  size_t inexact = 0;
  double worst_match = 0;
  for (size_t i = 0; i < rest.size(); ++i) {
    const auto it = ours.find({static_cast<float>(rest[i][0]), static_cast<float>(rest[i][1]), static_cast<float>(rest[i][2])});
    if (it != ours.end()) {
      match[i] = it->second;
      continue;
    }
    // Not bit-identical (Blender rounds some coordinates): the nearest of ours, which must be very near.
    ++inexact;
    const Eigen::RowVector3d q(rest[i][0], rest[i][1], rest[i][2]);
    Eigen::Index arg = 0;
    const double d = (b.glb.vertices.rowwise() - q).rowwise().norm().minCoeff(&arg);
    worst_match = std::max(worst_match, d);
    match[i] = static_cast<size_t>(arg);
  }
  std::cout << inexact << " of " << rest.size() << " Blender rest vertices not bit-identical to ours; farthest " << worst_match * 1e3 << " mm\n";
  EXPECT_LT(worst_match, 1e-6);

  // The evaluated mesh at three frames against our runtime (the stated distance: the chosen K's
  // played-back max plus 0.1 mm for Blender's float evaluation) and against our glTF player.
  const auto& chosen = b.report.levels[b.report.chosen];
  for (size_t f : frames) {
    const auto pts = rep["frames"][std::to_string(f)].get<std::vector<std::array<double, 3>>>();
    ASSERT_EQ(pts.size(), rest.size());
    const Vertices player = pose_gltf_like(b.glb, f);
    Distance to_runtime, to_player;
    for (size_t i = 0; i < pts.size(); ++i) {
      const Eigen::RowVector3d p(pts[i][0], pts[i][1], pts[i][2]);
      const double dr = (p - b.runtime[f].row(static_cast<Eigen::Index>(match[i]))).norm();
      const double dp = (p - player.row(static_cast<Eigen::Index>(match[i]))).norm();
      to_runtime.mean += dr / static_cast<double>(pts.size());
      to_runtime.max = std::max(to_runtime.max, dr);
      to_player.mean += dp / static_cast<double>(pts.size());
      to_player.max = std::max(to_player.max, dp);
    }
    std::cout << "frame " << f << ": Blender vs runtime " << to_runtime.mean * 1e3 << " mm mean, " << to_runtime.max * 1e3
              << " mm max; vs our player " << to_player.mean * 1e3 << " mm mean, " << to_player.max * 1e3 << " mm max\n";
    EXPECT_LE(to_runtime.max, chosen.posed_max + 1e-4) << "frame " << f;
    EXPECT_LE(to_runtime.mean, 1e-3) << "frame " << f;
    EXPECT_LE(to_player.max, 1e-4) << "frame " << f;
  }
}
