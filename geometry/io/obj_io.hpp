#pragma once
// OBJ meshes (tinyobjloader): positions, optional normals, texture coordinates and `v x y z r g b`
// vertex colours, polygons triangulated; the diffuse texture (map_Kd) of the MTL file is recorded
// as an absolute path. A vertex is emitted per distinct (position, uv, normal) triple, so the
// mesh is indexed once for the device.
#include <filesystem>
#include <string>

#include "geometry/mesh/triangle_mesh.hpp"

namespace ctrlavatar::geometry {

// Throws LoadError naming the file and the element: unreadable file, parse errors, a face index
// out of range, NaN or infinite coordinates, a referenced texture that does not exist.
TriangleMesh read_obj(const std::filesystem::path& path);
// OBJ (and optional MTL) text in memory; `name` stands for the file in messages. A texture named
// by the MTL is resolved against `base_dir` (not checked for existence when base_dir is empty).
TriangleMesh parse_obj(const std::string& obj_text, const std::string& mtl_text, const std::string& name,
                       const std::filesystem::path& base_dir = {});

}  // namespace ctrlavatar::geometry
