#pragma once
// Everything `ctrlavatar view BODY [--pose FILE --frame N] --png OUT.png` does, as a library call:
// load a body by its extension (.npz SMPL-X, .glb/.gltf skinned mesh) or the built-in body (the
// path "builtin"), pose it (SMPL-X motion in .npy/.npz/.json, or a .bvh retargeted to SMPL-X; a
// glTF body by its own animation at a time, or
// by SMPL-X poses through a joint map, the built-in SMPL-X skeleton as the source), and draw the
// front/side preview.
#include <filesystem>
#include <optional>
#include <string>

#include "render/preview.hpp"

namespace ctrlavatar::geometry {

struct BodyViewRequest {
  std::filesystem::path body;
  std::filesystem::path pose;       // empty: rest pose
  size_t frame = 0;                 // which frame of the pose file
  std::optional<UpAxis> pose_up;    // capture frame for pose files that do not say (.npy)
  bool flat_hand_mean = true;       // as the MHR/AMASS poses expect
  double animation_time = -1.0;     // glTF bodies: seconds into their first animation; < 0: rest
  std::string skin;                 // glTF: which skin (default: the first)
  std::filesystem::path joint_map;  // glTF + pose file: SMPL-X → rig joint names (read_smplx_joint_map)
  PreviewOptions image;
  // glTF + pose file: scale the pose's translation by the ratio of bone lengths (a motion made on
  // another skeleton: true) or not (the body's own poses, as a glTF subject's poses/fNNNN.json:
  // false). geometry/body/retarget.hpp, RigRetargetOptions.
  bool scale_translation = true;
};

struct BodyView {
  PreviewImage image;
  std::string summary;  // one line: what was drawn
  Vertices vertices;    // the posed body that was drawn (model frame)
};

// Throws LoadError for unreadable inputs (naming file and field, e.g. a frame out of range) and
// std::invalid_argument for requests that do not fit the body (a pose file for a glTF body
// without a joint map).
BodyView render_body_view(const BodyViewRequest& request);

}  // namespace ctrlavatar::geometry
