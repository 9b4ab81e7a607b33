// glTF scans: a small file written here (node transform, normalised-byte RGBA colours, uvs,
// 16-bit indices), broken variants, and the real CC0 files.
#include <gtest/gtest.h>

#include <fstream>

#include "geometry/io/gltf_scan_io.hpp"
#include "geometry/io/load_error.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

std::string base64(const std::string& in) {
  static const char* t = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < in.size(); i += 3) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8 | (unsigned char)in[i + 2];
    out += {t[v >> 18], t[(v >> 12) & 63], t[(v >> 6) & 63], t[v & 63]};
  }
  if (i + 1 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16;
    out += {t[v >> 18], t[(v >> 12) & 63], '=', '='};
  } else if (i + 2 == in.size()) {
    const unsigned v = (unsigned char)in[i] << 16 | (unsigned char)in[i + 1] << 8;
    out += {t[v >> 18], t[(v >> 12) & 63], t[(v >> 6) & 63], '='};
  }
  return out;
}

template <class T>
void append(std::string& s, std::initializer_list<T> v) {
  for (T x : v) s.append(reinterpret_cast<const char*>(&x), sizeof(T));
}

// A quad (two triangles) under a node translated by (1, 2, 3). `index_count` lets a test write
// more indices than the buffer holds; `bad_index` puts an index past the vertices.
std::filesystem::path write_quad(const std::filesystem::path& dir, size_t index_count = 6,
                                 bool bad_index = false) {
  std::string buf;
  append<float>(buf, {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0});  // 48 bytes positions
  append<std::uint8_t>(buf,
                       {255, 0, 0, 255, 0, 255, 0, 255, 0, 0, 255, 255, 128, 128, 128, 255});  // 16 colours
  append<float>(buf, {0, 0, 1, 0, 1, 1, 0, 1});                                                // 32 bytes uvs
  append<std::uint16_t>(buf, {0, 1, 2, 0, 2, std::uint16_t(bad_index ? 9 : 3)});  // 12 bytes indices
  const std::string json = R"({
  "asset": {"version": "2.0"},
  "scene": 0, "scenes": [{"nodes": [0]}],
  "nodes": [{"mesh": 0, "translation": [1, 2, 3]}],
  "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "COLOR_0": 1, "TEXCOORD_0": 2}, "indices": 3}]}],
  "accessors": [
    {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0,0,0], "max": [1,1,0]},
    {"bufferView": 1, "componentType": 5121, "normalized": true, "count": 4, "type": "VEC4"},
    {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
    {"bufferView": 3, "componentType": 5123, "count": )" +
                           std::to_string(index_count) + R"(, "type": "SCALAR"}],
  "bufferViews": [
    {"buffer": 0, "byteOffset": 0, "byteLength": 48}, {"buffer": 0, "byteOffset": 48, "byteLength": 16},
    {"buffer": 0, "byteOffset": 64, "byteLength": 32}, {"buffer": 0, "byteOffset": 96, "byteLength": 12}],
  "buffers": [{"byteLength": 108, "uri": "data:application/octet-stream;base64,)" +
                           base64(buf) + R"("}]
})";
  const auto path = dir / "quad.gltf";
  std::ofstream(path) << json;
  return path;
}

TEST(GltfScan, ReadsAttributesInWorldCoordinates) {
  const auto dir = test::temp_dir("gltf-scan");
  const auto m = read_gltf_scan(write_quad(dir));
  EXPECT_EQ(m.vertex_count(), 4u);
  EXPECT_EQ(m.triangles, (std::vector<std::uint32_t>{0, 1, 2, 0, 2, 3}));
  EXPECT_EQ(m.positions[3], 2.0f);  // vertex 1 = (1, 0, 0) + (1, 2, 3)
  EXPECT_EQ(m.positions[4], 2.0f);
  EXPECT_EQ(m.positions[5], 3.0f);
  EXPECT_EQ(m.colors, (std::vector<std::uint8_t>{255, 0, 0, 0, 255, 0, 0, 0, 255, 128, 128, 128}));
  EXPECT_EQ(m.uvs[1], 1.0f);  // v flipped: glTF's top-left origin to our bottom-left
  EXPECT_EQ(m.uvs[5], 0.0f);
  EXPECT_TRUE(m.normals.empty());
  EXPECT_TRUE(structural_problems(m).empty());
}

TEST(GltfScan, BrokenFilesNameTheElement) {
  const auto dir = test::temp_dir("gltf-broken");
  auto expect_error = [](const std::filesystem::path& p, const std::string& part) {
    try {
      read_gltf_scan(p);
      FAIL() << "no error for " << part;
    } catch (const LoadError& e) {
      EXPECT_NE(std::string(e.what()).find(part), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(p.filename().string()), std::string::npos) << e.what();
    }
  };
  expect_error(write_quad(dir, 6, true),
               "meshes[0].primitives[0].indices: index 9 is out of range (4 vertices)");
  expect_error(write_quad(dir, 600), "runs past the end of its buffer");
  std::ofstream(dir / "empty.glb") << "";
  expect_error(dir / "empty.glb", "not a readable glTF");
  expect_error(dir / "missing.glb", "cannot open");
}

TEST(GltfScan, RealFiles) {
  const auto shared = test::shared_dir();
  if (shared.empty()) GTEST_SKIP() << "needs ../shared/data";
  const auto body = read_gltf_scan(shared / "data" / "bodies" / "makehuman-cc0.glb");
  EXPECT_EQ(body.vertex_count(), 13380u);
  EXPECT_EQ(body.triangle_count(), 26756u);
  EXPECT_EQ(body.normals.size(), 3 * 13380u);
  float lo[3], hi[3];
  bounds(body, lo, hi);
  EXPECT_NEAR(hi[1] - lo[1], 1.666f, 0.01f);
  // CesiumMan's mesh sits under a Z-up to Y-up node: in world coordinates it stands along +y.
  const auto man = read_gltf_scan(shared / "data" / "assets" / "CesiumMan.glb");
  EXPECT_EQ(man.triangle_count(), 4672u);
  bounds(man, lo, hi);
  EXPECT_GT(hi[1] - lo[1], hi[2] - lo[2]);
  EXPECT_EQ(man.uvs.size(), 2 * man.vertex_count());
}

}  // namespace

// Node trees from hostile files: walked without recursion, refused by name past 1024 levels, with a
// cycle, with a shared child (which a recursive walk visits exponentially often), or with a scene
// that lists a node twice or a node that is not a root.
TEST(GltfScan, HostileNodeTreesAreRefusedByName) {
  const auto dir = test::temp_dir("gltf-hostile");
  auto error_of = [&](const std::string& name, const std::string& nodes, const std::string& scene = "[0]") {
    const auto p = dir / name;
    std::ofstream(p) << R"({"asset":{"version":"2.0"},"scenes":[{"nodes":)" << scene << R"(}],"nodes":[)"
                     << nodes << "]}";
    try {
      read_gltf_scan(p);
    } catch (const LoadError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  std::string chain;
  for (int i = 0; i < 100000; ++i) chain += R"({"children":[)" + std::to_string(i + 1) + "]},";
  chain += "{}";
  std::string e = error_of("chain.gltf", chain);
  EXPECT_NE(e.find("deeper than 1024 levels"), std::string::npos) << e;
  e = error_of("cycle.gltf", R"({"children":[1]},{"children":[2]},{"children":[1]})");
  EXPECT_NE(e.find("two parents"), std::string::npos) << e;
  e = error_of("ring.gltf", R"({},{"children":[2]},{"children":[1]})");
  EXPECT_NE(e.find("has a cycle"), std::string::npos) << e;
  std::string doubling;  // node i has node i+1 twice: 2⁴⁰ visits for a recursive walk
  for (int i = 0; i < 40; ++i)
    doubling += R"({"children":[)" + std::to_string(i + 1) + "," + std::to_string(i + 1) + "]},";
  doubling += "{}";
  e = error_of("shared.gltf", doubling);
  EXPECT_NE(e.find("two parents"), std::string::npos) << e;
  e = error_of("twice.gltf", R"({"children":[1]},{})", "[0,0]");
  EXPECT_NE(e.find("lists node 0 twice"), std::string::npos) << e;
  e = error_of("inner.gltf", R"({"children":[1]},{})", "[1]");
  EXPECT_NE(e.find("not a root"), std::string::npos) << e;
  std::string deep_extras =
      R"({"asset":{"version":"2.0"},"extras":)" + std::string(100000, '[') + std::string(100000, ']') + "}";
  std::ofstream(dir / "extras.gltf") << deep_extras;
  try {
    read_gltf_scan(dir / "extras.gltf");
    ADD_FAILURE() << "JSON nested 10^5 deep was read";
  } catch (const LoadError& err) {
    EXPECT_NE(std::string(err.what()).find("JSON nests deeper than 512 levels"), std::string::npos)
        << err.what();
  }
}
