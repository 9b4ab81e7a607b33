#pragma once
// Hierarchical evaluation of an occupancy field over a box (the reference's MISE, with the network
// on the device), and the memory budget every extraction pass is chunked by.
//
// The grid: R cells a side (R = base · 2^k, R ≤ 512), nodes x_ijk = lower + (i, j, k) ⊙ h with
// h = (upper − lower) / R, node n = i + (R+1)(j + (R+1)k) (a uint32 for R ≤ 512). Values are kept as
// s = f − level (inside_positive, occupancy logits) or s = level − f (signed distances), so s > 0 is
// inside everywhere below.
//
// Levels r = base, 2·base, …, R. At level r the active cells (all r³ at the first) have their
// corners evaluated (a node already evaluated at a coarser level is reused, not evaluated again).
// A cell of diagonal d is kept when its corner values straddle the level within the margin
//     max_c s_c ≥ −m·d   and   min_c s_c ≤ m·d                      (m = lipschitz_margin)
// which, for a field with |∇f| ≤ m, holds for every cell the zero set passes through: every corner
// is within d of a zero. m = 0 keeps exactly the sign-changing cells. The kept cells are then dilated
// by `dilation` cells (26-neighbourhood) and split into their 8 children. At r = R the cells whose
// corner signs differ are the output, in increasing cell index (so the result does not depend on
// how they were found: a refinement that misses nothing gives the same cells as dense evaluation).
//
// The box's boundary is padded with outside: an inside node on the grid's boundary gets s → −s, so
// the surface closes there about half a voxel inside the box; the count of such nodes is reported.
// A value of exactly 0 becomes −FLT_MIN (outside), so every crossed edge has one vertex strictly
// inside it. Non-finite values are an error naming their count.
#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "host/ocl/context.hpp"
#include "nn/mlp.hpp"

namespace ctrlavatar::geometry {

// Device memory the extraction may use: a single buffer at most max_alloc_bytes, the buffers of one
// pass together at most total_bytes. From the device (CL_DEVICE_MAX_MEM_ALLOC_SIZE, half of
// CL_DEVICE_GLOBAL_MEM_SIZE); CTRLAVATAR_MAX_ALLOC_MB=N lowers both to N MiB (the limit the code
// believes, for tests and for devices shared with other work).
struct MemoryBudget {
  size_t max_alloc_bytes = 0;
  size_t total_bytes = 0;
  static MemoryBudget for_device(const ocl::DeviceInfo& device);
};

// What the passes allocated on the device: the largest single buffer and the largest sum of the
// buffers one pass held at once (the network's tensors counted from their shapes).
struct AllocationLog {
  size_t largest_buffer_bytes = 0;
  std::string largest_buffer;  // its label
  size_t peak_pass_bytes = 0;
  size_t chunks = 0;  // device launches of the chunked passes (evaluation and marching)
  void note_buffer(size_t bytes, const std::string& label);
  void note_pass(size_t bytes);
};

// A scalar field the grid can evaluate: f at points, and ∇f at points (for normals).
class GridField {
 public:
  virtual ~GridField() = default;
  // Device bytes one point costs during values() (all buffers) and in its largest buffer; the
  // same for gradients(). 0 for fields evaluated on the host.
  virtual size_t value_bytes_per_point() const = 0;
  virtual size_t value_largest_bytes_per_point() const = 0;
  virtual size_t gradient_bytes_per_point() const = 0;
  virtual size_t gradient_largest_bytes_per_point() const = 0;
  // f at n points (xyz interleaved) into values[0..n); the caller keeps n ≤ capacity, the chunk size
  // it chose from the budget (a device field pads every call to `capacity` points, so its
  // buffers are allocated once).
  virtual void values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
                      AllocationLog& log) = 0;
  // ∇f at n points into gradients[0..3n).
  virtual void gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                         AllocationLog& log) = 0;
};

// A field around another one (adding to its values, or timing them): the same device memory per
// point as the field it wraps.
class WrappedField : public GridField {
 public:
  explicit WrappedField(GridField& inner) : inner_(inner) {}
  size_t value_bytes_per_point() const override { return inner_.value_bytes_per_point(); }
  size_t value_largest_bytes_per_point() const override { return inner_.value_largest_bytes_per_point(); }
  size_t gradient_bytes_per_point() const override { return inner_.gradient_bytes_per_point(); }
  size_t gradient_largest_bytes_per_point() const override {
    return inner_.gradient_largest_bytes_per_point();
  }

 protected:
  GridField& inner_;
};

// A field given by host functions (tests, analytic shapes). Without a gradient function, ∇f is the
// central difference with step `fd_step`.
class CallbackField : public GridField {
 public:
  using Values = std::function<void(const double* xyz, size_t n, double* values)>;
  using Gradients = std::function<void(const double* xyz, size_t n, double* gradients)>;
  explicit CallbackField(Values values, Gradients gradients = {}, double fd_step = 1e-5);
  size_t value_bytes_per_point() const override { return 0; }
  size_t value_largest_bytes_per_point() const override { return 0; }
  size_t gradient_bytes_per_point() const override { return 0; }
  size_t gradient_largest_bytes_per_point() const override { return 0; }
  void values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
              AllocationLog& log) override;
  void gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                 AllocationLog& log) override;
  size_t points_evaluated() const { return evaluated_; }

 private:
  Values values_;
  Gradients gradients_;
  double fd_step_;
  size_t evaluated_ = 0;
};

// An nn::Mlp with one output (the logit or distance) and three inputs (xyz), on the device.
// Values through the fastest forward nn has for it (nn::FusedMlpForward when it supports the
// network, else the layer-by-layer Mlp::forward); gradients through the forward-mode tangent pass
// (nn::UnitTangents on x, y, z: the input Jacobian), which costs 4× a value pass and is only asked
// for at the final vertices. Memory per point is counted from the layer shapes (every layer's
// output and activation tensor, the encoding and the skip concatenations, × slabs).
class NetworkField : public GridField {
 public:
  NetworkField(ocl::Context& ctx, nn::Mlp& mlp);
  ~NetworkField() override;
  size_t value_bytes_per_point() const override { return bytes_per_point(1); }
  size_t value_largest_bytes_per_point() const override { return largest_per_point(1); }
  size_t gradient_bytes_per_point() const override { return bytes_per_point(4); }
  size_t gradient_largest_bytes_per_point() const override { return largest_per_point(4); }
  void values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
              AllocationLog& log) override;
  void gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                 AllocationLog& log) override;
  bool fused() const;  // whether values() runs the fused kernel

 private:
  size_t bytes_per_point(size_t slabs) const;
  size_t largest_per_point(size_t slabs) const;
  void upload_padded(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity);
  struct Impl;
  nn::Mlp& mlp_;
  std::unique_ptr<Impl> impl_;
};

struct GridBox {
  Eigen::Vector3d lower = Eigen::Vector3d::Constant(-1.0);
  Eigen::Vector3d upper = Eigen::Vector3d::Constant(1.0);
};

struct OccupancyGridOptions {
  GridBox box;
  int base_resolution = 32;  // the first level's cells a side (= resolution: dense evaluation)
  int resolution = 256;      // the final cells a side: base · 2^k, at most 512
  double level = 0.0;        // the iso-level of f
  bool inside_positive =
      true;  // occupancy logits: f > level inside; false: signed distance (f < level inside)
  // m of the keep rule above, in field units per box unit (a bound on |∇f|); 0: sign changes only.
  double lipschitz_margin = 0.0;
  int dilation = 1;  // cells added around every kept cell before splitting (0: none)
};

struct GridLevelStats {
  int resolution = 0;
  size_t cells = 0;             // cells evaluated at this level
  size_t cells_kept = 0;        // kept for refinement (at the last level: the sign-changing cells)
  size_t points_evaluated = 0;  // new nodes evaluated at this level
  double seconds = 0;
};

struct OccupancyGrid {
  GridBox box;
  int resolution = 0;
  bool inside_positive = true;       // as the options said: the outward normal is −∇f (else +∇f)
  std::vector<std::uint32_t> nodes;  // every evaluated node of the last level, increasing
  std::vector<float> values;         // s per node (see the top), after boundary padding
  std::vector<std::uint32_t> cells;  // sign-changing cells of the last level, increasing (i + R(j + Rk))
  std::vector<GridLevelStats> levels;
  size_t points_evaluated = 0;       // all levels
  size_t boundary_inside_nodes = 0;  // last-level boundary nodes that were inside (padded)
  size_t dense_points() const {
    const size_t n = static_cast<size_t>(resolution) + 1;
    return n * n * n;
  }
  Eigen::Vector3d spacing() const { return (box.upper - box.lower) / static_cast<double>(resolution); }
  Eigen::Vector3d node_position(std::uint32_t node) const;
  // s at a node of the last level (binary search); throws if it was not evaluated.
  float value(std::uint32_t node) const;
};

// Evaluates `field` hierarchically (see the top). `progress`, when given, is called after each level.
// Throws std::invalid_argument for bad options (naming the option) and std::runtime_error for
// non-finite values (naming their count and the first point) or no sign change at all (naming the
// count of values and their range).
OccupancyGrid evaluate_occupancy_grid(ocl::Context& ctx, GridField& field,
                                      const OccupancyGridOptions& options, const MemoryBudget& budget,
                                      AllocationLog& log,
                                      const std::function<void(const GridLevelStats&)>& progress = {});

// Points per device chunk for a field pass: the most that keeps each buffer under 7/8 of max_alloc
// and the pass under 7/8 of total (with the 16 bytes per point of coordinates and values), at least 1.
size_t chunk_points(const MemoryBudget& budget, size_t bytes_per_point, size_t largest_per_point);

}  // namespace ctrlavatar::geometry
