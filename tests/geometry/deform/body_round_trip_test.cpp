// The round trip on a real body (the CC0 MakeHuman glb from ../shared/data): canonical points on
// and near the body, elbows, armpits, knees and fingers oversampled, deformed through the skinning
// grid with poses that bend those joints >= 60 degrees, then inverted by the deformer with
// initial bones from the nearest posed body vertex.
#include <gtest/gtest.h>

#include <random>

#include "geometry/deform/broyden_deformer.hpp"
#include "geometry/deform/device_kinematics.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/deform/initial_bones.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

TEST(BodyRoundTrip, GridFieldRecoversCanonicalPoints) {
  const auto glb = test::shared_dir() / "data" / "bodies" / "makehuman-cc0.glb";
  if (!std::filesystem::exists(glb)) GTEST_SKIP() << "needs ../shared/data";
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const BodyModel body = load_gltf_skin(glb).body;
  const size_t J = body.joint_count(), V = body.vertex_count();

  // The pose: elbows and knees 70°, shoulders and hips 60°, every finger's middle knuckle 60°.
  // (Curling all three knuckles of every finger, 180° in all, leaves ~1.3% of hand points
  // unrecovered on this grid: its 2-3 cm cells cannot separate fingers 1.5 cm apart.)
  std::vector<float> aa = DeviceSkeleton::rest_axis_angles(body);
  auto bend = [&](const std::string& name, Eigen::Vector3d axis_angle) {
    const int j = body.find_joint(name);
    ASSERT_GE(j, 0) << name;
    for (int k = 0; k < 3; ++k) aa[3 * size_t(j) + k] = float(axis_angle[k]);
  };
  const double d60 = M_PI / 3, d70 = 70 * M_PI / 180;
  for (const char* s : {"_l", "_r"}) {
    const double side = std::string(s) == "_l" ? 1 : -1;
    bend(std::string("lowerarm") + s, Eigen::Vector3d(0, side * d70, 0));
    bend(std::string("upperarm") + s, Eigen::Vector3d(d60, 0, side * 0.3));
    bend(std::string("calf") + s, Eigen::Vector3d(d70, 0, 0));
    bend(std::string("thigh") + s, Eigen::Vector3d(-d60, 0, side * 0.2));
    for (const char* f : {"index", "middle", "ring", "pinky", "thumb"})
      bend(std::string(f) + "_02" + s, Eigen::Vector3d(0, 0, -side * d60));  // the middle knuckle
  }
  DeviceSkeleton skel(ctx, body);
  ocl::Buffer<float> d_aa(ctx, aa, "pose"), none(ctx, 0, "no world"), T(ctx, 12 * J, "T"),
      JW(ctx, 12 * J, "JW");
  skel.skinning_transforms(d_aa, none, 1, T, JW);
  const auto bones = T.download(q);

  Eigen::Vector3d lo = body.template_vertices.colwise().minCoeff().transpose(),
                  hi = body.template_vertices.colwise().maxCoeff().transpose();
  SkinningGrid grid(ctx, GridSpec::around(lo, hi, 1.2, 64, 64, 16), J);
  grid.set_weights_from_body(body, /*smoothing_passes=*/2);
  grid.blend(T);

  // Canonical samples: body vertices pushed along a random direction by N(0, 1 cm); vertices
  // whose weights are split over the bent joints are taken 4 times as often.
  const auto dense = body.weights.to_dense(J);
  std::vector<int> bent;
  for (const char* name :
       {"lowerarm_l", "lowerarm_r", "upperarm_l", "upperarm_r", "calf_l", "calf_r", "thigh_l", "thigh_r",
        "hand_l", "hand_r", "index_02_l", "middle_02_r", "thumb_02_l", "ring_02_r"})
    bent.push_back(body.find_joint(name));
  std::mt19937 rng(8);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<float> xc;
  const size_t n = 6000;
  size_t oversampled = 0;
  while (xc.size() < 3 * n) {
    const size_t v = rng() % V;
    double split = 0;
    for (int j : bent) split = std::max(split, std::min(dense(v, j), 1 - dense(v, j)));
    const bool near_joint = split > 0.15;
    if (!near_joint && rng() % 4 != 0) continue;
    oversampled += near_joint;
    for (int k = 0; k < 3; ++k) xc.push_back(float(body.template_vertices(v, k) + noise(rng)));
  }
  ASSERT_GT(oversampled, n / 3);
  ocl::Buffer<float> d_xc(ctx, xc, "x_c"), d_xd(ctx, 3 * n, "x_d");
  grid.forward(d_xc, n, d_xd);
  const auto xd = d_xd.download(q);

  // Initial bones (the rule for rigs other than SMPL-X): the 4 largest weights of the nearest
  // posed body vertex, then their parents and children, at most 8.
  std::vector<float> rest(3 * V), posed(3 * V), w(V * J);
  for (size_t v = 0; v < V; ++v)
    for (int k = 0; k < 3; ++k) rest[3 * v + k] = float(body.template_vertices(v, k));
  for (size_t v = 0; v < V; ++v)
    for (size_t j = 0; j < J; ++j) w[v * J + j] = float(dense(v, j));
  {
    LinearBlendSkinning lbs(ctx);
    ocl::Buffer<float> dr(ctx, rest, "rest"), dw(ctx, w, "weights"), dp(ctx, 3 * V, "posed");
    lbs.forward(dr, dw, T, V, J, dp);
    posed = dp.download(q);
  }
  const size_t inits = 8;
  const auto init = initial_bones_from_nearest_vertex(ctx, body, posed, xd, inits);
  BroydenOptions opt;
  opt.max_iterations = 50;
  opt.converged = 1e-5f;
  opt.diverged = 1.0f;
  ocl::Buffer<float> inv(ctx, invert_affine12(bones), "inverse bones");
  ocl::Buffer<int> d_init(ctx, init, "init bones");
  BroydenDeformer deformer(ctx, opt);
  DeformerRoots roots;
  deformer.solve(grid, d_xd, n, d_init, inits, inv, roots);
  const auto r = roots.x.download(q);
  const auto valid = roots.valid.download(q);
  size_t recovered = 0, none_valid = 0;
  for (size_t i = 0; i < n; ++i) {
    double best = 1e9;
    for (size_t a = 0; a < inits; ++a)
      if (valid[i * inits + a])
        best = std::min(best, (Eigen::Vector3d(r[3 * (i * inits + a)], r[3 * (i * inits + a) + 1],
                                               r[3 * (i * inits + a) + 2]) -
                               Eigen::Vector3d(xc[3 * i], xc[3 * i + 1], xc[3 * i + 2]))
                                  .norm());
    bool any = false;
    for (size_t a = 0; a < inits; ++a) any |= valid[i * inits + a] != 0;
    none_valid += !any;
    recovered += best < 1e-4;
  }
  const double fraction = double(recovered) / double(n);

  std::cout << "body round trip: " << recovered << " of " << n << " points (" << 100 * fraction
            << "%) recovered within 1e-4 m; " << none_valid << " without any valid root; " << oversampled
            << " oversampled near bent joints\n";
  EXPECT_GE(fraction, 0.995);
}

}  // namespace

namespace {

TEST(InitialBones, SmplxListsFollowTheReference) {
  EXPECT_EQ(smplx_initial_bones(BodyPart::Body), (std::vector<int>{0, 1, 2, 4, 5, 16, 17, 18, 19}));
  EXPECT_EQ(smplx_initial_bones(BodyPart::Face), (std::vector<int>{12, 15, 22}));
  for (auto part : {BodyPart::LeftHand, BodyPart::RightHand}) {
    const auto& b = smplx_initial_bones(part);
    ASSERT_EQ(b.size(), 16u);
    EXPECT_EQ(b[0], part == BodyPart::LeftHand ? 20 : 21);  // the wrist, then its 15 finger joints
    for (size_t k = 1; k < 16; ++k) EXPECT_EQ(b[k], (part == BodyPart::LeftHand ? 24 : 39) + int(k));
  }
}

TEST(InitialBones, NearestVertexRuleTakesTopWeightsThenNeighbours) {
  auto& ctx = test::context();
  // A chain 0 <- 1 <- 2 <- 3 and two vertices: one weighted on joint 2 (0.7) and 1 (0.3).
  BodyModel m;
  m.joints.resize(4);
  for (int j = 1; j < 4; ++j) m.joints[size_t(j)].parent = j - 1;
  m.template_vertices.resize(2, 3);
  m.template_vertices << 0, 0, 0, 5, 5, 5;
  m.weights = SkinningWeights::from_dense((Eigen::MatrixXd(2, 4) << 0, 0.3, 0.7, 0, 1, 0, 0, 0).finished());
  const std::vector<float> posed = {0, 0, 0, 5, 5, 5}, xd = {0.1f, 0, 0, 4.9f, 5, 5};
  const auto b = initial_bones_from_nearest_vertex(ctx, m, posed, xd, 5, 4);
  EXPECT_EQ(std::vector<int>(b.begin(), b.begin() + 5),
            (std::vector<int>{2, 1, 0, 3, -1}));  // top, parents, children
  EXPECT_EQ(std::vector<int>(b.begin() + 5, b.end()), (std::vector<int>{0, 1, -1, -1, -1}));
}

}  // namespace
