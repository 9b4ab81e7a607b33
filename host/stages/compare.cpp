#include "host/stages/compare.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>

#include "geometry/io/load_error.hpp"
#include "geometry/io/npy.hpp"
#include "geometry/io/obj_io.hpp"
#include "geometry/io/ply_io.hpp"
#include "host/base/atomic_file.hpp"

namespace ctrlavatar {

namespace {

geometry::TriangleMesh read_mesh(const std::filesystem::path& file) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  geometry::TriangleMesh m;
  if (ext == ".ply")
    m = geometry::read_ply(file);
  else if (ext == ".obj")
    m = geometry::read_obj(file);
  else
    throw geometry::LoadError(file.string(), "extension", "expected a .ply or .obj mesh, not '" + ext + "'");
  const auto problems = geometry::structural_problems(m);
  if (!problems.empty())
    throw geometry::LoadError(file.string(), problems.front().element, problems.front().message);
  if (m.triangle_count() == 0) throw geometry::LoadError(file.string(), "faces", "the mesh has no triangles");
  if (geometry::degenerate_triangles(m).size() == m.triangle_count())
    throw geometry::LoadError(
        file.string(), "faces",
        "every one of the " + std::to_string(m.triangle_count()) + " triangles has zero area");
  return m;
}

std::vector<std::uint8_t> read_labels(const std::filesystem::path& file, size_t vertices) {
  if (file.empty()) return {};
  const geometry::NpyArray a = geometry::read_npy(file);
  a.require_numeric();
  a.require_shape({static_cast<long>(vertices)});
  std::vector<std::uint8_t> out(vertices);
  for (size_t i = 0; i < vertices; ++i) {
    const double x = a.flat(i);
    if (!(x >= 0 && x <= 3 && x == std::floor(x)))
      throw geometry::LoadError(file.string(), a.field,
                                "label " + std::to_string(x) + " of vertex " + std::to_string(i) +
                                    " is not a body part (0 body, 1 face, 2 left hand, 3 right hand)");
    out[i] = static_cast<std::uint8_t>(x);
  }
  return out;
}

// NaN (nothing to measure) is null in JSON.
nlohmann::json number(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(nullptr); }

}  // namespace

CompareReport compare_mesh_files(const CompareRequest& r, ocl::Context* ctx) {
  const auto start = std::chrono::steady_clock::now();
  const geometry::TriangleMesh a = read_mesh(r.a), b = read_mesh(r.b);
  CompareReport rep;
  rep.vertices_a = a.vertex_count();
  rep.triangles_a = a.triangle_count();
  rep.vertices_b = b.vertex_count();
  rep.triangles_b = b.triangle_count();
  rep.metrics = geometry::compare_meshes(a, b, r.options, ctx, read_labels(r.labels_a, a.vertex_count()),
                                         read_labels(r.labels_b, b.vertex_count()));
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();

  nlohmann::json j;
  j["format"] = "ctrlavatar-metrics";
  j["version"] = 1;
  j["a"] = {{"file", r.a.string()}, {"vertices", rep.vertices_a}, {"triangles", rep.triangles_a}};
  j["b"] = {{"file", r.b.string()}, {"vertices", rep.vertices_b}, {"triangles", rep.triangles_b}};
  j["samples"] = r.options.samples;
  j["seed"] = r.options.seed;
  j["distances"] = rep.metrics.distances_on_device ? "device" : "host";
  j["bbox_iou"] = number(rep.metrics.bbox_iou);
  j["volume_iou"] = rep.metrics.volume_iou == -1 ? nlohmann::json(nullptr) : number(rep.metrics.volume_iou);
  j["volume_points"] = rep.metrics.volume_points;
  nlohmann::json regions = nlohmann::json::object();
  for (const auto& g : rep.metrics.regions)
    regions[g.region] = {{"cd_mm", g.cd_mm},
                         {"cd_max_mm", g.cd_max_mm},
                         {"nc", g.nc},
                         {"mean_a_to_b_mm", g.mean_a_to_b_mm},
                         {"mean_b_to_a_mm", g.mean_b_to_a_mm},
                         {"max_a_to_b_mm", g.max_a_to_b_mm},
                         {"max_b_to_a_mm", g.max_b_to_a_mm},
                         {"samples_a", g.samples_a},
                         {"samples_b", g.samples_b}};
  j["regions"] = regions;
  rep.json = j.dump(2) + "\n";

  char line[256];
  std::string t;
  std::snprintf(line, sizeof line, "A %s: %zu vertices, %zu triangles\nB %s: %zu vertices, %zu triangles\n",
                r.a.filename().string().c_str(), rep.vertices_a, rep.triangles_a,
                r.b.filename().string().c_str(), rep.vertices_b, rep.triangles_b);
  t += line;
  t += "region      CD mm   CD-MAX mm      NC\n";
  for (const auto& g : rep.metrics.regions) {
    std::snprintf(line, sizeof line, "%-8s %8.3f %11.3f %7.4f\n", g.region.c_str(), g.cd_mm, g.cd_max_mm,
                  g.nc);
    t += line;
  }
  std::snprintf(line, sizeof line, "bbox IoU %.4f, volume IoU ", rep.metrics.bbox_iou);
  t += line;
  if (rep.metrics.volume_iou == -1) {
    t += "not measured (no device)";
  } else {
    std::snprintf(line, sizeof line, "%.4f (%zu points)", rep.metrics.volume_iou, rep.metrics.volume_points);
    t += line;
  }
  std::snprintf(line, sizeof line, "\n%zu samples per mesh, distances on the %s, %.2f s\n", r.options.samples,
                rep.metrics.distances_on_device ? "device" : "host", rep.seconds);
  t += line;
  rep.table = t;
  if (!r.out.empty()) write_file_atomically(r.out, rep.json);
  return rep;
}

}  // namespace ctrlavatar
