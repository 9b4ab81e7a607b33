// The demo stage on a tiny subject with a tiny geometry preset: every part lands in one folder with
// its report, timings and device facts; an avatar that misses the accuracy threshold fails the demo
// by name (an honest failure); a second run reuses what the first finished.
#include <gtest/gtest.h>

#include <fstream>
#include <iterator>
#include <string>

#include <nlohmann/json.hpp>

#include "geometry/avatar/geometry_preset.hpp"
#include "host/stages/demo.hpp"
#include "host/stages/train_texture.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"
#include "tests/support/tiny_texture_preset.hpp"

namespace {
using namespace ctrlavatar;
namespace fs = std::filesystem;

TEST(Demo, RunsThePipelineIntoOneFolderFailsHonestlyAndResumes) {
  auto& ctx = test::context();
  const fs::path dir = test::temp_dir("demo");
  nlohmann::json p = test::tiny_geometry_preset(3, 3);
  p["name"] = "test-demo";
  std::ofstream(dir / "tiny.json") << p.dump();

  nlohmann::json t = test::tiny_texture_preset(0.01);
  t["name"] = "test-demo";
  std::ofstream(dir / "texture.json") << t.dump();

  DemoRequest r;
  r.out = dir / "demo";
  r.texture_config = dir / "texture.json";
  r.motion_frames = 3;
  r.smplx_frames = 3;
  r.synth_preset = "tiny";
  r.geometry_config = dir / "tiny.json";
  std::ostringstream log;
  const DemoReport first = run_demo(ctx, r, log);
  for (const char* f :
       {"subject/subject.json", "avatar/avatar.json", "avatar/canonical.ply", "avatar/loss.png",
        "eval/metrics.json", "avatar/canonical_colors.ply", "export/avatar.glb",
        "animation_smplx/smplx_poses.json", "animation_smplx/animate.json", "report.html", "report.md",
        "timings.json", "device.json"})
    EXPECT_TRUE(fs::exists(r.out / f)) << f << "\n" << log.str();
  // Three steps cannot reach the held-out accuracy: the demo says so instead of passing.
  EXPECT_FALSE(first.ok());
  bool named = false;
  for (const auto& f : first.failures) named = named || f.find("accuracy") != std::string::npos;
  EXPECT_TRUE(named) << first.summary;
  const auto timings = nlohmann::json::parse(std::ifstream(r.out / "timings.json"));
  EXPECT_GT(timings["stages"]["train-geometry"]["seconds"].get<double>(), 0.0);
  EXPECT_TRUE(nlohmann::json::parse(std::ifstream(r.out / "device.json")).contains("cpu"));
  // The SMPL-X poses it made went through the motion loader and were animated, frame by frame.
  const auto smplx = nlohmann::json::parse(std::ifstream(r.out / "animation_smplx/smplx_poses.json"));
  EXPECT_EQ(smplx["frames"].size(), 3u);
  size_t smplx_pngs = 0;
  for (const auto& e : fs::directory_iterator(r.out / "animation_smplx/renders"))
    smplx_pngs += e.path().extension() == ".png";
  EXPECT_EQ(smplx_pngs, 3u);
  EXPECT_TRUE(timings["stages"].contains("animate (SMPL-X)"));
  const std::string md = [&] {
    std::ifstream in(r.out / "report.md");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  EXPECT_NE(md.find("Animation on new SMPL-X poses"), std::string::npos);

  const DemoReport second = run_demo(ctx, r, log);
  ASSERT_GE(second.stages.size(), 6u);
  for (const auto& st : second.stages) EXPECT_TRUE(st.skipped) << st.stage;
}

}  // namespace
