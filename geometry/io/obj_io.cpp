#include "geometry/io/obj_io.hpp"

#include <tiny_obj_loader.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <unordered_map>

#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {
namespace {

std::string first_line(const std::string& s) {
  auto t = s.substr(0, s.find('\n'));
  return t.size() > 200 ? t.substr(0, 200) : t;
}

TriangleMesh convert(const tinyobj::ObjReader& reader, const std::string& name,
                     const std::filesystem::path& base_dir) {
  const auto& a = reader.GetAttrib();
  const size_t np = a.vertices.size() / 3, nt = a.texcoords.size() / 2, nn = a.normals.size() / 3;
  for (size_t i = 0; i < a.vertices.size(); ++i)
    if (!std::isfinite(a.vertices[i]))
      throw LoadError(name, "vertex " + std::to_string(i / 3), "coordinate is not finite");
  bool has_colors = false;  // tinyobjloader fills 1.0 where a line has no colour
  for (float c : a.colors) has_colors |= c != 1.0f;
  has_colors &= a.colors.size() == a.vertices.size();

  TriangleMesh mesh;
  std::unordered_map<std::uint64_t, std::uint32_t> remap;
  bool any_uv = false, any_normal = false;
  std::vector<tinyobj::index_t> corners;
  size_t face_no = 0;
  int material_with_texture = -1;
  for (const auto& shape : reader.GetShapes()) {
    size_t offset = 0;
    for (size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f, ++face_no) {
      const size_t fv = shape.mesh.num_face_vertices[f];
      const std::string where = "face " + std::to_string(face_no);
      if (offset + fv > shape.mesh.indices.size()) throw LoadError(name, where, "index list is truncated");
      if (fv != 3)
        throw LoadError(name, where, "has " + std::to_string(fv) + " vertices after triangulation");
      for (size_t k = 0; k < 3; ++k) {
        const auto& idx = shape.mesh.indices[offset + k];
        if (idx.vertex_index < 0 || size_t(idx.vertex_index) >= np)
          throw LoadError(name, where,
                          "vertex index " + std::to_string(idx.vertex_index + 1) + " is out of range (" +
                              std::to_string(np) + " vertices)");
        if (idx.texcoord_index >= 0 && size_t(idx.texcoord_index) >= nt)
          throw LoadError(name, where,
                          "texture coordinate index " + std::to_string(idx.texcoord_index + 1) +
                              " is out of range (" + std::to_string(nt) + ")");
        if (idx.normal_index >= 0 && size_t(idx.normal_index) >= nn)
          throw LoadError(name, where,
                          "normal index " + std::to_string(idx.normal_index + 1) + " is out of range (" +
                              std::to_string(nn) + ")");
        any_uv |= idx.texcoord_index >= 0;
        any_normal |= idx.normal_index >= 0;
        corners.push_back(idx);
      }
      if (f < shape.mesh.material_ids.size()) {
        const int mat = shape.mesh.material_ids[f];
        if (mat >= 0 && size_t(mat) < reader.GetMaterials().size() &&
            !reader.GetMaterials()[mat].diffuse_texname.empty() && material_with_texture < 0)
          material_with_texture = mat;
      }
      offset += fv;
    }
  }
  for (const auto& idx : corners) {
    // 21 bits per index keeps the key unique for meshes under 2M elements; larger ones fall back
    // to one vertex per corner (still correct, just not shared).
    const std::uint64_t key = (std::uint64_t(idx.vertex_index) << 42) |
                              (std::uint64_t(idx.texcoord_index + 1) << 21) |
                              std::uint64_t(idx.normal_index + 1);
    const bool keyable = np < (1u << 21) && nt < (1u << 21) - 1 && nn < (1u << 21) - 1;
    auto it = keyable ? remap.find(key) : remap.end();
    if (it != remap.end()) {
      mesh.triangles.push_back(it->second);
      continue;
    }
    const auto v = static_cast<std::uint32_t>(mesh.vertex_count());
    const size_t p = size_t(idx.vertex_index);
    mesh.positions.insert(mesh.positions.end(),
                          {a.vertices[3 * p], a.vertices[3 * p + 1], a.vertices[3 * p + 2]});
    if (any_uv) {
      const bool has = idx.texcoord_index >= 0;
      mesh.uvs.push_back(has ? a.texcoords[2 * size_t(idx.texcoord_index)] : 0.0f);
      mesh.uvs.push_back(has ? a.texcoords[2 * size_t(idx.texcoord_index) + 1] : 0.0f);
    }
    if (any_normal) {
      const bool has = idx.normal_index >= 0;
      for (int k = 0; k < 3; ++k)
        mesh.normals.push_back(has ? a.normals[3 * size_t(idx.normal_index) + k] : 0.0f);
    }
    if (has_colors)
      for (int k = 0; k < 3; ++k)
        mesh.colors.push_back(
            static_cast<std::uint8_t>(std::lround(std::clamp(a.colors[3 * p + k], 0.0f, 1.0f) * 255.0f)));
    if (keyable) remap.emplace(key, v);
    mesh.triangles.push_back(v);
  }
  if (mesh.triangles.empty()) throw LoadError(name, "faces", "the file has no faces");
  if (material_with_texture >= 0) {
    std::string tex = reader.GetMaterials()[material_with_texture].diffuse_texname;
    std::filesystem::path tp(tex);
    if (!base_dir.empty()) {
      if (tp.is_relative()) tp = base_dir / tp;
      if (!std::filesystem::exists(tp))
        throw LoadError(name, "material '" + reader.GetMaterials()[material_with_texture].name + "'",
                        "texture " + tp.string() + " does not exist");
      tp = std::filesystem::absolute(tp);
    }
    mesh.texture_path = tp.string();
  }
  return mesh;
}

// tinyobjloader reads a coordinate it cannot parse ("nan", "1e999", "x") as 0 without a word:
// check every `v` line ourselves so a broken scan is an error, not a silently flattened vertex.
void check_vertex_lines(const std::string& obj, const std::string& name) {
  std::istringstream lines(obj);
  std::string line;
  size_t vertex = 0;
  while (std::getline(lines, line)) {
    if (line.size() < 2 || line[0] != 'v' || (line[1] != ' ' && line[1] != '\t')) continue;
    std::istringstream in(line.substr(2));
    std::string token;
    for (int k = 0; k < 3; ++k) {
      if (!(in >> token))
        throw LoadError(name, "vertex " + std::to_string(vertex), "has fewer than 3 coordinates");
      char* end = nullptr;
      const double v = std::strtod(token.c_str(), &end);
      if (end != token.c_str() + token.size())
        throw LoadError(name, "vertex " + std::to_string(vertex),
                        "'" + token.substr(0, 40) + "' is not a number");
      if (!std::isfinite(v))
        throw LoadError(name, "vertex " + std::to_string(vertex), "coordinate is not finite");
    }
    ++vertex;
  }
}

}  // namespace

TriangleMesh parse_obj(const std::string& obj_text, const std::string& mtl_text, const std::string& name,
                       const std::filesystem::path& base_dir) {
  if (obj_text.empty()) throw LoadError(name, "", "the file is empty");
  check_vertex_lines(obj_text, name);
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = true;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromString(obj_text, mtl_text, config))
    throw LoadError(name, "", "cannot parse: " + first_line(reader.Error()));
  return convert(reader, name, base_dir);
}

TriangleMesh read_obj(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(path.string(), "", "cannot open the file");
  std::string obj((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The MTL named by the first `mtllib` line, beside the OBJ.
  std::string mtl;
  std::istringstream lines(obj);
  std::string line;
  while (std::getline(lines, line)) {
    if (line.rfind("mtllib", 0) != 0) continue;
    std::string file = line.substr(6);
    file.erase(0, file.find_first_not_of(" \t"));
    while (!file.empty() && (file.back() == '\r' || file.back() == ' ')) file.pop_back();
    const auto mtl_path = path.parent_path() / file;
    std::ifstream m(mtl_path, std::ios::binary);
    if (!m)
      throw LoadError(path.string(), "mtllib", "material file " + mtl_path.string() + " cannot be opened");
    mtl.assign((std::istreambuf_iterator<char>(m)), std::istreambuf_iterator<char>());
    break;
  }
  return parse_obj(obj, mtl, path.string(),
                   path.parent_path().empty() ? std::filesystem::path(".") : path.parent_path());
}

}  // namespace ctrlavatar::geometry
