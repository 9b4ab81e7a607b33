#pragma once
// Skinned glTF 2.0 meshes (.gltf or .glb, via tinygltf) as BodyModels: the skin's joints with
// their full rest local transforms, inverse bind matrices, every JOINTS_n/WEIGHTS_n set (so more
// than 4 influences; float or normalised unsigned byte/short weights), indexed or plain triangle
// primitives, morph targets as shape blend shapes, and the joint animations.
//
// The model frame is the skinned mesh node's frame (its POSITIONs as stored): skinning transforms
// are inverse(mesh world) · joint world · inverse bind, which is identity at rest for a well-made
// file, and BodyModel::model_to_scene keeps the mesh world matrix (CesiumMan: Z-up → Y-up).
#include <filesystem>
#include <string>
#include <vector>

#include "geometry/body/body_model.hpp"
#include "geometry/body/gltf_animation.hpp"

namespace ctrlavatar::geometry {

struct GltfLoadOptions {
  // Which skin to load, by name; empty: the first. An unknown name is an error listing the skins.
  std::string skin;
};

struct GltfSkinnedModel {
  BodyModel body;
  std::vector<std::string> skin_names;        // every skin in the file, for the caller to choose from
  std::vector<double> morph_weights;          // the mesh's default morph-target weights (shape coefficients)
  std::vector<SkeletonAnimation> animations;  // channels on this skin's joints only
};

GltfSkinnedModel load_gltf_skin(const std::filesystem::path& path, const GltfLoadOptions& options = {});

}  // namespace ctrlavatar::geometry
