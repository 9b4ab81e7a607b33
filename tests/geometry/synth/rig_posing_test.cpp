// The synthesizer on a glTF rig (the CC0 MakeHuman body, skipped without ../shared/data): the
// stated bounds of docs/formats.md in brackets, measured here on the tiny preset, seed 1, the
// procedural garments.
#include <gtest/gtest.h>

#include <cmath>

#include "geometry/body/kinematics.hpp"
#include "geometry/synth/subject_synthesizer.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::SmplxPose;

namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

const SynthBody* makehuman() {
  static const SynthBody body = load_synth_body(test::shared_data("bodies/makehuman-cc0.glb"));
  return &body;
}

const SubjectSynthesizer& makehuman_synth() {
  static const SubjectSynthesizer synth(*makehuman(), {}, synth_preset("tiny"), 1);
  return synth;
}

size_t hinge(const SynthFrame& f, const std::string& name) {
  for (size_t i = 0; i < f.bends.size(); ++i)
    if (f.bends[i].name == name) return i;
  ADD_FAILURE() << "no hinge " << name;
  return 0;
}

}  // namespace

// docs/formats.md, "Measured and stated bounds", the MakeHuman numbers in brackets.
TEST(SynthRig, MakeHumanStatedBounds) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  const SubjectSynthesizer& synth = makehuman_synth();
  std::vector<double> elbow_mm;
  for (double deg : {0.0, 45.0, 90.0, 120.0}) {
    SmplxPose p;
    p.body.row(17) << 0, -deg * kDeg, 0;  // left elbow flexes forward
    const SynthFrame f = synth.pose(p);
    const size_t h = hinge(f, "left_elbow");
    elbow_mm.push_back(1000 * lbs_unexplained_near_hinges(synth, f)[h]);
    std::printf("MakeHuman elbow %5.1f° (measured bend %5.1f°): LBS-unexplained %.2f mm\n", deg, f.bends[h].radians / kDeg, elbow_mm.back());
  }
  EXPECT_LT(elbow_mm[0], 0.5);
  for (size_t i = 1; i < elbow_mm.size(); ++i) EXPECT_GT(elbow_mm[i], elbow_mm[i - 1] + 0.5);
  EXPECT_GT(elbow_mm[1], 4.0);
  EXPECT_GT(elbow_mm[2], 7.0);
  EXPECT_GT(elbow_mm[3], 8.5);

  const auto& band = synth.folds().hem_band();
  std::vector<double> hem_mm;
  for (double deg : {0.0, 30.0, 60.0}) {
    SmplxPose p;
    p.body.row(0) << -deg * kDeg, 0, 0;  // left hip flexes
    const SynthFrame f = synth.pose(p);
    double moved = 0;
    for (Eigen::Index v = 0; v < f.scan.rows(); ++v)
      if (band[static_cast<size_t>(v)] > 0.5) moved = std::max(moved, (f.scan.row(v) - f.lbs.row(v)).norm());
    hem_mm.push_back(1000 * moved);
    std::printf("MakeHuman left hip %2.0f°: hem band moves up to %.1f mm beyond LBS\n", deg, hem_mm.back());
  }
  EXPECT_LT(hem_mm[0], 1e-6);
  EXPECT_GT(hem_mm[1], 3.0);
  EXPECT_GT(hem_mm[2], hem_mm[1] + 5.0);

  // Garments inside the posed body, every frame of the tiny sequence.
  const auto motion = builtin_motion(4, 1, makehuman()->skeleton);
  for (size_t i = 0; i < motion.frames.size(); ++i) {
    const SynthFrame f = synth.pose(motion.frames[i]);
    const InsideMeasure in = garment_inside_fraction(test::context(), synth, f);
    std::printf("MakeHuman frame %zu: garment inside the body %.2f%%, body inside itself %.2f%%\n", i, 100 * in.garment, 100 * in.body_overlap);
    EXPECT_LT(in.garment, 0.10) << "frame " << i;
  }
}
