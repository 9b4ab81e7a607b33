#include "render/vgg.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>

#include "geometry/io/load_error.hpp"
#include "host/base/atomic_file.hpp"
#include "nn/profile.hpp"

namespace ctrlavatar::render {

namespace {

constexpr char kMagic[8] = {'C', 'A', 'V', 'G', 'G', '1', '6', '\n'};
constexpr uint32_t kVersion = 1;
constexpr uint32_t kMaxChannels = 4096;

cl_uint u32(size_t v, const char* what) {
  if (v > std::numeric_limits<cl_uint>::max())
    throw std::invalid_argument(std::string("VGG: ") + what + " of " + std::to_string(v) +
                                " is too large for 32-bit indices; split the batch");
  return static_cast<cl_uint>(v);
}

void need_size(const ocl::Buffer<float>& b, size_t n, const char* what) {
  if (b.size() < n)
    throw std::invalid_argument(std::string("VGG: ") + what + " (" + b.describe() + ") is smaller than " +
                                std::to_string(n) + " elements");
}

}  // namespace

std::vector<size_t> vgg16_channels() { return {3, 64, 64, 128, 128, 256, 256, 256, 512, 512, 512}; }

size_t vgg16_feature_index(size_t l) {
  static const size_t idx[kVggConvs] = {0, 2, 5, 7, 10, 12, 14, 17, 19, 21};
  return idx[l];
}

std::string vgg_layer_name(size_t l) {
  static const char* names[kVggConvs] = {"conv1_1", "conv1_2", "conv2_1", "conv2_2", "conv3_1",
                                         "conv3_2", "conv3_3", "conv4_1", "conv4_2", "conv4_3"};
  return l < kVggConvs ? names[l] : "conv" + std::to_string(l);
}

std::vector<size_t> VggWeights::channels() const {
  std::vector<size_t> c{convs.empty() ? 0 : convs[0].cin};
  for (const auto& l : convs) c.push_back(l.cout);
  return c;
}

VggWeights read_vgg_weights(const std::filesystem::path& path) {
  using geometry::LoadError;
  const std::string file = path.string();
  std::ifstream in(path, std::ios::binary);
  if (!in) throw LoadError(file, "file", "cannot be opened");
  const std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  size_t pos = 0;
  auto take = [&](void* out, size_t n, const std::string& field, const std::string& what) {
    if (bytes.size() - pos < n)
      throw LoadError(file, field,
                      "file ends after " + std::to_string(bytes.size() - pos) + " of the " +
                          std::to_string(n) + " bytes of " + what);
    std::memcpy(out, bytes.data() + pos, n);
    pos += n;
  };
  auto take_u32 = [&](const std::string& field) {
    uint8_t b[4];
    take(b, 4, field, "a uint32");
    return uint32_t(b[0]) | uint32_t(b[1]) << 8 | uint32_t(b[2]) << 16 | uint32_t(b[3]) << 24;
  };
  char magic[8];
  take(magic, 8, "magic", "the magic string");
  if (std::memcmp(magic, kMagic, 8) != 0)
    throw LoadError(file, "magic",
                    "not a ctrlavatar VGG16 weight file (expected \"CAVGG16\\n\"; docs/formats.md)");
  const uint32_t version = take_u32("version");
  if (version != kVersion)
    throw LoadError(file, "version", "version " + std::to_string(version) + ", this build reads version 1");
  const uint32_t layers = take_u32("layer count");
  if (layers != kVggConvs)
    throw LoadError(file, "layer count",
                    std::to_string(layers) + " layers, VGG16 to relu4_3 has " + std::to_string(kVggConvs));
  VggWeights w;
  w.source = file;
  for (size_t l = 0; l < kVggConvs; ++l) {
    const std::string name = vgg_layer_name(l);
    VggConvWeights c;
    const uint32_t cout = take_u32(name + " cout"), cin = take_u32(name + " cin");
    const uint32_t kh = take_u32(name + " kh"), kw = take_u32(name + " kw");
    if (kh != 3 || kw != 3)
      throw LoadError(file, name + " kernel size",
                      std::to_string(kh) + "×" + std::to_string(kw) + ", VGG16's convolutions are 3×3");
    if (cout == 0 || cout > kMaxChannels)
      throw LoadError(file, name + " cout", std::to_string(cout) + " channels (1 to 4096)");
    const size_t want_cin = l == 0 ? 3 : w.convs.back().cout;
    if (cin != want_cin)
      throw LoadError(file, name + " cin",
                      std::to_string(cin) + " input channels, expected " + std::to_string(want_cin) +
                          (l == 0 ? " (RGB)" : " (the previous layer's cout)"));
    c.cin = cin;
    c.cout = cout;
    c.weight.resize(size_t(cout) * cin * 9);
    c.bias.resize(cout);
    auto floats = [&](std::vector<float>& v, const std::string& field) {
      const size_t have = (bytes.size() - pos) / 4;
      if (have < v.size())
        throw LoadError(
            file, field,
            "file ends after " + std::to_string(have) + " of " + std::to_string(v.size()) + " values");
      std::memcpy(v.data(), bytes.data() + pos, v.size() * 4);  // little-endian hosts (x86, ARM)
      pos += v.size() * 4;
      for (size_t i = 0; i < v.size(); ++i)
        if (!std::isfinite(v[i]))
          throw LoadError(file, field, "value " + std::to_string(i) + " is not finite");
    };
    floats(c.weight, name + " weight");
    floats(c.bias, name + " bias");
    w.convs.push_back(std::move(c));
  }
  if (pos != bytes.size())
    throw LoadError(file, "end", std::to_string(bytes.size() - pos) + " bytes after the last layer");
  return w;
}

void write_vgg_weights(const std::filesystem::path& path, const VggWeights& weights) {
  if (weights.convs.size() != kVggConvs)
    throw std::invalid_argument("write_vgg_weights: " + std::to_string(weights.convs.size()) +
                                " layers, expected " + std::to_string(kVggConvs));
  std::string out(kMagic, 8);
  auto put = [&](uint32_t v) {
    for (int i = 0; i < 4; ++i) out.push_back(static_cast<char>((v >> (8 * i)) & 0xFF));
  };
  auto put_floats = [&](const std::vector<float>& v) {
    out.append(reinterpret_cast<const char*>(v.data()), v.size() * 4);
  };
  put(kVersion);
  put(static_cast<uint32_t>(kVggConvs));
  for (const auto& c : weights.convs) {
    if (c.weight.size() != c.cout * c.cin * 9 || c.bias.size() != c.cout)
      throw std::invalid_argument("write_vgg_weights: a layer's arrays do not match its channel counts");
    put(static_cast<uint32_t>(c.cout));
    put(static_cast<uint32_t>(c.cin));
    put(3);
    put(3);
    put_floats(c.weight);
    put_floats(c.bias);
  }
  write_file_atomically(path, out);
}

// ---- layer kernels ----

VggOps::VggOps(ocl::Context& ctx, const std::string& options)
    : ctx_(ctx),
      gemm_(ctx),
      prepare_(ctx.program("render_vgg.cl", options), "render_vgg_prepare"),
      prepare_backward_(ctx.program("render_vgg.cl", options), "render_vgg_prepare_backward"),
      im2col_(ctx.program("render_vgg.cl", options), "render_vgg_im2col"),
      col2im_(ctx.program("render_vgg.cl", options), "render_vgg_col2im"),
      im2col16_(ctx.program("render_vgg.cl", options), "render_vgg_im2col16"),
      col2im16_(ctx.program("render_vgg.cl", options), "render_vgg_col2im16"),
      relu_(ctx.program("render_vgg.cl", options), "render_vgg_relu"),
      relu_backward_(ctx.program("render_vgg.cl", options), "render_vgg_relu_backward"),
      pool_(ctx.program("render_vgg.cl", options), "render_vgg_maxpool"),
      pool_backward_(ctx.program("render_vgg.cl", options), "render_vgg_maxpool_backward") {
  std::vector<float> mean(3), inv(3);
  for (int c = 0; c < 3; ++c) {
    mean[c] = static_cast<float>(kImagenetMean[c]);
    inv[c] = static_cast<float>(1.0 / kImagenetStd[c]);
  }
  mean_ = ocl::Buffer<float>(ctx, mean, "imagenet mean", CL_MEM_READ_ONLY);
  inv_std_ = ocl::Buffer<float>(ctx, inv, "imagenet 1/std", CL_MEM_READ_ONLY);
}

VggOps::Conv VggOps::upload(const VggConvWeights& w) {
  Conv c;
  c.cin = w.cin;
  c.cout = w.cout;
  const size_t K = 9 * w.cin;
  std::vector<float> wt(K * w.cout), wk(w.cout * K);
  for (size_t o = 0; o < w.cout; ++o)
    for (size_t ci = 0; ci < w.cin; ++ci)
      for (size_t tap = 0; tap < 9; ++tap) {
        const float v = w.weight[(o * w.cin + ci) * 9 + tap];  // torch: [o][ci][ky][kx], tap = ky·3 + kx
        const size_t k = tap * w.cin + ci;
        wt[k * w.cout + o] = v;
        wk[o * K + k] = v;
      }
  c.wt = ocl::Buffer<float>(ctx_, wt, "vgg weights (k × cout)", CL_MEM_READ_ONLY);
  c.w = ocl::Buffer<float>(ctx_, wk, "vgg weights (cout × k)", CL_MEM_READ_ONLY);
  c.bias = ocl::Buffer<float>(ctx_, w.bias, "vgg bias", CL_MEM_READ_ONLY);
  return c;
}

size_t VggOps::chunk_rows(size_t K) const {
  // A fixed budget (so the chunking, and with it the bits of col2im's sums, do not depend on the
  // device), capped by half the largest allocation the device allows.
  size_t bytes = budget_;
  if (ctx_.device().max_alloc_bytes > 0) bytes = std::min<size_t>(bytes, ctx_.device().max_alloc_bytes / 2);
  return std::max<size_t>(1, bytes / (4 * K));
}

void VggOps::conv_forward(const Conv& c, const ocl::Buffer<float>& x, const ImageShape& in,
                          ocl::Buffer<float>& y) {
  if (in.channels != c.cin)
    throw std::invalid_argument("VGG conv: input has " + std::to_string(in.channels) +
                                " channels, the layer takes " + std::to_string(c.cin));
  const size_t M = in.count * in.height * in.width, K = 9 * c.cin, N = c.cout;
  need_size(x, M * c.cin, "conv input");
  need_size(y, M * N, "conv output");
  u32(M * std::max(N, c.cin), "conv map size");
  const size_t rows = std::min(M, chunk_rows(K));
  if (col_.size() < rows * K) col_ = ocl::Buffer<float>(ctx_, rows * K, "vgg im2col");
  auto& q = ctx_.queue();
  for (size_t p0 = 0; p0 < M; p0 += rows) {
    const size_t r = std::min(rows, M - p0);
    ocl::Event e = c.cin % 16 == 0
                       ? im2col16_
                             .set_args(x, u32(in.height, "h"), u32(in.width, "w"), u32(c.cin / 16, "cin/16"),
                                       u32(p0, "p0"), u32(r * K / 16, "n"), col_)
                             .launch1d(q, r * K / 16)
                       : im2col_
                             .set_args(x, u32(in.height, "h"), u32(in.width, "w"), u32(c.cin, "cin"),
                                       u32(p0, "p0"), u32(r * K, "n"), col_)
                             .launch1d(q, r * K);
    nn::profile::record(std::move(e), "vgg im2col", 0.0, 8.0 * double(r * K));
    gemm_.run(ctx_, col_, 0, K, 1, c.wt, 0, y, p0 * N, r, N, K, &c.bias, 0, r, false, nullptr, 0.0f, {0, 0},
              "vgg conv forward");
  }
  nn::profile::record(relu_.set_args(y, u32(M * N, "n")).launch1d(q, M * N), "vgg relu", double(M * N),
                      8.0 * double(M * N));
}

void VggOps::conv_backward(const Conv& c, ocl::Buffer<float>& dy, const ocl::Buffer<float>& y,
                           const ImageShape& in, ocl::Buffer<float>& dx) {
  const size_t M = in.count * in.height * in.width, K = 9 * c.cin, N = c.cout;
  need_size(dy, M * N, "conv output gradient");
  need_size(y, M * N, "conv output");
  need_size(dx, M * c.cin, "conv input gradient");
  auto& q = ctx_.queue();
  nn::profile::record(relu_backward_.set_args(dy, y, u32(M * N, "n")).launch1d(q, M * N), "vgg relu backward",
                      double(M * N), 12.0 * double(M * N));
  dx.fill(q, 0.0f, 0, M * c.cin);
  const size_t rows = std::min(M, chunk_rows(K));
  if (col_.size() < rows * K) col_ = ocl::Buffer<float>(ctx_, rows * K, "vgg im2col");
  for (size_t p0 = 0; p0 < M; p0 += rows) {
    const size_t r = std::min(rows, M - p0);
    // dcol (r × K) = dz (r × N) · W (N × K)
    gemm_.run(ctx_, dy, p0 * N, N, 1, c.w, 0, col_, 0, r, K, N, nullptr, 0, 0, false, nullptr, 0.0f, {0, 0},
              "vgg conv input gradient");
    // The input pixels these output rows read: one image row and one pixel either side.
    const size_t q0 = p0 > in.width + 1 ? p0 - in.width - 1 : 0;
    const size_t q1 = std::min(M, p0 + r + in.width + 1);
    ocl::Event e = c.cin % 16 == 0 ? col2im16_
                                         .set_args(col_, u32(in.height, "h"), u32(in.width, "w"),
                                                   u32(c.cin / 16, "cin/16"), u32(p0, "p0"), u32(r, "rows"),
                                                   u32(q0, "q0"), u32((q1 - q0) * c.cin / 16, "n"), dx)
                                         .launch1d(q, (q1 - q0) * c.cin / 16)
                                   : col2im_
                                         .set_args(col_, u32(in.height, "h"), u32(in.width, "w"),
                                                   u32(c.cin, "cin"), u32(p0, "p0"), u32(r, "rows"),
                                                   u32(q0, "q0"), u32((q1 - q0) * c.cin, "n"), dx)
                                         .launch1d(q, (q1 - q0) * c.cin);
    nn::profile::record(std::move(e), "vgg col2im", 9.0 * double(r * c.cin),
                        4.0 * double(r * K + 2 * r * c.cin));
  }
}

void VggOps::pool_forward(const ocl::Buffer<float>& x, const ImageShape& in, ocl::Buffer<float>& y) {
  ImageShape out = in;
  out.height /= 2;
  out.width /= 2;
  if (out.height == 0 || out.width == 0)
    throw std::invalid_argument("VGG max-pool: a " + std::to_string(in.height) + "×" +
                                std::to_string(in.width) +
                                " map is too small to pool (the image is too small for VGG16's 3 pools)");
  need_size(x, in.elements(), "pool input");
  need_size(y, out.elements(), "pool output");
  nn::profile::record(pool_
                          .set_args(x, u32(in.height, "h"), u32(in.width, "w"), u32(in.channels, "c"),
                                    u32(out.height, "ho"), u32(out.width, "wo"), u32(out.elements(), "n"), y)
                          .launch1d(ctx_.queue(), out.elements()),
                      "vgg pool", 3.0 * double(out.elements()), 4.0 * double(in.elements() + out.elements()));
}

void VggOps::pool_backward(const ocl::Buffer<float>& dy, const ocl::Buffer<float>& x, const ImageShape& in,
                           ocl::Buffer<float>& dx) {
  ImageShape out = in;
  out.height /= 2;
  out.width /= 2;
  need_size(dy, out.elements(), "pool output gradient");
  need_size(x, in.elements(), "pool input");
  need_size(dx, in.elements(), "pool input gradient");
  nn::profile::record(pool_backward_
                          .set_args(dy, x, u32(in.height, "h"), u32(in.width, "w"), u32(in.channels, "c"),
                                    u32(out.height, "ho"), u32(out.width, "wo"), u32(in.elements(), "n"), dx)
                          .launch1d(ctx_.queue(), in.elements()),
                      "vgg pool backward", 3.0 * double(in.elements()),
                      4.0 * double(2 * in.elements() + out.elements()));
}

ImageShape VggOps::prepared_shape(const ImageShape& in) {
  ImageShape out = in;
  if (std::max(in.height, in.width) > kVggHalveAbove) {
    out.height /= 2;
    out.width /= 2;
  }
  return out;
}

void VggOps::prepare_forward(const ocl::Buffer<float>& x, const ImageShape& in, ocl::Buffer<float>& out) {
  if (in.channels != 3)
    throw std::invalid_argument("VGG: the input has " + std::to_string(in.channels) +
                                " channels, VGG16 takes RGB (3)");
  const ImageShape o = prepared_shape(in);
  need_size(x, in.elements(), "image");
  need_size(out, o.elements(), "prepared image");
  prepare_
      .set_args(x, u32(in.height, "h"), u32(in.width, "w"), u32(3, "c"), u32(o.height, "ho"),
                u32(o.width, "wo"), u32(o.height != in.height, "halve"), mean_, inv_std_,
                u32(o.elements(), "n"), out)
      .launch1d(ctx_.queue(), o.elements());
}

void VggOps::prepare_backward(const ocl::Buffer<float>& dout, const ImageShape& in, ocl::Buffer<float>& dx,
                              bool accumulate) {
  const ImageShape o = prepared_shape(in);
  need_size(dout, o.elements(), "prepared image gradient");
  need_size(dx, in.elements(), "image gradient");
  prepare_backward_
      .set_args(dout, u32(in.height, "h"), u32(in.width, "w"), u32(3, "c"), u32(o.height, "ho"),
                u32(o.width, "wo"), u32(o.height != in.height, "halve"), inv_std_, u32(in.elements(), "n"),
                static_cast<cl_uint>(accumulate), dx)
      .launch1d(ctx_.queue(), in.elements());
}

// ---- the network and the loss ----

VggPerceptual::VggPerceptual(ocl::Context& ctx, const VggWeights& weights, const std::string& options)
    : ctx_(ctx), ops_(ctx, options), losses_(ctx), source_(weights.source) {
  if (weights.convs.size() != kVggConvs)
    throw std::invalid_argument("VGG: " + std::to_string(weights.convs.size()) + " layers, expected 10");
  for (size_t l = 0; l < kVggConvs; ++l) {
    const auto& c = weights.convs[l];
    const size_t want = l == 0 ? 3 : weights.convs[l - 1].cout;
    if (c.cin != want || c.weight.size() != c.cout * c.cin * 9 || c.bias.size() != c.cout)
      throw std::invalid_argument("VGG: " + vgg_layer_name(l) + "'s arrays do not match its channel counts");
    convs_.push_back(ops_.upload(c));
  }
}

ocl::Buffer<float>& VggPerceptual::ensure(ocl::Context& ctx, ocl::Buffer<float>& b, size_t n,
                                          const std::string& label) {
  if (b.size() < n) b = ocl::Buffer<float>(ctx, n, label);
  return b;
}

size_t VggPerceptual::activation_bytes(const ImageShape& shape) const {
  ImageShape s = VggOps::prepared_shape(shape);
  size_t floats = s.elements(), biggest = s.elements();
  for (size_t l = 0; l < kVggConvs; ++l) {
    const size_t y = s.count * s.height * s.width * convs_[l].cout;
    floats += y;
    biggest = std::max(biggest, y);
    if (vgg_block_end(l)) {
      s.height /= 2;
      s.width /= 2;
      floats += s.count * s.height * s.width * convs_[l].cout;
    }
  }
  return 4 * (2 * floats + 2 * biggest);  // render and target, two gradient buffers
}

void VggPerceptual::run_forward(const ocl::Buffer<float>& image, const ImageShape& shape, Activations& act) {
  shape.validate("VGG perceptual loss");
  const size_t need = activation_bytes(shape) + kIm2colBudgetBytes;
  if (ctx_.device().global_mem_bytes > 0 && need > ctx_.device().global_mem_bytes / 10 * 9)
    throw std::invalid_argument("VGG perceptual loss: " + std::to_string(shape.count) + " images of " +
                                std::to_string(shape.height) + "×" + std::to_string(shape.width) + " need " +
                                std::to_string(need >> 20) + " MiB of activations, the device has " +
                                std::to_string(ctx_.device().global_mem_bytes >> 20) +
                                " MiB: pass fewer views per call");
  ImageShape s = VggOps::prepared_shape(shape);
  act.y.resize(kVggConvs);
  act.pooled.resize(kVggConvs);
  act.in_shape.resize(kVggConvs);
  ops_.prepare_forward(image, shape, ensure(ctx_, act.input, s.elements(), "vgg input"));
  const ocl::Buffer<float>* x = &act.input;
  for (size_t l = 0; l < kVggConvs; ++l) {
    act.in_shape[l] = s;
    ImageShape o = s;
    o.channels = convs_[l].cout;
    auto& y = ensure(ctx_, act.y[l], o.elements(), vgg_layer_name(l) + " output");
    ops_.conv_forward(convs_[l], *x, s, y);
    x = &y;
    s = o;
    if (vgg_block_end(l) && l + 1 < kVggConvs) {
      ImageShape p = s;
      p.height /= 2;
      p.width /= 2;
      auto& py =
          ensure(ctx_, act.pooled[l], std::max<size_t>(p.elements(), 1), vgg_layer_name(l) + " pooled");
      ops_.pool_forward(y, s, py);
      x = &py;
      s = p;
    }
  }
}

float VggPerceptual::loss(const ocl::Buffer<float>& a, const ocl::Buffer<float>& b, const ImageShape& shape,
                          ocl::Buffer<float>* grad, float grad_scale, bool accumulate) {
  if (grad && grad->size() < shape.elements())
    throw std::invalid_argument("VGG perceptual loss: gradient (" + grad->describe() +
                                ") is smaller than the batch");
  set_target(b, shape);
  return loss_to_target(a, shape, grad, grad_scale, accumulate);
}

void VggPerceptual::set_target(const ocl::Buffer<float>& b, const ImageShape& shape) {
  has_target_ = false;
  run_forward(b, shape, act_b_);
  target_shape_ = shape;
  has_target_ = true;
}

float VggPerceptual::loss_to_target(const ocl::Buffer<float>& a, const ImageShape& shape,
                                    ocl::Buffer<float>* grad, float grad_scale, bool accumulate) {
  if (!has_target_) throw std::logic_error("VGG perceptual loss: no target set (set_target or loss first)");
  const ImageShape& t = target_shape_;
  if (shape.count != t.count || shape.height != t.height || shape.width != t.width ||
      shape.channels != t.channels)
    throw std::logic_error("VGG perceptual loss: the image batch's shape differs from the target's");
  if (grad && grad->size() < shape.elements())
    throw std::invalid_argument("VGG perceptual loss: gradient (" + grad->describe() +
                                ") is smaller than the batch");
  run_forward(a, shape, act_a_);
  auto out_shape = [&](size_t l) {
    ImageShape o = act_a_.in_shape[l];
    o.channels = convs_[l].cout;
    return o;
  };
  // Each block's mean |φ(a) − φ(b)|, summed in ascending layer order whether or not the gradient
  // is wanted (with it, the values come from the backward's own L1 calls: no second pass).
  float value[kVggConvs] = {};
  auto total = [&] {
    float sum = 0.0f;
    for (size_t l = 0; l < kVggConvs; ++l)
      if (vgg_block_end(l)) sum += value[l];
    return sum;
  };
  if (!grad) {
    for (size_t l = 0; l < kVggConvs; ++l)
      if (vgg_block_end(l)) value[l] = losses_.l1(act_a_.y[l], act_b_.y[l], out_shape(l));
    return total();
  }

  size_t biggest = 0;
  for (size_t l = 0; l < kVggConvs; ++l)
    biggest = std::max({biggest, out_shape(l).elements(), act_a_.in_shape[l].elements()});
  ensure(ctx_, grad_[0], biggest, "vgg gradient 0");
  ensure(ctx_, grad_[1], biggest, "vgg gradient 1");
  int cur = 0;  // grad_[cur] holds the gradient with respect to the current layer's output
  for (size_t l = kVggConvs; l-- > 0;) {
    const ImageShape o = out_shape(l);
    if (vgg_block_end(l)) {
      const bool top = l + 1 == kVggConvs;
      if (!top) {  // grad_[cur] is with respect to the pooled map: back through the pool
        ops_.pool_backward(grad_[cur], act_a_.y[l], o, grad_[1 - cur]);
        cur = 1 - cur;
      }
      value[l] = losses_.l1(act_a_.y[l], act_b_.y[l], o, &grad_[cur], grad_scale, !top);
    }
    ops_.conv_backward(convs_[l], grad_[cur], act_a_.y[l], act_a_.in_shape[l], grad_[1 - cur]);
    cur = 1 - cur;
  }
  ops_.prepare_backward(grad_[cur], shape, *grad, accumulate);
  return total();
}

std::vector<std::vector<float>> VggPerceptual::features(const ocl::Buffer<float>& image,
                                                        const ImageShape& shape,
                                                        std::vector<ImageShape>* shapes) {
  run_forward(image, shape, act_a_);
  std::vector<std::vector<float>> out;
  if (shapes) shapes->clear();
  for (size_t l = 0; l < kVggConvs; ++l)
    if (vgg_block_end(l)) {
      ImageShape o = act_a_.in_shape[l];
      o.channels = convs_[l].cout;
      std::vector<float> v(o.elements());
      act_a_.y[l].download(ctx_.queue(), v.data(), v.size());
      out.push_back(std::move(v));
      if (shapes) shapes->push_back(o);
    }
  return out;
}

void VggPerceptual::poison_scratch() {
  auto& q = ctx_.queue();
  has_target_ = false;  // the target's features are poisoned with the rest
  for (Activations* act : {&act_a_, &act_b_}) {
    if (!act->input.empty()) act->input.poison(q);
    for (auto& b : act->y)
      if (!b.empty()) b.poison(q);
    for (auto& b : act->pooled)
      if (!b.empty()) b.poison(q);
  }
  for (auto& b : grad_)
    if (!b.empty()) b.poison(q);
  ops_.poison_scratch();
  losses_.poison_scratch();
}

void VggOps::poison_scratch() {
  if (!col_.empty()) col_.poison(ctx_.queue());
}

double VggPerceptual::conv_flops(const ImageShape& shape) const {
  ImageShape s = VggOps::prepared_shape(shape);
  double f = 0;
  for (size_t l = 0; l < kVggConvs; ++l) {
    f += 2.0 * double(s.count * s.height * s.width) * 9.0 * double(convs_[l].cin) * double(convs_[l].cout);
    if (vgg_block_end(l)) {
      s.height /= 2;
      s.width /= 2;
    }
  }
  return f;
}

std::unique_ptr<VggPerceptual> make_perceptual_loss(ocl::Context& ctx,
                                                    const std::filesystem::path& weights_path,
                                                    std::string& message) {
  if (weights_path.empty()) {
    message =
        "perceptual (VGG16) loss term off: no VGG16 weight file given (pretrained weights cannot be "
        "downloaded "
        "here; docs/formats.md \"VGG16 weights\" converts torchvision's)";
    return nullptr;
  }
  auto net = std::make_unique<VggPerceptual>(ctx, read_vgg_weights(weights_path));
  message = "perceptual (VGG16) loss term on: weights " + weights_path.string();
  return net;
}

}  // namespace ctrlavatar::render
