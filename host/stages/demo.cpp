#include "host/stages/demo.hpp"

#include <chrono>
#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/body/builtin_body.hpp"
#include "geometry/body/smplx_pose_schema.hpp"
#include "geometry/synth/synth_motion.hpp"
#include "host/base/atomic_file.hpp"
#include "host/base/host_info.hpp"
#include "host/stages/animate.hpp"
#include "host/stages/eval.hpp"
#include "host/stages/report.hpp"
#include "host/stages/synth.hpp"
#include "host/stages/train_geometry.hpp"
#include "host/stages/train_texture.hpp"

namespace ctrlavatar {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

namespace {

// A trained avatar whose steps are all done and whose mesh exists.
bool avatar_complete(const fs::path& dir) {
  if (!fs::exists(dir / geometry::kAvatarManifest)) return false;
  try {
    const auto m = geometry::read_avatar_manifest(dir);
    return m.training.complete() && !m.canonical_mesh.empty() && fs::exists(dir / m.canonical_mesh);
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace

DemoReport run_demo(ocl::Context& ctx, const DemoRequest& request, std::ostream& progress) {
  DemoReport report;
  const fs::path out = request.out;
  fs::create_directories(out);
  auto timed = [&](const std::string& name, bool done, const std::function<void()>& run) {
    DemoStageTime t{name, 0, done && !request.force};
    if (t.skipped) {
      progress << "demo: " << name << ": done by an earlier run (--force redoes it)" << std::endl;
    } else {
      progress << "demo: " << name << " ..." << std::endl;
      const auto start = Clock::now();
      run();
      t.seconds = std::chrono::duration<double>(Clock::now() - start).count();
      progress << "demo: " << name << ": " << t.seconds << " s" << std::endl;
    }
    report.stages.push_back(t);
  };

  // 1. The subject.
  const fs::path subject = out / "subject";
  timed("synth", fs::exists(subject / "subject.json"), [&] {
    SynthRequest r;
    r.preset = request.synth_preset;
    r.seed = request.seed;
    r.out = subject;
    r.overwrite = true;
    synthesize(r, &ctx, progress);
  });

  // 2. The avatar (and the ablation): resumed where a run was cut short.
  auto train = [&](const std::string& stage, const fs::path& dir, bool idn) {
    timed(stage, avatar_complete(dir), [&] {
      geometry::TrainGeometryRequest r;
      r.dataset = subject;
      r.out = dir;
      r.preset = request.geometry_preset;
      r.config = request.geometry_config;
      r.steps = request.geometry_steps;
      r.idn = idn;
      r.terminal = request.terminal;
      const bool partial = fs::exists(dir / geometry::kAvatarManifest);
      r.resume = partial && !request.force;
      r.force = request.force;
      const auto t = geometry::train_geometry(ctx, r, progress);
      progress << stage << ": " << t.summary << std::endl;
    });
  };
  train("train-geometry", out / "avatar", true);
  if (request.baseline) train("train-geometry --no-idn", out / "avatar_no_idn", false);

  // The evaluation on the held-out frames, beside idn_off, the --no-idn baseline (when trained) and
  // the oracle (synth's ground truth).
  timed("eval", fs::exists(out / "eval/metrics.json"), [&] {
    EvalRequest r;
    r.avatar = out / "avatar";
    r.dataset = subject;
    if (avatar_complete(out / "avatar_no_idn")) r.baseline = out / "avatar_no_idn";
    r.out = out / "eval/metrics.json";
    r.images = out / "eval/images";
    const auto e = evaluate_avatar(ctx, r, progress);
    (void)e;
  });

  // 3. The texture: the colour field on the canonical mesh (into avatar/texture/).
  const fs::path avatar = out / "avatar";
  timed("train-texture",
        fs::exists(avatar / "canonical_colors.ply") && fs::exists(avatar / "texture/metrics.json"), [&] {
          render::TrainTextureRequest r;
          r.dataset = subject;
          r.avatar = avatar;
          r.preset = request.texture_preset;
          r.config = request.texture_config;
          r.terminal = request.terminal;
          r.resume = fs::exists(avatar / "texture") && !request.force;
          r.force = request.force;
          const auto t = render::train_texture(ctx, r, progress);
          progress << "train-texture: " << t.summary << std::endl;
        });

  // 4. Animation on a real motion, and its glb as the export.
  if (request.motion.empty() || !fs::exists(request.motion)) {
    progress << "demo: no motion at " << request.motion.string()
             << " (Debian's assimp-testmodels): animation skipped" << std::endl;
  } else {
    timed("animate", fs::exists(out / "animation/animate.json") && fs::exists(out / "export/avatar.glb"),
          [&] {
            geometry::AnimateRequest r;
            r.avatar = avatar;
            r.motion = request.motion;
            r.out = out / "animation";
            r.last = request.motion_frames;
            r.views = {"front", "left"};
            r.resolution = 384;
            const auto a = geometry::animate_avatar(ctx, r, progress);
            fs::create_directories(out / "export");
            if (fs::exists(out / "animation/avatar.glb"))
              fs::copy_file(out / "animation/avatar.glb", out / "export/avatar.glb",
                            fs::copy_options::overwrite_existing);
            progress << "animate: " << a.summary << std::endl;
          });
  }

  // 4b. SMPL-X poses made here (the demo needs no file from outside for them): the built-in
  // sequence with another seed than the subject's, so every pose is new to the avatar; written as
  // a SMPL-X motion file and read back through the one motion loader, as a user's file would be.
  if (request.smplx_frames > 0) {
    timed("animate (SMPL-X)", fs::exists(out / "animation_smplx/animate.json"), [&] {
      const fs::path dir = out / "animation_smplx";
      fs::create_directories(dir);
      const geometry::SmplxMotion motion =
          builtin_motion(request.smplx_frames, request.seed + 1000, geometry::builtin_body());
      nlohmann::json frames = nlohmann::json::array();
      for (const auto& pose : motion.frames) frames.push_back(geometry::smplx_pose_to_json(pose));
      const fs::path motion_file = dir / "smplx_poses.json";
      write_file_atomically(motion_file, nlohmann::json{{"frames", frames},
                                                        {"fps", motion.fps > 0 ? motion.fps : 30.0},
                                                        {"up", "Y"},
                                                        {"metres_per_unit", 1.0}}
                                                 .dump(1) +
                                             "\n");
      geometry::AnimateRequest r;
      r.avatar = avatar;
      r.motion = motion_file;
      r.out = dir;
      r.fps = motion.fps > 0 ? motion.fps : 30.0;
      r.views = {"front"};
      r.resolution = 384;
      r.glb = false;  // the export is the BVH motion's
      const auto a = geometry::animate_avatar(ctx, r, progress);
      progress << "animate (SMPL-X): " << a.summary << std::endl;
    });
  }

  // The avatar's own acceptance: held-out inside/outside accuracy near the scans.
  try {
    const auto m = geometry::read_avatar_manifest(out / "avatar");
    if (m.results.contains("accuracy")) {
      const double a = m.results["accuracy"]["balanced"].get<double>();
      if (a < request.min_accuracy) {
        std::ostringstream s;
        s << "held-out balanced accuracy " << a << " < " << request.min_accuracy;
        report.failures.push_back(s.str());
      }
    }
  } catch (const std::exception& e) {
    report.failures.push_back(std::string("avatar: ") + e.what());
  }

  // 5. Timings, the device, the report.
  nlohmann::json stages = nlohmann::json::object();
  double total = 0;
  for (const auto& s : report.stages) {
    stages[s.stage] = {{"seconds", s.seconds}, {"skipped", s.skipped}};
    total += s.seconds;
  }
  write_file_atomically(out / "timings.json",
                        nlohmann::json{{"stages", stages}, {"total_seconds", total}}.dump(2) + "\n");
  const auto& d = ctx.device();
  write_file_atomically(out / "device.json",
                        nlohmann::json{{"device", d.name},
                                       {"type", d.type_name()},
                                       {"platform", d.platform_name},
                                       {"compute_units", d.compute_units},
                                       {"global_memory_gib", double(d.global_mem_bytes) / double(1ull << 30)},
                                       {"cpu", host_cpu_model()}}
                                .dump(2) +
                            "\n");
  ReportRequest rr;
  rr.dir = out;
  const ReportSummary summary = write_report(rr);
  for (const auto& c : summary.checks)
    if (!c.pass) {
      std::ostringstream s;
      s << c.name << " " << c.value << " (must be " << c.relation << " " << c.threshold << ")";
      report.failures.push_back(s.str());
    }
  for (const auto& p : summary.problems) report.failures.push_back(p);
  std::ostringstream s;
  s << "demo: " << out.string() << "/report.html; stages ";
  for (const auto& st : report.stages) s << st.stage << (st.skipped ? " (done before)" : "") << ", ";
  s << "total " << total << " s";
  if (!summary.not_built.empty())
    s << "; not built yet: " << summary.not_built.size() << " part(s), named in the report";
  report.summary = s.str();
  return report;
}

}  // namespace ctrlavatar
