// Hierarchical occupancy-grid evaluation + device marching (geometry/mesh/occupancy_grid.hpp,
// marching_cubes.hpp) on analytic fields and on a small network with set weights:
//   - sphere, torus, the network's blob: closed 2-manifolds (every edge in exactly two triangles,
//     in opposite directions), Euler characteristic 2 / 0 / 2, outward winding (positive volume);
//   - vertex distance to the true surface ≤ kDistanceBound voxels (sphere, torus: exact distance;
//     the network: |f| / |∇f| from a float64 host forward), normals within kNormalDegrees of the
//     true normal;
//   - hierarchical = dense: the same vertices and triangles, bit for bit; reruns bit-identical; a
//     network chunked under a 1 MiB budget gives the same mesh as unchunked;
//   - a kernel mutated to wind some triangles inward fails the manifold check;
//   - two spheres two voxels apart stay two components; a plate one voxel thick is found with the
//     Lipschitz margin (and lost without it: the margin matters); a surface reaching the box is closed
//     and reported; empty and NaN fields fail naming the count;
//   - a network actually fitted (geometry/mesh/occupancy_fit.hpp, 4 × 32, PE4, skip, 1000 Adam steps)
//     to a thin torus (tube 3.2 voxels across at 64³): hierarchical = dense at 64³ and 128³ (no
//     crossing cell missed, the same triangles) with margin 0, the fit's torus closed with Euler
//     characteristic 0 and within a stated CD of the mesh it was fitted to;
//   - the fit itself: the same parameters from two runs, bad options named;
//   - 512³ under CTRLAVATAR_MAX_ALLOC_MB=64: no buffer, and no pass, over 64 MiB, several chunks.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <functional>
#include <string>

#include "geometry/mesh/analytic_meshes.hpp"
#include "geometry/mesh/marching_cubes.hpp"
#include "geometry/mesh/metrics.hpp"
#include "geometry/mesh/mesh_topology.hpp"
#include "geometry/mesh/occupancy_fit.hpp"
#include "geometry/mesh/occupancy_grid.hpp"
#include "nn/mlp.hpp"
#include "tests/support/test_context.hpp"

using namespace ctrlavatar;
using namespace ctrlavatar::geometry;

namespace {

// Bounds, in voxels (h = box edge / resolution) and degrees. Linear interpolation along an edge of
// length ≤ √3 h of a distance field of curvature 1/ρ errs by at most about (√3 h)² / (8ρ): the
// bound is 1.25× that (ρ in voxels); the network's blob (ρ ≥ 0.1 = 3.2 h at its rounded edges) gets
// the same formula. Normals: the gradient at the vertex, off the true normal only by the vertex's
// distance from the surface.
double distance_bound(double rho_voxels) { return 1.25 * 3.0 / (8.0 * rho_voxels); }
constexpr double kNormalDegrees = 0.5;

using Fn = std::function<double(double, double, double)>;

CallbackField callback(const Fn& f, const std::function<Eigen::Vector3d(double, double, double)>& grad = {}) {
  CallbackField::Gradients g;
  if (grad)
    g = [grad](const double* p, size_t n, double* out) {
      for (size_t i = 0; i < n; ++i) {
        const Eigen::Vector3d v = grad(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
        for (int a = 0; a < 3; ++a) out[3 * i + a] = v[a];
      }
    };
  return CallbackField(
      [f](const double* p, size_t n, double* out) {
        for (size_t i = 0; i < n; ++i) out[i] = f(p[3 * i], p[3 * i + 1], p[3 * i + 2]);
      },
      g);
}

MemoryBudget unlimited() {
  MemoryBudget b;
  b.max_alloc_bytes = size_t{1} << 30;
  b.total_bytes = size_t{2} << 30;
  return b;
}

struct Extraction {
  OccupancyGrid grid;
  MarchedMesh mesh;
  AllocationLog log;
};

Extraction extract(GridField& field, const OccupancyGridOptions& o, bool all = false,
                   const MemoryBudget& budget = unlimited()) {
  auto& ctx = test::context();
  Extraction r;
  r.grid = evaluate_occupancy_grid(ctx, field, o, budget, r.log);
  MarchingOptions m;
  m.keep_all_components = all;
  r.mesh = march_occupancy_grid(ctx, r.grid, &field, m, budget, r.log);
  return r;
}

OccupancyGridOptions options(int base, int resolution, double margin = 0.0) {
  OccupancyGridOptions o;
  o.base_resolution = base;
  o.resolution = resolution;
  o.lipschitz_margin = margin;
  return o;
}

double signed_volume(const MarchedMesh& m) {
  double v = 0;
  for (Eigen::Index t = 0; t < m.triangles.rows(); ++t) {
    const Eigen::Vector3d a = m.vertices.row(m.triangles(t, 0)), b = m.vertices.row(m.triangles(t, 1)),
                          c = m.vertices.row(m.triangles(t, 2));
    v += a.dot(b.cross(c)) / 6.0;
  }
  return v;
}

void expect_closed(const MarchedMesh& m, long euler, size_t components = 1) {
  const MeshTopology t = mesh_topology(m.triangles);
  EXPECT_EQ(t.boundary_edges, 0u);
  EXPECT_EQ(t.non_manifold_edges, 0u);
  EXPECT_EQ(t.non_manifold_vertices, 0u);
  EXPECT_EQ(t.euler_characteristic(), euler);
  EXPECT_EQ(t.components, components);
  EXPECT_EQ(t.vertices, static_cast<size_t>(m.vertices.rows())) << "every vertex is used";
  EXPECT_GT(signed_volume(m), 0.0) << "outward winding encloses a positive volume";
}

void expect_same(const Extraction& a, const Extraction& b) {
  ASSERT_EQ(a.mesh.vertices.rows(), b.mesh.vertices.rows());
  ASSERT_EQ(a.mesh.triangles.rows(), b.mesh.triangles.rows());
  EXPECT_TRUE(a.mesh.triangles == b.mesh.triangles);
  EXPECT_TRUE(a.mesh.vertices == b.mesh.vertices);
  EXPECT_TRUE(a.mesh.normals == b.mesh.normals);
}

double angle_degrees(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return std::acos(std::clamp(a.normalized().dot(b.normalized()), -1.0, 1.0)) * 180.0 / M_PI;
}

// Inside positive: r − |x − c|.
double sphere(double x, double y, double z, double r, double cx = 0) {
  return r - std::sqrt((x - cx) * (x - cx) + y * y + z * z);
}

TEST(OccupancyExtraction, SphereIsClosedAccurateAndHierarchicalEqualsDense) {
  const double r = 0.6;
  auto f = callback(
      [r](double x, double y, double z) { return sphere(x, y, z, r); });  // normals by central differences
  const Extraction dense = extract(f, options(64, 64));
  const Extraction hier = extract(f, options(8, 64));
  expect_closed(hier.mesh, 2);
  expect_same(dense, hier);
  EXPECT_LT(hier.grid.points_evaluated * 3, dense.grid.points_evaluated)
      << "refinement evaluates a band, not the box";
  EXPECT_EQ(dense.grid.points_evaluated, dense.grid.dense_points());
  ASSERT_EQ(hier.grid.levels.size(), 4u);
  EXPECT_EQ(hier.grid.levels[0].cells, 512u);
  const double h = 2.0 / 64;
  double worst = 0, worst_angle = 0;
  for (Eigen::Index v = 0; v < hier.mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d p = hier.mesh.vertices.row(v);
    worst = std::max(worst, std::abs(p.norm() - r) / h);
    worst_angle = std::max(worst_angle, angle_degrees(hier.mesh.normals.row(v), p));
  }
  EXPECT_LT(worst, distance_bound(r / h));
  EXPECT_LT(worst_angle, kNormalDegrees);
  std::printf("sphere: worst distance %.4f h, normal %.4f°\n", worst, worst_angle);
  EXPECT_EQ(hier.mesh.fallback_normals, 0u);
  EXPECT_EQ(hier.grid.boundary_inside_nodes, 0u);
  EXPECT_NEAR(hier.mesh.area, 4 * M_PI * r * r, 0.01 * 4 * M_PI * r * r);
  EXPECT_EQ(hier.mesh.area_discarded, 0.0);
}

// The checks above can fail: a kernel that winds one tetrahedron's lone triangles inward gives
// edges used twice in the same direction.
TEST(OccupancyExtraction, MutatedWindingIsCaughtByTheManifoldCheck) {
  auto f = callback([](double x, double y, double z) { return sphere(x, y, z, 0.6); });
  AllocationLog log;
  const auto grid = evaluate_occupancy_grid(test::context(), f, options(8, 32), unlimited(), log);
  MarchingOptions mutated;
  mutated.kernel_options = "-DCTRLAVATAR_MUTATE_WINDING=1";
  const MeshTopology bad = mesh_topology(
      march_occupancy_grid(test::context(), grid, nullptr, mutated, unlimited(), log).triangles);
  EXPECT_GT(bad.non_manifold_edges + bad.boundary_edges, 0u);
  const MeshTopology good =
      mesh_topology(march_occupancy_grid(test::context(), grid, nullptr, {}, unlimited(), log).triangles);
  EXPECT_TRUE(good.closed_manifold());
}

TEST(OccupancyExtraction, TorusHasEulerCharacteristicZero) {
  const double R = 0.5, rt = 0.2;
  auto dist = [=](double x, double y, double z) {
    const double q = std::sqrt(x * x + y * y) - R;
    return rt - std::sqrt(q * q + z * z);
  };
  auto grad = [=](double x, double y, double z) {
    const double rho = std::sqrt(x * x + y * y), q = rho - R, d = std::sqrt(q * q + z * z);
    return Eigen::Vector3d(-q / d * x / rho, -q / d * y / rho, -z / d);
  };
  auto f = callback(dist, grad);
  const Extraction dense = extract(f, options(64, 64));
  const Extraction hier = extract(f, options(16, 64));
  expect_closed(hier.mesh, 0);
  expect_same(dense, hier);
  const double h = 2.0 / 64;
  double worst = 0, worst_angle = 0;
  for (Eigen::Index v = 0; v < hier.mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d p = hier.mesh.vertices.row(v);
    worst = std::max(worst, std::abs(dist(p.x(), p.y(), p.z())) / h);
    // The true normal: from the tube's centre circle to the point.
    const Eigen::Vector3d centre = Eigen::Vector3d(p.x(), p.y(), 0).normalized() * R;
    worst_angle = std::max(worst_angle, angle_degrees(hier.mesh.normals.row(v), p - centre));
  }
  std::printf("torus: worst distance %.4f h, normal %.4f°\n", worst, worst_angle);
  EXPECT_LT(worst, distance_bound(rt / h));
  EXPECT_LT(worst_angle, kNormalDegrees);
}

TEST(OccupancyExtraction, TwoSpheresTwoVoxelsApartStayApart) {
  const double h = 2.0 / 64, r1 = 0.3, r2 = 0.25;
  // Surfaces 2h apart along x: centres at −(r1 + h) and r2 + h.
  auto f = callback([=](double x, double y, double z) {
    return std::max(sphere(x, y, z, r1, -(r1 + h)), sphere(x, y, z, r2, r2 + h));
  });
  const Extraction all = extract(f, options(8, 64), true);
  expect_closed(all.mesh, 4, 2);
  EXPECT_EQ(all.mesh.components, 2u);
  const Extraction largest = extract(f, options(8, 64));
  expect_closed(largest.mesh, 2, 1);
  EXPECT_EQ(largest.mesh.components_discarded, 1u);
  EXPECT_NEAR(largest.mesh.area, 4 * M_PI * r1 * r1, 0.02 * 4 * M_PI * r1 * r1)
      << "the larger sphere is kept";
  EXPECT_NEAR(largest.mesh.area_discarded, 4 * M_PI * r2 * r2, 0.02 * 4 * M_PI * r2 * r2);
  expect_same(extract(f, options(64, 64), true), all);
}

TEST(OccupancyExtraction, PlateOneVoxelThickIsFoundWithTheMargin) {
  const double h = 2.0 / 64, z0 = -1.0 + 37 * h;  // on an odd fine node: no coarser level has a node in it
  // A box-shaped plate: |z − z0| < h/2, |x|, |y| < 0.5; Lipschitz 1.
  auto f = callback([=](double x, double y, double z) {
    return std::min({h / 2 - std::abs(z - z0), 0.5 - std::abs(x), 0.5 - std::abs(y)});
  });
  const Extraction dense = extract(f, options(64, 64));
  const Extraction hier = extract(f, options(8, 64, 1.0));
  expect_closed(hier.mesh, 2);
  expect_same(dense, hier);
  // Without the margin (and the dilation) the coarse levels see no sign change: the plate is lost.
  OccupancyGridOptions bare = options(8, 64, 0.0);
  bare.dilation = 0;
  AllocationLog log;
  EXPECT_THROW(evaluate_occupancy_grid(test::context(), f, bare, unlimited(), log), std::runtime_error);
}

TEST(OccupancyExtraction, SurfaceReachingTheBoxIsClosedThereAndReported) {
  auto f = callback([](double x, double y, double z) { return sphere(x, y, z, 1.15); });
  const Extraction run = extract(f, options(8, 32));
  expect_closed(run.mesh, 2);
  EXPECT_GT(run.grid.boundary_inside_nodes, 0u);
  for (Eigen::Index v = 0; v < run.mesh.vertices.rows(); ++v)
    EXPECT_LE(run.mesh.vertices.row(v).cwiseAbs().maxCoeff(), 1.0) << "inside the box";
}

TEST(OccupancyExtraction, EmptyAndNonFiniteFieldsFailNamingTheCount) {
  auto& ctx = test::context();
  AllocationLog log;
  auto empty = callback([](double, double, double) { return -1.0; });
  try {
    evaluate_occupancy_grid(ctx, empty, options(8, 32), unlimited(), log);
    ADD_FAILURE() << "no error for an empty field";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no surface: 729 value(s) evaluated"), std::string::npos)
        << e.what();
  }
  // NaN in a corner region of 2 × 2 × 2 first-level nodes.
  auto nan = callback([](double x, double y, double z) {
    return (x > 0.7 && y > 0.7 && z > 0.7) ? std::nan("") : sphere(x, y, z, 0.5);
  });
  try {
    evaluate_occupancy_grid(ctx, nan, options(8, 32), unlimited(), log);
    ADD_FAILURE() << "no error for NaN values";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("returned 8 non-finite value(s)"), std::string::npos) << e.what();
  }
  auto inf = callback([](double x, double, double) { return x > 0.9 ? INFINITY : 1.0; });
  EXPECT_THROW(evaluate_occupancy_grid(ctx, inf, options(8, 32), unlimited(), log), std::runtime_error);
  OccupancyGridOptions bad = options(24, 64);
  EXPECT_THROW(evaluate_occupancy_grid(ctx, empty, bad, unlimited(), log), std::invalid_argument);
}

// ---- a network: 3 → 8 (Softplus β = 10) → 1 with set weights: six units ±x, ±y, ±z make a
// rounded octahedron 0.9 − Σ sp(±x_a), two more units tilt it.
constexpr float kBeta = 10.0f;
const float kW0[8][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0},           {0, -1, 0},
                         {0, 0, 1}, {0, 0, -1}, {0.3f, 0.2f, -0.1f}, {-0.2f, 0.1f, 0.4f}};
const float kB0[8] = {0, 0, 0, 0, 0, 0, 0.1f, -0.05f};
const float kW1[8] = {-1, -1, -1, -1, -1, -1, 0.05f, -0.05f};
const float kB1 = 0.9f;

double sp(double z) {
  return (std::max(kBeta * z, 0.0) + std::log1p(std::exp(-std::abs(kBeta * z)))) / kBeta;
}
double sig(double z) { return 1.0 / (1.0 + std::exp(-kBeta * z)); }
double net_value(const Eigen::Vector3d& p, Eigen::Vector3d* grad) {
  double f = kB1;
  if (grad) grad->setZero();
  for (int u = 0; u < 8; ++u) {
    const double z = kW0[u][0] * p.x() + kW0[u][1] * p.y() + kW0[u][2] * p.z() + kB0[u];
    f += kW1[u] * sp(z);
    if (grad)
      for (int a = 0; a < 3; ++a) (*grad)[a] += kW1[u] * sig(z) * kW0[u][a];
  }
  return f;
}

struct Net {
  nn::ParameterStore store;
  std::unique_ptr<nn::Mlp> mlp;
  Net() {
    auto& ctx = test::context();
    const auto cfg = nn::MlpConfig::from_json(nlohmann::json::parse(
        R"({"input": 3, "output": 1, "hidden": 8, "layers": 1, "activation": {"type": "softplus", "beta": 10}})"));
    mlp = std::make_unique<nn::Mlp>(ctx, store, cfg);
    store.allocate(ctx);
    std::vector<float> w0, w1(kW1, kW1 + 8);
    for (const auto& row : kW0) w0.insert(w0.end(), row, row + 3);
    store.set_values(ctx.queue(), "l0.weight", w0);
    store.set_values(ctx.queue(), "l0.bias", std::vector<float>(kB0, kB0 + 8));
    store.set_values(ctx.queue(), "l1.weight", w1);
    store.set_values(ctx.queue(), "l1.bias", {kB1});
  }
};

TEST(OccupancyExtraction, NetworkBlobIsClosedAccurateAndChunkIndependent) {
  auto& ctx = test::context();
  Net net;
  NetworkField field(ctx, *net.mlp);
  // |∇f| ≤ √3 (the six axis units: one per axis at a time contributes, |σ(βx) − σ(−βx)| ≤ 1) +
  // 0.05 (|w0_6| + |w0_7|) < 1.8: the margin that makes refinement safe.
  const Extraction dense = extract(field, options(64, 64));
  const Extraction hier = extract(field, options(8, 64, 1.8));
  expect_closed(hier.mesh, 2);
  expect_same(dense, hier);
  expect_same(extract(field, options(8, 64, 1.8)), hier);  // rerun: same bits
  MemoryBudget small;
  small.max_alloc_bytes = small.total_bytes = size_t{1} << 20;
  const Extraction chunked = extract(field, options(8, 64, 1.8), false, small);
  expect_same(chunked, hier);
  EXPECT_GT(chunked.log.chunks, hier.log.chunks);
  EXPECT_LE(chunked.log.largest_buffer_bytes, small.max_alloc_bytes);
  EXPECT_LE(chunked.log.peak_pass_bytes, small.total_bytes);
  const double h = 2.0 / 64;
  double worst = 0, worst_angle = 0;
  for (Eigen::Index v = 0; v < hier.mesh.vertices.rows(); ++v) {
    const Eigen::Vector3d p = hier.mesh.vertices.row(v);
    Eigen::Vector3d g;
    const double f = net_value(p, &g);
    worst = std::max(worst, std::abs(f) / g.norm() / h);
    worst_angle = std::max(worst_angle, angle_degrees(hier.mesh.normals.row(v), -g));
  }
  std::printf("network: worst distance %.4f h, normal %.4f°\n", worst, worst_angle);
  EXPECT_LT(worst, distance_bound(0.1 / h));
  EXPECT_LT(worst_angle, kNormalDegrees);
}

// The reference network's shape in small: frequency encoding, a skip, weight normalisation,
// geometric init (a sphere-like logit, positive inside). Normals from the tangent pass must match
// central differences of the same network's values; hierarchical = dense.
TEST(OccupancyExtraction, EncodedSkipNetworkNormalsMatchFiniteDifferences) {
  auto& ctx = test::context();
  const auto cfg =
      nn::MlpConfig::from_json(nlohmann::json::parse(R"({"input": 3, "output": 1, "hidden": 32, "layers": 4,
      "skip": [2], "activation": {"type": "softplus", "beta": 100}, "weight_norm": true, "init": "geometric", "bias": 0.5,
      "encoding": {"type": "frequency", "frequencies": 2}})"));
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 7);
  NetworkField field(ctx, mlp);
  EXPECT_FALSE(field.fused()) << "encoding and skip: the layer-by-layer path";
  const Extraction dense = extract(field, options(32, 32));
  const Extraction hier = extract(field, options(8, 32));
  expect_closed(hier.mesh, 2);
  expect_same(dense, hier);
  const Eigen::Index V = hier.mesh.vertices.rows();
  const double e = 1e-3;
  std::vector<float> xyz(18 * static_cast<size_t>(V)), f(6 * static_cast<size_t>(V));
  for (Eigen::Index v = 0; v < V; ++v)
    for (int a = 0; a < 3; ++a)
      for (int s = 0; s < 2; ++s)
        for (int b = 0; b < 3; ++b)
          xyz[static_cast<size_t>(3 * (6 * v + 2 * a + s) + b)] =
              static_cast<float>(hier.mesh.vertices(v, b) + (a == b ? (s ? -e : e) : 0.0));
  AllocationLog log;
  field.values(ctx, xyz.data(), f.size(), f.size(), f.data(), log);
  double worst = 0;
  for (Eigen::Index v = 0; v < V; ++v) {
    Eigen::Vector3d g;
    for (int a = 0; a < 3; ++a)
      g[a] = (f[static_cast<size_t>(6 * v + 2 * a)] - f[static_cast<size_t>(6 * v + 2 * a + 1)]) / (2 * e);
    worst = std::max(worst, angle_degrees(hier.mesh.normals.row(v), -g));
  }
  std::printf("encoded network: %ld vertices, worst normal vs finite differences %.3f°\n", long(V), worst);
  EXPECT_LT(worst, kNormalDegrees);
}

// A network fitted to a thin shape: nothing set by hand, so the refinement meets a field whose
// Lipschitz bound nobody knows. Margin 0 (sign changes + the one-cell dilation, the extract
// default) must still find every crossing dense evaluation finds.
TEST(OccupancyExtraction, FittedThinTorusHierarchicalEqualsDense) {
  auto& ctx = test::context();
  const double R = 0.5, r = 0.05;  // tube 0.1 across: 3.2 voxels at 64³, 6.4 at 128³
  const TriangleMesh target = torus(R, r, 96, 24);
  const auto cfg =
      nn::MlpConfig::from_json(nlohmann::json::parse(R"({"input": 3, "output": 1, "hidden": 32, "layers": 4,
      "skip": [2], "activation": {"type": "softplus", "beta": 100}, "weight_norm": true, "init": "geometric", "bias": 0.5,
      "encoding": {"type": "frequency", "frequencies": 4}})"));
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 3);
  OccupancyFitOptions fit;
  fit.pool_points = 1 << 16;
  fit.sigmas = {0.005, 0.02, 0.1};
  fit.batch = 2048;
  fit.steps = 1000;
  fit.lr = 3e-3f;
  fit.seed = 11;
  const OccupancyFitReport report = fit_occupancy(ctx, mlp, store, target, fit);
  std::printf("fitted torus: %zu steps in %.2f s, BCE %.4f -> %.4f, pool accuracy %.4f, inside %.3f\n",
              report.steps, report.seconds, report.first_loss, report.final_loss, report.pool_accuracy,
              report.inside_fraction);
  EXPECT_GT(report.pool_accuracy, 0.97) << "the network learnt the torus";
  NetworkField field(ctx, mlp);
  for (int resolution : {64, 128}) {
    SCOPED_TRACE(std::to_string(resolution) + "³");
    const Extraction dense = extract(field, options(resolution, resolution), true);
    const Extraction hier = extract(field, options(8, resolution), true);
    size_t missed = 0;
    for (std::uint32_t c : dense.grid.cells)
      missed += !std::binary_search(hier.grid.cells.begin(), hier.grid.cells.end(), c);
    EXPECT_EQ(missed, 0u) << "of " << dense.grid.cells.size() << " crossing cells";
    EXPECT_EQ(hier.grid.cells, dense.grid.cells);
    expect_same(dense, hier);
    EXPECT_LT(hier.grid.points_evaluated * 4, dense.grid.points_evaluated);
    const Extraction largest = extract(field, options(8, resolution));
    expect_closed(largest.mesh, 0);
    // The fit's distance to the torus it was fitted to (CD, metres as box units: 1 unit = 1000 "mm"):
    // within 0.4 voxels (12.5 mm at 64³, 6.25 at 128³) — the fit's error plus the grid's (linear
    // interpolation of a logit, not of a distance), a thin shape kept thin.
    TriangleMesh extracted;
    for (Eigen::Index v = 0; v < largest.mesh.vertices.rows(); ++v)
      for (int a = 0; a < 3; ++a)
        extracted.positions.push_back(static_cast<float>(largest.mesh.vertices(v, a)));
    for (Eigen::Index t = 0; t < largest.mesh.triangles.rows(); ++t)
      for (int a = 0; a < 3; ++a)
        extracted.triangles.push_back(static_cast<std::uint32_t>(largest.mesh.triangles(t, a)));
    MetricsOptions m;
    m.samples = 5000;
    const MeshMetrics metrics = compare_meshes(extracted, target, m, nullptr);
    std::printf(
        "fitted torus %d³: %zu of %zu points evaluated, %zu crossing cells, CD %.2f mm, CD-MAX %.2f mm\n",
        resolution, hier.grid.points_evaluated, hier.grid.dense_points(), hier.grid.cells.size(),
        metrics.regions[0].cd_mm, metrics.regions[0].cd_max_mm);
    EXPECT_LT(metrics.regions[0].cd_mm, 0.4 * 2.0 / resolution * 1000.0);
    // The comparison has teeth: without the dilation, refinement from 8³ loses crossings here.
    OccupancyGridOptions bare = options(8, resolution);
    bare.dilation = 0;
    AllocationLog log;
    const OccupancyGrid undilated = evaluate_occupancy_grid(ctx, field, bare, unlimited(), log);
    size_t lost = 0;
    for (std::uint32_t c : dense.grid.cells)
      lost += !std::binary_search(undilated.cells.begin(), undilated.cells.end(), c);
    std::printf("  without dilation: %zu crossing cells lost\n", lost);
    EXPECT_GT(lost, 0u);
  }
}

// The fit is a function of its seeds and step count: two runs give the same parameters, bit for bit;
// options that cannot train are errors naming the option.
TEST(OccupancyExtraction, FitIsDeterministicAndRejectsBadOptions) {
  auto& ctx = test::context();
  const TriangleMesh target = uv_sphere(0.5, 12, 24);
  const auto cfg = nn::MlpConfig::from_json(nlohmann::json::parse(
      R"({"input": 3, "output": 1, "hidden": 16, "layers": 2, "activation": {"type": "softplus", "beta": 100}, "init": "geometric", "bias": 0.5})"));
  OccupancyFitOptions fit;
  fit.pool_points = 4096;
  fit.batch = 512;
  fit.steps = 30;
  fit.accuracy_points = 1024;
  std::vector<std::vector<float>> params;
  for (int run = 0; run < 2; ++run) {
    nn::ParameterStore store;
    nn::Mlp mlp(ctx, store, cfg);
    store.allocate(ctx);
    mlp.initialize(ctx, 2);
    const auto initial = store.download_params(ctx.queue());
    const OccupancyFitReport r = fit_occupancy(ctx, mlp, store, target, fit);
    params.push_back(store.download_params(ctx.queue()));
    EXPECT_NE(params.back(), initial) << "training moved the parameters";
    EXPECT_LT(r.final_loss, r.first_loss);
  }
  EXPECT_EQ(params[0], params[1]);
  nn::ParameterStore store;
  nn::Mlp mlp(ctx, store, cfg);
  store.allocate(ctx);
  mlp.initialize(ctx, 2);
  auto expect_error = [&](OccupancyFitOptions o, const std::string& option) {
    try {
      fit_occupancy(ctx, mlp, store, target, o);
      ADD_FAILURE() << "no error for " << option;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(option), std::string::npos) << e.what();
    }
  };
  OccupancyFitOptions o = fit;
  o.steps = 0;
  expect_error(o, "steps");
  o = fit;
  o.pool_points = 100;
  expect_error(o, "pool_points");
  o = fit;
  o.box.upper.x() = -2;
  expect_error(o, "box");
}

TEST(OccupancyExtraction, At512UnderSixtyFourMiBNoBufferExceedsTheBudget) {
  ASSERT_EQ(setenv("CTRLAVATAR_MAX_ALLOC_MB", "64MB", 1), 0);
  EXPECT_THROW(MemoryBudget::for_device(test::context().device()), std::invalid_argument) << "not a number";
  ASSERT_EQ(setenv("CTRLAVATAR_MAX_ALLOC_MB", "64", 1), 0);
  const MemoryBudget budget = MemoryBudget::for_device(test::context().device());
  unsetenv("CTRLAVATAR_MAX_ALLOC_MB");
  const size_t limit = size_t{64} << 20;
  EXPECT_EQ(budget.max_alloc_bytes, std::min<size_t>(limit, test::context().device().max_alloc_bytes));
  EXPECT_LE(budget.total_bytes, limit);
  auto f = callback(
      [](double x, double y, double z) { return sphere(x, y, z, 0.8); },
      [](double x, double y, double z) -> Eigen::Vector3d { return -Eigen::Vector3d(x, y, z).normalized(); });
  const Extraction run = extract(f, options(32, 512), false, budget);
  EXPECT_LE(run.log.largest_buffer_bytes, budget.max_alloc_bytes) << run.log.largest_buffer;
  EXPECT_LE(run.log.peak_pass_bytes, budget.total_bytes);
  EXPECT_GT(run.grid.cells.size() * 144, budget.max_alloc_bytes) << "unchunked, the marching would not fit";
  EXPECT_GE(run.log.chunks, 3u) << "marching ran in more than one chunk";
  EXPECT_EQ(run.grid.levels.size(), 5u);
  for (const auto& l : run.grid.levels)
    std::printf("level %d: %zu cells, %zu kept, %zu points, %.3f s\n", l.resolution, l.cells, l.cells_kept,
                l.points_evaluated, l.seconds);
  EXPECT_LT(run.grid.points_evaluated * 20, run.grid.dense_points()) << "a sphere across 80% of the box";
  const MeshTopology t = mesh_topology(run.mesh.triangles);
  EXPECT_TRUE(t.closed_manifold());
  EXPECT_EQ(t.euler_characteristic(), 2);
}

}  // namespace
