// `ctrlavatar animate AVATAR --motion FILE [--motion-up Y|Z] [--fps 30] [--frames A:B] [--out DIR]
// [--views front,left] [--weight-cache-mm X]`: the avatar posed along a motion (host/stages/animate.hpp): a
// PLY per frame, PNG renders, the glb, the time per new pose split into IDN⁻¹, weights and LBS.
#include <iostream>
#include <stdexcept>

#include "host/cli/commands.hpp"
#include "host/stages/animate.hpp"

namespace ctrlavatar::cli {

namespace {

struct AnimateOptions {
  geometry::AnimateRequest request;
  std::string frames, views = "front";
  bool no_glb = false;
  double weight_cache_mm = 0.0;
};

// "A:B" (either side may be empty: from the start / to the end) → [A, B).
void parse_frames(const std::string& text, geometry::AnimateRequest& r) {
  if (text.empty()) return;
  const size_t colon = text.find(':');
  if (colon == std::string::npos) throw CLI::ValidationError("--frames", "'" + text + "' is not A:B");
  try {
    const std::string a = text.substr(0, colon), b = text.substr(colon + 1);
    if (!a.empty()) r.first = std::stoul(a);
    if (!b.empty()) r.last = std::stoul(b);
  } catch (const std::exception&) {
    throw CLI::ValidationError("--frames", "'" + text + "' is not A:B with whole numbers");
  }
}

}  // namespace

Run add_animate(CLI::App& cmd) {
  auto o = std::make_shared<AnimateOptions>();
  auto& r = o->request;
  r.out = "animation";
  cmd.add_option("AVATAR", r.avatar, "the avatar folder (train-geometry's output, with canonical.ply)")
      ->required();
  cmd.add_option("--motion", r.motion, "SMPL-X motion (.npy, .npz, .json) or a .bvh retargeted to SMPL-X")
      ->required();
  add_up_axis_option(cmd, "--motion-up", r.motion_up,
                     "the capture frame of a motion that does not say (.npy): Y or Z");
  add_own_poses_flag(cmd, r.own_poses, "a glTF-rig avatar");
  cmd.add_option("--fps", r.fps, "resample the motion to this rate (default 30)")->check(CLI::PositiveNumber);
  cmd.add_option("--frames", o->frames, "A:B: frames [A, B) of the resampled motion (default: all)");
  cmd.add_option("--out", r.out, "the output folder (default ./animation)");
  cmd.add_option("--views", o->views,
                 "renders: a comma-separated list of front, back, left, right (empty: none)");
  cmd.add_option("--resolution", r.resolution, "render size in pixels (default 512)")
      ->check(CLI::Range(16, 8192));
  cmd.add_option("--iterations", r.posing.max_iterations,
                 "IDN⁻¹ fixed-point iterations per vertex (default 20)")
      ->check(CLI::Range(1, 1000));
  cmd.add_option("--tolerance-m", r.posing.tolerance_m, "IDN⁻¹ round-trip tolerance in metres (default 1e-5)")
      ->check(CLI::PositiveNumber);
  cmd.add_option("--weight-cache-mm", o->weight_cache_mm,
                 "reuse the skinning weights at x_o where the IDN offset is below this many mm (default 0: "
                 "off, every vertex's weights at x_c)")
      ->check(CLI::Range(0.0, 100.0))
      ->check(CLI::Validator(
          [](std::string& v) { return std::isfinite(std::stod(v)) ? std::string() : "not a finite number"; },
          "FINITE"));
  cmd.add_flag("--no-glb", o->no_glb, "do not write avatar.glb");
  return [o](const GlobalOptions& g) {
    parse_frames(o->frames, o->request);
    o->request.posing.weight_cache_m = static_cast<float>(o->weight_cache_mm * 1e-3);
    o->request.glb = !o->no_glb;
    o->request.views.clear();
    std::string v = o->views;
    for (size_t start = 0; start <= v.size() && !v.empty();) {
      const size_t comma = std::min(v.find(',', start), v.size());
      if (comma > start) o->request.views.push_back(v.substr(start, comma - start));
      start = comma + 1;
    }
    auto ctx = g.context();
    const auto report = geometry::animate_avatar(*ctx, o->request, std::cout);
    std::cout << report.summary << '\n';
    return 0;
  };
}

}  // namespace ctrlavatar::cli
