// The animate stage: an avatar posed along a motion, per frame a PLY and renders, and the glb.
// See animate.hpp.
#include "host/stages/animate.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <utility>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_motion.hpp"
#include "geometry/io/image_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/base/atomic_file.hpp"
#include "render/camera.hpp"
#include "render/rasterizer.hpp"

namespace ctrlavatar::geometry {

namespace fs = std::filesystem;

namespace {

double now() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

std::string frame_name(size_t index) {
  char b[16];
  std::snprintf(b, sizeof b, "%06zu", index);
  return b;
}

// The view directions (from the target to the eye) in the body frame (+Y up, the body faces +Z).
Eigen::Vector3d view_direction(const std::string& v) {
  if (v == "front") return Eigen::Vector3d::UnitZ();
  if (v == "back") return -Eigen::Vector3d::UnitZ();
  if (v == "left") return Eigen::Vector3d::UnitX();
  if (v == "right") return -Eigen::Vector3d::UnitX();
  throw std::invalid_argument("animate: --views: unknown view '" + v + "' (front, back, left, right)");
}

void write_png_atomically(const RgbImage& image, const fs::path& path) {
  const fs::path tmp = unique_temporary_path(path).string() + ".png";
  try {
    write_png(image, tmp);
    fs::rename(tmp, path);
  } catch (...) {
    std::error_code ec;
    fs::remove(tmp, ec);
    throw;
  }
}

}  // namespace

AnimateReport animate_avatar(ocl::Context& ctx, const AnimateRequest& r, std::ostream& progress) {
  const double t0 = now();
  if (r.out.empty()) throw std::invalid_argument("animate: no output folder (--out)");
  if (r.resolution < 16 || r.resolution > 8192)
    throw std::invalid_argument("animate: --resolution must be in [16, 8192]");
  std::vector<Eigen::Vector3d> directions;
  for (const auto& v : r.views) directions.push_back(view_direction(v));

  LoadedAvatar a = load_avatar(ctx, r.avatar, true);
  AvatarMotionRequest mr;
  mr.file = r.motion;
  mr.up = r.motion_up;
  mr.own_poses = r.own_poses;
  mr.fps = r.fps;
  mr.first = r.first;
  mr.last = r.last;
  const AvatarMotion motion = load_avatar_motion(a, mr);
  const size_t nf = motion.motion.frames.size();
  const TriangleMesh& mesh = a.canonical;
  const size_t nv = mesh.vertex_count();

  AnimateReport rep;
  rep.motion_summary = motion.summary;
  rep.frames = nf;
  rep.vertices = nv;
  rep.fps = motion.motion.fps;
  progress << motion.summary << '\n';

  // Pose-free: the colours (once) and the camera window (from the canonical mesh's height).
  Vertices x(static_cast<Eigen::Index>(nv), 3);
  for (size_t v = 0; v < nv; ++v)
    for (int k = 0; k < 3; ++k) x(static_cast<Eigen::Index>(v), k) = mesh.positions[3 * v + size_t(k)];
  const Eigen::MatrixXd colours = avatar_vertex_colours(a, x, rep.colour_source);
  progress << "colours: " << rep.colour_source << '\n';
  std::vector<std::uint8_t> colour_bytes(3 * nv);
  for (size_t i = 0; i < colour_bytes.size(); ++i)
    colour_bytes[i] = static_cast<std::uint8_t>(
        std::lround(std::clamp(colours.data()[(i % 3) * nv + i / 3], 0.0, 1.0) * 255.0));
  const double height = (x.colwise().maxCoeff() - x.colwise().minCoeff()).maxCoeff();
  const double half_width = 0.6 * height;
  Triangles tris(static_cast<Eigen::Index>(mesh.triangles.size() / 3), 3);
  for (size_t t = 0; t < mesh.triangles.size(); ++t)
    tris(static_cast<Eigen::Index>(t / 3), static_cast<Eigen::Index>(t % 3)) =
        static_cast<int>(mesh.triangles[t]);

  fs::create_directories(r.out / "frames");
  if (!directions.empty()) fs::create_directories(r.out / "renders");
  AvatarPoser poser(ctx, r.posing);
  render::Rasterizer raster(ctx);
  const bool keep = r.glb && nf * nv <= export_max_vertex_frames();
  std::vector<Vertices> runtime;
  const size_t every = nf <= 40 ? 1 : nf / 20;
  double sum_idn = 0, sum_iter = 0, sum_w = 0, sum_lbs = 0, sum_total = 0, sum_mean = 0;
  size_t timed = 0;
  for (size_t i = 0; i < nf; ++i) {
    const SmplxPose& pose = motion.motion.frames[i];
    const PosedAvatar p =
        poser.pose(ctx, *a.model, mesh.positions, avatar_pose_condition(pose), a.body.relative_bones(pose));
    const PosingReport& pr = p.report;
    for (float c : p.posed)
      if (!std::isfinite(c))
        throw std::runtime_error("animate: frame " + std::to_string(motion.first + i) +
                                 ": a posed vertex is not finite");
    rep.max_iterations = std::max(rep.max_iterations, pr.iterations);
    rep.not_converged += pr.not_converged;
    rep.newton_vertices += pr.newton_vertices;
    rep.weight_cache_hits += pr.weight_cache_hits;
    rep.max_round_trip_m = std::max(rep.max_round_trip_m, pr.max_error_m);
    sum_mean += pr.mean_error_m;
    if (i == 0) rep.first_pose_seconds = pr.total_seconds;
    if (i > 0 || nf == 1) {
      sum_idn += pr.idn_seconds;
      sum_iter += pr.idn_seconds_per_iteration();
      sum_w += pr.weights_seconds;
      sum_lbs += pr.lbs_seconds;
      sum_total += pr.total_seconds;
      ++timed;
    }

    // The posed mesh.
    const std::string name = frame_name(motion.first + i);
    TriangleMesh out;
    out.positions = p.posed;
    out.triangles = mesh.triangles;
    out.colors = colour_bytes;
    const fs::path ply = r.out / "frames" / ("frame_" + name + ".ply");
    write_ply(ply, out);
    rep.plys.push_back(ply);

    // Renders: colour × two-sided Lambert under a light from the front-top, all views at once.
    const double tr = now();
    if (!directions.empty()) {
      Vertices y(static_cast<Eigen::Index>(nv), 3);
      for (size_t v = 0; v < nv; ++v)
        for (int k = 0; k < 3; ++k) y(static_cast<Eigen::Index>(v), k) = p.posed[3 * v + size_t(k)];
      const Vertices n = vertex_normals(y, tris);
      const Eigen::Vector3d light = Eigen::Vector3d(0.3, 0.6, 1.0).normalized();
      render::RasterMesh rm;
      rm.positions = p.posed;
      rm.triangles = mesh.triangles;
      rm.channels = 3;
      rm.attributes.resize(3 * nv);
      for (size_t v = 0; v < nv; ++v) {
        const double shade = 0.4 + 0.6 * std::abs(n.row(static_cast<Eigen::Index>(v)).dot(light.transpose()));
        for (int k = 0; k < 3; ++k)
          rm.attributes[3 * v + size_t(k)] =
              static_cast<float>(colours(static_cast<Eigen::Index>(v), k) * shade);
      }
      raster.set_mesh(rm);
      const Eigen::Vector3d centre = 0.5 * (y.colwise().maxCoeff() + y.colwise().minCoeff()).transpose();
      std::vector<render::Camera> cams;
      for (const auto& d : directions)
        cams.push_back(render::orthographic_camera(r.resolution, r.resolution, half_width,
                                                   centre + 3.0 * height * d, centre));
      const render::RasterImages img = raster.render(cams, {1.0f, 1.0f, 1.0f});
      for (size_t vi = 0; vi < directions.size(); ++vi) {
        RgbImage png;
        png.width = img.width;
        png.height = img.height;
        png.rgb.resize(size_t(img.width) * size_t(img.height) * 3);
        for (int yy = 0; yy < img.height; ++yy)
          for (int xx = 0; xx < img.width; ++xx)
            for (int k = 0; k < 3; ++k) {
              const float c = img.image[img.pixel(int(vi), xx, yy) * 3 + size_t(k)];
              png.rgb[(size_t(yy) * size_t(img.width) + size_t(xx)) * 3 + size_t(k)] =
                  static_cast<std::uint8_t>(
                      std::lround(std::clamp(std::isfinite(c) ? c : 1.0f, 0.0f, 1.0f) * 255.0f));
            }
        const fs::path path = r.out / "renders" / (r.views[vi] + "_" + name + ".png");
        write_png_atomically(png, path);
        rep.pngs.push_back(path);
      }
    }
    rep.render_seconds += now() - tr;

    if (keep) {
      Vertices y(static_cast<Eigen::Index>(nv), 3);
      for (size_t v = 0; v < nv; ++v)
        for (int k = 0; k < 3; ++k) y(static_cast<Eigen::Index>(v), k) = p.posed[3 * v + size_t(k)];
      runtime.push_back(std::move(y));
    }
    if (i % every == 0 || i + 1 == nf) {
      progress << "frame " << (i + 1) << "/" << nf << " (" << name << "): pose " << pr.total_seconds * 1e3
               << " ms (IDN⁻¹ " << pr.idn_seconds * 1e3 << " ms, " << pr.iterations << " iterations; weights "
               << pr.weights_seconds * 1e3 << " ms; LBS " << pr.lbs_seconds * 1e3 << " ms), round trip max "
               << pr.max_error_m * 1e3 << " mm, " << pr.not_converged << " not converged\n";
      progress.flush();
    }
  }
  const double k = timed > 0 ? 1.0 / double(timed) : 0.0;
  rep.idn_seconds = sum_idn * k;
  rep.idn_seconds_per_iteration = sum_iter * k;
  rep.weights_seconds = sum_w * k;
  rep.lbs_seconds = sum_lbs * k;
  rep.pose_seconds = sum_total * k;
  rep.mean_round_trip_m = sum_mean / double(nf);

  std::string glb_note = "no avatar.glb (not asked for)";
  if (r.glb && !keep) {
    glb_note = "avatar.glb skipped: " + std::to_string(nf) + " frames × " + std::to_string(nv) +
               " vertices is beyond the export's " + std::to_string(export_max_vertex_frames()) +
               " vertex-frames (use --frames or `ctrlavatar export --max-vertices`)";
  } else if (r.glb) {
    ExportRequest er;
    er.morph = r.morph;
    er.fps = rep.fps;
    BodyExport b = prepare_avatar_export(ctx, a, motion.motion, er, r.posing, std::move(runtime));
    rep.glb = r.out / "avatar.glb";
    write_glb(rep.glb, b.glb);
    rep.export_report = b.report;
    glb_note = "avatar.glb: " + b.report.summary;
  }
  rep.seconds = now() - t0;

  std::ostringstream s;
  s.setf(std::ios::fixed);
  s.precision(3);
  s << a.manifest.name << ": " << nf << " frames, " << nv << " vertices; IDN⁻¹ fixed point ≤ "
    << r.posing.max_iterations << " iterations to " << r.posing.tolerance_m * 1e3 << " mm (Newton ≤ "
    << r.posing.max_newton_iterations << "): slowest vertex " << rep.max_iterations << " iterations, "
    << rep.newton_vertices << " vertex-frames to Newton, " << rep.not_converged
    << " vertex-frames NOT converged\n";
  if (r.posing.weight_cache_m > 0)
    s << "weight cache below " << r.posing.weight_cache_m * 1e3
      << " mm of IDN offset: " << rep.weight_cache_hits << " of " << nf * nv
      << " vertex-frames reused the weights at x_o\n";
  s << "round trip ‖D(x_c) − x_o‖: mean " << rep.mean_round_trip_m * 1e3 << " mm, max "
    << rep.max_round_trip_m * 1e3 << " mm\n";
  s << "per new pose: " << rep.pose_seconds * 1e3 << " ms = IDN⁻¹ " << rep.idn_seconds * 1e3 << " ms ("
    << rep.idn_seconds_per_iteration * 1e3 << " ms per iteration) + weights " << rep.weights_seconds * 1e3
    << " ms + LBS " << rep.lbs_seconds * 1e3 << " ms (first pose " << rep.first_pose_seconds * 1e3
    << " ms); renders " << rep.render_seconds * 1e3 / double(nf) << " ms per frame\n";
  s << rep.plys.size() << " PLYs, " << rep.pngs.size() << " PNGs in " << r.out.string() << "; " << glb_note;
  rep.summary = s.str();

  nlohmann::json j = {
      {"motion", rep.motion_summary},
      {"colours", rep.colour_source},
      {"frames", nf},
      {"first_frame", motion.first},
      {"fps", rep.fps},
      {"vertices", nv},
      {"posing",
       {{"max_iterations", r.posing.max_iterations},
        {"tolerance_m", r.posing.tolerance_m},
        {"max_newton_iterations", r.posing.max_newton_iterations},
        {"weight_cache_m", r.posing.weight_cache_m}}},
      {"weight_cache_vertex_frames", rep.weight_cache_hits},
      {"slowest_vertex_iterations", rep.max_iterations},
      {"newton_vertex_frames", rep.newton_vertices},
      {"not_converged_vertex_frames", rep.not_converged},
      {"round_trip_m", {{"mean", rep.mean_round_trip_m}, {"max", rep.max_round_trip_m}}},
      {"seconds_per_pose",
       {{"total", rep.pose_seconds},
        {"idn", rep.idn_seconds},
        {"idn_per_iteration", rep.idn_seconds_per_iteration},
        {"weights", rep.weights_seconds},
        {"lbs", rep.lbs_seconds},
        {"first_pose", rep.first_pose_seconds}}},
      {"render_seconds", rep.render_seconds},
      {"seconds", rep.seconds},
      {"glb", rep.glb.empty() ? nlohmann::json(nullptr) : nlohmann::json(rep.glb.filename().string())}};
  write_file_atomically(r.out / "animate.json", j.dump(2) + "\n");
  return rep;
}

}  // namespace ctrlavatar::geometry
