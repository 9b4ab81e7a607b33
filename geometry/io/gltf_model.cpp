#include "geometry/io/gltf_model.hpp"

#include <fstream>

namespace ctrlavatar::geometry::gltf {

NodeTransform node_transform(const tinygltf::Node& n, const std::string& file, const std::string& field) {
  NodeTransform r;
  if (n.matrix.size() == 16) {
    Eigen::Matrix4d m;
    for (int c = 0; c < 4; ++c)
      for (int row = 0; row < 4; ++row) m(row, c) = n.matrix[static_cast<size_t>(4 * c + row)];  // column-major
    if (!m.allFinite()) throw LoadError(file, field, "matrix is not finite");
    // glTF requires a node matrix to be decomposable into T·R·S (no shear): split it so that
    // animation channels can replace single components.
    const Eigen::Matrix3d a = m.topLeftCorner<3, 3>();
    Eigen::Vector3d s(a.col(0).norm(), a.col(1).norm(), a.col(2).norm());
    if (a.determinant() < 0) s.x() = -s.x();
    if ((s.array().abs() < 1e-12).any()) throw LoadError(file, field, "matrix has a zero scale");
    const Eigen::Matrix3d rot = a * s.cwiseInverse().asDiagonal();
    if (!(rot.transpose() * rot).isIdentity(1e-5)) throw LoadError(file, field, "matrix has shear and cannot be split into T·R·S");
    r.translation = m.topRightCorner<3, 1>();
    r.rotation = Eigen::Quaterniond(rot).normalized();
    r.scale = s;
    return r;
  }
  if (n.translation.size() == 3) r.translation = Eigen::Vector3d(n.translation[0], n.translation[1], n.translation[2]);
  if (n.rotation.size() == 4) r.rotation = Eigen::Quaterniond(n.rotation[3], n.rotation[0], n.rotation[1], n.rotation[2]);
  if (n.scale.size() == 3) r.scale = Eigen::Vector3d(n.scale[0], n.scale[1], n.scale[2]);
  if (!r.translation.allFinite() || !r.rotation.coeffs().allFinite() || !r.scale.allFinite())
    throw LoadError(file, field, "translation, rotation or scale is not finite");
  if (r.rotation.norm() < 1e-9) throw LoadError(file, field, "rotation quaternion has zero length");
  r.rotation.normalize();
  return r;
}

tinygltf::Model read_model(const std::filesystem::path& path, bool decode_images) {
  tinygltf::TinyGLTF loader;
  // Images are irrelevant to the body model: skip decoding them.
  if (!decode_images)
    loader.SetImageLoader([](tinygltf::Image*, const int, std::string*, std::string*, int, int, const unsigned char*, int, void*) { return true; },
                        nullptr);
  tinygltf::Model model;
  std::string err, warn;
  if (!std::filesystem::exists(path)) throw LoadError(path.string(), "", "cannot open file");
  char magic[4] = {};
  std::ifstream(path, std::ios::binary).read(magic, 4);
  const bool binary = std::memcmp(magic, "glTF", 4) == 0;
  const bool ok = binary ? loader.LoadBinaryFromFile(&model, &err, &warn, path.string())
                         : loader.LoadASCIIFromFile(&model, &err, &warn, path.string());
  if (!ok) throw LoadError(path.string(), "", "not a readable glTF 2.0 file: " + (err.empty() ? warn : err));
  return model;
}


}  // namespace ctrlavatar::geometry::gltf
