#include "geometry/synth/subject_synthesizer.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "geometry/body/body_loader.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "geometry/synth/synth_motion.hpp"

namespace ctrlavatar {

namespace fs = std::filesystem;
using geometry::distance_to_mesh;
using geometry::Matrices4;
using geometry::Triangles;
using geometry::Vertices;

SynthPreset synth_preset(const std::string& name) {
  SynthPreset p;
  p.name = name;
  if (name == "tiny") {
    p.frames = 4;
    p.garment_edge = 0.015;
    p.skin_edge = 0.03;
    p.atlas_cell = 6;
    p.tile_width = 200;
    p.tile_height = 220;
  } else if (name == "demo") {
    p.frames = 16;
    p.garment_edge = 0.012;
    p.skin_edge = 0.015;
    p.atlas_cell = 10;
    p.tile_width = 240;
    p.tile_height = 260;
  } else {
    throw std::invalid_argument("unknown preset '" + name + "' (tiny or demo)");
  }
  return p;
}

// ---- bodies ----

geometry::RigBones SynthBody::bones(const geometry::SmplxPose& pose) const {
  if (smplx) {
    geometry::SmplxPoseOptions o;
    o.flat_hand_mean = true;  // hands are written as full axis-angle from a flat hand
    return geometry::rig_bones(body, geometry::smplx_skeleton_pose(*smplx, body, pose, o));
  }
  // A subject's own pose: transl is metres of the rig, not scaled again.
  geometry::RigRetargetOptions retarget;
  retarget.scale_translation = false;
  return geometry::rig_bones(body, geometry::rig_pose_from_smplx(skeleton, pose, body, joint_map, retarget));
}

geometry::SmplxPose SynthBody::subject_pose(const geometry::SmplxPose& motion_frame) const {
  geometry::SmplxPose p = motion_frame;
  if (smplx) return p;
  if (p.frame.up != skeleton.body.up || p.frame.metres_per_unit != 1.0)
    throw std::invalid_argument(
        "subject_pose: the motion frame must be the skeleton's (Y-up metres, as load_motion gives it)");
  // In the skeleton's own frame the pelvis moves by transl exactly, so scaling transl is scaling the
  // travel that smplx_pose_to_rig would scale.
  p.transl *= translation_scale;
  return p;
}

SynthBody load_synth_body(const fs::path& path, const fs::path& joint_map) {
  geometry::BodyLoadOptions options;
  options.joint_map = joint_map;
  options.joint_map_beside = true;  // a glTF body's SMPL-X map defaults to BODY.joints.json beside it
  const std::string ext = path.extension().string();
  if (!joint_map.empty() && ext != ".glb" && ext != ".gltf")
    options.joint_map.clear();  // only a rig takes one
  geometry::LoadedBody loaded = geometry::load_body(path, options);
  SynthBody b;
  b.file = loaded.file;
  b.ref.type = geometry::body_kind_name(loaded.kind);
  if (loaded.smplx_layout()) {
    b.body = loaded.body;
    b.skeleton = *loaded.smplx;
    b.smplx = loaded.smplx;
    if (loaded.kind == geometry::BodyKind::Builtin) return b;
    const std::string stem = path.stem().string();
    std::string lower;
    for (char c : stem) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    b.ref.gender = lower.find("female") != std::string::npos ? "female"
                   : lower.find("male") != std::string::npos ? "male"
                                                             : "neutral";
  } else {
    b.body = std::move(loaded.body);
    b.joint_map_file = loaded.joint_map_file;
    b.joint_map = std::move(loaded.joint_map);
    b.ref.joint_map = "models/" + b.joint_map_file.filename().string();
    b.skeleton = geometry::builtin_smplx_skeleton();
    b.translation_scale = geometry::smplx_rig_translation_scale(b.skeleton, b.body, b.joint_map);
  }
  b.ref.path = "models/" + path.filename().string();
  return b;
}

// ---- the synthesizer ----

double mean_edge(const geometry::ClothedSurface& s, bool garments) {
  double sum = 0;
  size_t n = 0;
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f) {
    if ((s.layer[static_cast<size_t>(s.triangles(f, 0))] != 0) != garments) continue;
    for (int k = 0; k < 3; ++k)
      sum += (s.canonical.row(s.triangles(f, k)) - s.canonical.row(s.triangles(f, (k + 1) % 3))).norm();
    n += 3;
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

SubjectSynthesizer::SubjectSynthesizer(const SynthBody& body, std::vector<geometry::GarmentLayer> garments,
                                       const SynthPreset& density, uint64_t seed)
    : body_(body),
      regions_(geometry::body_regions(body.body, body.joint_map)),
      garments_(std::move(garments)) {
  const auto& model = body.body;
  if (garments_.empty()) {
    garments_.push_back(geometry::make_procedural_garment(model, regions_, geometry::GarmentKind::Trousers));
    garments_.push_back(
        geometry::make_procedural_garment(model, regions_, geometry::GarmentKind::LongSleeveTop));
  }
  surface_ = geometry::assemble_clothed_surface(model, garments_);
  const double unit = 1.0 / model.metres_per_unit;
  for (int i = 0; i < 2 && mean_edge(surface_, true) > density.garment_edge * unit; ++i)
    surface_ = geometry::subdivide(surface_, true);
  for (int i = 0; i < 2 && mean_edge(surface_, false) > density.skin_edge * unit; ++i)
    surface_ = geometry::subdivide(surface_);
  weights_ = geometry::anchored_weights(surface_, model.weights);
  geometry::FoldSettings fs;
  uint64_t st = seed * 0x9E3779B97F4A7C15ull + 7;
  fs.phase = static_cast<double>((st ^ (st >> 29)) % 6283) / 1000.0;
  rig_rest_ = !body.rest_is_zero_pose();
  const geometry::RigBones zero = body.bones(geometry::SmplxPose{});
  // A rig's rest may bend (MakeHuman's elbows): bends count from the zero pose on every body.
  folds_ = std::make_unique<geometry::PoseDependentFolds>(regions_, surface_.canonical, surface_.triangles,
                                                          weights_, surface_.layer, fs,
                                                          rig_rest_ ? &zero.joint_world : nullptr);
  if (rig_rest_) zero_pose_surface_ = geometry::skin_with(surface_.canonical, weights_, zero.transforms);
  texture_ =
      std::make_unique<geometry::SyntheticTexture>(model, regions_, geometry::TextureStyle::from_seed(seed));
  surface_regions_ = geometry::surface_regions(surface_, regions_, weights_);
  colours_ = geometry::vertex_colours(*texture_, surface_.canonical,
                                      geometry::vertex_normals(surface_.canonical, surface_.triangles),
                                      surface_regions_);
  if (model.expression.count() > 0) {
    expression_source_ = "expression blend shapes";
  } else {
    for (size_t k = 0; k < model.shape.names.size(); ++k)
      if (model.shape.names[k] == "mouth_open") mouth_open_shape_ = static_cast<int>(k);
    if (mouth_open_shape_ >= 0) expression_source_ = "jaw angle drives the mouth_open shape";
  }
}

std::vector<char> SubjectSynthesizer::garment_mask() const {
  std::vector<char> m(surface_.vertex_count());
  for (size_t v = 0; v < m.size(); ++v) m[v] = surface_.layer[v] != 0;
  return m;
}

Vertices SubjectSynthesizer::expression_offsets(const geometry::SmplxPose& pose) const {
  const auto& model = body_.body;
  const Vertices zero = Vertices::Zero(static_cast<Eigen::Index>(model.vertex_count()), 3);
  if (model.expression.count() > 0 && pose.expression.size() > 0) {
    const Eigen::VectorXd c = pose.expression.head(
        std::min<Eigen::Index>(pose.expression.size(), static_cast<Eigen::Index>(model.expression.count())));
    return geometry::apply_blend_shapes(zero, model.expression, c);
  }
  if (mouth_open_shape_ >= 0) {
    Eigen::VectorXd c = Eigen::VectorXd::Zero(mouth_open_shape_ + 1);
    c[mouth_open_shape_] = std::clamp(pose.jaw.norm() / 0.3, 0.0, 1.0);
    return geometry::apply_blend_shapes(zero, model.shape, c);
  }
  return zero;
}

SynthFrame SubjectSynthesizer::pose(const geometry::SmplxPose& pose) const {
  const auto& model = body_.body;
  SynthFrame f;
  geometry::RigBones bones = body_.bones(pose);
  f.joint_world = std::move(bones.joint_world);
  const Matrices4& t = bones.transforms;
  const Vertices expr = expression_offsets(pose);
  f.posed_body = geometry::skin_with(model.template_vertices + expr, model.weights, t);
  f.lbs = geometry::skin_with(surface_.canonical, weights_, t);
  const Vertices with_face =
      geometry::skin_with(surface_.canonical + geometry::anchored_values(surface_, expr), weights_, t);
  const Vertices normals = geometry::vertex_normals(with_face, surface_.triangles);
  const std::vector<double> m = folds_->displacement(f.joint_world, with_face, normals);
  f.scan = with_face;
  for (Eigen::Index v = 0; v < f.scan.rows(); ++v)
    f.scan.row(v) += m[static_cast<size_t>(v)] * normals.row(v);
  f.bends = folds_->bends(f.joint_world);
  return f;
}

// ---- measurements ----

std::vector<double> lbs_unexplained_near_hinges(const SubjectSynthesizer& synth, const SynthFrame& frame) {
  const auto centres = synth.folds().hinge_centres();
  const double radius = 1.5 * synth.folds().envelope(), cap = 0.1 * synth.regions().scale;
  const auto& s = synth.surface();
  std::vector<double> out;
  for (int j : centres) {
    const Eigen::Vector3d c = synth.regions().posed_position(j, frame.joint_world);
    std::vector<Eigen::Index> pick;
    for (Eigen::Index v = 0; v < frame.lbs.rows(); ++v)
      if (s.layer[static_cast<size_t>(v)] != 0 && (frame.lbs.row(v).transpose() - c).norm() < radius)
        pick.push_back(v);
    Vertices pts(static_cast<Eigen::Index>(pick.size()), 3);
    for (size_t i = 0; i < pick.size(); ++i) pts.row(static_cast<Eigen::Index>(i)) = frame.scan.row(pick[i]);
    std::vector<int> near;
    for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
      if ((frame.lbs.row(s.triangles(f, 0)).transpose() - c).norm() < radius + cap)
        near.push_back(static_cast<int>(f));
    Triangles tris(static_cast<Eigen::Index>(near.size()), 3);
    for (size_t i = 0; i < near.size(); ++i)
      tris.row(static_cast<Eigen::Index>(i)) = s.triangles.row(near[i]);
    const auto d = distance_to_mesh(pts, frame.lbs, tris, cap);
    out.push_back(d.empty() ? 0.0 : *std::max_element(d.begin(), d.end()));
  }
  return out;
}

InsideMeasure garment_inside_fraction(ocl::Context& ctx, const SubjectSynthesizer& synth,
                                      const SynthFrame& frame) {
  const auto& body = synth.body().body;
  geometry::TriangleMesh mesh;
  for (Eigen::Index v = 0; v < frame.posed_body.rows(); ++v)
    for (int k = 0; k < 3; ++k) mesh.positions.push_back(static_cast<float>(frame.posed_body(v, k)));
  for (Eigen::Index f = 0; f < body.triangles.rows(); ++f)
    for (int k = 0; k < 3; ++k) mesh.triangles.push_back(static_cast<uint32_t>(body.triangles(f, k)));
  std::vector<float> q;
  const auto& layer = synth.surface().layer;
  for (Eigen::Index v = 0; v < frame.scan.rows(); ++v)
    if (layer[static_cast<size_t>(v)] != 0)
      for (int k = 0; k < 3; ++k) q.push_back(static_cast<float>(frame.scan(v, k)));
  geometry::WindingNumbers wn(ctx, mesh);
  InsideMeasure m;
  auto fraction_inside = [&](const std::vector<float>& points) {
    if (points.empty()) return 0.0;
    const auto w = wn.evaluate(points);
    size_t inside = 0;
    for (float x : w) inside += x > 0.5f;
    return static_cast<double>(inside) / static_cast<double>(w.size());
  };
  m.garment = fraction_inside(q);
  const Vertices n = geometry::vertex_normals(frame.posed_body, body.triangles);
  const double out = 0.005 / body.metres_per_unit;
  q.clear();
  for (Eigen::Index v = 0; v < frame.posed_body.rows(); ++v)
    for (int k = 0; k < 3; ++k) q.push_back(static_cast<float>(frame.posed_body(v, k) + out * n(v, k)));
  m.body_overlap = fraction_inside(q);
  return m;
}

}  // namespace ctrlavatar
