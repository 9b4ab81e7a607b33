#pragma once
// Garment bindings on disk: `<name>.binding.json` (the format of the CC0 MakeHuman garments in
// ../shared/data/clothes, docs/formats.md) plus the garment's triangle OBJ beside it, named by
// the binding's "obj" field. Vertex i of the binding is vertex i of the OBJ (its `v` lines in
// order; texture coordinates and normals are not needed and not read).
#include <filesystem>
#include <string>

#include "geometry/synth/garment.hpp"

namespace ctrlavatar::geometry {

// Throws LoadError naming the file and field: unreadable files, JSON syntax, a missing field,
// arrays of the wrong length, non-numbers or non-finite numbers, barycentric weights outside
// [0, 1] or not summing to 1, vertex indices past body_vertex_count, OBJ faces past its vertices,
// an OBJ with a different vertex count.
GarmentLayer read_garment_binding(const std::filesystem::path& binding_json);
// The same on text in memory; `file` and `obj_file` name them in errors.
GarmentLayer parse_garment_binding(const std::string& json_text, const std::string& file,
                                   const std::string& obj_text, const std::string& obj_file);

}  // namespace ctrlavatar::geometry
