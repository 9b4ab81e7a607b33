// The geometry stage (host/stages/train_geometry.hpp) on a tiny synthetic subject with a tiny
// preset: presets parse and refuse bad keys; --resume gives the same bits as an uninterrupted run;
// an injected NaN stops the run naming the step and leaves the last good checkpoint loadable; the
// finished avatar loads through the one avatar loader with its canonical mesh.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <numeric>
#include <sstream>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/avatar_motion.hpp"
#include "geometry/avatar/body_prior.hpp"
#include "geometry/avatar/occupancy_accuracy.hpp"
#include "geometry/avatar/geometry_step.hpp"
#include "geometry/deform/broyden_deformer.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/metrics.hpp"
#include "host/stages/extract.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"

namespace {
using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Per body vertex, the distance between LBS of the canonical body with a frame's relative bones
// (the body's own weights) and `fit`, the body fitted to that frame.
std::vector<double> canonical_lbs_error(const CanonicalBody& b, const SmplxPose& pose, const Vertices& fit) {
  const size_t J = b.joint_count(), V = b.shaped.vertex_count();
  const Eigen::MatrixXd w = b.shaped.weights.to_dense(J);
  const auto bones = b.relative_bones(pose);
  std::vector<double> error(V);
  for (size_t v = 0; v < V; ++v) {
    Eigen::Matrix4d t = Eigen::Matrix4d::Zero();
    for (size_t j = 0; j < J; ++j)
      if (w(Eigen::Index(v), Eigen::Index(j)) != 0)
        t += w(Eigen::Index(v), Eigen::Index(j)) * from_affine12(&bones[12 * j]);
    const Eigen::Vector4d x(b.canonical_vertices[3 * v], b.canonical_vertices[3 * v + 1],
                            b.canonical_vertices[3 * v + 2], 1.0);
    error[v] = ((t * x).head<3>() - fit.row(Eigen::Index(v)).transpose()).norm();
  }
  return error;
}

// The mean distance from the scan's vertices to the nearest vertex of `fit`.
double mean_scan_to_fit(ocl::Context& ctx, const TriangleMesh& scan, const Vertices& fit) {
  std::vector<float> fv;
  for (Eigen::Index v = 0; v < fit.rows(); ++v)
    for (int a = 0; a < 3; ++a) fv.push_back(float(fit(v, a)));
  const NearestResult near = nearest_points(ctx, scan.positions, fv);
  double mean = 0;
  for (float d2 : near.distance2) mean += std::sqrt(double(d2));
  return mean / double(near.distance2.size());
}

// Small enough that a step takes a fraction of a second on two cores.
nlohmann::json tiny_preset() { return test::tiny_geometry_preset(6, 2); }

class TrainGeometry : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test::temp_dir("train-geometry"));
    SynthRequest r;
    r.frames = 2;
    r.seed = 5;
    r.out = *dir_ / "subject";
    std::ostringstream log;
    synthesize(r, nullptr, log);
    std::ofstream(*dir_ / "tiny.json") << tiny_preset().dump(2);
  }
  static void TearDownTestSuite() { delete dir_; }

  static TrainGeometryRequest request(const std::string& out) {
    TrainGeometryRequest r;
    r.dataset = *dir_ / "subject";
    r.out = *dir_ / out;
    r.config = *dir_ / "tiny.json";
    r.finish = false;
    return r;
  }
  static fs::path* dir_;
};
fs::path* TrainGeometry::dir_ = nullptr;

TEST(GeometryPresets, ShippedPresetsParseRoundTripAndRefuseBadKeys) {
  ASSERT_EQ(geometry_preset_names(), (std::vector<std::string>{"cpu", "paper"}));
  for (const auto& name : geometry_preset_names()) {
    const GeometryPreset p = geometry_preset(name);
    EXPECT_EQ(p.name, name);
    EXPECT_GT(p.steps, 0u);
    EXPECT_EQ(GeometryPreset::from_json(p.to_json(), "round trip").hash(), p.hash()) << name;
    EXPECT_EQ(p.hash().size(), 64u);
    // The networks build for SMPL-X's tree.
    EXPECT_NO_THROW(p.avatar_config(nn::KinematicTree::smplx(), true)) << name;
  }
  // The paper preset is the reference's schedule and sizes.
  const GeometryPreset paper = geometry_preset("paper");
  EXPECT_EQ(paper.steps, 8000u);
  EXPECT_EQ(paper.broyden.max_iterations, 50);
  EXPECT_EQ(paper.networks["occupancy"]["hidden"], 512);
  EXPECT_NE(geometry_preset("cpu").hash(), paper.hash());

  nlohmann::json j = geometry_preset("cpu").to_json();
  j["training"]["stepz"] = 3;
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json", "training.stepz",
                          "unknown key");
  j = geometry_preset("cpu").to_json();
  j["sampling"].erase("noise");
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json", "sampling.noise",
                          "missing");
  j = geometry_preset("cpu").to_json();
  j["training"]["lr"] = -1;
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json", "training.lr",
                          "must be a number");
  j = geometry_preset("cpu").to_json();
  j["extraction"]["hands"] = "gloves";
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json", "extraction.hands",
                          "must be \"field\" or \"body\"");
  j["extraction"]["hands"] = std::string(100000, 'b');  // not echoed back whole
  try {
    GeometryPreset::from_json(j, "bad.json");
    ADD_FAILURE() << "a 100000-character hands value was accepted";
  } catch (const LoadError& e) {
    EXPECT_LT(std::string(e.what()).size(), 200u);
    EXPECT_NE(std::string(e.what()).find("100000-character"), std::string::npos) << e.what();
  }
  // Both shipped presets take the canonical hands from the body; a preset without the key (an
  // avatar from before it) means "field" and keeps its hash.
  EXPECT_EQ(geometry_preset("cpu").extraction.hands, "body");
  EXPECT_EQ(paper.extraction.hands, "body");
  j = geometry_preset("cpu").to_json();
  j["extraction"].erase("hands");
  const GeometryPreset without = GeometryPreset::from_json(j, "old.json");
  EXPECT_EQ(without.extraction.hands, "field");
  EXPECT_FALSE(without.to_json()["extraction"].contains("hands"));
  // frame.body_surface_vertices likewise: absent is 0 and is not written back.
  j = geometry_preset("cpu").to_json();
  j["frame"].erase("body_surface_vertices");
  const GeometryPreset no_body = GeometryPreset::from_json(j, "old.json");
  EXPECT_EQ(no_body.frame.body_surface_vertices, 0u);
  EXPECT_FALSE(no_body.to_json()["frame"].contains("body_surface_vertices"));
  j["frame"]["nearest_initial_bones"] = 56u;
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json",
                          "frame.nearest_initial_bones", "more than the skeleton's joints");
  j["frame"].erase("nearest_initial_bones");
  j["frame"]["body_surface_vertices"] = -3;
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json",
                          "frame.body_surface_vertices", "non-negative integer");
  // networks.fusion_frequencies: absent is the reference's 4 and is not written back; set, it
  // reaches the avatar's config, and the networks around the fusion must have its widths.
  EXPECT_EQ(geometry_preset("cpu").fusion_frequencies, 4u);
  EXPECT_FALSE(geometry_preset("cpu").to_json()["networks"].contains("fusion_frequencies"));
  j = geometry_preset("cpu").to_json();
  j["networks"]["fusion_frequencies"] = 4u;
  EXPECT_EQ(GeometryPreset::from_json(j, "same.json").hash(), geometry_preset("cpu").hash());
  j["networks"]["fusion_frequencies"] = 7u;
  try {
    GeometryPreset::from_json(j, "wide.json").avatar_config(nn::KinematicTree::smplx(), true);
    ADD_FAILURE() << "fusion_frequencies 7 with f_cond 27 wide was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("f_cond maps 73 -> 27, needs 73 -> 45"), std::string::npos)
        << e.what();
  }
  j["networks"]["f_cond"]["output"] = 45u;
  j["networks"]["f_delta"]["input"] = 90u;
  const GeometryPreset wide = GeometryPreset::from_json(j, "wide.json");
  EXPECT_EQ(wide.avatar_config(nn::KinematicTree::smplx(), true).fusion_frequencies, 7u);
  EXPECT_EQ(GeometryPreset::from_json(wide.to_json(), "round trip").hash(), wide.hash());
  EXPECT_NE(wide.hash(), geometry_preset("cpu").hash());
  j["networks"]["fusion_frequencies"] = 0u;
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json",
                          "networks.fusion_frequencies", "at least 1");
  j["networks"]["fusion_frequencies"] = "many";
  test::expect_load_error([&] { GeometryPreset::from_json(j, "bad.json"); }, "bad.json",
                          "networks.fusion_frequencies", "non-negative integer");
  EXPECT_THROW(geometry_preset("gpu"), std::invalid_argument);
}

// The training frames' spaces agree: LBS of the canonical body with a frame's relative bones and the
// body's own weights is the body fitted to that frame (the built-in body has no pose correctives, so
// only the expression differs), and the scan lies around that fit.
TEST_F(TrainGeometry, FramesBonesTakeTheCanonicalBodyOntoTheFit) {
  auto& ctx = test::context();
  const TrainingSubject s = prepare_training_subject(*dir_ / "subject");
  ASSERT_EQ(s.train.size() + s.test.size(), 2u);
  const CanonicalBody& b = s.body;
  const size_t J = b.joint_count(), V = b.shaped.vertex_count();
  const Eigen::MatrixXd w = b.shaped.weights.to_dense(J);
  for (const auto& frame : s.train) {
    SmplxPose neutral = frame.pose;
    neutral.expression = Eigen::VectorXd();
    const auto fit = pose_smplx(*b.body.smplx, neutral, b.pose_options);
    double worst = 0, total = 0;
    size_t far = 0;
    for (const double d : canonical_lbs_error(b, frame.pose, fit.vertices)) {
      worst = std::max(worst, d);
      total += d;
      far += d > 0.005 ? 1 : 0;
    }
    // Skinning the already-skinned canonical body blends twice where weights mix (the hips the Da
    // pose opens): the method's approximation, which the learned skinning field absorbs. Elsewhere
    // the two agree; a wrong bone (a frame or order mistake) would move whole limbs by decimetres.
    std::printf("%s: canonical LBS vs fit: mean %.2f mm, max %.1f mm, %zu of %zu vertices beyond 5 mm\n",
                frame.name.c_str(), 1e3 * total / double(V), 1e3 * worst, far, V);
    EXPECT_LT(total / double(V), 1e-3) << frame.name;
    EXPECT_LT(worst, 0.05) << frame.name;
    EXPECT_LT(double(far), 0.05 * double(V)) << frame.name;
    // The scan lies on the fit: clothes are millimetres to centimetres off the body.
    {
      const double mean = mean_scan_to_fit(ctx, read_training_scan(s, frame.scan), fit.vertices);
      std::printf("%s: scan to fit: mean %.1f mm\n", frame.name.c_str(), 1e3 * mean);
      EXPECT_LT(mean, 0.02) << frame.name;
    }
    // The frame's samples: occupancy points and labels, initial bones of the right width.
    SamplingSettings st;
    st.body = 200;
    st.face = 100;
    st.hand_each = 30;
    st.uniform = 30;
    st.surface = 200;
    SampleCache none{fs::path()};
    FrameBuildReport built;
    const GeometryFrame f = make_geometry_frame(ctx, s, frame, 0, st, FrameSettings{}, none, &built);
    EXPECT_EQ(f.x_d.size(), 3 * f.inside.size());
    EXPECT_EQ(f.init_bones.size(), f.inits * f.inside.size());
    EXPECT_EQ(f.inits, 16u);  // the hands' lists are the longest
    EXPECT_GT(built.normal, 10u);
    EXPECT_EQ(f.normal_init_bones.size(), f.inits * built.normal);
    EXPECT_EQ(built.joint, J);
    EXPECT_EQ(built.bone, 3 * (J - 1));
    EXPECT_EQ(f.surface_weights.size(), built.surface * J);
    const double inside = std::accumulate(f.inside.begin(), f.inside.end(), 0.0) / double(f.inside.size());
    EXPECT_GT(inside, 0.3);
    EXPECT_LT(inside, 0.7);

    // body_surface_vertices adds vertices of the rest of the body, each with the body's own weights.
    FrameSettings with_body;
    with_body.body_surface_vertices = 300;
    const GeometryFrame g = make_geometry_frame(ctx, s, frame, 0, st, with_body, none);
    const size_t detail = f.surface_x_c.size() / 3, added = g.surface_x_c.size() / 3 - detail;
    EXPECT_EQ(added, 300u);
    size_t on_body = 0;
    for (size_t k = detail; k < detail + added; ++k) {
      double best = 1e9;
      size_t v_best = 0;
      for (size_t v = 0; v < V; ++v) {
        double d = 0;
        for (int a = 0; a < 3; ++a)
          d +=
              std::pow(double(g.surface_x_c[3 * k + size_t(a)]) - b.canonical_vertices[3 * v + size_t(a)], 2);
        if (d < best) best = d, v_best = v;
      }
      ASSERT_LT(best, 1e-12);  // a canonical body vertex
      on_body += b.shaped.part_labels[v_best] == BodyPart::Body ? 1 : 0;
      for (size_t j = 0; j < J; ++j)
        EXPECT_NEAR(g.surface_weights[k * J + j], w(Eigen::Index(v_best), Eigen::Index(j)), 1e-6);
    }
    EXPECT_EQ(on_body, added);

    // nearest_initial_bones: per point the joints of largest weight at its nearest fitted vertex,
    // largest first, in place of the part lists.
    FrameSettings nearest;
    nearest.nearest_initial_bones = 3;
    const GeometryFrame h = make_geometry_frame(ctx, s, frame, 0, st, nearest, none);
    ASSERT_EQ(h.inits, 3u);
    ASSERT_EQ(h.init_bones.size(), 3 * h.inside.size());
    EXPECT_EQ(h.normal_init_bones.size(), 3 * built.normal);
    const auto fit_now = b.pose(frame.pose);
    size_t checked = 0;
    for (size_t p = 0; p < h.inside.size(); p += 7, ++checked) {
      const Eigen::RowVector3d x(h.x_d[3 * p], h.x_d[3 * p + 1], h.x_d[3 * p + 2]);
      Eigen::Index v;
      (fit_now.vertices.rowwise() - x).rowwise().squaredNorm().minCoeff(&v);
      double previous = 2;
      for (size_t i = 0; i < 3; ++i) {
        const int j = h.init_bones[3 * p + i];
        if (j < 0) break;
        const double wj = w(v, j);
        EXPECT_GT(wj, 0) << p;
        EXPECT_LE(wj, previous) << p;
        previous = wj;
      }
      Eigen::Index top;
      w.row(v).maxCoeff(&top);
      EXPECT_EQ(h.init_bones[3 * p], int(top)) << p;
    }
    EXPECT_GT(checked, 50u);
  }
}

// The body prior makes the occupancy field the canonical body: points 1 cm inside the canonical
// body's surface and on its bones are inside, points 2 cm outside are outside.
TEST_F(TrainGeometry, TheBodyPriorPutsTheCanonicalBodyInside) {
  auto& ctx = test::context();
  const TrainingSubject s = prepare_training_subject(*dir_ / "subject");
  const CanonicalBody& b = s.body;
  GeometryPreset preset = geometry_preset("cpu");
  AvatarModel model(ctx, preset.avatar_config(b.tree(), false), b.tree());
  model.initialize(ctx, 3);
  float lo[3], hi[3];
  b.canonical_box(0.1f, lo, hi);
  GridBox box;
  box.lower = Eigen::Vector3d(lo[0], lo[1], lo[2]);
  box.upper = Eigen::Vector3d(hi[0], hi[1], hi[2]);
  const BodyPriorReport r = fit_body_prior(ctx, model, b, box, preset.prior, 3);
  std::printf("prior: pool accuracy %.4f, skinning MSE %.5f -> %.5f, %.1f s\n", r.occupancy_accuracy,
              r.skinning_first, r.skinning_last, r.seconds);
  EXPECT_GT(r.occupancy_accuracy, 0.9);
  EXPECT_LT(r.skinning_last, 0.2 * r.skinning_first);
  // Offset points along the canonical body's normals.
  Vertices cv(Eigen::Index(b.canonical_vertices.size() / 3), 3);
  for (Eigen::Index v = 0; v < cv.rows(); ++v)
    for (int a = 0; a < 3; ++a) cv(v, a) = b.canonical_vertices[3 * size_t(v) + size_t(a)];
  const Vertices n = vertex_normals(cv, b.shaped.triangles);
  auto inside_fraction = [&](const std::vector<float>& pts) {
    nn::Tensor x(ctx, pts, pts.size() / 3, 3, 1, "probe");
    const auto occ = model.occupancy_forward(ctx, x, std::vector<float>(kConditionWidth, 0.0f), false)
                         .download(ctx.queue());
    size_t in = 0;
    for (float o : occ) in += o > 0 ? 1 : 0;
    return double(in) / double(occ.size());
  };
  std::vector<float> inner, outer;
  for (Eigen::Index v = 0; v < cv.rows(); v += 7)
    for (int a = 0; a < 3; ++a) {
      inner.push_back(float(cv(v, a) - 0.01 * n(v, a)));
      outer.push_back(float(cv(v, a) + 0.02 * n(v, a)));
    }
  std::vector<float> bones;
  for (size_t j = 0; j < b.joint_count(); ++j)
    if (b.shaped.joints[j].parent >= 0)
      for (int a = 0; a < 3; ++a)
        bones.push_back(0.5f * (b.canonical_joints[3 * j + size_t(a)] +
                                b.canonical_joints[3 * size_t(b.shaped.joints[j].parent) + size_t(a)]));
  const double fi = inside_fraction(inner), fo = inside_fraction(outer), fb = inside_fraction(bones);
  std::printf("inside: 1 cm in %.3f, 2 cm out %.3f, bone midpoints %.3f\n", fi, fo, fb);
  EXPECT_GT(fi, 0.8);
  EXPECT_LT(fo, 0.2);
  EXPECT_GT(fb, 0.5);  // the fingers' bones are thinner than the prior's detail

  // Through the training path: the same points posed to a frame by the body's own LBS, found again
  // by Broyden through the fitted skinning field, keep their side.
  const TrainingFrame& frame = s.train[0];
  const auto T = b.relative_bones(frame.pose);
  const Eigen::MatrixXd w = b.shaped.weights.to_dense(b.joint_count());
  std::vector<float> x_d, truth;
  std::vector<BodyPart> parts;
  for (int side = 0; side < 2; ++side) {
    const std::vector<float>& src = side == 0 ? inner : outer;
    for (size_t k = 0; k < src.size() / 3; ++k) {
      const Eigen::Index v = Eigen::Index(7 * k);
      Eigen::Matrix4d t = Eigen::Matrix4d::Zero();
      for (size_t j = 0; j < b.joint_count(); ++j)
        if (w(v, Eigen::Index(j)) != 0) t += w(v, Eigen::Index(j)) * from_affine12(&T[12 * j]);
      const Eigen::Vector4d x(src[3 * k], src[3 * k + 1], src[3 * k + 2], 1.0);
      const Eigen::Vector3d y = (t * x).head<3>();
      for (int a = 0; a < 3; ++a) x_d.push_back(float(y[a]));
      truth.insert(truth.end(), &src[3 * k], &src[3 * k] + 3);
      parts.push_back(b.shaped.part_labels[size_t(v)]);
    }
  }
  size_t inits = 0;
  const auto init = part_initial_bones(parts, inits);
  OccupancyPath path(ctx, preset.broyden);
  ocl::Buffer<float> bones_buf(ctx, T, "bones"), inv(ctx, invert_affine12(T), "inverse"), xd(ctx, x_d, "x_d");
  ocl::Buffer<int> ib(ctx, init, "init");
  const size_t P = x_d.size() / 3, half = inner.size() / 3;
  const auto logits = path.forward(ctx, model, bones_buf, inv, xd, P, ib, inits,
                                   std::vector<float>(kConditionWidth, 0.0f), false)
                          .download(ctx.queue());
  const auto roots = path.roots().download(ctx.queue());
  size_t in_ok = 0, out_ok = 0, none = 0, near = 0;
  for (size_t p = 0; p < P; ++p) {
    if (logits[p] <= -99) ++none;
    const bool in = logits[p] > 0;
    (p < half ? in_ok : out_ok) += (p < half) == in ? 1 : 0;
    double d = 0;
    for (int a = 0; a < 3; ++a) d += std::pow(double(roots[3 * p + size_t(a)]) - truth[3 * p + size_t(a)], 2);
    near += std::sqrt(d) < 0.01 ? 1 : 0;
  }
  std::printf(
      "posed: inside kept %.3f, outside kept %.3f, no root %zu, chosen root within 1 cm of the truth %.3f\n",
      double(in_ok) / double(half), double(out_ok) / double(P - half), none, double(near) / double(P));
  {
    AccuracyOptions ao;
    ao.broyden = preset.broyden;
    const auto acc = occupancy_accuracy(ctx, model, s, s.train, ao);
    std::printf("accuracy on the scan: balanced %.3f, inside %.3f of %zu, outside %.3f of %zu, no root %zu\n",
                acc.balanced, acc.inside_rate, acc.inside, acc.outside_rate, acc.outside, acc.no_root);
  }
  // Measured: 72% of the roots within 1 cm, 16% of the points without a root (where the fitted
  // weights and the double blending of the opened hips leave no exact root within 10 iterations;
  // 30 iterations or a 1e-4 tolerance change little), sides kept 73% / 99%.
  EXPECT_GT(double(near) / double(P), 0.6);
  EXPECT_LT(double(none), 0.25 * double(P));
  EXPECT_GT(double(in_ok) / double(half), 0.6);
  EXPECT_GT(double(out_ok) / double(P - half), 0.9);
}

TEST_F(TrainGeometry, ResumeGivesTheBitsOfAnUninterruptedRun) {
  auto& ctx = test::context();
  std::ostringstream log;
  TrainGeometryRequest whole = request("whole");
  const auto a = train_geometry(ctx, whole, log);
  EXPECT_EQ(a.steps_done, 6u);
  EXPECT_TRUE(a.complete);

  TrainGeometryRequest part = request("parts");
  part.stop_after = 3;  // stops between checkpoints: the stop itself is checkpointed
  const auto b1 = train_geometry(ctx, part, log);
  EXPECT_EQ(b1.steps_done, 3u);
  EXPECT_FALSE(b1.complete);
  EXPECT_EQ(read_avatar_manifest(part.out).training.checkpoint, "checkpoints/step-0000003.ckpt");
  part.stop_after = 0;
  part.resume = true;
  const auto b2 = train_geometry(ctx, part, log);
  EXPECT_EQ(b2.steps_done, 6u);
  EXPECT_EQ(b2.steps_this_run, 3u);

  const std::string final_a = bytes_of(whole.out / "checkpoints/step-0000006.ckpt");
  ASSERT_GT(final_a.size(), 1000u);
  EXPECT_TRUE(final_a == bytes_of(part.out / "checkpoints/step-0000006.ckpt"))
      << "resumed parameters differ from the uninterrupted run's";
  // The loss record holds each step once.
  std::ifstream in(part.out / "loss.jsonl");
  std::string line;
  std::vector<size_t> steps;
  while (std::getline(in, line)) steps.push_back(nlohmann::json::parse(line)["step"].get<size_t>());
  EXPECT_EQ(steps, (std::vector<size_t>{0, 1, 2, 3, 4, 5}));
  // Only the last two checkpoints are kept.
  size_t files = 0;
  for (const auto& e : fs::directory_iterator(part.out / "checkpoints"))
    files += e.path().extension() == ".ckpt";
  EXPECT_EQ(files, 2u);
  // An existing avatar is not overwritten by accident.
  EXPECT_THROW(train_geometry(ctx, request("whole"), log), std::runtime_error);
}

TEST_F(TrainGeometry, AnInjectedNanStopsTheRunAndKeepsTheLastGoodCheckpoint) {
  auto& ctx = test::context();
  std::ostringstream log;
  TrainGeometryRequest r = request("nan");
  r.inject_nan_at = 3;
  try {
    train_geometry(ctx, r, log);
    FAIL() << "a NaN parameter did not stop the run";
  } catch (const NonFiniteLoss& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("step 3"), std::string::npos) << what;
    EXPECT_NE(what.find("step-0000002.ckpt"), std::string::npos) << what;
  }
  const AvatarManifest m = read_avatar_manifest(r.out);
  EXPECT_EQ(m.training.steps_done, 2u);
  EXPECT_EQ(m.training.checkpoint, "checkpoints/step-0000002.ckpt");
  LoadedAvatar a = load_avatar(ctx, r.out);
  for (float v : a.model->store().params().download(ctx.queue())) ASSERT_TRUE(std::isfinite(v));
  // Resuming from it (without the NaN) completes.
  r.inject_nan_at = -1;
  r.resume = true;
  EXPECT_TRUE(train_geometry(ctx, r, log).complete);
}

TEST_F(TrainGeometry, AFinishedAvatarHasItsMeshAndLoadsAlone) {
  auto& ctx = test::context();
  std::ostringstream log;
  TrainGeometryRequest r = request("finished");
  r.finish = true;
  const auto report = train_geometry(ctx, r, log);
  ASSERT_TRUE(report.extraction.has_value()) << log.str();
  ASSERT_TRUE(report.accuracy.has_value());
  EXPECT_GT(report.accuracy_points, 100u);
  LoadedAvatar a = load_avatar(ctx, r.out, true);
  EXPECT_EQ(a.manifest.preset.name, "test-tiny");
  EXPECT_EQ(a.manifest.preset_hash, a.manifest.preset.hash());
  EXPECT_EQ(a.manifest.joint_names.size(), 55u);
  EXPECT_GT(a.canonical.vertex_count(), 100u);
  EXPECT_TRUE(a.manifest.results.contains("accuracy"));
  EXPECT_TRUE(fs::exists(r.out / "train.log"));
  // The canonical mesh checks, measured on the mesh as written.
  ASSERT_TRUE(a.manifest.results.contains("canonical_checks"));
  const auto& checks = a.manifest.results["canonical_checks"];
  EXPECT_EQ(checks["euler_characteristic"].get<long>(),
            mesh_topology(mesh_triangles(a.canonical)).euler_characteristic());
  EXPECT_EQ(checks["passed"].get<bool>(), checks["failures"].empty());
  EXPECT_EQ(checks["hands"]["left"]["piece_of_finger"].size(), 5u);
  EXPECT_NE(bytes_of(r.out / "train.log").find("canonical mesh checks: kept"), std::string::npos);

  // `extract` of the avatar folder: its own field in its own box, the checks in the summary; the
  // avatar's canonical.ply untouched.
  const std::string before = bytes_of(r.out / "canonical.ply");
  ExtractRequest er;
  er.network = r.out;
  er.out = *dir_ / "re-extracted.ply";
  er.resolution = 32;
  const ExtractReport ex = extract_mesh(ctx, er, log);
  EXPECT_NE(ex.summary.find("canonical mesh checks: kept"), std::string::npos) << ex.summary;
  EXPECT_GT(read_ply(er.out).vertex_count(), 50u);
  EXPECT_EQ(bytes_of(r.out / "canonical.ply"), before);

  // A damaged manifest is refused by name.
  fs::copy(r.out, *dir_ / "damaged", fs::copy_options::recursive);
  nlohmann::json j = nlohmann::json::parse(bytes_of(*dir_ / "damaged" / "avatar.json"));
  j["preset"]["training"]["steps"] = 7;  // the hash no longer matches
  std::ofstream(*dir_ / "damaged" / "avatar.json") << j.dump();
  test::expect_load_error([&] { load_avatar(ctx, *dir_ / "damaged"); }, "avatar.json", "preset_hash",
                          "does not match");
  j["preset"]["training"]["steps"] = 6;
  j["training"]["steps_done"] = 1e30;  // a huge count, as a float
  std::ofstream(*dir_ / "damaged" / "avatar.json") << j.dump();
  test::expect_load_error([&] { load_avatar(ctx, *dir_ / "damaged"); }, "avatar.json", "training.steps_done",
                          "non-negative integer");
  j["training"]["steps_done"] = 6;
  // A preset that hashes right but whose networks do not fit together is refused by name too.
  nlohmann::json wide = j;
  wide["preset"]["training"]["steps"] = 6u;
  wide["preset"]["networks"]["fusion_frequencies"] = 7u;
  wide["preset_hash"] = GeometryPreset::from_json(wide["preset"], "wide").hash();
  std::ofstream(*dir_ / "damaged" / "avatar.json") << wide.dump();
  test::expect_load_error([&] { load_avatar(ctx, *dir_ / "damaged"); }, "avatar.json", "preset.networks",
                          "f_cond maps 73 -> 27, needs 73 -> 45");
  fs::remove(*dir_ / "damaged" / "checkpoints" / "step-0000006.ckpt");
  j["preset"]["training"]["steps"] = 6;
  std::ofstream(*dir_ / "damaged" / "avatar.json") << j.dump();
  test::expect_load_error([&] { load_avatar(ctx, *dir_ / "damaged"); }, "avatar.json", "training.checkpoint",
                          "does not exist");
}

// A glTF rig (the CC0 MakeHuman body and its joint map) trains through its SMPL-X-layout proxy:
// the frames' bones take the canonical body onto the rig's fit, the scan lies on that fit, and the
// finished avatar carries copies of the rig and its map, so it loads with the subject gone.
TEST(TrainGeometryRig, AMakeHumanSubjectTrainsAndItsAvatarStandsAlone) {
  REQUIRE_SHARED("bodies/makehuman-cc0.glb");
  auto& ctx = test::context();
  const fs::path dir = test::temp_dir("train-geometry-rig");
  SynthRequest sr;
  sr.frames = 2;
  sr.seed = 3;
  sr.body = test::shared_data("bodies/makehuman-cc0.glb");
  sr.out = dir / "subject";
  std::ostringstream log;
  synthesize(sr, nullptr, log);
  std::ofstream(dir / "tiny.json") << tiny_preset().dump(2);

  const TrainingSubject s = prepare_training_subject(dir / "subject");
  const CanonicalBody& b = s.body;
  ASSERT_TRUE(b.rig_driven());
  ASSERT_EQ(b.joint_count(), 55u);
  const size_t V = b.shaped.vertex_count();
  for (const auto& frame : s.train) {
    const auto fit = b.pose(frame.pose);
    const std::vector<double> error = canonical_lbs_error(b, frame.pose, fit.vertices);
    double total = 0, worst_part[4] = {0, 0, 0, 0}, mean_part[4] = {0, 0, 0, 0};
    size_t count_part[4] = {0, 0, 0, 0};
    for (size_t v = 0; v < V; ++v) {
      const double d = error[v];
      total += d;
      const int part = int(b.shaped.part_labels[v]);
      worst_part[part] = std::max(worst_part[part], d);
      mean_part[part] += d;
      count_part[part] += 1;
    }
    for (int k = 0; k < 4; ++k) {
      std::printf("%s, %s: canonical LBS vs fit: mean %.2f mm, max %.1f mm (%zu vertices)\n",
                  frame.name.c_str(), body_part_name(BodyPart(k)),
                  1e3 * mean_part[k] / double(std::max<size_t>(1, count_part[k])), 1e3 * worst_part[k],
                  count_part[k]);
      // Only the hips, which the Da pose opens, blend twice; the face and hands follow the fit.
      if (BodyPart(k) != BodyPart::Body) {
        EXPECT_GT(count_part[k], 100u);
        EXPECT_LT(mean_part[k] / double(count_part[k]), 5e-4) << frame.name << " " << k;
      }
    }
    EXPECT_LT(total / double(V), 2e-3) << frame.name;  // blended twice at the hips, as on SMPL-X
    EXPECT_LT(mean_scan_to_fit(ctx, read_training_scan(s, frame.scan), fit.vertices), 0.02) << frame.name;
  }

  TrainGeometryRequest r;
  r.dataset = dir / "subject";
  r.out = dir / "avatar";
  r.config = dir / "tiny.json";
  train_geometry(ctx, r, log);
  fs::rename(dir / "avatar", dir / "moved");
  // A pose of the subject, with the root moved so that the translation is large enough to tell
  // a scaled one from the rig's own.
  {
    std::ifstream in(dir / "subject" / "poses" / "f0001.json");
    nlohmann::json pose = nlohmann::json::parse(in);
    pose["transl"] = {0.3, -0.2, 0.5};
    std::ofstream(dir / "own_pose.json") << pose.dump();
  }
  fs::remove_all(dir / "subject");
  LoadedAvatar a = load_avatar(ctx, dir / "moved", true);
  EXPECT_EQ(a.manifest.body_type, "gltf");
  EXPECT_TRUE(fs::exists(dir / "moved" / a.manifest.body_joint_map));
  EXPECT_TRUE(a.body.rig_driven());
  EXPECT_GT(a.canonical.vertex_count(), 100u);

  // A motion made on the SMPL-X skeleton travels scaled to the rig's bone lengths; the rig's own
  // poses (--own-poses) keep their metres.
  EXPECT_GT(std::abs(a.body.rig_translation_scale - 1.0), 0.01) << "the scale would not tell the two apart";
  AvatarMotionRequest mr;
  mr.file = dir / "own_pose.json";
  mr.up = UpAxis::Y;
  const Eigen::Vector3d skeleton_motion = load_avatar_motion(a, mr).motion.frames.at(0).transl;
  mr.own_poses = true;
  const Eigen::Vector3d own_pose = load_avatar_motion(a, mr).motion.frames.at(0).transl;
  EXPECT_LT((own_pose - Eigen::Vector3d(0.3, -0.2, 0.5)).norm(), 1e-12) << own_pose.transpose();
  EXPECT_LT((skeleton_motion - a.body.rig_translation_scale * own_pose).norm(), 1e-12);
  fs::remove(dir / "moved" / a.manifest.body_joint_map);
  test::expect_load_error([&] { load_avatar(ctx, dir / "moved"); }, "avatar.json", "body.joint_map",
                          "does not exist");
}

}  // namespace

// extraction.decimate_to: the canonical mesh is the marched surface decimated to the budget, still
// closed, with unit normals, and the key is written only when set (so older presets keep their hash).
TEST_F(TrainGeometry, DecimatedExtractionKeepsAClosedMeshWithinTheBudget) {
  auto& ctx = test::context();
  nlohmann::json p = nlohmann::json::parse(tiny_preset().dump());  // as read from a file (unsigned counts)
  const std::string plain_hash = GeometryPreset::from_json(p, "tiny").hash();
  EXPECT_FALSE(GeometryPreset::from_json(p, "tiny").to_json()["extraction"].contains("decimate_to"));
  p["extraction"]["decimate_to"] = 0u;
  EXPECT_EQ(GeometryPreset::from_json(p, "tiny").hash(), plain_hash) << "decimate_to 0 changed the hash";
  p["extraction"]["decimate_to"] = 50u;
  test::expect_load_error([&] { GeometryPreset::from_json(p, "tiny.json"); }, "tiny.json",
                          "extraction.decimate_to", "at least 100");
  p["extraction"]["decimate_to"] = 400u;
  std::ofstream(*dir_ / "tiny-decimated.json") << p.dump(2);
  std::ostringstream log;
  TrainGeometryRequest r = request("decimated");
  r.config = *dir_ / "tiny-decimated.json";
  r.finish = true;
  const auto report = train_geometry(ctx, r, log);
  ASSERT_TRUE(report.extraction.has_value()) << log.str();
  EXPECT_GT(report.extraction->marched_vertices, 800u) << "the test needs a mesh finer than the budget";
  EXPECT_LE(report.extraction->vertices, 400u);
  EXPECT_GT(report.extraction->vertices, 300u);
  const TriangleMesh m = read_ply(r.out / "canonical.ply");
  EXPECT_EQ(m.vertex_count(), report.extraction->vertices);
  Triangles t(Eigen::Index(m.triangle_count()), 3);
  for (size_t i = 0; i < m.triangle_count(); ++i)
    for (int a = 0; a < 3; ++a) t(Eigen::Index(i), a) = int(m.triangles[3 * i + size_t(a)]);
  EXPECT_TRUE(mesh_topology(t).closed_manifold());
  for (size_t v = 0; v < m.vertex_count(); ++v)
    ASSERT_NEAR(std::hypot(m.normals[3 * v], m.normals[3 * v + 1], m.normals[3 * v + 2]), 1.0, 1e-4)
        << "vertex " << v;
}
