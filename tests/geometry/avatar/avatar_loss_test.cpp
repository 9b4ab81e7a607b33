// The occupancy path and the five losses (geometry/avatar/avatar_loss.hpp) against a float64
// host computation on a small rig (a 3-joint chain bent at two joints) and small networks:
//   - the deformer's chosen roots are roots (LBS(x_c) = x_d) and the best-scoring valid ones;
//   - each term's value: the host refines the device's chosen roots by Newton in double, then
//     evaluates the networks (tests/nn/reference.hpp), LBS, J⁻¹, normals and the losses in double;
//   - the gradient of the whole weighted loss along random directions of each network's
//     parameters against central differences of that host function (the roots follow the
//     skinning parameters through the Newton refinement: the implicit function itself; J⁻¹ of the
//     normal is held at its value, as the loss defines it);
//   - outputs poisoned between runs (the second run must reproduce the first bit for bit);
//   - a mutation (transposed J⁻¹ in the normal backward and in the implicit gradient) must fail.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include <cmath>
#include <random>

#include "geometry/avatar/avatar_loss.hpp"
#include "geometry/deform/lbs.hpp"
#include "tests/geometry/avatar/small_avatar.hpp"
#include "tests/nn/reference.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using nnref::HT;

namespace {

const std::vector<int>& kParents = test::kChainParents;
constexpr size_t kJ = test::kChainJoints;

// The whole model and loss in float64.
struct Host {
  AvatarConfig config;
  test::ParameterRange skin, occ, cond, delta;
  std::vector<double> bones;
  LossWeights weights;

  // Skinning weights (P x J) with tangents ∂w/∂x in slabs 1..3 when with_tangents.
  HT skinning(const std::vector<double>& th, const std::vector<double>& x, bool with_tangents) const {
    const size_t P = x.size() / 3, S = with_tangents ? 4 : 1;
    HT in(P, 3, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < 3; ++k) {
        in.at(0, p, k) = x[3 * p + k];
        for (size_t s = 1; s < S; ++s) in.at(s, p, k) = s - 1 == k ? 1.0 : 0.0;
      }
    return nnref::hierarchical_softmax(nnref::mlp(config.skinning, test::slice(th, skin), in), kParents,
                                       20.0);
  }
  HT occupancy(const std::vector<double>& th, const std::vector<double>& xc,
               const std::vector<float>& condition, bool with_gradient) const {
    const size_t P = xc.size() / 3, S = with_gradient ? 4 : 1;
    HT x(P, 3, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < 3; ++k) {
        x.at(0, p, k) = xc[3 * p + k];
        for (size_t s = 1; s < S; ++s) x.at(s, p, k) = (s - 1 == k) ? 1.0 : 0.0;
      }
    HT c(P, kConditionWidth, S);
    for (size_t p = 0; p < P; ++p)
      for (size_t k = 0; k < kConditionWidth; ++k) c.at(0, p, k) = condition[k];
    const HT fc = nnref::mlp(config.f_cond, test::slice(th, cond), c);
    const HT u = nnref::concat(nnref::hadamard(nnref::frequency(x, config.fusion_frequencies), fc), fc, 1.0);
    const HT d = nnref::mlp(config.f_delta, test::slice(th, delta), u);
    HT xo = x;
    for (size_t i = 0; i < xo.v.size(); ++i) xo.v[i] += double(config.delta_scale) * d.v[i];
    return nnref::mlp(config.occupancy, test::slice(th, occ), xo);
  }
  // LBS(x) and its Jacobian at one point from the weights with tangents.
  void lbs(const HT& w4, size_t p, const Eigen::Vector3d& x, Eigen::Vector3d& y, Eigen::Matrix3d& Jm) const {
    Eigen::Matrix<double, 3, 4> A = Eigen::Matrix<double, 3, 4>::Zero();
    for (size_t j = 0; j < kJ; ++j)
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) A(r, c) += w4.at(0, p, j) * bones[12 * j + size_t(4 * r + c)];
    y = A.leftCols<3>() * x + A.col(3);
    Jm = A.leftCols<3>();
    for (size_t j = 0; j < kJ; ++j) {
      Eigen::Vector3d tp;
      for (int r = 0; r < 3; ++r)
        tp[r] = bones[12 * j + size_t(4 * r)] * x[0] + bones[12 * j + size_t(4 * r + 1)] * x[1] +
                bones[12 * j + size_t(4 * r + 2)] * x[2] + bones[12 * j + size_t(4 * r + 3)];
      for (int m = 0; m < 3; ++m) Jm.col(m) += tp * w4.at(size_t(1 + m), p, j);
    }
  }
  // Newton on LBS(x; θ) = x_d from x0 (the device root), in double.
  std::vector<double> refine(const std::vector<double>& th, const std::vector<double>& x0,
                             const std::vector<double>& xd) const {
    std::vector<double> x = x0;
    for (int it = 0; it < 8; ++it) {
      const HT w4 = skinning(th, x, true);
      for (size_t p = 0; p < x.size() / 3; ++p) {
        Eigen::Vector3d xp(x[3 * p], x[3 * p + 1], x[3 * p + 2]), y;
        Eigen::Matrix3d Jm;
        lbs(w4, p, xp, y, Jm);
        const Eigen::Vector3d step =
            Jm.lu().solve(y - Eigen::Vector3d(xd[3 * p], xd[3 * p + 1], xd[3 * p + 2]));
        for (int k = 0; k < 3; ++k) x[3 * p + size_t(k)] -= step[k];
      }
    }
    return x;
  }
  static double bce(double z, double y) {
    return std::max(z, 0.0) - z * y + std::log1p(std::exp(-std::fabs(z)));
  }

  struct Inputs {
    const GeometryFrame* frame;
    std::vector<double> occ_roots, normal_roots;  // device chosen roots (refined by Newton here)
    std::vector<int> occ_chosen, normal_chosen;
    std::vector<double> jinv;  // normal points' J⁻¹ (9 each), held constant
  };
  LossTerms loss(const std::vector<double>& th, const Inputs& in) const {
    const GeometryFrame& f = *in.frame;
    LossTerms t;
    {
      const size_t P = f.inside.size();
      const auto x = refine(th, in.occ_roots, test::to_double(f.x_d));
      const HT o = occupancy(th, x, f.condition, false);
      for (size_t p = 0; p < P; ++p)
        t.occupancy += bce(in.occ_chosen[p] >= 0 ? o.at(0, p, 0) : -100.0, f.inside[p]);
      t.occupancy *= weights.occupancy / double(P);
    }
    {
      const size_t N = f.normal_target.size() / 3;
      const auto x = refine(th, in.normal_roots, test::to_double(f.normal_x_d));
      const HT o = occupancy(th, x, f.condition, true);
      size_t kept = 0;
      for (size_t p = 0; p < N; ++p) {
        if (in.normal_chosen[p] < 0) continue;
        ++kept;
        Eigen::Matrix3d Ji;
        for (int e = 0; e < 9; ++e) Ji(e / 3, e % 3) = in.jinv[9 * p + size_t(e)];
        const Eigen::Vector3d g(o.at(1, p, 0), o.at(2, p, 0), o.at(3, p, 0));
        const Eigen::Vector3d u = Ji.transpose() * g;
        const Eigen::Vector3d n = -u / std::max(u.norm(), 1e-12);
        for (int k = 0; k < 3; ++k) t.normal += std::pow(n[k] - f.normal_target[3 * p + size_t(k)], 2);
      }
      t.normal *= weights.normal / double(3 * std::max<size_t>(kept, 1));
    }
    {
      const HT o = occupancy(th, test::to_double(f.bone_x_c), f.condition, false);
      for (size_t p = 0; p < o.P; ++p) t.bone += bce(o.at(0, p, 0), 1.0);
      t.bone *= weights.bone / double(o.P);
    }
    {
      const HT w = skinning(th, test::to_double(f.joint_x_c), false);
      for (size_t p = 0; p < w.P; ++p)
        for (size_t j = 0; j < kJ; ++j)
          t.joint += std::pow(w.at(0, p, j) - (int(j) == f.joint_index[p] ? 1.0 : 0.0), 2);
      t.joint *= weights.joint / double(w.P * kJ);
    }
    {
      const HT w = skinning(th, test::to_double(f.surface_x_c), false);
      for (size_t p = 0; p < w.P; ++p)
        for (size_t j = 0; j < kJ; ++j)
          t.surface += std::pow(w.at(0, p, j) - f.surface_weights[p * kJ + j], 2);
      t.surface *= weights.surface / double(w.P * kJ);
    }
    return t;
  }
};

struct Problem {
  std::unique_ptr<AvatarModel> model;
  GeometryFrame frame;
  Host host;
  std::vector<double> theta;
  std::vector<float> true_occ_x_c;
};

// Canonical points along the chain; their deformed images by the model's own skinning (host, double).
Problem make_setup(ocl::Context& ctx) {
  Problem s;
  s.model = std::make_unique<AvatarModel>(ctx, test::small_avatar_config(), nn::KinematicTree(kParents));
  s.model->initialize(ctx, 7);
  auto& q = ctx.queue();
  std::vector<float> th = s.model->store().download_params(q);
  const auto noise = test::random_floats(th.size(), 3, -0.15f, 0.15f);
  const test::ParameterRange skin = test::range_of(s.model->skinning().mlp());
  for (size_t i = 0; i < th.size(); ++i)
    if (i < skin.offset || i >= skin.offset + skin.count)
      th[i] += noise[i];  // the skinning field as initialised
  s.model->store().upload_params(q, th);
  s.theta = test::to_double(th);
  s.host.config = s.model->config();
  s.host.skin = skin;
  s.host.occ = test::range_of(s.model->occupancy());
  s.host.cond = test::range_of(*s.model->f_cond());
  s.host.delta = test::range_of(*s.model->f_delta());
  auto& f = s.frame;
  f.bones = test::chain_bones(
      0.5, Eigen::Vector3d(0.2, 0.3, 1));  // the chain of tests/geometry/deform/mlp_field_test.cpp
  s.host.bones = test::to_double(f.bones);
  f.condition = pose_condition(test::random_floats(kBodyPoseWidth, 5, -1.2f, 1.2f),
                               test::random_floats(kExpressionWidth, 6, -1.0f, 1.0f));
  f.inits = kJ;
  std::mt19937 rng(13);
  std::uniform_real_distribution<float> u(-1, 1);
  auto canonical = [&](size_t n) {
    std::vector<float> x(3 * n);
    for (size_t i = 0; i < n; ++i) {
      x[3 * i] = 0.1f + 0.5f * (u(rng) + 1) * 0.5f;
      x[3 * i + 1] = 0.06f * u(rng);
      x[3 * i + 2] = 0.06f * u(rng);
    }
    return x;
  };
  auto deform = [&](const std::vector<float>& xc) {
    const HT w4 = s.host.skinning(s.theta, test::to_double(xc), true);
    std::vector<float> xd(xc.size());
    for (size_t p = 0; p < xc.size() / 3; ++p) {
      Eigen::Vector3d y;
      Eigen::Matrix3d Jm;
      s.host.lbs(w4, p, Eigen::Vector3d(xc[3 * p], xc[3 * p + 1], xc[3 * p + 2]), y, Jm);
      for (int k = 0; k < 3; ++k) xd[3 * p + size_t(k)] = float(y[k]);
    }
    return xd;
  };
  const size_t P = 29, N = 17;  // odd counts: kernel tails
  s.true_occ_x_c = canonical(P);
  f.x_d = deform(s.true_occ_x_c);
  for (size_t p = 0; p < P; ++p) f.inside.push_back(float(rng() % 2));
  for (size_t p = 0; p < P; ++p) f.init_bones.insert(f.init_bones.end(), {0, 1, 2});
  f.normal_x_d = deform(canonical(N));
  for (size_t p = 0; p < N; ++p) {
    Eigen::Vector3d n(u(rng), u(rng), u(rng));
    n.normalize();
    for (int k = 0; k < 3; ++k) f.normal_target.push_back(float(n[k]));
    f.normal_init_bones.insert(f.normal_init_bones.end(), {0, 1, 2});
  }
  f.bone_x_c = canonical(7);
  f.joint_x_c = {0.0f, 0.0f, 0.0f, 0.3f, 0.0f, 0.0f, 0.6f, 0.0f, 0.0f};
  f.joint_index = {0, 1, 2};
  f.surface_x_c = canonical(11);
  for (size_t p = 0; p < 11; ++p) {
    float a = 0.1f + std::fabs(u(rng)), b = 0.1f + std::fabs(u(rng)), c = 0.1f + std::fabs(u(rng));
    const float sum = a + b + c;
    f.surface_weights.insert(f.surface_weights.end(), {a / sum, b / sum, c / sum});
  }
  return s;
}

Host::Inputs inputs_from(ocl::Context& ctx, GeometryLoss& loss, const GeometryFrame& f) {
  auto& q = ctx.queue();
  Host::Inputs in;
  in.frame = &f;
  const size_t P = f.inside.size(), N = f.normal_target.size() / 3;
  std::vector<float> x(3 * P), xn(3 * N), ji(9 * N);
  loss.occupancy_path().roots().download(q, x.data(), x.size());
  loss.normal_path().roots().download(q, xn.data(), xn.size());
  loss.normal_path().jacobian_inverse().download(q, ji.data(), ji.size());
  in.occ_roots = test::to_double(x);
  in.normal_roots = test::to_double(xn);
  in.jinv = test::to_double(ji);
  in.occ_chosen.resize(P);
  in.normal_chosen.resize(N);
  loss.occupancy_path().chosen().download(q, in.occ_chosen.data(), P);
  loss.normal_path().chosen().download(q, in.normal_chosen.data(), N);
  return in;
}

double rel(double a, double b) { return std::fabs(a - b) / (1e-6 + std::fabs(b)); }

TEST(AvatarLoss, RootsAreRootsAndTheBestScoringValidOnes) {
  auto& ctx = test::context();
  Problem s = make_setup(ctx);
  GeometryLoss loss(ctx);
  loss.evaluate(ctx, *s.model, s.frame, false);
  const auto in = inputs_from(ctx, loss, s.frame);
  const size_t P = s.frame.inside.size();
  const HT w4 = s.host.skinning(s.theta, in.occ_roots, true);
  size_t found = 0;
  for (size_t p = 0; p < P; ++p) {
    if (in.occ_chosen[p] < 0) continue;
    ++found;
    Eigen::Vector3d y;
    Eigen::Matrix3d Jm;
    s.host.lbs(w4, p, Eigen::Vector3d(in.occ_roots[3 * p], in.occ_roots[3 * p + 1], in.occ_roots[3 * p + 2]),
               y, Jm);
    const double r =
        (y - Eigen::Vector3d(s.frame.x_d[3 * p], s.frame.x_d[3 * p + 1], s.frame.x_d[3 * p + 2])).norm();
    EXPECT_LT(r, 2e-5) << "point " << p;
  }
  EXPECT_EQ(found, P) << "every sample is the image of a canonical point";
  // The choice: the highest host logit among the point's valid roots.
  const auto& all = loss.occupancy_path().all_roots();
  std::vector<float> rx(3 * P * kJ);
  std::vector<int> valid(P * kJ);
  all.x.download(ctx.queue(), rx.data(), rx.size());
  all.valid.download(ctx.queue(), valid.data(), valid.size());
  const HT o = s.host.occupancy(s.theta, test::to_double(rx), s.frame.condition, false);
  for (size_t p = 0; p < P; ++p) {
    int best = -1;
    for (size_t a = 0; a < kJ; ++a)
      if (valid[p * kJ + a] && (best < 0 || o.at(0, p * kJ + a, 0) > o.at(0, p * kJ + size_t(best), 0)))
        best = int(a);
    if (best >= 0 && in.occ_chosen[p] >= 0) {
      EXPECT_NEAR(o.at(0, p * kJ + size_t(best), 0), o.at(0, p * kJ + size_t(in.occ_chosen[p]), 0), 1e-4)
          << "point " << p;
    }
  }
}

// Value of every term and the whole gradient; returns the worst directional error per network.
struct GradOutcome {
  double skinning = 0, occupancy = 0, f_cond = 0, f_delta = 0;
};

GradOutcome check_loss(bool mutate, LossWeights weights = {}) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  Problem s = make_setup(ctx);
  s.host.weights = weights;
  GeometryLoss loss(ctx, weights, training_broyden_options(), mutate);
  LossTerms dev;
  std::vector<float> grads;
  for (int run = 0; run < 2; ++run) {
    if (run == 1) {  // everything the first run wrote, poisoned
      nnref::poison(loss.normal_path().normals(ctx));
      const_cast<ocl::Buffer<float>&>(loss.occupancy_path().roots()).poison(q);
      const_cast<ocl::Buffer<float>&>(loss.normal_path().roots()).poison(q);
      const_cast<ocl::Buffer<float>&>(loss.normal_path().jacobian_inverse()).poison(q);
    }
    s.model->store().zero_grad(q);
    const LossTerms t = loss.evaluate(ctx, *s.model, s.frame, true);
    const auto g = s.model->store().download_grads(q);
    if (run == 1) {
      EXPECT_EQ(t.total(), dev.total()) << "the second run differs";
      EXPECT_TRUE(g == grads) << "the second run's gradient differs";
    }
    dev = t;
    grads = g;
  }
  const auto in = inputs_from(ctx, loss, s.frame);
  const LossTerms want = s.host.loss(s.theta, in);
  std::cout << "terms (device / host): occupancy " << dev.occupancy << " / " << want.occupancy << ", normal "
            << dev.normal << " / " << want.normal << ", bone " << dev.bone << " / " << want.bone << ", joint "
            << dev.joint << " / " << want.joint << ", surface " << dev.surface << " / " << want.surface
            << "\n";
  EXPECT_LT(rel(dev.occupancy, want.occupancy), 1e-4);
  EXPECT_LT(rel(dev.normal, want.normal), 1e-4);
  EXPECT_LT(rel(dev.bone, want.bone), 1e-4);
  EXPECT_LT(rel(dev.joint, want.joint), 1e-4);
  EXPECT_LT(rel(dev.surface, want.surface), 1e-4);
  for (double v : {want.occupancy, want.normal, want.bone}) EXPECT_GT(v, 1e-4);

  std::mt19937 rng(31);
  std::uniform_real_distribution<double> u(-1, 1);
  auto directional = [&](test::ParameterRange r) {
    double worst = 0;
    for (int dir = 0; dir < 2; ++dir) {
      std::vector<double> v(s.theta.size(), 0.0);
      double analytic = 0;
      for (size_t k = r.offset; k < r.offset + r.count; ++k) {
        v[k] = u(rng);
        analytic += v[k] * grads[k];
      }
      const double h = 1e-5;
      std::vector<double> tp(s.theta), tm(s.theta);
      for (size_t k = 0; k < v.size(); ++k) tp[k] += h * v[k], tm[k] -= h * v[k];
      const double numeric = (s.host.loss(tp, in).total() - s.host.loss(tm, in).total()) / (2 * h);
      std::cout << "  analytic " << analytic << ", finite difference " << numeric << "\n";
      worst = std::max(worst, rel(analytic, numeric));
    }
    return worst;
  };
  GradOutcome o;
  o.skinning = directional(s.host.skin);
  o.occupancy = directional(s.host.occ);
  o.f_cond = directional(s.host.cond);
  o.f_delta = directional(s.host.delta);
  std::cout << (mutate ? "MUTATED: " : "") << "relative gradient errors: skinning " << o.skinning
            << ", occupancy " << o.occupancy << ", f_cond " << o.f_cond << ", f_delta " << o.f_delta << "\n";
  return o;
}

TEST(AvatarLoss, TermsAndTheWholeGradientMatchTheHost) {
  const GradOutcome o = check_loss(false);
  EXPECT_LT(o.skinning, 5e-3);
  EXPECT_LT(o.occupancy, 5e-3);
  EXPECT_LT(o.f_cond, 5e-3);
  EXPECT_LT(o.f_delta, 5e-3);
}

// The same with the skinning-weight terms off: the skinning gradient is the implicit one alone
// (with them on it is dominated by the direct terms), and it must pass unmutated.
TEST(AvatarLoss, TheImplicitGradientAloneMatchesTheHost) {
  LossWeights w;
  w.joint = w.surface = 0;
  EXPECT_LT(check_loss(false, w).skinning, 5e-3);
}

TEST(AvatarLoss, AMutatedNormalAndImplicitGradientFailTheCheck) {
  // Without the skinning-weight terms, the skinning gradient is the implicit one alone.
  LossWeights w;
  w.joint = w.surface = 0;
  const GradOutcome o = check_loss(true, w);
  EXPECT_GT(o.skinning, 5e-2);
  EXPECT_GT(o.occupancy, 5e-2);
}

TEST(AvatarLoss, PartAwareInitialBonesArePaddedLists) {
  size_t inits = 0;
  const auto b = part_initial_bones({BodyPart::Face, BodyPart::Body}, inits);
  EXPECT_EQ(inits, 9u);
  EXPECT_EQ(b, (std::vector<int>{12, 15, 22, -1, -1, -1, -1, -1, -1, 0, 1, 2, 4, 5, 16, 17, 18, 19}));
  const auto h = part_initial_bones({BodyPart::Face, BodyPart::RightHand}, inits);
  EXPECT_EQ(inits, 16u);
  EXPECT_EQ(h[16], 21);
  EXPECT_EQ(h[31], 54);
  EXPECT_EQ(h[3], -1);
}

// Unused (−1) initial-bone slots are skipped by the path: the same choice with padding.
TEST(AvatarLoss, PaddedInitialBonesGiveTheSameLoss) {
  auto& ctx = test::context();
  Problem s = make_setup(ctx);
  GeometryLoss loss(ctx);
  const LossTerms a = loss.evaluate(ctx, *s.model, s.frame, false);
  GeometryFrame padded = s.frame;
  padded.inits = 5;
  auto pad = [](const std::vector<int>& in) {
    std::vector<int> out;
    for (size_t i = 0; i < in.size(); i += 3) out.insert(out.end(), {in[i], -1, in[i + 1], in[i + 2], -1});
    return out;
  };
  padded.init_bones = pad(s.frame.init_bones);
  padded.normal_init_bones = pad(s.frame.normal_init_bones);
  const LossTerms b = loss.evaluate(ctx, *s.model, padded, false);
  EXPECT_NEAR(a.occupancy, b.occupancy, 1e-6);
  EXPECT_NEAR(a.normal, b.normal, 1e-6);
}

TEST(AvatarLoss, MismatchedFrameIsNamed) {
  auto& ctx = test::context();
  Problem s = make_setup(ctx);
  GeometryLoss loss(ctx);
  s.frame.inside.pop_back();
  try {
    loss.evaluate(ctx, *s.model, s.frame, false);
    ADD_FAILURE() << "no error";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("occupancy samples"), std::string::npos) << e.what();
  }
}

}  // namespace
