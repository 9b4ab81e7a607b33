#include "geometry/mesh/triangle_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace ctrlavatar::geometry {

std::vector<MeshProblem> structural_problems(const TriangleMesh& m, size_t max_reports) {
  std::vector<MeshProblem> out;
  auto report = [&](std::string element, std::string message) {
    if (out.size() < max_reports) out.push_back({std::move(element), std::move(message)});
  };
  const size_t nv = m.vertex_count();
  if (m.positions.size() % 3 != 0)
    report("positions", "length " + std::to_string(m.positions.size()) + " is not a multiple of 3");
  if (!m.normals.empty() && m.normals.size() != 3 * nv)
    report("normals",
           std::to_string(m.normals.size() / 3) + " normals for " + std::to_string(nv) + " vertices");
  if (!m.colors.empty() && m.colors.size() != 3 * nv)
    report("colors",
           std::to_string(m.colors.size() / 3) + " colours for " + std::to_string(nv) + " vertices");
  if (!m.uvs.empty() && m.uvs.size() != 2 * nv)
    report("uvs",
           std::to_string(m.uvs.size() / 2) + " texture coordinates for " + std::to_string(nv) + " vertices");
  if (m.triangles.size() % 3 != 0)
    report("faces", "index count " + std::to_string(m.triangles.size()) + " is not a multiple of 3");
  if (nv == 0) report("vertices", "the mesh has no vertices");
  if (m.triangles.empty()) report("faces", "the mesh has no faces");
  size_t bad_coords = 0;
  for (size_t v = 0; v < nv; ++v) {
    const float* p = &m.positions[3 * v];
    if (!std::isfinite(p[0]) || !std::isfinite(p[1]) || !std::isfinite(p[2])) {
      if (bad_coords++ == 0)
        report("vertex " + std::to_string(v), "coordinate is not finite (" + std::to_string(p[0]) + ", " +
                                                  std::to_string(p[1]) + ", " + std::to_string(p[2]) + ")");
    }
  }
  if (bad_coords > 1)
    report("vertices", std::to_string(bad_coords) + " vertices have NaN or infinite coordinates");
  if (!m.normals.empty() && m.normals.size() == 3 * nv) {
    for (size_t i = 0; i < m.normals.size(); ++i)
      if (!std::isfinite(m.normals[i])) {
        report("vertex " + std::to_string(i / 3), "normal is not finite");
        break;
      }
  }
  size_t bad_faces = 0;
  for (size_t f = 0; f < m.triangle_count(); ++f) {
    for (int k = 0; k < 3; ++k) {
      const auto idx = m.triangles[3 * f + k];
      if (idx >= nv) {
        if (bad_faces++ == 0)
          report("face " + std::to_string(f), "vertex index " + std::to_string(idx) + " is out of range (" +
                                                  std::to_string(nv) + " vertices)");
        break;
      }
    }
  }
  if (bad_faces > 1) report("faces", std::to_string(bad_faces) + " faces index past the vertex count");
  return out;
}

std::vector<size_t> degenerate_triangles(const TriangleMesh& m, double min_area) {
  std::vector<size_t> out;
  const size_t nv = m.vertex_count();
  for (size_t f = 0; f < m.triangle_count(); ++f) {
    const auto a = m.triangles[3 * f], b = m.triangles[3 * f + 1], c = m.triangles[3 * f + 2];
    if (a >= nv || b >= nv || c >= nv) continue;  // a structural problem, reported elsewhere
    if (a == b || b == c || a == c) {
      out.push_back(f);
      continue;
    }
    double e1[3], e2[3];
    for (int k = 0; k < 3; ++k) {
      e1[k] = double(m.positions[3 * b + k]) - m.positions[3 * a + k];
      e2[k] = double(m.positions[3 * c + k]) - m.positions[3 * a + k];
    }
    const double cx = e1[1] * e2[2] - e1[2] * e2[1], cy = e1[2] * e2[0] - e1[0] * e2[2],
                 cz = e1[0] * e2[1] - e1[1] * e2[0];
    if (0.5 * std::sqrt(cx * cx + cy * cy + cz * cz) < min_area) out.push_back(f);
  }
  return out;
}

void remove_triangles(TriangleMesh& m, const std::vector<size_t>& faces) {
  std::vector<bool> drop(m.triangle_count(), false);
  for (size_t f : faces)
    if (f < drop.size()) drop[f] = true;
  size_t w = 0;
  for (size_t f = 0; f < drop.size(); ++f) {
    if (drop[f]) continue;
    for (int k = 0; k < 3; ++k) m.triangles[3 * w + k] = m.triangles[3 * f + k];
    ++w;
  }
  m.triangles.resize(3 * w);
}

void bounds(const TriangleMesh& m, float lo[3], float hi[3]) {
  if (m.vertex_count() == 0) throw std::invalid_argument("bounds of an empty mesh");
  for (int k = 0; k < 3; ++k) lo[k] = hi[k] = m.positions[k];
  for (size_t v = 1; v < m.vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) {
      lo[k] = std::min(lo[k], m.positions[3 * v + k]);
      hi[k] = std::max(hi[k], m.positions[3 * v + k]);
    }
}

}  // namespace ctrlavatar::geometry
