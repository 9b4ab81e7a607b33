#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "geometry/io/load_error.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

TriangleMesh tetrahedron(bool attributes) {
  TriangleMesh m;
  m.positions = {0.1f, 0.2f, 0.3f, 1.25f, -0.5f, 0.0f, 0.0f, 1.0f, -0.75f, 0.3f, 0.4f, 1.5f};
  m.triangles = {0, 2, 1, 0, 1, 3, 1, 2, 3, 0, 3, 2};
  if (attributes) {
    m.normals = {0, 0, 1, 0, 1, 0, 1, 0, 0, 0.6f, 0.8f, 0};
    m.colors = {255, 0, 0, 0, 255, 0, 0, 0, 255, 12, 34, 56};
    m.uvs = {0.125f, 0.25f, 0.5f, 0.75f, 1.0f, 0.0f, 0.3f, 0.9f};
  }
  return m;
}

void expect_same(const TriangleMesh& a, const TriangleMesh& b) {
  EXPECT_EQ(a.positions, b.positions);
  EXPECT_EQ(a.normals, b.normals);
  EXPECT_EQ(a.colors, b.colors);
  EXPECT_EQ(a.uvs, b.uvs);
  EXPECT_EQ(a.triangles, b.triangles);
}

// Parses `text` as PLY and expects a LoadError whose message names the file and contains `part`.
void expect_ply_error(const std::string& text, const std::string& part) {
  try {
    parse_ply(text.data(), text.size(), "scan_07.ply");
    FAIL() << "no error for: " << part;
  } catch (const LoadError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("scan_07.ply"), std::string::npos) << m;
    EXPECT_NE(m.find(part), std::string::npos) << "expected '" << part << "' in: " << m;
  }
}

const char* kHeader =
    "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\n"
    "element face 1\nproperty list uchar int vertex_indices\nend_header\n";

TEST(PlyIo, RoundTripsEveryFormatAndAttribute) {
  for (bool attributes : {false, true})
    for (auto format : {PlyFormat::Ascii, PlyFormat::BinaryLittleEndian, PlyFormat::BinaryBigEndian}) {
      const auto m = tetrahedron(attributes);
      const auto bytes = ply_bytes(m, format);
      expect_same(parse_ply(bytes.data(), bytes.size(), "t.ply"), m);
    }
  const auto dir = test::temp_dir("ply");
  write_ply(dir / "t.ply", tetrahedron(true));
  expect_same(read_ply(dir / "t.ply"), tetrahedron(true));
}

TEST(PlyIo, ReadsWhatOtherToolsWrite) {
  // CRLF line ends, a comment, double positions, float colours, a quad, an extra element skipped,
  // a face property besides the index list, "vertex_index" as the list name.
  const std::string text =
      "ply\r\nformat ascii 1.0\r\ncomment from a scanner\r\nelement vertex 4\r\nproperty double x\r\n"
      "property double y\r\nproperty double z\r\nproperty float red\r\nproperty float green\r\nproperty "
      "float blue\r\n"
      "element face 1\r\nproperty list uint8 uint32 vertex_index\r\nproperty uchar flags\r\n"
      "element edge 1\r\nproperty int vertex1\r\nproperty int vertex2\r\nend_header\r\n"
      "0 0 0 1 0 0\r\n1 0 0 0 1 0\r\n1 1 0 0 0 1\r\n0 1 0 0.5 0.5 0.5\r\n4 0 1 2 3 7\r\n0 1\r\n";
  const auto m = parse_ply(text.data(), text.size(), "quad.ply");
  EXPECT_EQ(m.vertex_count(), 4u);
  EXPECT_EQ(m.triangles, (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}));
  EXPECT_EQ(m.colors, (std::vector<std::uint8_t>{255, 0, 0, 0, 255, 0, 0, 0, 255, 128, 128, 128}));
  EXPECT_TRUE(m.normals.empty());
}

TEST(PlyIo, BadInputIsAClearErrorNamingTheElement) {
  expect_ply_error("", "empty");
  expect_ply_error("plx\nformat ascii 1.0\n", "not a PLY file");
  expect_ply_error("ply\nformat ascii 1.0\nelement vertex 3\n", "end_header");
  expect_ply_error("ply\nformat xml 1.0\nend_header\n", "unknown format");
  expect_ply_error(
      "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nend_header\n0 0\n",
      "needs scalar properties x, y and z");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n", "the file is too short");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n0 nan 0\n3 0 1 2\n",
                   "vertex 2: coordinate is not finite");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n0 inf 0\n3 0 1 2\n", "vertex 2");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n0 1 0\n3 0 1 3\n",
                   "face 0: vertex index 3 is out of range (3 vertices)");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n0 1 0\n3 0 -1 2\n", "face 0: vertex index -1");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 0 0\n0 1 0\n2 0 1\n", "face 0: has 2 vertices");
  expect_ply_error(std::string(kHeader) + "0 0 0\n1 zero 0\n0 1 0\n3 0 1 2\n",
                   "vertex 1: 'zero' is not a number");
  expect_ply_error(
      "ply\nformat ascii 1.0\nelement vertex 999999999\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n0 0 0\n",
      "too short");
  expect_ply_error(
      "ply\nformat ascii 1.0\nelement vertex 99999999999\nproperty float x\nproperty float y\n"
      "property float z\nend_header\n0 0 0\n",
      "more than 2^32 vertices");

  // Binary files cut anywhere after the header.
  const auto full = ply_bytes(tetrahedron(true), PlyFormat::BinaryLittleEndian);
  const size_t header = full.find("end_header\n") + 11;
  for (size_t cut = header + 1; cut < full.size(); cut += 7) {
    try {
      parse_ply(full.data(), cut, "cut.ply");
      FAIL() << "a file cut at " << cut << " of " << full.size() << " bytes parsed";
    } catch (const LoadError& e) {
      EXPECT_NE(std::string(e.what()).find("cut.ply"), std::string::npos);
    }
  }
  try {
    read_ply("/nonexistent/dir/scan.ply");
    FAIL();
  } catch (const LoadError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/scan.ply: cannot open"), std::string::npos)
        << e.what();
  }
}

TEST(TriangleMesh, DegenerateFacesAreFoundAndCanBeDropped) {
  auto m = tetrahedron(false);
  m.positions.insert(m.positions.end(), {2, 2, 2, 3, 3, 3, 4, 4, 4});  // three collinear vertices
  m.triangles.insert(m.triangles.end(), {0, 0, 1, 4, 5, 6});           // a repeated index, a zero-area face
  EXPECT_TRUE(structural_problems(m).empty());
  const auto bad = degenerate_triangles(m);
  EXPECT_EQ(bad, (std::vector<size_t>{4, 5}));
  remove_triangles(m, bad);
  EXPECT_EQ(m.triangle_count(), 4u);
  EXPECT_TRUE(degenerate_triangles(m).empty());
}

TEST(TriangleMesh, StructuralProblemsAreAllReported) {
  auto m = tetrahedron(true);
  m.positions[4] = NAN;
  m.triangles[5] = 17;
  m.colors.pop_back();
  const auto problems = structural_problems(m);
  ASSERT_EQ(problems.size(), 3u);
  EXPECT_EQ(problems[0].element, "colors");
  EXPECT_EQ(problems[1].element, "vertex 1");
  EXPECT_EQ(problems[2].element, "face 1");
}

const char* kQuadObj =
    "mtllib quad.mtl\n"
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n"
    "vt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\n"
    "vn 0 0 1\n"
    "usemtl skin\n"
    "f 1/1/1 2/2/1 3/3/1 4/4/1\n";
const char* kQuadMtl = "newmtl skin\nKd 1 1 1\nmap_Kd albedo.png\n";

TEST(ObjIo, ReadsATexturedQuad) {
  const auto dir = test::temp_dir("obj");
  std::ofstream(dir / "quad.obj") << kQuadObj;
  std::ofstream(dir / "quad.mtl") << kQuadMtl;
  std::ofstream(dir / "albedo.png") << "png bytes are not read here";
  const auto m = read_obj(dir / "quad.obj");
  EXPECT_EQ(m.vertex_count(), 4u);
  EXPECT_EQ(m.triangle_count(), 2u);
  EXPECT_EQ(m.uvs.size(), 8u);
  EXPECT_EQ(m.normals.size(), 12u);
  EXPECT_TRUE(m.colors.empty());
  EXPECT_EQ(std::filesystem::path(m.texture_path), std::filesystem::absolute(dir / "albedo.png"));
  EXPECT_TRUE(structural_problems(m).empty());
  // The uv of each corner survives the re-indexing.
  for (size_t v = 0; v < 4; ++v) {
    EXPECT_EQ(m.uvs[2 * v], m.positions[3 * v]);
    EXPECT_EQ(m.uvs[2 * v + 1], m.positions[3 * v + 1]);
  }
}

TEST(ObjIo, SharesVerticesAndSplitsAtUvSeams) {
  // Two triangles share an edge; one corner has a different uv on each side (a seam).
  const std::string obj =
      "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nvt 0 0\nvt 1 0\nvt 0 1\nvt 0.5 0.5\n"
      "f 1/1 2/2 3/3\nf 2/2 4/4 3/4\n";
  const auto m = parse_obj(obj, "", "seam.obj");
  EXPECT_EQ(m.vertex_count(), 5u);  // vertex 3 appears with two uvs
  EXPECT_EQ(m.triangle_count(), 2u);
  const auto colored = parse_obj("v 0 0 0 1 0 0\nv 1 0 0 0 1 0\nv 0 1 0 0 0 1\nf 1 2 3\n", "", "c.obj");
  EXPECT_EQ(colored.colors, (std::vector<std::uint8_t>{255, 0, 0, 0, 255, 0, 0, 0, 255}));
}

TEST(ObjIo, BadInputIsAClearError) {
  auto expect_error = [](const std::string& obj, const std::string& mtl, const std::string& part,
                         const std::filesystem::path& base = {}) {
    try {
      parse_obj(obj, mtl, "scan_03.obj", base);
      FAIL() << "no error for " << part;
    } catch (const LoadError& e) {
      const std::string m = e.what();
      EXPECT_NE(m.find("scan_03.obj"), std::string::npos) << m;
      EXPECT_NE(m.find(part), std::string::npos) << "expected '" << part << "' in: " << m;
    }
  };
  expect_error("", "", "empty");
  expect_error("v 0 0 0\nv 1 0 0\n", "", "no faces");
  expect_error("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n", "",
               "face 0: vertex index 9 is out of range (3 vertices)");
  expect_error("v 0 0 0\nv 1 nan 0\nv 0 1 0\nf 1 2 3\n", "", "vertex 1: coordinate is not finite");
  const auto dir = test::temp_dir("obj-missing");
  expect_error(kQuadObj, kQuadMtl, "albedo.png does not exist", dir);
}

}  // namespace
