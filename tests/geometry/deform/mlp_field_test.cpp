// The skinning MLP as the deformer's field: fitted to a real body's weights (the fitted error is
// printed), the round trip with the MLP in the Broyden loop, and the gradients that reach the
// MLP's parameters through a root (implicit differentiation) and through the skinning grid.
#include <gtest/gtest.h>

#include <functional>
#include <random>

#include "geometry/deform/device_kinematics.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/deform/initial_bones.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/deform/mlp_deformer.hpp"
#include "geometry/fields/skinning_field.hpp"
#include "geometry/deform/skinning_grid.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

nn::MlpConfig skinning_config(size_t logits, size_t hidden = 128, size_t layers = 5) {
  auto c =
      nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn" / "configs" / "skinning.json");
  c.output = logits;
  c.hidden = hidden;
  c.layers = layers;
  return c;
}

double dot(const std::vector<float>& a, const std::vector<float>& b) {
  double s = 0;
  for (size_t i = 0; i < a.size(); ++i) s += double(a[i]) * b[i];
  return s;
}

TEST(MlpField, FitsTheBodyAndInvertsItsOwnDeformation) {
  const auto glb = test::shared_dir() / "data" / "bodies" / "makehuman-cc0.glb";
  if (!std::filesystem::exists(glb)) GTEST_SKIP() << "needs ../shared/data";
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const BodyModel body = load_gltf_skin(glb).body;
  const size_t J = body.joint_count(), V = body.vertex_count();
  auto tree = kinematic_tree(body);
  nn::ParameterStore store;
  SkinningField field(ctx, store, skinning_config(tree.logits()), tree);
  store.allocate(ctx);
  field.initialize(ctx, 42);
  const auto fit = fit_to_body(ctx, field, store, body);  // 1200 Adam steps of 1024 points
  std::cout << "skinning MLP fitted to the MakeHuman weights in " << fit.steps << " steps (" << fit.seconds
            << " s): mean |w - w_body| summed over joints " << fit.mean_abs_error
            << " per vertex, largest single error " << fit.max_abs_error << ", final MSE " << fit.final_loss
            << "\n";
  EXPECT_LT(fit.mean_abs_error, 0.3);  // measured 0.21 (and a largest single error of 0.84, at a fingertip)

  // Pose: elbows and knees 70°, shoulders and hips 60°.
  std::vector<float> aa = DeviceSkeleton::rest_axis_angles(body);
  auto bend = [&](const std::string& name, Eigen::Vector3d r) {
    const int j = body.find_joint(name);
    ASSERT_GE(j, 0);
    for (int k = 0; k < 3; ++k) aa[3 * size_t(j) + size_t(k)] = float(r[k]);
  };
  for (const char* s : {"_l", "_r"}) {
    const double side = std::string(s) == "_l" ? 1 : -1;
    bend(std::string("lowerarm") + s, Eigen::Vector3d(0, side * 70 * M_PI / 180, 0));
    bend(std::string("upperarm") + s, Eigen::Vector3d(M_PI / 3, 0, side * 0.3));
    bend(std::string("calf") + s, Eigen::Vector3d(70 * M_PI / 180, 0, 0));
    bend(std::string("thigh") + s, Eigen::Vector3d(-M_PI / 3, 0, side * 0.2));
  }
  DeviceSkeleton skel(ctx, body);
  ocl::Buffer<float> d_aa(ctx, aa, "pose"), none(ctx, 0, "no world"), T(ctx, 12 * J, "T"),
      JW(ctx, 12 * J, "JW");
  skel.skinning_transforms(d_aa, none, 1, T, JW);
  const auto bones = T.download(q);
  ocl::Buffer<float> inv(ctx, invert_affine12(bones), "inverse bones");

  // Canonical points on and near the body, half of them where the bent joints' weights split.
  const auto dense = body.weights.to_dense(J);
  std::vector<int> bent;
  for (const char* name :
       {"lowerarm_l", "lowerarm_r", "upperarm_l", "upperarm_r", "calf_l", "calf_r", "thigh_l", "thigh_r"})
    bent.push_back(body.find_joint(name));
  std::mt19937 rng(9);
  std::normal_distribution<double> noise(0.0, 0.01);
  const size_t n = 1500;
  std::vector<float> xc;
  while (xc.size() < 3 * n) {
    const size_t v = rng() % V;
    double split = 0;
    for (int j : bent)
      split = std::max(split, std::min(dense(Eigen::Index(v), j), 1 - dense(Eigen::Index(v), j)));
    if (split < 0.15 && xc.size() % 2 == 0 && rng() % 3 != 0) continue;
    for (int k = 0; k < 3; ++k) xc.push_back(float(body.template_vertices(Eigen::Index(v), k) + noise(rng)));
  }
  // Deform them with the fitted field: x_d = LBS(x_c; w(x_c)).
  nn::Tensor txc(ctx, xc, n, 3, 1, "x_c");
  const nn::Tensor& wc = field.evaluate(ctx, txc);
  LinearBlendSkinning lbs(ctx);
  ocl::Buffer<float> xd(ctx, 3 * n, "x_d");
  lbs.forward(txc.buffer(), wc.buffer(), T, n, J, xd);
  const auto hxd = xd.download(q);

  std::vector<float> rest(3 * V), w(V * J);
  for (size_t v = 0; v < V; ++v)
    for (int k = 0; k < 3; ++k) rest[3 * v + size_t(k)] = float(body.template_vertices(Eigen::Index(v), k));
  for (size_t v = 0; v < V; ++v)
    for (size_t j = 0; j < J; ++j) w[v * J + j] = float(dense(Eigen::Index(v), Eigen::Index(j)));
  ocl::Buffer<float> dr(ctx, rest, "rest"), dw(ctx, w, "w"), posed(ctx, 3 * V, "posed");
  lbs.forward(dr, dw, T, V, J, posed);
  const size_t inits = 8;
  const auto init = initial_bones_from_nearest_vertex(ctx, body, posed.download(q), hxd, inits);
  ocl::Buffer<int> d_init(ctx, init, "init bones");

  BroydenOptions opt;
  opt.max_iterations = 50;
  opt.converged = 1e-5f;
  opt.diverged = 1.0f;
  MlpDeformer deformer(ctx, opt);
  DeformerRoots roots;
  deformer.solve(field, T, inv, xd, n, d_init, inits, roots);
  const auto r = roots.x.download(q);
  const auto valid = roots.valid.download(q);
  size_t recovered = 0;
  for (size_t i = 0; i < n; ++i) {
    double best = 1e9;
    for (size_t a = 0; a < inits; ++a)
      if (valid[i * inits + a]) {
        const size_t k = i * inits + a;
        best = std::min(
            best, std::sqrt(std::pow(r[3 * k] - xc[3 * i], 2) + std::pow(r[3 * k + 1] - xc[3 * i + 1], 2) +
                            std::pow(r[3 * k + 2] - xc[3 * i + 2], 2)));
      }
    recovered += best < 1e-4;
  }
  std::cout << "MLP-field round trip: " << recovered << " of " << n << " recovered within 1e-4 m, "
            << deformer.last_evaluations() << " field evaluations\n";
  EXPECT_GE(double(recovered) / double(n), 0.995);
}

// The gradient already in the store's gradients, dotted with a random parameter direction v, and
// the central difference of `loss` along v; the parameters are restored afterwards.
std::pair<double, double> directional_derivatives(ocl::Queue& q, nn::ParameterStore& store, std::mt19937& rng,
                                                  const std::function<double()>& loss, float h = 1e-3f) {
  std::uniform_real_distribution<float> u(-1, 1);
  const auto grad = store.download_grads(q);
  const auto theta = store.download_params(q);
  std::vector<float> v(theta.size());
  for (auto& e : v) e = u(rng);
  auto at = [&](float s) {
    std::vector<float> t(theta);
    for (size_t k = 0; k < t.size(); ++k) t[k] += s * v[k];
    store.upload_params(q, t);
    return loss();
  };
  const double numeric = (at(h) - at(-h)) / (2.0 * h);
  store.upload_params(q, theta);
  return {dot(grad, v), numeric};
}

// A small rig and field for the gradient checks: a 3-joint chain bent at two joints.
struct SmallProblem {
  nn::KinematicTree tree{std::vector<int>{-1, 0, 1}};
  nn::ParameterStore store;
  std::unique_ptr<SkinningField> field;
  std::vector<float> bones;
  explicit SmallProblem(ocl::Context& ctx) {
    field = std::make_unique<SkinningField>(ctx, store, skinning_config(tree.logits(), 16, 2), tree);
    store.allocate(ctx);
    field->initialize(ctx, 7);
    bones.resize(36);
    Eigen::Matrix4d t = Eigen::Matrix4d::Identity();
    to_affine12(t, &bones[0]);
    for (int j = 1; j < 3; ++j) {
      Eigen::Matrix4d to = Eigen::Matrix4d::Identity(), back = Eigen::Matrix4d::Identity(),
                      rot = Eigen::Matrix4d::Identity();
      to(0, 3) = 0.3 * j;
      back(0, 3) = -0.3 * j;
      rot.block<3, 3>(0, 0) =
          Eigen::AngleAxisd(0.5, Eigen::Vector3d(0.2, 0.3, 1).normalized()).toRotationMatrix();
      t = t * to * rot * back;
      to_affine12(t, &bones[size_t(12 * j)]);
    }
  }
};

// sum c . x_c(theta) for roots solved by the MLP deformer; `nearest` picks the root per point.
double root_loss(ocl::Context& ctx, SmallProblem& p, const std::vector<float>& xd,
                 const std::vector<float>& c, std::vector<float>* roots_out,
                 const std::vector<float>* nearest) {
  const size_t n = xd.size() / 3, inits = 3;
  ocl::Buffer<float> T(ctx, p.bones, "T"), inv(ctx, invert_affine12(p.bones), "inv"), dxd(ctx, xd, "x_d");
  std::vector<int> init;
  for (size_t i = 0; i < n; ++i) init.insert(init.end(), {0, 1, 2});
  ocl::Buffer<int> dinit(ctx, init, "init");
  BroydenOptions opt;
  opt.max_iterations = 60;
  opt.converged = 2e-7f;
  opt.diverged = 2.0f;
  MlpDeformer d(ctx, opt);
  DeformerRoots r;
  d.solve(*p.field, T, inv, dxd, n, dinit, inits, r);
  const auto x = r.x.download(ctx.queue());
  const auto valid = r.valid.download(ctx.queue());
  double loss = 0;
  for (size_t i = 0; i < n; ++i) {
    size_t pick = inits;
    double best = 1e30;
    for (size_t a = 0; a < inits; ++a) {
      if (!valid[i * inits + a]) continue;
      double dist = a;  // without a reference: the first valid root
      if (nearest)
        dist = std::pow(x[3 * (i * inits + a)] - (*nearest)[3 * i], 2) +
               std::pow(x[3 * (i * inits + a) + 1] - (*nearest)[3 * i + 1], 2) +
               std::pow(x[3 * (i * inits + a) + 2] - (*nearest)[3 * i + 2], 2);
      if (dist < best) best = dist, pick = a;
    }
    EXPECT_LT(pick, inits) << "point " << i << " has no root";
    if (pick == inits) return NAN;
    for (int k = 0; k < 3; ++k) {
      loss += double(c[3 * i + size_t(k)]) * x[3 * (i * inits + pick) + size_t(k)];
      if (roots_out) roots_out->push_back(x[3 * (i * inits + pick) + size_t(k)]);
    }
  }
  return loss;
}

// Relative error of the implicit gradient along a random parameter direction.
double implicit_gradient_error(bool mutate) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  SmallProblem p(ctx);
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1, 1);
  const size_t n = 24;
  std::vector<float> xc(3 * n), c(3 * n);
  for (size_t i = 0; i < n; ++i) {
    xc[3 * i] = 0.1f + 0.5f * (u(rng) + 1) * 0.5f;
    xc[3 * i + 1] = 0.05f * u(rng);
    xc[3 * i + 2] = 0.05f * u(rng);
  }
  for (auto& v : c) v = u(rng);
  // x_d = LBS(x_c; w(x_c)) with the field itself.
  nn::Tensor txc(ctx, xc, n, 3, 1, "x_c");
  const auto& w = p.field->evaluate(ctx, txc);
  ocl::Buffer<float> T(ctx, p.bones, "T"), xd(ctx, 3 * n, "x_d");
  LinearBlendSkinning(ctx).forward(txc.buffer(), w.buffer(), T, n, 3, xd);
  const auto hxd = xd.download(q);

  std::vector<float> base;
  const double l0 = root_loss(ctx, p, hxd, c, &base, nullptr);
  if (!std::isfinite(l0)) return 1e9;
  // analytic: dL/dtheta by the implicit gradient at the chosen roots
  BroydenOptions opt;
  opt.mutate_backward = mutate;
  MlpDeformer d(ctx, opt);
  ocl::Buffer<float> dxc(ctx, base, "roots"), gx(ctx, c, "dL/dx_c");
  ocl::Buffer<int> chosen(ctx, std::vector<int>(n, 0), "chosen");
  p.store.zero_grad(q);
  d.backward(*p.field, T, dxc, chosen, gx, n);
  const auto [analytic, numeric] =
      directional_derivatives(q, p.store, rng, [&] { return root_loss(ctx, p, hxd, c, nullptr, &base); });
  std::cout << "implicit gradient along a random direction: analytic " << analytic << ", finite difference "
            << numeric << (mutate ? " (mutated backward)" : "") << "\n";
  return std::fabs(analytic - numeric) / std::max(1e-6, std::fabs(numeric));
}

TEST(MlpField, ImplicitGradientReachesTheParameters) { EXPECT_LT(implicit_gradient_error(false), 2e-2); }

TEST(MlpField, ABrokenImplicitGradientFailsTheCheck) { EXPECT_GT(implicit_gradient_error(true), 3e-3); }

// weights() (inference: the fused MLP forward where the config allows) gives the weights of
// evaluate() — on the reference 5 × 128 (fused) and on a 256-wide field (the fallback).
TEST(MlpField, InferenceWeightsMatchTheTrainingPath) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  const auto tree = nn::KinematicTree::smplx();
  for (const size_t hidden : {size_t(128), size_t(256)}) {
    SCOPED_TRACE("hidden " + std::to_string(hidden));
    nn::ParameterStore store;
    SkinningField field(ctx, store, skinning_config(tree.logits(), hidden, hidden == 128 ? 5 : 2), tree);
    store.allocate(ctx);
    field.initialize(ctx, 5);
    EXPECT_EQ(nn::FusedMlpForward::supports(field.mlp()), hidden == 128);
    const size_t P = 777;
    const auto xs = test::random_floats(3 * P, 21, -0.9f, 0.9f);
    const nn::Tensor x(ctx, xs, P, 3, 1, "x");
    const auto want = field.evaluate(ctx, x, false).download(q);
    const auto got = field.weights(ctx, x).download(q);
    ASSERT_EQ(got.size(), want.size());
    size_t bad = 0;
    for (size_t i = 0; i < want.size(); ++i)
      if (!(std::fabs(got[i] - want[i]) <= 1e-5)) ++bad;
    EXPECT_EQ(bad, 0u);
  }
}

TEST(MlpField, GridGradientReachesTheParameters) {
  auto& ctx = test::context();
  auto& q = ctx.queue();
  SmallProblem p(ctx);
  GridSpec spec;
  spec.lo = Eigen::Vector3f(-0.1f, -0.3f, -0.3f);
  spec.hi = Eigen::Vector3f(1.0f, 0.3f, 0.3f);
  spec.nx = 7;
  spec.ny = 5;
  spec.nz = 4;
  SkinningGrid grid(ctx, spec, 3);
  ocl::Buffer<float> T(ctx, p.bones, "T");
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(-1, 1);
  std::vector<float> G(12 * spec.nodes());
  for (auto& g : G) g = u(rng);
  auto loss = [&] {
    grid.set_weights_from_field(*p.field);
    grid.blend(T);
    return dot(grid.transforms().download(q), G);
  };
  loss();
  ocl::Buffer<float> dG(ctx, G, "dL/dA"), dW(ctx, spec.nodes() * 3, "dL/dW");
  grid.blend_backward(dG, T, dW);
  p.store.zero_grad(q);
  grid.field_backward(*p.field, dW);
  const auto [analytic, numeric] = directional_derivatives(q, p.store, rng, loss);
  EXPECT_NEAR(analytic, numeric, 1e-2 * std::fabs(numeric))
      << "analytic " << analytic << ", numeric " << numeric;
}

}  // namespace
