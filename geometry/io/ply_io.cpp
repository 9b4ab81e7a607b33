#include "geometry/io/ply_io.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "host/base/atomic_file.hpp"
#include "geometry/io/load_error.hpp"

namespace ctrlavatar::geometry {
namespace {

enum class Type { Int8, UInt8, Int16, UInt16, Int32, UInt32, Float32, Float64 };

bool parse_type(const std::string& s, Type& t) {
  static const std::pair<const char*, Type> names[] = {
      {"char", Type::Int8},      {"int8", Type::Int8},       {"uchar", Type::UInt8},
      {"uint8", Type::UInt8},    {"short", Type::Int16},     {"int16", Type::Int16},
      {"ushort", Type::UInt16},  {"uint16", Type::UInt16},   {"int", Type::Int32},
      {"int32", Type::Int32},    {"uint", Type::UInt32},     {"uint32", Type::UInt32},
      {"float", Type::Float32},  {"float32", Type::Float32}, {"double", Type::Float64},
      {"float64", Type::Float64}};
  for (const auto& [n, ty] : names)
    if (s == n) {
      t = ty;
      return true;
    }
  return false;
}

size_t type_size(Type t) {
  switch (t) {
    case Type::Int8:
    case Type::UInt8:
      return 1;
    case Type::Int16:
    case Type::UInt16:
      return 2;
    case Type::Int32:
    case Type::UInt32:
    case Type::Float32:
      return 4;
    case Type::Float64:
      return 8;
  }
  return 1;
}

struct Property {
  std::string name;
  Type type = Type::Float32;
  bool is_list = false;
  Type count_type = Type::UInt8;
};

struct Element {
  std::string name;
  size_t count = 0;
  std::vector<Property> properties;
};

// Reads values from the body of the file, ASCII or binary, and names the position in errors.
class BodyReader {
 public:
  BodyReader(const unsigned char* p, size_t size, PlyFormat f, const std::string& file)
      : p_(p), end_(p + size), format_(f), file_(file) {}

  double read(Type t, const std::string& where) {
    if (format_ == PlyFormat::Ascii) return read_ascii(where);
    const size_t n = type_size(t);
    if (size_t(end_ - p_) < n) throw LoadError(file_, where, "the file is truncated");
    unsigned char b[8];
    std::memcpy(b, p_, n);
    p_ += n;
    if (format_ == PlyFormat::BinaryBigEndian) std::reverse(b, b + n);
    switch (t) {
      case Type::Int8: {
        std::int8_t v;
        std::memcpy(&v, b, 1);
        return v;
      }
      case Type::UInt8:
        return b[0];
      case Type::Int16: {
        std::int16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::UInt16: {
        std::uint16_t v;
        std::memcpy(&v, b, 2);
        return v;
      }
      case Type::Int32: {
        std::int32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::UInt32: {
        std::uint32_t v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::Float32: {
        float v;
        std::memcpy(&v, b, 4);
        return v;
      }
      case Type::Float64: {
        double v;
        std::memcpy(&v, b, 8);
        return v;
      }
    }
    return 0;
  }
  size_t remaining() const { return size_t(end_ - p_); }

 private:
  double read_ascii(const std::string& where) {
    while (p_ < end_ && std::isspace(*p_)) ++p_;
    if (p_ == end_) throw LoadError(file_, where, "the file is truncated");
    const unsigned char* start = p_;
    while (p_ < end_ && !std::isspace(*p_)) ++p_;
    const std::string token(reinterpret_cast<const char*>(start), size_t(p_ - start));
    char* stop = nullptr;
    const double v = std::strtod(token.c_str(), &stop);
    if (token.empty() || stop != token.c_str() + token.size())
      throw LoadError(file_, where, "'" + token.substr(0, 40) + "' is not a number");
    return v;
  }
  const unsigned char* p_;
  const unsigned char* end_;
  PlyFormat format_;
  const std::string& file_;
};

// A value read from the file, for a message: integers as integers, anything else as %g
// (a cast of NaN or 1e300 to an integer type would be undefined behaviour).
std::string number_text(double v) {
  if (std::isfinite(v) && std::fabs(v) < 9e15 && v == std::floor(v))
    return std::to_string(static_cast<long long>(v));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

int find_property(const Element& e, std::initializer_list<const char*> names) {
  for (const char* n : names)
    for (size_t i = 0; i < e.properties.size(); ++i)
      if (!e.properties[i].is_list && e.properties[i].name == n) return static_cast<int>(i);
  return -1;
}

}  // namespace

TriangleMesh parse_ply(const void* data, size_t size, const std::string& file) {
  const auto* bytes = static_cast<const unsigned char*>(data);
  if (size == 0) throw LoadError(file, "", "the file is empty");

  // ---- header ----
  constexpr size_t kMaxHeader = 1 << 16;
  const std::string head(reinterpret_cast<const char*>(bytes), std::min(size, kMaxHeader));
  const size_t end_pos = head.find("end_header");
  if (head.rfind("ply", 0) != 0) throw LoadError(file, "header", "not a PLY file (it must start with 'ply')");
  if (end_pos == std::string::npos)
    throw LoadError(file, "header", "no 'end_header' line in the first 64 KiB");
  size_t body_start = end_pos + std::strlen("end_header");
  if (body_start < size && bytes[body_start] == '\r') ++body_start;
  if (body_start < size && bytes[body_start] == '\n') ++body_start;

  std::istringstream lines(head.substr(0, end_pos));
  std::string line;
  std::getline(lines, line);  // "ply"
  bool have_format = false;
  PlyFormat format = PlyFormat::Ascii;
  std::vector<Element> elements;
  int line_no = 1;
  while (std::getline(lines, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream in(line);
    std::string word;
    if (!(in >> word) || word == "comment" || word == "obj_info") continue;
    const std::string where = "header line " + std::to_string(line_no);
    if (word == "format") {
      std::string f, version;
      in >> f >> version;
      if (f == "ascii")
        format = PlyFormat::Ascii;
      else if (f == "binary_little_endian")
        format = PlyFormat::BinaryLittleEndian;
      else if (f == "binary_big_endian")
        format = PlyFormat::BinaryBigEndian;
      else
        throw LoadError(file, where, "unknown format '" + f + "'");
      if (version != "1.0") throw LoadError(file, where, "unsupported PLY version '" + version + "'");
      have_format = true;
    } else if (word == "element") {
      Element e;
      long long count = -1;
      if (!(in >> e.name >> count) || count < 0)
        throw LoadError(file, where, "an element needs a name and a non-negative count");
      e.count = static_cast<size_t>(count);
      elements.push_back(std::move(e));
    } else if (word == "property") {
      if (elements.empty()) throw LoadError(file, where, "a property before any element");
      Property p;
      std::string t;
      in >> t;
      if (t == "list") {
        std::string ct, it;
        in >> ct >> it >> p.name;
        p.is_list = true;
        if (!parse_type(ct, p.count_type) || !parse_type(it, p.type))
          throw LoadError(file, where, "unknown list types '" + ct + " " + it + "'");
        if (p.count_type == Type::Float32 || p.count_type == Type::Float64)
          throw LoadError(file, where, "a list count must be an integer type");
      } else {
        in >> p.name;
        if (!parse_type(t, p.type)) throw LoadError(file, where, "unknown property type '" + t + "'");
      }
      if (p.name.empty()) throw LoadError(file, where, "a property needs a name");
      elements.back().properties.push_back(std::move(p));
    } else {
      throw LoadError(file, where, "unexpected '" + word + "'");
    }
  }
  if (!have_format) throw LoadError(file, "header", "no 'format' line");

  const Element* vertex_el = nullptr;
  const Element* face_el = nullptr;
  for (const auto& e : elements) {
    if (e.name == "vertex") vertex_el = &e;
    if (e.name == "face") face_el = &e;
  }
  if (!vertex_el) throw LoadError(file, "header", "no 'vertex' element");
  const int ix = find_property(*vertex_el, {"x"}), iy = find_property(*vertex_el, {"y"}),
            iz = find_property(*vertex_el, {"z"});
  if (ix < 0 || iy < 0 || iz < 0) throw LoadError(file, "vertex", "needs scalar properties x, y and z");
  if (vertex_el->count > std::numeric_limits<std::uint32_t>::max())
    throw LoadError(file, "vertex", "more than 2^32 vertices are not supported");
  const int inx = find_property(*vertex_el, {"nx"}), iny = find_property(*vertex_el, {"ny"}),
            inz = find_property(*vertex_el, {"nz"});
  const int ir = find_property(*vertex_el, {"red", "r"}), ig = find_property(*vertex_el, {"green", "g"}),
            ib = find_property(*vertex_el, {"blue", "b"});
  const int iu = find_property(*vertex_el, {"s", "u", "texture_u", "texture_s"}),
            iv = find_property(*vertex_el, {"t", "v", "texture_v", "texture_t"});
  const bool has_normals = inx >= 0 && iny >= 0 && inz >= 0;
  const bool has_colors = ir >= 0 && ig >= 0 && ib >= 0;
  const bool has_uvs = iu >= 0 && iv >= 0;
  int face_list = -1;
  if (face_el)
    for (size_t i = 0; i < face_el->properties.size(); ++i)
      if (face_el->properties[i].is_list &&
          (face_el->properties[i].name == "vertex_indices" || face_el->properties[i].name == "vertex_index"))
        face_list = static_cast<int>(i);
  if (face_el && face_el->count > 0 && face_list < 0)
    throw LoadError(file, "face", "needs a list property 'vertex_indices'");

  // ---- body ----
  BodyReader body(bytes + std::min(body_start, size), size - std::min(body_start, size), format, file);
  // Refuse counts the remaining bytes cannot hold before allocating for them (fuzzed headers).
  for (const auto& e : elements) {
    size_t min_bytes = 0;
    for (const auto& p : e.properties) min_bytes += p.is_list ? type_size(p.count_type) : type_size(p.type);
    if (format == PlyFormat::Ascii)
      min_bytes = std::max<size_t>(1, e.properties.size() * 2);  // "0 " per value
    if (min_bytes > 0 && e.count > body.remaining() / min_bytes)
      throw LoadError(file, e.name,
                      "the header declares " + std::to_string(e.count) + " " + e.name +
                          " entries but the file is too short for them (truncated?)");
  }

  TriangleMesh mesh;
  mesh.positions.reserve(3 * vertex_el->count);
  if (has_normals) mesh.normals.reserve(3 * vertex_el->count);
  if (has_colors) mesh.colors.reserve(3 * vertex_el->count);
  if (has_uvs) mesh.uvs.reserve(2 * vertex_el->count);
  std::vector<double> values;
  for (const auto& e : elements) {
    if (e.properties.empty()) continue;  // nothing to read, whatever the count says
    const bool is_vertex = &e == vertex_el, is_face = &e == face_el;
    values.resize(e.properties.size());
    for (size_t i = 0; i < e.count; ++i) {
      const std::string where = e.name + " " + std::to_string(i);
      for (size_t k = 0; k < e.properties.size(); ++k) {
        const auto& p = e.properties[k];
        if (!p.is_list) {
          values[k] = body.read(p.type, where);
          continue;
        }
        const double count_d = body.read(p.count_type, where);
        if (!(count_d >= 0 && count_d <= 1e6))
          throw LoadError(file, where, "list length " + number_text(count_d) + " is invalid");
        const size_t count = static_cast<size_t>(count_d);
        if (is_face && static_cast<int>(k) == face_list) {
          if (count < 3)
            throw LoadError(file, where,
                            "has " + std::to_string(count) + " vertices; a face needs at least 3");
          std::uint32_t first = 0, prev = 0;
          for (size_t j = 0; j < count; ++j) {
            const double idx = body.read(p.type, where);
            if (idx < 0 || idx >= double(vertex_el->count) || idx != std::floor(idx))
              throw LoadError(file, where,
                              "vertex index " + number_text(idx) + " is out of range (" +
                                  std::to_string(vertex_el->count) + " vertices)");
            const auto v = static_cast<std::uint32_t>(idx);
            if (j == 0) first = v;
            if (j >= 2) mesh.triangles.insert(mesh.triangles.end(), {first, prev, v});  // fan
            prev = v;
          }
        } else {
          for (size_t j = 0; j < count; ++j) body.read(p.type, where);  // a list we do not use
        }
      }
      if (is_vertex) {
        const double x = values[ix], y = values[iy], z = values[iz];
        if (!std::isfinite(x) || !std::isfinite(y) || !std::isfinite(z))
          throw LoadError(file, where, "coordinate is not finite");
        mesh.positions.insert(mesh.positions.end(), {float(x), float(y), float(z)});
        if (has_normals)
          mesh.normals.insert(mesh.normals.end(),
                              {float(values[inx]), float(values[iny]), float(values[inz])});
        if (has_colors) {
          for (int c : {ir, ig, ib}) {
            const bool is_float =
                e.properties[c].type == Type::Float32 || e.properties[c].type == Type::Float64;
            const double v = is_float ? values[c] * 255.0 : values[c];
            mesh.colors.push_back(
                static_cast<std::uint8_t>(std::clamp(std::lround(std::isfinite(v) ? v : 0.0), 0L, 255L)));
          }
        }
        if (has_uvs) mesh.uvs.insert(mesh.uvs.end(), {float(values[iu]), float(values[iv])});
      }
    }
  }
  return mesh;
}

TriangleMesh read_ply(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(path.string(), "", "cannot open the file");
  std::string data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse_ply(data.data(), data.size(), path.string());
}

std::string ply_bytes(const TriangleMesh& m, PlyFormat format) {
  const size_t nv = m.vertex_count(), nf = m.triangle_count();
  const bool normals = m.normals.size() == 3 * nv && nv > 0, colors = m.colors.size() == 3 * nv && nv > 0,
             uvs = m.uvs.size() == 2 * nv && nv > 0;
  std::ostringstream out;
  out << "ply\nformat "
      << (format == PlyFormat::Ascii                ? "ascii"
          : format == PlyFormat::BinaryLittleEndian ? "binary_little_endian"
                                                    : "binary_big_endian")
      << " 1.0\ncomment written by ctrlavatar\nelement vertex " << nv
      << "\nproperty float x\nproperty float y\nproperty float z\n";
  if (normals) out << "property float nx\nproperty float ny\nproperty float nz\n";
  if (colors) out << "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  if (uvs) out << "property float s\nproperty float t\n";
  out << "element face " << nf << "\nproperty list uchar uint vertex_indices\nend_header\n";

  if (format == PlyFormat::Ascii) {
    out.precision(std::numeric_limits<float>::max_digits10);
    for (size_t v = 0; v < nv; ++v) {
      out << m.positions[3 * v] << ' ' << m.positions[3 * v + 1] << ' ' << m.positions[3 * v + 2];
      if (normals)
        out << ' ' << m.normals[3 * v] << ' ' << m.normals[3 * v + 1] << ' ' << m.normals[3 * v + 2];
      if (colors)
        out << ' ' << int(m.colors[3 * v]) << ' ' << int(m.colors[3 * v + 1]) << ' '
            << int(m.colors[3 * v + 2]);
      if (uvs) out << ' ' << m.uvs[2 * v] << ' ' << m.uvs[2 * v + 1];
      out << '\n';
    }
    for (size_t f = 0; f < nf; ++f)
      out << "3 " << m.triangles[3 * f] << ' ' << m.triangles[3 * f + 1] << ' ' << m.triangles[3 * f + 2]
          << '\n';
    return out.str();
  }
  const bool swap = format == PlyFormat::BinaryBigEndian;
  auto put = [&out, swap](const void* p, size_t n) {
    unsigned char b[8];
    std::memcpy(b, p, n);
    if (swap) std::reverse(b, b + n);
    out.write(reinterpret_cast<const char*>(b), static_cast<std::streamsize>(n));
  };
  for (size_t v = 0; v < nv; ++v) {
    for (int k = 0; k < 3; ++k) put(&m.positions[3 * v + k], 4);
    if (normals)
      for (int k = 0; k < 3; ++k) put(&m.normals[3 * v + k], 4);
    if (colors)
      for (int k = 0; k < 3; ++k) put(&m.colors[3 * v + k], 1);
    if (uvs)
      for (int k = 0; k < 2; ++k) put(&m.uvs[2 * v + k], 4);
  }
  const std::uint8_t three = 3;
  for (size_t f = 0; f < nf; ++f) {
    put(&three, 1);
    for (int k = 0; k < 3; ++k) put(&m.triangles[3 * f + k], 4);
  }
  return out.str();
}

void write_ply(const std::filesystem::path& path, const TriangleMesh& mesh, PlyFormat format) {
  write_file_atomically(path, ply_bytes(mesh, format));
}

}  // namespace ctrlavatar::geometry
