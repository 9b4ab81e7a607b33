#include "geometry/avatar/training_data.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/part_labels.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/body/rig_posing.hpp"
#include "geometry/body/rotation.hpp"
#include "geometry/body/smplx_model.hpp"
#include "geometry/deform/canonical_pose.hpp"
#include "geometry/deform/lbs.hpp"
#include "geometry/io/gltf_scan_io.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/nearest_point.hpp"

namespace ctrlavatar::geometry {
namespace fs = std::filesystem;

nlohmann::json FrameSettings::to_json() const {
  nlohmann::json j = {{"normal_points", normal_points},
                      {"bone_points_per_bone", bone_points_per_bone},
                      {"surface_vertices", surface_vertices}};
  // Written only when set, so presets without it keep their hashes.
  if (body_surface_vertices > 0) j["body_surface_vertices"] = body_surface_vertices;
  if (nearest_initial_bones > 0) j["nearest_initial_bones"] = nearest_initial_bones;
  return j;
}

FrameSettings FrameSettings::from_json(const nlohmann::json& j, const std::string& file) {
  FrameSettings s;
  if (!j.is_object()) throw LoadError(file, "frame", "must be an object");
  for (const auto& item : j.items()) {
    if (!item.value().is_number_unsigned())
      throw LoadError(file, "frame." + item.key(), "must be a non-negative integer");
    const size_t v = item.value().get<size_t>();
    if (item.key() == "normal_points")
      s.normal_points = v;
    else if (item.key() == "bone_points_per_bone")
      s.bone_points_per_bone = v;
    else if (item.key() == "surface_vertices")
      s.surface_vertices = v;
    else if (item.key() == "body_surface_vertices")
      s.body_surface_vertices = v;
    else if (item.key() == "nearest_initial_bones")
      s.nearest_initial_bones = v;
    else
      throw LoadError(file, "frame." + item.key(),
                      "unknown key (expected normal_points, bone_points_per_bone, surface_vertices, "
                      "body_surface_vertices, nearest_initial_bones)");
  }
  if (s.nearest_initial_bones > size_t(kSmplxJointCount))
    throw LoadError(file, "frame.nearest_initial_bones",
                    std::to_string(s.nearest_initial_bones) + " is more than the skeleton's joints");
  return s;
}

nn::KinematicTree CanonicalBody::tree() const {
  std::vector<int> parents;
  for (const auto& j : shaped.joints) parents.push_back(j.parent);
  return nn::KinematicTree(parents);
}

void CanonicalBody::canonical_box(float padding, float lower[3], float upper[3]) const {
  for (int a = 0; a < 3; ++a) {
    lower[a] = 1e30f;
    upper[a] = -1e30f;
  }
  for (size_t v = 0; v < canonical_vertices.size() / 3; ++v)
    for (int a = 0; a < 3; ++a) {
      lower[a] = std::min(lower[a], canonical_vertices[3 * v + size_t(a)]);
      upper[a] = std::max(upper[a], canonical_vertices[3 * v + size_t(a)]);
    }
  for (int a = 0; a < 3; ++a) {
    lower[a] -= padding;
    upper[a] += padding;
  }
}

TriangleMesh CanonicalBody::canonical_mesh() const {
  TriangleMesh mesh;
  mesh.positions = canonical_vertices;
  for (Eigen::Index t = 0; t < shaped.triangles.rows(); ++t)
    for (int a = 0; a < 3; ++a) mesh.triangles.push_back(std::uint32_t(shaped.triangles(t, a)));
  return mesh;
}

Eigen::Vector3d CanonicalBody::canonical_joint(const std::string& smplx_name) const {
  const auto& names = smplx_joint_names();
  const auto it = std::find(names.begin(), names.end(), smplx_name);
  const size_t j = static_cast<size_t>(it - names.begin());
  if (it == names.end() || 3 * j + 2 >= canonical_joints.size())
    throw std::invalid_argument("the body has no joint " + smplx_name);
  return {canonical_joints[3 * j], canonical_joints[3 * j + 1], canonical_joints[3 * j + 2]};
}

namespace {

std::vector<float> to_floats(const Vertices& v) {
  std::vector<float> out(size_t(v.rows()) * 3);
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int a = 0; a < 3; ++a) out[3 * size_t(i) + size_t(a)] = float(v(i, a));
  return out;
}

Eigen::VectorXd to_eigen(const std::vector<double>& v) {
  Eigen::VectorXd out(Eigen::Index(v.size()));
  for (size_t i = 0; i < v.size(); ++i) out(Eigen::Index(i)) = v[i];
  return out;
}

// The method's canonical pose as SMPL-X parameters (smplx_canonical_axis_angles: joints 1–21 in
// body, 22 the jaw), with the subject's shape.
SmplxPose canonical_smplx_pose(const std::vector<double>& betas) {
  const auto aa = smplx_canonical_axis_angles();
  SmplxPose p;
  for (int j = 1; j <= 21; ++j)
    for (int a = 0; a < 3; ++a) p.body(j - 1, a) = aa[size_t(3 * j + a)];
  for (int a = 0; a < 3; ++a) p.jaw(a) = aa[size_t(3 * 22 + a)];
  p.betas = to_eigen(betas);
  return p;
}

}  // namespace

namespace {

// A subject's own poses drive its rig: `transl` is metres of the rig already (synth scales it).
SkeletonPose rig_pose_of(const CanonicalBody& b, const SmplxPose& pose) {
  RigRetargetOptions retarget;
  retarget.scale_translation = false;
  return rig_pose_from_smplx(*b.pose_skeleton, pose, b.body.body, b.body.joint_map, retarget);
}

// The proxy's skinning transforms: each SMPL-X joint takes its rig joint's.
Matrices4 proxy_transforms(const CanonicalBody& b, const SmplxPose& pose) {
  const RigBones rb = rig_bones(b.body.body, rig_pose_of(b, pose));
  Matrices4 t(b.rig_joint.size());
  for (size_t j = 0; j < t.size(); ++j) t[j] = rb.transforms[size_t(b.rig_joint[j])];
  return t;
}

}  // namespace

std::vector<float> CanonicalBody::pose_transforms(const SmplxPose& pose) const {
  Matrices4 t;
  if (rig_driven()) {
    t = proxy_transforms(*this, pose);
  } else {
    const SkeletonPose sp = smplx_skeleton_pose(*body.smplx, shaped, pose, pose_options);
    t = skinning_transforms(shaped, forward_kinematics(shaped, local_matrices(shaped, sp)));
    for (auto& m : t) m = sp.world * m;
  }
  std::vector<float> out(12 * t.size());
  for (size_t j = 0; j < t.size(); ++j) to_affine12(t[j], &out[12 * j]);
  return out;
}

namespace {
// The proxy's rest joint frames are translations (inverse_bind = rest world⁻¹): world = T · rest.
Matrices4 proxy_joint_worlds(const CanonicalBody& b, const Matrices4& transforms) {
  Matrices4 w(transforms.size());
  for (size_t j = 0; j < w.size(); ++j) w[j] = transforms[j] * b.shaped.joints[j].inverse_bind.inverse();
  return w;
}
}  // namespace

PosedBody CanonicalBody::pose(const SmplxPose& p) const {
  if (!rig_driven()) return pose_smplx(*body.smplx, p, pose_options);
  const Matrices4 t = proxy_transforms(*this, p);
  PosedBody out;
  out.vertices = skin_from_rest(shaped.template_vertices, shaped.weights, t);
  out.joint_world = proxy_joint_worlds(*this, t);
  return out;
}

Matrices4 CanonicalBody::joint_worlds(const SmplxPose& p) const {
  if (rig_driven()) return proxy_joint_worlds(*this, proxy_transforms(*this, p));
  const SkeletonPose sp = smplx_skeleton_pose(*body.smplx, shaped, p, pose_options);
  Matrices4 w = forward_kinematics(shaped, local_matrices(shaped, sp));
  for (auto& m : w) m = sp.world * m;
  return w;
}

std::vector<float> CanonicalBody::relative_bones(const SmplxPose& pose) const {
  return relative_transforms(pose_transforms(pose), canonical_transforms);
}

namespace {

// The SMPL-X-layout proxy of a rig (training_data.hpp, "Bodies"): fills shaped, rig_joint,
// pose_skeleton and rig_translation_scale.
void make_rig_proxy(CanonicalBody& c, const std::string& where) {
  const BodyModel& rig = c.body.body;
  if (c.body.joint_map.empty())
    throw std::invalid_argument(where +
                                ": a glTF rig needs its SMPL-X joint map to be trained (BODY.joints.json "
                                "beside it, or the subject's body_model.joint_map)");
  if (std::abs(rig.metres_per_unit - 1.0) > 1e-9)
    throw std::invalid_argument(where + ": the rig is in units of " + std::to_string(rig.metres_per_unit) +
                                " m; the geometry stage trains rigs in metres");
  auto skeleton = std::make_shared<SmplxModel>(builtin_smplx_skeleton());
  const BodyModel& skel = skeleton->body;
  const size_t J = skel.joint_count(), R = rig.joint_count();
  std::vector<int> mapped(J, -1);
  for (const auto& [smplx_name, rig_name] : c.body.joint_map) {
    const int s = skel.find_joint(smplx_name), r = rig.find_joint(rig_name);
    if (s < 0 || r < 0)
      throw std::invalid_argument(where + ": the joint map pairs '" + smplx_name + "' with '" + rig_name +
                                  "', and " + (s < 0 ? "SMPL-X" : "the rig") + " has no such joint");
    mapped[size_t(s)] = r;
  }
  for (const char* needed : {"pelvis", "left_wrist", "right_wrist"})
    if (mapped[size_t(skel.find_joint(needed))] < 0)
      throw std::invalid_argument(where + ": the joint map leaves SMPL-X's " + needed +
                                  " unmapped (the canonical pose and the hands need it)");

  // Rest positions: a mapped joint at its rig joint; an unmapped one at its nearest mapped
  // ancestor's plus the skeleton's offset, scaled to the rig's bone lengths.
  const Matrices4 rig_rest = forward_kinematics(rig, local_matrices(rig, SkeletonPose::rest(R)));
  const Matrices4 skel_rest = forward_kinematics(skel, local_matrices(skel, SkeletonPose::rest(J)));
  c.rig_translation_scale = smplx_rig_translation_scale(*skeleton, rig, c.body.joint_map);
  const Eigen::Matrix3d to_rig = up_axis_change(skel.up, rig.up);
  c.rig_joint.assign(J, -1);
  std::vector<Eigen::Vector3d> position(J);
  for (size_t j = 0; j < J; ++j) {  // SMPL-X parents come first
    const int p = skel.joints[j].parent;
    if (mapped[j] >= 0) {
      c.rig_joint[j] = mapped[j];
      position[j] = rig_rest[size_t(mapped[j])].topRightCorner<3, 1>();
    } else if (p >= 0) {
      c.rig_joint[j] = c.rig_joint[size_t(p)];
      const Eigen::Vector3d offset =
          skel_rest[j].topRightCorner<3, 1>() - skel_rest[size_t(p)].topRightCorner<3, 1>();
      position[j] = position[size_t(p)] + c.rig_translation_scale * (to_rig * offset);
    }
  }

  // Each rig joint's weight goes to the SMPL-X joint of its nearest mapped ancestor-or-self; a rig
  // joint above every mapped one (a root on the floor) to the pelvis.
  std::vector<int> owner(R, 0);
  {
    std::vector<int> smplx_of(R, -1);
    for (size_t j = 0; j < J; ++j)
      if (mapped[j] >= 0) smplx_of[size_t(mapped[j])] = int(j);
    for (int r : parents_first_order(rig)) {
      const int p = rig.joints[size_t(r)].parent;
      owner[size_t(r)] = smplx_of[size_t(r)] >= 0 ? smplx_of[size_t(r)] : p >= 0 ? owner[size_t(p)] : 0;
    }
  }
  BodyModel proxy;
  proxy.name = rig.name;
  proxy.source = rig.source;
  proxy.up = rig.up;
  proxy.template_vertices = rig.template_vertices;
  proxy.triangles = rig.triangles;
  for (size_t j = 0; j < J; ++j) {
    Joint joint;
    joint.name = skel.joints[j].name;
    joint.parent = skel.joints[j].parent;
    joint.rest.translation =
        joint.parent < 0 ? position[j] : Eigen::Vector3d(position[j] - position[size_t(joint.parent)]);
    joint.inverse_bind.topRightCorner<3, 1>() = -position[j];
    proxy.joints.push_back(joint);
  }
  Eigen::MatrixXd moved = Eigen::MatrixXd::Zero(Eigen::Index(rig.vertex_count()), Eigen::Index(J));
  for (size_t v = 0; v < rig.weights.vertex_count(); ++v)
    for (uint32_t k = rig.weights.offsets[v]; k < rig.weights.offsets[v + 1]; ++k)
      moved(Eigen::Index(v), owner[size_t(rig.weights.joints[k])]) += rig.weights.weights[k];
  proxy.weights = SkinningWeights::from_dense(moved);
  proxy.part_labels =
      rig.part_labels.size() == rig.vertex_count() ? rig.part_labels : part_labels_from_weights(proxy);
  proxy.validate();
  c.shaped = std::move(proxy);
  c.pose_skeleton = std::move(skeleton);
}

}  // namespace

CanonicalBody make_canonical_body(LoadedBody loaded, const std::vector<double>& betas_in, bool flat_hand_mean,
                                  const std::string& where) {
  CanonicalBody c;
  c.body = std::move(loaded);
  if (c.body.smplx_layout()) {
    c.pose_options.flat_hand_mean = flat_hand_mean;
    // Coefficients beyond the model's shapes have nothing to move: they are dropped.
    const size_t shapes = c.body.smplx->body.shape.count();
    c.betas.assign(betas_in.begin(), betas_in.begin() + long(std::min(shapes, betas_in.size())));
    c.shaped = shaped_model(c.body.smplx->body, to_eigen(c.betas));
    if (c.shaped.part_labels.empty()) c.shaped.part_labels = part_labels_from_weights(c.shaped);
    c.pose_skeleton = c.body.smplx;
  } else {
    c.pose_options.flat_hand_mean = true;  // the skeleton has no hand PCA
    make_rig_proxy(c, where);
  }
  c.canonical_pose = canonical_smplx_pose(c.betas);
  const PosedBody canon = c.pose(c.canonical_pose);
  c.canonical_vertices = to_floats(canon.vertices);
  c.canonical_transforms = c.pose_transforms(c.canonical_pose);
  c.canonical_joints.resize(3 * canon.joint_world.size());
  for (size_t j = 0; j < canon.joint_world.size(); ++j)
    for (int a = 0; a < 3; ++a) c.canonical_joints[3 * j + size_t(a)] = float(canon.joint_world[j](a, 3));
  return c;
}

TrainingSubject prepare_training_subject(const fs::path& folder) {
  TrainingSubject s;
  s.folder = folder;
  s.subject = read_subject(folder);
  const std::string manifest = (folder / kSubjectManifest).string();
  BodyLoadOptions load;
  if (s.subject.body.type == "gltf") {
    load.skin = s.subject.body.skin;
    if (!s.subject.body.joint_map.empty()) load.joint_map = folder / s.subject.body.joint_map;
    load.joint_map_beside = true;
  }
  LoadedBody loaded =
      load_body(s.subject.body.type == "builtin" ? fs::path("builtin") : folder / s.subject.body.path, load);
  s.body = make_canonical_body(std::move(loaded), s.subject.betas,
                               s.subject.body.hands ? s.subject.body.hands->flat_hand_mean : true,
                               manifest + ": body_model");
  const Eigen::VectorXd betas = to_eigen(s.body.betas);
  MotionLoadOptions motion;
  motion.up = s.subject.up_axis == "z" ? UpAxis::Z : UpAxis::Y;
  auto frames_of = [&](const std::vector<std::string>& names) {
    std::vector<TrainingFrame> out;
    for (const auto& name : names) {
      const auto it = std::find_if(s.subject.frames.begin(), s.subject.frames.end(),
                                   [&](const SubjectFrame& f) { return f.name == name; });
      if (it == s.subject.frames.end())
        throw LoadError(manifest, "split", "names frame '" + name + "', which is not in frames");
      const fs::path pose_file = folder / it->pose;
      const SmplxMotion m = load_smplx_motion(pose_file, *s.body.pose_skeleton, motion);
      if (m.frames.size() != 1)
        throw LoadError(pose_file.string(), "frames",
                        "holds " + std::to_string(m.frames.size()) + " poses; a subject frame has one");
      TrainingFrame f{name, folder / it->scan, m.frames[0]};
      f.pose.betas = betas;  // one person: the subject's shape in every frame
      out.push_back(std::move(f));
    }
    return out;
  };
  s.train = frames_of(s.subject.train);
  s.test = frames_of(s.subject.test);
  if (s.train.empty()) throw LoadError(manifest, "train", "no training frames");
  return s;
}

TriangleMesh read_training_scan(const TrainingSubject& s, const fs::path& scan) {
  const std::string ext = scan.extension().string();
  TriangleMesh mesh;
  if (ext == ".ply")
    mesh = read_ply(scan);
  else if (ext == ".obj")
    mesh = read_obj(scan);
  else if (ext == ".glb" || ext == ".gltf")
    mesh = read_gltf_scan(scan);
  else
    throw LoadError(scan.string(), "file", "scans must be .ply, .obj, .glb or .gltf");
  if (mesh.vertex_count() == 0 || mesh.triangles.empty())
    throw LoadError(scan.string(), "faces", "the scan has no triangles");
  if (s.subject.up_axis == "z") {
    const Eigen::Matrix3f r = up_axis_change(UpAxis::Z, s.body.shaped.up).cast<float>();
    auto turn = [&](std::vector<float>& xyz) {
      for (size_t v = 0; v + 2 < xyz.size(); v += 3) {
        const Eigen::Vector3f p = r * Eigen::Vector3f(xyz[v], xyz[v + 1], xyz[v + 2]);
        for (int a = 0; a < 3; ++a) xyz[v + size_t(a)] = p[a];
      }
    };
    turn(mesh.positions);
    turn(mesh.normals);
  }
  return mesh;
}

std::vector<int> nearest_initial_bones(ocl::Context& ctx, const std::vector<float>& points,
                                       const std::vector<float>& fit_vertices, const SkinningWeights& weights,
                                       size_t k) {
  const NearestResult nearest = nearest_points(ctx, points, fit_vertices);
  const size_t P = points.size() / 3;
  std::vector<int> out(P * k, -1);
  std::vector<std::pair<double, int>> influences;
  for (size_t p = 0; p < P; ++p) {
    const size_t v = size_t(nearest.index[p]);
    influences.clear();
    for (uint32_t e = weights.offsets[v]; e < weights.offsets[v + 1]; ++e)
      if (weights.weights[e] > 0) influences.emplace_back(-weights.weights[e], weights.joints[e]);
    std::sort(influences.begin(), influences.end());  // largest weight first, ties by joint
    for (size_t i = 0; i < std::min(k, influences.size()); ++i) out[p * k + i] = influences[i].second;
  }
  return out;
}

GeometryFrame make_geometry_frame(ocl::Context& ctx, const TrainingSubject& s, const TrainingFrame& frame,
                                  std::uint64_t frame_index, const SamplingSettings& sampling,
                                  const FrameSettings& settings, SampleCache& cache,
                                  FrameBuildReport* report) {
  GeometryFrame f;
  const CanonicalBody& b = s.body;
  const size_t J = b.joint_count();

  // The condition: body pose / π and the first 10 expression coefficients (zero where absent).
  std::vector<float> body_pose(kBodyPoseWidth), expression(kExpressionWidth, 0.0f);
  for (int j = 0; j < 21; ++j)
    for (int a = 0; a < 3; ++a) body_pose[size_t(3 * j + a)] = float(frame.pose.body(j, a));
  for (Eigen::Index e = 0; e < frame.pose.expression.size() && size_t(e) < kExpressionWidth; ++e)
    expression[size_t(e)] = float(frame.pose.expression(e));
  f.condition = pose_condition(body_pose, expression);
  f.bones = b.relative_bones(frame.pose);

  // Occupancy samples against the scan, hands against the fit.
  const TriangleMesh scan = read_training_scan(s, frame.scan);
  const PosedBody posed = b.pose(frame.pose);
  BodyFit fit{to_floats(posed.vertices), {}, b.shaped.part_labels};
  fit.triangles.reserve(size_t(b.shaped.triangles.size()));
  for (Eigen::Index t = 0; t < b.shaped.triangles.rows(); ++t)
    for (int a = 0; a < 3; ++a) fit.triangles.push_back(std::uint32_t(b.shaped.triangles(t, a)));
  bool hit = false;
  const FrameSamples samples = cache.get(ctx, scan, fit, sampling, frame_index, &hit);
  f.x_d = samples.points;
  f.inside.assign(samples.inside.begin(), samples.inside.end());
  std::vector<BodyPart> parts(samples.source.size());
  for (size_t i = 0; i < parts.size(); ++i) {
    switch (SampleSource(samples.source[i])) {
      case SampleSource::Face:
        parts[i] = BodyPart::Face;
        break;
      case SampleSource::LeftHand:
        parts[i] = BodyPart::LeftHand;
        break;
      case SampleSource::RightHand:
        parts[i] = BodyPart::RightHand;
        break;
      default:
        parts[i] = BodyPart::Body;
    }
  }
  if (settings.nearest_initial_bones > 0) {
    f.inits = settings.nearest_initial_bones;
    f.init_bones = nearest_initial_bones(ctx, f.x_d, fit.vertices, b.shaped.weights, f.inits);
  } else {
    f.init_bones = part_initial_bones(parts, f.inits);
  }

  // Normals: the surface samples nearest to a face vertex of the fit, in their sampled order.
  if (settings.normal_points > 0 && !samples.surface.empty()) {
    const NearestResult nearest = nearest_points(ctx, samples.surface, fit.vertices);
    std::vector<BodyPart> normal_parts;
    for (size_t i = 0; i < samples.surface.size() / 3 && normal_parts.size() < settings.normal_points; ++i) {
      if (fit.parts[size_t(nearest.index[i])] != BodyPart::Face) continue;
      for (int a = 0; a < 3; ++a) {
        f.normal_x_d.push_back(samples.surface[3 * i + size_t(a)]);
        f.normal_target.push_back(samples.surface_normals[3 * i + size_t(a)]);
      }
      normal_parts.push_back(BodyPart::Face);
    }
    size_t inits = 0;
    if (settings.nearest_initial_bones > 0) {
      inits = f.inits;
      f.normal_init_bones = nearest_initial_bones(ctx, f.normal_x_d, fit.vertices, b.shaped.weights, inits);
    } else {
      f.normal_init_bones = part_initial_bones(normal_parts, inits);
    }
    // Both paths share one width of initial bones per point: pad the face lists to the frame's.
    if (inits < f.inits && !normal_parts.empty()) {
      std::vector<int> padded(normal_parts.size() * f.inits, -1);
      for (size_t i = 0; i < normal_parts.size(); ++i)
        std::copy_n(&f.normal_init_bones[i * inits], inits, &padded[i * f.inits]);
      f.normal_init_bones = std::move(padded);
    }
  }

  // Bones, joints and surface weights in canonical space (the same every frame).
  for (size_t j = 0; j < J; ++j) {
    const int p = b.shaped.joints[j].parent;
    f.joint_x_c.insert(f.joint_x_c.end(), &b.canonical_joints[3 * j], &b.canonical_joints[3 * j] + 3);
    f.joint_index.push_back(int(j));
    if (p < 0) continue;
    for (size_t k = 1; k <= settings.bone_points_per_bone; ++k) {
      const float t = float(k) / float(settings.bone_points_per_bone + 1);
      for (int a = 0; a < 3; ++a)
        f.bone_x_c.push_back((1 - t) * b.canonical_joints[3 * size_t(p) + size_t(a)] +
                             t * b.canonical_joints[3 * j + size_t(a)]);
    }
  }
  std::vector<size_t> detail, rest;
  for (size_t v = 0; v < b.shaped.part_labels.size(); ++v)
    (b.shaped.part_labels[v] != BodyPart::Body ? detail : rest).push_back(v);
  const Eigen::MatrixXd dense = settings.surface_vertices > 0 || settings.body_surface_vertices > 0
                                    ? b.shaped.weights.to_dense(J)
                                    : Eigen::MatrixXd();
  // `count` vertices evenly through `list`, starting `offset` into it.
  auto add_surface = [&](const std::vector<size_t>& list, size_t wanted, size_t offset) {
    if (wanted == 0 || list.empty()) return;
    const size_t count = std::min(wanted, list.size());
    for (size_t k = 0; k < count; ++k) {
      const size_t v = list[(k * list.size() / count + offset) % list.size()];
      f.surface_x_c.insert(f.surface_x_c.end(), &b.canonical_vertices[3 * v],
                           &b.canonical_vertices[3 * v] + 3);
      for (size_t j = 0; j < J; ++j)
        f.surface_weights.push_back(float(dense(Eigen::Index(v), Eigen::Index(j))));
    }
  };
  add_surface(detail, settings.surface_vertices, 0);
  // The rest of the body, a different stride offset per frame so the frames together cover it.
  if (!rest.empty() && settings.body_surface_vertices > 0)
    add_surface(rest, settings.body_surface_vertices,
                size_t(frame_index % std::max<size_t>(1, rest.size() / settings.body_surface_vertices)));
  if (report) {
    report->sample_cache_hit = hit;
    report->occupancy = f.x_d.size() / 3;
    report->normal = f.normal_x_d.size() / 3;
    report->bone = f.bone_x_c.size() / 3;
    report->joint = f.joint_index.size();
    report->surface = f.surface_x_c.size() / 3;
  }
  return f;
}

GeometryFrame occupancy_subset(const GeometryFrame& full, size_t count, std::uint64_t seed, size_t step) {
  const size_t P = full.x_d.size() / 3;
  if (count == 0 || count >= P) return full;
  std::seed_seq seq{std::uint32_t(seed), std::uint32_t(seed >> 32), std::uint32_t(step),
                    std::uint32_t(step >> 32), 0x5eedu};
  std::mt19937_64 rng(seq);
  std::vector<size_t> index(P);
  for (size_t i = 0; i < P; ++i) index[i] = i;
  for (size_t i = 0; i < count; ++i) {
    const size_t j = i + size_t(rng() % std::uint64_t(P - i));
    std::swap(index[i], index[j]);
  }
  index.resize(count);
  std::sort(index.begin(), index.end());
  GeometryFrame f = full;
  f.x_d.resize(3 * count);
  f.inside.resize(count);
  f.init_bones.resize(count * full.inits);
  for (size_t k = 0; k < count; ++k) {
    const size_t i = index[k];
    std::copy_n(&full.x_d[3 * i], 3, &f.x_d[3 * k]);
    f.inside[k] = full.inside[i];
    std::copy_n(&full.init_bones[i * full.inits], full.inits, &f.init_bones[k * full.inits]);
  }
  return f;
}

}  // namespace ctrlavatar::geometry
