// The texture stage (host/stages/train_texture.hpp) on a tiny synthetic subject and a tiny avatar
// trained here: presets parse and refuse bad keys; a full run writes the field, the coloured
// canonical mesh, renders and metrics (the loss falls, ours beats a constant grey); the lbs-only
// run lands beside it in metrics.json; --resume gives the same checkpoint bytes as an
// uninterrupted run; an injected NaN stops the run naming the step.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>
#include <tuple>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/frame_posing.hpp"
#include "geometry/avatar/geometry_preset.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "host/stages/train_texture.hpp"
#include "render/texture_step.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"
#include "tests/support/tiny_texture_preset.hpp"

namespace {
using namespace ctrlavatar;
namespace fs = std::filesystem;
using nlohmann::json;

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// tests/host/stages/train_geometry_test.cpp's tiny geometry preset.
json tiny_geometry_preset() { return test::tiny_geometry_preset(6, 2); }

std::vector<json> loss_lines(const fs::path& file) {
  std::ifstream in(file);
  std::vector<json> lines;
  std::string line;
  while (std::getline(in, line)) lines.push_back(json::parse(line));
  return lines;
}

class TrainTexture : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test::temp_dir("train-texture"));
    SynthRequest s;
    s.frames = 2;
    s.seed = 5;
    s.out = *dir_ / "subject";
    std::ostringstream log;
    synthesize(s, nullptr, log);
    std::ofstream(*dir_ / "geometry.json") << tiny_geometry_preset().dump(2);
    std::ofstream(*dir_ / "texture.json") << test::tiny_texture_preset().dump(2);
    geometry::TrainGeometryRequest g;
    g.dataset = *dir_ / "subject";
    g.out = *dir_ / "avatar";
    g.config = *dir_ / "geometry.json";
    g.finish = true;
    geometry::train_geometry(test::context(), g, log);
  }
  static void TearDownTestSuite() { delete dir_; }

  // A fresh copy of the avatar, so each test has its own texture/.
  static fs::path avatar_copy(const std::string& name) {
    const fs::path to = *dir_ / name;
    fs::copy(*dir_ / "avatar", to, fs::copy_options::recursive);
    return to;
  }
  static render::TrainTextureRequest request(const fs::path& avatar) {
    render::TrainTextureRequest r;
    r.dataset = *dir_ / "subject";
    r.avatar = avatar;
    r.config = *dir_ / "texture.json";
    return r;
  }
  static fs::path* dir_;
};
fs::path* TrainTexture::dir_ = nullptr;

TEST(TexturePresets, ShippedPresetsParseRoundTripAndRefuseBadKeys) {
  ASSERT_EQ(render::texture_preset_names(), (std::vector<std::string>{"cpu", "paper"}));
  for (const auto& name : render::texture_preset_names()) {
    const render::TexturePreset p = render::texture_preset(name);
    EXPECT_EQ(p.name, name);
    EXPECT_EQ(render::TexturePreset::from_json(p.to_json(), "round trip").hash(), p.hash());
  }
  const render::TexturePreset paper = render::texture_preset("paper");
  EXPECT_EQ(paper.resolution, 800);
  EXPECT_EQ(paper.scale, 1.0);
  EXPECT_EQ(render::texture_schedule(3, paper.scale).size(), 200u + 500u * 3u);
  EXPECT_NE(render::texture_preset("cpu").hash(), paper.hash());

  json j = render::texture_preset("cpu").to_json();
  j["resolutoin"] = 3;
  test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json", "resolutoin",
                          "unknown key");
  j = render::texture_preset("cpu").to_json();
  j.erase("scale");
  test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json", "scale",
                          "missing");
  j = render::texture_preset("cpu").to_json();
  j["network"]["output"] = 4;
  test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json", "network",
                          "");
  EXPECT_THROW(render::texture_preset("gpu"), std::invalid_argument);

  // The optional warm start: written only when on (the paper preset has none, its hash unchanged).
  EXPECT_FALSE(paper.to_json().contains("warm_start"));
  const render::TexturePreset cpu = render::texture_preset("cpu");
  EXPECT_GT(cpu.warm_start_steps, 0u);
  ASSERT_TRUE(cpu.to_json().contains("warm_start"));
  for (const auto& [key, value, problem] :
       std::vector<std::tuple<std::string, json, std::string>>{{"steps", -5, "must be a number"},
                                                               {"steps", 2.5, "whole number"},
                                                               {"batch", 0, "must be a number"},
                                                               {"max_distance", "x", "must be a number"},
                                                               {"max_distance", 1e30, "must be a number"},
                                                               {"stpes", 3, "unknown key"}}) {
    j = cpu.to_json();
    j["warm_start"][key] = value;
    test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json",
                            "warm_start." + key, problem);
  }
  j = cpu.to_json();
  j["warm_start"].erase("batch");
  test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json",
                          "warm_start.batch", "missing");
  j = cpu.to_json();
  j["warm_start"] = 300;
  test::expect_load_error([&] { render::TexturePreset::from_json(j, "bad.json"); }, "bad.json", "warm_start",
                          "must be an object");
}

TEST_F(TrainTexture, AFullRunWritesColoursMetricsAndRendersAndBeatsGrey) {
  auto& ctx = test::context();
  const fs::path avatar = avatar_copy("full");
  std::ostringstream log;
  const auto report = render::train_texture(ctx, request(avatar), log);
  ASSERT_TRUE(report.complete) << log.str();
  ASSERT_TRUE(report.ours && report.nearest && report.grey);

  // The field, its record, the coloured canonical mesh and the renders.
  const json manifest = json::parse(bytes_of(avatar / "texture" / "texture.json"));
  EXPECT_EQ(manifest["mode"], "idn");
  EXPECT_EQ(manifest["training"]["steps_done"], report.steps);
  EXPECT_TRUE(fs::exists(avatar / "texture" / manifest["training"]["checkpoint"].get<std::string>()));
  EXPECT_EQ(manifest["preset_hash"], render::load_texture_preset(*dir_ / "texture.json").hash());
  const geometry::TriangleMesh coloured = geometry::read_ply(avatar / "canonical_colors.ply");
  const geometry::LoadedAvatar loaded = geometry::load_avatar(ctx, avatar, true);
  EXPECT_EQ(coloured.vertex_count(), loaded.canonical.vertex_count());
  ASSERT_EQ(coloured.colors.size(), 3 * coloured.vertex_count());
  EXPECT_EQ(coloured.triangles, loaded.canonical.triangles);
  size_t renders = 0;
  for (const auto& e : fs::directory_iterator(avatar / "texture" / "renders"))
    renders += e.path().extension() == ".png";
  EXPECT_EQ(renders, 4 * report.ours->frames.size());

  // metrics.json: ours and both baselines, per frame and view, finite.
  const json m = json::parse(bytes_of(avatar / "texture" / "metrics.json"));
  for (const char* key : {"ours", "nearest_scan_baseline", "grey"}) {
    ASSERT_TRUE(m.contains(key)) << key;
    EXPECT_TRUE(std::isfinite(m[key]["psnr"].get<double>())) << key;
    EXPECT_GT(m[key]["ssim"].get<double>(), 0.0) << key;
    ASSERT_GE(m[key]["frames"].size(), 1u);
    EXPECT_EQ(m[key]["frames"][0]["views"].size(), 4u);
  }
  EXPECT_FALSE(m.contains("ours_lbs_only"));
  EXPECT_GT(report.ours->psnr, report.grey->psnr + 1.0) << log.str();
  // The acceptance, here on the tiny fixture: ours beats the nearest-scan-vertex baseline.
  EXPECT_GT(report.ours->psnr, report.nearest->psnr) << log.str();
  EXPECT_GT(report.ours->ssim, report.nearest->ssim) << log.str();

  // The loss falls: frame 0's last step below its first.
  const auto lines = loss_lines(avatar / "texture" / "loss.jsonl");
  ASSERT_EQ(lines.size(), report.steps);
  double last0 = 0;
  for (const auto& l : lines)
    if (l["frame"] == lines.front()["frame"]) last0 = l["total"].get<double>();
  EXPECT_LT(last0, 0.9 * lines.front()["total"].get<double>());

  // The reference's way (LBS only) lands beside it.
  render::TrainTextureRequest lbs = request(avatar);
  lbs.lbs_only = true;
  const auto lbs_report = render::train_texture(ctx, lbs, log);
  ASSERT_TRUE(lbs_report.ours);
  EXPECT_TRUE(fs::exists(avatar / "texture" / "lbs-only" / "texture.json"));
  EXPECT_TRUE(fs::exists(avatar / "texture" / "lbs-only" / "canonical_colors.ply"));
  const json m2 = json::parse(bytes_of(avatar / "texture" / "metrics.json"));
  EXPECT_TRUE(m2.contains("ours") && m2.contains("ours_lbs_only"));
  EXPECT_EQ(m2["ours"]["psnr"], m["ours"]["psnr"]);
  std::printf("ours %.2f dB (lbs-only %.2f), nearest %.2f, grey %.2f; %.3f s/step\n", report.ours->psnr,
              lbs_report.ours->psnr, report.nearest->psnr, report.grey->psnr, report.seconds_per_step);

  // A second run without --resume or --force is refused.
  EXPECT_THROW(render::train_texture(ctx, request(avatar), log), std::runtime_error);
}

TEST_F(TrainTexture, ResumeGivesTheSameCheckpointBytes) {
  auto& ctx = test::context();
  std::ostringstream log;
  const fs::path whole = avatar_copy("whole"), halves = avatar_copy("halves");
  render::TrainTextureRequest a = request(whole);
  a.finish = false;
  const auto ra = render::train_texture(ctx, a, log);
  ASSERT_TRUE(ra.complete);
  render::TrainTextureRequest b = request(halves);
  b.finish = false;
  b.stop_after = ra.steps / 2;
  const auto rb = render::train_texture(ctx, b, log);
  EXPECT_FALSE(rb.complete);
  EXPECT_EQ(rb.steps_done, ra.steps / 2);
  b.stop_after = 0;
  b.resume = true;
  const auto rc = render::train_texture(ctx, b, log);
  ASSERT_TRUE(rc.complete) << log.str();
  EXPECT_EQ(rc.steps_this_run, ra.steps - ra.steps / 2);
  const json ja = json::parse(bytes_of(whole / "texture" / "texture.json"));
  const json jb = json::parse(bytes_of(halves / "texture" / "texture.json"));
  const std::string ckpt = ja["training"]["checkpoint"].get<std::string>();
  EXPECT_EQ(ckpt, jb["training"]["checkpoint"].get<std::string>());
  const std::string bytes_a = bytes_of(whole / "texture" / ckpt),
                    bytes_b = bytes_of(halves / "texture" / ckpt);
  ASSERT_FALSE(bytes_a.empty());
  EXPECT_TRUE(bytes_a == bytes_b) << "the resumed run's parameters differ";
  EXPECT_EQ(loss_lines(whole / "texture" / "loss.jsonl").size(),
            loss_lines(halves / "texture" / "loss.jsonl").size());
}

TEST_F(TrainTexture, ANanStopsTheRunNamingTheStep) {
  auto& ctx = test::context();
  std::ostringstream log;
  const fs::path avatar = avatar_copy("nan");
  render::TrainTextureRequest r = request(avatar);
  r.inject_nan_at = 4;
  try {
    render::train_texture(ctx, r, log);
    FAIL() << "a NaN parameter did not stop the run";
  } catch (const render::NonFiniteTextureLoss& e) {
    EXPECT_NE(std::string(e.what()).find("step 4"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("checkpoints/step-0000003.ckpt"), std::string::npos) << e.what();
  }
  // The last good checkpoint is still named and loads.
  const json j = json::parse(bytes_of(avatar / "texture" / "texture.json"));
  EXPECT_EQ(j["training"]["steps_done"], 3);
}

}  // namespace

namespace {

// The per-frame posing of geometry/avatar/frame_posing.hpp: the canonical pose's bones are the
// identity, so LBS only gives x_o back (the weights sum to 1); in a training pose the LBS-only path
// (no delta) and the IDN path differ, by less than the IDN's reach (0.1 · |f_delta|, a few cm).
TEST_F(TrainTexture, LbsOnlyPosingIsTheIdnPathWithoutTheDelta) {
  auto& ctx = test::context();
  geometry::LoadedAvatar a = geometry::load_avatar(ctx, *dir_ / "avatar", true);
  const geometry::TrainingSubject s = geometry::prepare_training_subject(*dir_ / "subject");
  geometry::AvatarPoser poser(ctx);
  const auto& x_o = a.canonical.positions;
  const auto rest =
      geometry::pose_canonical_mesh(ctx, *a.model, poser, a.body, x_o, a.body.canonical_pose, true);
  ASSERT_EQ(rest.size(), x_o.size());
  double rest_err = 0;
  for (size_t i = 0; i < x_o.size(); ++i) rest_err = std::max(rest_err, double(std::abs(rest[i] - x_o[i])));
  EXPECT_LT(rest_err, 1e-5);

  const auto& pose = s.train.front().pose;
  const auto lbs = geometry::pose_canonical_mesh(ctx, *a.model, poser, a.body, x_o, pose, true);
  geometry::PosingReport report;
  const auto idn = geometry::pose_canonical_mesh(ctx, *a.model, poser, a.body, x_o, pose, false, &report);
  EXPECT_EQ(report.vertices, x_o.size() / 3);
  double max_d = 0;
  for (size_t i = 0; i < lbs.size() / 3; ++i) {
    double d2 = 0;
    for (int k = 0; k < 3; ++k) d2 += std::pow(double(lbs[3 * i + size_t(k)]) - idn[3 * i + size_t(k)], 2);
    max_d = std::max(max_d, std::sqrt(d2));
  }
  EXPECT_GT(max_d, 1e-5) << "the IDN changed nothing";
  EXPECT_LT(max_d, 0.2);
  // The condition is the one training used: body pose / π, then the expression.
  const auto c = geometry::frame_condition(pose);
  ASSERT_EQ(c.size(), geometry::kConditionWidth);
  EXPECT_FLOAT_EQ(c[4], float(pose.body(1, 1) / M_PI));
}

}  // namespace
