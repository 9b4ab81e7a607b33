#pragma once
// A subject on disk: a folder with `subject.json` (the manifest) and, per frame, a scan and the
// body-model pose fitted to it. The format is documented in docs/formats.md.
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "geometry/body/smplx_pose_schema.hpp"

namespace ctrlavatar {

constexpr int kSubjectFormatVersion = 1;
constexpr const char* kSubjectManifest = "subject.json";

struct BodyModelRef {
  std::string type = "builtin";  // "builtin", "smplx" or "gltf"
  std::string path;              // model file, relative to the subject folder (smplx, gltf)
  std::string gender;            // smplx: "neutral", "male" or "female"
  std::string skin;              // gltf: which skin, when the file has several
  std::string joint_map;         // gltf: SMPL-X → rig joint names (read_smplx_joint_map), relative to the
                                 // subject folder; needed when the frames' poses are in the SMPL-X layout
  // body_model.hands: what the frames' hand values mean ({"flat_hand_mean": bool, "pca_components":
  // 0–45}); absent = not stated (45 axis-angle values, posed as given). `check` refuses a stated
  // convention the body cannot pose (PCA or a mean hand on the built-in body).
  std::optional<geometry::HandConvention> hands;
};

struct SubjectFrame {
  std::string name;
  std::string scan;  // relative to the subject folder: .ply, .obj or .glb/.gltf
  std::string pose;  // relative to the subject folder: .json or .npz in the SMPL-X layout
};

struct Subject {
  int version = kSubjectFormatVersion;
  std::string units = "metres";
  std::string up_axis = "y";  // "y" or "z"
  BodyModelRef body;
  std::vector<double> betas;  // shape coefficients of the body fit
  std::vector<SubjectFrame> frames;
  std::vector<std::string> train, test;  // frame names
};

// One problem found by check_subject: the file, the element in it, what is wrong.
struct SubjectProblem {
  std::string file;
  std::string element;
  std::string message;
  bool warning = false;  // reported, but the subject is still usable (e.g. degenerate faces)
  std::string text() const;
};

// Reads and structurally validates the manifest; throws LoadError on the first problem.
Subject read_subject(const std::filesystem::path& folder);
// Writes `folder/subject.json` atomically.
void write_subject(const std::filesystem::path& folder, const Subject& subject);

struct CheckOptions {
  bool read_scans = true;  // parse every scan (slow for big datasets, but that is the point)
};
// Validates everything and reports every problem at once: the manifest's fields, each frame's
// scan and pose (exist, parse, finite, right sizes), unique frame names, the split.
std::vector<SubjectProblem> check_subject(const std::filesystem::path& folder,
                                          const CheckOptions& options = {});

// The problems of one pose file in the SMPL-X layout (JSON or .npz), all at once.
// With `hands`, the hand widths must also match that convention.
std::vector<SubjectProblem> check_pose_file(
    const std::filesystem::path& path, const std::optional<geometry::HandConvention>& hands = std::nullopt);
// The same for JSON text in memory; `file` names it in the problems.
std::vector<SubjectProblem> check_pose_json(
    const std::string& text, const std::string& file,
    const std::optional<geometry::HandConvention>& hands = std::nullopt);

}  // namespace ctrlavatar
