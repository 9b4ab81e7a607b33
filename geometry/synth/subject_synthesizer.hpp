#pragma once
// The synthetic subject generator behind `ctrlavatar synth` (the stage, host/stages/synth.hpp,
// writes what it makes). A subject is
//   scans   = LBS(canonical clothed surface + expression) + pose-dependent folds and hem drape
//   ground truth = the canonical clothed surface in SMPL-X's zero pose (neutral face, no folds)
// with LBS from the body's own rest (geometry/body/rig_posing.hpp), where the surface is built.
// so everything a scan has beyond LBS of the ground truth is what the IDN must learn.
//
// Steps: load the body (SMPL-X .npz, skinned glTF with a SMPL-X joint map, or the built-in body)
// → garments (procedural top and trousers, or CC0 binding files) → the clothed surface
// (geometry/synth/clothed_surface.hpp, subdivided per preset) → texture (vertex colours and a UV atlas)
// → per pose: the scan's vertices, folds and expression included, and the measurements of the
// LBS-unexplained part.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

#include "geometry/synth/body_regions.hpp"
#include "geometry/synth/clothed_surface.hpp"
#include "geometry/synth/garment.hpp"
#include "geometry/synth/pose_dependent_folds.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "geometry/synth/synthetic_texture.hpp"
#include "host/ocl/context.hpp"
#include "geometry/dataset/subject.hpp"

namespace ctrlavatar {

struct SynthPreset {
  std::string name;
  size_t frames = 4;
  // Midpoint subdivision (at most twice each) of the garment layers while their mean edge is longer
  // than garment_edge (prints need the density), then of the whole surface while the skin's is
  // longer than skin_edge; metres.
  double garment_edge = 0.015;
  double skin_edge = 0.03;
  int atlas_cell = 6;  // pixels per triangle pair in the UV atlas
  int tile_width = 160, tile_height = 240;
};
// The mean edge length of the garment layers' faces (garments) or of the skin's, model units.
double mean_edge(const geometry::ClothedSurface& surface, bool garments);

// "tiny" (tests: 4 frames, edges ≤ 1.5 cm on garments, seconds) or "demo" (16 frames, ≤ 1 cm); throws
// std::invalid_argument for another name.
SynthPreset synth_preset(const std::string& name);

// A body that SMPL-X poses drive: an SMPL-X-layout model (built-in, .npz) directly, any other rig
// through a joint map and the built-in SMPL-X skeleton (geometry/body/retarget.hpp). Every body is
// kept in its own rest and posed one way (geometry/body/rig_posing.hpp: LBS from the rig's rest with
// the composed bone transforms), the same as `view` poses it. The canonical clothed surface is built
// on that rest; what synth writes in SMPL-X's zero pose (the ground truth) is the rest surface posed
// there by the same posing. For a rig whose rest is not the zero pose (MakeHuman's A-pose with bent
// elbows) the folds count bends from the zero pose, so "no bend" means the same on every body.
//
// Poses: the subject's poses (what synth writes as poses/fNNNN.json, what joint_world and the
// synthesizer take) are the rig's own: their `transl` is metres of the rig, applied unscaled. A
// motion made on the SMPL-X skeleton (the built-in motion, a motion file) becomes subject poses by
// subject_pose(), which scales its `transl` once by the ratio of bone lengths.
struct SynthBody {
  geometry::BodyModel body;                           // the body as loaded, in its own rest
  std::shared_ptr<const geometry::SmplxModel> smplx;  // set for SMPL-X-layout bodies
  geometry::SmplxModel skeleton;  // the SMPL-X side of motion (smplx itself, or the built-in skeleton)
  std::vector<std::pair<std::string, std::string>> joint_map;  // (SMPL-X, rig) for other rigs
  BodyModelRef ref;                                            // how subject.json names it
  std::filesystem::path file;                                  // the body file (empty for the built-in body)
  std::filesystem::path joint_map_file;
  double translation_scale = 1.0;  // rig / skeleton bone lengths (1 for SMPL-X-layout bodies)

  // true for SMPL-X-layout bodies, whose rest is the zero pose.
  bool rest_is_zero_pose() const { return smplx != nullptr; }
  // Posed joints (world, model frame) and the bone transforms from the rest, for a subject pose.
  geometry::RigBones bones(const geometry::SmplxPose& pose) const;
  geometry::Matrices4 joint_world(const geometry::SmplxPose& pose) const { return bones(pose).joint_world; }
  // A frame of a motion made on `skeleton` (in its frame: Y-up metres, as builtin_motion and
  // load_motion give it; another frame throws std::invalid_argument) as the
  // subject's own pose: `transl` × translation_scale. The same pose for SMPL-X-layout bodies.
  geometry::SmplxPose subject_pose(const geometry::SmplxPose& motion_frame) const;
};

// .npz (SMPL-X), .glb/.gltf (joint map: `joint_map`, else BODY.joints.json beside a glTF body)
// or empty / "builtin" for the built-in body (geometry/body/builtin_body.hpp, made once per process).
// Throws LoadError / std::invalid_argument.
SynthBody load_synth_body(const std::filesystem::path& body, const std::filesystem::path& joint_map = {});

struct SynthFrame {
  geometry::Vertices scan;  // the scan's vertices (surface topology)
  geometry::Vertices
      lbs;  // LBS of the canonical surface: what the scan would be without folds and expression
  geometry::Vertices posed_body;  // the whole body (closed), posed with the expression, for inside tests
  std::vector<geometry::HingeBend> bends;
  geometry::Matrices4 joint_world;
};

// The canonical clothed surface of one body with its garments, texture and fold model; poses it.
class SubjectSynthesizer {
 public:
  // `garments` empty: the procedural top and trousers. The seed picks the texture style and the
  // fold phases.
  SubjectSynthesizer(const SynthBody& body, std::vector<geometry::GarmentLayer> garments,
                     const SynthPreset& density, uint64_t seed);

  SynthFrame pose(const geometry::SmplxPose& pose) const;

  const SynthBody& body() const { return body_; }
  const geometry::BodyRegions& regions() const { return regions_; }
  const geometry::ClothedSurface& surface() const { return surface_; }
  const geometry::SkinningWeights& weights() const { return weights_; }
  const geometry::PoseDependentFolds& folds() const { return *folds_; }
  const std::vector<uint8_t>& colours() const { return colours_; }
  const geometry::SyntheticTexture& texture() const { return *texture_; }
  const std::vector<geometry::SurfaceRegion>& surface_regions() const { return surface_regions_; }
  const std::vector<geometry::GarmentLayer>& garments() const { return garments_; }
  std::vector<char> garment_mask() const;  // 1 for garment vertices of the surface
  // "jaw → mouth_open", "SMPL-X expression", or "none".
  const std::string& expression_source() const { return expression_source_; }
  // The canonical clothed surface in SMPL-X's zero pose (the ground truth synth writes): the surface
  // itself for SMPL-X-layout bodies, the rest surface posed to the zero pose for other rigs.
  const geometry::Vertices& zero_pose_surface() const {
    return rig_rest_ ? zero_pose_surface_ : surface_.canonical;
  }

 private:
  geometry::Vertices expression_offsets(const geometry::SmplxPose& pose) const;  // per body vertex
  const SynthBody& body_;
  geometry::BodyRegions regions_;
  std::vector<geometry::GarmentLayer> garments_;
  geometry::ClothedSurface surface_;
  geometry::SkinningWeights weights_;
  std::unique_ptr<geometry::PoseDependentFolds> folds_;
  std::unique_ptr<geometry::SyntheticTexture> texture_;
  std::vector<geometry::SurfaceRegion> surface_regions_;
  std::vector<uint8_t> colours_;
  std::string expression_source_ = "none";
  int mouth_open_shape_ = -1;
  bool rig_rest_ = false;                 // the rest is not the zero pose (a glTF rig)
  geometry::Vertices zero_pose_surface_;  // set when rig_rest_
};

// Per hinge: the largest distance from a scan garment vertex within 1.5σ of the posed joint to
// the LBS-posed canonical surface (model units; the LBS-unexplained part near that joint).
std::vector<double> lbs_unexplained_near_hinges(const SubjectSynthesizer& synth, const SynthFrame& frame);
struct InsideMeasure {
  double garment = 0;       // garment vertices inside the posed body (generalised winding number > 0.5)
  double body_overlap = 0;  // body vertices pushed 5 mm out along their normal and still inside the
                            // body: where LBS drives the body into itself (a squat's thighs, a bent elbow)
};
InsideMeasure garment_inside_fraction(ocl::Context& ctx, const SubjectSynthesizer& synth,
                                      const SynthFrame& frame);

}  // namespace ctrlavatar
