// The demo stage on a tiny subject with a tiny geometry preset: every part lands in one folder with
// its report, timings and device facts; an avatar that misses the accuracy threshold fails the demo
// by name (an honest failure); a second run reuses what the first finished.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "geometry/avatar/geometry_preset.hpp"
#include "host/stages/demo.hpp"
#include "host/stages/train_texture.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"

namespace {
using namespace ctrlavatar;
namespace fs = std::filesystem;

TEST(Demo, RunsThePipelineIntoOneFolderFailsHonestlyAndResumes) {
  auto& ctx = test::context();
  const fs::path dir = test::temp_dir("demo");
  nlohmann::json p = test::tiny_geometry_preset(3, 3);
  p["name"] = "test-demo";
  std::ofstream(dir / "tiny.json") << p.dump();

  nlohmann::json t = nlohmann::json::parse(render::texture_preset_text("cpu"));
  t["name"] = "test-demo";
  t["resolution"] = 40;
  t["scale"] = 0.01;
  t["network"]["hidden"] = 64;
  t["network"]["layers"] = 3;
  t["network"]["skip"] = nlohmann::json::array();
  std::ofstream(dir / "texture.json") << t.dump();

  DemoRequest r;
  r.out = dir / "demo";
  r.texture_config = dir / "texture.json";
  r.motion_frames = 3;
  r.synth_preset = "tiny";
  r.geometry_config = dir / "tiny.json";
  std::ostringstream log;
  const DemoReport first = run_demo(ctx, r, log);
  for (const char* f : {"subject/subject.json", "avatar/avatar.json", "avatar/canonical.ply",
                        "avatar/loss.png", "eval/metrics.json", "avatar/canonical_colors.ply",
                        "export/avatar.glb", "report.html", "report.md", "timings.json", "device.json"})
    EXPECT_TRUE(fs::exists(r.out / f)) << f << "\n" << log.str();
  // Three steps cannot reach the held-out accuracy: the demo says so instead of passing.
  EXPECT_FALSE(first.ok());
  bool named = false;
  for (const auto& f : first.failures) named = named || f.find("accuracy") != std::string::npos;
  EXPECT_TRUE(named) << first.summary;
  const auto timings = nlohmann::json::parse(std::ifstream(r.out / "timings.json"));
  EXPECT_GT(timings["stages"]["train-geometry"]["seconds"].get<double>(), 0.0);
  EXPECT_TRUE(nlohmann::json::parse(std::ifstream(r.out / "device.json")).contains("cpu"));

  const DemoReport second = run_demo(ctx, r, log);
  ASSERT_GE(second.stages.size(), 5u);
  for (const auto& st : second.stages) EXPECT_TRUE(st.skipped) << st.stage;
}

}  // namespace
