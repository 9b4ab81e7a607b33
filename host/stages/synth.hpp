#pragma once
// `ctrlavatar synth`: a clothed, textured subject from any body model and motion, in our dataset
// format (docs/formats.md), with its ground truth, made by geometry/synth/subject_synthesizer.hpp:
// per frame a scan, a pose file and measurements → subject.json, ground truth (canonical surface,
// atlas), the contact sheet (render/contact_sheet.hpp), all into a temporary folder renamed to the
// output at the end.
#include <cstdint>
#include <filesystem>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "geometry/synth/subject_synthesizer.hpp"
#include "host/ocl/context.hpp"

namespace ctrlavatar {

struct SynthRequest {
  std::string preset = "tiny";
  std::filesystem::path body;  // empty: the built-in body
  std::filesystem::path joint_map;
  std::filesystem::path motion;  // empty: the built-in sequence
  std::optional<geometry::UpAxis> motion_up;
  std::vector<std::filesystem::path> garments;  // binding files; empty: procedural garments
  uint64_t seed = 1;
  size_t frames = 0;  // 0: the preset's
  std::filesystem::path out;
  bool overwrite = false;
};

struct SynthFrameStats {
  std::string name;
  std::vector<geometry::HingeBend> bends;
  double inside_fraction = -1;  // -1: not measured (no device)
  double body_overlap = -1;
  std::vector<double> lbs_unexplained_mm;  // per hinge, as bends
  double max_displacement_mm = 0;
};

struct SynthReport {
  std::vector<SynthFrameStats> frames;
  size_t vertices = 0, triangles = 0;
  double seconds = 0;
  std::filesystem::path out;
};

// Writes the subject (docs/formats.md, "Synthetic subjects"). `ctx` measures the garment-inside
// fraction per frame (nullptr: not measured); progress lines go to `progress`. Throws
// std::invalid_argument / LoadError for bad requests and inputs; on any failure the output is
// left untouched and the temporary folder removed.
SynthReport synthesize(const SynthRequest& request, ocl::Context* ctx, std::ostream& progress);

}  // namespace ctrlavatar
