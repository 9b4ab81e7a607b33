// The device marching of an occupancy grid. See marching_cubes.hpp and kernels/mesh_marching_cubes.cl.
#include "geometry/mesh/marching_cubes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/kernel.hpp"

namespace ctrlavatar::geometry {
namespace {

constexpr size_t kBytesPerCell = 32 + 4 + 4 + 4 + 144;  // corners, cell, count, first, ≤ 12 triangles
constexpr size_t kLargestPerCell = 144;
constexpr size_t kBytesPerVertex = 4 + 8 + 12;  // key, end values, position
constexpr size_t kLargestPerVertex = 12;

std::uint32_t u32(size_t v) {
  if (v > std::numeric_limits<std::uint32_t>::max())
    throw std::length_error("marching cubes: count exceeds 2^32");
  return static_cast<std::uint32_t>(v);
}

template <class T>
ocl::Buffer<T> make_buffer(ocl::Context& ctx, size_t count, const std::string& label, AllocationLog& log,
                           size_t& pass) {
  log.note_buffer(count * sizeof(T), label);
  pass += count * sizeof(T);
  return ocl::Buffer<T>(ctx, count, label);
}

}  // namespace

MarchedMesh march_occupancy_grid(ocl::Context& ctx, const OccupancyGrid& grid, GridField* field,
                                 const MarchingOptions& options, const MemoryBudget& budget,
                                 AllocationLog& log) {
  if (grid.cells.empty())
    throw std::runtime_error("marching cubes: no surface: no sign-changing cell among the " +
                             std::to_string(grid.nodes.size()) + " nodes of the last level");
  auto& q = ctx.queue();
  const std::uint32_t R = u32(static_cast<size_t>(grid.resolution)), N = R + 1;
  const Eigen::Vector3d h = grid.spacing();
  const auto& program = ctx.program("mesh_marching_cubes.cl", options.kernel_options);
  ocl::Kernel count_k(program, "mesh_mc_count"), write_k(program, "mesh_mc_write"),
      vertex_k(program, "mesh_mc_vertices");

  // ---- triangles as edge keys, chunk by chunk of cells
  const size_t cell_chunk = std::max<size_t>(
      1, std::min(budget.max_alloc_bytes / kLargestPerCell, budget.total_bytes / kBytesPerCell));
  std::vector<std::uint32_t> tri_keys;
  std::vector<float> corners;
  for (size_t begin = 0; begin < grid.cells.size(); begin += cell_chunk) {
    const size_t n = std::min(cell_chunk, grid.cells.size() - begin);
    corners.resize(8 * n);
    for (size_t c = 0; c < n; ++c) {
      const std::uint32_t cell = grid.cells[begin + c];
      const std::uint32_t i = cell % R, j = (cell / R) % R, k = cell / (R * R), origin = i + N * (j + N * k);
      // Corners in x-pairs (n, n + 1): the second is almost always the next node in the list.
      for (int b = 0; b < 8; b += 2) {
        const std::uint32_t n0 = origin + N * (static_cast<std::uint32_t>((b >> 1) & 1) +
                                               N * static_cast<std::uint32_t>((b >> 2) & 1));
        const auto it = std::lower_bound(grid.nodes.begin(), grid.nodes.end(), n0);
        if (it == grid.nodes.end() || *it != n0 || it + 1 == grid.nodes.end() || it[1] != n0 + 1)
          throw std::logic_error("marching cubes: a corner of cell " + std::to_string(cell) +
                                 " was not evaluated");
        const size_t at = static_cast<size_t>(it - grid.nodes.begin());
        corners[8 * c + static_cast<size_t>(b)] = grid.values[at];
        corners[8 * c + static_cast<size_t>(b) + 1] = grid.values[at + 1];
      }
    }
    size_t pass = 0;
    auto corners_d = make_buffer<float>(ctx, 8 * n, "marching corners", log, pass);
    auto cells_d = make_buffer<cl_uint>(ctx, n, "marching cells", log, pass);
    auto counts_d = make_buffer<cl_uint>(ctx, n, "marching counts", log, pass);
    auto first_d = make_buffer<cl_uint>(ctx, n, "marching first triangles", log, pass);
    corners_d.upload(q, corners);
    cells_d.upload(q, grid.cells.data() + begin, n, 0);
    counts_d.poison(q);
    count_k.set_args(corners_d, u32(n), counts_d);
    count_k.launch1d(q, n, 64);
    std::vector<cl_uint> counts = counts_d.download(q);
    std::vector<cl_uint> first(n);
    size_t total = 0;
    for (size_t c = 0; c < n; ++c) {
      if (counts[c] > 12)
        throw std::logic_error("marching cubes: a cell reported " + std::to_string(counts[c]) + " triangles");
      first[c] = u32(total);
      total += counts[c];
    }
    first_d.upload(q, first);
    if (total > 0) {
      auto keys_d = make_buffer<cl_uint>(ctx, 3 * total, "marching triangle keys", log, pass);
      keys_d.poison(q);
      write_k.set_args(corners_d, cells_d, first_d, u32(n), R, static_cast<float>(h.x()),
                       static_cast<float>(h.y()), static_cast<float>(h.z()), keys_d);
      write_k.launch1d(q, n, 64);
      const size_t at = tri_keys.size();
      tri_keys.resize(at + 3 * total);
      keys_d.download(q, tri_keys.data() + at, 3 * total, 0);
    }
    log.note_pass(pass);
    ++log.chunks;
  }

  // ---- vertices: one per distinct key, in key order. An LSD radix sort of (key, corner) pairs on
  // the key (keys < 2^31: three 11-bit passes) gives both the distinct keys and each corner's vertex
  // in one scan — no comparison sort, no search.
  const size_t T = tri_keys.size() / 3;
  std::vector<std::uint64_t> pairs(tri_keys.size()), scratch(tri_keys.size());
  for (size_t i = 0; i < tri_keys.size(); ++i) pairs[i] = (std::uint64_t{tri_keys[i]} << 32) | i;
  for (int pass = 0; pass < 3; ++pass) {
    const int shift = 32 + 11 * pass;
    std::vector<size_t> bucket(2049, 0);
    for (std::uint64_t p : pairs) ++bucket[((p >> shift) & 2047) + 1];
    for (size_t b = 1; b < bucket.size(); ++b) bucket[b] += bucket[b - 1];
    for (std::uint64_t p : pairs) scratch[bucket[(p >> shift) & 2047]++] = p;
    pairs.swap(scratch);
  }
  std::vector<std::uint32_t> vertex_keys;
  std::vector<int32_t> corner_vertex(tri_keys.size());
  for (size_t i = 0; i < pairs.size(); ++i) {
    const std::uint32_t key = static_cast<std::uint32_t>(pairs[i] >> 32);
    if (vertex_keys.empty() || vertex_keys.back() != key) {
      if (vertex_keys.size() >= static_cast<size_t>(std::numeric_limits<int32_t>::max()))
        throw std::length_error("marching cubes: over 2^31 vertices");
      vertex_keys.push_back(key);
    }
    corner_vertex[static_cast<size_t>(pairs[i] & 0xFFFFFFFFu)] = static_cast<int32_t>(vertex_keys.size() - 1);
  }
  std::vector<std::uint64_t>().swap(pairs);
  std::vector<std::uint64_t>().swap(scratch);
  const size_t V = vertex_keys.size();
  std::vector<float> positions(3 * V);
  const size_t vertex_chunk = std::max<size_t>(
      1, std::min(budget.max_alloc_bytes / kLargestPerVertex, budget.total_bytes / kBytesPerVertex));
  for (size_t begin = 0; begin < V; begin += vertex_chunk) {
    const size_t n = std::min(vertex_chunk, V - begin);
    std::vector<float> ends(2 * n);
    for (size_t e = 0; e < n; ++e) {
      const std::uint32_t key = vertex_keys[begin + e], node = key >> 3, d = key & 7u;
      ends[2 * e] = grid.value(node);
      ends[2 * e + 1] = grid.value(node + (d & 1u) + N * (((d >> 1) & 1u) + N * ((d >> 2) & 1u)));
    }
    size_t pass = 0;
    auto keys_d = make_buffer<cl_uint>(ctx, n, "marching vertex keys", log, pass);
    auto ends_d = make_buffer<float>(ctx, 2 * n, "marching edge ends", log, pass);
    auto pos_d = make_buffer<float>(ctx, 3 * n, "marching positions", log, pass);
    keys_d.upload(q, vertex_keys.data() + begin, n, 0);
    ends_d.upload(q, ends);
    pos_d.poison(q);
    vertex_k.set_args(keys_d, ends_d, u32(n), N, static_cast<float>(grid.box.lower.x()),
                      static_cast<float>(grid.box.lower.y()), static_cast<float>(grid.box.lower.z()),
                      static_cast<float>(h.x()), static_cast<float>(h.y()), static_cast<float>(h.z()), pos_d);
    vertex_k.launch1d(q, n, 64);
    pos_d.download(q, positions.data() + 3 * begin, 3 * n, 0);
    log.note_pass(pass);
    ++log.chunks;
  }

  Triangles all(static_cast<Eigen::Index>(T), 3);
  for (size_t t = 0; t < T; ++t)
    for (int a = 0; a < 3; ++a)
      all(static_cast<Eigen::Index>(t), a) = corner_vertex[3 * t + static_cast<size_t>(a)];

  // ---- the largest component (by area; ties: the first in triangle order). Components by shared
  // vertices, with a union-find: each vertex lies on one grid edge and the output is vertex-manifold,
  // so two triangles share a vertex only within one surface (the same components as by edges).
  MarchedMesh mesh;
  std::vector<std::uint32_t> parent(V);
  for (size_t v = 0; v < V; ++v) parent[v] = static_cast<std::uint32_t>(v);
  auto find = [&](std::uint32_t v) {
    while (parent[v] != v) v = parent[v] = parent[parent[v]];
    return v;
  };
  for (size_t t = 0; t < T; ++t) {
    const Eigen::Index r = static_cast<Eigen::Index>(t);
    for (int a = 1; a < 3; ++a) {
      std::uint32_t x = find(static_cast<std::uint32_t>(all(r, 0))),
                    y = find(static_cast<std::uint32_t>(all(r, a)));
      if (x != y) parent[std::max(x, y)] = std::min(x, y);  // the root is the smallest vertex: deterministic
    }
  }
  std::vector<int> root_component(V, -1), component(T);
  int count = 0;
  for (size_t t = 0; t < T; ++t) {
    const std::uint32_t root = find(static_cast<std::uint32_t>(all(static_cast<Eigen::Index>(t), 0)));
    if (root_component[root] < 0) root_component[root] = count++;
    component[t] = root_component[root];
  }
  std::vector<double> area(static_cast<size_t>(count), 0.0), tri_area(T);
  auto pos = [&](int32_t v) {
    const size_t i = static_cast<size_t>(v);
    return Eigen::Vector3d(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]);
  };
  for (size_t t = 0; t < T; ++t) {
    const Eigen::Index r = static_cast<Eigen::Index>(t);
    const Eigen::Vector3d a = pos(all(r, 0)), b = pos(all(r, 1)), c = pos(all(r, 2));
    tri_area[t] = 0.5 * (b - a).cross(c - a).norm();
    area[static_cast<size_t>(component[t])] += tri_area[t];
  }
  mesh.components = static_cast<size_t>(count);
  int largest = 0;
  for (int c = 1; c < count; ++c)
    if (area[static_cast<size_t>(c)] > area[static_cast<size_t>(largest)]) largest = c;
  std::vector<int32_t> remap(V, -1);
  std::vector<size_t> kept;
  kept.reserve(T);
  for (size_t t = 0; t < T; ++t) {
    if (options.keep_all_components || component[t] == largest) {
      kept.push_back(t);
      mesh.area += tri_area[t];
    } else {
      ++mesh.triangles_discarded;
      mesh.area_discarded += tri_area[t];
    }
  }
  mesh.components_discarded = options.keep_all_components ? 0 : static_cast<size_t>(count - 1);
  // Kept vertices keep their key order.
  for (size_t t : kept)
    for (int a = 0; a < 3; ++a) remap[static_cast<size_t>(all(static_cast<Eigen::Index>(t), a))] = 0;
  size_t kept_vertices = 0;
  for (auto& r : remap)
    if (r == 0) r = static_cast<int32_t>(kept_vertices++);
  mesh.vertices.resize(static_cast<Eigen::Index>(kept_vertices), 3);
  for (size_t v = 0; v < V; ++v)
    if (remap[v] >= 0) mesh.vertices.row(remap[v]) = pos(static_cast<int32_t>(v)).transpose();
  mesh.triangles.resize(static_cast<Eigen::Index>(kept.size()), 3);
  for (size_t t = 0; t < kept.size(); ++t)
    for (int a = 0; a < 3; ++a)
      mesh.triangles(static_cast<Eigen::Index>(t), a) =
          remap[static_cast<size_t>(all(static_cast<Eigen::Index>(kept[t]), a))];

  // ---- normals from the field's gradient at the final vertices
  if (field) {
    const size_t n_v = kept_vertices;
    const size_t chunk =
        std::max<size_t>(1, std::min(n_v, chunk_points(budget, field->gradient_bytes_per_point(),
                                                       field->gradient_largest_bytes_per_point())));
    std::vector<float> xyz, grad;
    mesh.normals.resize(static_cast<Eigen::Index>(n_v), 3);
    const Vertices faces = vertex_normals(mesh.vertices, mesh.triangles);
    const double sign = grid.inside_positive ? -1.0 : 1.0;
    for (size_t begin = 0; begin < n_v; begin += chunk) {
      const size_t n = std::min(chunk, n_v - begin);
      xyz.resize(3 * n);
      grad.assign(3 * n, std::numeric_limits<float>::quiet_NaN());
      for (size_t i = 0; i < n; ++i)
        for (int a = 0; a < 3; ++a)
          xyz[3 * i + static_cast<size_t>(a)] =
              static_cast<float>(mesh.vertices(static_cast<Eigen::Index>(begin + i), a));
      field->gradients(ctx, xyz.data(), n, chunk, grad.data(), log);
      for (size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d g(grad[3 * i], grad[3 * i + 1], grad[3 * i + 2]);
        const double norm = g.norm();
        const Eigen::Index row = static_cast<Eigen::Index>(begin + i);
        if (std::isfinite(norm) && norm > 0) {
          mesh.normals.row(row) = (sign / norm) * g.transpose();
        } else {
          mesh.normals.row(row) = faces.row(row);
          ++mesh.fallback_normals;
        }
      }
    }
  }
  return mesh;
}

}  // namespace ctrlavatar::geometry
