// Hierarchical occupancy-grid evaluation. See occupancy_grid.hpp for the grid and the keep rule.
//
// The bookkeeping of the levels (which cells, which nodes) is on the host, in sorted uint32 lists,
// so every list comes out in index order whatever the field does; the field evaluation — the hot
// path, a network forward per node — is on the device, chunked by the memory budget.
#include "geometry/mesh/occupancy_grid.hpp"

#include <algorithm>
#include <chrono>
#include <cfloat>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

#include "nn/fused_mlp.hpp"
#include "nn/layers.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::geometry {

MemoryBudget MemoryBudget::for_device(const ocl::DeviceInfo& device) {
  MemoryBudget b;
  b.max_alloc_bytes = static_cast<size_t>(device.max_alloc_bytes);
  b.total_bytes = static_cast<size_t>(device.global_mem_bytes / 2);
  if (b.max_alloc_bytes == 0) b.max_alloc_bytes = size_t{128} << 20;  // a device that reports nothing
  if (b.total_bytes == 0) b.total_bytes = b.max_alloc_bytes;
  if (const char* env = std::getenv("CTRLAVATAR_MAX_ALLOC_MB"); env && *env) {
    char* end = nullptr;
    const double mb = std::strtod(env, &end);
    if (end == env || *end != '\0' || !(mb >= 1) || mb > 1e9)
      throw std::invalid_argument(std::string("CTRLAVATAR_MAX_ALLOC_MB: must be a number of MiB ≥ 1, not '") +
                                  env + "'");
    const size_t limit = static_cast<size_t>(mb * 1048576.0);
    b.max_alloc_bytes = std::min(b.max_alloc_bytes, limit);
    b.total_bytes = std::min(b.total_bytes, limit);
  }
  b.max_alloc_bytes = std::min(b.max_alloc_bytes, b.total_bytes);
  return b;
}

void AllocationLog::note_buffer(size_t bytes, const std::string& label) {
  if (bytes > largest_buffer_bytes) {
    largest_buffer_bytes = bytes;
    largest_buffer = label;
  }
}
void AllocationLog::note_pass(size_t bytes) { peak_pass_bytes = std::max(peak_pass_bytes, bytes); }

size_t chunk_points(const MemoryBudget& budget, size_t bytes_per_point, size_t largest_per_point) {
  // 12 bytes of coordinates and 4 of values per point travel with every chunk. An eighth of the
  // budget is left for what the counts from layer shapes do not see (a GEMM rounding its rows up to
  // a tile, the weights, small scratch), so no allocation can exceed CL_DEVICE_MAX_MEM_ALLOC_SIZE.
  const size_t largest = std::max<size_t>(largest_per_point, 12);
  const size_t total = bytes_per_point + 16;
  size_t n = std::min(budget.max_alloc_bytes / 8 * 7 / largest, budget.total_bytes / 8 * 7 / total);
  return std::max<size_t>(n, 1);
}

// ---- CallbackField

CallbackField::CallbackField(Values values, Gradients gradients, double fd_step)
    : values_(std::move(values)), gradients_(std::move(gradients)), fd_step_(fd_step) {
  if (!values_) throw std::invalid_argument("CallbackField: no value function");
}

void CallbackField::values(ocl::Context&, const float* xyz, size_t n, size_t, float* values, AllocationLog&) {
  std::vector<double> p(xyz, xyz + 3 * n), v(n, std::numeric_limits<double>::quiet_NaN());
  values_(p.data(), n, v.data());
  for (size_t i = 0; i < n; ++i) values[i] = static_cast<float>(v[i]);
  evaluated_ += n;
}

void CallbackField::gradients(ocl::Context&, const float* xyz, size_t n, size_t, float* gradients,
                              AllocationLog&) {
  std::vector<double> p(xyz, xyz + 3 * n), g(3 * n, std::numeric_limits<double>::quiet_NaN());
  if (gradients_) {
    gradients_(p.data(), n, g.data());
  } else {  // central differences, all six offsets in one call
    std::vector<double> q(18 * n), v(6 * n);
    for (size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a)
        for (int s = 0; s < 2; ++s) {
          double* r = &q[3 * (6 * i + 2 * a + s)];
          for (int b = 0; b < 3; ++b) r[b] = p[3 * i + b];
          r[a] += s ? -fd_step_ : fd_step_;
        }
    values_(q.data(), 6 * n, v.data());
    for (size_t i = 0; i < n; ++i)
      for (int a = 0; a < 3; ++a) g[3 * i + a] = (v[6 * i + 2 * a] - v[6 * i + 2 * a + 1]) / (2 * fd_step_);
  }
  for (size_t i = 0; i < 3 * n; ++i) gradients[i] = static_cast<float>(g[i]);
}

// ---- NetworkField

struct NetworkField::Impl {
  std::unique_ptr<nn::FusedMlpForward> fused;
  nn::UnitTangents tangents;
  nn::Tensor x;
  Impl(ocl::Context& ctx) : tangents(ctx, {0, 1, 2}) {}
};

NetworkField::NetworkField(ocl::Context& ctx, nn::Mlp& mlp) : mlp_(mlp), impl_(std::make_unique<Impl>(ctx)) {
  const auto& c = mlp.config();
  if (c.input != 3 || c.output != 1)
    throw std::invalid_argument("NetworkField: the network must map xyz (3 inputs) to one value, not " +
                                std::to_string(c.input) + " → " + std::to_string(c.output));
  if (nn::FusedMlpForward::supports(mlp)) impl_->fused = std::make_unique<nn::FusedMlpForward>(ctx, mlp);
}
NetworkField::~NetworkField() = default;
bool NetworkField::fused() const { return impl_->fused != nullptr; }

size_t NetworkField::largest_per_point(size_t slabs) const {
  const auto& c = mlp_.config();
  if (slabs == 1 && fused()) return 4 * std::max<size_t>(c.input, c.output);
  size_t widest = std::max(c.input, c.encoded_input());
  for (const auto& [in, out] : c.layer_shapes()) widest = std::max({widest, in, out});
  return 4 * slabs * widest;
}

size_t NetworkField::bytes_per_point(size_t slabs) const {
  const auto& c = mlp_.config();
  if (slabs == 1 && fused()) return 4 * 2 * (c.input + c.output);  // input, its transpose, output
  // The input (and its seeded copy), the encoding, every Linear's output and its activation, every
  // skip's concatenation; × 5/4 for what the layers keep besides (reduction scratch).
  size_t floats = 2 * c.input + c.encoded_input();
  for (const auto& shape : c.layer_shapes()) floats += 2 * shape.second;
  floats += c.skip.size() * c.hidden;
  return 4 * slabs * floats * 5 / 4;
}

// Pads the chunk to the capacity with its last point, so the tensors keep one size from chunk to chunk.
void NetworkField::upload_padded(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity) {
  std::vector<float> host(3 * capacity);
  std::copy(xyz, xyz + 3 * n, host.begin());
  for (size_t i = n; i < capacity; ++i)
    for (int a = 0; a < 3; ++a) host[3 * i + a] = xyz[3 * (n - 1) + a];
  impl_->x.reshape(ctx, capacity, 3, 1, "extraction points");
  impl_->x.upload(ctx.queue(), host);
}

void NetworkField::values(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* values,
                          AllocationLog& log) {
  if (n == 0) return;
  if (n > capacity) throw std::logic_error("NetworkField: chunk larger than its capacity");
  upload_padded(ctx, xyz, n, capacity);
  const nn::Tensor& y = impl_->fused ? impl_->fused->forward(ctx, impl_->x) : mlp_.forward(ctx, impl_->x);
  y.buffer().download(ctx.queue(), values, n, 0);
  log.note_buffer(capacity * value_largest_bytes_per_point(),
                  "network activations (" + std::to_string(capacity) + " points)");
  log.note_pass(capacity * value_bytes_per_point() + 16 * capacity);
  ++log.chunks;
}

void NetworkField::gradients(ocl::Context& ctx, const float* xyz, size_t n, size_t capacity, float* gradients,
                             AllocationLog& log) {
  if (n == 0) return;
  if (n > capacity) throw std::logic_error("NetworkField: chunk larger than its capacity");
  upload_padded(ctx, xyz, n, capacity);
  const nn::Tensor& y = mlp_.forward(ctx, impl_->tangents.seed(ctx, impl_->x));
  // Slab k (1..3) holds ∂f/∂x_{k−1} for every point.
  std::vector<float> slab(n);
  for (int a = 0; a < 3; ++a) {
    y.buffer().download(ctx.queue(), slab.data(), n, static_cast<size_t>(a + 1) * capacity);
    for (size_t i = 0; i < n; ++i) gradients[3 * i + static_cast<size_t>(a)] = slab[i];
  }
  log.note_buffer(capacity * gradient_largest_bytes_per_point(),
                  "network tangents (" + std::to_string(capacity) + " points)");
  log.note_pass(capacity * gradient_bytes_per_point() + 16 * capacity);
  ++log.chunks;
}

// ---- the grid

Eigen::Vector3d OccupancyGrid::node_position(std::uint32_t node) const {
  const std::uint32_t n = static_cast<std::uint32_t>(resolution) + 1;
  const Eigen::Vector3d ijk(node % n, (node / n) % n, node / (n * n));
  return box.lower + ijk.cwiseProduct(spacing());
}

float OccupancyGrid::value(std::uint32_t node) const {
  const auto it = std::lower_bound(nodes.begin(), nodes.end(), node);
  if (it == nodes.end() || *it != node)
    throw std::out_of_range("OccupancyGrid: node " + std::to_string(node) + " was not evaluated");
  return values[static_cast<size_t>(it - nodes.begin())];
}

namespace {

// A set of node indices of one level's (r+1)³ grid as a bitset with a rank table: sorted
// enumeration by a scan and index → position in O(1) (the level lists reach millions of nodes).
class NodeSet {
 public:
  explicit NodeSet(size_t n) : bits_((n + 63) / 64, 0) {}
  void insert(size_t i) { bits_[i >> 6] |= std::uint64_t{1} << (i & 63); }
  void finish() {
    prefix_.resize(bits_.size());
    size_t sum = 0;
    for (size_t w = 0; w < bits_.size(); ++w) {
      prefix_[w] = sum;
      sum += static_cast<size_t>(__builtin_popcountll(bits_[w]));
    }
    count_ = sum;
  }
  size_t count() const { return count_; }
  size_t rank(size_t i) const {
    const std::uint64_t below = (std::uint64_t{1} << (i & 63)) - 1;
    return prefix_[i >> 6] + static_cast<size_t>(__builtin_popcountll(bits_[i >> 6] & below));
  }
  template <class F>
  void for_each(F&& f) const {
    for (size_t w = 0; w < bits_.size(); ++w)
      for (std::uint64_t word = bits_[w]; word; word &= word - 1)
        f(64 * w + static_cast<size_t>(__builtin_ctzll(word)));
  }

 private:
  std::vector<std::uint64_t> bits_;
  std::vector<size_t> prefix_;
  size_t count_ = 0;
};

void check_options(const OccupancyGridOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("occupancy grid: " + what); };
  if (o.base_resolution < 1)
    bad("base_resolution must be at least 1 (got " + std::to_string(o.base_resolution) + ")");
  if (o.resolution < o.base_resolution || o.resolution > 512)
    bad("resolution must be in [base_resolution, 512] (got " + std::to_string(o.resolution) + ")");
  int r = o.base_resolution;
  while (r < o.resolution) r *= 2;
  if (r != o.resolution)
    bad("resolution " + std::to_string(o.resolution) + " is not base_resolution " +
        std::to_string(o.base_resolution) + " times a power of two");
  for (int a = 0; a < 3; ++a)
    if (!(o.box.upper[a] > o.box.lower[a]) || !std::isfinite(o.box.upper[a] - o.box.lower[a]))
      bad("box: upper must exceed lower on every axis");
  if (!std::isfinite(o.level)) bad("level must be finite");
  if (!(o.lipschitz_margin >= 0) || !std::isfinite(o.lipschitz_margin)) bad("lipschitz_margin must be ≥ 0");
  if (o.dilation < 0 || o.dilation > 4)
    bad("dilation must be in [0, 4] (got " + std::to_string(o.dilation) + ")");
}

}  // namespace

OccupancyGrid evaluate_occupancy_grid(ocl::Context& ctx, GridField& field,
                                      const OccupancyGridOptions& options, const MemoryBudget& budget,
                                      AllocationLog& log,
                                      const std::function<void(const GridLevelStats&)>& progress) {
  check_options(options);
  using Clock = std::chrono::steady_clock;
  const std::uint32_t R = static_cast<std::uint32_t>(options.resolution), N = R + 1;
  OccupancyGrid grid;
  grid.box = options.box;
  grid.resolution = options.resolution;
  grid.inside_positive = options.inside_positive;
  const Eigen::Vector3d h = grid.spacing();
  const size_t chunk =
      chunk_points(budget, field.value_bytes_per_point(), field.value_largest_bytes_per_point());
  const double sign = options.inside_positive ? 1.0 : -1.0;

  // The previous level's nodes (fine indices, increasing) and values, for reuse.
  std::vector<std::uint32_t> prev_nodes;
  std::vector<float> prev_values;
  std::vector<std::uint8_t> prev_padded;
  // Cells of the current level r, as (i, j, k) packed i + r(j + rk), increasing.
  std::uint32_t r = static_cast<std::uint32_t>(options.base_resolution);
  std::vector<std::uint32_t> cells(static_cast<size_t>(r) * r * r);
  for (size_t c = 0; c < cells.size(); ++c) cells[c] = static_cast<std::uint32_t>(c);

  for (;;) {
    const auto start = Clock::now();
    const std::uint32_t step = R / r;  // fine nodes per cell edge
    GridLevelStats stats;
    stats.resolution = static_cast<int>(r);
    stats.cells = cells.size();
    // Corner nodes of the cells: marked in the level's own (r+1)³ grid, listed in increasing order
    // as fine node indices (the map (i, j, k) → step·(i, j, k) keeps the order: z, then y, then x).
    const std::uint32_t rn = r + 1;
    NodeSet marks(static_cast<size_t>(rn) * rn * rn);
    for (std::uint32_t c : cells) {
      const std::uint32_t i = c % r, j = (c / r) % r, k = c / (r * r), origin = i + rn * (j + rn * k);
      for (int q = 0; q < 8; ++q)
        marks.insert(
            origin + static_cast<std::uint32_t>(q & 1) +
            rn * (static_cast<std::uint32_t>((q >> 1) & 1) + rn * static_cast<std::uint32_t>((q >> 2) & 1)));
    }
    marks.finish();
    std::vector<std::uint32_t> nodes;
    nodes.reserve(marks.count());
    marks.for_each([&](size_t m) {
      const std::uint32_t local = static_cast<std::uint32_t>(m);
      const std::uint32_t i = local % rn, j = (local / rn) % rn, k = local / (rn * rn);
      nodes.push_back(i * step + N * (j * step + N * k * step));
    });

    // Values: reused from the previous level where evaluated there (merge of two sorted lists).
    std::vector<float> values(nodes.size(), std::numeric_limits<float>::quiet_NaN());
    std::vector<std::uint8_t> padded(nodes.size(), 0);
    std::vector<size_t> pending;
    for (size_t a = 0, b = 0; a < nodes.size(); ++a) {
      while (b < prev_nodes.size() && prev_nodes[b] < nodes[a]) ++b;
      if (b < prev_nodes.size() && prev_nodes[b] == nodes[a]) {
        values[a] = prev_values[b];
        padded[a] = prev_padded[b];
      } else {
        pending.push_back(a);
      }
    }
    // Chunks no larger than the level needs (a device field pads every chunk to this size).
    const size_t level_chunk = std::max<size_t>(1, std::min(chunk, pending.size()));
    std::vector<float> xyz, out;
    size_t non_finite = 0, first_bad = 0;
    for (size_t begin = 0; begin < pending.size(); begin += level_chunk) {
      const size_t n = std::min(level_chunk, pending.size() - begin);
      xyz.resize(3 * n);
      out.assign(n, std::numeric_limits<float>::quiet_NaN());
      for (size_t p = 0; p < n; ++p) {
        const std::uint32_t node = nodes[pending[begin + p]];
        const std::uint32_t ii = node % N, jj = (node / N) % N, kk = node / (N * N);
        xyz[3 * p + 0] = static_cast<float>(options.box.lower.x() + ii * h.x());
        xyz[3 * p + 1] = static_cast<float>(options.box.lower.y() + jj * h.y());
        xyz[3 * p + 2] = static_cast<float>(options.box.lower.z() + kk * h.z());
      }
      field.values(ctx, xyz.data(), n, level_chunk, out.data(), log);
      for (size_t p = 0; p < n; ++p) {
        const size_t a = pending[begin + p];
        const std::uint32_t node = nodes[a];
        float s = static_cast<float>(sign * (static_cast<double>(out[p]) - options.level));
        if (!std::isfinite(out[p]) || !std::isfinite(s)) {
          if (non_finite++ == 0) first_bad = a;
          continue;
        }
        const std::uint32_t ii = node % N, jj = (node / N) % N, kk = node / (N * N);
        const bool boundary = ii == 0 || jj == 0 || kk == 0 || ii == R || jj == R || kk == R;
        if (boundary && s > 0) {  // pad with outside (see the header)
          s = -s;
          padded[a] = 1;
        }
        if (s == 0) s = -FLT_MIN;
        values[a] = s;
      }
    }
    stats.points_evaluated = pending.size();
    grid.points_evaluated += pending.size();
    if (non_finite > 0) {
      const Eigen::Vector3d p = grid.node_position(nodes[first_bad]);
      throw std::runtime_error("occupancy grid: the field returned " + std::to_string(non_finite) +
                               " non-finite value(s) (NaN or Inf) at level " + std::to_string(r) +
                               "³, the first at (" + std::to_string(p.x()) + ", " + std::to_string(p.y()) +
                               ", " + std::to_string(p.z()) + ")");
    }

    auto corner_value = [&](std::uint32_t i, std::uint32_t j, std::uint32_t k, int q) {
      const std::uint32_t local = (i + static_cast<std::uint32_t>(q & 1)) +
                                  rn * ((j + static_cast<std::uint32_t>((q >> 1) & 1)) +
                                        rn * (k + static_cast<std::uint32_t>((q >> 2) & 1)));
      return values[marks.rank(local)];
    };

    if (r == R) {
      for (std::uint32_t c : cells) {
        const std::uint32_t i = c % r, j = (c / r) % r, k = c / (r * r);
        bool any_in = false, any_out = false;
        for (int q = 0; q < 8; ++q) (corner_value(i, j, k, q) > 0 ? any_in : any_out) = true;
        if (any_in && any_out) grid.cells.push_back(c);
      }
      for (size_t a = 0; a < nodes.size(); ++a) grid.boundary_inside_nodes += padded[a];
      stats.cells_kept = grid.cells.size();
      stats.seconds = std::chrono::duration<double>(Clock::now() - start).count();
      grid.levels.push_back(stats);
      if (progress) progress(stats);
      grid.nodes = std::move(nodes);
      grid.values = std::move(values);
      break;
    }

    // Keep, dilate, split.
    const double diagonal = h.norm() * step;
    const float reach = static_cast<float>(options.lipschitz_margin * diagonal);
    std::vector<std::uint8_t> keep(static_cast<size_t>(r) * r * r, 0);
    for (std::uint32_t c : cells) {
      const std::uint32_t i = c % r, j = (c / r) % r, k = c / (r * r);
      float lo = std::numeric_limits<float>::infinity(), hi = -lo;
      for (int q = 0; q < 8; ++q) {
        const float v = corner_value(i, j, k, q);
        lo = std::min(lo, v);
        hi = std::max(hi, v);
      }
      if (!(hi >= -reach && lo <= reach)) continue;
      ++stats.cells_kept;
      const int d = options.dilation;
      for (int dk = -d; dk <= d; ++dk)
        for (int dj = -d; dj <= d; ++dj)
          for (int di = -d; di <= d; ++di) {
            const long ni = long(i) + di, nj = long(j) + dj, nk = long(k) + dk;
            if (ni < 0 || nj < 0 || nk < 0 || ni >= long(r) || nj >= long(r) || nk >= long(r)) continue;
            keep[static_cast<size_t>(ni + long(r) * (nj + long(r) * nk))] = 1;
          }
    }
    const std::uint32_t r2 = 2 * r;
    std::vector<std::uint32_t> children;
    for (size_t c = 0; c < keep.size(); ++c) {
      if (!keep[c]) continue;
      const std::uint32_t i = static_cast<std::uint32_t>(c % r), j = static_cast<std::uint32_t>((c / r) % r),
                          k = static_cast<std::uint32_t>(c / (size_t(r) * r));
      for (int q = 0; q < 8; ++q)
        children.push_back((2 * i + (q & 1)) +
                           r2 * ((2 * j + ((q >> 1) & 1)) + r2 * (2 * k + ((q >> 2) & 1))));
    }
    std::sort(children.begin(), children.end());
    stats.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    grid.levels.push_back(stats);
    if (progress) progress(stats);
    prev_nodes = std::move(nodes);
    prev_values = std::move(values);
    prev_padded = std::move(padded);
    cells = std::move(children);
    r = r2;
    if (cells.empty()) {
      grid.levels.push_back(GridLevelStats{static_cast<int>(r), 0, 0, 0, 0.0});
      break;
    }
  }

  if (grid.cells.empty()) {
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    for (float v : grid.values) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    for (float v : prev_values) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
    throw std::runtime_error("occupancy grid: no surface: " + std::to_string(grid.points_evaluated) +
                             " value(s) evaluated, none crosses level " + std::to_string(options.level) +
                             " inside the box (f − level, inside positive, in [" + std::to_string(lo) + ", " +
                             std::to_string(hi) + "])");
  }
  return grid;
}

}  // namespace ctrlavatar::geometry
