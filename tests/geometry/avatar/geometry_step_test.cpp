// One geometry training step (geometry/avatar/geometry_step.hpp): a few dozen steps with the
// reference's Adam (lr 1e−3, clip 0.1) on a tiny sphere-like subject — a ball around the middle of
// a bent 3-joint chain, seen in one posed frame — lower the loss and move every network; a loss
// that is not finite stops the step with the term named and the parameters untouched.
#include <gtest/gtest.h>

#include <Eigen/Geometry>

#include <chrono>
#include <cmath>
#include <random>

#include "geometry/avatar/geometry_step.hpp"
#include "geometry/deform/lbs.hpp"
#include "tests/geometry/avatar/small_avatar.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

const std::vector<int>& kParents = test::kChainParents;

// The subject: a ball of radius 0.2 about (0.3, 0, 0) in canonical space, samples in a box around
// it, deformed by the model's own (initial) skinning so every sample has a root.
GeometryFrame sphere_frame(ocl::Context& ctx, AvatarModel& model) {
  GeometryFrame f;
  f.bones = test::chain_bones(0.4, Eigen::Vector3d::UnitZ());
  f.condition = pose_condition(test::random_floats(kBodyPoseWidth, 1, -0.5f, 0.5f),
                               std::vector<float>(kExpressionWidth, 0.1f));
  f.inits = 3;
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(0, 1);
  const size_t P = 301;
  std::vector<float> xc(3 * P);
  for (size_t p = 0; p < P; ++p) {
    xc[3 * p] = -0.05f + 0.7f * u(rng);
    xc[3 * p + 1] = -0.3f + 0.6f * u(rng);
    xc[3 * p + 2] = -0.3f + 0.6f * u(rng);
    const float dx = xc[3 * p] - 0.3f, dy = xc[3 * p + 1], dz = xc[3 * p + 2];
    f.inside.push_back(dx * dx + dy * dy + dz * dz < 0.04f ? 1.0f : 0.0f);
    f.init_bones.insert(f.init_bones.end(), {0, 1, 2});
  }
  nn::Tensor txc(ctx, xc, P, 3, 1, "x_c");
  const nn::Tensor& w = model.skinning().evaluate(ctx, txc);
  ocl::Buffer<float> T(ctx, f.bones, "T"), xd(ctx, 3 * P, "x_d");
  LinearBlendSkinning(ctx).forward(txc.buffer(), w.buffer(), T, P, 3, xd);
  f.x_d = xd.download(ctx.queue());
  for (int i = 0; i < 9; ++i)
    f.bone_x_c.insert(f.bone_x_c.end(), {0.15f + 0.3f * float(i) / 8.0f, 0.0f, 0.0f});
  f.joint_x_c = {0.0f, 0.0f, 0.0f, 0.3f, 0.0f, 0.0f, 0.6f, 0.0f, 0.0f};
  f.joint_index = {0, 1, 2};
  return f;
}

TEST(GeometryStep, AFewDozenStepsLowerTheLoss) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  AvatarModel model(ctx, test::small_avatar_config(), nn::KinematicTree(kParents));
  model.initialize(ctx, 42);
  const GeometryFrame frame = sphere_frame(ctx, model);
  GeometryStep step(ctx, model);
  const auto before = model.store().download_params(q);
  const LossTerms first = step.evaluate(ctx, frame);
  const int steps = 40;
  for (int s = 0; s < steps; ++s) step.step(ctx, frame);
  const LossTerms last = step.evaluate(ctx, frame);
  std::cout << "after " << steps << " steps: total " << first.total() << " -> " << last.total()
            << " (occupancy " << first.occupancy << " -> " << last.occupancy << ", bone " << first.bone
            << " -> " << last.bone << ", joint " << first.joint << " -> " << last.joint << ")\n";
  EXPECT_EQ(step.adam().steps(), std::uint64_t(steps));
  EXPECT_LT(last.total(), 0.8 * first.total());
  EXPECT_LT(last.occupancy, first.occupancy);
  EXPECT_LT(last.joint, first.joint);
  // Adam moved every network.
  const auto after = model.store().download_params(q);
  for (const nn::Mlp* m : {&model.skinning().mlp(), &model.occupancy(), model.f_cond(), model.f_delta()}) {
    double moved = 0;
    for (size_t k = m->parameter_offset(); k < m->parameter_offset() + m->parameter_count(); ++k)
      moved = std::max(moved, double(std::fabs(after[k] - before[k])));
    EXPECT_GT(moved, 1e-4) << m->store().views()[0].name;
  }
}

TEST(GeometryStep, ANonFiniteLossStopsTheStepNamingTheTerm) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  AvatarModel model(ctx, test::small_avatar_config(), nn::KinematicTree(kParents));
  model.initialize(ctx, 42);
  GeometryFrame frame = sphere_frame(ctx, model);
  GeometryStep step(ctx, model);
  const auto before = model.store().download_params(q);
  // An injected NaN: in a bone point (it reaches the loss or at least its gradient), and in a
  // joint target position (the skinning terms).
  for (int where = 0; where < 2; ++where) {
    GeometryFrame bad = frame;
    (where == 0 ? bad.bone_x_c[4] : bad.joint_x_c[3]) = std::nanf("");
    try {
      step.step(ctx, bad);
      ADD_FAILURE() << "no error";
    } catch (const NonFiniteLoss& e) {
      const std::string what = e.what();
      std::cout << what << "\n";
      if (where == 0) {
        EXPECT_TRUE(what.find("bone loss") != std::string::npos ||
                    what.find("occupancy.") != std::string::npos)
            << what;
      } else {
        EXPECT_TRUE(what.find("joint loss") != std::string::npos ||
                    what.find("skinning.") != std::string::npos)
            << what;
      }
    }
    EXPECT_TRUE(model.store().download_params(q) == before);
    EXPECT_EQ(step.adam().steps(), 0u);
  }
  step.step(ctx, frame);  // and the clean frame still steps
  EXPECT_EQ(step.adam().steps(), 1u);
}

// The reference sizes (nn/configs as shipped, SMPL-X's 55 joints and 59 logits, part-aware
// initial bones up to 16 slots with padding) through one step: every term finite and positive, every
// network moved. Identity bones (the frame in the canonical pose) keep the roots trivial; the point
// is that the full-size networks and the padded bone lists run together.
TEST(GeometryStep, TheReferenceSizesRunOneStep) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const nn::KinematicTree tree = nn::KinematicTree::smplx();
  AvatarModel model(
      ctx, AvatarConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs", tree), tree);
  model.initialize(ctx, 42);
  GeometryFrame f;
  const size_t J = 55;
  f.bones.assign(12 * J, 0.0f);
  for (size_t j = 0; j < J; ++j) f.bones[12 * j] = f.bones[12 * j + 5] = f.bones[12 * j + 10] = 1.0f;
  f.condition = pose_condition(test::random_floats(kBodyPoseWidth, 2, -0.5f, 0.5f),
                               test::random_floats(kExpressionWidth, 3));
  const size_t P = 97, N = 31;
  f.x_d = test::random_floats(3 * P, 4, -0.8f, 0.8f);
  std::vector<BodyPart> parts;
  for (size_t p = 0; p < P; ++p) {
    f.inside.push_back(float(p % 2));
    parts.push_back(BodyPart(p % 4));
  }
  f.init_bones = part_initial_bones(parts, f.inits);
  f.normal_x_d = test::random_floats(3 * N, 5, -0.3f, 0.3f);
  for (size_t p = 0; p < N; ++p) f.normal_target.insert(f.normal_target.end(), {0.0f, 0.6f, 0.8f});
  std::vector<BodyPart> face(N, BodyPart::Face);
  size_t face_inits = 0;
  const auto face_bones = part_initial_bones(face, face_inits);
  for (size_t p = 0; p < N; ++p) {  // padded to the frame's width
    for (size_t a = 0; a < f.inits; ++a)
      f.normal_init_bones.push_back(a < face_inits ? face_bones[p * face_inits + a] : -1);
  }
  f.bone_x_c = test::random_floats(3 * 16, 6, -0.2f, 0.2f);
  f.joint_x_c = test::random_floats(3 * J, 7, -0.6f, 0.6f);
  for (size_t j = 0; j < J; ++j) f.joint_index.push_back(int(j));
  f.surface_x_c = test::random_floats(3 * 33, 8, -0.6f, 0.6f);
  f.surface_weights.assign(33 * J, 1.0f / float(J));
  GeometryStep step(ctx, model);
  const auto before = model.store().download_params(q);
  const auto t0 = std::chrono::steady_clock::now();
  const LossTerms t = step.step(ctx, f);
  q.finish();
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "reference sizes, one step on " << P << " + " << N << " samples (identity bones): " << ms
            << " ms; terms " << t.occupancy << ", " << t.normal << ", " << t.bone << ", " << t.joint << ", "
            << t.surface << "\n";
  for (double v : {t.occupancy, t.normal, t.bone, t.joint, t.surface}) {
    EXPECT_TRUE(std::isfinite(v));
    EXPECT_GT(v, 0.0);
  }
  const auto after = model.store().download_params(q);
  for (const nn::Mlp* m : {&model.skinning().mlp(), &model.occupancy(), model.f_cond(), model.f_delta()}) {
    double moved = 0;
    for (size_t k = m->parameter_offset(); k < m->parameter_offset() + m->parameter_count(); ++k)
      moved = std::max(moved, double(std::fabs(after[k] - before[k])));
    EXPECT_GT(moved, 1e-5);
  }
}

}  // namespace
