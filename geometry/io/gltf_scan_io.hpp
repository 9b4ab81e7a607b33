#pragma once
// glTF 2.0 scans (.glb / .gltf): every triangle primitive of the default scene's meshes, in world
// coordinates (node transforms applied, normals by the inverse transpose), with NORMAL, COLOR_0
// (float or normalised integers, RGB or RGBA) and TEXCOORD_0 when present. A skinned mesh is read
// at rest. The base-colour texture is recorded when it is an external image file; an image
// embedded in the file is not extracted yet (the mesh then has uvs and no texture path).
#include <filesystem>

#include "geometry/mesh/triangle_mesh.hpp"

namespace ctrlavatar::geometry {

// Throws LoadError naming the file and the element (mesh, primitive, accessor) that is wrong.
TriangleMesh read_gltf_scan(const std::filesystem::path& path);

}  // namespace ctrlavatar::geometry
