// Host side of the device rasterizer: uploads, the kernel sequence of kernels/render_raster.cl, the
// exclusive scan of the tile counts (on the host: one small blocking read per render, and the
// total sizes the tile lists exactly), and the plain C++ host rasterizer used as reference.
#include "render/rasterizer.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "host/ocl/kernel.hpp"

namespace ctrlavatar::render {

namespace {

constexpr int kTile = 8;          // RASTER_TILE
constexpr int kSetupFloats = 18;  // RASTER_SETUP_FLOATS

void bad(const std::string& field, const std::string& problem) {
  throw std::invalid_argument("raster mesh: " + field + ": " + problem);
}

// Reuses `b` when it already holds `count` elements (at least `count` when `at_least`), so
// repeated calls of one size (a texture step) allocate nothing; else allocates anew.
template <class T>
ocl::Buffer<T>& ensure(ocl::Context& ctx, ocl::Buffer<T>& b, size_t count, const char* label,
                       bool at_least = false) {
  if (at_least ? b.size() < count : b.size() != count) b = ocl::Buffer<T>(ctx, count, label);
  return b;
}

double total_ms(const std::vector<ocl::Event>& events) {
  double ms = 0;
  for (const auto& e : events)
    if (e.valid()) ms += e.elapsed_ms();
  return ms;
}

}  // namespace

void RasterMesh::validate() const {
  if (positions.size() % 3)
    bad("positions", "size " + std::to_string(positions.size()) + " is not a multiple of 3");
  if (triangles.size() % 3)
    bad("triangles", "size " + std::to_string(triangles.size()) + " is not a multiple of 3");
  const size_t V = vertex_count();
  if (V > std::numeric_limits<uint32_t>::max() / 3 ||
      triangle_count() > std::numeric_limits<uint32_t>::max() / 3)
    bad("size", "over 2^32/3 vertices or triangles");
  if (channels < 0) bad("channels", "negative");
  if (attributes.size() != V * static_cast<size_t>(channels))
    bad("attributes", "size " + std::to_string(attributes.size()) + ", expected vertices x channels = " +
                          std::to_string(V * static_cast<size_t>(channels)));
  if (!uvs.empty() && uvs.size() != 2 * V)
    bad("uvs", "size " + std::to_string(uvs.size()) + ", expected 2 x vertices");
  for (size_t i = 0; i < triangles.size(); ++i)
    if (triangles[i] >= V)
      bad("triangles", "triangle " + std::to_string(i / 3) + " uses vertex " + std::to_string(triangles[i]) +
                           " of " + std::to_string(V));
  for (float v : positions)
    if (!std::isfinite(v)) bad("positions", "not finite");
  for (float v : attributes)
    if (!std::isfinite(v)) bad("attributes", "not finite");
  for (float v : uvs)
    if (!std::isfinite(v)) bad("uvs", "not finite");
}

std::array<float, kRasterCameraFloats> pack_camera(const Camera& c) {
  c.validate();
  std::array<float, kRasterCameraFloats> p{};
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k) p[3 * r + k] = static_cast<float>(c.R(r, k));
  for (int r = 0; r < 3; ++r) p[9 + r] = static_cast<float>(c.t(r));
  p[12] = static_cast<float>(c.fx), p[13] = static_cast<float>(c.fy);
  p[14] = static_cast<float>(c.cx), p[15] = static_cast<float>(c.cy);
  p[16] = static_cast<float>(c.near);
  p[17] = c.projection == Projection::Orthographic ? 1.0f : 0.0f;
  return p;
}

Rasterizer::Rasterizer(ocl::Context& ctx, const std::string& build_options)
    : per_pixel_kernel(ctx.device().is_gpu()),
      ctx_(ctx),
      program_(&ctx.program("render_raster.cl", build_options)) {}

void Rasterizer::set_mesh(const RasterMesh& mesh) {
  mesh.validate();
  mesh_ = mesh;
  auto& q = ctx_.queue();
  positions_ = ocl::Buffer<float>(ctx_, std::max<size_t>(mesh.positions.size(), 3), "raster positions");
  positions_.upload(q, mesh.positions.data(), mesh.positions.size());
  triangles_ = ocl::Buffer<uint32_t>(ctx_, std::max<size_t>(mesh.triangles.size(), 3), "raster triangles");
  triangles_.upload(q, mesh.triangles.data(), mesh.triangles.size());
  attributes_ = ocl::Buffer<float>(ctx_, std::max<size_t>(mesh.attributes.size(), 1), "raster attributes");
  attributes_.upload(q, mesh.attributes.data(), mesh.attributes.size());
  uvs_ = ocl::Buffer<float>(ctx_, std::max<size_t>(mesh.uvs.size(), 2), "raster uvs");
  uvs_.upload(q, mesh.uvs.data(), mesh.uvs.size());
  // Each vertex's corners (3·triangle + corner) in triangle order: the backward's fixed order.
  const size_t V = mesh.vertex_count();
  std::vector<uint32_t> start(V + 1, 0), corners(mesh.triangles.size());
  for (uint32_t v : mesh.triangles) ++start[v + 1];
  for (size_t v = 0; v < V; ++v) start[v + 1] += start[v];
  std::vector<uint32_t> next(start.begin(), start.end() - 1);
  for (size_t j = 0; j < mesh.triangles.size(); ++j)
    corners[next[mesh.triangles[j]]++] = static_cast<uint32_t>(j);
  corner_start_ = ocl::Buffer<uint32_t>(ctx_, start, "raster corner starts");
  corners_ = ocl::Buffer<uint32_t>(ctx_, std::max<size_t>(corners.size(), 1), "raster corners");
  corners_.upload(q, corners.data(), corners.size());
  views_ = 0;  // a render must come before the next backward
}

void Rasterizer::set_texture(const RasterTexture& texture) {
  if (!texture.empty()) {
    if (texture.width <= 0 || texture.height <= 0 || texture.channels < 0)
      throw std::invalid_argument("raster texture: size " + std::to_string(texture.width) + "x" +
                                  std::to_string(texture.height) + " is empty");
    if (texture.texels.size() != static_cast<size_t>(texture.width) * texture.height * texture.channels)
      throw std::invalid_argument("raster texture: texels: size " + std::to_string(texture.texels.size()) +
                                  ", expected height x width x channels");
  }
  texture_ = texture;
  texture_buf_ = ocl::Buffer<float>(ctx_, std::max<size_t>(texture.texels.size(), 1), "raster texture");
  texture_buf_.upload(ctx_.queue(), texture.texels.data(), texture.texels.size());
  views_ = 0;
}

RasterImages Rasterizer::render(const std::vector<Camera>& cameras, const std::vector<float>& background) {
  render_on_device(cameras, background);
  auto& q = ctx_.queue();
  const size_t pixels = static_cast<size_t>(width_) * height_ * views_;
  RasterImages out;
  out.views = views_, out.width = width_, out.height = height_, out.channels = channels_;
  out.ids = ids_.download(q);
  const auto b = barys_.download(q);
  out.barys.resize(2 * pixels);
  for (size_t i = 0; i < pixels; ++i) out.barys[2 * i] = b[i].s[0], out.barys[2 * i + 1] = b[i].s[1];
  out.depth = depth_.download(q);
  if (channels_ > 0) out.image = image_.download(q);
  return out;
}

void Rasterizer::render_on_device(const std::vector<Camera>& cameras, const std::vector<float>& background) {
  if (cameras.empty()) throw std::invalid_argument("rasterizer: no cameras");
  if (positions_.empty())  // set_mesh always allocates
    throw std::invalid_argument("rasterizer: set_mesh before render");
  const int W = cameras[0].width, H = cameras[0].height;
  std::vector<float> packed;
  for (const auto& c : cameras) {
    if (c.width != W || c.height != H)
      throw std::invalid_argument("rasterizer: camera '" + c.name + "' is " + std::to_string(c.width) + "x" +
                                  std::to_string(c.height) + ", the batch's first is " + std::to_string(W) +
                                  "x" + std::to_string(H));
    const auto p = pack_camera(c);
    packed.insert(packed.end(), p.begin(), p.end());
  }
  const int CT = texture_.empty() ? 0 : texture_.channels;
  if (CT > 0 && mesh_.uvs.empty()) throw std::invalid_argument("rasterizer: a texture needs the mesh's uvs");
  const int CO = mesh_.channels + CT;
  if (background.size() != static_cast<size_t>(CO))
    throw std::invalid_argument("rasterizer: background has " + std::to_string(background.size()) +
                                " values, the image has " + std::to_string(CO) + " channels");
  auto& q = ctx_.queue();
  const uint32_t views = static_cast<uint32_t>(cameras.size());
  const uint32_t V = static_cast<uint32_t>(mesh_.vertex_count()),
                 T = static_cast<uint32_t>(mesh_.triangle_count());
  const int tiles_x = (W + kTile - 1) / kTile, tiles_y = (H + kTile - 1) / kTile;
  const size_t tiles = static_cast<size_t>(tiles_x) * tiles_y * views;
  const size_t pixels = static_cast<size_t>(W) * H * views;
  if (pixels * std::max(CO, 2) * sizeof(float) > ctx_.device().max_alloc_bytes)
    throw std::invalid_argument("rasterizer: " + std::to_string(views) + " views of " + std::to_string(W) +
                                "x" + std::to_string(H) + "x" + std::to_string(CO) +
                                " exceed the device's largest buffer: render fewer views per call");
  views_ = 0;  // until this render has run

  ensure(ctx_, cameras_, packed.size(), "raster cameras").upload(q, packed);
  ensure(ctx_, background_, std::max<size_t>(background.size(), 1), "raster background");
  background_.upload(q, background.data(), background.size());
  const size_t VT = static_cast<size_t>(std::max(V, 1u)) * views,
               TT = static_cast<size_t>(std::max(T, 1u)) * views;
  ensure(ctx_, camera_points_, VT, "raster camera points");
  ensure(ctx_, setup_, TT * kSetupFloats, "raster setup");
  ensure(ctx_, boxes_, TT, "raster boxes");
  ensure(ctx_, counts_, tiles, "raster tile counts");
  if (poison_outputs) {
    camera_points_.poison(q), setup_.poison(q), boxes_.poison(q);
  }
  std::vector<ocl::Event> ev;

  ocl::Kernel project(*program_, "raster_project");
  project.set_args(positions_, V, views, cameras_, camera_points_);
  ev.push_back(project.launch(q, ocl::NDRange(V, views), ocl::NDRange(64, 1)));
  ocl::Kernel setup(*program_, "raster_setup");
  setup.set_args(camera_points_, triangles_, V, T, views, cameras_, W, H, setup_, boxes_);
  ev.push_back(setup.launch(q, ocl::NDRange(T, views), ocl::NDRange(64, 1)));
  ev.push_back(counts_.fill(q, 0u));
  ocl::Kernel count(*program_, "raster_bin_count");
  count.set_args(boxes_, T, views, tiles_x, tiles_y, counts_);
  ev.push_back(count.launch(q, ocl::NDRange(T, views), ocl::NDRange(64, 1)));

  // Exclusive scan of the counts: the lists are sized exactly, so no triangle is ever dropped.
  const std::vector<uint32_t> counts = counts_.download(q);
  std::vector<cl_ulong> offsets(tiles + 1, 0);
  for (size_t i = 0; i < tiles; ++i) offsets[i + 1] = offsets[i] + counts[i];
  list_entries_ = offsets[tiles];
  if (list_entries_ * sizeof(uint32_t) > ctx_.device().max_alloc_bytes || list_entries_ > 0xFFFFFFFFull)
    throw std::invalid_argument(
        "rasterizer: " + std::to_string(list_entries_) +
        " (triangle, tile) pairs exceed the device's largest buffer: render fewer views per call");
  ensure(ctx_, offsets_, offsets.size(), "raster tile offsets").upload(q, offsets);
  const std::vector<uint32_t> cursors(offsets.begin(), offsets.end() - 1);
  ensure(ctx_, cursors_, cursors.size(), "raster tile cursors").upload(q, cursors);
  ensure(ctx_, lists_, std::max<size_t>(list_entries_, 1), "raster tile lists", true);
  if (poison_outputs) lists_.poison(q);
  ocl::Kernel fill(*program_, "raster_bin_fill");
  fill.set_args(boxes_, T, views, tiles_x, tiles_y, cursors_, lists_);
  ev.push_back(fill.launch(q, ocl::NDRange(T, views), ocl::NDRange(64, 1)));
  ocl::Kernel sort(*program_, "raster_bin_sort");
  sort.set_args(offsets_, counts_, static_cast<uint32_t>(tiles), lists_);
  ev.push_back(sort.launch1d(q, tiles, 16));

  ensure(ctx_, ids_, pixels, "raster ids");
  ensure(ctx_, barys_, pixels, "raster barycentrics");
  ensure(ctx_, depth_, pixels, "raster depth");
  ensure(ctx_, image_, pixels * std::max(CO, 1), "raster image");
  if (poison_outputs) ids_.poison(q), barys_.poison(q), depth_.poison(q), image_.poison(q);
  if (per_pixel_kernel) {
    ocl::Kernel raster(*program_, "raster_pixels");
    raster.set_args(setup_, boxes_, offsets_, counts_, lists_, cameras_, T, W, H, tiles_x, tiles_y, ids_,
                    barys_, depth_);
    ev.push_back(raster.launch(
        q, ocl::NDRange(static_cast<size_t>(tiles_x) * kTile, static_cast<size_t>(tiles_y) * kTile, views),
        ocl::NDRange(kTile, kTile, 1)));
  } else {
    ocl::Kernel raster(*program_, "raster_tiles");
    raster.set_args(setup_, boxes_, offsets_, counts_, lists_, cameras_, T, W, H, tiles_x, tiles_y, views,
                    ids_, barys_, depth_);
    ev.push_back(
        raster.launch(q, ocl::NDRange(static_cast<size_t>(tiles_x) * tiles_y, views), ocl::NDRange(16, 1)));
  }
  if (CO > 0) {
    ocl::Kernel shade(*program_, "raster_shade");
    shade.set_args(ids_, barys_, triangles_, attributes_, mesh_.channels, uvs_, texture_buf_, texture_.width,
                   texture_.height, CT, background_, static_cast<uint32_t>(pixels), image_);
    ev.push_back(shade.launch1d(q, pixels, 256));
  }
  views_ = static_cast<int>(views), width_ = W, height_ = H, channels_ = CO;
  forward_ms_ = total_ms(ev);
}

RasterGradients Rasterizer::backward(const std::vector<float>& grad_image) {
  if (views_ == 0)
    throw std::invalid_argument("rasterizer backward: no render of this mesh and texture before it");
  const size_t n = static_cast<size_t>(width_) * height_ * views_ * channels_;
  if (grad_image.size() != n)
    throw std::invalid_argument("rasterizer backward: grad_image has " + std::to_string(grad_image.size()) +
                                " values, the last render has " + std::to_string(n));
  auto& q = ctx_.queue();
  ensure(ctx_, grad_image_, std::max<size_t>(n, 1), "raster grad image").upload(q, grad_image.data(), n);
  backward_on_device(grad_image_);
  RasterGradients out;
  const size_t na = mesh_.vertex_count() * static_cast<size_t>(mesh_.channels);
  out.attributes.resize(na);
  grad_attributes_.download(q, out.attributes.data(), na);
  if (!texture_.empty()) out.texture = grad_texture_.download(q);
  return out;
}

void Rasterizer::backward_on_device(const ocl::Buffer<float>& g) {
  if (views_ == 0)
    throw std::invalid_argument("rasterizer backward: no render of this mesh and texture before it");
  const int C = mesh_.channels, CT = texture_.empty() ? 0 : texture_.channels, CO = C + CT;
  const size_t pixels = static_cast<size_t>(width_) * height_ * views_;
  if (g.size() < pixels * CO)
    throw std::invalid_argument("rasterizer backward: " + g.describe() +
                                " is smaller than the last render's " + std::to_string(pixels * CO) +
                                " values");
  auto& q = ctx_.queue();
  const uint32_t V = static_cast<uint32_t>(mesh_.vertex_count()),
                 T = static_cast<uint32_t>(mesh_.triangle_count());
  const uint32_t views = static_cast<uint32_t>(views_);
  std::vector<ocl::Event> ev;
  ocl::Buffer<float>& ga = ensure(ctx_, grad_attributes_, std::max<size_t>(static_cast<size_t>(V) * C, 1),
                                  "raster grad attributes");
  if (C > 0 && T > 0) {
    ocl::Buffer<float>& corners =
        ensure(ctx_, grad_corners_, static_cast<size_t>(T) * 3 * C * views, "raster grad corners");
    if (poison_outputs) corners.poison(q), ga.poison(q);
    ocl::Kernel k1(*program_, "raster_grad_corners");
    k1.set_args(ids_, barys_, boxes_, g, C, CO, T, views, width_, height_, corners);
    ev.push_back(k1.launch(q, ocl::NDRange(T, views), ocl::NDRange(16, 1)));
    ocl::Kernel k2(*program_, "raster_grad_vertices");
    k2.set_args(corners, corner_start_, corners_, C, V, T, views, ga);
    ev.push_back(k2.launch1d(q, V, 64));
  } else {
    ev.push_back(ga.fill(q, 0.0f));  // no channels, or nothing drawn from
  }
  if (CT > 0) {
    // P fixed pixel ranges, each with its own copy of the texture gradient. Zeroing and summing
    // the copies costs P·texels, so P stays near pixels/texels (2 to 16), and within memory.
    // It depends only on the sizes, never on the thread count: the same bits everywhere.
    const size_t n_tex = texture_.texels.size();
    const size_t budget = std::min<size_t>(ctx_.device().max_alloc_bytes, ctx_.device().global_mem_bytes / 4);
    const size_t by_memory = std::max<size_t>(budget / (n_tex * sizeof(float)), 1);
    const size_t by_work = std::clamp<size_t>(pixels * CT / n_tex, 2, 16);
    const uint32_t parts = static_cast<uint32_t>(std::min(by_memory, by_work));
    const uint32_t chunk = static_cast<uint32_t>((pixels + parts - 1) / parts);
    ocl::Buffer<float>& partial = ensure(ctx_, texture_partials_, n_tex * parts, "raster texture partials");
    ocl::Buffer<float>& gt = ensure(ctx_, grad_texture_, n_tex, "raster grad texture");
    if (poison_outputs) partial.poison(q), gt.poison(q);
    ocl::Kernel k1(*program_, "raster_grad_texture_partial");
    k1.set_args(ids_, barys_, triangles_, uvs_, g, C, CT, texture_.width, texture_.height,
                static_cast<uint32_t>(pixels), chunk, parts, partial);
    ev.push_back(k1.launch1d(q, parts, 1));
    ocl::Kernel k2(*program_, "raster_grad_texture_reduce");
    k2.set_args(partial, static_cast<uint32_t>(n_tex), parts, gt);
    ev.push_back(k2.launch1d(q, n_tex, 64));
  }
  backward_ms_ = total_ms(ev);
}

void Rasterizer::set_positions(const std::vector<float>& positions) {
  if (positions.size() != mesh_.positions.size())
    bad("positions", "size " + std::to_string(positions.size()) + ", the mesh of set_mesh has " +
                         std::to_string(mesh_.positions.size()));
  for (float v : positions)
    if (!std::isfinite(v)) bad("positions", "not finite");
  mesh_.positions = positions;
  positions_.upload(ctx_.queue(), positions.data(), positions.size());
  views_ = 0;
}

void Rasterizer::set_attributes(const ocl::Buffer<float>& attributes) {
  const size_t n = mesh_.vertex_count() * static_cast<size_t>(mesh_.channels);
  if (attributes.size() < n)
    bad("attributes", attributes.describe() + " is smaller than vertices x channels = " + std::to_string(n));
  // The host copy is no longer the truth; only its size is used from here on.
  attributes_.copy_from(ctx_.queue(), attributes, n);
  views_ = 0;
}

// ---- the host rasterizer: the kernels' arithmetic, statement for statement, in plain loops ----

namespace {

struct HostTri {
  float s[kSetupFloats];
  int box[4];
};

HostTri host_setup(const float* cam, const float p[3][3], int W, int H) {
  HostTri r;
  const bool ortho = cam[17] != 0.0f;
  float h[3][3];
  for (int i = 0; i < 3; ++i)
    h[i][0] = cam[12] * p[i][0], h[i][1] = cam[13] * p[i][1], h[i][2] = ortho ? 1.0f : p[i][2];
  auto cross = [](const float* a, const float* b, float* o) {
    o[0] = a[1] * b[2] - a[2] * b[1], o[1] = a[2] * b[0] - a[0] * b[2], o[2] = a[0] * b[1] - a[1] * b[0];
  };
  float c[3][3];
  cross(h[1], h[2], c[0]), cross(h[2], h[0], c[1]), cross(h[0], h[1], c[2]);
  for (int i = 0; i < 3; ++i) {
    for (int k = 0; k < 3; ++k) r.s[3 * i + k] = h[i][k];
    r.s[9 + i] = p[i][2];
    r.s[12 + 2 * i] = c[i][0], r.s[13 + 2 * i] = c[i][1];
  }
  const float det = h[0][0] * c[0][0] + h[0][1] * c[0][1] + h[0][2] * c[0][2];
  r.box[0] = 1, r.box[1] = 1, r.box[2] = 0, r.box[3] = 0;
  if (!(det != 0.0f && std::isfinite(det))) return r;
  const float near = cam[16];
  float umin = INFINITY, umax = -INFINITY, vmin = INFINITY, vmax = -INFINITY;
  int n = 0;
  for (int k = 0; k < 3; ++k) {
    const float* a = p[k];
    const float* b = p[(k + 1) % 3];
    const float da = a[2] - near, db = b[2] - near;
    float q[2][3];
    int m = 0;
    if (da >= 0.0f) q[m][0] = a[0], q[m][1] = a[1], q[m][2] = a[2], ++m;
    if ((da >= 0.0f) != (db >= 0.0f)) {
      const float t = da / (da - db);
      for (int j = 0; j < 3; ++j) q[m][j] = a[j] + t * (b[j] - a[j]);
      ++m;
    }
    for (int j = 0; j < m; ++j) {
      const float w = ortho ? 1.0f : std::fmax(q[j][2], near);
      const float u = cam[12] * q[j][0] / w + cam[14], v = cam[13] * q[j][1] / w + cam[15];
      umin = std::fmin(umin, u), umax = std::fmax(umax, u), vmin = std::fmin(vmin, v),
      vmax = std::fmax(vmax, v);
      ++n;
    }
  }
  if (n == 0) return r;
  auto clampf = [](float x, float lo, float hi) { return std::fmin(std::fmax(x, lo), hi); };
  const float slack = 0.015625f;  // RASTER_BOX_SLACK
  umin = clampf(std::ceil(umin - slack), -1.0f, static_cast<float>(W));
  umax = clampf(std::floor(umax + slack), -1.0f, static_cast<float>(W));
  vmin = clampf(std::ceil(vmin - slack), -1.0f, static_cast<float>(H));
  vmax = clampf(std::floor(vmax + slack), -1.0f, static_cast<float>(H));
  int b[4] = {std::max(static_cast<int>(umin), 0), std::max(static_cast<int>(vmin), 0),
              std::min(static_cast<int>(umax), W - 1), std::min(static_cast<int>(vmax), H - 1)};
  if (b[0] > b[2] || b[1] > b[3]) return r;
  std::copy(b, b + 4, r.box);
  return r;
}

bool host_cover(const float* s, float px, float py, float near, float& b1, float& b2, float& z) {
  const float ax0 = s[0] - s[2] * px, ay0 = s[1] - s[2] * py;
  const float ax1 = s[3] - s[5] * px, ay1 = s[4] - s[5] * py;
  const float ax2 = s[6] - s[8] * px, ay2 = s[7] - s[8] * py;
  const float e0 = ax1 * ay2 - ay1 * ax2;
  const float e1 = ax2 * ay0 - ay2 * ax0;
  const float e2 = ax0 * ay1 - ay0 * ax1;
  const float sum = e0 + e1 + e2;
  if (!(sum != 0.0f) || !std::isfinite(sum)) return false;
  const float g = sum > 0.0f ? 1.0f : -1.0f;
  const float f0 = g * e0, f1 = g * e1, f2 = g * e2;
  if (f0 < 0.0f || f1 < 0.0f || f2 < 0.0f) return false;
  if (f0 == 0.0f && !(g * s[12] > 0.0f || (g * s[12] == 0.0f && g * s[13] > 0.0f))) return false;
  if (f1 == 0.0f && !(g * s[14] > 0.0f || (g * s[14] == 0.0f && g * s[15] > 0.0f))) return false;
  if (f2 == 0.0f && !(g * s[16] > 0.0f || (g * s[16] == 0.0f && g * s[17] > 0.0f))) return false;
  const float inv = 1.0f / sum;
  const float c1 = e1 * inv, c2 = e2 * inv, c0 = 1.0f - c1 - c2;
  const float depth = c0 * s[9] + c1 * s[10] + c2 * s[11];
  if (!(depth >= near)) return false;
  b1 = c1, b2 = c2, z = depth;
  return true;
}

}  // namespace

RasterImages rasterize_host(const RasterMesh& mesh, const RasterTexture& texture,
                            const std::vector<Camera>& cameras, const std::vector<float>& background) {
  mesh.validate();
  if (cameras.empty()) throw std::invalid_argument("rasterize_host: no cameras");
  const int W = cameras[0].width, H = cameras[0].height, C = mesh.channels,
            CT = texture.empty() ? 0 : texture.channels;
  const int CO = C + CT;
  if (background.size() != static_cast<size_t>(CO))
    throw std::invalid_argument("rasterize_host: background size");
  RasterImages out;
  out.views = static_cast<int>(cameras.size()), out.width = W, out.height = H, out.channels = CO;
  const size_t pixels = static_cast<size_t>(W) * H * cameras.size();
  out.ids.assign(pixels, -1);
  out.barys.assign(2 * pixels, 0.0f);
  out.depth.assign(pixels, INFINITY);
  out.image.resize(pixels * CO);
  const size_t V = mesh.vertex_count(), T = mesh.triangle_count();
  std::vector<float> cp(3 * V);
  for (size_t view = 0; view < cameras.size(); ++view) {
    const auto cam = pack_camera(cameras[view]);
    const float* c = cam.data();
    for (size_t i = 0; i < V; ++i) {
      const float x = mesh.positions[3 * i], y = mesh.positions[3 * i + 1], z = mesh.positions[3 * i + 2];
      cp[3 * i] = c[0] * x + c[1] * y + c[2] * z + c[9];
      cp[3 * i + 1] = c[3] * x + c[4] * y + c[5] * z + c[10];
      cp[3 * i + 2] = c[6] * x + c[7] * y + c[8] * z + c[11];
    }
    for (size_t t = 0; t < T; ++t) {
      float p[3][3];
      for (int i = 0; i < 3; ++i)
        for (int k = 0; k < 3; ++k) p[i][k] = cp[3 * mesh.triangles[3 * t + i] + k];
      const HostTri tri = host_setup(c, p, W, H);
      for (int y = tri.box[1]; y <= tri.box[3]; ++y)
        for (int x = tri.box[0]; x <= tri.box[2]; ++x) {
          float b1, b2, z;
          if (!host_cover(tri.s, static_cast<float>(x) - c[14], static_cast<float>(y) - c[15], c[16], b1, b2,
                          z))
            continue;
          const size_t q = out.pixel(static_cast<int>(view), x, y);
          if (!(z < out.depth[q])) continue;  // triangles in ascending order: ties keep the lower id
          out.depth[q] = z, out.ids[q] = static_cast<int32_t>(t), out.barys[2 * q] = b1,
          out.barys[2 * q + 1] = b2;
        }
    }
  }
  for (size_t q = 0; q < pixels; ++q) {
    float* o = out.image.data() + q * CO;
    const int t = out.ids[q];
    if (t < 0) {
      std::copy(background.begin(), background.end(), o);
      continue;
    }
    const float b1 = out.barys[2 * q], b2 = out.barys[2 * q + 1], b0 = 1.0f - b1 - b2;
    const uint32_t* v = &mesh.triangles[3 * static_cast<size_t>(t)];
    for (int k = 0; k < C; ++k)
      o[k] = b0 * mesh.attributes[v[0] * C + k] + b1 * mesh.attributes[v[1] * C + k] +
             b2 * mesh.attributes[v[2] * C + k];
    if (CT == 0) continue;
    const float u = b0 * mesh.uvs[2 * v[0]] + b1 * mesh.uvs[2 * v[1]] + b2 * mesh.uvs[2 * v[2]];
    const float w = b0 * mesh.uvs[2 * v[0] + 1] + b1 * mesh.uvs[2 * v[1] + 1] + b2 * mesh.uvs[2 * v[2] + 1];
    const int tw = texture.width, th = texture.height;
    const float s = u * static_cast<float>(tw) - 0.5f, tt = (1.0f - w) * static_cast<float>(th) - 0.5f;
    const float fs = std::floor(s), ft = std::floor(tt), as = s - fs, at = tt - ft;
    const int x0 = std::clamp(static_cast<int>(fs), 0, tw - 1),
              x1 = std::clamp(static_cast<int>(fs) + 1, 0, tw - 1);
    const int y0 = std::clamp(static_cast<int>(ft), 0, th - 1),
              y1 = std::clamp(static_cast<int>(ft) + 1, 0, th - 1);
    const size_t idx[4] = {static_cast<size_t>(y0 * tw + x0), static_cast<size_t>(y0 * tw + x1),
                           static_cast<size_t>(y1 * tw + x0), static_cast<size_t>(y1 * tw + x1)};
    const float wt[4] = {(1.0f - as) * (1.0f - at), as * (1.0f - at), (1.0f - as) * at, as * at};
    for (int k = 0; k < CT; ++k)
      o[C + k] = wt[0] * texture.texels[idx[0] * CT + k] + wt[1] * texture.texels[idx[1] * CT + k] +
                 wt[2] * texture.texels[idx[2] * CT + k] + wt[3] * texture.texels[idx[3] * CT + k];
  }
  return out;
}

}  // namespace ctrlavatar::render
