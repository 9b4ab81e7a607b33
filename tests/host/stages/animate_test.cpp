// animate and export AVATAR (host/stages/animate.hpp, export.hpp) on a tiny avatar trained here
// (a 2-frame synthetic subject, the tiny preset of train_geometry_test.cpp, a few steps, extraction
// at 32): animate writes a PLY and PNGs per frame with finite posed vertices and reports the
// non-converged count; the avatar glb's playback (pose_gltf_like) is the runtime's posed avatar
// within the stated tolerance, its bind pose the canonical pose, its skin the learned weights;
// Blender plays it the same way.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <tuple>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_motion.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/stages/animate.hpp"
#include "host/stages/export.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "host/stages/train_texture.hpp"
#include "nn/optimizer.hpp"
#include "render/color_field.hpp"
#include "tests/support/fixtures.hpp"
#include "tests/support/test_context.hpp"
#include "tests/support/tiny_presets.hpp"
#include "tests/support/tiny_texture_preset.hpp"

namespace {
using namespace ctrlavatar;
using namespace ctrlavatar::geometry;
namespace fs = std::filesystem;

std::string bytes_of(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// With the shipped body prior: the playback bounds below were measured on avatars that start from
// it (a 30-step prior leaves larger pose-dependent offsets than 8 morph targets hold within 1 mm).
nlohmann::json tiny_preset() {
  nlohmann::json p = test::tiny_geometry_preset(4, 2);
  p["prior"] = nlohmann::json::parse(geometry_preset_text("cpu"))["prior"];
  return p;
}

// An SMPL-X JSON motion of `n` frames that bends the hips, knees, shoulders and turns the root.
fs::path write_motion(const fs::path& dir, int n) {
  nlohmann::json frames = nlohmann::json::array();
  for (int i = 0; i < n; ++i) {
    const double s = 3.0 * i / std::max(1, n - 1);  // the same range of motion at any n
    std::vector<double> body(63, 0.0);
    body[0] = -0.5 * std::sin(1.0 + s);                // left hip
    body[3] = 0.5 * std::sin(1.0 + s);                 // right hip
    body[9] = 0.4 * s;                                 // left knee
    body[15 * 3 + 2] = -0.6 - 0.2 * s;                 // left shoulder
    body[16 * 3 + 2] = 0.3 + 0.2 * std::cos(2.0 * s);  // right shoulder
    frames.push_back(
        {{"global_orient", {0.0, 0.3 * s, 0.0}}, {"body_pose", body}, {"transl", {0.02 * s, 0.0, 0.05 * s}}});
  }
  const fs::path p = dir / ("motion" + std::to_string(n) + ".json");
  std::ofstream(p) << nlohmann::json{{"frames", frames}, {"fps", 30}, {"up", "Y"}}.dump();
  return p;
}

struct Trained {
  fs::path dir, avatar, motion, long_motion;  // 3 frames (animate), 16 frames (export: more than K ≤ 8)
};

const Trained& trained() {
  static const Trained t = [] {
    Trained x;
    x.dir = test::temp_dir("animate");
    SynthRequest s;
    s.frames = 2;
    s.seed = 5;
    s.out = x.dir / "subject";
    std::ostringstream log;
    synthesize(s, nullptr, log);
    std::ofstream(x.dir / "tiny.json") << tiny_preset().dump(2);
    TrainGeometryRequest r;
    r.dataset = x.dir / "subject";
    r.out = x.avatar = x.dir / "avatar";
    r.config = x.dir / "tiny.json";
    r.finish = true;
    train_geometry(test::context(), r, log);
    x.motion = write_motion(x.dir, 3);
    x.long_motion = write_motion(x.dir, 16);
    return x;
  }();
  return t;
}

TEST(Animate, WritesPlysAndRendersPerFrameWithFinitePosesAndTheConvergenceCount) {
  const Trained& t = trained();
  AnimateRequest r;
  r.avatar = t.avatar;
  r.motion = t.motion;
  r.out = t.dir / "anim";
  r.views = {"front", "left"};
  r.resolution = 96;
  std::ostringstream progress;
  const AnimateReport rep = animate_avatar(test::context(), r, progress);
  std::cout << progress.str() << rep.summary << '\n';
  ASSERT_EQ(rep.frames, 3u);
  ASSERT_EQ(rep.plys.size(), 3u);
  ASSERT_EQ(rep.pngs.size(), 6u);
  const LoadedAvatar a = load_avatar(test::context(), t.avatar, true);
  for (const auto& p : rep.plys) {
    const TriangleMesh m = read_ply(p);
    ASSERT_EQ(m.vertex_count(), a.canonical.vertex_count()) << p;
    EXPECT_EQ(m.triangles, a.canonical.triangles) << p;
    for (float c : m.positions) ASSERT_TRUE(std::isfinite(c)) << p;
  }
  // The frames are posed differently (the motion moves), and differ from the canonical mesh.
  const TriangleMesh f0 = read_ply(rep.plys[0]), f2 = read_ply(rep.plys[2]);
  double moved = 0;
  for (size_t i = 0; i < f0.positions.size(); ++i)
    moved = std::max(moved, double(std::abs(f0.positions[i] - f2.positions[i])));
  EXPECT_GT(moved, 0.05);
  for (const auto& p : rep.pngs) {
    const RgbImage img = read_rgb_image(p);
    EXPECT_EQ(img.width, 96) << p;
    size_t figure = 0;  // not the white background
    for (size_t i = 0; i < img.rgb.size(); i += 3) figure += img.rgb[i] < 250;
    EXPECT_GT(figure, 100u) << p << ": the avatar is not in the image";
  }
  // The non-converged count is reported (summary, JSON) and the fixed point is stated.
  EXPECT_NE(rep.summary.find("NOT converged"), std::string::npos);
  std::ifstream in(r.out / "animate.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["not_converged_vertex_frames"].get<size_t>(), rep.not_converged);
  EXPECT_EQ(j["posing"]["max_iterations"], 20);
  EXPECT_GT(rep.pose_seconds, 0.0);
  EXPECT_GT(rep.idn_seconds_per_iteration, 0.0);
  EXPECT_LE(rep.max_round_trip_m, 1e-3);
  EXPECT_EQ(rep.colour_source.rfind("neutral grey", 0), 0u);
  ASSERT_TRUE(rep.export_report.has_value());
  EXPECT_TRUE(rep.export_report->met_tolerance) << rep.export_report->summary;
  EXPECT_TRUE(fs::exists(r.out / "avatar.glb"));
  // Deterministic: a second run writes the same PLY bytes.
  AnimateRequest again = r;
  again.out = t.dir / "anim2";
  again.views.clear();
  again.glb = false;
  const AnimateReport rep2 = animate_avatar(test::context(), again, progress);
  ASSERT_EQ(rep2.plys.size(), 3u);
  EXPECT_TRUE(rep2.pngs.empty());
  EXPECT_FALSE(fs::exists(again.out / "avatar.glb"));
  for (size_t i = 0; i < 3; ++i) EXPECT_EQ(bytes_of(rep.plys[i]), bytes_of(rep2.plys[i])) << i;
  // A bad view is refused before any work, naming it.
  AnimateRequest bad = r;
  bad.views = {"front", "top"};
  try {
    animate_avatar(test::context(), bad, progress);
    ADD_FAILURE() << "a bad view was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("unknown view 'top'"), std::string::npos) << e.what();
  }
  // A range beyond the motion names the file.
  r.first = 2;
  r.last = 5;
  test::expect_load_error([&] { animate_avatar(test::context(), r, progress); }, t.motion.string(), "frames",
                          "beyond");
}

// The avatar glb reproduces the runtime; built once, shared with the Blender test.
struct AvatarGlb {
  BodyExport b;
  fs::path glb;
};
const AvatarGlb& avatar_glb() {
  static const AvatarGlb g = [] {
    const Trained& t = trained();
    AvatarGlb x;
    LoadedAvatar a = load_avatar(test::context(), t.avatar, true);
    AvatarMotionRequest mr;
    mr.file = t.long_motion;
    const AvatarMotion m = load_avatar_motion(a, mr);
    ExportRequest r;
    x.b = prepare_avatar_export(test::context(), a, m.motion, r);
    x.glb = t.dir / "avatar.glb";
    write_glb(x.glb, x.b.glb);
    return x;
  }();
  return g;
}

TEST(ExportAvatar, PlaybackMatchesTheRuntimesPosedAvatarWithTheCanonicalBindPose) {
  const Trained& t = trained();
  const AvatarGlb& g = avatar_glb();
  const BodyExport& b = g.b;
  std::cout << b.report.summary << '\n';
  ASSERT_TRUE(b.report.met_tolerance) << b.report.summary;
  const ExportLevelReport& chosen = b.report.levels[b.report.chosen];
  EXPECT_LE(chosen.posed_mean, 1e-3);
  EXPECT_LE(chosen.posed_max, 5e-3);
  EXPECT_LE(b.glb.morph_count(), 8u);
  // Our player, independently of the report: every frame within the chosen level's numbers.
  LoadedAvatar a = load_avatar(test::context(), t.avatar, true);
  AvatarPoser poser(test::context());
  AvatarMotionRequest mr;
  mr.file = t.long_motion;
  const AvatarMotion m = load_avatar_motion(a, mr);
  ASSERT_EQ(b.runtime.size(), 16u);
  EXPECT_GT(b.report.levels[0].posed_max, 5e-3);  // the skeleton alone does not reproduce the runtime
  for (size_t f = 0; f < 16; ++f) {
    // The reference is the poser's output, recomputed here.
    const PosedAvatar p =
        poser.pose(test::context(), *a.model, a.canonical.positions,
                   avatar_pose_condition(m.motion.frames[f]), a.body.relative_bones(m.motion.frames[f]));
    const Vertices played = pose_gltf_like(b.glb, f);
    double worst = 0, sum = 0, runtime_gap = 0;
    for (size_t v = 0; v < b.glb.vertex_count(); ++v) {
      const Eigen::RowVector3d y(p.posed[3 * v], p.posed[3 * v + 1], p.posed[3 * v + 2]);
      runtime_gap = std::max(runtime_gap, (y - b.runtime[f].row(Eigen::Index(v))).norm());
      const double d = (played.row(Eigen::Index(v)) - y).norm();
      worst = std::max(worst, d);
      sum += d;
    }
    EXPECT_EQ(runtime_gap, 0.0) << "frame " << f;  // deterministic: the same bits
    EXPECT_LE(worst, chosen.posed_max + 1e-9) << "frame " << f;
    EXPECT_LE(sum / double(b.glb.vertex_count()), 1e-3) << "frame " << f;
  }
  // The rest pose is the canonical pose: inverse bind × canonical world = I, vertices = x_o.
  const Matrices4 wc = avatar_joint_worlds(a.body, a.body.canonical_pose);
  for (size_t j = 0; j < b.glb.joint_count(); ++j)
    EXPECT_LT((b.glb.inverse_bind[j] * wc[j] - Eigen::Matrix4d::Identity()).norm(), 1e-9) << j;
  for (size_t i = 0; i < a.canonical.positions.size(); ++i)
    ASSERT_EQ(b.glb.vertices(Eigen::Index(i / 3), Eigen::Index(i % 3)), double(a.canonical.positions[i]));
  // The skin: the learned weights at x_c of the canonical pose, top 4 (the largest of them kept).
  PosingOptions wo;
  wo.with_weights = true;
  AvatarPoser weigher(test::context(), wo);
  const PosedAvatar c = weigher.pose(test::context(), *a.model, a.canonical.positions,
                                     avatar_pose_condition(a.body.canonical_pose),
                                     a.body.relative_bones(a.body.canonical_pose));
  const size_t J = b.glb.joint_count();
  for (size_t v = 0; v < b.glb.vertex_count(); v += 97) {
    size_t arg = 0;
    for (size_t j = 1; j < J; ++j)
      if (c.weights[v * J + j] > c.weights[v * J + arg]) arg = j;
    EXPECT_EQ(size_t(b.glb.skin_joints(Eigen::Index(v), 0)), arg) << v;
    EXPECT_NEAR(b.glb.skin_weights.row(Eigen::Index(v)).sum(), 1.0, 1e-6);
  }
  // No colour file: a neutral grey, said so.
  EXPECT_EQ(b.report.colour_source.rfind("neutral grey", 0), 0u);
  EXPECT_NEAR(b.glb.colours(0, 0), std::pow((0.5 + 0.055) / 1.055, 2.4),
              1e-12);  // sRGB 0.5 as glTF's linear COLOR_0
  // With canonical_colors.ply (what train-texture writes): its colours by nearest vertex.
  const fs::path coloured = t.dir / "coloured-avatar";
  fs::remove_all(coloured);
  fs::copy(t.avatar, coloured, fs::copy_options::recursive);
  TriangleMesh cm = a.canonical;
  cm.colors.resize(3 * cm.vertex_count());
  for (size_t v = 0; v < cm.vertex_count(); ++v) {
    cm.colors[3 * v] = cm.positions[3 * v] > 0 ? 255 : 0;  // red on the +X half
    cm.colors[3 * v + 1] = 128;
    cm.colors[3 * v + 2] = 7;
  }
  write_ply(coloured / "canonical_colors.ply", cm);
  {
    LoadedAvatar ca = load_avatar(test::context(), coloured, true);
    std::string source;
    const Eigen::MatrixXd col = avatar_vertex_colours(ca, b.glb.vertices, source);
    EXPECT_EQ(source, "canonical_colors.ply");
    for (size_t v = 0; v < b.glb.vertex_count(); v += 31) {
      EXPECT_DOUBLE_EQ(col(Eigen::Index(v), 0), cm.positions[3 * v] > 0 ? 1.0 : 0.0) << v;
      EXPECT_DOUBLE_EQ(col(Eigen::Index(v), 1), 128.0 / 255.0) << v;
    }
    // With a colour file the texture atlas is on by default (add_texture_atlas): one vertex per
    // face corner, UVs and a baked base colour; --no-atlas (atlas = false) keeps the vertices.
    SmplxMotion one = m.motion;
    one.frames.resize(1);
    const BodyExport tb = prepare_avatar_export(test::context(), ca, one, ExportRequest{});
    EXPECT_GT(tb.report.atlas_size, 0) << tb.report.summary;
    EXPECT_EQ(tb.glb.vertex_count(), 3 * size_t(ca.canonical.triangle_count()));
    EXPECT_EQ(size_t(tb.glb.uvs.rows()), tb.glb.vertex_count());
    EXPECT_EQ(tb.glb.base_colour.width, tb.report.atlas_size);
    ExportRequest off;
    off.atlas = false;
    const BodyExport nb = prepare_avatar_export(test::context(), ca, one, off);
    EXPECT_EQ(nb.report.atlas_size, 0);
    EXPECT_EQ(nb.glb.vertex_count(), ca.canonical.vertex_count());
    // A colour file without colours is refused, naming it.
    TriangleMesh bare = a.canonical;
    bare.colors.clear();
    write_ply(coloured / "canonical_colors.ply", bare);
    test::expect_load_error([&] { avatar_vertex_colours(ca, b.glb.vertices, source); },
                            "canonical_colors.ply", "vertex colours", "missing");
  }
  // The CLI's path: export_avatar_glb writes the file.
  ExportRequest r;
  r.body = t.avatar;
  r.motion = t.motion;
  r.out = t.dir / "cli.glb";
  EXPECT_TRUE(is_avatar_folder(t.avatar));
  EXPECT_FALSE(is_avatar_folder(t.motion));
  const ExportReport rep = export_avatar_glb(test::context(), r);
  EXPECT_TRUE(rep.met_tolerance);
  EXPECT_EQ(rep.not_converged, 0u);
  EXPECT_TRUE(fs::exists(r.out));
}

// The atlas of an avatar (add_texture_atlas through prepare_avatar_export): on a decimated export it
// samples the canonical mesh's colours at a per-face lattice placed on the canonical mesh, so it
// keeps what the decimation's vertex colours blur (checked by the export's own random-point check
// and against order 1); with a texture run it can sample the colour field; COLOR_0 is dropped.
TEST(ExportAvatar, TheAtlasSamplesTheCanonicalColoursOrTheFieldOnADecimatedMesh) {
  const Trained& t = trained();
  const fs::path dir = t.dir / "atlas-avatar";
  fs::remove_all(dir);
  fs::copy(t.avatar, dir, fs::copy_options::recursive);
  LoadedAvatar a = load_avatar(test::context(), dir, true);
  // Colours that vary across a few vertices: stripes of about 6 cm.
  TriangleMesh cm = a.canonical;
  cm.colors.resize(3 * cm.vertex_count());
  for (size_t v = 0; v < cm.vertex_count(); ++v) {
    const float* x = &cm.positions[3 * v];
    cm.colors[3 * v] = static_cast<uint8_t>(std::lround(127.5 + 127.5 * std::sin(100.0 * x[0])));
    cm.colors[3 * v + 1] = static_cast<uint8_t>(std::lround(127.5 + 127.5 * std::cos(80.0 * x[1])));
    cm.colors[3 * v + 2] = 40;
  }
  write_ply(dir / "canonical_colors.ply", cm);
  AvatarMotionRequest mr;
  mr.file = t.motion;
  SmplxMotion one = load_avatar_motion(a, mr).motion;
  one.frames.resize(1);

  ExportRequest r;
  r.max_vertices = cm.vertex_count() / 5;
  const BodyExport b = prepare_avatar_export(test::context(), a, one, r);
  const ExportReport& rep = b.report;
  std::cout << rep.summary << '\n';
  ASSERT_GT(rep.atlas_size, 0);
  EXPECT_EQ(rep.atlas_source, "canonical colours");
  EXPECT_GE(rep.atlas_lattice, 2) << "a 5× decimation samples its faces more finely than its vertices";
  EXPECT_GT(rep.atlas_points, b.glb.triangles.rows());
  EXPECT_EQ(rep.atlas_check_points, 4096u);
  EXPECT_EQ(b.glb.colours.rows(), 0) << "COLOR_0 would multiply the atlas";
  EXPECT_LT(rep.atlas_error, 0.5 * rep.vertex_colour_error);
  EXPECT_LT(rep.atlas_error, 0.03);
  // The check can fail: a lattice of the vertices alone (order 1) keeps the decimation's blur.
  ExportRequest coarse = r;
  coarse.atlas_lattice = 1;
  const BodyExport c = prepare_avatar_export(test::context(), a, one, coarse);
  EXPECT_GT(c.report.atlas_error, 1.5 * rep.atlas_error);
  // The export's own vertex colours, when asked.
  ExportRequest own = r;
  own.atlas_source = AtlasSource::kVertices;
  EXPECT_EQ(prepare_avatar_export(test::context(), a, one, own).report.atlas_source, "vertex colours");

  // The colour field: without a texture run it is refused, naming texture.json.
  ExportRequest by_field;
  by_field.atlas_source = AtlasSource::kField;
  test::expect_load_error([&] { prepare_avatar_export(test::context(), a, one, by_field); }, "texture.json",
                          "file", "missing");
  // A texture run (a field at its initial parameters), and canonical_colors.ply its colours at the
  // canonical vertices, as train-texture writes them: undecimated, the lattice is the vertices
  // (order 1), so the field's atlas is those colours up to their 8-bit rounding.
  const nlohmann::json preset = test::tiny_texture_preset();
  render::ColourField field(test::context(), nn::MlpConfig::from_json(preset["network"]));
  field.initialize(test::context(), 9);
  nn::Adam adam(test::context(), field.store(), nn::AdamOptions{});
  fs::create_directories(dir / "texture" / "checkpoints");
  field.save(test::context(), dir / "texture" / "checkpoints" / "field.ckpt", adam);
  std::ofstream(dir / "texture" / "texture.json")
      << nlohmann::json{{"preset", preset},
                        {"training",
                         {{"checkpoint", "checkpoints/field.ckpt"}, {"steps", 1}, {"steps_done", 1}}}}
             .dump();
  const std::vector<float> normals = render::canonical_normals(a.canonical);
  render::write_canonical_colours(dir / "canonical_colors.ply", a.canonical, normals,
                                  field.forward(test::context(), a.canonical.positions, normals));
  const BodyExport f = prepare_avatar_export(test::context(), a, one, by_field);
  std::cout << f.report.summary << '\n';
  EXPECT_EQ(f.report.atlas_source, "colour field");
  EXPECT_EQ(f.report.atlas_lattice, 1);
  EXPECT_LT(f.report.atlas_error, 0.006);
}

// The command line: the resampling, the frame range, the views, --no-glb (one run: each loads the body).
TEST(AnimateCli, FramesViewsAndTheAvatarExport) {
  const Trained& t = trained();
  const std::string cli = CTRLAVATAR_CLI;
  const fs::path out = t.dir / "cli-anim";
  std::string log;
  ASSERT_EQ(
      test::run_command(cli + " animate '" + t.avatar.string() + "' --motion '" + t.long_motion.string() +
                            "' --fps 15 --frames 2:4 --views back,right --resolution 48 --no-glb --out '" +
                            out.string() + "' 2>&1",
                        log),
      0)
      << log;
  // 16 frames at 30 fps resampled to 15 fps: 8 frames; 2:4 keeps frames 2 and 3.
  EXPECT_NE(log.find("resampled to 8 at 15.00 fps; kept frames 2:4 (2"), std::string::npos) << log;
  EXPECT_NE(log.find("NOT converged"), std::string::npos) << log;
  for (const char* f : {"frames/frame_000002.ply", "frames/frame_000003.ply", "renders/back_000002.png",
                        "renders/right_000003.png"})
    EXPECT_TRUE(fs::exists(out / f)) << f << "\n" << log;
  EXPECT_FALSE(fs::exists(out / "frames/frame_000004.ply"));
  EXPECT_FALSE(fs::exists(out / "avatar.glb"));
  // A weight-cache tolerance that is not a finite number is refused before any work.
  for (const char* bad : {"nan", "inf", "-1"}) {
    std::string refused;
    EXPECT_NE(test::run_command(cli + " animate '" + t.avatar.string() + "' --motion '" + t.motion.string() +
                                    "' --weight-cache-mm " + bad + " --out '" + (t.dir / "cli-bad").string() +
                                    "' 2>&1",
                                refused),
              0)
        << bad;
    EXPECT_NE(refused.find("--weight-cache-mm"), std::string::npos) << refused;
    EXPECT_FALSE(fs::exists(t.dir / "cli-bad")) << bad;
  }
}

std::string find_program(const char* env_name, const std::string& program) {
  if (const char* b = std::getenv(env_name); b && *b) return b;
  std::string out;
  if (test::run_command("command -v " + program, out) != 0) return {};
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

TEST(ExportAvatar, BlenderPlaysTheAvatarAsOurRuntimePosesIt) {
  const std::string blender = find_program("CTRLAVATAR_BLENDER", "blender");
  ASSERT_FALSE(blender.empty())
      << "Blender is required for this test (apt-get install blender, or set CTRLAVATAR_BLENDER)";
  const AvatarGlb& g = avatar_glb();
  const BodyExport& b = g.b;
  const fs::path json = g.glb.parent_path() / "blender.json";
  const std::string script = std::string(CTRLAVATAR_SOURCE_DIR) + "/tests/host/stages/blender_import_glb.py";
  const std::string cmd = "'" + blender + "' -b --factory-startup --python '" + script + "' -- '" +
                          g.glb.string() + "' '" + json.string() + "' 30 0 7 15";
  std::string log;
  ASSERT_EQ(test::run_command(cmd + " 2>&1", log), 0) << log;
  std::ifstream in(json);
  ASSERT_TRUE(in) << "Blender wrote no report:\n" << log;
  const nlohmann::json rep = nlohmann::json::parse(in);
  EXPECT_EQ(rep["armatures"], 1);
  EXPECT_EQ(rep["bones"], 55);
  ASSERT_EQ(rep["shape_keys"].get<std::vector<std::string>>().size(),
            b.glb.morph_count() + (b.glb.morph_count() ? 1 : 0));
  // Blender may reorder vertices: match its rest positions to ours.
  const auto rest = rep["rest"].get<std::vector<std::array<double, 3>>>();
  ASSERT_EQ(rest.size(), b.glb.vertex_count());
  std::map<std::tuple<float, float, float>, size_t> ours;
  for (size_t v = 0; v < b.glb.vertex_count(); ++v) {
    const auto row = b.glb.vertices.row(Eigen::Index(v));
    ours[{float(row(0)), float(row(1)), float(row(2))}] = v;
  }
  std::vector<size_t> match(rest.size());
  for (size_t i = 0; i < rest.size(); ++i) {
    const auto it = ours.find({float(rest[i][0]), float(rest[i][1]), float(rest[i][2])});
    if (it != ours.end()) {
      match[i] = it->second;
      continue;
    }
    Eigen::Index arg = 0;
    const double d = (b.glb.vertices.rowwise() - Eigen::RowVector3d(rest[i][0], rest[i][1], rest[i][2]))
                         .rowwise()
                         .norm()
                         .minCoeff(&arg);
    ASSERT_LT(d, 1e-6) << i;
    match[i] = size_t(arg);
  }
  const auto& chosen = b.report.levels[b.report.chosen];
  for (size_t f : {0, 7, 15}) {
    const auto pts = rep["frames"][std::to_string(f)].get<std::vector<std::array<double, 3>>>();
    ASSERT_EQ(pts.size(), match.size());
    double worst = 0, sum = 0;
    for (size_t i = 0; i < pts.size(); ++i) {
      const double d =
          (Eigen::RowVector3d(pts[i][0], pts[i][1], pts[i][2]) - b.runtime[f].row(Eigen::Index(match[i])))
              .norm();
      worst = std::max(worst, d);
      sum += d;
    }
    std::cout << "Blender frame " << f << ": vs runtime " << sum / double(pts.size()) * 1e3 << " mm mean, "
              << worst * 1e3 << " mm max\n";
    EXPECT_LE(worst, chosen.posed_max + 1e-4) << "frame " << f;
    EXPECT_LE(sum / double(pts.size()), 1e-3) << "frame " << f;
  }
}

}  // namespace
