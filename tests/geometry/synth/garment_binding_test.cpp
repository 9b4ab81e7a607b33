// Garment binding files: the real CC0 MakeHuman garment (rest reconstruction and the
// triangle-frame re-posing both give back the garment's own OBJ positions), and broken files
// (missing field, index out of range, NaN, wrong lengths, bad OBJ) as LoadErrors naming file and field.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <fstream>
#include <sstream>

#include "geometry/synth/garment.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/io/load_error.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using geometry::GarmentLayer;
using geometry::LoadError;

namespace {

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

geometry::Vertices obj_positions(const std::string& text) {
  std::istringstream in(text);
  std::string line;
  std::vector<double> xyz;
  while (std::getline(in, line))
    if (line.rfind("v ", 0) == 0) {
      std::istringstream ls(line.substr(2));
      double x, y, z;
      ls >> x >> y >> z;
      xyz.insert(xyz.end(), {x, y, z});
    }
  return Eigen::Map<geometry::Vertices>(xyz.data(), static_cast<Eigen::Index>(xyz.size() / 3), 3);
}

// A small valid binding: a 4-vertex garment (two faces) over a body of 10 vertices.
nlohmann::json small_binding() {
  nlohmann::json j;
  j["garment"] = "patch";
  j["vertex_count"] = 4;
  j["body_vertex_count"] = 10;
  j["body_vertices"] = {{0, 1, 2}, {1, 2, 3}, {2, 3, 4}, {3, 4, 5}};
  j["barycentric"] = {{1, 0, 0}, {0.5, 0.25, 0.25}, {0.2, 0.3, 0.5}, {0, 0, 1}};
  j["offset"] = {{0, 0, 0.01}, {0, 0, 0.01}, {0, 0, 0.01}, {0, 0, 0.01}};
  j["offset_local"] = {{0, 0, 0.01}, {0, 0, 0.01}, {0, 0, 0.01}, {0, 0, 0.01}};
  j["hidden_body_vertices"] = {1, 2};
  return j;
}
const char* kSmallObj = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1/1 2/2 3/3\nf 1 3 4\n";

void expect_load_error(const std::string& json_text, const std::string& obj, const std::string& field_part) {
  try {
    geometry::parse_garment_binding(json_text, "patch.binding.json", obj, "patch.obj");
    ADD_FAILURE() << "no error for a broken " << field_part;
  } catch (const LoadError& e) {
    EXPECT_TRUE(e.file() == "patch.binding.json" || e.file() == "patch.obj") << e.what();
    EXPECT_NE(std::string(e.field()).find(field_part), std::string::npos)
        << "field '" << e.field() << "' for " << e.what();
  }
}

}  // namespace

TEST(GarmentBinding, RealCc0GarmentReconstructsItsObj) {
  if (test::shared_dir().empty()) GTEST_SKIP() << "needs ../shared/data";
  const auto clothes = test::shared_dir() / "data/clothes";
  const GarmentLayer g = geometry::read_garment_binding(clothes / "male_casualsuit02.binding.json");
  EXPECT_EQ(g.name, "male_casualsuit02");
  ASSERT_EQ(g.vertex_count(), 2136u);
  EXPECT_EQ(g.triangles.rows(), 4120);
  EXPECT_EQ(g.body_vertex_count, 13380u);
  EXPECT_FALSE(g.hidden_body_vertices.empty());
  const auto body = geometry::load_gltf_skin(test::shared_dir() / "data/bodies/makehuman-cc0.glb").body;
  geometry::check_fits(g, body);  // body_triangle matches body_vertices, indices in range
  const geometry::Vertices want = obj_positions(slurp(clothes / "male_casualsuit02.obj"));
  ASSERT_EQ(want.rows(), 2136);
  const double rest_err =
      (geometry::garment_rest_positions(g, body.template_vertices) - want).cwiseAbs().maxCoeff();
  const double frame_err =
      (geometry::garment_posed_by_triangles(g, body.template_vertices) - want).cwiseAbs().maxCoeff();
  EXPECT_LT(rest_err, 2e-6) << "offset formula";  // the OBJ has 6 decimals
  EXPECT_LT(frame_err, 2e-6) << "offset_local formula";
}

TEST(GarmentBinding, SmallValidFileLoads) {
  const GarmentLayer g =
      geometry::parse_garment_binding(small_binding().dump(), "patch.binding.json", kSmallObj, "patch.obj");
  EXPECT_EQ(g.vertex_count(), 4u);
  EXPECT_EQ(g.triangles.rows(), 2);
  EXPECT_EQ(g.triangles(1, 2), 3);
  EXPECT_DOUBLE_EQ(g.barycentric[2].z(), 0.5);
  EXPECT_EQ(g.hidden_body_vertices.size(), 2u);
}

TEST(GarmentBinding, BrokenFilesNameFileAndField) {
  auto j = small_binding();
  j.erase("offset");
  expect_load_error(j.dump(), kSmallObj, "offset");

  j = small_binding();
  j["body_vertices"][2][1] = 99999;
  expect_load_error(j.dump(), kSmallObj, "body_vertices[2][1]");

  j = small_binding();
  j["barycentric"][3][0] = "NaN";
  expect_load_error(j.dump(), kSmallObj, "barycentric[3][0]");

  // A bare NaN is not JSON: the parser's error, naming the file.
  std::string text = small_binding().dump();
  text.replace(text.find("0.01"), 4, "NaN");
  expect_load_error(text, kSmallObj, "json");

  j = small_binding();
  j["offset_local"][1][2] = 0.0123;
  text = j.dump();
  text.replace(text.find("0.0123"), 6, "1e999");  // overflows: the parser's error
  expect_load_error(text, kSmallObj, "json");

  j = small_binding();
  j["barycentric"][1] = {0.5, 0.5, 0.5};
  expect_load_error(j.dump(), kSmallObj, "barycentric[1]");

  j = small_binding();
  j["offset"].erase(0);
  expect_load_error(j.dump(), kSmallObj, "offset");

  j = small_binding();
  j["hidden_body_vertices"][0] = -1;
  expect_load_error(j.dump(), kSmallObj, "hidden_body_vertices[0]");

  expect_load_error(small_binding().dump(), "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 9\n", "line 5");
  expect_load_error(small_binding().dump(), "v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 3\n", "v");
}

TEST(GarmentBinding, FileOnDiskNeedsItsObj) {
  const auto dir = test::temp_dir("binding");
  { std::ofstream(dir / "patch.binding.json") << small_binding().dump(); }
  try {
    geometry::read_garment_binding(dir / "patch.binding.json");
    ADD_FAILURE() << "a missing OBJ must be an error";
  } catch (const LoadError& e) {
    EXPECT_EQ(e.field(), "obj");
    EXPECT_NE(std::string(e.what()).find("patch.obj"), std::string::npos) << e.what();
  }
  { std::ofstream(dir / "patch.obj") << kSmallObj; }
  EXPECT_EQ(geometry::read_garment_binding(dir / "patch.binding.json").triangles.rows(), 2);
}
