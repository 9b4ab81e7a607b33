// Extraction (geometry/mesh/occupancy_grid + marching_cubes): points evaluated by the hierarchical
// grid against dense evaluation (counted, not run densely), on a body-like field — a stick figure
// of 20 capsules, ten of them fingers 1.6 cm thick, in a 2 m box (Lipschitz 1, so margin 1 is the
// guaranteed-safe rule and margin 0 is sign changes + one-cell dilation) — at 256³ and 512³; the
// device marching alone; and the reference occupancy network's forward per point (8 × 512, PE4,
// skip), whose GFLOP/s times the points gives the network's share of an extraction.
// Checked: hierarchical = dense at 128³ and 256³ (no crossing cell missed, the same triangles), both
// margins; the network's values finite.
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>

#include "bench/harness.hpp"
#include "geometry/mesh/marching_cubes.hpp"
#include "geometry/mesh/occupancy_grid.hpp"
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
      {{0, 0.1, 0}, {0, 0.55, 0}, 0.14},       // torso
      {{0, 0.72, 0}, {0, 0.8, 0}, 0.1},        // head
      {{-0.09, 0.05, 0}, {-0.12, -0.85, 0}, 0.07}, {{0.09, 0.05, 0}, {0.12, -0.85, 0}, 0.07},  // legs
      {{-0.2, 0.5, 0}, {-0.62, 0.2, 0}, 0.045}, {{0.2, 0.5, 0}, {0.62, 0.2, 0}, 0.045},      // arms
      {{-0.62, 0.2, 0}, {-0.68, 0.14, 0}, 0.035}, {{0.62, 0.2, 0}, {0.68, 0.14, 0}, 0.035},  // palms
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

}  // namespace

int main(int argc, char** argv) {
  const auto opt = bench::parse_options(argc, argv, "bench_extract: hierarchical occupancy grid, device marching, occupancy network forward");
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
        const auto hier_grid = evaluate_occupancy_grid(*ctx, field, grid_options(resolution, margin), budget, log);
        size_t missed = 0;
        for (std::uint32_t c : dense_grid.cells) missed += !std::binary_search(hier_grid.cells.begin(), hier_grid.cells.end(), c);
        const auto mesh = march_occupancy_grid(*ctx, hier_grid, nullptr, all, budget, log);
        const bool same = mesh.triangles == dense_mesh.triangles && mesh.vertices == dense_mesh.vertices;
        if (!same || missed) throw std::runtime_error("hierarchical ≠ dense at " + std::to_string(resolution) + "³, margin " + std::to_string(margin));
        versus_dense[{resolution, margin}] = "; vs dense: " + std::to_string(missed) + " of " + std::to_string(dense_grid.cells.size()) +
                                             " crossing cells missed, same triangles";
      }
    }
    for (int resolution : opt.quick ? std::vector<int>{128} : std::vector<int>{256, 512})
      for (double margin : {0.0, 1.0}) {
        auto field = figure_field();
        AllocationLog log;
        OccupancyGrid grid;
        const double ms = bench::median_host_ms([&] { grid = evaluate_occupancy_grid(*ctx, field, grid_options(resolution, margin), budget, log); }, 0, 1);
        const double ratio = double(grid.dense_points()) / double(grid.points_evaluated);
        const std::string size = std::to_string(resolution) + "³, margin " + std::to_string(int(margin)) + ": " +
                                 std::to_string(grid.points_evaluated) + " points of " + std::to_string(grid.dense_points()) +
                                 " dense (1/" + std::to_string(int(ratio)) + "), " + std::to_string(grid.cells.size()) + " cells" +
                                 versus_dense[{resolution, int(margin)}];
        // Bytes: 4 per point evaluated (the value) — the grid's traffic; no FLOPs (the field is the host's).
        report.add(bench::Row{"hierarchical grid (stick figure)", size, "host", 0, 4.0 * double(grid.points_evaluated), ms, "itself", 0, true});
        MarchingOptions marching;
        MarchedMesh mesh;
        const double mc_ms = bench::median_host_ms([&] { mesh = march_occupancy_grid(*ctx, grid, nullptr, marching, budget, log); }, 1, 3);
        // Bytes: 32 per cell read (corners) + 12 per triangle corner key written.
        report.add(bench::Row{"marching (device kernels + host scan/sort)",
                              std::to_string(grid.cells.size()) + " cells → " + std::to_string(mesh.triangles.rows()) + " triangles",
                              "device", 0, 32.0 * double(grid.cells.size()) + 36.0 * double(mesh.triangles.rows()), mc_ms, "itself", 0, true});
      }

    // Marching alone on a dense grid: the sphere 0.6 − |x| at 256³ (the same grid
    // bench/peers/skimage_marching.py gives scikit-image). Bytes: the 4·(R+1)³ of the grid a dense
    // marcher reads, for both rows, so their GB/s ratio is the speed ratio (ours reads the crossing
    // cells only: the grid evaluation already classified the cells).
    {
      const int R = opt.quick ? 64 : 256;
      CallbackField sphere([](const double* p, size_t n, double* out) {
        for (size_t i = 0; i < n; ++i) out[i] = 0.6 - std::sqrt(p[3 * i] * p[3 * i] + p[3 * i + 1] * p[3 * i + 1] + p[3 * i + 2] * p[3 * i + 2]);
      });
      auto o = grid_options(R, 0.0);
      o.base_resolution = R;
      AllocationLog log;
      const auto grid = evaluate_occupancy_grid(*ctx, sphere, o, budget, log);
      MarchingOptions marching;
      MarchedMesh mesh;
      const double ms = bench::median_host_ms([&] { mesh = march_occupancy_grid(*ctx, grid, nullptr, marching, budget, log); }, 1, 3);
      const double bytes = 4.0 * std::pow(double(R + 1), 3);
      std::string reference = "itself";
      double reference_rate = 0;
      const char* env = std::getenv("CTRLAVATAR_EXTRACT_SKIMAGE_JSON");
      const auto peer = env ? std::filesystem::path(env) : std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "bench/results/extract_skimage.json";
      if (std::filesystem::exists(peer)) {
        std::ifstream in(peer);
        const auto j = nlohmann::json::parse(in);
        for (const auto& r : j.at("rows"))
          if (r.at("key") == "marching " + std::to_string(R)) {
            bench::Row row{"scikit-image " + j.value("skimage", std::string("?")) + " marching_cubes (peer)",
                           std::to_string(R) + "³ dense sphere → " + std::to_string(r.at("triangles").get<long>()) + " triangles", "host", 0,
                           bytes, r.at("ms").get<double>(), "itself", 0, false};
            reference = row.kernel;
            reference_rate = row.gbps();
            report.add(row);
          }
      }
      report.add(bench::Row{"marching alone (tetrahedral split)",
                            std::to_string(R) + "³ dense sphere, " + std::to_string(grid.cells.size()) + " crossing cells → " +
                                std::to_string(mesh.triangles.rows()) + " triangles",
                            "device", 0, bytes, ms, reference, reference_rate, true});
    }

    // The reference occupancy network: forward of P points (value only, the grid's pass).
    const auto cfg = nn::MlpConfig::load(std::filesystem::path(CTRLAVATAR_SOURCE_DIR) / "nn/configs/occupancy.json");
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
    const double ms = bench::median_host_ms([&] { net.values(*ctx, xyz.data(), P, P, values.data(), log); }, 1, 3);
    for (float v : values)
      if (!std::isfinite(v)) throw std::runtime_error("occupancy network: non-finite value");
    report.add(bench::Row{"occupancy network forward (8×512, PE4, skip)", std::to_string(P) + " points", "device", flops,
                          4.0 * double(P) * 4, ms, "itself", 0, true});
    report.print(std::cout);
    if (!opt.json.empty()) report.write_json(opt.json);
  } catch (const std::exception& e) {
    std::cerr << "bench_extract: " << e.what() << '\n';
    return 1;
  }
  return 0;
}
