#pragma once
// The device rasterizer (kernels/render_raster.cl; the math is at the top of that file and in
// docs/kernels.md "Rasterizer"): triangles with any number of float channels per vertex and an
// optional bilinear texture through per-vertex UVs, a batch of views (render/camera.hpp) in one
// call, perspective-correct barycentrics, nearest depth wins (ties: the lower triangle id), the
// top-left rule on shared edges, triangles clipped at the near plane. Outputs per pixel: the
// channels, the triangle id (-1: background), (b1, b2) and depth (+inf: background).
// Backward: from dL/d(image) to the vertex channels and the texels (not to positions), in a fixed
// order, so the same inputs give the same bits on every run and at every thread count.
//
// Layouts (row-major, all float32): positions V×3 world; triangles T×3 vertex indices; attributes
// V×C; uvs V×2 (u right, v up: v = 1 is the texture's first row); texture Ht×Wt×CT with row 0 at
// the top; images views×H×W×(C+CT), attributes first, then the texture's channels.
#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "render/camera.hpp"

namespace ctrlavatar::render {

struct RasterMesh {
  std::vector<float> positions;     // V×3
  std::vector<uint32_t> triangles;  // T×3
  int channels = 0;                 // C
  std::vector<float> attributes;    // V×C
  std::vector<float> uvs;           // V×2, or empty when there is no texture
  size_t vertex_count() const { return positions.size() / 3; }
  size_t triangle_count() const { return triangles.size() / 3; }
  // Throws std::invalid_argument naming the field (sizes, indices out of range, non-finite values).
  void validate() const;
};

struct RasterTexture {
  int width = 0, height = 0, channels = 0;
  std::vector<float> texels;  // height×width×channels, row 0 at the top
  bool empty() const { return channels == 0; }
};

struct RasterImages {
  int views = 0, width = 0, height = 0, channels = 0;  // channels = C + CT
  std::vector<float> image;                            // views×H×W×channels
  std::vector<int32_t> ids;                            // views×H×W, -1 background
  std::vector<float> barys;                            // views×H×W×2: (b1, b2); b0 = 1 - b1 - b2
  std::vector<float> depth;                            // views×H×W, +inf background
  size_t pixel(int view, int x, int y) const {
    return (static_cast<size_t>(view) * height + static_cast<size_t>(y)) * width + static_cast<size_t>(x);
  }
};

struct RasterGradients {
  std::vector<float> attributes;  // V×C
  std::vector<float> texture;     // Ht×Wt×CT (empty without a texture)
};

// A camera as the kernels read it: R (9), t (3), fx, fy, cx, cy, near, orthographic (0/1), 0, 0.
constexpr int kRasterCameraFloats = 20;
std::array<float, kRasterCameraFloats> pack_camera(const Camera& camera);

class Rasterizer {
 public:
  // `build_options` are extra kernel defines (tests: -DCTRLAVATAR_MUTATE_BACKWARD=1).
  explicit Rasterizer(ocl::Context& ctx, const std::string& build_options = {});

  void set_mesh(const RasterMesh& mesh);
  void set_texture(const RasterTexture& texture);  // an empty texture removes it
  // All cameras must share one size; `background` has C + CT values.
  RasterImages render(const std::vector<Camera>& cameras, const std::vector<float>& background);
  // Gradients of a loss given dL/d(image) of the last render (views×H×W×(C+CT)).
  RasterGradients backward(const std::vector<float>& grad_image);

  // The same without host copies, for losses on the device: render_on_device leaves the outputs in
  // the buffers below (valid until the next render); backward_on_device reads dL/d(image) from a
  // device buffer (at least views×H×W×(C+CT) floats) and leaves the gradients in
  // grad_attributes_buffer() (V×C) and grad_texture_buffer() (Ht×Wt×CT).
  void render_on_device(const std::vector<Camera>& cameras, const std::vector<float>& background);
  void backward_on_device(const ocl::Buffer<float>& grad_image);
  const ocl::Buffer<float>& image_buffer() const { return image_; }
  const ocl::Buffer<int32_t>& ids_buffer() const { return ids_; }
  const ocl::Buffer<cl_float2>& barycentrics_buffer() const { return barys_; }
  const ocl::Buffer<float>& depth_buffer() const { return depth_; }
  const ocl::Buffer<float>& grad_attributes_buffer() const { return grad_attributes_; }
  const ocl::Buffer<float>& grad_texture_buffer() const { return grad_texture_; }

  // Tests: fill every output buffer with NaN / 0xA5 before the kernels run, so a pixel a kernel
  // forgot shows.
  bool poison_outputs = false;
  // Which visibility kernel runs: a work-item per pixel (GPUs, the default there) or per 8x8 tile
  // (CPUs). Both give the same bits (tests/render/raster_test.cpp compares them).
  bool per_pixel_kernel = false;

  // Tile-list entries (triangle, tile) of the last render: every one is kept, however many.
  size_t last_list_entries() const { return list_entries_; }
  // Device time in ms of the last render's / backward's kernels (profiling events).
  double last_forward_ms() const { return forward_ms_; }
  double last_backward_ms() const { return backward_ms_; }

 private:
  ocl::Context& ctx_;
  const ocl::Program* program_;
  RasterMesh mesh_;  // host copy (sizes, and the vertex-corner lists for the backward)
  RasterTexture texture_;
  ocl::Buffer<float> positions_, attributes_, uvs_, texture_buf_, cameras_, background_;
  ocl::Buffer<uint32_t> triangles_, corner_start_, corners_;
  // Per render (kept between calls of the same sizes):
  int views_ = 0, width_ = 0, height_ = 0, channels_ = 0;
  ocl::Buffer<cl_float4> camera_points_;
  ocl::Buffer<float> setup_;
  ocl::Buffer<cl_int4> boxes_;
  ocl::Buffer<uint32_t> counts_, cursors_, lists_;
  ocl::Buffer<cl_ulong> offsets_;
  ocl::Buffer<int32_t> ids_;
  ocl::Buffer<cl_float2> barys_;
  ocl::Buffer<float> depth_, image_;
  // Per backward:
  ocl::Buffer<float> grad_image_, grad_corners_, grad_attributes_, texture_partials_, grad_texture_;
  size_t list_entries_ = 0;
  double forward_ms_ = 0, backward_ms_ = 0;

 public:
  // The texture step's per-step updates of the mesh of the last set_mesh, without rebuilding its
  // triangle and corner lists: new positions (the same vertex count: the mesh in another pose;
  // throws std::invalid_argument on a size mismatch or a non-finite value), and the vertex
  // channels from a device buffer (V×C floats, copied on the device: colours computed there).
  void set_positions(const std::vector<float>& positions);
  void set_attributes(const ocl::Buffer<float>& attributes);
};

// The same images by a plain C++ loop over triangles and their pixel boxes on the host, with the
// kernels' float arithmetic (so coverage is bit-identical): the reference for tests and the bench.
RasterImages rasterize_host(const RasterMesh& mesh, const RasterTexture& texture,
                            const std::vector<Camera>& cameras, const std::vector<float>& background);

}  // namespace ctrlavatar::render
