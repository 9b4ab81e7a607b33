// The Broyden deformer on an analytic two-bone rig whose roots are known in closed form (including
// points with two valid roots), root choice by score, and the implicit gradient against finite
// differences of a float64 host solve.
#include <gtest/gtest.h>

#include <random>

#include "geometry/deform/broyden_deformer.hpp"
#include "geometry/deform/lbs.hpp"
#include "tests/support/grad_check.hpp"
#include "tests/geometry/deform/grid_reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// Bone 0 is the identity; bone 1 turns `degrees` about z through the origin. Grid weights: bone 1 for
// x > h, bone 0 for x < -h, linear in between (h = blend_half_width). Nodes every 0.1 m.
struct TwoBoneRig {
  GridSpec spec;
  Eigen::Matrix4d T1 = Eigen::Matrix4d::Identity();
  std::vector<float> weights;  // nodes x 2
  std::vector<float> bones;    // 2 x 12

  explicit TwoBoneRig(double degrees = 120, double blend_half_width = 0.25) {
    spec.lo = Eigen::Vector3f(-3, -3, -0.5f);
    spec.hi = Eigen::Vector3f(3, 3, 0.5f);
    spec.nx = spec.ny = 61;
    spec.nz = 11;
    T1.block<3, 3>(0, 0) =
        Eigen::AngleAxisd(degrees * M_PI / 180.0, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    for (size_t v = 0; v < spec.nodes(); ++v) {
      const double x = spec.node_position(v).x();
      const double w1 = std::clamp((x + blend_half_width) / (2 * blend_half_width), 0.0, 1.0);
      weights.push_back(float(1 - w1));
      weights.push_back(float(w1));
    }
    bones.resize(24);
    to_affine12(Eigen::Matrix4d::Identity(), &bones[0]);
    to_affine12(T1, &bones[12]);
  }
  Eigen::Vector3d bone1(const Eigen::Vector3d& x) const { return T1.block<3, 3>(0, 0) * x; }
  // The host grid: A_v = sum_j W_vj T_j, in double.
  test::HostGrid host() const {
    test::HostGrid h{spec, std::vector<double>(12 * spec.nodes())};
    for (size_t v = 0; v < spec.nodes(); ++v)
      for (int e = 0; e < 12; ++e)
        h.A[12 * v + e] = double(weights[2 * v]) * bones[e] + double(weights[2 * v + 1]) * bones[12 + e];
    return h;
  }
};

struct Solved {
  std::vector<float> roots, residual;
  std::vector<int> valid, iterations;
};

Solved solve(ocl::Context& ctx, SkinningGrid& grid, const std::vector<float>& xd,
             const std::vector<int>& inits_per_point, size_t inits, const std::vector<float>& bones,
             BroydenOptions options = {}) {
  auto& q = ctx.queue();
  const size_t n = xd.size() / 3;
  ocl::Buffer<float> d_xd(ctx, xd, "x_d"), inv(ctx, invert_affine12(bones), "inverse bones");
  ocl::Buffer<int> d_init(ctx, inits_per_point, "init bones");
  BroydenDeformer deformer(ctx, options);
  DeformerRoots roots;
  deformer.solve(grid, d_xd, n, d_init, inits, inv, roots);
  Solved s;
  s.roots = roots.x.download(q);
  s.residual = roots.residual.download(q);
  s.valid = roots.valid.download(q);
  s.iterations = roots.iterations.download(q);
  return s;
}

Eigen::Vector3d root_at(const Solved& s, size_t k) {
  return Eigen::Vector3d(s.roots[3 * k], s.roots[3 * k + 1], s.roots[3 * k + 2]);
}

TEST(Broyden, AnalyticTwoBoneRigFindsEveryRootAndInventsNone) {
  auto& ctx = test::context();
  const TwoBoneRig rig;
  SkinningGrid grid(ctx, rig.spec, 2);
  grid.set_weights(rig.weights);
  ocl::Buffer<float> bones(ctx, rig.bones, "bones");
  grid.blend(bones);
  const auto host = rig.host();

  // Canonical points in bone 1's pure region; where their image also lies in bone 0's pure region,
  // the image is a second root of itself.
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> ux(0.4, 2.2), uy(-1.6, 1.6), uz(-0.35, 0.35);
  std::vector<float> xd;
  std::vector<std::vector<Eigen::Vector3d>> expected;
  size_t two_root_points = 0;
  while (expected.size() < 400) {
    const Eigen::Vector3d xc(ux(rng), uy(rng), uz(rng));
    const Eigen::Vector3d y = rig.bone1(xc);
    if (std::fabs(y.x()) > 2.8 || std::fabs(y.y()) > 2.8) continue;
    if (y.x() > -0.45 && y.x() < 0.45) continue;  // keep clear of the blend zone: closed form below
    std::vector<Eigen::Vector3d> roots = {xc};
    if (y.x() < -0.45) {
      roots.push_back(y);  // bone 0 leaves it where it is
      ++two_root_points;
    }
    expected.push_back(roots);
    for (int k = 0; k < 3; ++k) xd.push_back(float(y[k]));
  }
  ASSERT_GT(two_root_points, 50u);
  const size_t n = expected.size();
  std::vector<int> init(2 * n);
  for (size_t i = 0; i < n; ++i) init[2 * i] = 0, init[2 * i + 1] = 1;
  const auto s = solve(ctx, grid, xd, init, 2, rig.bones);

  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d target(xd[3 * i], xd[3 * i + 1], xd[3 * i + 2]);
    std::vector<Eigen::Vector3d> found;
    for (size_t a = 0; a < 2; ++a)
      if (s.valid[2 * i + a]) {
        const Eigen::Vector3d r = root_at(s, 2 * i + a);
        // none invented: a valid root really solves the float64 grid LBS
        EXPECT_LT((host.eval(r) - target).norm(), 1e-4) << "point " << i;
        found.push_back(r);
      }
    EXPECT_EQ(found.size(), expected[i].size()) << "point " << i;
    for (const auto& want : expected[i]) {
      bool hit = false;
      for (const auto& r : found) hit |= (r - want).norm() < 1e-4;
      EXPECT_TRUE(hit) << "point " << i << ": root " << want.transpose() << " not found";
    }
  }
}

TEST(Broyden, BlendZoneRootsConvergeByIteration) {
  auto& ctx = test::context();
  // A bend a body makes, blended over 1 m on each side. A narrower zone folds: a deformed point
  // then has a third root between the two bones' that no bone's initial guess reaches (SNARF's
  // occupancy-based choice exists for such points).
  const TwoBoneRig rig(60, 1.0);
  SkinningGrid grid(ctx, rig.spec, 2);
  grid.set_weights(rig.weights);
  ocl::Buffer<float> bones(ctx, rig.bones, "bones");
  grid.blend(bones);
  const auto host = rig.host();
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> ux(-0.6, 0.6), uy(0.1, 0.6), uz(-0.3, 0.3);  // a limb-sized lever
  std::vector<float> xd;
  std::vector<Eigen::Vector3d> truth;
  for (int i = 0; i < 300; ++i) {
    const Eigen::Vector3d xc(ux(rng), uy(rng), uz(rng));
    truth.push_back(xc);
    const Eigen::Vector3d y = host.eval(xc);
    for (int k = 0; k < 3; ++k) xd.push_back(float(y[k]));
  }
  std::vector<int> init;
  for (size_t i = 0; i < truth.size(); ++i) init.insert(init.end(), {0, 1});
  BroydenOptions opt;
  opt.max_iterations = 50;
  opt.converged = 1e-5f;
  opt.diverged = 1.0f;
  const auto s = solve(ctx, grid, xd, init, 2, rig.bones, opt);
  size_t recovered = 0, iterated = 0;
  for (size_t i = 0; i < truth.size(); ++i) {
    bool hit = false;
    for (size_t a = 0; a < 2; ++a)
      if (s.valid[2 * i + a]) {
        hit |= (root_at(s, 2 * i + a) - truth[i]).norm() < 1e-4;
        iterated += s.iterations[2 * i + a] > 1;
        const Eigen::Vector3d target(xd[3 * i], xd[3 * i + 1], xd[3 * i + 2]);
        EXPECT_LT((host.eval(root_at(s, 2 * i + a)) - target).norm(), 2e-5)
            << "an invented root for point " << i;
      }
    recovered += hit;
  }
  EXPECT_GE(recovered, truth.size() * 99 / 100);
  EXPECT_GT(iterated, truth.size() / 2) << "blend-zone roots should need Broyden iterations";
}

TEST(Broyden, ChoosesTheValidRootWithTheHighestScore) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  // 3 points x 3 inits: roots, validity and scores set by hand.
  DeformerRoots r;
  r.count = 3;
  r.inits = 3;
  std::vector<float> x(27);
  for (size_t k = 0; k < 9; ++k) x[3 * k] = float(k);
  r.x = ocl::Buffer<float>(ctx, x, "roots");
  r.valid = ocl::Buffer<int>(ctx, std::vector<int>{1, 1, 0, 0, 0, 0, 0, 1, 1}, "valid");
  ocl::Buffer<float> score(ctx, std::vector<float>{-1, 2, 9, 5, 5, 5, 3, -7, -2}, "score"), out(ctx, 9, "x"),
      none(ctx, 1, "unused");
  ocl::Buffer<int> chosen(ctx, 3, "chosen");
  BroydenDeformer(ctx).choose(r, score, out, chosen);
  EXPECT_EQ(chosen.download(q), (std::vector<int>{1, -1, 2}));  // invalid 9 and 3 are ignored
  const auto got = out.download(q);
  EXPECT_EQ(got[0], 1.0f);
  EXPECT_TRUE(std::isnan(got[3]));
  EXPECT_EQ(got[6], 8.0f);
}

// dL/dA for L = sum_i c_i . x_c,i against central differences of a float64 host solve.
size_t check_implicit_gradient(bool mutate, bool print) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  TwoBoneRig rig;
  SkinningGrid grid(ctx, rig.spec, 2);
  grid.set_weights(rig.weights);
  ocl::Buffer<float> bones(ctx, rig.bones, "bones");
  grid.blend(bones);
  auto host = rig.host();
  // The device grid holds float values: use exactly those in the host reference.
  const auto A32 = grid.transforms().download(q);
  host.A.assign(A32.begin(), A32.end());

  std::mt19937 rng(3);
  std::uniform_real_distribution<double> ux(-0.2, 0.2), uy(0.4, 1.2), uz(-0.2, 0.2), uc(-1, 1);
  const size_t n = 6;
  std::vector<float> xd;
  std::vector<Eigen::Vector3d> truth, c;
  for (size_t i = 0; i < n; ++i) {
    truth.emplace_back(ux(rng), uy(rng), uz(rng));
    c.emplace_back(uc(rng), uc(rng), uc(rng));
    const Eigen::Vector3d y = host.eval(truth.back());
    for (int k = 0; k < 3; ++k) xd.push_back(float(y[k]));
  }
  std::vector<int> init;
  for (size_t i = 0; i < n; ++i) init.insert(init.end(), {0, 1});
  BroydenOptions opt;
  opt.max_iterations = 50;
  opt.converged = 1e-6f;
  opt.diverged = 1.0f;
  opt.mutate_backward = mutate;
  ocl::Buffer<float> d_xd(ctx, xd, "x_d"), inv(ctx, invert_affine12(rig.bones), "inv");
  ocl::Buffer<int> d_init(ctx, init, "init");
  BroydenDeformer deformer(ctx, opt);
  DeformerRoots roots;
  deformer.solve(grid, d_xd, n, d_init, 2, inv, roots);
  // score: prefer the root nearest the truth
  const auto rx = roots.x.download(q);
  std::vector<float> score(2 * n);
  for (size_t k = 0; k < 2 * n; ++k)
    score[k] = -float((Eigen::Vector3d(rx[3 * k], rx[3 * k + 1], rx[3 * k + 2]) - truth[k / 2]).norm());
  ocl::Buffer<float> d_score(ctx, score, "score"), xc(ctx, 3 * n, "x_c"), gx(ctx, 3 * n, "dL/dx_c"),
      gA(ctx, 12 * rig.spec.nodes(), "dL/dA");
  ocl::Buffer<int> chosen(ctx, n, "chosen");
  deformer.choose(roots, d_score, xc, chosen);
  std::vector<float> cf;
  for (const auto& v : c) cf.insert(cf.end(), {float(v[0]), float(v[1]), float(v[2])});
  gx.upload(q, cf);
  gA.poison(q);
  deformer.backward(grid, xc, chosen, gx, n, gA);
  const auto ch = chosen.download(q);
  for (size_t i = 0; i < n; ++i) EXPECT_GE(ch[i], 0) << "point " << i << " has no root";
  const auto got_all = gA.download(q);

  // The entries that can matter: the 8 nodes around each root.
  std::vector<size_t> entries;
  const auto xcs = xc.download(q);
  for (size_t i = 0; i < n; ++i)
    for (size_t v = 0; v < rig.spec.nodes(); ++v)
      if ((rig.spec.node_position(v) - Eigen::Vector3f(xcs[3 * i], xcs[3 * i + 1], xcs[3 * i + 2]))
              .cwiseAbs()
              .maxCoeff() < 0.1f)
        for (size_t e = 0; e < 12; ++e) entries.push_back(12 * v + e);
  std::sort(entries.begin(), entries.end());
  entries.erase(std::unique(entries.begin(), entries.end()), entries.end());
  std::vector<double> params;
  std::vector<float> got;
  for (size_t e : entries) {
    params.push_back(host.A[e]);
    got.push_back(got_all[e]);
  }
  auto loss = [&](const std::vector<double>& p) {
    test::HostGrid h = host;
    for (size_t k = 0; k < entries.size(); ++k) h.A[entries[k]] = p[k];
    double l = 0;
    for (size_t i = 0; i < n; ++i)
      l += c[i].dot(h.solve(Eigen::Vector3d(xd[3 * i], xd[3 * i + 1], xd[3 * i + 2]),
                            Eigen::Vector3d(xcs[3 * i], xcs[3 * i + 1], xcs[3 * i + 2])));
    return l;
  };
  // Entries no root touches must get exactly zero.
  size_t stray = 0;
  for (size_t e = 0, k = 0; e < got_all.size(); ++e) {
    if (k < entries.size() && entries[k] == e) {
      ++k;
      continue;
    }
    stray += got_all[e] != 0.0f;
  }
  EXPECT_EQ(stray, 0u);
  return test::gradient_mismatches(got, test::finite_difference(loss, params, 1e-6), 1e-3, 2e-4, "dL/dA",
                                   print);
}

TEST(Broyden, ImplicitGradientMatchesFiniteDifferences) {
  EXPECT_EQ(check_implicit_gradient(false, true), 0u);
}

TEST(Broyden, ABrokenImplicitGradientFailsTheCheck) { EXPECT_GT(check_implicit_gradient(true, false), 0u); }

}  // namespace
