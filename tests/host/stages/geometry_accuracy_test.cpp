// The geometry stage learns: a small clothed synthetic subject (2 frames of the tiny synth preset,
// procedural garments), the shipped `cpu` networks, initial bones and body prior, a fixed budget of
// 600 steps of 800 points; the balanced inside/outside accuracy on held-out points within 1 cm of
// the scans (points the training never saw, drawn with their own seeds) must reach issue 16's 0.85 —
// far above what the body prior alone gives (0.629 after one step), so the check fails when
// training stops working.
//
// Measured (2-vCPU AMD EPYC, PoCL 3.1, the `cpu` preset's 4 nearest initial bones): 0.8534 after 600
// steps in 42.6 s through the CLI on an idle machine (200 steps: 0.822 in 21 s; 400: 0.841 in 33 s;
// 800: 0.853 in 49 s). With the reference's part lists of initial bones 200 steps gave 0.802 in 31 s
// and 600 steps 0.837 (docs/geometry-stage.md). The margin is thin: training is deterministic on
// one machine, but another CPU's rounding may move it by a few thousandths.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/avatar/geometry_preset.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "tests/support/test_context.hpp"

namespace {
using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

nlohmann::json budget_preset(size_t steps) {
  nlohmann::json p = nlohmann::json::parse(geometry_preset_text("cpu"));
  p["name"] = "test-accuracy";
  p["training"]["steps"] = steps;
  p["training"]["points_per_step"] = 800;
  p["training"]["warmup_steps"] = 20;
  p["training"]["checkpoint_every"] = steps;
  p["training"]["log_every"] = 20;
  p["extraction"]["resolution"] = 32;
  p["extraction"]["base_resolution"] = 16;
  return p;
}

TEST(GeometryAccuracy, TrainingReachesTheMeasuredHeldOutAccuracy) {
  auto& ctx = test::context();
  const fs::path dir = test::temp_dir("geometry-accuracy");
  SynthRequest s;
  s.frames = 2;
  s.seed = 5;
  s.out = dir / "subject";
  std::ostringstream synth_log;
  synthesize(s, nullptr, synth_log);

  auto train = [&](size_t steps) {
    std::ofstream(dir / ("budget-" + std::to_string(steps) + ".json")) << budget_preset(steps).dump(2);
    TrainGeometryRequest r;
    r.dataset = s.out;
    r.out = dir / ("avatar-" + std::to_string(steps));
    r.config = dir / ("budget-" + std::to_string(steps) + ".json");
    std::ostringstream log;
    const TrainGeometryReport report = train_geometry(ctx, r, log);
    EXPECT_TRUE(report.complete) << log.str();
    EXPECT_TRUE(report.accuracy.has_value()) << log.str();
    EXPECT_GT(report.accuracy_points, 1000u) << log.str();
    std::printf("%zu steps: held-out accuracy %.4f on %zu points, %.1f s\n", steps,
                report.accuracy.value_or(-1), report.accuracy_points, report.seconds);
    return report.accuracy.value_or(0.0);
  };
  const double trained = train(600);
  EXPECT_GE(trained, 0.85) << "the measured level for this budget is 0.853 (the body prior alone: 0.629)";
}

}  // namespace
