#pragma once
// The one SMPL-X pose schema: which parameters a pose holds and how wide each is, shared by the
// motion reader (geometry/body/pose_io.hpp), the subject validator (`check`,
// geometry/dataset/subject.hpp) and every writer (`synth`'s poses/fNNNN.json).
//
//   parameter        values                                   a subject frame   a motion frame
//   global_orient    3 (axis-angle of the pelvis)             required          one of these two
//   body_pose        63 (21 joints × 3)                       required          one of these two
//   transl           3                                         required          optional
//   jaw_pose, leye_pose, reye_pose   3 each                    optional          optional
//   left/right_hand_pose  45 axis-angle, or 1–45 PCA coefficients, both hands the same kind
//   expression       1–100 (SMPL-X has 10; the 2020 models 50 or 100)
//   betas            1–300 (what the body has: SMPL-X 10–300, a glTF body its morph targets)
// Metadata that may stand beside them in a JSON pose: "up" ("Y" | "Z"), "metres_per_unit", "fps".
// Any other key is an error (a misspelt "body_poses" must not pass as the rest pose).
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "geometry/body/smplx_pose.hpp"

namespace ctrlavatar::geometry {

enum class PoseUse {
  SubjectFrame,  // a subject's fit: the scan was captured in this pose, so transl is part of it
  MotionFrame,   // a frame of a motion to play: the root may stay where it is
};

struct SmplxParameter {
  const char* name;
  size_t min_values, max_values;  // inclusive
  bool required_in_subject;
};
const std::vector<SmplxParameter>& smplx_parameters();
bool is_pose_metadata_key(const std::string& key);  // up, metres_per_unit, fps

struct PoseSchemaProblem {
  std::string field;
  std::string message;
};

// Every problem of one frame's parameters, by name → number of values (a value that was not a
// list of numbers is reported by the caller and left out of `widths`, named in `unreadable` so it
// is not also called missing). Checks: unknown names, widths, required parameters for `use`,
// hands of different kinds.
std::vector<PoseSchemaProblem> check_smplx_parameters(const std::map<std::string, size_t>& widths, PoseUse use,
                                                      const std::vector<std::string>& unreadable = {});

// The values of one parameter in a one-pose JSON: a list of numbers, or a list of lists of numbers
// (body_pose as 21 × 3), flattened in order; false for anything else (a string, an object, deeper
// nesting, an empty list).
bool flatten_pose_values(const nlohmann::json& value, std::vector<double>& out);

// The JSON form of one pose that `synth` writes and the reader takes as a one-frame motion:
// {"global_orient": [3], "transl": [3], "body_pose": [63], "jaw_pose", "leye_pose", "reye_pose",
//  "left_hand_pose", "right_hand_pose", "expression", "betas"}; empty expression and betas are
// left out (neutral face, the body's mean shape), so a file holds only what the body has.
nlohmann::json smplx_pose_to_json(const SmplxPose& pose);

}  // namespace ctrlavatar::geometry
