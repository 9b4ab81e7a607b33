#pragma once
// PLY meshes: ASCII and binary (either byte order), with optional normals, vertex colours and
// texture coordinates; polygons are triangulated as fans. Written by hand because Debian has no
// maintained PLY library (docs/dependencies.md); the parser is fuzzed (tests/fuzz/).
#include <filesystem>
#include <string>

#include "geometry/mesh/triangle_mesh.hpp"

namespace ctrlavatar::geometry {

enum class PlyFormat { Ascii, BinaryLittleEndian, BinaryBigEndian };

// Reads a PLY file. Throws LoadError naming the file and the element for anything wrong:
// an unreadable, empty or truncated file, a bad header, a missing x/y/z, NaN or infinite
// coordinates, a face with fewer than 3 vertices or an index past the vertex count.
TriangleMesh read_ply(const std::filesystem::path& path);
// The same on bytes in memory; `name` stands for the file in messages.
TriangleMesh parse_ply(const void* data, size_t size, const std::string& name);

// Serialises a mesh (positions, and normals/colours/uvs when present).
std::string ply_bytes(const TriangleMesh& mesh, PlyFormat format = PlyFormat::BinaryLittleEndian);
// Writes through a temporary name and renames, so a crash never leaves half a file.
void write_ply(const std::filesystem::path& path, const TriangleMesh& mesh,
               PlyFormat format = PlyFormat::BinaryLittleEndian);

}  // namespace ctrlavatar::geometry
