// `ctrlavatar extract`: network file → hierarchical grid → device marching → PLY. See extract.hpp.
#include "host/stages/extract.hpp"

#include <chrono>
#include <cstdio>
#include <fstream>
#include <set>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "geometry/avatar/avatar_folder.hpp"
#include "geometry/avatar/body_hands.hpp"
#include "geometry/avatar/canonical_checks.hpp"
#include "geometry/io/load_error.hpp"
#include "geometry/io/ply_io.hpp"
#include "geometry/mesh/mesh_decimation.hpp"
#include "geometry/mesh/metrics.hpp"
#include "nn/checkpoint.hpp"
#include "nn/mlp.hpp"
#include "nn/optimizer.hpp"
#include "nn/parameters.hpp"

namespace ctrlavatar::geometry {
namespace fs = std::filesystem;
namespace {

// The keep rule's margin (logits per unit of the box) when the NETWORK file gives none: on a network
// fitted to the built-in body, 0, 10 and 30 missed crossing cells that dense evaluation finds at 128³
// and 100 missed none at 128³ and 256³ (bench_extract, docs/performance.md), at 1/35 of the dense
// points at 256³.
constexpr double kDefaultNetworkMargin = 100.0;

struct NetworkFile {
  std::filesystem::path config, checkpoint;
  GridBox box;
  double level = 0, margin = 0;
  bool inside_positive = true;
};

NetworkFile read_network_file(const std::filesystem::path& file) {
  const std::string name = file.string();
  std::ifstream in(file);
  if (!in) throw LoadError(name, "file", "cannot be opened");
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw LoadError(name, "file", std::string("not JSON: ") + e.what());
  }
  if (!j.is_object()) throw LoadError(name, "file", "must be a JSON object");
  static const std::set<std::string> known{"config", "checkpoint", "box", "level", "inside", "margin"};
  for (const auto& item : j.items())
    if (!known.count(item.key()))
      throw LoadError(name, item.key(), "unknown key (config, checkpoint, box, level, inside, margin)");
  const auto dir = file.parent_path();
  NetworkFile n;
  for (const char* key : {"config", "checkpoint"}) {
    if (!j.contains(key) || !j[key].is_string() || j[key].get<std::string>().empty())
      throw LoadError(name, key, "missing, or not a path");
    std::filesystem::path p = j[key].get<std::string>();
    if (p.is_relative()) p = dir / p;
    (std::string(key) == "config" ? n.config : n.checkpoint) = p;
  }
  const auto& box = j.value("box", nlohmann::json());
  auto corner = [&](size_t c) {
    if (!box.is_array() || box.size() != 2 || !box[c].is_array() || box[c].size() != 3)
      throw LoadError(name, "box", "must be [[x0, y0, z0], [x1, y1, z1]]");
    Eigen::Vector3d v;
    for (int a = 0; a < 3; ++a) {
      if (!box[c][static_cast<size_t>(a)].is_number())
        throw LoadError(name, "box", "coordinates must be numbers");
      v[a] = box[c][static_cast<size_t>(a)].get<double>();
    }
    return v;
  };
  n.box.lower = corner(0);
  n.box.upper = corner(1);
  for (int a = 0; a < 3; ++a)
    if (!(n.box.upper[a] > n.box.lower[a]))
      throw LoadError(name, "box", "the second corner must exceed the first on every axis");
  auto number = [&](const char* key, double fallback) {
    if (!j.contains(key)) return fallback;
    if (!j[key].is_number()) throw LoadError(name, key, "must be a number");
    return j[key].get<double>();
  };
  n.level = number("level", 0.0);
  n.margin = number("margin", kDefaultNetworkMargin);
  if (!(n.margin >= 0)) throw LoadError(name, "margin", "must be ≥ 0");
  if (j.contains("inside")) {
    const auto& s = j["inside"];
    if (!s.is_string() || (s != "positive" && s != "negative"))
      throw LoadError(name, "inside", "must be \"positive\" or \"negative\"");
    n.inside_positive = s == "positive";
  }
  return n;
}

std::string fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace

ExtractReport extract_mesh(ocl::Context& ctx, const ExtractRequest& request, std::ostream& progress) {
  const auto start = std::chrono::steady_clock::now();
  if (fs::is_directory(request.network)) {
    // An avatar folder: its occupancy field in its own box, with its preset's keep margin.
    LoadedAvatar avatar = load_avatar(ctx, request.network);
    TriangleMesh mesh;
    ExtractReport report = extract_avatar_mesh(ctx, avatar.model->occupancy(), avatar.body, avatar.manifest,
                                               request, progress, &mesh);
    const CanonicalChecks checks = check_canonical_mesh(mesh_vertices(mesh), mesh_triangles(mesh),
                                                        avatar.body, report.area, report.area_discarded);
    report.summary += "\ncanonical mesh checks: " + canonical_checks_summary(checks);
    report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return report;
  }
  const NetworkFile net = read_network_file(request.network);
  nn::MlpConfig cfg;
  try {
    cfg = nn::MlpConfig::load(net.config);
  } catch (const std::exception& e) {
    throw LoadError(net.config.string(), "config", e.what());
  }
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  nn::Adam adam(ctx, store);
  nn::load_checkpoint(ctx, net.checkpoint, store, adam, cfg.to_json());
  FieldSurface surface;
  surface.box = net.box;
  surface.level = net.level;
  surface.inside_positive = net.inside_positive;
  surface.margin = net.margin;
  ExtractReport report = extract_network_mesh(ctx, mlp, surface, request, progress);
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return report;
}

ExtractReport extract_network_mesh(ocl::Context& ctx, nn::Mlp& mlp, const FieldSurface& surface,
                                   const ExtractRequest& request, std::ostream& progress,
                                   TriangleMesh* written) {
  NetworkField field(ctx, mlp);
  return extract_field_mesh(ctx, field, field.fused(), surface, request, progress, written);
}

ExtractReport extract_avatar_mesh(ocl::Context& ctx, nn::Mlp& occupancy, const CanonicalBody& body,
                                  const AvatarManifest& manifest, const ExtractRequest& request,
                                  std::ostream& progress, TriangleMesh* written) {
  FieldSurface surface;
  surface.box.lower = Eigen::Vector3d(manifest.box_lower[0], manifest.box_lower[1], manifest.box_lower[2]);
  surface.box.upper = Eigen::Vector3d(manifest.box_upper[0], manifest.box_upper[1], manifest.box_upper[2]);
  surface.margin = manifest.preset.extraction.margin;
  NetworkField network(ctx, occupancy);
  if (manifest.preset.extraction.hands != "body")
    return extract_field_mesh(ctx, network, network.fused(), surface, request, progress, written);
  // The body's slope in logits per metre: the keep rule's margin (100 when it is 0).
  BodyHandsField field(ctx, network, body, surface.margin > 0 ? surface.margin : 100.0);
  ExtractReport report = extract_field_mesh(ctx, field, network.fused(), surface, request, progress, written);
  report.summary += "; the hands are the body's past the wrists (" + std::to_string(field.points_blended()) +
                    " values blended)";
  return report;
}

ExtractReport extract_field_mesh(ocl::Context& ctx, GridField& field, bool fused, const FieldSurface& surface,
                                 const ExtractRequest& request, std::ostream& progress,
                                 TriangleMesh* written) {
  const auto start = std::chrono::steady_clock::now();
  ExtractReport report;
  report.fused_forward = fused;
  report.budget = MemoryBudget::for_device(ctx.device());
  OccupancyGridOptions options;
  options.box = surface.box;
  options.base_resolution = std::min(request.base_resolution, request.resolution);
  options.resolution = request.resolution;
  options.level = surface.level;
  options.inside_positive = surface.inside_positive;
  options.lipschitz_margin = surface.margin;
  const OccupancyGrid grid = evaluate_occupancy_grid(
      ctx, field, options, report.budget, report.allocations, [&](const GridLevelStats& s) {
        progress << "level " << s.resolution << "³: " << s.cells << " cells, " << s.cells_kept << " kept, "
                 << s.points_evaluated << " points evaluated, " << fixed(s.seconds, 3) << " s\n";
      });
  MarchingOptions marching;
  marching.keep_all_components = request.all_components;
  MarchedMesh mesh = march_occupancy_grid(ctx, grid, &field, marching, report.budget, report.allocations);
  report.marched_vertices = static_cast<size_t>(mesh.vertices.rows());
  double decimation_seconds = 0;
  if (request.decimate_to > 0 && report.marched_vertices > request.decimate_to) {
    // Collapses move vertices: the normals are the decimated surface's own (area-weighted).
    const auto t0 = std::chrono::steady_clock::now();
    DecimationOptions d;
    d.target_vertices = request.decimate_to;
    decimate(mesh.vertices, mesh.triangles, d);
    mesh.normals = vertex_normals(mesh.vertices, mesh.triangles);
    decimation_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    progress << "decimated " << report.marched_vertices << " → " << mesh.vertices.rows() << " vertices, "
             << fixed(decimation_seconds, 2) << " s\n";
  }

  report.levels = grid.levels;
  report.points_evaluated = grid.points_evaluated;
  report.dense_points = grid.dense_points();
  report.boundary_inside_nodes = grid.boundary_inside_nodes;
  report.vertices = static_cast<size_t>(mesh.vertices.rows());
  report.triangles = static_cast<size_t>(mesh.triangles.rows());
  report.components = mesh.components;
  report.components_discarded = mesh.components_discarded;
  report.area = mesh.area;
  report.area_discarded = mesh.area_discarded;
  report.fallback_normals = mesh.fallback_normals;
  if (grid.boundary_inside_nodes > 0)
    report.warnings.push_back("the surface reaches the box at " + std::to_string(grid.boundary_inside_nodes) +
                              " boundary node(s); it was closed there (enlarge the box to avoid the cap)");
  if (mesh.components_discarded > 0)
    report.warnings.push_back("kept the largest of " + std::to_string(mesh.components) +
                              " components; discarded " + std::to_string(mesh.triangles_discarded) +
                              " triangles of area " + fixed(mesh.area_discarded, 6) + " (" +
                              fixed(100.0 * mesh.area_discarded / (mesh.area + mesh.area_discarded), 2) +
                              "%; --all-components keeps them)");
  if (mesh.fallback_normals > 0)
    report.warnings.push_back(std::to_string(mesh.fallback_normals) +
                              " vertex normal(s) from faces (zero or non-finite gradient)");
  for (const auto& w : report.warnings) progress << "warning: " << w << '\n';

  TriangleMesh out;
  out.positions.resize(3 * report.vertices);
  out.normals.resize(3 * report.vertices);
  for (size_t v = 0; v < report.vertices; ++v)
    for (int a = 0; a < 3; ++a) {
      out.positions[3 * v + static_cast<size_t>(a)] =
          static_cast<float>(mesh.vertices(static_cast<Eigen::Index>(v), a));
      out.normals[3 * v + static_cast<size_t>(a)] =
          static_cast<float>(mesh.normals(static_cast<Eigen::Index>(v), a));
    }
  out.triangles.resize(3 * report.triangles);
  for (size_t t = 0; t < report.triangles; ++t)
    for (int a = 0; a < 3; ++a)
      out.triangles[3 * t + static_cast<size_t>(a)] =
          static_cast<std::uint32_t>(mesh.triangles(static_cast<Eigen::Index>(t), a));
  write_ply(request.out, out);
  if (written) *written = std::move(out);

  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  report.summary = std::to_string(report.vertices) + " vertices, " + std::to_string(report.triangles) +
                   " triangles at " + std::to_string(request.resolution) + "³" +
                   (report.vertices != report.marched_vertices
                        ? " (decimated from " + std::to_string(report.marched_vertices) + ")"
                        : "") +
                   "; " + std::to_string(report.points_evaluated) +
                   " points evaluated (dense: " + std::to_string(report.dense_points) + ", " +
                   fixed(double(report.dense_points) / double(report.points_evaluated), 1) +
                   "× fewer); largest device buffer " +
                   fixed(double(report.allocations.largest_buffer_bytes) / 1048576.0, 1) + " MiB of " +
                   fixed(double(report.budget.max_alloc_bytes) / 1048576.0, 0) + "; " +
                   fixed(report.seconds, 2) + " s";
  return report;
}

}  // namespace ctrlavatar::geometry
