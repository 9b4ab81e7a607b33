#pragma once
// An indexed triangle mesh as scans arrive: positions, optional per-vertex normals, colours and
// texture coordinates, and an optional texture image path. Flat arrays (3 floats per position),
// ready to upload to the device.
#include <cstdint>
#include <string>
#include <vector>

namespace ctrlavatar::geometry {

struct TriangleMesh {
  std::vector<float> positions;          // 3 per vertex, metres
  std::vector<float> normals;            // empty, or 3 per vertex
  std::vector<std::uint8_t> colors;      // empty, or 3 per vertex (sRGB, 0..255)
  std::vector<float> uvs;                // empty, or 2 per vertex (OpenGL convention: v up)
  std::vector<std::uint32_t> triangles;  // 3 vertex indices per face, counter-clockwise from outside
  std::string texture_path;              // empty, or the image the uvs index (absolute path)

  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return triangles.size() / 3; }
};

// One thing wrong with a mesh, named by element ("vertex 17", "face 3").
struct MeshProblem {
  std::string element;
  std::string message;
};

// Every structural problem: attribute arrays of the wrong length, NaN or infinite coordinates,
// face indices out of range. An empty result means the mesh is usable.
std::vector<MeshProblem> structural_problems(const TriangleMesh& mesh, size_t max_reports = 20);

// Faces with a repeated vertex index or (near) zero area (area < min_area, in square metres).
std::vector<size_t> degenerate_triangles(const TriangleMesh& mesh, double min_area = 1e-14);

// Removes the given faces (indices from degenerate_triangles); vertices are kept.
void remove_triangles(TriangleMesh& mesh, const std::vector<size_t>& faces);

// Axis-aligned bounds: min xyz, max xyz. Throws for an empty mesh.
void bounds(const TriangleMesh& mesh, float lo[3], float hi[3]);

}  // namespace ctrlavatar::geometry
