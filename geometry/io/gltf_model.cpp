#include "geometry/io/gltf_model.hpp"

#include <cstdint>
#include <fstream>
#include <iterator>
#include <string_view>

#include "geometry/io/json_text.hpp"

namespace ctrlavatar::geometry::gltf {

NodeTransform node_transform(const tinygltf::Node& n, const std::string& file, const std::string& field) {
  NodeTransform r;
  if (n.matrix.size() == 16) {
    Eigen::Matrix4d m;
    for (int c = 0; c < 4; ++c)
      for (int row = 0; row < 4; ++row)
        m(row, c) = n.matrix[static_cast<size_t>(4 * c + row)];  // column-major
    if (!m.allFinite()) throw LoadError(file, field, "matrix is not finite");
    // glTF requires a node matrix to be decomposable into T·R·S (no shear): split it so that
    // animation channels can replace single components.
    const Eigen::Matrix3d a = m.topLeftCorner<3, 3>();
    Eigen::Vector3d s(a.col(0).norm(), a.col(1).norm(), a.col(2).norm());
    if (a.determinant() < 0) s.x() = -s.x();
    if ((s.array().abs() < 1e-12).any()) throw LoadError(file, field, "matrix has a zero scale");
    const Eigen::Matrix3d rot = a * s.cwiseInverse().asDiagonal();
    if (!(rot.transpose() * rot).isIdentity(1e-5))
      throw LoadError(file, field, "matrix has shear and cannot be split into T·R·S");
    r.translation = m.topRightCorner<3, 1>();
    r.rotation = Eigen::Quaterniond(rot).normalized();
    r.scale = s;
    return r;
  }
  if (n.translation.size() == 3)
    r.translation = Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
  if (n.rotation.size() == 4)
    r.rotation = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
  if (n.scale.size() == 3) r.scale = Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]);
  if (!r.translation.allFinite() || !r.rotation.coeffs().allFinite() || !r.scale.allFinite())
    throw LoadError(file, field, "translation, rotation or scale is not finite");
  if (r.rotation.norm() < 1e-9) throw LoadError(file, field, "rotation quaternion has zero length");
  r.rotation.normalize();
  return r;
}

NodeForest node_forest(const tinygltf::Model& m, const std::string& file) {
  const size_t n = m.nodes.size();
  NodeForest f;
  f.parent.assign(n, -1);
  for (size_t i = 0; i < n; ++i)
    for (int c : m.nodes[i].children) {
      const std::string field = "nodes[" + std::to_string(i) + "]";
      if (c < 0 || static_cast<size_t>(c) >= n)
        throw LoadError(file, field, "child index " + std::to_string(c) + " out of range");
      if (static_cast<size_t>(c) == i) throw LoadError(file, field, "the node is its own child (a cycle)");
      if (f.parent[static_cast<size_t>(c)] >= 0)
        throw LoadError(file, "nodes[" + std::to_string(c) + "]", "node has two parents");
      f.parent[static_cast<size_t>(c)] = static_cast<int>(i);
    }
  // With one parent each, the nodes reachable from the roots form trees; a node left over sits on a
  // cycle (or below one). Breadth-first from the roots, counting depth.
  std::vector<size_t> depth(n, 0);
  f.parents_first.reserve(n);
  for (size_t i = 0; i < n; ++i)
    if (f.parent[i] < 0) {
      f.parents_first.push_back(static_cast<int>(i));
      depth[i] = 1;
    }
  for (size_t k = 0; k < f.parents_first.size(); ++k) {
    const size_t i = static_cast<size_t>(f.parents_first[k]);
    for (int c : m.nodes[i].children) {
      depth[static_cast<size_t>(c)] = depth[i] + 1;
      if (depth[static_cast<size_t>(c)] > kMaxNodeDepth)
        throw LoadError(file, "nodes[" + std::to_string(c) + "]",
                        "the node hierarchy is deeper than " + std::to_string(kMaxNodeDepth) + " levels");
      f.parents_first.push_back(c);
    }
  }
  if (f.parents_first.size() != n)
    for (size_t i = 0; i < n; ++i)
      if (depth[i] == 0)
        throw LoadError(file, "nodes[" + std::to_string(i) + "]",
                        "the node hierarchy has a cycle through this node");
  return f;
}

tinygltf::Model read_model(const std::filesystem::path& path, bool decode_images) {
  tinygltf::TinyGLTF loader;
  // Images are irrelevant to the body model: skip decoding them.
  if (!decode_images)
    loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int,
                             const unsigned char*, int, void*) { return true; },
                          nullptr);
  tinygltf::Model model;
  std::string err, warn;
  if (!std::filesystem::exists(path)) throw LoadError(path.string(), "", "cannot open file");
  // tinygltf converts extras and extensions recursively: refuse a deeply nested JSON part first.
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const bool binary = bytes.size() >= 4 && std::memcmp(bytes.data(), "glTF", 4) == 0;
  if (!binary) {
    check_json_nesting(bytes, path.string());
  } else if (bytes.size() >= 20) {
    // GLB: 12-byte header, then the first chunk (length, type "JSON", data).
    std::uint32_t length = 0;
    std::memcpy(&length, bytes.data() + 12, 4);
    check_json_nesting(std::string_view(bytes).substr(20, length), path.string());
  }
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path.string())
                         : loader.LoadASCIIFromFile(&model, &err, &warn, path.string());
  if (!ok) throw LoadError(path.string(), "", "not a readable glTF 2.0 file: " + (err.empty() ? warn : err));
  return model;
}

}  // namespace ctrlavatar::geometry::gltf
