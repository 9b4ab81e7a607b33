// The geometry stage learns: a small clothed synthetic subject (2 frames of the tiny synth preset,
// procedural garments), the shipped `cpu` networks, initial bones and body prior with one change —
// the occupancy field's encoding has 6 frequencies instead of 4 —, a fixed budget of 300 steps of
// 800 points; the balanced inside/outside accuracy on held-out points within 1 cm of the scans
// (points the training never saw, drawn with their own seeds) must reach issue 16's 0.85 — far
// above what the body prior alone gives (0.629 after one step), so the check fails when training
// stops working.
//
// Why PE₆: the 2-vCPU AMD EPYC of 2026-12-18 trains ~1.5× slower than the one of the day before,
// and the shipped networks' 600 steps (0.8534) took 56.8 s in a fresh-clone CI run and 60–68 s
// alone, over the 60 s of CI time. Through the CLI on that machine (training loop only):
// PE₄ 600 steps 0.853 in 48 s; PE₆ 300 steps 0.859 in 35 s, 350 0.859, 400 0.864 in 40 s; PE₆ with
// 2 initial bones, 400 steps 0.862; PE₄ with 2 initial bones, 600 steps 0.848. On the demo subject
// PE₆ also raised the held-out accuracy (0.905 → 0.924) but lowered NC (0.956 → 0.937), so the
// shipped preset keeps PE₄ (docs/geometry-stage.md "What stops the fold criterion"). Training is
// deterministic on one machine; another CPU's rounding may move the result by a few thousandths.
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
  p["networks"]["occupancy"]["encoding"]["frequencies"] = 6;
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
  const double trained = train(300);
  EXPECT_GE(trained, 0.85) << "the measured level for this budget is 0.859 (the body prior alone: 0.629)";
}

}  // namespace
