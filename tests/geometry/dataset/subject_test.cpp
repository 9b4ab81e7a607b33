// The subject format and `ctrlavatar check`: a valid subject passes; every fault is reported,
// all at once, each naming the file and the element.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/dataset/subject.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
namespace fs = std::filesystem;

namespace {

geometry::TriangleMesh tetrahedron() {
  geometry::TriangleMesh m;
  m.positions = {0, 0, 0, 1, 0, 0, 0, 1, 0, 0, 0, 1};
  m.triangles = {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2};
  return m;
}

nlohmann::json pose_json(double scale) {
  std::vector<double> body(63);
  for (size_t i = 0; i < body.size(); ++i) body[i] = scale * (0.01 * double(i) - 0.3);
  return {{"global_orient", {0.1, -0.2, 0.05}},
          {"transl", {0.0, 0.9, 0.1}},
          {"body_pose", body},
          {"jaw_pose", {0.2, 0, 0}},
          {"expression", std::vector<double>(10, 0.1)}};
}

// A valid two-frame subject in a fresh folder.
fs::path make_subject() {
  const auto dir = test::temp_dir("subject");
  fs::create_directories(dir / "scans");
  fs::create_directories(dir / "poses");
  Subject s;
  s.betas = std::vector<double>(10, 0.25);
  for (int i = 0; i < 2; ++i) {
    const std::string name = "f" + std::to_string(i);
    geometry::write_ply(dir / "scans" / (name + ".ply"), tetrahedron());
    std::ofstream(dir / "poses" / (name + ".json")) << pose_json(i + 1).dump();
    s.frames.push_back({name, "scans/" + name + ".ply", "poses/" + name + ".json"});
  }
  s.train = {"f0"};
  s.test = {"f1"};
  write_subject(dir, s);
  return dir;
}

std::string all_text(const std::vector<SubjectProblem>& ps) {
  std::string t;
  for (const auto& p : ps) t += p.text() + "\n";
  return t;
}

TEST(Subject, WritesAndReadsBack) {
  const auto dir = make_subject();
  const auto s = read_subject(dir);
  EXPECT_EQ(s.version, kSubjectFormatVersion);
  EXPECT_EQ(s.frames.size(), 2u);
  EXPECT_EQ(s.frames[1].scan, "scans/f1.ply");
  EXPECT_EQ(s.betas, std::vector<double>(10, 0.25));
  EXPECT_EQ(s.train, std::vector<std::string>{"f0"});
  EXPECT_EQ(s.body.type, "builtin");
  const auto problems = check_subject(dir);
  EXPECT_TRUE(problems.empty()) << all_text(problems);
}

TEST(Subject, ThreeFaultsGiveThreeMessages) {
  const auto dir = make_subject();
  // 1. a scan face indexing past the vertex count
  std::ofstream(dir / "scans" / "f0.ply") << "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\n"
                                             "property float y\nproperty float z\nelement face 1\n"
                                             "property list uchar int vertex_indices\nend_header\n"
                                             "0 0 0\n1 0 0\n0 1 0\n3 0 1 5\n";
  // 2. a pose with the wrong number of values
  auto pose = pose_json(1);
  pose["body_pose"] = std::vector<double>(60, 0.1);
  std::ofstream(dir / "poses" / "f1.json") << pose.dump();
  // 3. a split naming a frame that does not exist
  auto s = read_subject(dir);
  s.test.push_back("f9");
  write_subject(dir, s);

  const auto problems = check_subject(dir);
  ASSERT_EQ(problems.size(), 3u) << all_text(problems);
  const auto text = all_text(problems);
  EXPECT_NE(text.find("f0.ply: face 0: vertex index 5 is out of range (3 vertices)"), std::string::npos)
      << text;
  EXPECT_NE(text.find("f1.json: body_pose: has 60 values; expected 63"), std::string::npos) << text;
  EXPECT_NE(text.find("subject.json: split.test: names frame 'f9', which does not exist"), std::string::npos)
      << text;

  // The CLI prints the same and fails.
  std::string out;
  EXPECT_EQ(test::run_command(std::string(CTRLAVATAR_BINARY_DIR) + "/ctrlavatar check " + dir.string(), out),
            1);
  EXPECT_NE(out.find("3 error(s)"), std::string::npos) << out;
  EXPECT_NE(out.find("vertex index 5"), std::string::npos) << out;
}

TEST(Subject, MissingFramesPosesAndNonFiniteValues) {
  const auto dir = make_subject();
  fs::remove(dir / "scans" / "f1.ply");
  auto pose = pose_json(1);
  pose["transl"] = {0.0, "x", 0.0};
  std::ofstream(dir / "poses" / "f0.json") << pose.dump();
  const auto problems = check_subject(dir);
  const auto text = all_text(problems);
  EXPECT_EQ(problems.size(), 2u) << text;
  EXPECT_NE(text.find("frame 'f1': scan 'scans/f1.ply' does not exist (missing frame)"), std::string::npos)
      << text;
  EXPECT_NE(text.find("f0.json: transl: must be a list of numbers"), std::string::npos) << text;

  std::ofstream(dir / "poses" / "f0.json") << "{\"global_orient\": [0, 0, 0], \"body_pose\": []}";
  const auto text2 = all_text(check_subject(dir));
  EXPECT_NE(text2.find("f0.json: transl: is missing"), std::string::npos) << text2;
  EXPECT_NE(text2.find("f0.json: body_pose: must be a list of numbers"), std::string::npos) << text2;
  std::ofstream(dir / "poses" / "f0.json") << "{\"global_orient\": [0, 0, 0";
  EXPECT_NE(all_text(check_subject(dir)).find("f0.json: not valid JSON"), std::string::npos);
}

TEST(Subject, DegenerateFacesAreWarnings) {
  const auto dir = make_subject();
  auto m = tetrahedron();
  m.triangles.insert(m.triangles.end(), {1, 1, 2});
  geometry::write_ply(dir / "scans" / "f0.ply", m);
  const auto problems = check_subject(dir);
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_TRUE(problems[0].warning);
  EXPECT_EQ(problems[0].element, "face 4");
  std::string out;
  EXPECT_EQ(test::run_command(std::string(CTRLAVATAR_BINARY_DIR) + "/ctrlavatar check " + dir.string(), out),
            0)
      << out;
  EXPECT_EQ(test::run_command(
                std::string(CTRLAVATAR_BINARY_DIR) + "/ctrlavatar check --strict " + dir.string(), out),
            1);
}

TEST(Subject, ManifestErrorsNameTheField) {
  const auto dir = make_subject();
  auto edit = [&](const std::function<void(nlohmann::json&)>& f) {
    std::ifstream in(dir / kSubjectManifest);
    auto j = nlohmann::json::parse(in);
    f(j);
    std::ofstream(dir / kSubjectManifest) << j.dump();
  };
  auto expect_error = [&](const std::string& part) {
    try {
      read_subject(dir);
      FAIL() << "no error for " << part;
    } catch (const geometry::LoadError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find("subject.json"), std::string::npos) << e.what();
    }
    const auto problems = check_subject(dir);
    ASSERT_EQ(problems.size(), 1u);
    EXPECT_NE(problems[0].text().find(part), std::string::npos) << problems[0].text();
  };
  edit([](auto& j) { j["version"] = 7; });
  expect_error("version: 7 is not supported");
  edit([](auto& j) {
    j["version"] = 1;
    j["up_axis"] = "x";
  });
  expect_error("up_axis");
  edit([](auto& j) {
    j["up_axis"] = "z";
    j["frames"] = nlohmann::json::array();
  });
  expect_error("frames: must be a non-empty array");
  edit([](auto& j) { j["frames"] = {{{"name", "a"}, {"scan", "a.ply"}}}; });
  expect_error("frames[0]: needs non-empty");
  edit([](auto& j) {
    j["frames"] = {{{"name", "a"}, {"scan", "a.ply"}, {"pose", "a.json"}}};
    j["body_model"] = {{"type", "smpl"}};
  });
  expect_error("body_model.type");
  edit([](auto& j) { j["body_model"] = {{"type", "smplx"}}; });
  expect_error("body_model.path");
  edit([](auto& j) { j["body_model"] = {{"type", "builtin"}, {"joint_map", "map.json"}}; });
  expect_error("body_model.joint_map: only a gltf body model takes a joint map");
  fs::remove(dir / kSubjectManifest);
  EXPECT_THROW(read_subject(dir), geometry::LoadError);
}

TEST(Subject, NpzPosesAreChecked) {
  const auto dir = make_subject();
  const std::string py = "/usr/bin/python3";
  if (!fs::exists(py)) GTEST_SKIP() << "needs Debian's python3-numpy";
  std::string out;
  const std::string script =
      "import numpy as np; np.savez('" + (dir / "poses" / "f0.npz").string() +
      "', global_orient=np.zeros(3), transl=np.ones((1,3),np.float32), body_pose=np.full(63, np.nan), "
      "left_hand_pose=np.zeros(46))";
  ASSERT_EQ(test::run_command(py + " -c \"" + script + "\"", out), 0) << out;
  auto s = read_subject(dir);
  s.frames[0].pose = "poses/f0.npz";
  write_subject(dir, s);
  const auto text = all_text(check_subject(dir));
  EXPECT_NE(text.find("f0.npz: body_pose[0]: is not finite"), std::string::npos) << text;
  EXPECT_NE(text.find("f0.npz: left_hand_pose: has 46 values; expected 1 to 45"), std::string::npos) << text;
  EXPECT_EQ(text.find("transl"), std::string::npos) << "a (1, 3) transl is fine: " << text;
}

}  // namespace

namespace {

TEST(Subject, GenericPerJointPosesAreChecked) {
  const auto dir = make_subject();
  std::ofstream(dir / "poses" / "f0.json")
      << R"({"up": "Y", "joints": {"hips": {"axis_angle": [0, 0.3, 0]}, "knee": {"rotation": [0, 0, 0, 1]}}})";
  auto problems = check_subject(dir);
  EXPECT_TRUE(problems.empty()) << all_text(problems);
  std::ofstream(dir / "poses" / "f0.json") << R"({"up": "Y", "joints": {"hips": {"axis_angle": [0, 0.3]}}})";
  problems = check_subject(dir);
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_NE(problems[0].text().find("f0.json"), std::string::npos) << problems[0].text();
  EXPECT_NE(problems[0].text().find("hips"), std::string::npos) << problems[0].text();
}

}  // namespace

namespace {

TEST(Subject, TheBodyModelMustLoad) {
  const auto dir = make_subject();
  auto s = read_subject(dir);
  s.body.type = "gltf";
  s.body.path = "body.glb";
  write_subject(dir, s);
  std::ofstream(dir / "body.glb") << "not a glb";
  auto problems = check_subject(dir, CheckOptions{false});
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_NE(problems[0].text().find("body.glb"), std::string::npos) << problems[0].text();
  const auto glb = test::shared_dir() / "data" / "bodies" / "makehuman-cc0.glb";
  if (!std::filesystem::exists(glb)) GTEST_SKIP() << "needs ../shared/data";
  s.body.path = glb.string();
  s.body.skin = "no such skin";
  write_subject(dir, s);
  problems = check_subject(dir, CheckOptions{false});
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_NE(problems[0].text().find("no such skin"), std::string::npos) << problems[0].text();
  s.body.skin.clear();
  write_subject(dir, s);
  problems = check_subject(dir, CheckOptions{false});
  EXPECT_TRUE(problems.empty()) << all_text(problems);

  // The joint map that lets the SMPL-X-layout poses drive the rig: written, read back, checked.
  s.body.joint_map = "models/body.joints.json";
  write_subject(dir, s);
  EXPECT_EQ(read_subject(dir).body.joint_map, "models/body.joints.json");
  problems = check_subject(dir, CheckOptions{false});
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_NE(problems[0].text().find("body.joints.json"), std::string::npos) << problems[0].text();
  fs::create_directories(dir / "models");
  fs::copy_file(test::shared_dir() / "data" / "bodies" / "makehuman-cc0.joints.json",
                dir / "models" / "body.joints.json");
  problems = check_subject(dir, CheckOptions{false});
  EXPECT_TRUE(problems.empty()) << all_text(problems);
  // A map naming a rig joint the body does not have would fail only when posing: check says so.
  std::ofstream(dir / "models" / "body.joints.json") << R"({"pelvis": "pelvis", "head": "no_such_head"})";
  problems = check_subject(dir, CheckOptions{false});
  ASSERT_EQ(problems.size(), 1u) << all_text(problems);
  EXPECT_NE(problems[0].text().find("body.joints.json"), std::string::npos) << problems[0].text();
  EXPECT_NE(problems[0].text().find("'no_such_head'"), std::string::npos) << problems[0].text();
}

}  // namespace
