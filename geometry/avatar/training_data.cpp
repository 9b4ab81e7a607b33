#include "geometry/avatar/training_data.hpp"

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include "geometry/body/part_labels.hpp"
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
  return {{"normal_points", normal_points},
          {"bone_points_per_bone", bone_points_per_bone},
          {"surface_vertices", surface_vertices}};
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
    else
      throw LoadError(file, "frame." + item.key(),
                      "unknown key (expected normal_points, bone_points_per_bone, surface_vertices)");
  }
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

std::vector<float> CanonicalBody::pose_transforms(const SmplxPose& pose) const {
  const SkeletonPose sp = smplx_skeleton_pose(*body.smplx, shaped, pose, pose_options);
  const Matrices4 t = skinning_transforms(shaped, forward_kinematics(shaped, local_matrices(shaped, sp)));
  std::vector<float> out(12 * t.size());
  for (size_t j = 0; j < t.size(); ++j) to_affine12(sp.world * t[j], &out[12 * j]);
  return out;
}

std::vector<float> CanonicalBody::relative_bones(const SmplxPose& pose) const {
  return relative_transforms(pose_transforms(pose), canonical_transforms);
}

CanonicalBody make_canonical_body(LoadedBody loaded, const std::vector<double>& betas_in, bool flat_hand_mean,
                                  const std::string& where) {
  if (!loaded.smplx_layout())
    throw std::invalid_argument(where +
                                ": the geometry stage trains SMPL-X-layout bodies (builtin, smplx); "
                                "a glTF rig's canonical pose and initial bones are not derived yet");
  CanonicalBody c;
  c.body = std::move(loaded);
  c.pose_options.flat_hand_mean = flat_hand_mean;
  // Coefficients beyond the model's shapes have nothing to move: they are dropped.
  const size_t shapes = c.body.smplx->body.shape.count();
  c.betas.assign(betas_in.begin(), betas_in.begin() + long(std::min(shapes, betas_in.size())));
  const Eigen::VectorXd betas = to_eigen(c.betas);
  c.shaped = shaped_model(c.body.smplx->body, betas);
  if (c.shaped.part_labels.empty()) c.shaped.part_labels = part_labels_from_weights(c.shaped);
  c.canonical_pose = canonical_smplx_pose(c.betas);
  const PosedBody canon = pose_smplx(*c.body.smplx, c.canonical_pose, c.pose_options);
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
  if (s.subject.body.type == "gltf")
    throw std::invalid_argument(
        manifest +
        ": body_model.type: the geometry stage trains SMPL-X-layout bodies (builtin, smplx); "
        "a glTF rig's canonical pose and initial bones are not derived yet");
  BodyLoadOptions load;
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
      const SmplxMotion m = load_smplx_motion(pose_file, *s.body.body.smplx, motion);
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
  const PosedBody posed = pose_smplx(*b.body.smplx, frame.pose, b.pose_options);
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
  f.init_bones = part_initial_bones(parts, f.inits);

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
    f.normal_init_bones = part_initial_bones(normal_parts, inits);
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
  std::vector<size_t> detail;
  for (size_t v = 0; v < b.shaped.part_labels.size(); ++v)
    if (b.shaped.part_labels[v] != BodyPart::Body) detail.push_back(v);
  if (settings.surface_vertices > 0 && !detail.empty()) {
    const size_t count = std::min(settings.surface_vertices, detail.size());
    const Eigen::MatrixXd dense = b.shaped.weights.to_dense(J);
    for (size_t k = 0; k < count; ++k) {
      const size_t v = detail[k * detail.size() / count];  // evenly through the list
      f.surface_x_c.insert(f.surface_x_c.end(), &b.canonical_vertices[3 * v],
                           &b.canonical_vertices[3 * v] + 3);
      for (size_t j = 0; j < J; ++j)
        f.surface_weights.push_back(float(dense(Eigen::Index(v), Eigen::Index(j))));
    }
  }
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
