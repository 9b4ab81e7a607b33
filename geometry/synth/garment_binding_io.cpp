#include "geometry/synth/garment_binding_io.hpp"

#include <nlohmann/json.hpp>

#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "geometry/io/load_error.hpp"
#include "geometry/io/json_text.hpp"

namespace ctrlavatar::geometry {

namespace {

using nlohmann::json;

std::string read_text(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(path.string(), "", "cannot open the file");
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const json& field(const json& j, const char* name, const std::string& file) {
  if (!j.contains(name)) throw LoadError(file, name, "missing");
  return j[name];
}

double number(const json& v, const std::string& file, const std::string& where) {
  if (!v.is_number()) throw LoadError(file, where, "expected a number, got " + std::string(v.type_name()));
  const double x = v.get<double>();
  if (!std::isfinite(x)) throw LoadError(file, where, "not a finite number");
  return x;
}

int64_t integer(const json& v, const std::string& file, const std::string& where) {
  if (!v.is_number_integer())
    throw LoadError(file, where, "expected an integer, got " + std::string(v.type_name()));
  return v.get<int64_t>();
}

const json& rows(const json& j, const char* name, size_t count, const std::string& file) {
  const json& a = field(j, name, file);
  if (!a.is_array()) throw LoadError(file, name, "expected an array");
  if (a.size() != count)
    throw LoadError(file, name,
                    std::to_string(a.size()) + " entries for " + std::to_string(count) + " garment vertices");
  return a;
}

std::array<double, 3> triple(const json& row, const std::string& file, const std::string& where) {
  if (!row.is_array() || row.size() != 3) throw LoadError(file, where, "expected 3 numbers");
  return {number(row[0], file, where + "[0]"), number(row[1], file, where + "[1]"),
          number(row[2], file, where + "[2]")};
}

// The `v` count and the triangulated `f` position indices of an OBJ.
void read_obj_faces(const std::string& text, const std::string& file, size_t& vertex_count,
                    std::vector<std::array<int32_t, 3>>& faces) {
  std::istringstream in(text);
  std::string line;
  size_t line_no = 0;
  vertex_count = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.size() > 1 && line[0] == 'v' && (line[1] == ' ' || line[1] == '\t')) {
      ++vertex_count;
    } else if (line.size() > 1 && line[0] == 'f' && (line[1] == ' ' || line[1] == '\t')) {
      std::istringstream ls(line.substr(2));
      std::string tok;
      std::vector<int32_t> poly;
      while (ls >> tok) {
        const std::string where = "line " + std::to_string(line_no);
        char* end = nullptr;
        const long idx = std::strtol(tok.c_str(), &end, 10);
        if (end == tok.c_str() || (*end != '\0' && *end != '/'))
          throw LoadError(file, where, "bad face index '" + tok + "'");
        const long resolved = idx > 0 ? idx - 1 : static_cast<long>(vertex_count) + idx;
        if (idx == 0 || resolved < 0 || resolved >= static_cast<long>(vertex_count))
          throw LoadError(file, where,
                          "face index " + std::to_string(idx) + " outside the " +
                              std::to_string(vertex_count) + " vertices so far");
        poly.push_back(static_cast<int32_t>(resolved));
      }
      if (poly.size() < 3)
        throw LoadError(file, "line " + std::to_string(line_no), "a face needs at least 3 vertices");
      for (size_t k = 1; k + 1 < poly.size(); ++k) faces.push_back({poly[0], poly[k], poly[k + 1]});
    }
  }
}

}  // namespace

GarmentLayer parse_garment_binding(const std::string& text, const std::string& file,
                                   const std::string& obj_text, const std::string& obj_file) {
  check_json_nesting(text, file);
  json j;
  try {
    j = json::parse(text);
  } catch (const json::exception& e) {
    throw LoadError(file, "json", e.what());
  }
  if (!j.is_object()) throw LoadError(file, "", "expected a JSON object");
  GarmentLayer g;
  g.name = j.contains("garment") && j["garment"].is_string()
               ? j["garment"].get<std::string>()
               : std::filesystem::path(file).stem().stem().string();
  const int64_t n = integer(field(j, "vertex_count", file), file, "vertex_count");
  const int64_t nb = integer(field(j, "body_vertex_count", file), file, "body_vertex_count");
  if (n < 3) throw LoadError(file, "vertex_count", "must be at least 3");
  if (nb < 3) throw LoadError(file, "body_vertex_count", "must be at least 3");
  const auto count = static_cast<size_t>(n);
  g.body_vertex_count = static_cast<size_t>(nb);

  const json& bv = rows(j, "body_vertices", count, file);
  const json& bary = rows(j, "barycentric", count, file);
  const json& off = rows(j, "offset", count, file);
  const json& loc = rows(j, "offset_local", count, file);
  const json* tri = j.contains("body_triangle") ? &rows(j, "body_triangle", count, file) : nullptr;
  g.offset.resize(n, 3);
  g.offset_local.resize(n, 3);
  for (size_t i = 0; i < count; ++i) {
    const std::string at = "[" + std::to_string(i) + "]";
    if (!bv[i].is_array() || bv[i].size() != 3)
      throw LoadError(file, "body_vertices" + at, "expected 3 vertex indices");
    std::array<int32_t, 3> v{};
    for (size_t k = 0; k < 3; ++k) {
      const std::string where = "body_vertices" + at + "[" + std::to_string(k) + "]";
      const int64_t x = integer(bv[i][k], file, where);
      if (x < 0 || x >= nb)
        throw LoadError(file, where,
                        "vertex " + std::to_string(x) + " is outside the body's " + std::to_string(nb));
      v[k] = static_cast<int32_t>(x);
    }
    g.body_vertices.push_back(v);
    const auto b = triple(bary[i], file, "barycentric" + at);
    for (size_t k = 0; k < 3; ++k)
      if (b[k] < -1e-6 || b[k] > 1 + 1e-6)
        throw LoadError(file, "barycentric" + at + "[" + std::to_string(k) + "]",
                        "weight " + std::to_string(b[k]) + " outside [0, 1]");
    if (std::abs(b[0] + b[1] + b[2] - 1) > 1e-4)
      throw LoadError(file, "barycentric" + at, "weights do not sum to 1");
    g.barycentric.emplace_back(b[0], b[1], b[2]);
    const auto o = triple(off[i], file, "offset" + at);
    const auto l = triple(loc[i], file, "offset_local" + at);
    g.offset.row(static_cast<Eigen::Index>(i)) << o[0], o[1], o[2];
    g.offset_local.row(static_cast<Eigen::Index>(i)) << l[0], l[1], l[2];
    if (tri) {
      const int64_t t = integer((*tri)[i], file, "body_triangle" + at);
      if (t < 0 || t > std::numeric_limits<int32_t>::max())
        throw LoadError(file, "body_triangle" + at, "negative or too large");
      g.body_triangle.push_back(static_cast<int32_t>(t));
    }
  }
  if (j.contains("hidden_body_vertices")) {
    const json& h = j["hidden_body_vertices"];
    if (!h.is_array()) throw LoadError(file, "hidden_body_vertices", "expected an array");
    for (size_t i = 0; i < h.size(); ++i) {
      const std::string where = "hidden_body_vertices[" + std::to_string(i) + "]";
      const int64_t x = integer(h[i], file, where);
      if (x < 0 || x >= nb)
        throw LoadError(file, where,
                        "vertex " + std::to_string(x) + " is outside the body's " + std::to_string(nb));
      g.hidden_body_vertices.push_back(static_cast<int32_t>(x));
    }
  }

  size_t obj_vertices = 0;
  std::vector<std::array<int32_t, 3>> faces;
  read_obj_faces(obj_text, obj_file, obj_vertices, faces);
  if (obj_vertices != count)
    throw LoadError(
        obj_file, "v",
        std::to_string(obj_vertices) + " vertices; the binding " + file + " has " + std::to_string(count));
  if (faces.empty()) throw LoadError(obj_file, "f", "no faces");
  g.triangles.resize(static_cast<Eigen::Index>(faces.size()), 3);
  for (size_t f = 0; f < faces.size(); ++f)
    for (int k = 0; k < 3; ++k)
      g.triangles(static_cast<Eigen::Index>(f), k) = faces[f][static_cast<size_t>(k)];
  return g;
}

GarmentLayer read_garment_binding(const std::filesystem::path& path) {
  const std::string file = path.string();
  const std::string text = read_text(path);
  std::string obj_name = path.stem().stem().string() + ".obj";  // x.binding.json → x.obj
  check_json_nesting(text, file);
  try {
    const json j = json::parse(text);
    if (j.is_object() && j.contains("obj")) {
      if (!j["obj"].is_string()) throw LoadError(file, "obj", "expected a file name");
      obj_name = j["obj"].get<std::string>();
    }
  } catch (const json::exception&) {
    // parse_garment_binding reports the syntax error with its position
    return parse_garment_binding(text, file, "", "");
  }
  const auto obj = path.parent_path() / obj_name;
  if (!std::filesystem::exists(obj))
    throw LoadError(file, "obj", "the garment mesh '" + obj.string() + "' does not exist");
  return parse_garment_binding(text, file, read_text(obj), obj.string());
}

}  // namespace ctrlavatar::geometry
