#include "host/stages/synth.hpp"

#include <nlohmann/json.hpp>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <stdexcept>

#include "geometry/body/kinematics.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/synth/garment_binding_io.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "host/base/atomic_file.hpp"
#include "render/contact_sheet.hpp"

namespace ctrlavatar {

namespace fs = std::filesystem;
using geometry::Matrices4;
using geometry::Triangles;
using geometry::Vertices;
using nlohmann::json;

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
std::string scan_obj(const Vertices& v, const std::vector<uint8_t>& colours, const Triangles& t,
                     const std::vector<float>& uv, const std::string& mtl, const std::string& comment) {
  std::string s;
  s.reserve(static_cast<size_t>(v.rows()) * 60 + static_cast<size_t>(t.rows()) * 110);
  s += "# " + comment + "\nmtllib " + mtl + "\nusemtl synth\n";
  for (Eigen::Index i = 0; i < v.rows(); ++i) {
    const auto c = static_cast<size_t>(3 * i);
    append(s, "v %.6f %.6f %.6f %.4f %.4f %.4f\n", v(i, 0), v(i, 1), v(i, 2), colours[c] / 255.0,
           colours[c + 1] / 255.0, colours[c + 2] / 255.0);
  }
  for (size_t k = 0; k + 1 < uv.size(); k += 2) append(s, "vt %.6f %.6f\n", uv[k], uv[k + 1]);
  for (Eigen::Index f = 0; f < t.rows(); ++f)
    append(s, "f %d/%lld %d/%lld %d/%lld\n", t(f, 0) + 1, 3LL * f + 1, t(f, 1) + 1, 3LL * f + 2, t(f, 2) + 1,
           3LL * f + 3);
  return s;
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

double mm(double model_units, const geometry::BodyModel& b) {
  return 1000.0 * model_units * b.metres_per_unit;
}

}  // namespace

SynthReport synthesize(const SynthRequest& req, ocl::Context* ctx, std::ostream& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  const SynthPreset preset = synth_preset(req.preset);
  if (req.out.empty()) throw std::invalid_argument("synth: no output folder");
  const fs::path out = fs::absolute(req.out).lexically_normal();
  if (fs::exists(out) && !req.overwrite)
    throw std::invalid_argument(out.string() + " exists (use --overwrite to replace it)");

  const SynthBody body = load_synth_body(req.body, req.joint_map);
  const auto& model = body.body;
  progress << "synth: body " << model.name << " (" << model.vertex_count() << " vertices, "
           << model.joint_count() << " joints)" << std::endl;
  std::vector<geometry::GarmentLayer> garments;
  for (const auto& g : req.garments) garments.push_back(geometry::read_garment_binding(g));
  const SubjectSynthesizer synth(body, garments, preset, req.seed);
  const auto& surface = synth.surface();
  progress << "synth: garments";
  for (const auto& g : synth.garments())
    progress << ' ' << g.name << " (" << g.vertex_count() << " vertices)";
  char edges[96];
  std::snprintf(edges, sizeof edges, " (mean edge: garments %.1f mm, skin %.1f mm)",
                1000 * model.metres_per_unit * mean_edge(surface, true),
                1000 * model.metres_per_unit * mean_edge(surface, false));
  progress << "; clothed surface " << surface.vertex_count() << " vertices, " << surface.triangles.rows()
           << " faces" << edges << "; expression: " << synth.expression_source() << std::endl;

  const size_t frame_count = req.frames > 0 ? req.frames : preset.frames;
  geometry::SmplxMotion motion =
      req.motion.empty() ? builtin_motion(frame_count, req.seed, body.skeleton)
                         : pick_frames(load_motion(req.motion, req.motion_up, body.skeleton), frame_count);
  if (motion.frames.empty())
    throw geometry::LoadError(req.motion.string(), "frames", "the motion has no frames");
  // The motion is made on the SMPL-X skeleton; the subject's poses are the body's own (a glTF rig's
  // transl in its metres: scaled once here, then posed unscaled).
  for (auto& p : motion.frames) p = body.subject_pose(p);
  progress << "synth: motion " << (req.motion.empty() ? motion.source : req.motion.filename().string())
           << ", " << motion.frames.size() << " frames" << std::endl;

  TempFolder tmp;
  tmp.path = out.parent_path() / ("." + out.filename().string() + ".tmp-" + std::to_string(::getpid()));
  fs::remove_all(tmp.path);
  for (const char* d : {"scans", "poses", "ground_truth", "models"}) fs::create_directories(tmp.path / d);

  // Texture: the pair atlas shared by every scan (same faces, same corners).
  const Vertices canonical_normals = geometry::vertex_normals(surface.canonical, surface.triangles);
  const geometry::UvAtlas atlas =
      geometry::bake_pair_atlas(synth.texture(), surface.canonical, canonical_normals, surface.triangles,
                                synth.surface_regions(), preset.atlas_cell);
  geometry::PreviewImage atlas_img;
  atlas_img.width = atlas.width;
  atlas_img.height = atlas.height;
  atlas_img.rgb = atlas.rgb;
  geometry::write_png(atlas_img, tmp.path / "ground_truth" / "atlas.png");
  progress << "synth: texture atlas " << atlas.width << "x" << atlas.height << " (" << preset.atlas_cell
           << " px per face pair)" << std::endl;

  Subject subject;
  subject.up_axis = "y";
  subject.body = body.ref;
  subject.betas.assign(body.body.shape.count(), 0.0);  // what the body has (a glTF rig: its morph targets)
  SynthReport report;
  report.vertices = surface.vertex_count();
  report.triangles = static_cast<size_t>(surface.triangles.rows());
  std::vector<SheetTile> tiles;
  const Vertices& ground_truth = synth.zero_pose_surface();  // SMPL-X's zero pose
  tiles.push_back({ground_truth, surface.triangles, synth.colours()});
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
    write_file_atomically(tmp.path / "scans" / (st.name + ".ply"),
                          scan_ply(f.scan, synth.colours(), surface.triangles));
    write_file_atomically(tmp.path / "poses" / (st.name + ".json"),
                          geometry::smplx_pose_to_json(motion.frames[i]).dump(1) + "\n");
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
    std::snprintf(line, sizeof line,
                  "synth: frame %zu/%zu %s: elbow %.0f°, knee %.0f°, LBS-unexplained up to %.1f mm", i + 1,
                  motion.frames.size(), name, elbow * 57.29578, knee * 57.29578, worst);
    progress << line;
    if (ctx) {
      std::snprintf(line, sizeof line, ", garment inside body %.2f%% (body inside itself %.2f%%)",
                    100 * st.inside_fraction, 100 * st.body_overlap);
      progress << line;
    }
    progress << '\n' << std::flush;
    report.frames.push_back(std::move(st));
  }

  // Ground truth: the canonical clothed surface with the same colours, faces and atlas.
  write_file_atomically(tmp.path / "ground_truth" / "canonical.ply",
                        scan_ply(ground_truth, synth.colours(), surface.triangles));
  // A rig whose rest is not the zero pose: the surface at the rig's own rest too, from which every
  // scan (and the zero-pose ground truth) is posed by LBS.
  const bool rig_rest = !body.rest_is_zero_pose();
  if (rig_rest)
    write_file_atomically(tmp.path / "ground_truth" / "rig_rest.ply",
                          scan_ply(surface.canonical, synth.colours(), surface.triangles));
  write_file_atomically(tmp.path / "ground_truth" / "canonical.mtl",
                        "newmtl synth\nKd 1 1 1\nmap_Kd atlas.png\n");
  write_file_atomically(
      tmp.path / "ground_truth" / "canonical.obj",
      scan_obj(ground_truth, synth.colours(), surface.triangles, atlas.corner_uv, "canonical.mtl",
               "ctrlavatar synth ground truth: the canonical clothed surface (SMPL-X zero pose, neutral "
               "face, no folds)"));
  json gt;
  gt["format"] = "ctrlavatar-synth";
  gt["version"] = 1;
  gt["preset"] = preset.name;
  gt["seed"] = req.seed;
  gt["body"] = {{"name", model.name}, {"type", body.ref.type}, {"file", body.file.filename().string()}};
  if (!body.joint_map_file.empty())
    gt["body"]["joint_map"] = "models/" + body.joint_map_file.filename().string();
  gt["motion"] = req.motion.empty() ? motion.source : req.motion.filename().string();
  json layers = json::array();
  for (size_t l = 0; l < surface.layer_names.size(); ++l) {
    const auto n =
        static_cast<size_t>(std::count(surface.layer.begin(), surface.layer.end(), static_cast<uint8_t>(l)));
    layers.push_back({{"name", surface.layer_names[l]}, {"vertices", n}});
  }
  gt["canonical"] = {
      {"mesh", "ground_truth/canonical.obj"},
      {"welded_mesh", "ground_truth/canonical.ply"},
      {"vertices", surface.vertex_count()},
      {"faces", surface.triangles.rows()},
      {"layers", layers},
      {"expression", synth.expression_source()},
      {"atlas",
       {{"image", "ground_truth/atlas.png"}, {"layout", "triangle pairs"}, {"cell_pixels", atlas.cell}}}};
  if (rig_rest) gt["canonical"]["rig_rest_mesh"] = "ground_truth/rig_rest.ply";
  gt["frames"] = per_frame;
  write_file_atomically(tmp.path / "ground_truth" / "synth.json", gt.dump(1) + "\n");
  // Which layer each canonical (and scan) vertex belongs to, in vertex order.
  json layer_of = {{"layer_names", surface.layer_names}, {"layer", surface.layer}};
  write_file_atomically(tmp.path / "ground_truth" / "canonical_layers.json", layer_of.dump() + "\n");

  if (!body.file.empty()) fs::copy_file(body.file, tmp.path / body.ref.path);
  if (!body.joint_map_file.empty())
    fs::copy_file(body.joint_map_file, tmp.path / "models" / body.joint_map_file.filename());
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
  std::snprintf(line, sizeof line, "synth: wrote %s (%zu frames) in %.1f s\n", out.string().c_str(),
                motion.frames.size(), report.seconds);
  progress << line;
  return report;
}

}  // namespace ctrlavatar
