// Real clients play the exported glb:
// - Blender (Debian's `blender`, headless) imports the file with its own glTF importer
//   (tests/host/stages/blender_import_glb.py); the armature, the action, the shape keys, the colours
//   and the evaluated mesh at three frames must match what we wrote and our runtime's posed body;
// - three.js r111 (Debian's libjs-three, in headless Chromium) loads it with GLTFLoader and plays it
//   with an AnimationMixer (tests/host/stages/threejs_play_glb.html), the same checks.
// A missing client is a failure, not a skip: the file's claim to be engine-ready rests on this test.
#include <gtest/gtest.h>

#include <cstdlib>
#include <algorithm>
#include <fstream>
#include <iterator>
#include <map>
#include <tuple>

#include <nlohmann/json.hpp>

#include "host/stages/export.hpp"
#include "tests/host/stages/export_fixture.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// $ENV_NAME, else `program` on the PATH; empty if neither.
std::string find_program(const char* env_name, const std::string& program) {
  if (const char* b = std::getenv(env_name); b && *b) return b;
  std::string out;
  if (test::run_command("command -v " + program, out) != 0) return {};
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

// Distance between a client's vertex (after matching) and ours, per frame: mean and max.
struct Distance {
  double mean = 0, max = 0;
};

// The built-in body on the smooth walk with the synthetic bulge, written once per process.
struct Exported {
  BodyExport b;
  std::filesystem::path dir, glb;
};
const Exported& exported() {
  static const Exported e = [] {
    Exported x;
    x.dir = test::temp_dir("export-clients");
    ExportRequest r;
    r.body = "builtin";
    r.motion = test::write_export_motion(x.dir);
    r.synthetic_offsets = test::synthetic_bulge;
    x.b = prepare_body_export(r);
    x.glb = x.dir / "walk.glb";
    write_glb(x.glb, x.b.glb);
    return x;
  }();
  return e;
}

const std::vector<size_t> kFrames = {0, 11, 23};

// A client's posed vertices at kFrames (its order: match[i] is our vertex) against our runtime
// (within the chosen K's played-back max + 0.1 mm for a float client) and our player (0.1 mm).
void expect_close(const char* client, const nlohmann::json& frames, const std::vector<size_t>& match) {
  const BodyExport& b = exported().b;
  const auto& chosen = b.report.levels[b.report.chosen];
  for (size_t f : kFrames) {
    const auto pts = frames[std::to_string(f)].get<std::vector<double>>();
    ASSERT_EQ(pts.size(), 3 * match.size());
    const Vertices player = pose_gltf_like(b.glb, f);
    Distance to_runtime, to_player;
    for (size_t i = 0; i < match.size(); ++i) {
      const Eigen::RowVector3d p(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]);
      const double dr = (p - b.runtime[f].row(static_cast<Eigen::Index>(match[i]))).norm();
      const double dp = (p - player.row(static_cast<Eigen::Index>(match[i]))).norm();
      to_runtime.mean += dr / static_cast<double>(match.size());
      to_runtime.max = std::max(to_runtime.max, dr);
      to_player.mean += dp / static_cast<double>(match.size());
      to_player.max = std::max(to_player.max, dp);
    }
    std::cout << client << " frame " << f << ": vs runtime " << to_runtime.mean * 1e3 << " mm mean, "
              << to_runtime.max * 1e3 << " mm max; vs our player " << to_player.mean * 1e3 << " mm mean, "
              << to_player.max * 1e3 << " mm max\n";
    EXPECT_LE(to_runtime.max, chosen.posed_max + 1e-4) << client << " frame " << f;
    EXPECT_LE(to_runtime.mean, 1e-3) << client << " frame " << f;
    EXPECT_LE(to_player.max, 1e-4) << client << " frame " << f;
  }
}

}  // namespace

TEST(ExportClients, BlenderPlaysTheFileAsOurRuntimePosesTheBody) {
  const std::string blender = find_program("CTRLAVATAR_BLENDER", "blender");
  ASSERT_FALSE(blender.empty())
      << "Blender is required for this test (apt-get install blender, or set CTRLAVATAR_BLENDER)";
  const Exported& x = exported();
  const BodyExport& b = x.b;
  ASSERT_TRUE(b.report.met_tolerance) << b.report.summary;
  const auto glb = x.glb, json = x.dir / "blender.json";
  const std::vector<size_t>& frames = kFrames;
  const std::string script = std::string(CTRLAVATAR_SOURCE_DIR) + "/tests/host/stages/blender_import_glb.py";
  std::string cmd = "'" + blender + "' -b --factory-startup --python '" + script + "' -- '" + glb.string() +
                    "' '" + json.string() + "' 30";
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
  for (const auto& name : b.glb.joint_names)
    EXPECT_NE(std::find(bones.begin(), bones.end(), name), bones.end()) << name;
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
    const auto it = ours.find(
        {static_cast<float>(rest[i][0]), static_cast<float>(rest[i][1]), static_cast<float>(rest[i][2])});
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
  std::cout << inexact << " of " << rest.size()
            << " Blender rest vertices not bit-identical to ours; farthest " << worst_match * 1e3 << " mm\n";
  EXPECT_LT(worst_match, 1e-6);

  // The evaluated mesh at three frames (flattened to x y z per vertex).
  nlohmann::json flat;
  for (size_t f : frames) {
    std::vector<double> v;
    for (const auto& p : rep["frames"][std::to_string(f)].get<std::vector<std::array<double, 3>>>())
      v.insert(v.end(), p.begin(), p.end());
    flat[std::to_string(f)] = v;
  }
  expect_close("Blender", flat, match);
}

TEST(ExportClients, ThreeJsPlaysTheFileAsOurRuntimePosesTheBody) {
  const std::string chromium = find_program("CTRLAVATAR_CHROMIUM", "chromium");
  ASSERT_FALSE(chromium.empty()) << "Chromium is required for this test (apt-get install chromium "
                                    "libjs-three, or set CTRLAVATAR_CHROMIUM)";
  ASSERT_TRUE(std::filesystem::exists("/usr/share/javascript/three/examples/js/loaders/GLTFLoader.js"))
      << "apt-get install libjs-three";
  const Exported& x = exported();
  const BodyExport& b = x.b;
  // The page, with the file, the rate and the frames filled in, beside the glb.
  std::ifstream tin(std::string(CTRLAVATAR_SOURCE_DIR) + "/tests/host/stages/threejs_play_glb.html");
  std::string page((std::istreambuf_iterator<char>(tin)), std::istreambuf_iterator<char>());
  const auto fill = [&page](const std::string& key, const std::string& value) {
    page.replace(page.find(key), key.size(), value);
  };
  fill("@GLB@", x.glb.filename().string());
  fill("@FPS@", "30");
  fill("@FRAMES@", "0, 11, 23");
  const auto html = x.dir / "play.html", dom = x.dir / "dom.txt";
  std::ofstream(html) << page;
  std::string log;
  const std::string cmd = "'" + chromium +
                          "' --headless --no-sandbox --disable-gpu --allow-file-access-from-files "
                          "--virtual-time-budget=30000 --dump-dom 'file://" +
                          html.string() + "' > '" + dom.string() + "' 2>/dev/null";
  ASSERT_EQ(test::run_command(cmd, log), 0) << log;
  std::ifstream din(dom);
  const std::string text((std::istreambuf_iterator<char>(din)), std::istreambuf_iterator<char>());
  const size_t open = text.find("<body>"), close = text.rfind("</body>");
  ASSERT_TRUE(open != std::string::npos && close != std::string::npos) << text.substr(0, 500);
  const std::string body = text.substr(open + 6, close - open - 6);
  ASSERT_EQ(body.rfind("{", 0), 0u) << "three.js did not play the file: " << body.substr(0, 500);
  const nlohmann::json rep = nlohmann::json::parse(body);
  EXPECT_EQ(rep["revision"], "111");
  EXPECT_EQ(rep["bones"], 55);
  EXPECT_EQ(rep["bone_names"].get<std::vector<std::string>>(), b.glb.joint_names);
  EXPECT_EQ(rep["morphs"].get<size_t>(), b.glb.morph_count());
  EXPECT_LE(rep["morphs"].get<size_t>(), 8u);      // r111 blends at most 8 at once
  EXPECT_FALSE(rep["morph_normals"].get<bool>());  // with morphed normals it would be 4
  EXPECT_TRUE(rep["colours"].get<bool>());
  EXPECT_EQ(rep["animations"], 1);
  const auto tracks = rep["tracks"].get<std::vector<std::string>>();
  EXPECT_EQ(std::count_if(tracks.begin(), tracks.end(),
                          [](const std::string& t) { return t.find(".quaternion") != std::string::npos; }),
            55);
  EXPECT_EQ(std::count_if(
                tracks.begin(), tracks.end(),
                [](const std::string& t) { return t.find(".morphTargetInfluences") != std::string::npos; }),
            1);
  ASSERT_EQ(rep["vertices"].get<size_t>(), b.glb.vertex_count());
  std::vector<size_t> same(b.glb.vertex_count());  // three.js keeps the file's vertex order
  for (size_t v = 0; v < same.size(); ++v) same[v] = v;
  expect_close("three.js r111", rep["frames"], same);
}

// The baked texture atlas (add_texture_atlas): Blender's importer finds the UVs and the embedded
// image, and the image alone is the material's base colour (no COLOR_0 multiplying it: glTF would
// show the colours squared). A decimated body at rest keeps it quick. The check can fail: the same
// file with COLOR_0 put back imports with the vertex colours mixed into the base colour.
TEST(ExportClients, BlenderImportsTheAtlasTextureAsTheBaseColourAlone) {
  const std::string blender = find_program("CTRLAVATAR_BLENDER", "blender");
  ASSERT_FALSE(blender.empty())
      << "Blender is required for this test (apt-get install blender, or set CTRLAVATAR_BLENDER)";
  const auto dir = test::temp_dir("export-clients-atlas");
  ExportRequest r;
  r.body = "builtin";
  r.max_vertices = 600;
  r.atlas = true;
  BodyExport exported = prepare_body_export(r);
  ASSERT_GT(exported.report.atlas_size, 0);
  ASSERT_EQ(exported.glb.colours.rows(), 0);
  write_glb(dir / "atlas.glb", exported.glb);
  SkinnedMeshExport both = exported.glb;
  both.colours = Eigen::MatrixXd::Constant(static_cast<Eigen::Index>(both.vertex_count()), 3, 0.5);
  write_glb(dir / "atlas_and_colours.glb", both);
  const std::string script = std::string(CTRLAVATAR_SOURCE_DIR) + "/tests/host/stages/blender_import_glb.py";
  auto import = [&](const std::string& name) {
    const auto json = dir / (name + ".json");
    std::string log;
    EXPECT_EQ(test::run_command("'" + blender + "' -b --factory-startup --python '" + script + "' -- '" +
                                    (dir / (name + ".glb")).string() + "' '" + json.string() + "' 30 0 2>&1",
                                log),
              0)
        << log;
    std::ifstream in(json);
    EXPECT_TRUE(in) << "Blender wrote no report:\n" << log;
    return in ? nlohmann::json::parse(in) : nlohmann::json::object();
  };
  const nlohmann::json b = import("atlas");
  ASSERT_EQ(b["image_textures"].size(), 1u) << b.dump();
  EXPECT_EQ(b["image_textures"][0][1][0].get<int>(), exported.report.atlas_size);
  EXPECT_EQ(b["image_textures"][0][1][1].get<int>(), exported.report.atlas_size);
  EXPECT_FALSE(b["uv_layers"].empty());
  EXPECT_EQ(b["bones"], 55);
  EXPECT_TRUE(b["colour_attributes"].empty()) << b["colour_attributes"].dump();
  EXPECT_EQ(b["base_colour_from"], nlohmann::json::array({"TEX_IMAGE"}));
  const nlohmann::json mixed = import("atlas_and_colours");
  ASSERT_EQ(mixed["base_colour_from"].size(), 1u) << mixed.dump();
  EXPECT_NE(mixed["base_colour_from"][0], "TEX_IMAGE") << "the check cannot tell a multiplied base colour";
  EXPECT_FALSE(mixed["colour_attributes"].empty());
}
