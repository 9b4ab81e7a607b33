#include "host/stages/synth.hpp"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>

#include "geometry/body/builtin_body.hpp"
#include "geometry/body/builtin_skeleton.hpp"
#include "geometry/body/gltf_skin.hpp"
#include "geometry/body/joint_map.hpp"
#include "geometry/body/kinematics.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "render/preview.hpp"
#include "geometry/body/retarget.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/mesh/mesh_distance.hpp"
#include "geometry/mesh/winding_number.hpp"
#include "host/base/atomic_file.hpp"
#include "render/contact_sheet.hpp"
#include "geometry/synth/synth_motion.hpp"

namespace ctrlavatar {

namespace fs = std::filesystem;
using geometry::distance_to_mesh;
using geometry::Matrices4;
using geometry::Triangles;
using geometry::Vertices;
using nlohmann::json;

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

Matrices4 SynthBody::joint_world(const geometry::SmplxPose& pose) const {
  geometry::SmplxPoseOptions o;
  o.flat_hand_mean = true;  // hands are written as full axis-angle from a flat hand
  const geometry::SkeletonPose sp =
      smplx ? geometry::smplx_skeleton_pose(*smplx, rig, pose, o) : geometry::smplx_pose_to_rig(skeleton, pose, rig, joint_map, o);
  Matrices4 world = geometry::forward_kinematics(rig, geometry::local_matrices(rig, sp));
  for (auto& w : world) w = sp.world * w;
  return world;
}

namespace {

// The rig re-rested at the retargeted SMPL-X zero pose (see SynthBody).
void rest_at_smplx_zero_pose(SynthBody& b) {
  geometry::SmplxPoseOptions o;
  o.flat_hand_mean = true;
  const geometry::SkeletonPose sp = geometry::smplx_pose_to_rig(b.skeleton, geometry::SmplxPose{}, b.rig, b.joint_map, o);
  const Matrices4 locals = geometry::local_matrices(b.rig, sp);
  const Matrices4 world = b.joint_world(geometry::SmplxPose{});
  b.body = b.rig;
  b.body.template_vertices = geometry::linear_blend_skinning(b.rig, b.rig.template_vertices, geometry::skinning_transforms(b.rig, world));
  for (size_t j = 0; j < b.body.joint_count(); ++j) {
    auto& jt = b.body.joints[j];
    const Eigen::Matrix3d m = locals[j].topLeftCorner<3, 3>();
    jt.rest.translation = locals[j].topRightCorner<3, 1>();
    jt.rest.scale = m.colwise().norm().transpose();
    jt.rest.rotation = Eigen::Quaterniond(Eigen::Matrix3d(m.array().rowwise() / jt.rest.scale.transpose().array())).normalized();
    jt.inverse_bind = world[j].inverse();
  }
}

}  // namespace

SynthBody load_synth_body(const fs::path& path, const fs::path& joint_map) {
  SynthBody b;
  const std::string ext = path.extension().string();
  if (path.empty() || path == "builtin") {
    static const auto builtin = std::make_shared<const geometry::SmplxModel>(geometry::builtin_body());
    b.body = builtin->body;
    b.rig = builtin->body;
    b.skeleton = *builtin;
    b.smplx = builtin;
    b.ref.type = "builtin";
    return b;
  }
  if (!fs::exists(path)) throw geometry::LoadError(path.string(), "", "the body file does not exist");
  b.file = path;
  if (ext == ".npz") {
    auto model = std::make_shared<geometry::SmplxModel>(geometry::load_smplx(path));
    b.body = model->body;
    b.rig = model->body;
    b.skeleton = *model;
    b.smplx = model;
    b.ref.type = "smplx";
    const std::string stem = path.stem().string();
    std::string lower;
    for (char c : stem) lower += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    b.ref.gender = lower.find("female") != std::string::npos ? "female" : lower.find("male") != std::string::npos ? "male" : "neutral";
  } else if (ext == ".glb" || ext == ".gltf") {
    b.rig = geometry::load_gltf_skin(path).body;
    b.ref.type = "gltf";
    b.joint_map_file = joint_map;
    if (b.joint_map_file.empty()) {
      const fs::path beside = path.parent_path() / (path.stem().string() + ".joints.json");
      if (!fs::exists(beside))
        throw std::invalid_argument("a glTF body needs a SMPL-X joint map (--map), and there is no " + beside.string());
      b.joint_map_file = beside;
    }
    b.joint_map = geometry::read_smplx_joint_map(b.joint_map_file);
    b.ref.joint_map = "models/" + b.joint_map_file.filename().string();
    b.skeleton = geometry::builtin_smplx_skeleton();
    rest_at_smplx_zero_pose(b);
  } else {
    throw geometry::LoadError(path.string(), "", "unknown body file type '" + ext + "' (expected .npz, .glb or .gltf)");
  }
  b.ref.path = "models/" + path.filename().string();
  return b;
}

// ---- the synthesizer ----

namespace {

// The mean edge length of the garment layers' faces (or the skin's).
double mean_edge(const geometry::ClothedSurface& s, bool garments) {
  double sum = 0;
  size_t n = 0;
  for (Eigen::Index f = 0; f < s.triangles.rows(); ++f) {
    if ((s.layer[static_cast<size_t>(s.triangles(f, 0))] != 0) != garments) continue;
    for (int k = 0; k < 3; ++k) sum += (s.canonical.row(s.triangles(f, k)) - s.canonical.row(s.triangles(f, (k + 1) % 3))).norm();
    n += 3;
  }
  return n ? sum / static_cast<double>(n) : 0.0;
}

}  // namespace

SubjectSynthesizer::SubjectSynthesizer(const SynthBody& body, std::vector<geometry::GarmentLayer> garments, const SynthPreset& density,
                                       uint64_t seed)
    : body_(body), regions_(geometry::body_regions(body.body, body.joint_map)), garments_(std::move(garments)) {
  const auto& model = body.body;
  if (garments_.empty()) {
    garments_.push_back(geometry::make_procedural_garment(model, regions_, geometry::GarmentKind::Trousers));
    garments_.push_back(geometry::make_procedural_garment(model, regions_, geometry::GarmentKind::LongSleeveTop));
  }
  surface_ = geometry::assemble_clothed_surface(model, garments_);
  const double unit = 1.0 / model.metres_per_unit;
  for (int i = 0; i < 2 && mean_edge(surface_, true) > density.garment_edge * unit; ++i) surface_ = geometry::subdivide(surface_, true);
  for (int i = 0; i < 2 && mean_edge(surface_, false) > density.skin_edge * unit; ++i) surface_ = geometry::subdivide(surface_);
  weights_ = geometry::anchored_weights(surface_, model.weights);
  geometry::FoldSettings fs;
  uint64_t st = seed * 0x9E3779B97F4A7C15ull + 7;
  fs.phase = static_cast<double>((st ^ (st >> 29)) % 6283) / 1000.0;
  folds_ = std::make_unique<geometry::PoseDependentFolds>(regions_, surface_.canonical, surface_.triangles, weights_, surface_.layer, fs);
  texture_ = std::make_unique<geometry::SyntheticTexture>(model, regions_, geometry::TextureStyle::from_seed(seed));
  surface_regions_ = geometry::surface_regions(surface_, regions_, weights_);
  colours_ = geometry::vertex_colours(*texture_, surface_.canonical, geometry::vertex_normals(surface_.canonical, surface_.triangles),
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
    const Eigen::VectorXd c = pose.expression.head(std::min<Eigen::Index>(pose.expression.size(), static_cast<Eigen::Index>(model.expression.count())));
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
  f.joint_world = body_.joint_world(pose);
  const Matrices4 t = geometry::skinning_transforms(model, f.joint_world);
  const Vertices expr = expression_offsets(pose);
  f.posed_body = geometry::skin_with(model.template_vertices + expr, model.weights, t);
  f.lbs = geometry::skin_with(surface_.canonical, weights_, t);
  const Vertices with_face = geometry::skin_with(surface_.canonical + geometry::anchored_values(surface_, expr), weights_, t);
  const Vertices normals = geometry::vertex_normals(with_face, surface_.triangles);
  const std::vector<double> m = folds_->displacement(f.joint_world, with_face, normals);
  f.scan = with_face;
  for (Eigen::Index v = 0; v < f.scan.rows(); ++v) f.scan.row(v) += m[static_cast<size_t>(v)] * normals.row(v);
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
      if (s.layer[static_cast<size_t>(v)] != 0 && (frame.lbs.row(v).transpose() - c).norm() < radius) pick.push_back(v);
    Vertices pts(static_cast<Eigen::Index>(pick.size()), 3);
    for (size_t i = 0; i < pick.size(); ++i) pts.row(static_cast<Eigen::Index>(i)) = frame.scan.row(pick[i]);
    std::vector<int> near;
    for (Eigen::Index f = 0; f < s.triangles.rows(); ++f)
      if ((frame.lbs.row(s.triangles(f, 0)).transpose() - c).norm() < radius + cap) near.push_back(static_cast<int>(f));
    Triangles tris(static_cast<Eigen::Index>(near.size()), 3);
    for (size_t i = 0; i < near.size(); ++i) tris.row(static_cast<Eigen::Index>(i)) = s.triangles.row(near[i]);
    const auto d = distance_to_mesh(pts, frame.lbs, tris, cap);
    out.push_back(d.empty() ? 0.0 : *std::max_element(d.begin(), d.end()));
  }
  return out;
}

InsideMeasure garment_inside_fraction(ocl::Context& ctx, const SubjectSynthesizer& synth, const SynthFrame& frame) {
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

// ---- writing ----

namespace {

void append(std::string& out, const char* fmt, ...) __attribute__((format(printf, 2, 3)));
void append(std::string& out, const char* fmt, ...) {
  char buf[256];
  va_list ap;
  va_start(ap, fmt);
  const int n = std::vsnprintf(buf, sizeof buf, fmt, ap);
  va_end(ap);
  out.append(buf, static_cast<size_t>(std::max(0, std::min(n, static_cast<int>(sizeof buf) - 1))));
}

// A scan as binary PLY: welded (one vertex per canonical vertex, so connectivity survives the
// round trip), with posed normals and vertex colours. ~6× smaller than the textured OBJ; the
// atlas lives with the canonical ground truth, whose vertices and faces the scans share.
std::string scan_ply(const Vertices& v, const std::vector<uint8_t>& colours, const Triangles& t) {
  geometry::TriangleMesh m;
  const Vertices n = geometry::vertex_normals(v, t);
  m.positions.resize(static_cast<size_t>(v.size()));
  m.normals.resize(static_cast<size_t>(v.size()));
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int c = 0; c < 3; ++c) {
      m.positions[static_cast<size_t>(3 * i + c)] = static_cast<float>(v(i, c));
      m.normals[static_cast<size_t>(3 * i + c)] = static_cast<float>(n(i, c));
    }
  m.colors = colours;
  m.triangles.resize(static_cast<size_t>(t.size()));
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    for (int c = 0; c < 3; ++c) m.triangles[static_cast<size_t>(3 * f + c)] = static_cast<uint32_t>(t(f, c));
  return geometry::ply_bytes(m);
}

// The canonical ground truth as OBJ with `v x y z r g b` colours and one texture coordinate per face
// corner (the pair atlas), for tools that want the texture.
std::string scan_obj(const Vertices& v, const std::vector<uint8_t>& colours, const Triangles& t, const std::vector<float>& uv,
                     const std::string& mtl, const std::string& comment) {
  std::string s;
  s.reserve(static_cast<size_t>(v.rows()) * 60 + static_cast<size_t>(t.rows()) * 110);
  s += "# " + comment + "\nmtllib " + mtl + "\nusemtl synth\n";
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const auto c = static_cast<size_t>(3 * i);
    append(s, "v %.6f %.6f %.6f %.4f %.4f %.4f\n", v(i, 0), v(i, 1), v(i, 2), colours[c] / 255.0, colours[c + 1] / 255.0, colours[c + 2] / 255.0);
  }
  for (size_t k = 0; k + 1 < uv.size(); k += 2) append(s, "vt %.6f %.6f\n", uv[k], uv[k + 1]);
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    append(s, "f %d/%lld %d/%lld %d/%lld\n", t(f, 0) + 1, 3LL * f + 1, t(f, 1) + 1, 3LL * f + 2, t(f, 2) + 1, 3LL * f + 3);
  return s;
}

json vec(const Eigen::VectorXd& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v[i]);
  return a;
}

json pose_json(const geometry::SmplxPose& p) {
  json j;
  j["global_orient"] = vec(p.global_orient);
  j["transl"] = vec(p.transl);
  json body = json::array();
  for (int r = 0; r < 21; ++r)
    for (int c = 0; c < 3; ++c) body.push_back(p.body(r, c));
  j["body_pose"] = body;
  j["jaw_pose"] = vec(p.jaw);
  j["leye_pose"] = vec(p.left_eye);
  j["reye_pose"] = vec(p.right_eye);
  j["left_hand_pose"] = vec(p.left_hand);
  j["right_hand_pose"] = vec(p.right_hand);
  j["expression"] = vec(p.expression.size() ? p.expression : Eigen::VectorXd::Zero(10));
  j["betas"] = vec(p.betas.size() ? p.betas : Eigen::VectorXd::Zero(10));
  return j;
}

// Removes the temporary folder unless released.
struct TempFolder {
  fs::path path;
  bool keep = false;
  ~TempFolder() {
    std::error_code ec;
    if (!keep && !path.empty()) fs::remove_all(path, ec);
  }
};

double mm(double model_units, const geometry::BodyModel& b) { return 1000.0 * model_units * b.metres_per_unit; }

}  // namespace

SynthReport synthesize(const SynthRequest& req, ocl::Context* ctx, std::ostream& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const SynthPreset preset = synth_preset(req.preset);
  if (req.out.empty()) throw std::invalid_argument("synth: no output folder");
  const fs::path out = fs::absolute(req.out).lexically_normal();
  if (fs::exists(out) && !req.overwrite) throw std::invalid_argument(out.string() + " exists (use --overwrite to replace it)");

  const SynthBody body = load_synth_body(req.body, req.joint_map);
  const auto& model = body.body;
  progress << "synth: body " << model.name << " (" << model.vertex_count() << " vertices, " << model.joint_count() << " joints)" << std::endl;
  std::vector<geometry::GarmentLayer> garments;
  for (const auto& g : req.garments) garments.push_back(geometry::read_garment_binding(g));
  const SubjectSynthesizer synth(body, garments, preset, req.seed);
  const auto& surface = synth.surface();
  progress << "synth: garments";
  for (const auto& g : synth.garments()) progress << ' ' << g.name << " (" << g.vertex_count() << " vertices)";
  char edges[96];
  std::snprintf(edges, sizeof edges, " (mean edge: garments %.1f mm, skin %.1f mm)", 1000 * model.metres_per_unit * mean_edge(surface, true),
                1000 * model.metres_per_unit * mean_edge(surface, false));
  progress << "; clothed surface " << surface.vertex_count() << " vertices, " << surface.triangles.rows() << " faces" << edges
           << "; expression: " << synth.expression_source() << std::endl;

  const size_t frame_count = req.frames > 0 ? req.frames : preset.frames;
  geometry::SmplxMotion motion = req.motion.empty() ? builtin_motion(frame_count, req.seed, body.skeleton)
                                                    : pick_frames(load_motion(req.motion, req.motion_up, body.skeleton), frame_count);
  if (motion.frames.empty()) throw geometry::LoadError(req.motion.string(), "frames", "the motion has no frames");
  progress << "synth: motion " << (req.motion.empty() ? motion.source : req.motion.filename().string()) << ", " << motion.frames.size()
           << " frames" << std::endl;

  TempFolder tmp;
  tmp.path = out.parent_path() / ("." + out.filename().string() + ".tmp-" + std::to_string(::getpid()));
  fs::remove_all(tmp.path);
  for (const char* d : {"scans", "poses", "ground_truth", "models"}) fs::create_directories(tmp.path / d);

  // Texture: the pair atlas shared by every scan (same faces, same corners).
  const Vertices canonical_normals = geometry::vertex_normals(surface.canonical, surface.triangles);
  const geometry::UvAtlas atlas = geometry::bake_pair_atlas(synth.texture(), surface.canonical, canonical_normals, surface.triangles,
                                                            synth.surface_regions(), preset.atlas_cell);
  geometry::PreviewImage atlas_img;
  atlas_img.width = atlas.width;
  atlas_img.height = atlas.height;
  atlas_img.rgb = atlas.rgb;
  geometry::write_png(atlas_img, tmp.path / "ground_truth" / "atlas.png");
  progress << "synth: texture atlas " << atlas.width << "x" << atlas.height << " (" << preset.atlas_cell << " px per face pair)" << std::endl;

  Subject subject;
  subject.up_axis = "y";
  subject.body = body.ref;
  subject.betas.assign(10, 0.0);
  SynthReport report;
  report.vertices = surface.vertex_count();
  report.triangles = static_cast<size_t>(surface.triangles.rows());
  std::vector<SheetTile> tiles;
  tiles.push_back({surface.canonical, surface.triangles, synth.colours()});
  json per_frame = json::array();
  for (size_t i = 0; i < motion.frames.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "f%04zu", i);
    const SynthFrame f = synth.pose(motion.frames[i]);
    SynthFrameStats st;
    st.name = name;
    st.bends = f.bends;
    for (double d : lbs_unexplained_near_hinges(synth, f)) st.lbs_unexplained_mm.push_back(mm(d, model));
    st.max_displacement_mm = mm((f.scan - f.lbs).rowwise().norm().maxCoeff(), model);
    if (ctx) {
      const InsideMeasure in = garment_inside_fraction(*ctx, synth, f);
      st.inside_fraction = in.garment;
      st.body_overlap = in.body_overlap;
    }
    write_file_atomically(tmp.path / "scans" / (st.name + ".ply"), scan_ply(f.scan, synth.colours(), surface.triangles));
    write_file_atomically(tmp.path / "poses" / (st.name + ".json"), pose_json(motion.frames[i]).dump(1) + "\n");
    subject.frames.push_back({st.name, "scans/" + st.name + ".ply", "poses/" + st.name + ".json"});
    ((i % 4 == 3) ? subject.test : subject.train).push_back(st.name);
    tiles.push_back({f.scan, surface.triangles, synth.colours()});

    json fj;
    fj["name"] = st.name;
    double elbow = 0, knee = 0, worst = 0;
    json bends, resid;
    for (size_t h = 0; h < st.bends.size(); ++h) {
      bends[st.bends[h].name] = st.bends[h].radians;
      resid[st.bends[h].name] = st.lbs_unexplained_mm[h];
      if (st.bends[h].name.find("elbow") != std::string::npos) elbow = std::max(elbow, st.bends[h].radians);
      if (st.bends[h].name.find("knee") != std::string::npos) knee = std::max(knee, st.bends[h].radians);
      worst = std::max(worst, st.lbs_unexplained_mm[h]);
    }
    fj["bend_radians"] = bends;
    fj["lbs_unexplained_mm_near_joint"] = resid;
    fj["max_displacement_mm"] = st.max_displacement_mm;
    if (ctx) {
      fj["garment_inside_fraction"] = st.inside_fraction;
      fj["body_self_overlap_fraction"] = st.body_overlap;
    }
    per_frame.push_back(fj);
    char line[256];
    std::snprintf(line, sizeof line, "synth: frame %zu/%zu %s: elbow %.0f°, knee %.0f°, LBS-unexplained up to %.1f mm", i + 1,
                  motion.frames.size(), name, elbow * 57.29578, knee * 57.29578, worst);
    progress << line;
    if (ctx) {
      std::snprintf(line, sizeof line, ", garment inside body %.2f%% (body inside itself %.2f%%)", 100 * st.inside_fraction,
                    100 * st.body_overlap);
      progress << line;
    }
    progress << '\n' << std::flush;
    report.frames.push_back(std::move(st));
  }

  // Ground truth: the canonical clothed surface with the same colours, faces and atlas.
  write_file_atomically(tmp.path / "ground_truth" / "canonical.ply", scan_ply(surface.canonical, synth.colours(), surface.triangles));
  write_file_atomically(tmp.path / "ground_truth" / "canonical.mtl", "newmtl synth\nKd 1 1 1\nmap_Kd atlas.png\n");
  write_file_atomically(tmp.path / "ground_truth" / "canonical.obj",
                        scan_obj(surface.canonical, synth.colours(), surface.triangles, atlas.corner_uv, "canonical.mtl",
                                 "ctrlavatar synth ground truth: the canonical clothed surface (rest pose, neutral face, no folds)"));
  json gt;
  gt["format"] = "ctrlavatar-synth";
  gt["version"] = 1;
  gt["preset"] = preset.name;
  gt["seed"] = req.seed;
  gt["body"] = {{"name", model.name}, {"type", body.ref.type}, {"file", body.file.filename().string()}};
  if (!body.joint_map_file.empty()) gt["body"]["joint_map"] = "models/" + body.joint_map_file.filename().string();
  gt["motion"] = req.motion.empty() ? motion.source : req.motion.filename().string();
  json layers = json::array();
  for (size_t l = 0; l < surface.layer_names.size(); ++l) {
    const auto n = static_cast<size_t>(std::count(surface.layer.begin(), surface.layer.end(), static_cast<uint8_t>(l)));
    layers.push_back({{"name", surface.layer_names[l]}, {"vertices", n}});
  }
  gt["canonical"] = {{"mesh", "ground_truth/canonical.obj"}, {"welded_mesh", "ground_truth/canonical.ply"}, {"vertices", surface.vertex_count()}, {"faces", surface.triangles.rows()},
                     {"layers", layers}, {"expression", synth.expression_source()},
                     {"atlas", {{"image", "ground_truth/atlas.png"}, {"layout", "triangle pairs"}, {"cell_pixels", atlas.cell}}}};
  gt["frames"] = per_frame;
  write_file_atomically(tmp.path / "ground_truth" / "synth.json", gt.dump(1) + "\n");
  // Which layer each canonical (and scan) vertex belongs to, in vertex order.
  json layer_of = {{"layer_names", surface.layer_names}, {"layer", surface.layer}};
  write_file_atomically(tmp.path / "ground_truth" / "canonical_layers.json", layer_of.dump() + "\n");

  if (!body.file.empty()) fs::copy_file(body.file, tmp.path / body.ref.path);
  if (!body.joint_map_file.empty()) fs::copy_file(body.joint_map_file, tmp.path / "models" / body.joint_map_file.filename());
  write_subject(tmp.path, subject);

  SheetLayout layout;
  layout.tile_width = preset.tile_width;
  layout.tile_height = preset.tile_height;
  layout.columns = std::min<int>(6, static_cast<int>(tiles.size()));
  layout.up = synth.regions().up;
  layout.front = synth.regions().front;
  layout.left = synth.regions().left;
  geometry::write_png(contact_sheet(tiles, layout), tmp.path / "contact_sheet.png");

  if (fs::exists(out)) fs::remove_all(out);
  fs::rename(tmp.path, out);
  tmp.keep = true;
  report.out = out;
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  char line[160];
  std::snprintf(line, sizeof line, "synth: wrote %s (%zu frames) in %.1f s\n", out.string().c_str(), motion.frames.size(), report.seconds);
  progress << line;
  return report;
}

}  // namespace ctrlavatar
