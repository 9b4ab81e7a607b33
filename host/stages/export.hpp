#pragma once
// Everything `ctrlavatar export BODY [--motion FILE] [--max-vertices N] --out body.glb` does, as a
// library call: an engine-ready skinned glTF 2.0 binary (geometry/io/gltf_writer.hpp) of a body
// (the built-in body or an SMPL-X .npz) or of a trained AVATAR folder (one with avatar.json), and a motion.
//
// Rest pose: the body's own rest — SMPL-X's zero pose (the built-in body's T-pose), at the motion's
// betas (frame 0; every frame must share them), neutral expression — with identity rest rotations,
// so the exported rest pose is the body model's canonical pose (docs/formats.md).
//
// The runtime ("our posing") is pose_smplx per frame. The file reproduces it as:
//   joint locals  from the runtime's joint world matrices: L_root = G_root, L_j = G_parent⁻¹ G_j
//   skin          the body's weights, top 4 renormalised (geometry/deform/skin_export.hpp)
//   morphs        what the skeleton and the 4-weight skin miss, unskinned into the rest frame:
//                   d_fv = A_fv⁻¹ (y_fv − t_fv) − x_v,  A_fv, t_fv = Σ_i w'_vi T_f,j_vi  (linear,
//                   translation)
//                 (the SMPL-X pose correctives, the expression, the truncation's error, later the IDN's
//                 offsets), compressed to K ≤ 8 targets with weights in [0, 1]
// and K is the smallest whose played-back distance to the runtime (pose_gltf_like vs pose_smplx, every
// frame and vertex) meets the tolerance: mean ≤ 1 mm and max ≤ 5 mm by default.
//
// An avatar (prepare_avatar_export): the runtime is AvatarPoser (IDN⁻¹ + weights at x_c + LBS) per
// frame. Rest pose = the avatar's canonical (Da) pose: the bind pose is the canonical pose, joint rest
// locals L_j = W_parent(c)⁻¹ W_j(c), inverse bind W_j(c)⁻¹ (geometry/avatar/avatar_motion.hpp), so
// the skinning matrices are the runtime's T_rel. Vertices: the canonical mesh x_o (canonical.ply);
// skin: the learned weights w(x_c) at the canonical pose, top 4; colours: canonical_colors.ply
// (nearest vertex) when the folder has it, else a neutral grey; the morphs: what the skeleton and
// the 4-weight skin miss of the runtime (the IDN's pose-dependent offsets, the pose-dependent
// weights, the truncation), by the same finish_skinned_export as the body.
#include <Eigen/Core>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/avatar_posing.hpp"
#include "geometry/body/body_model.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/deform/skin_export.hpp"
#include "geometry/io/gltf_writer.hpp"
#include "geometry/mesh/face_lattice.hpp"
#include "geometry/mesh/mesh_distance.hpp"

namespace ctrlavatar::geometry {

// What an avatar's atlas samples (ExportRequest::atlas_source).
enum class AtlasSource { kAuto, kCanonical, kField, kVertices };

struct ExportRequest {
  std::filesystem::path body =
      "builtin";                    // builtin or an SMPL-X .npz; an avatar folder for export_avatar_glb
  std::filesystem::path motion;     // empty: one frame in the rest pose
  std::optional<UpAxis> motion_up;  // the capture frame of a motion that does not say
  bool flat_hand_mean = true;       // as the MHR/AMASS poses expect
  size_t max_vertices = 0;          // 0: keep every vertex; else decimate to at most this many
  double fps = 30.0;                // when the motion does not say
  MorphCompressionOptions morph;    // K ≤ 8, the tolerances
  std::filesystem::path out;        // the .glb (empty: build only, write nothing)
  // An avatar's motion is its rig's own poses (AvatarMotionRequest::own_poses).
  bool own_poses = false;
  // Test hook standing in for the IDN: rest-frame offsets added to the runtime's frame before
  // skinning (frame index, rest vertices) → V × 3. Empty: none.
  std::function<Vertices(size_t, const Vertices&)> synthetic_offsets;
  // The baked texture atlas (add_texture_atlas): unset = on for an avatar with canonical_colors.ply,
  // off otherwise. atlas_size 0: face_atlas_auto_size.
  std::optional<bool> atlas;
  int atlas_size = 0;
  // What an avatar's atlas samples at a lattice of points of each face, placed on the canonical
  // mesh: kCanonical = the canonical mesh's colours there (canonical_colors.ply blended at the
  // point: what our renders show, and what the texture stage's metrics scored); kField = the
  // colour field evaluated there (between the canonical vertices, values no training image
  // constrained); kVertices = the export's own vertex colours. kAuto: kCanonical with
  // canonical_colors.ply, else kVertices. kField needs a texture run.
  AtlasSource atlas_source = AtlasSource::kAuto;
  // The atlas's lattice order per face (geometry/mesh/face_lattice.hpp); 0: auto_lattice_order.
  int atlas_lattice = 0;
};

struct ExportLevelReport {
  size_t targets = 0;                        // K
  double rest_mean = 0.0, rest_max = 0.0;    // compression error in the rest frame, metres
  double posed_mean = 0.0, posed_max = 0.0;  // played back vs the runtime, every frame and vertex, metres
};

struct ExportReport {
  size_t vertices = 0, triangles = 0, joints = 0, frames = 0;
  double fps = 0.0;
  bool decimated = false;
  double truncation_mean = 0.0, truncation_max = 0.0;  // top-4 vs all weights, no morphs, metres
  double offset_max = 0.0;                             // largest |d_fv|, metres
  std::vector<ExportLevelReport> levels;
  size_t chosen = 0;  // index into levels
  bool met_tolerance = false;
  std::string summary;  // a few lines for the command line
  // Avatars only:
  std::string colour_source;  // "canonical_colors.ply" or "neutral grey (no canonical_colors.ply)"
  size_t not_converged = 0;   // Σ over frames of the poser's non-converged vertices
  double posing_seconds = 0;  // the runtime's posing, all frames
  // The atlas (0: none): its size, cell, vertices after the corner split, bake seconds.
  int atlas_size = 0, atlas_cell = 0;
  size_t atlas_vertices = 0;
  double atlas_seconds = 0;
  // An avatar's: what its texels sample ("canonical colours", "colour field", "vertex colours"),
  // the lattice order, its points and the seconds spent placing and colouring them; and the check:
  // mean |Δ| over RGB (sRGB in [0, 1]) against the canonical mesh's colours at atlas_check_points
  // random points of the faces, of the atlas (bilinear at the point's UV) and of the export's
  // vertex colours blended at the point (what the file shows without the atlas).
  std::string atlas_source;
  int atlas_lattice = 0;
  size_t atlas_points = 0;
  double atlas_sample_seconds = 0;
  double atlas_error = 0, vertex_colour_error = 0;
  size_t atlas_check_points = 0;
};

struct BodyExport {
  SkinnedMeshExport glb;          // with the chosen level's morph targets
  std::vector<Vertices> runtime;  // per frame: our posing at the exported vertices (the reference)
  ExportReport report;
};

// Builds the export and measures it; writes nothing. Throws LoadError for unreadable inputs and
// std::invalid_argument for a body the export does not support yet (a glTF rig) or a motion
// whose frames have different betas.
BodyExport prepare_body_export(const ExportRequest& request);

// prepare_body_export, then write_glb to request.out (required).
ExportReport export_body_glb(const ExportRequest& request);

// The part both exports share: out.glb has the rest vertices, triangles, joints (names, parents,
// rest locals, inverse binds) and colours, out.runtime the runtime's posed vertices per frame;
// `full` are the rest vertices' weights (all influences), `worlds` the joint world matrices per
// frame. Fills the top-4 skin, the animation, the morph targets (the rest-frame offsets
// d_fv = A_fv⁻¹ (y_fv − t_fv) − x_v, compressed, K by the tolerance) and the report.
void finish_skinned_export(BodyExport& out, const SkinningWeights& full, const std::vector<Matrices4>& worlds,
                           const std::string& animation_name, double fps,
                           const MorphCompressionOptions& morph);

// The most frames × vertices an export holds (its offsets and runtime vertices are kept per frame).
size_t export_max_vertex_frames();

// The avatar's pose-free vertex colours at `x` (canonical space), sRGB in [0, 1], V × 3: from
// canonical_colors.ply in the folder (nearest vertex, brute force O(V·V')) when it exists, else a
// neutral grey; `source` says which. Throws LoadError for a colour file without vertex colours.
Eigen::MatrixXd avatar_vertex_colours(const LoadedAvatar& avatar, const Vertices& x, std::string& source);

// Whether `path` is an avatar folder (a directory with avatar.json).
bool is_avatar_folder(const std::filesystem::path& path);

// The avatar's export on `motion` (frames at motion.fps; request.body, .motion are not read).
// `runtime`: the poser's output per frame at the canonical mesh when the caller already has it
// (animate, moved in so the frames are held once; only without decimation), else empty: posed here
// with `posing`.
BodyExport prepare_avatar_export(ocl::Context& ctx, LoadedAvatar& avatar, const SmplxMotion& motion,
                                 const ExportRequest& request, const PosingOptions& posing = {},
                                 std::vector<Vertices> runtime = {});

// load_avatar(request.body) and load_avatar_motion(request.motion, request.fps as the file's
// fallback rate), prepare_avatar_export, write_glb to request.out (required).
ExportReport export_avatar_glb(ocl::Context& ctx, const ExportRequest& request);

// The baked base-colour atlas (geometry/mesh/texture_atlas.hpp, docs/formats.md "The exported
// glb's texture atlas"), applied to a finished export: glTF keeps one UV per vertex, so every face
// corner becomes its own vertex (vertex 3f + k is corner k of face f) carrying its original's
// position, normal, colour, skin weights and morph offsets, and out.runtime is split the same way
// (so playback vs runtime is unchanged, vertex for vertex). Each texel gets colour(f, b) (sRGB in
// [0, 1]) at its face's clamped barycentrics b; empty: the vertex colours (linear in the glb)
// blended at b and converted to sRGB. size 0: face_atlas_auto_size. Throws std::invalid_argument
// when the export has no colours and no colour function is given, or the faces do not fit `size`.
// The atlas is then the base colour alone: COLOR_0 is dropped, because glTF multiplies the base
// colour texture by COLOR_0 (a player honouring both would show the colours squared, darker).
void add_texture_atlas(BodyExport& out, int size,
                       const std::function<Eigen::Vector3d(size_t, const Eigen::Vector3d&)>& colour = {});

// Points placed on a mesh: each query's closest point on it (positions), the mesh's interpolated
// unit vertex normal there, the triangle and the barycentrics (points × 3 each, row-major).
struct SurfacePoints {
  std::vector<float> positions, normals;
  std::vector<int> faces;
  std::vector<double> barycentrics;
  size_t size() const { return faces.size(); }
};
// `normals`: the tree's mesh's unit vertex normals. Throws std::invalid_argument on a size mismatch.
SurfacePoints place_on_surface(const Vertices& points, const TriangleTree& tree, const Vertices& normals);
// The mesh's vertex colours (V × 3) blended at the points' barycentrics (points × 3).
std::vector<float> blend_vertex_colours(const SurfacePoints& points, const Triangles& triangles,
                                        const Eigen::MatrixXd& colours);

// Colours at points of a surface, points × 3 (sRGB in [0, 1]).
using SurfaceColourFunction = std::function<std::vector<float>(const SurfacePoints&)>;

// A surface colour function sampled on a per-face lattice of the export's mesh (x, t), for
// add_texture_atlas: every lattice point is placed on `source` (the mesh the colours belong to: the
// canonical mesh, of which (x, t) may be a decimation), so a decimated export still samples the
// colours where they were learned. colour(f, b) interpolates the lattice (FaceLattice::interpolate).
struct LatticeColours {
  FaceLattice lattice;
  std::vector<float> colours;  // lattice.points × 3
  double seconds = 0;          // placing the points and colouring them
  Eigen::Vector3d operator()(size_t face, const Eigen::Vector3d& b) const {
    return lattice.interpolate(colours, face, b);
  }
};
LatticeColours sample_lattice_colours(const Vertices& x, const Triangles& t, const TriangleTree& source,
                                      const Vertices& source_normals, int order,
                                      const SurfaceColourFunction& colours);

// The lattice order for an export mesh (x, t) sampling a source mesh: 1 when (x, t) is not coarser
// than the source (mean edge ratio ≤ 1.1: the vertices carry the colours), else ⌈2 × the ratio⌉ in
// [2, 8] — two lattice steps per source edge, since a piecewise-linear colour resampled on another
// lattice needs about twice its density (the demo avatar decimated 106k → 20k vertices: order 2
// leaves 0.011 mean |Δ|, 5 leaves 0.0037) — and at most one step per 4 texels of the atlas
// triangle's legs (`leg_texels`).
int auto_lattice_order(const Vertices& x, const Triangles& t, const Vertices& source_vertices,
                       const Triangles& source_triangles, int leg_texels);

}  // namespace ctrlavatar::geometry
