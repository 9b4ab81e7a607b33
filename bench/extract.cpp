// Extraction (geometry/mesh/occupancy_grid + marching_cubes): points evaluated by the hierarchical
// grid against dense evaluation (counted, not run densely), on a body-like field — a stick figure
// of 20 capsules, ten of them fingers 1.6 cm thick, in a 2 m box (Lipschitz 1, so margin 1 is the
// guaranteed-safe rule and margin 0 is sign changes + one-cell dilation) — at 256³ and 512³; the
// device marching alone; and the reference occupancy network's forward per point (8 × 512, PE4,
// skip), whose GFLOP/s times the points gives the network's share of an extraction.
// Checked: hierarchical = dense at 128³ and 256³ (no crossing cell missed, the same triangles), both
// margins; the network's values finite.
// Then a network fitted to the built-in body (geometry/mesh/occupancy_fit.hpp: winding-number
// labels, BCE + Adam, fixed steps): the fit's CD to the body (all and hands), hierarchical vs dense
// at 128³ and 256³ (crossings missed, same triangles: a failure is an error), points at 256³ and
// 512³, time per stage (levels, of which the network; marching; normals) and the network's GFLOP/s
// in the grid beside the FMA peak measured in the same run. The reference 8 × 512 is too slow to fit
// on this CPU in a bench (one Adam step of it is timed and the fit's projected time printed): the
// fitted network keeps the reference's depth, skip and encoding at width kBodyHidden.
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>

#include "bench/harness.hpp"
#include "geometry/body/builtin_body.hpp"
#include "geometry/mesh/marching_cubes.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/occupancy_fit.hpp"
#include "geometry/mesh/occupancy_grid.hpp"
#include "nn/flops.hpp"
#include "nn/mlp.hpp"
#include "nn/tensor.hpp"

#include <nlohmann/json.hpp>

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

struct Capsule {
  Eigen::Vector3d a, b;
  double r;
};

std::vector<Capsule> stick_figure() {
  std::vector<Capsule> c = {
      {{0, 0.1, 0}, {0, 0.55, 0}, 0.14},  // torso
      {{0, 0.72, 0}, {0, 0.8, 0}, 0.1},   // head
      {{-0.09, 0.05, 0}, {-0.12, -0.85, 0}, 0.07},
      {{0.09, 0.05, 0}, {0.12, -0.85, 0}, 0.07},  // legs
      {{-0.2, 0.5, 0}, {-0.62, 0.2, 0}, 0.045},
      {{0.2, 0.5, 0}, {0.62, 0.2, 0}, 0.045},  // arms
      {{-0.62, 0.2, 0}, {-0.68, 0.14, 0}, 0.035},
      {{0.62, 0.2, 0}, {0.68, 0.14, 0}, 0.035},  // palms
  };
  for (int side = -1; side <= 1; side += 2)
    for (int f = 0; f < 5; ++f) {  // fingers: 8 mm radius, 2 cm apart
      const Eigen::Vector3d base(side * 0.68, 0.14, -0.04 + 0.02 * f);
      c.push_back({base, base + Eigen::Vector3d(side * 0.07, -0.05, 0), 0.008});
    }
  return c;
}

CallbackField figure_field() {
  const auto caps = stick_figure();
  return CallbackField([caps](const double* p, size_t n, double* out) {
    for (size_t i = 0; i < n; ++i) {
      const Eigen::Vector3d x(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
      double best = -1e9;
      for (const auto& c : caps) {
        const Eigen::Vector3d ab = c.b - c.a;
        const double t = std::clamp((x - c.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
        best = std::max(best, c.r - (x - (c.a + t * ab)).norm());
      }
      out[i] = best;
    }
  });
}

OccupancyGridOptions grid_options(int resolution, double margin) {
  OccupancyGridOptions o;
  o.box.lower = Eigen::Vector3d(-1, -1, -1);
  o.box.upper = Eigen::Vector3d(1, 1, 1);
  o.base_resolution = 32;
  o.resolution = resolution;
  o.lipschitz_margin = margin;
  return o;
}

// Counts the time and points of the network passes inside the grid (values only).
class TimedField : public WrappedField {
 public:
  explicit TimedField(GridField& inner) : WrappedField(inner) {}
  void values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
              AllocationLog& log) override {
    const auto t0 = std::chrono::steady_clock::now();
    inner_.values(ctx, xyz, n, capacity, values, log);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    points += n;
  }
  void gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                 AllocationLog& log) override {
    inner_.gradients(ctx, xyz, n, capacity, gradients, log);
  }
  double seconds = 0;
  size_t points = 0;
};

// Eigen's == on matrices of different sizes is undefined: compare the sizes first.
bool same_mesh(const MarchedMesh& a, const MarchedMesh& b) {
  return a.triangles.rows() == b.triangles.rows() && a.vertices.rows() == b.vertices.rows() &&
         a.triangles == b.triangles && a.vertices == b.vertices;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TriangleMesh to_triangle_mesh(const Vertices& v, const Triangles& t) {
  TriangleMesh m;
  for (Eigen::Index i = 0; i < v.rows(); ++i)
    for (int a = 0; a < 3; ++a) m.positions.push_back(static_cast<float>(v(i, a)));
  for (Eigen::Index i = 0; i < t.rows(); ++i)
    for (int a = 0; a < 3; ++a) m.triangles.push_back(static_cast<std::uint32_t>(t(i, a)));
  return m;
}

// The fitted network's width (the reference's depth 8, skip at 4, PE4, Softplus(100), weight norm,
// geometric init): 512 would take hours to fit here (see the reference-step row).
constexpr size_t kBodyHidden = 64;

}  // namespace

int main(int argc, char** argv) {
  const auto opt = bench::parse_options(
      argc, argv, "bench_extract: hierarchical occupancy grid, device marching, occupancy network forward");
  try {
    auto ctx = ocl::Context::create(opt.device);
    bench::Report report("bench_extract", ctx->device());
    const MemoryBudget budget = MemoryBudget::for_device(ctx->device());

    // Check: hierarchical = dense at 128³ (quick) or 256³, both margins: the crossing cells dense
    // evaluation finds that the refinement missed (must be none), and the same triangles.
    std::map<std::pair<int, int>, std::string> versus_dense;
    for (int resolution : opt.quick ? std::vector<int>{128} : std::vector<int>{128, 256}) {
      auto field = figure_field();
      AllocationLog log;
      auto dense_options = grid_options(resolution, 0.0);
      dense_options.base_resolution = resolution;
      const auto dense_grid = evaluate_occupancy_grid(*ctx, field, dense_options, budget, log);
      MarchingOptions all;
      all.keep_all_components = true;
      const auto dense_mesh = march_occupancy_grid(*ctx, dense_grid, nullptr, all, budget, log);
      for (int margin : {0, 1}) {
        const auto hier_grid =
            evaluate_occupancy_grid(*ctx, field, grid_options(resolution, margin), budget, log);
        size_t missed = 0;
        for (std::uint32_t c : dense_grid.cells)
          missed += !std::binary_search(hier_grid.cells.begin(), hier_grid.cells.end(), c);
        const auto mesh = march_occupancy_grid(*ctx, hier_grid, nullptr, all, budget, log);
        const bool same = same_mesh(mesh, dense_mesh);
        if (!same || missed)
          throw std::runtime_error("hierarchical ≠ dense at " + std::to_string(resolution) + "³, margin " +
                                   std::to_string(margin));
        versus_dense[{resolution, margin}] = "; vs dense: " + std::to_string(missed) + " of " +
                                             std::to_string(dense_grid.cells.size()) +
                                             " crossing cells missed, same triangles";
      }
    }
    for (int resolution : opt.quick ? std::vector<int>{128} : std::vector<int>{256, 512})
      for (double margin : {0.0, 1.0}) {
        auto field = figure_field();
        AllocationLog log;
        OccupancyGrid grid;
        const double ms = bench::median_host_ms(
            [&] {
              grid = evaluate_occupancy_grid(*ctx, field, grid_options(resolution, margin), budget, log);
            },
            0, 1);
        const double ratio = double(grid.dense_points()) / double(grid.points_evaluated);
        const std::string size = std::to_string(resolution) + "³, margin " + std::to_string(int(margin)) +
                                 ": " + std::to_string(grid.points_evaluated) + " points of " +
                                 std::to_string(grid.dense_points()) + " dense (1/" +
                                 std::to_string(int(ratio)) + "), " + std::to_string(grid.cells.size()) +
                                 " cells" + versus_dense[{resolution, int(margin)}];
        // Bytes: 4 per point evaluated (the value) — the grid's traffic; no FLOPs (the field is the host's).
        report.add(bench::Row{"hierarchical grid (stick figure)", size, "host", 0,
                              4.0 * double(grid.points_evaluated), ms, "itself", 0, true});
        MarchingOptions marching;
        MarchedMesh mesh;
        const double mc_ms = bench::median_host_ms(
            [&] { mesh = march_occupancy_grid(*ctx, grid, nullptr, marching, budget, log); }, 1, 3);
        // Bytes: 32 per cell read (corners) + 12 per triangle corner key written.
        report.add(bench::Row{"marching (device kernels + host scan/sort)",
                              std::to_string(grid.cells.size()) + " cells → " +
                                  std::to_string(mesh.triangles.rows()) + " triangles",
                              "device", 0,
                              32.0 * double(grid.cells.size()) + 36.0 * double(mesh.triangles.rows()), mc_ms,
                              "itself", 0, true});
      }

    // Marching alone on a dense grid: the sphere 0.6 − |x| at 256³ (the same grid
    // bench/peers/skimage_marching.py gives scikit-image). Bytes: the 4·(R+1)³ of the grid a dense
    // marcher reads, for both rows, so their GB/s ratio is the speed ratio (ours reads the crossing
    // cells only: the grid evaluation already classified the cells).
    {
      const int R = opt.quick ? 64 : 256;
      CallbackField sphere([](const double* p, size_t n, double* out) {
        for (size_t i = 0; i < n; ++i)
          out[i] = 0.6 -
                   std::sqrt(p[3 * i] * p[3 * i] + p[3 * i + 1] * p[3 * i + 1] + p[3 * i + 2] * p[3 * i + 2]);
      });
      auto o = grid_options(R, 0.0);
      o.base_resolution = R;
      AllocationLog log;
      const auto grid = evaluate_occupancy_grid(*ctx, sphere, o, budget, log);
      MarchingOptions marching;
      MarchedMesh mesh;
      const double ms = bench::median_host_ms(
          [&] { mesh = march_occupancy_grid(*ctx, grid, nullptr, marching, budget, log); }, 1, 3);
      const double bytes = 4.0 * std::pow(double(R + 1), 3);
      std::string reference = "itself";
      double reference_rate = 0;
      const char* env = std::getenv("CTRLAVATAR_EXTRACT_SKIMAGE_JSON");
      const auto peer =
          env ? std::filesystem::path(env)
              : std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "bench/results/extract_skimage.json";
      if (std::filesystem::exists(peer)) {
        std::ifstream in(peer);
        const auto j = nlohmann::json::parse(in);
        for (const auto& r : j.at("rows"))
          if (r.at("key") == "marching " + std::to_string(R)) {
            bench::Row row{"scikit-image " + j.value("skimage", std::string("?")) + " marching_cubes (peer)",
                           std::to_string(R) + "³ dense sphere → " +
                               std::to_string(r.at("triangles").get<long>()) + " triangles",
                           "host",
                           0,
                           bytes,
                           r.at("ms").get<double>(),
                           "itself",
                           0,
                           false};
            reference = row.kernel;
            reference_rate = row.gbps();
            report.add(row);
          }
      }
      report.add(bench::Row{"marching alone (tetrahedral split)",
                            std::to_string(R) + "³ dense sphere, " + std::to_string(grid.cells.size()) +
                                " crossing cells → " + std::to_string(mesh.triangles.rows()) + " triangles",
                            "device", 0, bytes, ms, reference, reference_rate, true});
    }

    // The reference occupancy network: forward of P points (value only, the grid's pass).
    const auto cfg =
        nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn/configs/occupancy.json");
    nn::ParameterStore store;
    nn::Mlp mlp(*ctx, store, cfg);
    store.allocate(*ctx);
    mlp.initialize(*ctx, 1);
    NetworkField net(*ctx, mlp);
    const size_t P = opt.quick ? 1024 : 4096;
    std::vector<float> xyz(3 * P), values(P);
    for (size_t i = 0; i < 3 * P; ++i) xyz[i] = float(std::sin(double(i) * 0.37));
    AllocationLog log;
    double flops = 0;
    for (const auto& [in, out] : cfg.layer_shapes()) flops += 2.0 * double(P) * double(in) * double(out);
    const double ms =
        bench::median_host_ms([&] { net.values(*ctx, xyz.data(), P, P, values.data(), log); }, 1, 3);
    for (float v : values)
      if (!std::isfinite(v)) throw std::runtime_error("occupancy network: non-finite value");
    report.add(bench::Row{"occupancy network forward (8×512, PE4, skip)", std::to_string(P) + " points",
                          "device", flops, 4.0 * double(P) * 4, ms, "itself", 0, true});
    // ---- the FMA peak of this run ----
    const double peak = bench::add_fma_peak(*ctx, opt, report);

    // ---- a network fitted to the built-in body ----
    {
      const auto& body = builtin_body().body;
      // Centred on its box (the network's frequencies see coordinates about 0); a cube 5 cm larger
      // than the body on every side.
      const Eigen::RowVector3d lo = body.template_vertices.colwise().minCoeff(),
                               hi = body.template_vertices.colwise().maxCoeff();
      const Eigen::RowVector3d centre = 0.5 * (lo + hi);
      const double half = 0.5 * (hi - lo).maxCoeff() + 0.05;
      const Vertices centred = body.template_vertices.rowwise() - centre;
      const TriangleMesh body_mesh = to_triangle_mesh(centred, body.triangles);
      std::vector<std::uint8_t> body_labels;
      for (auto p : body.part_labels) body_labels.push_back(static_cast<std::uint8_t>(p));
      GridBox box;
      box.lower = Eigen::Vector3d::Constant(-half);
      box.upper = Eigen::Vector3d::Constant(half);

      auto reference_json =
          nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn/configs/occupancy.json")
              .to_json();
      auto body_json = reference_json;
      body_json["hidden"] = opt.quick ? 32 : kBodyHidden;
      if (opt.quick) {
        body_json["layers"] = 4;
        body_json["skip"] = {2};
      }
      body_json["bias"] = 0.5;  // geometric init: a sphere of radius 0.5 m to start from
      const auto body_cfg = nn::MlpConfig::from_json(body_json);
      OccupancyFitOptions fit;
      fit.box = box;
      fit.seed = 5;
      fit.pool_points = opt.quick ? (size_t{1} << 14) : (size_t{1} << 19);
      fit.batch = opt.quick ? 1024 : 8192;
      fit.steps = opt.quick ? 60 : 2000;
      fit.lr = 2e-3f;
      fit.sigmas = {0.003, 0.01, 0.05};

      // One Adam step of the reference 8 × 512 on the same data (the fit it would need: fit.steps of them).
      if (!opt.quick) {
        auto ref_cfg = nn::MlpConfig::from_json(reference_json);
        nn::ParameterStore ref_store;
        nn::Mlp ref_mlp(*ctx, ref_store, ref_cfg);
        ref_store.allocate(*ctx);
        ref_mlp.initialize(*ctx, 1);
        OccupancyFitOptions one = fit;
        one.pool_points = one.batch;
        one.steps = 2;
        one.accuracy_points = 0;
        const auto r = fit_occupancy(*ctx, ref_mlp, ref_store, body_mesh, one);
        const double step_ms = 1e3 * r.seconds / double(r.steps);
        report.add(bench::Row{"reference 8×512 fit: one Adam step (not fitted here)",
                              std::to_string(fit.batch) + " points; " + std::to_string(fit.steps) +
                                  " steps would take " +
                                  std::to_string(int(step_ms * double(fit.steps) / 60000.0)) + " min",
                              "device", 3.0 * nn::mlp_flops(ref_cfg).linear_forward * double(fit.batch), 0,
                              step_ms, "fma float16 (peak)", peak, false});
      }

      nn::ParameterStore body_store;
      nn::Mlp body_mlp(*ctx, body_store, body_cfg);
      body_store.allocate(*ctx);
      body_mlp.initialize(*ctx, 1);
      const auto fitted = fit_occupancy(*ctx, body_mlp, body_store, body_mesh, fit);
      const double fwd_flops = nn::mlp_flops(body_cfg).linear_forward;
      const std::string net_name =
          std::to_string(body_cfg.layers) + "×" + std::to_string(body_cfg.hidden) + " PE4 skip";
      std::cout << "body fit (" << net_name << "): " << fitted.steps << " steps of " << fit.batch
                << " points in " << fitted.seconds << " s, BCE " << fitted.first_loss << " -> "
                << fitted.final_loss << ", pool accuracy " << fitted.pool_accuracy << '\n';
      report.add(bench::Row{"fit to the built-in body (" + net_name + ")",
                            std::to_string(fitted.steps) + " Adam steps × " + std::to_string(fit.batch) +
                                " points, BCE " + std::to_string(fitted.first_loss) + " → " +
                                std::to_string(fitted.final_loss) + ", accuracy " +
                                std::to_string(fitted.pool_accuracy),
                            "device", 3.0 * fwd_flops * double(fit.batch) * double(fitted.steps), 0,
                            1e3 * fitted.seconds, "fma float16 (peak)", peak, false});

      NetworkField network(*ctx, body_mlp);
      auto body_grid = [&](int resolution, int base, double margin) {
        OccupancyGridOptions o;
        o.box = box;
        o.base_resolution = base;
        o.resolution = resolution;
        o.lipschitz_margin = margin;  // logit units per metre; 0 is the extract default
        return o;
      };
      MarchingOptions all;
      all.keep_all_components = true;
      // Hierarchical vs dense on the fitted network (dense is affordable for this width), up a
      // ladder of margins: nobody knows a fitted network's Lipschitz bound, so the margin that loses
      // nothing is measured. A larger margin keeps a superset of cells at every level, so the
      // misses only fall up the ladder: each resolution climbs from the margin the previous one
      // ended at and stops at the first that misses nothing. The rows below use where it ended (the
      // top of the ladder if it never got to zero; the rows then say what was missed).
      const std::vector<double> margins = {0, 10, 30, 100, 300};
      size_t rung = 0;
      std::map<std::pair<int, double>, std::string> body_vs_dense;
      size_t missed_at_margin = 0;
      for (int resolution : opt.quick ? std::vector<int>{64} : std::vector<int>{128, 256}) {
        AllocationLog body_log;
        const auto dense =
            evaluate_occupancy_grid(*ctx, network, body_grid(resolution, resolution, 0.0), budget, body_log);
        const auto dm = march_occupancy_grid(*ctx, dense, nullptr, all, budget, body_log);
        const auto dl = march_occupancy_grid(*ctx, dense, nullptr, MarchingOptions{}, budget, body_log);
        for (; rung < margins.size(); ++rung) {
          const double margin = margins[rung];
          const auto hier =
              evaluate_occupancy_grid(*ctx, network, body_grid(resolution, 32, margin), budget, body_log);
          size_t missed = 0;
          for (std::uint32_t c : dense.cells)
            missed += !std::binary_search(hier.cells.begin(), hier.cells.end(), c);
          const auto hm = march_occupancy_grid(*ctx, hier, nullptr, all, budget, body_log);
          const auto hl = march_occupancy_grid(*ctx, hier, nullptr, MarchingOptions{}, budget, body_log);
          missed_at_margin = missed;
          const std::string text = "; vs dense: " + std::to_string(missed) + " of " +
                                   std::to_string(dense.cells.size()) + " crossing cells missed, " +
                                   (same_mesh(dm, hm) ? "same triangles" : "different triangles") +
                                   " (largest component: " + (same_mesh(dl, hl) ? "same" : "different") + ")";
          body_vs_dense[{resolution, margin}] = text;
          std::cout << "fitted body " << resolution << "³, margin " << margin << ": " << hier.points_evaluated
                    << " points" << text << '\n';
          report.add(bench::Row{"fitted body: hierarchical vs dense",
                                std::to_string(resolution) + "³, margin " + std::to_string(int(margin)) +
                                    ": " + std::to_string(hier.points_evaluated) + " of " +
                                    std::to_string(dense.points_evaluated) + " points" + text,
                                "device", 0, 4.0 * double(hier.points_evaluated),
                                1e3 *
                                    [&] {
                                      double t = 0;
                                      for (const auto& l : hier.levels) t += l.seconds;
                                      return t;
                                    }(),
                                "itself", 0, missed == 0});
          if (missed == 0) break;
        }
        rung = std::min(rung, margins.size() - 1);
      }
      const double margin = margins[rung];
      if (opt.quick && missed_at_margin != 0)
        throw std::runtime_error("fitted body: every margin up to " + std::to_string(margins.back()) +
                                 " misses crossings");
      for (int resolution : opt.quick ? std::vector<int>{64} : std::vector<int>{256, 512}) {
        TimedField timed(network);
        AllocationLog body_log;
        const auto t0 = std::chrono::steady_clock::now();
        const auto grid =
            evaluate_occupancy_grid(*ctx, timed, body_grid(resolution, 32, margin), budget, body_log);
        const double grid_s = seconds_since(t0);
        const auto t1 = std::chrono::steady_clock::now();
        MarchingOptions largest;
        const auto bare = march_occupancy_grid(*ctx, grid, nullptr, largest, budget, body_log);
        const double march_s = seconds_since(t1);
        const auto t2 = std::chrono::steady_clock::now();
        const auto mesh = march_occupancy_grid(*ctx, grid, &network, largest, budget, body_log);
        const double normals_s = seconds_since(t2) - march_s;
        MetricsOptions mo;
        const auto metrics = compare_meshes(to_triangle_mesh(mesh.vertices, mesh.triangles), body_mesh, mo,
                                            ctx.get(), {}, body_labels);
        std::string cd;
        for (const auto& r : metrics.regions) {
          char b[128];
          std::snprintf(b, sizeof b, "%s%s CD %.2f mm (CD-MAX %.1f)", cd.empty() ? "" : ", ",
                        r.region.c_str(), r.cd_mm, r.cd_max_mm);
          cd += b;
        }
        if (metrics.regions.size() < 3) cd += ", hands: no sample of the extraction lies nearest the hands";
        std::string levels;
        for (const auto& l : grid.levels) {
          char b[96];
          std::snprintf(b, sizeof b, "%s%d³ %zu pts %.2f s", levels.empty() ? "" : "; ", l.resolution,
                        l.points_evaluated, l.seconds);
          levels += b;
        }
        const double ratio = double(grid.dense_points()) / double(grid.points_evaluated);
        const std::string size = std::to_string(resolution) + "³, margin " + std::to_string(int(margin)) +
                                 ": " + std::to_string(grid.points_evaluated) + " of " +
                                 std::to_string(grid.dense_points()) + " dense (1/" +
                                 std::to_string(int(ratio)) + "), " + std::to_string(mesh.triangles.rows()) +
                                 " triangles; " + cd + body_vs_dense[{resolution, margin}];
        std::cout << "fitted body " << size << "\n  levels: " << levels << "\n  stages: grid " << grid_s
                  << " s (network " << timed.seconds << " s), marching " << march_s << " s, normals "
                  << normals_s << " s\n";
        report.add(bench::Row{"extraction of the fitted body (" + net_name + "): grid", size, "device",
                              fwd_flops * double(grid.points_evaluated), 4.0 * double(grid.points_evaluated),
                              1e3 * grid_s, "fma float16 (peak)", peak, true});
        report.add(bench::Row{"  of which the network (" + net_name + ")",
                              std::to_string(timed.points) + " points", "device",
                              fwd_flops * double(timed.points), 16.0 * double(timed.points),
                              1e3 * timed.seconds, "fma float16 (peak)", peak, true});
        report.add(bench::Row{"  marching (fitted body)", std::to_string(grid.cells.size()) + " cells",
                              "device", 0,
                              32.0 * double(grid.cells.size()) + 36.0 * double(bare.triangles.rows()),
                              1e3 * march_s, "itself", 0, true});
        report.add(bench::Row{"  normals (input Jacobian at the vertices)",
                              std::to_string(mesh.vertices.rows()) + " vertices", "device",
                              4.0 * fwd_flops * double(mesh.vertices.rows()), 0, 1e3 * normals_s,
                              "fma float16 (peak)", peak, true});
      }
    }

    report.print(std::cout);
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_extract: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
