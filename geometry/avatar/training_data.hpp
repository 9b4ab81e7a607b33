#pragma once
// A subject made ready for the geometry stage: the body fit of every frame and the canonical
// ("Da") pose, and, per frame, the GeometryFrame the losses read (avatar_loss.hpp).
//
// Spaces. Canonical space is the shaped body (the subject's betas) in the method's canonical pose
// (hips ±30° about z, jaw 0.2 rad: canonical_pose.hpp), neutral expression. A frame's bones are
//   T_rel_j = T_j(frame) · T_j(canonical)⁻¹,   T_j = world_j · inverse_bind_j,
// with the frame's global orientation, translation and capture frame (up axis) in T_j(frame), so
// LBS of a canonical point with T_rel lands in the scan's space. Scans of a Z-up subject are
// turned into the body model's Y-up frame when they are read (the poses are turned by their frame).
//
// What each loss reads, per frame (REFERENCE.md "Geometry training"):
//   occupancy  the scan samples of geometry/dataset (body, face, hands against the fit, uniform),
//              initial bones by the part each point came from (uniform points: the body's)
//   normal     noise-free scan samples whose nearest fitted vertex is on the face, with their normals
//   bone       canonical points on each bone (parent joint → joint), at fixed fractions of its length
//   joint      the canonical joint positions, each with the one-hot of its own joint
//   surface    canonical body-model vertices of the face and hands with the body's weights (and,
//              when the preset asks, of the rest of the body: FrameSettings::body_surface_vertices)
//
// Bodies. An SMPL-X-layout body (the built-in body, SMPL-X .npz) is used as it is. A skinned glTF
// rig with its SMPL-X → rig joint map (REFERENCE.md "Rigs other than SMPL-X") is trained through an
// SMPL-X-layout proxy of itself: the 55 SMPL-X joints, each taking the skinning transform of the rig
// joint mapped to it (an unmapped one, such as the jaw of a rig without one, its nearest mapped
// ancestor's), the rig's own mesh, and the rig's weights moved onto those joints (a rig joint to the
// SMPL-X joint of its nearest mapped ancestor-or-self). The subject's poses are SMPL-X poses of the
// built-in skeleton; they pose the rig by the same retargeting `synth` and `view` use, so the proxy
// is exact: the retargeter leaves every unmapped rig joint at its rest local transform, whose
// skinning transform is then its parent's. Canonical pose, part-aware initial bones, the pose
// condition and the losses are then the SMPL-X ones.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "geometry/avatar/avatar_loss.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/dataset/point_sampling.hpp"
#include "geometry/dataset/subject.hpp"
#include "nn/hierarchical_softmax.hpp"

namespace ctrlavatar::geometry {

// How many of each loss's points a frame gets beside the occupancy samples (SamplingSettings).
struct FrameSettings {
  size_t normal_points = 1000;      // face scan samples for the normal loss (at most)
  size_t bone_points_per_bone = 3;  // at 1/4, 2/4, 3/4 of each bone
  size_t surface_vertices = 1000;   // face and hand body vertices for the surface weight loss (at most)
  // Vertices of the rest of the body for the same loss (our addition; 0, the reference's: none).
  // Without them the skinning field is free off the face and hands, and a deep bend (a squat) can
  // grow a second, valid root for the knee beside the other thigh: a phantom limb in the canonical
  // mesh (docs/geometry-stage.md, "glTF rigs").
  size_t body_surface_vertices = 0;
  // Broyden's initial bones per point: 0, the reference's part lists (body 9, face 3, each hand 16);
  // k > 0, the k joints with the largest weights at the point's nearest fitted vertex (REFERENCE.md
  // "Rigs other than SMPL-X"; our option). The part lists start every body point from both hips and
  // both elbows, so a point of one bent knee also finds a valid root beside the other thigh.
  size_t nearest_initial_bones = 0;
  nlohmann::json to_json() const;
  static FrameSettings from_json(const nlohmann::json& j, const std::string& file);
};

struct TrainingFrame {
  std::string name;
  std::filesystem::path scan;
  SmplxPose pose;
};

// The body an avatar is built on, in its canonical pose: what training and every later stage
// (posing, animation, export) need to turn a pose into bones relative to the canonical pose.
struct CanonicalBody {
  LoadedBody body;
  BodyModel shaped;  // the body with the subject's betas (a rig: its SMPL-X proxy)
  // The SMPL-X model the subject's poses are in: the body's own, or a rig's built-in skeleton.
  std::shared_ptr<const SmplxModel> pose_skeleton;
  // A rig only: per SMPL-X joint, the rig joint whose skinning transform it takes.
  std::vector<int> rig_joint;
  // A rig only: its bone length over the skeleton's (a motion's travel is scaled by it).
  double rig_translation_scale = 1.0;
  std::vector<double> betas;                // the coefficients baked into `shaped`
  SmplxPoseOptions pose_options;            // the subject's hand convention
  SmplxPose canonical_pose;                 // the Da pose with the subject's betas
  std::vector<float> canonical_vertices;    // V x 3, the shaped body in the canonical pose
  std::vector<float> canonical_transforms;  // J x 12, T_j of the canonical pose
  std::vector<float> canonical_joints;      // J x 3, joint positions in the canonical pose
  nn::KinematicTree tree() const;
  size_t joint_count() const { return shaped.joint_count(); }
  bool rig_driven() const { return !rig_joint.empty(); }
  // The body fit of a pose: `shaped`'s vertices and the joint worlds (with the pose's frame change).
  PosedBody pose(const SmplxPose& pose) const;
  // pose(pose).joint_world without the mesh.
  Matrices4 joint_worlds(const SmplxPose& pose) const;
  // The skinning transforms T_j (J x 12, with the pose's frame change) of a pose of this body.
  std::vector<float> pose_transforms(const SmplxPose& pose) const;
  // T_rel = T(pose) · T(canonical)⁻¹ (J x 12): what LBS of canonical points takes.
  std::vector<float> relative_bones(const SmplxPose& pose) const;
  // The canonical body's box, padded by `padding` metres on each side.
  void canonical_box(float padding, float lower[3], float upper[3]) const;
  // The shaped body's surface in the canonical pose.
  TriangleMesh canonical_mesh() const;
  // A joint's canonical position by its SMPL-X name; throws std::invalid_argument naming it when
  // the body has no such joint.
  Eigen::Vector3d canonical_joint(const std::string& smplx_name) const;
};

// An SMPL-X-layout body (LoadedBody::smplx_layout) with these betas and hand convention, or a glTF
// rig loaded with its joint map (betas and hand convention do not apply: it has no SMPL-X shape
// space, and its poses are full axis-angle hands from a flat hand). Throws std::invalid_argument,
// prefixed by `where`, for a rig without a joint map, a map without the pelvis or the wrists, or a
// rig not in metres.
CanonicalBody make_canonical_body(LoadedBody body, const std::vector<double>& betas, bool flat_hand_mean,
                                  const std::string& where);

struct TrainingSubject {
  std::filesystem::path folder;
  Subject subject;
  CanonicalBody body;
  std::vector<TrainingFrame> train, test;
};

// Reads the manifest, the body and every frame's pose (not the scans). Throws LoadError naming the
// file for a bad subject, std::invalid_argument for a body this stage cannot train (a glTF rig
// without a joint map).
TrainingSubject prepare_training_subject(const std::filesystem::path& folder);

// Any scan file (.ply, .obj, .glb/.gltf), turned into the body model's frame.
TriangleMesh read_training_scan(const TrainingSubject& s, const std::filesystem::path& scan);

// Counts of what went into one frame, for the progress log.
struct FrameBuildReport {
  bool sample_cache_hit = false;
  size_t occupancy = 0, normal = 0, bone = 0, joint = 0, surface = 0;
};

// The occupancy points of training step `step`: all of them, or `count` drawn without replacement
// from the seed and the step alone (so a resumed run draws the same), kept in their original order.
GeometryFrame occupancy_subset(const GeometryFrame& full, size_t count, std::uint64_t seed, size_t step);

// Per point, the k joints with the largest weights at its nearest fitted vertex, largest first
// (ties by joint index), padded with −1 (P x k).
std::vector<int> nearest_initial_bones(ocl::Context& ctx, const std::vector<float>& points,
                                       const std::vector<float>& fit_vertices, const SkinningWeights& weights,
                                       size_t k);

// One training frame's samples: the scan is read, sampled (through the cache) and labelled.
GeometryFrame make_geometry_frame(ocl::Context& ctx, const TrainingSubject& s, const TrainingFrame& frame,
                                  std::uint64_t frame_index, const SamplingSettings& sampling,
                                  const FrameSettings& settings, SampleCache& cache,
                                  FrameBuildReport* report = nullptr);

}  // namespace ctrlavatar::geometry
