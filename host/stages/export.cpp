// The export stage: a body or a trained avatar and a motion as an engine-ready skinned .glb; both
// fill the rest mesh, joints and runtime poses, then share finish_skinned_export. See export.hpp.
#include "host/stages/export.hpp"

#include <Eigen/Dense>

#include <algorithm>
#include <chrono>
#include <memory>
#include <random>
#include <cmath>
#include <sstream>
#include <stdexcept>

#include "geometry/avatar/avatar_motion.hpp"
#include "geometry/body/body_loader.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_pose.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/mesh_decimation.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/texture_atlas.hpp"
#include "host/stages/train_texture.hpp"
#include "nn/optimizer.hpp"
#include "render/color_field.hpp"

namespace ctrlavatar::geometry {

namespace {

// sRGB transfer functions (IEC 61966-2-1): glTF's COLOR_0 is linear, our colours and PNGs sRGB.
double srgb_to_linear(double c) { return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4); }
double linear_to_srgb(double c) {
  c = std::clamp(c, 0.0, 1.0);
  return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1.0 / 2.4) - 0.055;
}

// Unit vertex normals for glTF (which requires them): area-weighted face normals, and where a vertex
// touches only degenerate faces (marching cubes makes a few), the direction from the mesh's centre.
Vertices unit_vertex_normals(const Vertices& x, const Triangles& tris) {
  Vertices n = vertex_normals(x, tris);
  const Eigen::RowVector3d centre = x.colwise().mean();
  for (Eigen::Index v = 0; v < n.rows(); ++v) {
    if (std::abs(n.row(v).norm() - 1.0) < 1e-6) continue;
    Eigen::RowVector3d d = x.row(v) - centre;
    if (!(d.norm() > 0)) d = Eigen::RowVector3d(0, 1, 0);
    n.row(v) = d.normalized();
  }
  return n;
}

// A vertex colour per body part (linear RGB): skin, a lighter face, the hands a little darker.
Eigen::RowVector3d part_colour(BodyPart p) {
  switch (p) {
    case BodyPart::Face:
      return {0.80, 0.60, 0.50};
    case BodyPart::LeftHand:
    case BodyPart::RightHand:
      return {0.62, 0.42, 0.33};
    default:
      return {0.72, 0.52, 0.42};
  }
}

// For each of `queries`, the index of the nearest of `points` (brute force; ties: lowest index).
std::vector<int> nearest_vertices(const Vertices& queries, const Vertices& points) {
  std::vector<int> out(static_cast<size_t>(queries.rows()));
  for (Eigen::Index q = 0; q < queries.rows(); ++q) {
    double best = INFINITY;
    Eigen::Index arg = 0;
    for (Eigen::Index p = 0; p < points.rows(); ++p) {
      const double d = (points.row(p) - queries.row(q)).squaredNorm();
      if (d < best) best = d, arg = p;
    }
    out[static_cast<size_t>(q)] = static_cast<int>(arg);
  }
  return out;
}

// Σ_j w_vj T_j (as a 3 × 4 affine) for one vertex.
Eigen::Matrix<double, 3, 4> blend(const SkinningWeights& w, size_t v, const Matrices4& transforms) {
  Eigen::Matrix<double, 3, 4> a = Eigen::Matrix<double, 3, 4>::Zero();
  for (uint32_t i = w.offsets[v]; i < w.offsets[v + 1]; ++i)
    a += w.weights[i] * transforms[static_cast<size_t>(w.joints[i])].topRows<3>();
  return a;
}

SkinningWeights gather_weights(const SkinningWeights& w, const std::vector<int>& source) {
  SkinningWeights out;
  for (int s : source) {
    for (uint32_t i = w.offsets[static_cast<size_t>(s)]; i < w.offsets[static_cast<size_t>(s) + 1]; ++i) {
      out.joints.push_back(w.joints[i]);
      out.weights.push_back(w.weights[i]);
    }
    out.offsets.push_back(static_cast<uint32_t>(out.joints.size()));
  }
  return out;
}

double mm(double metres) { return metres * 1e3; }

// The offsets and the runtime's posed vertices are held for every frame (2 × F × 3V doubles).
constexpr size_t kMaxFrameValues = size_t(1) << 26;  // 512 MiB each

}  // namespace

BodyExport prepare_body_export(const ExportRequest& r) {
  // A missing motion is named before the body is built (the built-in body takes seconds).
  if (!r.motion.empty() && !std::filesystem::is_regular_file(r.motion))
    throw LoadError(r.motion.string(), "", "no such file");
  const LoadedBody loaded = load_body(r.body);
  if (!loaded.smplx_layout())
    throw std::invalid_argument(
        "export: " + r.body.string() +
        " is a glTF rig; exporting is supported for the built-in body and SMPL-X .npz bodies");
  const SmplxModel& model = *loaded.smplx;

  SmplxMotion motion;
  if (r.motion.empty()) {
    motion.frames.resize(1);
    motion.source = "rest pose";
  } else {
    MotionLoadOptions mo;
    mo.up = r.motion_up;
    motion = load_smplx_motion(r.motion, model, mo);
    if (motion.frames.empty()) throw LoadError(r.motion.string(), "frames", "the motion has no frames");
  }
  const Eigen::VectorXd betas = motion.frames[0].betas;
  for (size_t f = 1; f < motion.frames.size(); ++f)
    if (motion.frames[f].betas.size() != betas.size() || motion.frames[f].betas != betas)
      throw std::invalid_argument("export: " + r.motion.string() + ": frame " + std::to_string(f) +
                                  " has other betas than frame 0; an export has one rest shape");
  SmplxPoseOptions po;
  po.flat_hand_mean = r.flat_hand_mean;

  // The rest body: the motion's shape, neutral expression, no pose (a lean copy, as pose_smplx makes).
  BodyModel lean;
  lean.name = model.body.name;
  lean.joints = model.body.joints;
  lean.weights = model.body.weights;
  lean.joint_regressor = model.body.joint_regressor;
  lean.up = model.body.up;
  lean.metres_per_unit = model.body.metres_per_unit;
  lean.triangles = model.body.triangles;
  const auto head = [](const Eigen::VectorXd& v, size_t n) {
    return Eigen::VectorXd(v.head(std::min<Eigen::Index>(v.size(), static_cast<Eigen::Index>(n))));
  };
  lean.template_vertices = apply_blend_shapes(model.body.template_vertices, model.body.shape,
                                              head(betas, model.body.shape.count()));
  const BodyModel rest = shaped_model(lean, Eigen::VectorXd(), Eigen::VectorXd());
  const size_t nj = rest.joint_count(), nf = motion.frames.size();
  for (const auto& j : rest.joints)
    if (!j.root_frame.isIdentity())
      throw std::invalid_argument("export: joint '" + j.name + "' has a root frame; not supported");
  if (std::abs(rest.metres_per_unit - 1.0) > 1e-12)
    throw std::invalid_argument("export: the body is not in metres");
  if (rest.up != UpAxis::Y)
    throw std::invalid_argument(
        "export: the body is Z-up; glTF is +Y up and the export does not convert yet");

  BodyExport out;
  SkinnedMeshExport& e = out.glb;
  ExportReport& rep = out.report;
  e.name = model.body.name.empty() ? "body" : model.body.name;
  const std::string anim_name =
      motion.source.empty() ? "motion" : std::filesystem::path(motion.source).stem().string();
  e.generator = "ctrlavatar 0.1.0 (export)";
  e.rest_pose_note =
      "the body model's canonical rest pose: SMPL-X zero pose (T-pose), identity joint rotations, the "
      "motion's betas, neutral expression";
  for (const auto& j : rest.joints) {
    e.joint_names.push_back(j.name);
    e.parents.push_back(j.parent);
    e.rest_local.push_back(j.rest);
    e.inverse_bind.push_back(j.inverse_bind);
  }

  // The exported vertices: the rest mesh, or its decimation with each new vertex taking the
  // attributes (weights, offsets, colour) of its nearest original vertex.
  Vertices x = rest.template_vertices;
  Triangles tris = rest.triangles;
  std::vector<int> source(static_cast<size_t>(x.rows()));
  for (size_t v = 0; v < source.size(); ++v) source[v] = static_cast<int>(v);
  if (r.max_vertices > 0 && r.max_vertices < static_cast<size_t>(x.rows())) {
    DecimationOptions d;
    d.target_vertices = r.max_vertices;
    decimate(x, tris, d);
    source = nearest_vertices(x, rest.template_vertices);
    rep.decimated = true;
  }
  const size_t nv = static_cast<size_t>(x.rows());
  // Refused before posing a frame (finish_skinned_export checks again).
  if (nf * 3 * nv > kMaxFrameValues)
    throw std::invalid_argument("export: " + std::to_string(nf) + " frames × " + std::to_string(nv) +
                                " vertices is more than the export holds (" +
                                std::to_string(kMaxFrameValues / 3) +
                                " vertex-frames); use --max-vertices or a shorter motion");
  const SkinningWeights full = gather_weights(rest.weights, source);
  e.vertices = x;
  e.triangles = tris;
  e.normals = unit_vertex_normals(x, tris);
  if (!model.body.part_labels.empty()) {
    e.colours.resize(static_cast<Eigen::Index>(nv), 3);
    for (size_t v = 0; v < nv; ++v)
      e.colours.row(static_cast<Eigen::Index>(v)) =
          part_colour(model.body.part_labels[static_cast<size_t>(source[v])]);
  }

  // The runtime per frame: pose_smplx at the exported vertices (+ the test's offsets).
  std::vector<Matrices4> worlds(nf);
  out.runtime.resize(nf);
  for (size_t f = 0; f < nf; ++f) {
    SmplxPose pose = motion.frames[f];
    const PosedBody posed = pose_smplx(model, pose, po);
    worlds[f] = posed.joint_world;
    Matrices4 t(nj);
    for (size_t j = 0; j < nj; ++j) t[j] = posed.joint_world[j] * rest.joints[j].inverse_bind;
    Vertices y(static_cast<Eigen::Index>(nv), 3);
    Vertices extra;
    if (r.synthetic_offsets) {
      extra = r.synthetic_offsets(f, rest.template_vertices);
      if (extra.rows() != rest.template_vertices.rows())
        throw std::invalid_argument("export: synthetic offsets have the wrong row count");
    }
    for (size_t v = 0; v < nv; ++v) {
      const auto vi = static_cast<Eigen::Index>(v);
      const auto s = static_cast<size_t>(source[v]);
      const Eigen::Matrix<double, 3, 4> a = blend(full, v, t);
      if (!rep.decimated) {
        y.row(vi) = posed.vertices.row(static_cast<Eigen::Index>(s));
      } else {
        // The source vertex's runtime offset (unskinned with its full weights), carried to the new position.
        const Eigen::Matrix<double, 3, 4> as = blend(rest.weights, s, t);
        const Eigen::Vector3d pre =
            Eigen::Matrix3d(as.leftCols<3>())
                .lu()
                .solve(posed.vertices.row(static_cast<Eigen::Index>(s)).transpose() - as.col(3));
        const Eigen::Vector3d off =
            pre - rest.template_vertices.row(static_cast<Eigen::Index>(s)).transpose();
        y.row(vi) = (a.leftCols<3>() * (x.row(vi).transpose() + off) + a.col(3)).transpose();
      }
      if (extra.size())
        y.row(vi) += (a.leftCols<3>() * extra.row(static_cast<Eigen::Index>(s)).transpose()).transpose();
    }
    out.runtime[f] = std::move(y);
  }
  finish_skinned_export(out, full, worlds, anim_name, motion.fps > 0 ? motion.fps : r.fps, r.morph);
  if (r.atlas.value_or(false)) add_texture_atlas(out, r.atlas_size);
  return out;
}

void finish_skinned_export(BodyExport& out, const SkinningWeights& full, const std::vector<Matrices4>& worlds,
                           const std::string& animation_name, double fps,
                           const MorphCompressionOptions& morph) {
  SkinnedMeshExport& e = out.glb;
  ExportReport& rep = out.report;
  const size_t nv = e.vertex_count(), nj = e.joint_count(), nf = worlds.size();
  if (out.runtime.size() != nf || nf == 0 || full.offsets.size() != nv + 1 || e.inverse_bind.size() != nj ||
      e.rest_local.size() != nj)
    throw std::invalid_argument("export: inconsistent frames, weights or joints");
  // The offsets and the runtime's posed vertices are held for every frame (2 × F × 3V doubles).
  if (nf * 3 * nv > kMaxFrameValues)
    throw std::invalid_argument("export: " + std::to_string(nf) + " frames × " + std::to_string(nv) +
                                " vertices is more than the export holds (" +
                                std::to_string(kMaxFrameValues / 3) +
                                " vertex-frames); use --max-vertices or a shorter motion");
  const TopInfluences top = top_influences(full);
  const SkinningWeights four = to_skinning_weights(top);
  e.skin_joints = top.joints;
  e.skin_weights = top.weights;
  const Eigen::MatrixXd& x = e.vertices;

  GltfAnimationExport anim;
  anim.name = animation_name;
  anim.fps = fps;
  anim.frames = nf;
  Eigen::MatrixXd offsets(static_cast<Eigen::Index>(nf), static_cast<Eigen::Index>(3 * nv));
  double trunc_sum = 0.0, trunc_max = 0.0;
  for (size_t f = 0; f < nf; ++f) {
    Matrices4 t(nj);
    for (size_t j = 0; j < nj; ++j) t[j] = worlds[f][j] * e.inverse_bind[j];
    const Vertices& y = out.runtime[f];
    for (size_t v = 0; v < nv; ++v) {
      const auto vi = static_cast<Eigen::Index>(v);
      const Eigen::Matrix<double, 3, 4> a = blend(full, v, t);
      // What the 4-weight skin misses, in the rest frame.
      const Eigen::Matrix<double, 3, 4> a4 = blend(four, v, t);
      const Eigen::Vector3d d =
          Eigen::Matrix3d(a4.leftCols<3>()).lu().solve(y.row(vi).transpose() - a4.col(3)) -
          x.row(vi).transpose();
      offsets.block<1, 3>(static_cast<Eigen::Index>(f), 3 * vi) = d.transpose();
      // Truncation cost alone: 4 weights vs all, the rest vertex, no offsets.
      const Eigen::Vector4d xh(x(vi, 0), x(vi, 1), x(vi, 2), 1.0);
      const double tc = ((a - a4) * xh).norm();
      trunc_sum += tc;
      trunc_max = std::max(trunc_max, tc);
    }
  }
  if (!offsets.allFinite())
    throw std::invalid_argument("export: the runtime's posed vertices are not finite");
  rep.truncation_mean = trunc_sum / static_cast<double>(nf * nv);
  rep.truncation_max = trunc_max;
  rep.offset_max = 0.0;
  for (Eigen::Index f = 0; f < offsets.rows(); ++f)
    for (Eigen::Index v = 0; v < static_cast<Eigen::Index>(nv); ++v)
      rep.offset_max = std::max(rep.offset_max, offsets.block<1, 3>(f, 3 * v).norm());

  // Joint locals per frame from the runtime's world matrices.
  std::vector<int> translated{-1};
  for (size_t j = 0; j < nj; ++j)
    if (e.parents[j] < 0) translated[0] = static_cast<int>(j);
  std::vector<std::vector<Eigen::Matrix4d, Eigen::aligned_allocator<Eigen::Matrix4d>>> locals(nf);
  std::vector<bool> moves(nj, false);
  for (size_t f = 0; f < nf; ++f) {
    locals[f].resize(nj);
    for (size_t j = 0; j < nj; ++j) {
      const int p = e.parents[j];
      locals[f][j] =
          p < 0 ? worlds[f][j] : Eigen::Matrix4d(worlds[f][static_cast<size_t>(p)].inverse() * worlds[f][j]);
      const Eigen::Matrix3d lin = locals[f][j].topLeftCorner<3, 3>();
      if ((lin.transpose() * lin - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 ||
          lin.determinant() < 0)
        throw std::invalid_argument("export: joint '" + e.joint_names[j] +
                                    "' is scaled or sheared at frame " + std::to_string(f));
      if (p >= 0 && (locals[f][j].topRightCorner<3, 1>() - e.rest_local[j].translation).norm() > 1e-7)
        moves[j] = true;
    }
  }
  for (size_t j = 0; j < nj; ++j)
    if (moves[j]) translated.push_back(static_cast<int>(j));
  anim.translated_joints = translated;
  for (size_t f = 0; f < nf; ++f) {
    for (size_t j = 0; j < nj; ++j)
      anim.rotations.push_back(
          Eigen::Quaterniond(Eigen::Matrix3d(locals[f][j].topLeftCorner<3, 3>())).normalized());
    for (int j : translated)
      anim.translations.push_back(locals[f][static_cast<size_t>(j)].topRightCorner<3, 1>());
  }
  e.animations.clear();
  e.animations.push_back(std::move(anim));

  // Morph levels, each played back against the runtime; K by the tolerance on the played-back distance.
  rep.vertices = nv;
  rep.triangles = static_cast<size_t>(e.triangles.rows());
  rep.joints = nj;
  rep.frames = nf;
  rep.fps = e.animations[0].fps;
  const MorphCompression mc =
      rep.offset_max > 1e-7 ? compress_morphs(offsets, morph) : MorphCompression{{MorphLevel{}}, 0, true};
  rep.levels.clear();
  rep.chosen = mc.levels.size() - 1;
  rep.met_tolerance = false;
  for (size_t l = 0; l < mc.levels.size(); ++l) {
    const MorphLevel& level = mc.levels[l];
    e.morph_targets = level.targets.cols() ? level.targets : Eigen::MatrixXd();
    e.morph_weights = level.targets.cols() ? level.weights : Eigen::MatrixXd();
    e.morph_names = level.names;
    ExportLevelReport lr;
    lr.targets = level.target_count();
    lr.rest_mean = level.mean_error;
    lr.rest_max = level.max_error;
    double sum = 0.0;
    for (size_t f = 0; f < nf; ++f) {
      const Vertices played = pose_gltf_like(e, f);
      for (size_t v = 0; v < nv; ++v) {
        const double d =
            (played.row(static_cast<Eigen::Index>(v)) - out.runtime[f].row(static_cast<Eigen::Index>(v)))
                .norm();
        sum += d;
        lr.posed_max = std::max(lr.posed_max, d);
      }
    }
    lr.posed_mean = sum / static_cast<double>(nf * nv);
    rep.levels.push_back(lr);
    if (!rep.met_tolerance && lr.posed_mean <= morph.mean_tolerance && lr.posed_max <= morph.max_tolerance) {
      rep.chosen = l;
      rep.met_tolerance = true;
    }
  }
  const MorphLevel& chosen = mc.levels[rep.chosen];
  e.morph_targets = chosen.targets.cols() ? chosen.targets : Eigen::MatrixXd();
  e.morph_weights = chosen.targets.cols() ? chosen.weights : Eigen::MatrixXd();
  e.morph_names = chosen.names;

  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(3);
  s << e.name << ": " << nv << " vertices" << (rep.decimated ? " (decimated)" : "") << ", " << rep.triangles
    << " triangles, " << nj << " joints, " << nf << " frames at " << rep.fps << " fps\n";
  s << "top-4 weights cost " << mm(rep.truncation_mean) << " mm mean, " << mm(rep.truncation_max)
    << " mm max on the motion (no morphs)\n";
  for (size_t l = 0; l < rep.levels.size(); ++l)
    s << "K=" << rep.levels[l].targets << ": played back vs runtime " << mm(rep.levels[l].posed_mean)
      << " mm mean, " << mm(rep.levels[l].posed_max) << " mm max" << (l == rep.chosen ? "  <- chosen" : "")
      << '\n';
  s << (rep.met_tolerance ? "meets" : "does NOT meet") << " the tolerance (" << mm(morph.mean_tolerance)
    << " mm mean, " << mm(morph.max_tolerance) << " mm max)";
  rep.summary = s.str();
}

ExportReport export_body_glb(const ExportRequest& r) {
  if (r.out.empty()) throw std::invalid_argument("export: no output path (--out)");
  BodyExport b = prepare_body_export(r);
  write_glb(r.out, b.glb);
  return b.report;
}

size_t export_max_vertex_frames() { return kMaxFrameValues / 3; }

Eigen::MatrixXd avatar_vertex_colours(const LoadedAvatar& a, const Vertices& x, std::string& source) {
  const std::filesystem::path colours = a.folder / "canonical_colors.ply";
  Eigen::MatrixXd out(x.rows(), 3);
  if (!std::filesystem::is_regular_file(colours)) {
    out.setConstant(0.5);
    source = "neutral grey (no canonical_colors.ply in the avatar)";
    return out;
  }
  const TriangleMesh c = read_ply(colours);
  if (c.vertex_count() == 0 || c.colors.size() != 3 * c.vertex_count())
    throw LoadError(colours.string(), "vertex colours", "missing (red, green, blue per vertex)");
  Vertices cp(static_cast<Eigen::Index>(c.vertex_count()), 3);
  for (size_t v = 0; v < c.vertex_count(); ++v)
    for (int k = 0; k < 3; ++k) cp(static_cast<Eigen::Index>(v), k) = c.positions[3 * v + size_t(k)];
  const std::vector<int> near = nearest_vertices(x, cp);
  for (Eigen::Index v = 0; v < x.rows(); ++v)
    for (int k = 0; k < 3; ++k)
      out(v, k) = c.colors[3 * size_t(near[static_cast<size_t>(v)]) + size_t(k)] / 255.0;
  source = "canonical_colors.ply";
  return out;
}

bool is_avatar_folder(const std::filesystem::path& path) {
  return std::filesystem::is_directory(path) && std::filesystem::is_regular_file(path / kAvatarManifest);
}

namespace {
Vertices unit_normals_of(const TriangleMesh& m) {
  const std::vector<float> n = render::canonical_normals(m);
  Vertices v(static_cast<Eigen::Index>(m.vertex_count()), 3);
  for (Eigen::Index i = 0; i < v.size(); ++i) v.data()[i] = n[static_cast<size_t>(i)];
  return v;
}

// The avatar's atlas (docs/formats.md, "The exported glb's texture atlas"): by default the
// canonical mesh's colours (canonical_colors.ply, what our renders show) at a lattice of points of
// each export face placed on that mesh; or the colour field evaluated at those points; or the
// export's own vertex colours. Then the check: the atlas, and the export's vertex colours, against
// the canonical mesh's colours at random points of the faces.
void add_avatar_atlas(ocl::Context& ctx, const LoadedAvatar& a, BodyExport& out, const ExportRequest& r) {
  ExportReport& rep = out.report;
  const std::filesystem::path ply = a.folder / "canonical_colors.ply";
  const bool has_colours = std::filesystem::is_regular_file(ply);
  AtlasSource source = r.atlas_source;
  if (source == AtlasSource::kAuto) source = has_colours ? AtlasSource::kCanonical : AtlasSource::kVertices;
  if (source == AtlasSource::kVertices) {
    add_texture_atlas(out, r.atlas_size);
    rep.atlas_source = "vertex colours";
    rep.summary += "\natlas from the export's vertex colours";
    return;
  }
  if (!has_colours && source == AtlasSource::kCanonical)
    throw LoadError(ply.string(), "file", "missing: the atlas samples it (train-texture writes it)");

  // The mesh the colours belong to: canonical_colors.ply (train-texture's and edit-texture's
  // output) when there is one, else the canonical mesh (the field needs no colours).
  TriangleMesh coloured = has_colours ? read_ply(ply) : a.canonical;
  if (has_colours && (coloured.vertex_count() == 0 || coloured.colors.size() != 3 * coloured.vertex_count()))
    throw LoadError(ply.string(), "vertex colours", "missing (red, green, blue per vertex)");
  if (coloured.triangles.empty())
    throw LoadError(ply.string(), "faces", "missing (the atlas samples the surface)");
  const Vertices sv = mesh_vertices(coloured);
  const Triangles st = mesh_triangles(coloured);
  const Vertices sn = unit_normals_of(coloured);
  Eigen::MatrixXd srgb = Eigen::MatrixXd::Constant(sv.rows(), 3, 0.5);
  if (has_colours)
    for (Eigen::Index v = 0; v < sv.rows(); ++v)
      for (int c = 0; c < 3; ++c)
        srgb(v, c) = coloured.colors[3 * static_cast<size_t>(v) + size_t(c)] / 255.0;
  const TriangleTree tree(sv, st);

  std::unique_ptr<render::ColourField> field;
  std::string field_name;
  if (source == AtlasSource::kField) {
    const render::TextureRun run = render::load_texture_run(a.folder);  // LoadError names what is missing
    field = std::make_unique<render::ColourField>(ctx, nn::MlpConfig::from_json(run.preset.network));
    nn::Adam adam(ctx, field->store(), nn::AdamOptions{});
    field->load(ctx, run.checkpoint, adam);
    field_name = run.checkpoint.filename().string();
  }
  const SurfaceColourFunction colour_at = [&](const SurfacePoints& p) {
    return field ? field->forward(ctx, p.positions, p.normals) : blend_vertex_colours(p, st, srgb);
  };

  const SkinnedMeshExport& e = out.glb;
  const size_t nf = static_cast<size_t>(e.triangles.rows());
  const TextureAtlasLayout layout =
      face_atlas_layout(nf, r.atlas_size > 0 ? r.atlas_size : face_atlas_auto_size(nf));
  const int order = r.atlas_lattice > 0 ? r.atlas_lattice
                                        : auto_lattice_order(e.vertices, e.triangles, sv, st,
                                                             layout.cell - 2 * layout.padding);
  const LatticeColours colours = sample_lattice_colours(e.vertices, e.triangles, tree, sn, order, colour_at);

  // The check's points, on the unsplit faces.
  const Eigen::MatrixXd vertex_linear = e.colours;  // linear; the atlas drops COLOR_0
  const Triangles faces = e.triangles;
  const size_t checks = std::min<size_t>(4096, 64 * nf);
  std::mt19937 rng(20261217);
  std::uniform_int_distribution<size_t> pick(0, nf - 1);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::vector<size_t> check_face(checks);
  Vertices check_b(static_cast<Eigen::Index>(checks), 3), check_x(static_cast<Eigen::Index>(checks), 3);
  for (size_t i = 0; i < checks; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    check_face[i] = pick(rng);
    const double r1 = std::sqrt(unit(rng)), r2 = unit(rng);
    check_b.row(ii) << 1.0 - r1, r1 * (1.0 - r2), r1 * r2;
    check_x.row(ii).setZero();
    for (int k = 0; k < 3; ++k)
      check_x.row(ii) += check_b(ii, k) * e.vertices.row(faces(static_cast<Eigen::Index>(check_face[i]), k));
  }
  const std::vector<float> truth = blend_vertex_colours(place_on_surface(check_x, tree, sn), st, srgb);

  add_texture_atlas(out, layout.size, colours);

  const RgbImage& img = out.glb.base_colour;
  auto texel = [&](int x, int y, int c) {
    x = std::clamp(x, 0, img.width - 1);
    y = std::clamp(y, 0, img.height - 1);
    return img.rgb[(static_cast<size_t>(y) * static_cast<size_t>(img.width) + static_cast<size_t>(x)) * 3 +
                   static_cast<size_t>(c)] /
           255.0;
  };
  double atlas_err = 0, vertex_err = 0;
  for (size_t i = 0; i < checks; ++i) {
    const auto ii = static_cast<Eigen::Index>(i);
    Eigen::Vector2d uv = Eigen::Vector2d::Zero();
    Eigen::Vector3d vc = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) {
      uv += check_b(ii, k) * out.glb.uvs.row(static_cast<Eigen::Index>(3 * check_face[i]) + k).transpose();
      if (vertex_linear.rows())
        vc += check_b(ii, k) *
              vertex_linear.row(faces(static_cast<Eigen::Index>(check_face[i]), k)).leftCols<3>().transpose();
    }
    // Bilinear at the UV, as a player's level-0 lookup.
    const double X = uv[0] * img.width - 0.5, Y = uv[1] * img.height - 0.5;
    const int x0 = static_cast<int>(std::floor(X)), y0 = static_cast<int>(std::floor(Y));
    const double fx = X - x0, fy = Y - y0;
    for (int c = 0; c < 3; ++c) {
      const double at = (1 - fx) * (1 - fy) * texel(x0, y0, c) + fx * (1 - fy) * texel(x0 + 1, y0, c) +
                        (1 - fx) * fy * texel(x0, y0 + 1, c) + fx * fy * texel(x0 + 1, y0 + 1, c);
      const double want = truth[3 * i + static_cast<size_t>(c)];
      atlas_err += std::abs(at - want);
      vertex_err += std::abs(linear_to_srgb(vc[c]) - want);
    }
  }
  rep.atlas_source = field ? "colour field" : "canonical colours";
  rep.atlas_lattice = order;
  rep.atlas_points = colours.lattice.points;
  rep.atlas_sample_seconds = colours.seconds;
  rep.atlas_check_points = checks;
  rep.atlas_error = atlas_err / (3.0 * static_cast<double>(checks));
  rep.vertex_colour_error = vertex_linear.rows() ? vertex_err / (3.0 * static_cast<double>(checks)) : 0.0;
  std::ostringstream s;
  s << "\natlas from the " << (field ? "colour field (" + field_name + ")" : "canonical mesh's colours")
    << ": lattice order " << order << " per face, " << colours.lattice.points
    << " points placed on the canonical mesh, " << colours.seconds << " s"
    << "\natlas vs the canonical mesh's colours at " << checks << " random points of the faces: mean |Δ| "
    << rep.atlas_error << " (sRGB; the export's vertex colours: " << rep.vertex_colour_error << ")";
  if (!has_colours) s << " (no canonical_colors.ply: compared with grey)";
  rep.summary += s.str();
}
}  // namespace

BodyExport prepare_avatar_export(ocl::Context& ctx, LoadedAvatar& a, const SmplxMotion& motion,
                                 const ExportRequest& r, const PosingOptions& posing,
                                 std::vector<Vertices> runtime) {
  const bool given = !runtime.empty();
  if (!a.has_mesh())
    throw LoadError((a.folder / "canonical.ply").string(), "",
                    "the avatar has no canonical mesh (train-geometry extracts it)");
  if (motion.frames.empty()) throw std::invalid_argument("export: the motion has no frames");
  const CanonicalBody& b = a.body;
  const size_t nj = b.joint_count(), nf = motion.frames.size();
  if (b.shaped.up != UpAxis::Y)
    throw std::invalid_argument(
        "export: the avatar's body is Z-up; glTF is +Y up and the export does not convert yet");

  BodyExport out;
  SkinnedMeshExport& e = out.glb;
  ExportReport& rep = out.report;
  e.name = a.manifest.name.empty() ? "avatar" : a.manifest.name;
  e.generator = "ctrlavatar 0.1.0 (export avatar)";
  e.rest_pose_note =
      "the avatar's canonical pose (the Da pose): bind pose = canonical pose, inverse bind matrices from the "
      "canonical joint transforms";

  // The skeleton: rest locals and inverse binds from the canonical joint worlds.
  const Matrices4 wc = avatar_joint_worlds(b, b.canonical_pose);
  for (size_t j = 0; j < nj; ++j) {
    const int p = b.shaped.joints[j].parent;
    const Eigen::Matrix4d l = p < 0 ? wc[j] : Eigen::Matrix4d(wc[static_cast<size_t>(p)].inverse() * wc[j]);
    NodeTransform t;
    t.translation = l.topRightCorner<3, 1>();
    t.rotation = Eigen::Quaterniond(Eigen::Matrix3d(l.topLeftCorner<3, 3>())).normalized();
    e.joint_names.push_back(b.shaped.joints[j].name);
    e.parents.push_back(p);
    e.rest_local.push_back(t);
    e.inverse_bind.push_back(wc[j].inverse());
  }

  // The canonical mesh (x_o), decimated if asked: the decimated mesh is then what the runtime poses.
  Vertices x = mesh_vertices(a.canonical);
  Triangles tris = mesh_triangles(a.canonical);
  if (r.max_vertices > 0 && r.max_vertices < static_cast<size_t>(x.rows())) {
    if (given) throw std::invalid_argument("export: precomputed runtime vertices with decimation");
    DecimationOptions d;
    d.target_vertices = r.max_vertices;
    decimate(x, tris, d);
    rep.decimated = true;
  }
  const size_t nv = static_cast<size_t>(x.rows());
  if (nf * 3 * nv > kMaxFrameValues)
    throw std::invalid_argument("export: " + std::to_string(nf) + " frames × " + std::to_string(nv) +
                                " vertices is more than the export holds (" +
                                std::to_string(kMaxFrameValues / 3) +
                                " vertex-frames); use --max-vertices or a shorter motion");
  e.vertices = x;
  e.triangles = tris;
  e.normals = unit_vertex_normals(x, tris);

  // Colours: pose-free, computed once (sRGB → linear for glTF's COLOR_0).
  e.colours = avatar_vertex_colours(a, x, rep.colour_source);
  for (Eigen::Index i = 0; i < e.colours.size(); ++i)
    e.colours.data()[i] = srgb_to_linear(e.colours.data()[i]);

  // The skin: the learned weights at x_c of the canonical pose, every influence (top 4 taken later).
  AvatarPoser poser(ctx, posing);
  PosingOptions wopt = posing;
  wopt.with_weights = true;
  AvatarPoser weigher(ctx, wopt);
  std::vector<float> xo(3 * nv);
  for (size_t v = 0; v < nv; ++v)
    for (int k = 0; k < 3; ++k)
      xo[3 * v + size_t(k)] = static_cast<float>(x(static_cast<Eigen::Index>(v), k));
  const PosedAvatar canon = weigher.pose(ctx, *a.model, xo, avatar_pose_condition(b.canonical_pose),
                                         b.relative_bones(b.canonical_pose));
  const size_t wj = canon.weights.size() / nv;
  if (wj != nj)
    throw std::invalid_argument("export: the skinning field has " + std::to_string(wj) +
                                " joints, the body " + std::to_string(nj));
  SkinningWeights full;
  for (size_t v = 0; v < nv; ++v) {
    for (size_t j = 0; j < nj; ++j) {
      const float w = canon.weights[v * nj + j];
      if (!std::isfinite(w))
        throw std::invalid_argument("export: the skinning weight of vertex " + std::to_string(v) +
                                    " is not finite");
      if (w <= 0.0f) continue;
      full.joints.push_back(static_cast<int32_t>(j));
      full.weights.push_back(w);
    }
    full.offsets.push_back(static_cast<uint32_t>(full.joints.size()));
  }

  // The runtime per frame.
  std::vector<Matrices4> worlds(nf);
  if (given) {
    if (runtime.size() != nf)
      throw std::invalid_argument("export: precomputed runtime vertices for another frame count");
    for (const auto& y : runtime)
      if (static_cast<size_t>(y.rows()) != nv)
        throw std::invalid_argument("export: precomputed runtime vertices of the wrong size");
    out.runtime = std::move(runtime);
  } else {
    out.runtime.resize(nf);
  }
  for (size_t f = 0; f < nf; ++f) {
    worlds[f] = avatar_joint_worlds(b, motion.frames[f]);
    if (given) continue;
    const PosedAvatar posed = poser.pose(ctx, *a.model, xo, avatar_pose_condition(motion.frames[f]),
                                         b.relative_bones(motion.frames[f]));
    rep.not_converged += posed.report.not_converged;
    rep.posing_seconds += posed.report.total_seconds;
    Vertices y(static_cast<Eigen::Index>(nv), 3);
    for (size_t v = 0; v < nv; ++v)
      for (int k = 0; k < 3; ++k) y(static_cast<Eigen::Index>(v), k) = posed.posed[3 * v + size_t(k)];
    out.runtime[f] = std::move(y);
  }
  const std::string anim_name =
      motion.source.empty() ? "motion" : std::filesystem::path(motion.source).stem().string();
  finish_skinned_export(out, full, worlds, anim_name, motion.fps > 0 ? motion.fps : r.fps, r.morph);
  rep.summary += "\ncolours: " + rep.colour_source;
  if (r.atlas.has_value()) {
    if (*r.atlas) add_avatar_atlas(ctx, a, out, r);
  } else if (rep.colour_source == "canonical_colors.ply") {
    // On by default, but not at any size: a mesh too fine for a mip-safe 8192² atlas keeps its
    // vertex colours only (the layout is checked before anything is changed).
    try {
      face_atlas_layout(static_cast<size_t>(out.glb.triangles.rows()), r.atlas_size > 0 ? r.atlas_size : 8192,
                        8);
      add_avatar_atlas(ctx, a, out, r);
    } catch (const std::invalid_argument& too_fine) {
      rep.summary += std::string("\natlas skipped (vertex colours only): ") + too_fine.what() +
                     "; --max-vertices makes one fit";
    }
  }
  if (!given)
    rep.summary +=
        "\nposing: " + std::to_string(rep.not_converged) + " vertex-frames did not converge (IDN⁻¹)";
  return out;
}

ExportReport export_avatar_glb(ocl::Context& ctx, const ExportRequest& r) {
  if (r.out.empty()) throw std::invalid_argument("export: no output path (--out)");
  LoadedAvatar a = load_avatar(ctx, r.body, true);
  AvatarMotionRequest mr;
  mr.file = r.motion;
  mr.up = r.motion_up;
  mr.own_poses = r.own_poses;
  mr.fallback_fps = r.fps;
  const AvatarMotion motion = load_avatar_motion(a, mr);
  BodyExport b = prepare_avatar_export(ctx, a, motion.motion, r);
  write_glb(r.out, b.glb);
  b.report.summary = motion.summary + "\n" + b.report.summary;
  return b.report;
}

void add_texture_atlas(BodyExport& out, int size,
                       const std::function<Eigen::Vector3d(size_t, const Eigen::Vector3d&)>& colour) {
  const auto start = std::chrono::steady_clock::now();
  SkinnedMeshExport& e = out.glb;
  const size_t nf = static_cast<size_t>(e.triangles.rows()), nv = e.vertex_count(), nk = e.morph_count();
  if (!colour && e.colours.rows() == 0)
    throw std::invalid_argument("atlas: the export has no vertex colours to bake");
  const TextureAtlasLayout layout = face_atlas_layout(nf, size > 0 ? size : face_atlas_auto_size(nf));

  // Bake from the unsplit mesh: face f's colour at b.
  const auto from_vertices = [&](size_t f, const Eigen::Vector3d& b) {
    Eigen::Vector3d c = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k)
      c += b[k] * e.colours.row(e.triangles(static_cast<Eigen::Index>(f), k)).leftCols<3>().transpose();
    for (int k = 0; k < 3; ++k) c[k] = linear_to_srgb(c[k]);
    return c;
  };
  e.base_colour.width = e.base_colour.height = layout.size;
  e.base_colour.rgb = colour ? bake_face_atlas(layout, colour) : bake_face_atlas(layout, from_vertices);

  // The corner split: new vertex 3f + k takes original triangles(f, k).
  std::vector<Eigen::Index> src(3 * nf);
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) src[3 * f + size_t(k)] = e.triangles(static_cast<Eigen::Index>(f), k);
  const auto n3 = static_cast<Eigen::Index>(3 * nf);
  auto rows = [&](const auto& m) {
    std::decay_t<decltype(m)> r(n3, m.cols());
    for (Eigen::Index i = 0; i < n3; ++i) r.row(i) = m.row(src[static_cast<size_t>(i)]);
    return r;
  };
  e.vertices = rows(e.vertices);
  if (e.normals.rows()) e.normals = rows(e.normals);
  e.colours.resize(0, 3);  // the atlas is the base colour; COLOR_0 would multiply it
  e.skin_joints = rows(e.skin_joints);
  e.skin_weights = rows(e.skin_weights);
  if (nk) {
    Eigen::MatrixXd t(3 * n3, static_cast<Eigen::Index>(nk));
    for (Eigen::Index i = 0; i < n3; ++i)
      t.middleRows(3 * i, 3) = e.morph_targets.middleRows(3 * src[static_cast<size_t>(i)], 3);
    e.morph_targets = std::move(t);
  }
  for (auto& y : out.runtime)
    if (static_cast<size_t>(y.rows()) == nv) y = rows(y);
  e.uvs.resize(n3, 2);
  for (size_t f = 0; f < nf; ++f)
    for (int k = 0; k < 3; ++k) {
      e.uvs.row(static_cast<Eigen::Index>(3 * f) + k) = layout.uv(f, k).transpose();
      e.triangles(static_cast<Eigen::Index>(f), k) = static_cast<int>(3 * f) + k;
    }

  ExportReport& rep = out.report;
  rep.vertices = e.vertex_count();
  rep.atlas_size = layout.size;
  rep.atlas_cell = layout.cell;
  rep.atlas_vertices = e.vertex_count();
  rep.atlas_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::ostringstream s;
  s << "\natlas: " << layout.size << "×" << layout.size << " texels, " << layout.cell
    << "-texel cells (padding " << layout.padding << "), " << nv << " → " << e.vertex_count()
    << " vertices (one per face corner), baked in " << rep.atlas_seconds << " s";
  rep.summary += s.str();
}

int auto_lattice_order(const Vertices& x, const Triangles& t, const Vertices& source_vertices,
                       const Triangles& source_triangles, int leg_texels) {
  auto mean_edge = [](const Vertices& v, const Triangles& f) {
    double sum = 0;
    for (Eigen::Index i = 0; i < f.rows(); ++i)
      for (int k = 0; k < 3; ++k) sum += (v.row(f(i, k)) - v.row(f(i, (k + 1) % 3))).norm();
    return f.rows() ? sum / (3.0 * static_cast<double>(f.rows())) : 0.0;
  };
  const double ours = mean_edge(x, t), theirs = mean_edge(source_vertices, source_triangles);
  const double ratio = theirs > 0 ? ours / theirs : 1.0;
  // Not coarser than the source: its own vertices carry the colours (order 1 is exact on itself).
  if (!(ratio > 1.1)) return 1;
  const int order = std::clamp(static_cast<int>(std::ceil(2.0 * ratio)), 2, 8);
  return std::max(1, std::min(order, leg_texels / 4));
}

SurfacePoints place_on_surface(const Vertices& points, const TriangleTree& tree, const Vertices& normals) {
  const Vertices& sv = tree.vertices();
  const Triangles& st = tree.triangles();
  if (normals.rows() != sv.rows())
    throw std::invalid_argument("place_on_surface: the mesh has " + std::to_string(sv.rows()) +
                                " vertices and " + std::to_string(normals.rows()) + " normals");
  const ClosestHits hits = tree.closest(points);
  const size_t np = static_cast<size_t>(points.rows());
  SurfacePoints out;
  out.positions.resize(3 * np);
  out.normals.resize(3 * np);
  out.faces.resize(np);
  out.barycentrics.resize(3 * np);
  for (size_t i = 0; i < np; ++i) {
    const Eigen::Index f = hits.triangle[i];
    const Eigen::Vector3d q = hits.point.row(static_cast<Eigen::Index>(i)).transpose();
    const Eigen::Vector3d a = sv.row(st(f, 0)).transpose(), b = sv.row(st(f, 1)).transpose(),
                          c = sv.row(st(f, 2)).transpose();
    // The closest point's barycentrics in its triangle (a degenerate one: its first corner).
    const Eigen::Vector3d e0 = b - a, e1 = c - a, d = q - a;
    const double d00 = e0.dot(e0), d01 = e0.dot(e1), d11 = e1.dot(e1), den = d00 * d11 - d01 * d01;
    double w1 = 0, w2 = 0;
    if (den > 1e-30) {
      w1 = std::clamp((d11 * e0.dot(d) - d01 * e1.dot(d)) / den, 0.0, 1.0);
      w2 = std::clamp((d00 * e1.dot(d) - d01 * e0.dot(d)) / den, 0.0, 1.0 - w1);
    }
    const double w[3] = {1.0 - w1 - w2, w1, w2};
    Eigen::Vector3d n = Eigen::Vector3d::Zero();
    for (int k = 0; k < 3; ++k) n += w[k] * normals.row(st(f, k)).transpose();
    if (n.norm() > 1e-12)
      n.normalize();
    else
      n = e0.cross(e1).normalized();
    if (!n.allFinite()) n = Eigen::Vector3d(0, 0, 1);
    out.faces[i] = static_cast<int>(f);
    for (int k = 0; k < 3; ++k) {
      out.positions[3 * i + size_t(k)] = static_cast<float>(q[k]);
      out.normals[3 * i + size_t(k)] = static_cast<float>(n[k]);
      out.barycentrics[3 * i + size_t(k)] = w[k];
    }
  }
  return out;
}

std::vector<float> blend_vertex_colours(const SurfacePoints& p, const Triangles& t,
                                        const Eigen::MatrixXd& colours) {
  std::vector<float> out(3 * p.size());
  for (size_t i = 0; i < p.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      double v = 0;
      for (int k = 0; k < 3; ++k) v += p.barycentrics[3 * i + size_t(k)] * colours(t(p.faces[i], k), c);
      out[3 * i + size_t(c)] = static_cast<float>(v);
    }
  return out;
}

LatticeColours sample_lattice_colours(const Vertices& x, const Triangles& t, const TriangleTree& source,
                                      const Vertices& source_normals, int order,
                                      const SurfaceColourFunction& colours) {
  const auto start = std::chrono::steady_clock::now();
  LatticeColours out;
  out.lattice = face_lattice(t, static_cast<size_t>(x.rows()), order);
  const SurfacePoints p = place_on_surface(lattice_positions(out.lattice, x, t), source, source_normals);
  out.colours = colours(p);
  if (out.colours.size() != 3 * p.size())
    throw std::invalid_argument("lattice colours: the colour function returned " +
                                std::to_string(out.colours.size()) + " values for " +
                                std::to_string(p.size()) + " points");
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace ctrlavatar::geometry
