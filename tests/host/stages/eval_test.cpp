// The eval stage (host/stages/eval.hpp) on a 2-frame synthetic subject and an avatar trained a few
// steps (3) with a tiny preset: the known answers (a mesh against itself: CD 0, NC 1, IoU 1; the oracle,
// LBS of synth's fold-free truth, lands on the scans within the folds synth adds), every row, frame
// and part in metrics.json with finite numbers, the same bits for the same avatar as baseline, the
// delta switched off changing the posed mesh, no oracle without ground truth, and bad requests refused.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/avatar_posing.hpp"
#include "geometry/avatar/frame_posing.hpp"
#include "geometry/avatar/training_data.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/nearest_point.hpp"
#include "host/base/errors.hpp"
#include "host/stages/eval.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"

namespace {
using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

// As tests/host/stages/train_geometry_test.cpp: a step takes a fraction of a second on two cores.
nlohmann::json tiny_preset() { return test::tiny_geometry_preset(3, 3); }

MetricsOptions small_metrics() {
  MetricsOptions m;
  m.samples = 1000;
  m.volume_samples = 5000;
  return m;
}

class Eval : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(test::temp_dir("eval"));
    SynthRequest s;
    s.frames = 2;
    s.seed = 5;
    s.out = *dir_ / "subject";
    std::ostringstream log;
    synthesize(s, nullptr, log);
    std::ofstream(*dir_ / "tiny.json") << tiny_preset().dump(2);
    TrainGeometryRequest t;
    t.dataset = *dir_ / "subject";
    t.out = *dir_ / "avatar";
    t.config = *dir_ / "tiny.json";
    train_geometry(test::context(), t, log);
  }
  static void TearDownTestSuite() { delete dir_; }
  static EvalRequest request() {
    EvalRequest r;
    r.avatar = *dir_ / "avatar";
    r.dataset = *dir_ / "subject";
    r.frames = "all";
    r.metrics = small_metrics();
    r.image_width = 300;
    r.image_height = 160;
    return r;
  }
  static fs::path* dir_;
};
fs::path* Eval::dir_ = nullptr;

void expect_parts_shape(const nlohmann::json& parts, const std::string& where) {
  for (const char* part : kEvalParts) {
    ASSERT_TRUE(parts.contains(part)) << where << " " << part;
    for (const char* key : {"cd_mm", "cd_max_mm", "nc", "iou_box", "iou_volume"}) {
      ASSERT_TRUE(parts[part].contains(key)) << where << " " << part << " " << key;
      const auto& v = parts[part][key];
      // Numbers are finite or null (JSON has no NaN); "all" is measured in full.
      ASSERT_TRUE(v.is_number() || v.is_null()) << where << " " << part << " " << key;
      if (v.is_number()) {
        EXPECT_TRUE(std::isfinite(v.get<double>())) << where << " " << part << " " << key;
      }
      if (std::string(part) == "all") {
        EXPECT_TRUE(v.is_number()) << where << " " << key;
      }
    }
    // A part's volume IoU is not defined (an open part bounds no volume).
    if (std::string(part) != "all") {
      EXPECT_TRUE(parts[part]["iou_volume"].is_null()) << where << " " << part;
    }
  }
}

TEST_F(Eval, AMeshAgainstItselfScoresZeroDistanceAndFullOverlap) {
  auto& ctx = test::context();
  const TrainingSubject s = prepare_training_subject(*dir_ / "subject");
  const TriangleMesh scan = read_training_scan(s, s.train[0].scan);
  const PosedBody fit = pose_smplx(*s.body.body.smplx, s.train[0].pose, s.body.pose_options);
  std::vector<float> fit_f;
  for (Eigen::Index i = 0; i < fit.vertices.rows(); ++i)
    for (int c = 0; c < 3; ++c) fit_f.push_back(float(fit.vertices(i, c)));
  const auto nearest = nearest_points(ctx, scan.positions, fit_f);
  std::vector<std::uint8_t> labels;
  for (int i : nearest.index) labels.push_back(std::uint8_t(s.body.shaped.part_labels[size_t(i)]));
  const EvalParts p = eval_metrics(ctx, scan, labels, scan, labels, small_metrics());
  for (size_t i = 0; i < kEvalParts.size(); ++i) {
    SCOPED_TRACE(kEvalParts[i]);
    EXPECT_LT(p[i].cd_mm, 1e-3);
    EXPECT_LT(p[i].cd_max_mm, 1e-2);
    EXPECT_GT(p[i].nc, 0.9999);
    EXPECT_NEAR(p[i].iou_box, 1.0, 1e-12);
  }
  EXPECT_NEAR(p[0].iou_volume, 1.0, 1e-12);
  EXPECT_TRUE(std::isnan(p[1].iou_volume));

  // The same scan moved 2 cm along x: a distance the metrics must see (CD well above 0, ≤ 20 mm).
  TriangleMesh moved = scan;
  for (size_t v = 0; v < moved.vertex_count(); ++v) moved.positions[3 * v] += 0.02f;
  const EvalParts q = eval_metrics(ctx, moved, labels, scan, labels, small_metrics());
  EXPECT_GT(q[0].cd_mm, 2.0);
  EXPECT_LE(q[0].cd_max_mm, 20.0 + 1e-3);
  EXPECT_LT(q[0].iou_box, 0.99);
  EXPECT_LT(q[0].iou_volume, 0.99);
}

TEST_F(Eval, EveryRowFramePartAndTheJsonShape) {
  auto& ctx = test::context();
  EvalRequest r = request();
  r.baseline = *dir_ / "avatar";  // the same avatar as its own baseline: the same bits
  r.out = *dir_ / "out" / "metrics.json";
  r.images = *dir_ / "out" / "images";
  std::ostringstream log;
  const EvalReport rep = evaluate_avatar(ctx, r, log);
  std::printf("%s%s", log.str().c_str(), rep.table.c_str());

  ASSERT_EQ(rep.rows.size(), 5u);
  const std::vector<std::string> names = {"avatar", "idn_off", "baseline", "oracle", "expression_off"};
  const nlohmann::json j = nlohmann::json::parse(std::ifstream(r.out));
  EXPECT_EQ(j, rep.json);
  EXPECT_EQ(j["format"], "ctrlavatar-eval");
  EXPECT_EQ(j["avatar"], r.avatar.string());
  EXPECT_EQ(j["dataset"], r.dataset.string());
  ASSERT_EQ(j["rows"].size(), 5u);
  for (size_t i = 0; i < names.size(); ++i) {
    const auto& row = j["rows"][i];
    EXPECT_EQ(row["name"], names[i]);
    ASSERT_EQ(row["frames"].size(), 2u) << names[i];
    EXPECT_EQ(row["frames"][0]["frame"], "f0000");
    EXPECT_EQ(row["frames"][1]["frame"], "f0001");
    for (const auto& f : row["frames"]) expect_parts_shape(f, names[i] + " " + f["frame"].get<std::string>());
    expect_parts_shape(row["mean"], names[i] + " mean");
    // The mean is the mean of the frames.
    EXPECT_NEAR(row["mean"]["all"]["cd_mm"].get<double>(),
                0.5 * (row["frames"][0]["all"]["cd_mm"].get<double>() +
                       row["frames"][1]["all"]["cd_mm"].get<double>()),
                1e-9);
  }
  // The posing reports of the posed rows (not the oracle), per frame.
  for (const char* n : {"avatar", "idn_off", "baseline"}) {
    ASSERT_TRUE(j["posing"].contains(n)) << n;
    ASSERT_EQ(j["posing"][n].size(), 2u);
    for (const auto& p : j["posing"][n]) {
      EXPECT_EQ(p["vertices"], load_avatar(ctx, r.avatar, true).canonical.vertex_count());
      EXPECT_LE(p["not_converged"].get<size_t>(), p["vertices"].get<size_t>());
      EXPECT_TRUE(p["max_error_mm"].is_number());
    }
  }
  EXPECT_FALSE(j["posing"].contains("oracle"));
  ASSERT_TRUE(j["posing"].contains("expression_off"));
  EXPECT_EQ(j["posing"]["expression_off"].size(), 2u);
  EXPECT_NE(rep.table.find("posing avatar"), std::string::npos);

  // The same avatar as baseline: the same numbers.
  EXPECT_EQ(j["rows"][0]["frames"], j["rows"][2]["frames"]);
  // The delta switched off is a different posed mesh (the trained delta is not zero).
  EXPECT_NE(j["rows"][0]["frames"][0]["all"]["cd_mm"], j["rows"][1]["frames"][0]["all"]["cd_mm"]);
  // idn_off solves nothing: its round trip is exactly zero.
  EXPECT_EQ(j["posing"]["idn_off"][0]["max_error_mm"].get<double>(), 0.0);

  // The oracle: pure LBS of the fold-free truth lands on the scans up to synth's folds and
  // expression (a wrong canonical pose, Da instead of zero, would be centimetres off).
  const EvalRow* oracle = rep.row("oracle");
  ASSERT_NE(oracle, nullptr);
  for (const auto& f : oracle->frames) {
    SCOPED_TRACE(f.frame);
    EXPECT_LT(f.parts[0].cd_mm, 2.0);
    EXPECT_GT(f.parts[0].nc, 0.95);
    EXPECT_GT(f.parts[0].iou_volume, 0.9);
    EXPECT_GT(f.parts[0].iou_box, 0.95);
    for (size_t i = 1; i < kEvalParts.size(); ++i)
      EXPECT_TRUE(std::isfinite(f.parts[i].cd_mm)) << kEvalParts[i];
  }
  // The oracle beats the tiny avatar (3 steps).
  EXPECT_LT(oracle->mean[0].cd_mm, rep.row("avatar")->mean[0].cd_mm);

  // The fold region: synth's garment vertices near the elbows and knees, where pure LBS leaves
  // synth's folds (more than nothing, less than a centimetre) and the 3-step avatar does worse.
  const auto& folds = j["folds"];
  EXPECT_EQ(folds["radius_m"].get<double>(), kFoldRadius);
  EXPECT_TRUE(folds["garment_only"].get<bool>());
  EXPECT_GT(folds["points"].get<size_t>(), 200u);
  for (size_t i = 0; i < names.size(); ++i) {
    const auto& row = j["rows"][i];
    ASSERT_TRUE(row["frames"][0]["folds"]["mean_mm"].is_number()) << names[i];
    EXPECT_NEAR(row["mean"]["folds"]["mean_mm"].get<double>(),
                0.5 * (row["frames"][0]["folds"]["mean_mm"].get<double>() +
                       row["frames"][1]["folds"]["mean_mm"].get<double>()),
                1e-9)
        << names[i];
    EXPECT_EQ(folds[names[i] + "_mm"].get<double>(), row["mean"]["folds"]["mean_mm"].get<double>())
        << names[i];
  }
  EXPECT_GT(oracle->fold_mm, 0.05);
  EXPECT_LT(oracle->fold_mm, 10.0);
  EXPECT_LT(oracle->fold_mm, rep.row("avatar")->fold_mm);
  EXPECT_DOUBLE_EQ(folds["removed_fraction_of_oracle"].get<double>(),
                   1 - rep.row("avatar")->fold_mm / oracle->fold_mm);
  EXPECT_FALSE(folds["below_baseline"].get<bool>());  // the same avatar: equal, not below

  // The IDN's pose offset is measured only through an IDN (its own test is below).
  for (size_t i : {1u, 3u})
    for (const auto& f : j["rows"][i]["frames"])
      EXPECT_TRUE(f["folds"]["idn_pose_offset_mm"].is_null()) << names[i];
  EXPECT_NE(rep.table.find("folds (garment vertices within 10 cm"), std::string::npos);

  // The canonical mesh checks of the avatar and the baseline, in the JSON and the table.
  for (const char* n : {"avatar", "baseline"}) {
    const auto& c = j["canonical"][n];
    ASSERT_TRUE(c.is_object()) << n;
    EXPECT_TRUE(c["kept_area_fraction"].is_number()) << n;
    EXPECT_TRUE(c["euler_characteristic"].is_number_integer()) << n;
    EXPECT_TRUE(c["hands"]["left"]["fingers_apart"].is_number_integer()) << n;
    EXPECT_TRUE(c["passed"].is_boolean()) << n;
    EXPECT_EQ(c["passed"].get<bool>(), c["failures"].empty()) << n;
  }
  EXPECT_NE(rep.table.find("canonical avatar: kept"), std::string::npos);

  // A PNG per frame: three panels of the requested size.
  ASSERT_EQ(rep.images.size(), 2u);
  for (const auto& png : rep.images) {
    const RgbImage img = read_rgb_image(png);
    EXPECT_EQ(img.width, 300);
    EXPECT_EQ(img.height, 160);
    size_t drawn = 0;  // pixels that are not the white background in each panel
    for (int panel = 0; panel < 3; ++panel) {
      drawn = 0;
      for (int y = 0; y < img.height; ++y)
        for (int x = panel * 100; x < (panel + 1) * 100; ++x)
          drawn += img.at(x, y, 0) != 255 || img.at(x, y, 2) != 255;
      EXPECT_GT(drawn, 200u) << png << " panel " << panel;
    }
  }
}

// How far the IDN's offset moves with the pose in the fold region (EvalFrame::idn_pose_offset_mm).
// The 3-step avatar's own mesh is a blob far from the elbows and knees, so this copy of it takes the
// canonical body as its canonical mesh: the same networks, vertices in the fold region. Only the rows
// posed through the IDN have the number, and it is what IDN⁻¹ at the frame's and at the canonical
// pose's condition give, by a direct computation here.
TEST_F(Eval, TheIdnPoseOffsetInTheFoldRegionIsIdnInverseAtTheFrameLessAtRest) {
  auto& ctx = test::context();
  fs::copy(*dir_ / "avatar", *dir_ / "avatar-on-body", fs::copy_options::recursive);
  LoadedAvatar a = load_avatar(ctx, *dir_ / "avatar-on-body", true);
  TriangleMesh body;
  body.positions = a.body.canonical_vertices;
  for (Eigen::Index f = 0; f < a.body.shaped.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) body.triangles.push_back(std::uint32_t(a.body.shaped.triangles(f, k)));
  write_ply(*dir_ / "avatar-on-body" / a.manifest.canonical_mesh, body);
  a = load_avatar(ctx, *dir_ / "avatar-on-body", true);
  ASSERT_EQ(a.canonical.vertex_count(), body.vertex_count());

  EvalRequest r = request();
  r.avatar = *dir_ / "avatar-on-body";
  r.baseline = *dir_ / "avatar-on-body";
  r.metrics.volume_samples = 0;
  r.out = *dir_ / "on-body" / "metrics.json";
  std::ostringstream log;
  const EvalReport rep = evaluate_avatar(ctx, r, log);
  std::ifstream in(r.out);
  const nlohmann::json j = nlohmann::json::parse(in);
  const std::vector<std::string> names = {"avatar", "idn_off", "baseline", "oracle", "expression_off"};
  ASSERT_EQ(j["rows"].size(), names.size());
  for (size_t i = 0; i < names.size(); ++i) {
    ASSERT_EQ(j["rows"][i]["name"], names[i]);
    const bool through_idn = names[i] == "avatar" || names[i] == "baseline" || names[i] == "expression_off";
    for (const auto& f : j["rows"][i]["frames"])
      EXPECT_EQ(f["folds"]["idn_pose_offset_mm"].is_number(), through_idn) << names[i];
  }
  const auto& avatar_json = j["rows"][0];
  EXPECT_EQ(j["folds"]["avatar_idn_pose_offset_mm"].get<double>(),
            avatar_json["mean"]["folds"]["idn_pose_offset_mm"].get<double>());
  EXPECT_EQ(j["rows"][2]["mean"]["folds"]["idn_pose_offset_mm"].get<double>(),
            avatar_json["mean"]["folds"]["idn_pose_offset_mm"].get<double>());  // the same avatar
  EXPECT_NE(rep.table.find("the IDN's offset there moves"), std::string::npos);

  const TrainingSubject s = prepare_training_subject(*dir_ / "subject");
  const Matrices4 world = a.body.joint_worlds(a.body.canonical_pose);
  std::vector<Eigen::Vector3d> joints;
  for (const char* name : kFoldJoints)
    for (size_t k = 0; k < smplx_joint_names().size(); ++k)
      if (smplx_joint_names()[k] == name) joints.push_back(world[k].block<3, 1>(0, 3));
  ASSERT_EQ(joints.size(), 4u);
  AvatarPoser poser(ctx);
  const std::vector<float>& x = a.canonical.positions;
  const std::vector<float> rest = poser
                                      .pose(ctx, *a.model, x, frame_condition(a.body.canonical_pose),
                                            a.body.relative_bones(a.body.canonical_pose))
                                      .canonical;
  double mean = 0;
  for (const auto& fj : avatar_json["frames"]) {
    const TrainingFrame* frame = nullptr;
    for (const auto* list : {&s.train, &s.test})
      for (const auto& t : *list)
        if (t.name == fj["frame"].get<std::string>()) frame = &t;
    ASSERT_NE(frame, nullptr);
    const std::vector<float> at =
        poser.pose(ctx, *a.model, x, frame_condition(frame->pose), a.body.relative_bones(frame->pose))
            .canonical;
    double sum = 0;
    size_t n = 0;
    for (size_t v = 0; v < a.canonical.vertex_count(); ++v) {
      const Eigen::Vector3d p(x[3 * v], x[3 * v + 1], x[3 * v + 2]);
      bool near = false;
      for (const auto& c : joints) near = near || (p - c).norm() < kFoldRadius;
      if (!near) continue;
      sum += Eigen::Vector3d(at[3 * v] - rest[3 * v], at[3 * v + 1] - rest[3 * v + 1],
                             at[3 * v + 2] - rest[3 * v + 2])
                 .norm();
      ++n;
    }
    ASSERT_GT(n, 100u);
    const double want = 1000 * sum / double(n);
    EXPECT_GT(want, 1e-3) << "the tiny avatar's IDN does not move with the pose: the check could not fail";
    EXPECT_NEAR(fj["folds"]["idn_pose_offset_mm"].get<double>(), want, 1e-6 + 1e-6 * want) << fj["frame"];
    mean += want / double(avatar_json["frames"].size());
  }
  EXPECT_NEAR(avatar_json["mean"]["folds"]["idn_pose_offset_mm"].get<double>(), mean, 1e-6 + 1e-6 * mean);
}

TEST_F(Eval, NoOracleWithoutGroundTruthAndBadRequestsAreRefused) {
  auto& ctx = test::context();
  fs::copy(*dir_ / "subject", *dir_ / "no-gt", fs::copy_options::recursive);
  fs::remove_all(*dir_ / "no-gt" / "ground_truth");
  EvalRequest r = request();
  r.dataset = *dir_ / "no-gt";
  r.frames = "train";
  std::ostringstream log;
  const EvalReport rep = evaluate_avatar(ctx, r, log);
  ASSERT_EQ(rep.rows.size(), 3u);  // avatar, idn_off, expression_off
  EXPECT_EQ(rep.row("oracle"), nullptr);
  EXPECT_EQ(rep.row("baseline"), nullptr);
  EXPECT_EQ(rep.row("avatar")->frames.size(),
            2u);  // synth puts every 4th frame in test: both are training frames
  EXPECT_EQ(rep.json["rows"].size(), 3u);
  EXPECT_EQ(rep.json["rows"][2]["name"], "expression_off");
  EXPECT_TRUE(rep.images.empty());
  // Without synth's layer labels the fold region takes every scan vertex near the joints; with
  // labels it takes the garment vertices only: none when every label says skin.
  EXPECT_FALSE(rep.json["folds"]["garment_only"].get<bool>());
  EXPECT_GT(rep.fold_points, 200u);
  EvalRequest labelled = request();
  labelled.frames = "train";
  const EvalReport with_layers = evaluate_avatar(ctx, labelled, log);
  EXPECT_TRUE(with_layers.json["folds"]["garment_only"].get<bool>());
  EXPECT_LE(with_layers.fold_points, rep.fold_points);
  EXPECT_GT(with_layers.fold_points, 0u);
  fs::copy(*dir_ / "subject", *dir_ / "all-skin", fs::copy_options::recursive);
  {
    const fs::path layers = *dir_ / "all-skin" / "ground_truth" / "canonical_layers.json";
    nlohmann::json j = nlohmann::json::parse(std::ifstream(layers));
    for (auto& v : j["layer"]) v = 0;
    std::ofstream(layers) << j.dump();
  }
  labelled.dataset = *dir_ / "all-skin";
  const EvalReport skin = evaluate_avatar(ctx, labelled, log);
  EXPECT_TRUE(skin.json["folds"]["garment_only"].get<bool>());
  EXPECT_EQ(skin.fold_points, 0u);
  EXPECT_TRUE(skin.json["folds"]["avatar_mm"].is_null());
  EXPECT_TRUE(skin.json["rows"][0]["mean"]["folds"]["mean_mm"].is_null());
  // Broken layer labels are refused, naming the file and the field.
  fs::copy(*dir_ / "subject", *dir_ / "bad-layers", fs::copy_options::recursive);
  for (const std::string& text : {std::string("{\"layer\": [0, \"top\"]}"), std::string("{\"layer\": [0,"),
                                  std::string("{\"layers\": []}")}) {
    std::ofstream(*dir_ / "bad-layers" / "ground_truth" / "canonical_layers.json") << text;
    labelled.dataset = *dir_ / "bad-layers";
    try {
      evaluate_avatar(ctx, labelled, log);
      ADD_FAILURE() << "accepted " << text;
    } catch (const LoadError& e) {
      EXPECT_NE(std::string(e.what()).find("canonical_layers.json"), std::string::npos) << e.what();
    }
  }

  r.frames = "test";  // none
  EXPECT_THROW(evaluate_avatar(ctx, r, log), ArgumentError);
  r.frames = "every";
  EXPECT_THROW(evaluate_avatar(ctx, r, log), ArgumentError);
  r.frames = "all";
  r.avatar = *dir_ / "missing";
  EXPECT_THROW(evaluate_avatar(ctx, r, log), LoadError);
}

}  // namespace
