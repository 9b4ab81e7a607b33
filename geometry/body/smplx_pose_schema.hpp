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
//
// The hand convention (HandConvention: a subject states it in subject.json's body_model.hands)
// says what the hand values mean, as smplx's use_pca / num_pca_comps / flat_hand_mean do:
//   full 45-value hand pose = (flat_hand_mean ? 0 : hands_mean) + (PCA ? coeffs · components[:n] : values)
// so a subject's hands need the body's PCA space (n > 0) or mean hand (flat_hand_mean false).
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
std::vector<PoseSchemaProblem> check_smplx_parameters(const std::map<std::string, size_t>& widths,
                                                      PoseUse use,
                                                      const std::vector<std::string>& unreadable = {});

// What the hand values of a set of poses mean (smplx's flat_hand_mean and num_pca_comps).
struct HandConvention {
  bool flat_hand_mean = false;  // false (the smplx default): the values are relative to the mean hand
  int pca_components = 0;       // 0: 45 axis-angle values per hand; 1–45: that many PCA coefficients
};

// Problems of the hand widths against a stated convention: 45 values per hand for axis-angle,
// exactly `pca_components` for PCA (a missing hand is fine: it is the convention's zero).
std::vector<PoseSchemaProblem> check_hand_convention(const std::map<std::string, size_t>& widths,
                                                     const HandConvention& hands);

// Why a body cannot pose hands in this convention ("" when it can): `pca_rows` is how many PCA
// components the body has per hand (0: none), `has_mean_hand` whether it has a mean hand. The
// built-in body and glTF rigs have neither.
std::string hand_convention_unsupported(const HandConvention& hands, size_t pca_rows, bool has_mean_hand);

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
