#include "geometry/io/gltf_scan_io.hpp"

#include <Eigen/Dense>

#include "geometry/io/gltf_model.hpp"

namespace ctrlavatar::geometry {
namespace {

const std::vector<int> kFloatOnly = {TINYGLTF_COMPONENT_TYPE_FLOAT};
const std::vector<int> kColorTypes = {TINYGLTF_COMPONENT_TYPE_FLOAT, TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT};
const std::vector<int> kIndexTypes = {TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT,
                                      TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT};

struct Reader {
  const tinygltf::Model& m;
  const std::string& file;
  std::filesystem::path dir;
  gltf::AccessorReader acc;
  TriangleMesh out;
  bool any_normals = false, any_colors = false, any_uvs = false;
  // Attributes of the primitives read so far (filled for every vertex, present or not).
  std::vector<float> normals, uvs;
  std::vector<std::uint8_t> colors;

  void add_primitive(const tinygltf::Primitive& p, const Eigen::Matrix4d& world, const std::string& where) {
    if (p.mode != -1 && p.mode != TINYGLTF_MODE_TRIANGLES) return;  // points and lines are not a surface
    const auto pos = p.attributes.find("POSITION");
    if (pos == p.attributes.end()) throw LoadError(file, where, "has no POSITION");
    const auto xyz = acc.read(pos->second, TINYGLTF_TYPE_VEC3, kFloatOnly, where + ".POSITION");
    const size_t n = xyz.size() / 3, base = out.vertex_count();
    const Eigen::Matrix3d nm = world.topLeftCorner<3, 3>().inverse().transpose();
    for (size_t v = 0; v < n; ++v) {
      const Eigen::Vector3d x =
          (world * Eigen::Vector4d(xyz[3 * v], xyz[3 * v + 1], xyz[3 * v + 2], 1)).head<3>();
      out.positions.insert(out.positions.end(), {float(x[0]), float(x[1]), float(x[2])});
    }
    std::vector<double> nrm, col, uv;
    int color_channels = 3;
    if (auto it = p.attributes.find("NORMAL"); it != p.attributes.end())
      nrm = acc.read(it->second, TINYGLTF_TYPE_VEC3, kFloatOnly, where + ".NORMAL");
    if (auto it = p.attributes.find("COLOR_0"); it != p.attributes.end()) {
      if (it->second < 0 || size_t(it->second) >= m.accessors.size())
        throw LoadError(file, where + ".COLOR_0",
                        "accessor index " + std::to_string(it->second) + " out of range");
      color_channels = m.accessors[size_t(it->second)].type == TINYGLTF_TYPE_VEC4 ? 4 : 3;
      col = acc.read(it->second, color_channels == 4 ? TINYGLTF_TYPE_VEC4 : TINYGLTF_TYPE_VEC3, kColorTypes,
                     where + ".COLOR_0");
    }
    if (auto it = p.attributes.find("TEXCOORD_0"); it != p.attributes.end())
      uv = acc.read(it->second, TINYGLTF_TYPE_VEC2, kColorTypes, where + ".TEXCOORD_0");
    auto check_count = [&](const std::vector<double>& vals, int width, const char* name) {
      if (!vals.empty() && vals.size() != n * size_t(width))
        throw LoadError(
            file, where + "." + name,
            std::to_string(vals.size() / size_t(width)) + " values for " + std::to_string(n) + " vertices");
    };
    check_count(nrm, 3, "NORMAL");
    check_count(col, color_channels, "COLOR_0");
    check_count(uv, 2, "TEXCOORD_0");
    any_normals |= !nrm.empty();
    any_colors |= !col.empty();
    any_uvs |= !uv.empty();
    for (size_t v = 0; v < n; ++v) {
      Eigen::Vector3d nv =
          nrm.empty() ? Eigen::Vector3d::Zero()
                      : Eigen::Vector3d(nm * Eigen::Vector3d(nrm[3 * v], nrm[3 * v + 1], nrm[3 * v + 2]));
      if (nv.norm() > 0) nv.normalize();
      normals.insert(normals.end(), {float(nv[0]), float(nv[1]), float(nv[2])});
      for (int c = 0; c < 3; ++c)
        colors.push_back(col.empty()
                             ? 255
                             : std::uint8_t(std::lround(
                                   std::clamp(col[size_t(color_channels) * v + size_t(c)], 0.0, 1.0) * 255)));
      // glTF's uv origin is the top-left corner; ours (OBJ, OpenGL) is the bottom-left.
      uvs.insert(uvs.end(),
                 {uv.empty() ? 0.0f : float(uv[2 * v]), uv.empty() ? 0.0f : float(1.0 - uv[2 * v + 1])});
    }
    if (p.indices >= 0) {
      const auto idx = acc.read(p.indices, TINYGLTF_TYPE_SCALAR, kIndexTypes, where + ".indices");
      if (idx.size() % 3)
        throw LoadError(file, where + ".indices",
                        std::to_string(idx.size()) + " indices are not whole triangles");
      for (size_t k = 0; k < idx.size(); ++k) {
        if (idx[k] >= double(n))
          throw LoadError(file, where + ".indices",
                          "index " + std::to_string(std::uint64_t(idx[k])) + " is out of range (" +
                              std::to_string(n) + " vertices)");
        out.triangles.push_back(std::uint32_t(base + size_t(idx[k])));
      }
    } else {
      if (n % 3)
        throw LoadError(file, where, std::to_string(n) + " unindexed vertices are not whole triangles");
      for (size_t k = 0; k < n; ++k) out.triangles.push_back(std::uint32_t(base + k));
    }
    if (out.texture_path.empty() && p.material >= 0 && size_t(p.material) < m.materials.size()) {
      const int tex = m.materials[size_t(p.material)].pbrMetallicRoughness.baseColorTexture.index;
      if (tex >= 0 && size_t(tex) < m.textures.size()) {
        const int img = m.textures[size_t(tex)].source;
        if (img >= 0 && size_t(img) < m.images.size() && !m.images[size_t(img)].uri.empty() &&
            m.images[size_t(img)].uri.rfind("data:", 0) != 0) {
          const auto path = dir / m.images[size_t(img)].uri;
          if (!std::filesystem::exists(path))
            throw LoadError(file, "images[" + std::to_string(img) + "]",
                            "texture " + path.string() + " does not exist");
          out.texture_path = std::filesystem::absolute(path).string();
        }
      }
    }
  }

  // The tree below a scene root, depth first in file order, without recursion (node_forest has
  // refused cycles, shared children and excess depth).
  void visit(int root) {
    if (root < 0 || size_t(root) >= m.nodes.size())
      throw LoadError(file, "scenes", "node index " + std::to_string(root) + " out of range");
    std::vector<std::pair<int, Eigen::Matrix4d>> todo{{root, Eigen::Matrix4d::Identity()}};
    while (!todo.empty()) {
      const auto [node, parent] = todo.back();
      todo.pop_back();
      const auto& n = m.nodes[size_t(node)];
      const Eigen::Matrix4d world =
          parent * gltf::node_transform(n, file, "nodes[" + std::to_string(node) + "]").matrix();
      if (n.mesh >= 0) {
        if (size_t(n.mesh) >= m.meshes.size())
          throw LoadError(file, "nodes[" + std::to_string(node) + "]", "mesh index out of range");
        const auto& mesh = m.meshes[size_t(n.mesh)];
        for (size_t p = 0; p < mesh.primitives.size(); ++p)
          add_primitive(mesh.primitives[p], world,
                        "meshes[" + std::to_string(n.mesh) + "].primitives[" + std::to_string(p) + "]");
      }
      for (auto c = n.children.rbegin(); c != n.children.rend(); ++c) todo.emplace_back(*c, world);
    }
  }
};

}  // namespace

TriangleMesh read_gltf_scan(const std::filesystem::path& path) {
  const std::string file = path.string();
  const tinygltf::Model m = gltf::read_model(path);
  Reader r{m, file, path.parent_path(), gltf::AccessorReader(m, file), {}, false, false, false, {}, {}, {}};
  if (!m.scenes.empty()) {
    const size_t scene =
        m.defaultScene >= 0 && size_t(m.defaultScene) < m.scenes.size() ? size_t(m.defaultScene) : 0;
    const gltf::NodeForest forest = gltf::node_forest(m, file);
    std::vector<char> listed(m.nodes.size(), 0);
    const std::string field = "scenes[" + std::to_string(scene) + "]";
    for (int n : m.scenes[scene].nodes) {
      if (n < 0 || size_t(n) >= m.nodes.size())
        throw LoadError(file, field, "node index " + std::to_string(n) + " out of range");
      if (forest.parent[size_t(n)] >= 0)
        throw LoadError(file, field, "lists node " + std::to_string(n) + ", which is not a root");
      if (listed[size_t(n)]++) throw LoadError(file, field, "lists node " + std::to_string(n) + " twice");
      r.visit(n);
    }
  } else {
    for (size_t mi = 0; mi < m.meshes.size(); ++mi)
      for (size_t p = 0; p < m.meshes[mi].primitives.size(); ++p)
        r.add_primitive(m.meshes[mi].primitives[p], Eigen::Matrix4d::Identity(),
                        "meshes[" + std::to_string(mi) + "].primitives[" + std::to_string(p) + "]");
  }
  if (r.out.triangles.empty()) throw LoadError(file, "meshes", "the file has no triangles");
  if (r.any_normals) r.out.normals = std::move(r.normals);
  if (r.any_colors) r.out.colors = std::move(r.colors);
  if (r.any_uvs) r.out.uvs = std::move(r.uvs);
  return r.out;
}

}  // namespace ctrlavatar::geometry
