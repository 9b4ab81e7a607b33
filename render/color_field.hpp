#pragma once
// The texture stage's colour field (CtrlAvatar eq. 8; REFERENCE.md "Networks", colour row):
//   c(v) = sigmoid(MLP(PE₁₀([x_c, n_c])))  ∈ (0, 1)³
// for every vertex v of the avatar's canonical mesh M_o, with x_c its position and n_c its unit
// normal; PE₁₀ encodes all six inputs ([u, sin 2⁰u, cos 2⁰u, …, sin 2⁹u, cos 2⁹u], no π):
// 6·21 = 126 features, then 6 hidden layers of 256 (Softplus β = 100, weight normalisation), the
// input re-fed at layer 3 (cat(h, PE)/√2, layer 2 outputs 256 − 126), a linear layer to 3 and a
// sigmoid (nn/configs/colour.json; the network is nn::Mlp, one ParameterStore of its own).
// The colours do not depend on the pose: the field is evaluated on the CANONICAL mesh, and the
// posed mesh only carries them to the image (render/texture_step.hpp).
//
// forward() evaluates every vertex (or the rows set_rows names); backward(dL/dcolours) ADDS dL/dθ
// into store().grads() (the positions and normals are data: no input gradient). Large meshes are cut into
// chunks of vertices sized by the device's memory (the MLP's activations of a chunk must fit): then forward
// keeps only the last chunk's activations and backward re-runs the forward of the other chunks before their
// backward (recomputation, a third more work; one chunk: none). Chunk gradients are summed in a fixed chunk
// order, so the bits depend only on the chunk size.
#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "host/ocl/buffer.hpp"
#include "host/ocl/context.hpp"
#include "host/ocl/kernel.hpp"
#include "nn/mlp.hpp"
#include "nn/optimizer.hpp"
#include "nn/parameters.hpp"
#include "nn/tensor.hpp"

namespace ctrlavatar::render {

class ColourField {
 public:
  // Reads an MLP config (nn/configs/colour.json) and checks that it is a colour field: 6 inputs
  // (position, normal), 3 outputs, a sigmoid output. Throws std::invalid_argument naming the file.
  static nn::MlpConfig load_config(const std::filesystem::path& file);
  // The same checks on a config in memory; `where` names it in the message.
  static void validate(const nn::MlpConfig& config, const std::string& where);

  // `build_options` reach the field's own kernels (tests: -DCTRLAVATAR_MUTATE_BACKWARD=1).
  ColourField(ocl::Context& ctx, nn::MlpConfig config, const std::string& build_options = {});
  // Deterministic initial parameters from the seed (nn::Mlp's init).
  void initialize(ocl::Context& ctx, std::uint64_t seed);

  // The canonical mesh's vertices and unit normals (V×3 each, float). Throws std::invalid_argument
  // on mismatched sizes or non-finite values.
  // (Every vertex becomes a row again.)
  void set_points(ocl::Context& ctx, const std::vector<float>& positions, const std::vector<float>& normals);
  size_t vertex_count() const { return vertices_; }
  // The rows forward and backward evaluate: these vertices (distinct, any order), or every vertex
  // (empty). The others' colours are left as they were (0 after set_points) and get no gradient: exact when
  // nothing downstream reads them (a texture step's views see only some vertices). Throws
  // std::invalid_argument for a vertex out of range.
  void set_rows(ocl::Context& ctx, const std::vector<uint32_t>& rows);
  size_t row_count() const { return active_; }

  // Colours of every vertex (V×3 in (0, 1), row-major), left in a device buffer owned by the field
  // (overwritten by the next forward). Queued, not blocking.
  const ocl::Buffer<float>& forward(ocl::Context& ctx);
  // set_points then forward, downloaded: the per-vertex colours of a mesh (the field evaluated once).
  std::vector<float> forward(ocl::Context& ctx, const std::vector<float>& positions,
                             const std::vector<float>& normals);
  // ADDS the parameter gradients of a loss with dL/dcolours = d_colours (V×3, device) to
  // store().grads(). Needs a forward of the same points before it.
  void backward(ocl::Context& ctx, const ocl::Buffer<float>& d_colours);

  nn::ParameterStore& store() { return store_; }
  const nn::ParameterStore& store() const { return store_; }
  nn::Mlp& mlp() { return *mlp_; }
  const nn::MlpConfig& config() const { return config_; }

  // Vertices per chunk: by default from the device's memory (at least every vertex that fits in
  // a quarter of it); tests set a small one to exercise the recomputation. 0 restores the default.
  void set_chunk_points(size_t points) { chunk_override_ = points; }
  size_t chunk_points(const ocl::Context& ctx) const;
  // Device memory one chunk point needs during training (the MLP's activations and gradients).
  size_t bytes_per_point() const;

  // The checkpoint's config: {"network": "colour", "mlp": <the MLP config>}; a checkpoint of another
  // network or shape is refused by nn::load_checkpoint.
  nlohmann::json checkpoint_config() const;
  // Parameters and Adam state through nn/checkpoint.hpp (written atomically); `adam` must be over
  // store(). load returns the file's step.
  void save(ocl::Context& ctx, const std::filesystem::path& file, nn::Adam& adam) const;
  std::uint64_t load(ocl::Context& ctx, const std::filesystem::path& file, nn::Adam& adam);

 private:
  void run_chunk(ocl::Context& ctx, size_t start, size_t count);

  nn::MlpConfig config_;
  nn::ParameterStore store_;
  std::unique_ptr<nn::Mlp> mlp_;
  ocl::Kernel pack_, scatter_, slice_;
  size_t vertices_ = 0, active_ = 0, chunk_override_ = 0;
  ocl::Buffer<uint32_t> rows_;
  bool all_rows_ = false;  // rows_ holds 0..V−1 (set_rows({}) need not upload it again)
  ocl::Buffer<float> positions_, normals_, colours_;
  nn::Tensor input_, d_output_;
  size_t live_start_ = 0, live_count_ = 0;  // the chunk whose activations the MLP holds
  bool forwarded_ = false;
};

}  // namespace ctrlavatar::render
