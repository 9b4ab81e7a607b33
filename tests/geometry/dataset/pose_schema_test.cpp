// One SMPL-X pose schema for the reader, `check` and the writer (geometry/body/smplx_pose_schema.hpp):
// what synth writes both accept and reads back exactly; over many variants of a pose file, every
// file `check` accepts loads and every file the loader refuses, `check` reports.
#include <gtest/gtest.h>

#include <fstream>
#include <random>

#include <nlohmann/json.hpp>

#include "geometry/body/pose_io.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/dataset/subject.hpp"
#include "geometry/io/load_error.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
using nlohmann::json;

namespace {

std::vector<double> random_values(size_t n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(0.05, 0.6);
  std::vector<double> v(n);
  for (auto& x : v) x = (rng() & 1 ? 1 : -1) * u(rng);
  return v;
}

SmplxPose random_pose(unsigned seed, size_t hand_values, size_t expression, size_t betas) {
  std::mt19937 rng(seed);
  SmplxPose p;
  auto vec3 = [&] {
    const auto v = random_values(3, rng);
    return Eigen::Vector3d(v[0], v[1], v[2]);
  };
  p.global_orient = vec3();
  p.transl = vec3();
  const auto body = random_values(63, rng);
  for (int r = 0; r < 21; ++r)
    for (int c = 0; c < 3; ++c) p.body(r, c) = body[size_t(3 * r + c)];
  p.jaw = vec3(), p.left_eye = vec3(), p.right_eye = vec3();
  const auto lh = random_values(hand_values, rng), rh = random_values(hand_values, rng);
  p.left_hand = Eigen::Map<const Eigen::VectorXd>(lh.data(), Eigen::Index(hand_values));
  p.right_hand = Eigen::Map<const Eigen::VectorXd>(rh.data(), Eigen::Index(hand_values));
  p.hands_pca = hand_values != 45;
  if (expression)
    p.expression =
        Eigen::Map<const Eigen::VectorXd>(random_values(expression, rng).data(), Eigen::Index(expression));
  if (betas)
    p.betas = Eigen::Map<const Eigen::VectorXd>(random_values(betas, rng).data(), Eigen::Index(betas));
  return p;
}

std::filesystem::path write(const std::string& name, const json& j) {
  static const auto dir = test::temp_dir("pose-schema");
  const auto path = dir / name;
  std::ofstream(path) << j.dump(1);
  return path;
}

MotionReadOptions y_up() {
  MotionReadOptions o;
  o.up = UpAxis::Y;
  return o;
}

}  // namespace

TEST(PoseSchema, WhatSynthWritesBothAcceptAndReadsBackExactly) {
  for (const auto& [hands, expression, betas] :
       {std::tuple<size_t, size_t, size_t>{45, 10, 6}, {12, 0, 0}, {6, 100, 300}}) {
    const SmplxPose p = random_pose(unsigned(hands + expression), hands, expression, betas);
    const json j = smplx_pose_to_json(p);
    EXPECT_EQ(j.contains("expression"), expression > 0) << "an empty expression is left out";
    EXPECT_EQ(j.contains("betas"), betas > 0) << "a body without shape parameters writes none";
    const auto path = write("written_" + std::to_string(hands) + ".json", j);
    const auto problems = check_pose_file(path);
    for (const auto& q : problems) ADD_FAILURE() << q.text();
    const SmplxMotion m = read_smplx_motion(path, y_up());
    ASSERT_EQ(m.frames.size(), 1u) << "a single pose file is a one-frame motion";
    const SmplxPose& r = m.frames[0];
    EXPECT_EQ(r.global_orient, p.global_orient);
    EXPECT_EQ(r.transl, p.transl);
    EXPECT_EQ(r.body, p.body);
    EXPECT_EQ(r.jaw, p.jaw);
    EXPECT_EQ(r.left_eye, p.left_eye);
    EXPECT_EQ(r.right_eye, p.right_eye);
    EXPECT_EQ(r.left_hand, p.left_hand);
    EXPECT_EQ(r.right_hand, p.right_hand);
    EXPECT_EQ(r.hands_pca, p.hands_pca);
    EXPECT_EQ(r.expression, p.expression);
    EXPECT_EQ(r.betas, p.betas);
    EXPECT_EQ(r.frame.up, UpAxis::Y);
  }
}

TEST(PoseSchema, TheUpAxisOfASinglePoseComesFromTheCallerOrTheFile) {
  json j = smplx_pose_to_json(random_pose(3, 45, 10, 0));
  const auto bare = write("bare.json", j);
  test::expect_load_error([&] { read_smplx_motion(bare); }, "bare.json", "up", "does not say");
  j["up"] = "Z";
  const auto stated = write("stated.json", j);
  EXPECT_EQ(read_smplx_motion(stated).frames.at(0).frame.up, UpAxis::Z);
  test::expect_load_error([&] { read_smplx_motion(stated, y_up()); }, "stated.json", "up",
                          "Z-up but the caller says Y-up");
  EXPECT_TRUE(check_pose_file(stated).empty()) << "metadata beside the parameters is part of the schema";
}

// Variants of a valid pose file: a parameter dropped, resized, nested, mistyped, misspelt; hands of
// mixed kinds. The loader may accept more than `check` (a motion frame needs no transl) but never
// less, and `check` must report whatever the loader refuses.
TEST(PoseSchema, CheckAcceptsOnlyWhatLoadsAndReportsWhatDoesNot) {
  const json valid = smplx_pose_to_json(random_pose(11, 45, 10, 10));
  std::vector<std::pair<std::string, json>> variants = {{"valid", valid}};
  for (const auto& p : smplx_parameters()) {
    json dropped = valid;
    dropped.erase(p.name);
    variants.emplace_back(std::string("without ") + p.name, dropped);
    for (size_t n :
         {size_t(0), size_t(1), size_t(2), size_t(3), size_t(6), size_t(44), size_t(45), size_t(46),
          size_t(63), size_t(64), size_t(100), size_t(101), size_t(300), size_t(301)}) {
      json resized = valid;
      resized[p.name] = std::vector<double>(n, 0.125);
      variants.emplace_back(std::string(p.name) + " × " + std::to_string(n), resized);
    }
    json text = valid;
    text[p.name] = "0.1 0.2 0.3";
    variants.emplace_back(std::string(p.name) + " as a string", text);
    json deep = valid;
    deep[p.name] = json::array({json::array({json::array({0.1})})});
    variants.emplace_back(std::string(p.name) + " nested three deep", deep);
  }
  json nested = valid;
  json rows = json::array();
  for (int r = 0; r < 21; ++r)
    rows.push_back({valid["body_pose"][size_t(3 * r)], valid["body_pose"][size_t(3 * r + 1)],
                    valid["body_pose"][size_t(3 * r + 2)]});
  nested["body_pose"] = rows;
  variants.emplace_back("body_pose as 21 × 3", nested);
  json mixed = valid;
  mixed["left_hand_pose"] = std::vector<double>(12, 0.1);
  variants.emplace_back("PCA left hand, axis-angle right hand", mixed);
  json both_pca = valid;
  both_pca["left_hand_pose"] = std::vector<double>(12, 0.1);
  both_pca["right_hand_pose"] = std::vector<double>(12, 0.1);
  variants.emplace_back("both hands PCA", both_pca);
  json misspelt = valid;
  misspelt["body_poses"] = valid["body_pose"];
  variants.emplace_back("a misspelt key", misspelt);
  variants.emplace_back("only metadata", json{{"up", "Y"}});

  size_t accepted_by_check = 0, refused_by_loader = 0;
  for (size_t i = 0; i < variants.size(); ++i) {
    const auto& [what, j] = variants[i];
    const auto path = write("variant" + std::to_string(i) + ".json", j);
    const auto problems = check_pose_file(path);
    bool loads = true;
    std::string why;
    try {
      read_smplx_motion(path, y_up());
    } catch (const LoadError& e) {
      loads = false;
      why = e.what();
    }
    if (problems.empty()) {
      ++accepted_by_check;
      EXPECT_TRUE(loads) << what << ": check accepts it, the loader refuses: " << why;
    }
    if (!loads) {
      ++refused_by_loader;
      EXPECT_FALSE(problems.empty()) << what << ": the loader refuses it (" << why
                                     << "), check reports nothing";
    }
  }
  // Both directions were exercised, so neither expectation holds vacuously.
  EXPECT_GE(accepted_by_check, 10u);
  EXPECT_GE(refused_by_loader, 20u);
  // And the schema's own answers on a few: check is stricter only where a subject needs more.
  json no_transl = valid;
  no_transl.erase("transl");
  const auto path = write("no_transl.json", no_transl);
  EXPECT_NO_THROW(read_smplx_motion(path, y_up()));
  ASSERT_EQ(check_pose_file(path).size(), 1u);
  EXPECT_EQ(check_pose_file(path)[0].element, "transl");
}

// The hand convention a subject states (body_model.hands): widths must match it, a body without a
// PCA space or mean hand refuses what it cannot pose, and under a stated convention every pose
// check accepts still loads (the convention only narrows what the reader takes).
TEST(PoseSchema, HandConventionNarrowsTheHandsAndNamesWhatABodyLacks) {
  HandConvention pca12{true, 12}, axis_mean{false, 0}, axis_flat{true, 0};
  const std::map<std::string, size_t> twelve = {{"left_hand_pose", 12}, {"right_hand_pose", 12}};
  const std::map<std::string, size_t> full = {{"left_hand_pose", 45}, {"right_hand_pose", 45}};
  EXPECT_TRUE(check_hand_convention(twelve, pca12).empty());
  EXPECT_TRUE(check_hand_convention(full, axis_mean).empty());
  ASSERT_EQ(check_hand_convention(full, pca12).size(), 2u);
  EXPECT_NE(check_hand_convention(full, pca12)[0].message.find("12 PCA coefficients"), std::string::npos);
  ASSERT_EQ(check_hand_convention(twelve, axis_mean).size(), 2u);
  EXPECT_NE(check_hand_convention(twelve, axis_mean)[1].message.find("45 axis-angle"), std::string::npos);
  EXPECT_EQ(check_hand_convention({{"left_hand_pose", 6}}, pca12).size(), 1u);

  // The built-in body (no PCA space, no mean hand) poses only flat-mean axis-angle hands.
  EXPECT_EQ(hand_convention_unsupported(axis_flat, 0, false), "");
  EXPECT_NE(hand_convention_unsupported(pca12, 0, false).find("no hand PCA space"), std::string::npos);
  EXPECT_NE(hand_convention_unsupported(axis_mean, 0, false).find("no mean hand"), std::string::npos);
  EXPECT_EQ(hand_convention_unsupported(pca12, 45, true), "");
  EXPECT_NE(hand_convention_unsupported(pca12, 6, true).find("has 6 hand PCA components"), std::string::npos);
  EXPECT_EQ(hand_convention_unsupported(axis_mean, 0, true), "");

  // Files: a 12-coefficient pose passes under PCA-12, fails under axis-angle; one that passes loads.
  json pose = smplx_pose_to_json(random_pose(11, 12, 10, 10));
  pose["up"] = "Y";
  const auto path = write("pca12.json", pose);
  EXPECT_TRUE(check_pose_file(path, pca12).empty());
  const auto wrong = check_pose_file(path, axis_mean);
  ASSERT_EQ(wrong.size(), 2u);
  EXPECT_EQ(wrong[0].element, "left_hand_pose");
  const auto m = read_smplx_motion(path, y_up());
  ASSERT_EQ(m.frames.size(), 1u);
  EXPECT_TRUE(m.frames[0].hands_pca);
  EXPECT_EQ(m.frames[0].left_hand.size(), 12);
  EXPECT_TRUE(check_pose_file(path, std::nullopt).empty())
      << "without a stated convention PCA widths are the schema's";
}

TEST(PoseSchema, SubjectManifestCarriesTheHandConvention) {
  const auto dir = test::temp_dir("pose-schema-hands");
  Subject s;
  s.body.type = "builtin";
  s.body.hands = HandConvention{true, 12};
  s.frames.push_back({"a", "scans/a.obj", "poses/a.json"});
  write_subject(dir, s);
  const Subject back = read_subject(dir);
  ASSERT_TRUE(back.body.hands.has_value());
  EXPECT_TRUE(back.body.hands->flat_hand_mean);
  EXPECT_EQ(back.body.hands->pca_components, 12);
  // The built-in body cannot pose PCA hands: check says so (beside the missing scan and pose).
  const auto problems = check_subject(dir);
  bool named = false;
  for (const auto& p : problems)
    named |= p.element == "body_model.hands" && p.message.find("no hand PCA space") != std::string::npos;
  EXPECT_TRUE(named);
  // A malformed convention is refused by the reader, naming the field.
  for (const char* bad : {R"({"pca_components": 12})", R"({"flat_hand_mean": true, "pca_components": 46})",
                          R"({"flat_hand_mean": true, "use_pca": true})"}) {
    json j = json::parse(std::ifstream(dir / "subject.json"));
    j["body_model"]["hands"] = json::parse(bad);
    std::ofstream(dir / "subject.json") << j.dump();
    EXPECT_THROW(read_subject(dir), LoadError) << bad;
  }
}
